"""Rollouts, Table 5.2 and the figures: what they compute and how they fail."""

from __future__ import annotations

import json
from pathlib import Path

import matplotlib.image
import numpy as np
import pandas as pd
import pytest

from ikrl import figures
from ikrl.evaluate import Origin, evaluate_policy, evaluation_table, rollout
from ikrl.kinematics import forward_kinematics
from ikrl.solvers import SolverPolicy
from ikrl.tables import TABLE_5_2_COLUMNS, table_5_2


def test_rollout_records_every_state_until_success():
    frame = rollout(SolverPolicy("ccd", 3), 3, (-1.5, 1.5))
    assert frame["step"].tolist() == list(range(len(frame)))
    assert frame["distance"].iloc[-1] <= 0.1 < frame["distance"].iloc[:-1].min()  # stops at the first success
    angles = frame[["q_0", "q_1", "q_2"]].to_numpy()
    np.testing.assert_allclose(angles[0], 0.0)
    ee = forward_kinematics(angles)
    np.testing.assert_allclose(frame[["ee_x", "ee_y"]].to_numpy(), ee, atol=1e-5)
    np.testing.assert_allclose(np.linalg.norm(ee - [-1.5, 1.5], axis=1), frame["distance"], atol=1e-5)
    assert np.isnan(frame["reward"].iloc[0]) and (frame["reward"].iloc[1:] < 0).all()


def test_rollout_of_a_still_policy_is_truncated():
    frame = rollout(lambda obs: np.zeros((len(obs), 2)), 2, (0.0, 1.0), n_time_steps=7)
    assert len(frame) == 8 and frame["distance"].nunique() == 1


def test_visited_angles_count_every_running_state():
    still = evaluate_policy(
        lambda obs: np.zeros((len(obs), 2), np.float32), 2, grid_size=3, n_time_steps=5, record_angles=True
    )
    assert still.visited_angles.shape == (9 * 6, 2)  # start + 5 steps for 9 never-solved targets
    np.testing.assert_allclose(still.visited_angles, 0.0)
    assert evaluate_policy(SolverPolicy("ccd", 2), 2, grid_size=3).visited_angles is None


def _histories(values_by_seed: dict[int, list[float]], variant="baseline", n_joints=2) -> pd.DataFrame:
    return pd.concat(
        pd.DataFrame(
            {"variant": variant, "n_joints": n_joints, "seed": seed, "episode": range(len(values)), "log_prob": values}
        )
        for seed, values in values_by_seed.items()
    )


def test_table_5_2_averages_the_last_episodes_then_the_seeds():
    # Seed 0: last 2 episodes average -3; seed 1: -5. The early episodes must not count.
    histories = _histories({0: [100.0, -2.0, -4.0], 1: [100.0, -6.0, -4.0]})
    table = table_5_2(histories, "test", last_episodes=2)
    assert tuple(table.columns) == TABLE_5_2_COLUMNS
    row = table.iloc[0]
    assert row["n_seeds"] == 2 and row["log_prob_mean"] == pytest.approx(-4.0)
    assert row["log_prob_std"] == pytest.approx(np.std([-3.0, -5.0], ddof=1))
    assert (row["thesis_log_prob_mean"], row["thesis_log_prob_std"]) == (-5.2, 1.0)


def test_table_5_2_needs_log_probs():
    with pytest.raises(ValueError, match="log_prob"):
        table_5_2(_histories({0: [1.0]}).drop(columns="log_prob"), "test")


def _history_csv(path, seed, n=30):
    rng = np.random.default_rng(seed)
    pd.DataFrame(
        {
            "variant": "baseline",
            "n_joints": 2,
            "seed": seed,
            "episode": range(1, n + 1),
            "score_per_step_mean20": -rng.random(n),
            "episode_length_mean20": 400 * rng.random(n),
            "alpha_loss": rng.normal(size=n),
            "alpha": np.exp(rng.normal(size=n)),
        }
    ).to_csv(path, index=False)
    return path


def _is_picture(path) -> bool:
    image = matplotlib.image.imread(path)
    return image.ndim == 3 and image.shape[0] > 200 and image[..., :3].std() > 0.05


def test_training_figures_draw_every_group(tmp_path):
    files = [_history_csv(tmp_path / f"h{seed}.csv", seed) for seed in range(3)]
    out = figures.training_curves({"N = 2": files, "N = 5": files[:1]}, tmp_path / "curves.png", "baseline")
    assert _is_picture(out)
    assert _is_picture(figures.alpha_loss(files, tmp_path / "alpha.png", "baseline"))


def test_figures_name_an_unreadable_input(tmp_path):
    bad = tmp_path / "broken.csv"
    bad.write_bytes(b"\x00\x01garbage")
    with pytest.raises(ValueError, match=r"broken.csv"):
        figures.training_curves({"x": [bad]}, tmp_path / "x.png", "x")
    with pytest.raises(ValueError, match=r"broken.csv"):
        figures.steps_needed([bad], tmp_path / "y.png")
    assert not (tmp_path / "x.png").exists() and not (tmp_path / "y.png").exists()


def test_trajectory_figures(tmp_path):
    path = tmp_path / "trajectory.csv"
    rollout(SolverPolicy("fabrik", 4), 4, (-2.0, 2.0)).to_csv(path, index=False)
    assert _is_picture(figures.inference(path, tmp_path / "arms.png", "fabrik"))
    assert _is_picture(figures.distance_per_step(path, tmp_path / "distance.png", "fabrik"))


def test_angle_histograms_refuse_one_joint(tmp_path):
    np.save(tmp_path / "one.npy", np.zeros((10, 1)))
    with pytest.raises(ValueError, match="N >= 2"):
        figures.angle_histograms({"x": [tmp_path / "one.npy"]}, tmp_path / "h.png", "x")


# ------------------------------------------------- new figures: comparisons, summary, batch


def _training_history(path, seed, episode_lengths, score=-0.5):
    """A history whose episodes have the given lengths (env_steps is their running sum)."""
    lengths = np.asarray(episode_lengths, dtype=float)
    pd.DataFrame(
        {"variant": "baseline", "n_joints": 2, "seed": seed, "episode": np.arange(1, len(lengths) + 1),
         "env_steps": np.cumsum(lengths),
         "score_per_step_mean20": np.full(len(lengths), score), "episode_length_mean20": lengths}
    ).to_csv(path, index=False)  # fmt: skip
    return path


def test_training_comparison_has_a_column_per_n_and_a_curve_per_variant(tmp_path):
    h = [_training_history(tmp_path / f"h{i}.csv", i, [100] * 10, score=-i / 10) for i in range(5)]
    panels = {"N = 2": {"baseline": h[:2], "latent 4": h[2:4]}, "N = 5": {"baseline": h[4:], "latent 4": h[:1]}}
    fig = figures.draw_training_comparison(panels, "comparison", x="episode")
    axes = np.array(fig.axes).reshape(2, 2)
    assert [ax.get_title() for ax in axes[0]] == ["N = 2", "N = 5"]
    for ax in axes.ravel():
        assert len(ax.get_lines()) == 2  # baseline + latent 4, in every panel and row
    (legend,) = fig.legends  # one legend under the panels
    assert [t.get_text() for t in legend.get_texts()] == ["baseline (1-2 seeds)", "latent 4 (1-2 seeds)"]
    baseline = axes[0, 0].get_lines()[0]
    assert baseline.get_linestyle() == "--"  # the reference is dashed
    np.testing.assert_allclose(baseline.get_ydata(), -0.05)  # mean of seeds 0 and 1
    assert axes[1, 0].get_xlabel() == "training episode"
    matplotlib.pyplot.close(fig)


def test_env_steps_axis_puts_seeds_on_common_steps(tmp_path):
    # Seed 0: ten episodes of 10 steps; seed 1: five of 20. By episode they disagree on x; by env steps they align.
    a = _training_history(tmp_path / "a.csv", 0, [10] * 10)
    b = _training_history(tmp_path / "b.csv", 1, [20] * 5)
    histories = figures._read_histories([a, b], ("env_steps", "episode_length_mean20"))
    by_steps = figures._aligned(histories, "episode_length_mean20", "env_steps")
    assert by_steps.index[0] == 20 and by_steps.index[-1] == 100  # the steps every seed covers
    assert not by_steps.isna().any().any()
    np.testing.assert_allclose(by_steps.mean(axis=1), 15.0)
    by_episode = figures._aligned(histories, "episode_length_mean20", "episode")
    assert by_episode.iloc[:, 1].isna().sum() == 5  # seed 1 has no episodes 6-10
    fig = figures.draw_training_comparison({"N = 2": {"baseline": [a, b]}}, "t", x="env_steps")
    assert fig.axes[1].get_xlabel() == "environment steps"
    matplotlib.pyplot.close(fig)


def test_training_comparison_names_a_history_without_env_steps(tmp_path):
    path = tmp_path / "old.csv"
    pd.read_csv(_training_history(path, 0, [5] * 3)).drop(columns="env_steps").to_csv(path, index=False)
    with pytest.raises(ValueError, match=r"old\.csv lacks columns \['env_steps'\]"):
        figures.training_comparison({"N = 2": {"baseline": [path]}}, tmp_path / "x.png", "t", x="env_steps")
    assert not (tmp_path / "x.png").exists()


def _table_6_1(path):
    rows = [
        ("baseline", 2, 3, 0.9, 0.8, 0.95, 0.73), ("baseline", 5, 3, 0.5, 0.4, 0.6, 0.83),
        ("latent_4", 2, 3, 0.7, 0.65, 0.72, 0.76),
        ("ccd", 2, 1, 1.0, 1.0, 1.0, np.nan), ("ccd", 5, 1, 0.98, 0.98, 0.98, np.nan),
    ]  # fmt: skip
    pd.DataFrame(rows, columns=["variant", "n_joints", "n_seeds", "solved_ratio_mean", "solved_ratio_ci_low",
                                "solved_ratio_ci_high", "thesis_solved_ratio"]).to_csv(path, index=False)  # fmt: skip
    return path


def test_summary_figure_draws_the_table_confidence_intervals(tmp_path):
    table = pd.read_csv(_table_6_1(tmp_path / "table.csv"))
    fig = figures.draw_solved_ratio(table)
    ax = fig.axes[0]
    containers = {c.get_label().split(" (")[0]: c for c in ax.containers}
    assert list(containers) == ["baseline", "latent_4", "ccd"]  # policies first, then solvers
    bars = containers["baseline"].lines[2][0].get_segments()  # one vertical segment per N: (x, low), (x, high)
    np.testing.assert_allclose([(s[0][1], s[1][1]) for s in bars], [(0.8, 0.95), (0.4, 0.6)])
    offsets = {v: c.lines[0].get_xdata() - [2, 5][: len(c.lines[0].get_xdata())] for v, c in containers.items()}
    assert len({round(o[0], 6) for o in offsets.values()}) == 3  # series side by side, not on top of each other
    assert containers["ccd"].get_label() == "ccd (deterministic)"
    assert containers["baseline"].get_label() == "baseline (3 seeds)"
    np.testing.assert_allclose(np.ptp([s[:, 1] for s in containers["ccd"].lines[2][0].get_segments()], axis=1), 0)
    matplotlib.pyplot.close(fig)
    assert _is_picture(figures.solved_ratio_summary(tmp_path / "table.csv", tmp_path / "summary.png"))


def test_summary_figure_names_a_table_without_intervals(tmp_path):
    path = tmp_path / "table_6_1.csv"
    pd.read_csv(_table_6_1(path)).drop(columns="solved_ratio_ci_high").to_csv(path, index=False)
    with pytest.raises(ValueError, match=r"table_6_1\.csv lacks columns \['solved_ratio_ci_high'\]"):
        figures.solved_ratio_summary(path, tmp_path / "s.png")


def test_figure_batch_draws_every_spec_in_one_process(tmp_path):
    from ikrl import cli

    history = _history_csv(tmp_path / "h.csv", 0)
    table = _table_6_1(tmp_path / "t.csv")
    specs = [
        {"kind": "alpha-loss", "histories": [str(history)], "title": "SAC x, N = 2", "out": str(tmp_path / "a.png")},
        {"kind": "solved-ratio", "table": str(table), "out": str(tmp_path / "s.png")},
    ]
    assert cli.main(["figure", "batch", "--specs", json.dumps(specs)]) == 0
    assert _is_picture(tmp_path / "a.png") and _is_picture(tmp_path / "s.png")
    # the same list from a file draws the same pictures, byte for byte
    (tmp_path / "specs.json").write_text(json.dumps([{**spec, "out": spec["out"] + ".2.png"} for spec in specs]))
    assert cli.main(["figure", "batch", "--spec-file", str(tmp_path / "specs.json")]) == 0
    for name in ("a.png", "s.png"):
        assert (tmp_path / name).read_bytes() == (tmp_path / f"{name}.2.png").read_bytes()


def test_a_figure_from_flags_is_the_figure_of_its_spec(tmp_path):
    from ikrl import cli

    files = [_history_csv(tmp_path / f"h{seed}.csv", seed) for seed in range(2)]
    flags = ["--group", f"N = 2={files[0]},{files[1]}", "--group", f"N = 5={files[0]}", "--title", "SAC x"]
    assert cli.main(["figure", "training-curves", *flags, "--out", str(tmp_path / "flags.png")]) == 0
    spec = {"kind": "training-curves", "groups": {"N = 2": [str(f) for f in files], "N = 5": [str(files[0])]},
            "title": "SAC x", "out": str(tmp_path / "spec.png")}  # fmt: skip
    assert cli.main(["figure", "batch", "--specs", json.dumps([spec])]) == 0
    assert (tmp_path / "flags.png").read_bytes() == (tmp_path / "spec.png").read_bytes()


def test_figure_batch_checks_every_spec_before_drawing(tmp_path, capsys):
    from ikrl import cli

    table = _table_6_1(tmp_path / "t.csv")
    good = {"kind": "solved-ratio", "table": str(table), "out": str(tmp_path / "s.png")}
    refused = {
        "no-such-figure": {"kind": "no-such-figure", "out": "x.png"},
        "takes no colour": {**good, "colour": "red"},
        "needs an out": {"kind": "solved-ratio", "table": str(table)},
        "missing.csv": {**good, "table": str(tmp_path / "missing.csv")},
        "needs evaluations": {"kind": "min-distance", "out": "m.png"},
    }
    for named, bad in refused.items():
        assert cli.main(["figure", "batch", "--specs", json.dumps([good, bad])]) == 2
        err = capsys.readouterr().err
        assert named in err and err.startswith("ikrl figure: error: "), err
        assert not (tmp_path / "s.png").exists()  # nothing drawn when a later spec is bad
    assert cli.main(["figure", "batch", "--specs", "[{"]) == 2 and "not valid JSON" in capsys.readouterr().err
    assert cli.main(["figure", "batch", "--specs", "[]"]) == 2 and "non-empty JSON list" in capsys.readouterr().err
    assert cli.main(["figure", "batch"]) == 2 and "--specs" in capsys.readouterr().err
    assert cli.main(["figure", "solved-ratio", "--specs", "[]", "--out", "x.png"]) == 2


def test_angle_histograms_name_a_bad_angles_file(tmp_path):
    (tmp_path / "bad.npy").write_bytes(b"not numpy")
    with pytest.raises(ValueError, match=r"bad.npy"):
        figures.angle_histograms({"x": [tmp_path / "bad.npy"]}, tmp_path / "h.png", "x")
    (tmp_path / "angles.csv").write_text("q_0,q_1\n0.1,0.2\n")  # an evaluation's CSV given for its .npy
    with pytest.raises(ValueError, match=r"angles.csv: neither an .npy nor an .npz file") as refused:
        figures.angle_histograms({"x": [tmp_path / "angles.csv"]}, tmp_path / "h.png", "x")
    assert "allow_pickle" not in str(refused.value)  # numpy's own words invite loading it unsafely


def test_a_figure_spec_with_no_files_is_refused_not_drawn_empty():
    from ikrl.figure_specs import check_spec

    for spec, named in (
        ({"kind": "training-curves", "groups": {}, "out": "f.png"}, "figure training-curves needs groups"),
        ({"kind": "min-distance", "evaluations": [], "out": "f.png"}, "figure min-distance needs evaluations"),
    ):
        with pytest.raises(ValueError, match=named):
            check_spec(spec)


# ------------------------------------------------------------------ legends say what is drawn


def _evaluation_file(path: Path, solver: str, seed: int) -> Path:
    evaluation = evaluate_policy(SolverPolicy(solver, 5), 5, grid_size=4, n_time_steps=3)
    frame = evaluation_table(evaluation, variant="baseline", n_joints=5, seed=seed, source="policy",
                             segment_length=1.0, epsilon=0.1, n_time_steps=3,
                             origin=Origin("test", f"{seed:064x}", "1 episodes", 1, 3))  # fmt: skip
    frame.to_csv(path, index=False)
    return path


def _drawn(monkeypatch, draw) -> matplotlib.pyplot.Figure:
    """The figure a figures function draws, instead of its file."""
    captured = []
    monkeypatch.setattr(figures, "_save", lambda fig, out: captured.append(fig) or Path(out))
    draw()
    return captured[0]


def test_grid_maps_name_the_targets_no_seed_solved(tmp_path, monkeypatch):
    # two "seeds" that differ (a 3-step budget: DLS and CCD solve different targets)
    files = [_evaluation_file(tmp_path / f"e{s}.csv", solver, s) for s, solver in enumerate(("ccd", "dls"))]
    fig = _drawn(monkeypatch, lambda: figures.min_distance(files, tmp_path / "m.png"))
    (legend,) = [t.get_text() for t in fig.axes[0].get_legend().get_texts()]
    assert legend.startswith("unsolved by every seed (") and "mean of 2 seeds" in fig.axes[0].get_title()
    fig = _drawn(monkeypatch, lambda: figures.steps_needed(files, tmp_path / "s.png"))
    assert fig.axes[0].get_legend().get_texts()[0].get_text().startswith("solved by no seed (")
    fig = _drawn(monkeypatch, lambda: figures.min_distance(files[1:], tmp_path / "one.png"))
    assert fig.axes[0].get_legend().get_texts()[0].get_text().startswith("unsolved (")
    assert "seed 1, solved ratio" in fig.axes[0].get_title()
    matplotlib.pyplot.close("all")


def test_grid_maps_refuse_files_that_are_no_seeds_of_one_cell(tmp_path):
    """min-distance and steps-needed average their files as seeds of one (variant, N): a file given twice, files
    of two configs or of two variants are refused as Table 6.1 refuses them (they were drawn as "mean of 2")."""
    first = _evaluation_file(tmp_path / "e0.csv", "ccd", 0)
    other_config = tmp_path / "other.csv"
    pd.read_csv(first).assign(seed=1, config_name="other", checkpoint_sha256=f"{1:064x}").to_csv(
        other_config, index=False
    )
    other_variant = tmp_path / "her.csv"
    pd.read_csv(first).assign(variant="baseline_her", checkpoint_sha256=f"{2:064x}").to_csv(other_variant, index=False)
    for files, named in (
        ([first, first], "several evaluation files for the same run"),
        ([first, other_config], "were made for different configs (config_name: 'test' vs 'other')"),
        ([first, other_variant], "a grid map draws one (variant, N); the evaluation files hold"),
    ):
        for draw in (figures.min_distance, figures.steps_needed):
            with pytest.raises(ValueError) as refused:
                draw(files, tmp_path / "f.png")
            assert named in str(refused.value), refused.value
    assert not (tmp_path / "f.png").exists()


def test_angle_panels_say_how_many_seeds_they_pool(tmp_path, monkeypatch):
    files = [tmp_path / f"s{seed}.npy" for seed in range(2)]
    for seed, path in enumerate(files):
        np.save(path, np.random.default_rng(seed).uniform(0, 6, (50, 2)))
    fig = _drawn(monkeypatch, lambda: figures.angle_histograms({"baseline": files}, tmp_path / "h.png", "t"))
    assert fig.axes[0].get_title() == "baseline (2 seeds, 100 states)"
    matplotlib.pyplot.close("all")


# ------------------------------------------------- the solver figures' inputs, checked as written


def _damaged_csvs(good: Path, tmp_path: Path, drop: str) -> dict[str, tuple[Path, str]]:
    """Copies of ``good`` (a CSV as its writer left it) damaged the ways a killed job or a wrong file leaves
    them, each with what its refusal must say: cut inside its last row, its header only, column ``drop`` gone."""
    text = good.read_text()
    damaged = {
        "cut.csv": (text[:-3], "its last line has no newline at its end"),
        "header.csv": (text.splitlines(keepends=True)[0], "has a header and no rows"),
        "short.csv": (text.rstrip("\n").rsplit(",", 1)[0] + "\n", "has 12 fields, its header 13: cut short"),
    }
    frame = pd.read_csv(good)
    paths = {}
    for name, (content, named) in damaged.items():
        (tmp_path / name).write_text(content)
        paths[name] = (tmp_path / name, named)
    frame.drop(columns=drop).to_csv(tmp_path / "no_column.csv", index=False)
    paths["no_column.csv"] = (tmp_path / "no_column.csv", f"lacks columns ['{drop}']")
    return paths


def test_ccd_sweeps_refuses_a_grid_file_cut_short_or_wrong_naming_it(tmp_path):
    from ikrl.evaluate import solve_grid

    grid = tmp_path / "grid.csv"
    frame = solve_grid("ccd", 2, grid_size=3)
    frame.to_csv(grid, index=False)
    assert _is_picture(figures.ccd_sweeps(grid, tmp_path / "ok.png"))
    cases = _damaged_csvs(grid, tmp_path, drop="iterations")
    frame.assign(iterations=frame["budget"] + 1).to_csv(tmp_path / "over.csv", index=False)
    cases["over.csv"] = (tmp_path / "over.csv", "'iterations' column holds 41, beyond its budget 40")
    pd.concat([frame, solve_grid("ccd", 3, grid_size=3)]).to_csv(tmp_path / "two.csv", index=False)
    cases["two.csv"] = (tmp_path / "two.csv", "mixes runs")
    frame.iloc[1:].to_csv(tmp_path / "hole.csv", index=False)  # a target lost
    cases["hole.csv"] = (tmp_path / "hole.csv", "does not cover a 3 x 3 polar grid exactly once")
    for name, (path, named) in cases.items():
        with pytest.raises(ValueError) as refused:
            figures.ccd_sweeps(path, tmp_path / "f.png")
        message = str(refused.value)
        assert f"solve-grid table {path}" in message and named in message, (name, message)
        assert "\n" not in message
    assert not (tmp_path / "f.png").exists()


def test_ccd_runtime_refuses_a_runtime_file_cut_short_or_wrong_naming_it(tmp_path):
    runtime = tmp_path / "runtime.csv"
    rows = [{"n_joints": n, "target_index": i, "seconds": 1e-4 * n * (1 + i), "sweeps": 3, "solved": True}
            for n in (2, 5) for i in range(3)]  # fmt: skip
    pd.DataFrame(rows).to_csv(runtime, index=False)
    assert _is_picture(figures.ccd_runtime(runtime, tmp_path / "ok.png"))
    cases = _damaged_csvs(runtime, tmp_path, drop="seconds")
    del cases["short.csv"]  # five columns here, not thirteen
    pd.DataFrame(rows).assign(seconds=-1.0).to_csv(tmp_path / "negative.csv", index=False)
    cases["negative.csv"] = (tmp_path / "negative.csv", "'seconds' column holds a time that is not > 0")
    pd.DataFrame(rows).assign(n_joints=2.5).to_csv(tmp_path / "half.csv", index=False)
    cases["half.csv"] = (tmp_path / "half.csv", "'n_joints' column holds a value that is no integer >= 1")
    pd.DataFrame(rows + rows).to_csv(tmp_path / "twice.csv", index=False)  # two runs' rows: a mean over both
    cases["twice.csv"] = (tmp_path / "twice.csv", "a target of one N is timed twice")
    for name, (path, named) in cases.items():
        with pytest.raises(ValueError) as refused:
            figures.ccd_runtime(path, tmp_path / "f.png")
        assert f"CCD runtime table {path}" in str(refused.value) and named in str(refused.value), (name, refused)
    assert not (tmp_path / "f.png").exists()


def test_the_summary_figure_and_trajectory_figures_refuse_a_file_cut_short(tmp_path):
    table = _table_6_1(tmp_path / "table.csv")
    trajectory = tmp_path / "trajectory.csv"
    rollout(SolverPolicy("ccd", 3), 3, (-1.5, 1.5)).to_csv(trajectory, index=False)
    for path, draw in (
        (table, lambda p: figures.solved_ratio_summary(p, tmp_path / "f.png")),
        (trajectory, lambda p: figures.inference(p, tmp_path / "f.png", "ccd")),
    ):
        text = path.read_text()
        path.write_text(text[:-2])
        with pytest.raises(ValueError, match=f"{path.name} is unreadable or incomplete: its last line has no newline"):
            draw(path)
        path.write_text(text.splitlines(keepends=True)[0])
        with pytest.raises(ValueError, match=f"{path.name} has a header and no rows"):
            draw(path)
    assert not (tmp_path / "f.png").exists()
