"""ikrl.histories: training histories keyed by their run, and what Table 5.2 reads of them."""

from __future__ import annotations

import re
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from ikrl.histories import latent_history, read_log_probs, sac_history
from ikrl.io import write_csv


def test_histories_carry_their_run_keys_first():
    history = pd.DataFrame({"episode": [1, 2], "log_prob": [-1.0, -2.0]})
    keyed = sac_history(history, "baseline", 5, 3)
    assert list(keyed.columns) == ["variant", "n_joints", "seed", "episode", "log_prob"]
    assert keyed[["variant", "n_joints", "seed"]].drop_duplicates().values.tolist() == [["baseline", 5, 3]]
    assert list(history.columns) == ["episode", "log_prob"]  # the trainer's frame is left alone
    latent = latent_history(pd.DataFrame({"epoch": [0]}), "vae", 2, "distance", 4, 1)
    assert latent.iloc[0].to_dict() == {"kind": "vae", "n_joints": 2, "loss": "distance", "latent_dim": 4, "seed": 1,
                                        "epoch": 0}  # fmt: skip


def test_read_log_probs_keeps_the_keys_and_names_a_history_without_them(tmp_path):
    good = tmp_path / "h.csv"
    sac_history(pd.DataFrame({"episode": [1], "log_prob": [-1.0], "alpha": [0.2]}), "baseline", 2, 0).to_csv(
        good, index=False
    )
    assert list(read_log_probs([good]).columns) == ["variant", "n_joints", "seed", "episode", "log_prob"]
    bad = tmp_path / "bad.csv"
    pd.DataFrame({"episode": [1], "log_prob": [-1.0]}).to_csv(bad, index=False)
    with pytest.raises(ValueError, match=r"bad.csv"):
        read_log_probs([good, bad])


def _history(tmp_path, episodes: int = 6) -> Path:
    """A SAC history as the trainer writes it (``ikrl.io.write_csv``): a row per episode 1 .. ``episodes``."""
    rows = pd.DataFrame(
        {
            "episode": range(1, episodes + 1),
            "env_steps": [20 * e for e in range(1, episodes + 1)],
            "log_prob": [0.1234567, 0.2345678, 0.3456789, 0.4567891, 0.5678912, 0.6789123][:episodes],
            "alpha": 0.2,
        }
    )
    return write_csv(sac_history(rows, "baseline", 2, 0), tmp_path / "history.csv")


def _cut(path: Path, text: str, name: str) -> Path:
    out = path.with_name(name)
    out.write_text(text)
    return out


def test_a_history_cut_mid_row_is_refused_naming_the_file(tmp_path):
    """The case this guards against: a history.csv cut inside its last row was read, and Table 5.2's mean moved."""
    path = _history(tmp_path)
    text = path.read_text()
    assert read_log_probs([path])["log_prob"].mean() == pytest.approx(0.401216)
    last = text.splitlines(keepends=True)[-1]
    cuts = {
        "inside-a-number.csv": text[: text.rindex(",0.2\n")][:-4],  # "...,0.678" of 0.6789123: parses as a number
        "short-last-row.csv": text[: len(text) - len(last)] + "baseline,2,0,6,120\n",  # a row of fewer fields
        "half-a-row.csv": text[: len(text) - len(last) // 2],
    }
    for name, cut_text in cuts.items():
        cut = _cut(path, cut_text, name)
        with pytest.raises(ValueError, match=f"training history {cut} is unreadable or incomplete: its "):
            read_log_probs([path, cut])
    # what pandas alone makes of the first: every row, the last number shorter
    wrong = pd.read_csv(tmp_path / "inside-a-number.csv")
    assert len(wrong) == 6 and wrong["log_prob"].iloc[-1] == pytest.approx(0.678)


@pytest.mark.parametrize(
    ("drop", "repeat", "named"),
    [
        ([2], [], "its 5 rows disagree with its episode count (episodes 1 to 6"),
        ([], [3], "its 7 rows disagree with its episode count"),
        ([0], [], "its 5 rows disagree with its episode count (episodes 2 to 6"),
    ],
    ids=["a-lost-row", "a-repeated-row", "the-first-row-lost"],
)
def test_a_history_whose_rows_disagree_with_its_episodes_is_refused(tmp_path, drop, repeat, named):
    path = _history(tmp_path)
    lines = path.read_text().splitlines(keepends=True)
    rows = [line for i, line in enumerate(lines[1:]) if i not in drop]
    for i in repeat:
        rows.insert(i, lines[1 + i])
    cut = _cut(path, lines[0] + "".join(rows), "gaps.csv")
    with pytest.raises(ValueError, match=re.escape(f"training history {cut} is incomplete: {named}")):
        read_log_probs([cut])


def test_a_history_of_two_runs_or_no_rows_is_refused(tmp_path):
    path = _history(tmp_path)
    text = path.read_text()
    mixed = _cut(path, text.replace("baseline,2,0,6,", "baseline,2,1,6,"), "mixed.csv")
    with pytest.raises(ValueError, match=r"mixed.csv mixes runs"):
        read_log_probs([mixed])
    header = _cut(path, text.splitlines(keepends=True)[0], "header.csv")
    with pytest.raises(ValueError, match=r"header.csv has a header and no rows"):
        read_log_probs([header])
    with pytest.raises(ValueError, match=r"empty.csv is unreadable or incomplete: it is empty"):
        read_log_probs([_cut(path, "", "empty.csv")])


def test_one_run_given_twice_is_refused_not_counted_as_two_seeds(tmp_path):
    from ikrl import figures

    path = _history(tmp_path)
    copy = _cut(path, path.read_text(), "copy.csv")
    for files in ([path, path], [path, copy]):
        with pytest.raises(ValueError, match=r"are of the same run \(variant baseline, n_joints 2, seed 0\)"):
            read_log_probs(files)
    with pytest.raises(ValueError, match=r"c.csv are of the same run"):
        figures.training_curves({"N = 2": [_curves_history(tmp_path), _curves_history(tmp_path, "c.csv")]},
                                tmp_path / "f.png", "baseline")  # fmt: skip
    assert not (tmp_path / "f.png").exists()


# ----------------------------------------------- every reader of a history: the figures, the results archive


def _curves_history(tmp_path, name: str = "history.csv", episodes: int = 6) -> Path:
    """A SAC history with what the training figures plot (running means, alpha, env steps)."""
    rows = pd.DataFrame(
        {
            "episode": range(1, episodes + 1),
            "env_steps": [20 * e for e in range(1, episodes + 1)],
            "score_per_step_mean20": [-0.5 + 0.05 * e for e in range(episodes)],
            "episode_length_mean20": [20.0 - e for e in range(episodes)],
            "alpha_loss": [0.1234567 * e for e in range(episodes)],
            "alpha": 0.2,
        }
    )
    return write_csv(sac_history(rows, "baseline", 2, 0), tmp_path / name)


def _cut_mid_row(path: Path) -> Path:
    """``path`` cut inside its last row's first number after the keys (a write that stopped there)."""
    text = path.read_text()
    last = text.splitlines(keepends=True)[-1]
    return _cut(path, text[: len(text) - len(last) + len("baseline,2,0,") + 1], f"cut_{path.name}")


def test_the_training_figures_refuse_a_history_cut_mid_row_naming_it(tmp_path):
    from ikrl import figures

    good = _curves_history(tmp_path)
    cut = _cut_mid_row(good)
    named = rf"training history {cut} is unreadable or incomplete: its last line has no newline"
    draws = {
        "training-curves": lambda out: figures.training_curves({"N = 2": [good, cut]}, out, "t"),
        "training-comparison": lambda out: figures.training_comparison({"N = 2": {"baseline": [good, cut]}}, out, "t"),
        "by env steps": lambda out: figures.training_curves({"N = 2": [good, cut]}, out, "t", x="env_steps"),
        "alpha-loss": lambda out: figures.alpha_loss([good, cut], out, "t"),
    }
    for name, draw in draws.items():
        out = tmp_path / f"{name}.png"
        with pytest.raises(ValueError, match=named):
            draw(out)
        assert not out.exists(), name
    assert figures.alpha_loss([good], tmp_path / "good.png", "t").stat().st_size > 0


def test_the_figure_command_refuses_a_history_cut_mid_row_in_one_line(tmp_path, capsys):
    from ikrl import cli

    cut = _cut_mid_row(_curves_history(tmp_path))
    out = tmp_path / "alpha.png"
    code = cli.main(["figure", "alpha-loss", "--histories", str(cut), "--title", "t", "--out", str(out)])
    error = capsys.readouterr().err
    assert code == 2 and error.count("\n") == 1 and "Traceback" not in error, error
    assert f"training history {cut} is unreadable or incomplete" in error and not out.exists()


def _evaluation(tmp_path) -> Path:
    """An evaluation file of baseline N = 2 seed 0 as evaluate-policy writes it (a 2 x 2 grid)."""
    import hashlib

    import numpy as np

    from ikrl.evaluate import Evaluation, Origin, PolarGrid, evaluation_table

    solved = np.array([True, False, True, True])
    evaluation = Evaluation(grid=PolarGrid.cell_centres(2.0, 2), solved=solved, steps=np.where(solved, 7, 400),
                            min_distance=np.array([0.05, 0.3, 0.08, 0.07]), final_distance=np.full(4, 0.31))  # fmt: skip
    origin = Origin("c", hashlib.sha256(b"policy").hexdigest(), "6 episodes", trained_episodes=6, trained_env_steps=120)
    frame = evaluation_table(evaluation, variant="baseline", n_joints=2, seed=0, source="policy",
                             segment_length=1.0, epsilon=2.0, n_time_steps=400, origin=origin)  # fmt: skip
    return write_csv(frame, tmp_path / "evaluation.csv")


def test_the_results_archive_refuses_a_history_cut_mid_row_naming_it(tmp_path):
    """per_seed.csv records the budget each history reached: a cut history would record a wrong one."""
    from ikrl import archive

    evaluation, good = _evaluation(tmp_path), _curves_history(tmp_path)
    summary = archive.per_seed_summary([evaluation], [good])
    assert (summary["episodes"].tolist(), summary["env_steps"].tolist()) == ([6], [120])
    text = good.read_text()
    lost = _cut(good, "".join(line for i, line in enumerate(text.splitlines(keepends=True)) if i != 3), "lost.csv")
    for bad, named in ((_cut_mid_row(good), "is unreadable or incomplete: its last line has no newline"),
                       (lost, "is incomplete: its 5 rows disagree with its episode count")):  # fmt: skip
        with pytest.raises(ValueError, match=rf"training history {bad} {named}"):
            archive.per_seed_summary([evaluation], [bad])


def _latent_history(tmp_path, epochs=(0, 2, 4, 5), name: str = "latent.csv") -> Path:
    """A latent model's validation history as its trainer writes it (6 epochs, val_interval 2)."""
    rows = pd.DataFrame({"epoch": list(epochs), "train_loss": 0.5, "val_loss": [0.4 - 0.01 * e for e in epochs],
                         "val_distance": [0.3 - 0.01 * e for e in epochs]})  # fmt: skip
    return write_csv(latent_history(rows, "vae", 2, "distance", 4, 0), tmp_path / name)


@pytest.mark.parametrize(
    ("epochs", "named"),
    [
        ((0, 2, 6, 8, 9), "its epochs 0, 2, 6, 8, 9 are not"),  # of 10 epochs, the row of epoch 4 lost
        ((0, 2, 2, 4, 5), "its epochs 0, 2, 2, 4, 5 are not"),  # a row repeated
        ((2, 4, 5), "its epochs 2, 4, 5 are not"),  # the first row lost
        ((0, 2, 5), "its epochs 0, 2, 5 are not"),  # the row of epoch 4 lost: the last step longer
    ],
    ids=["a-lost-row", "a-repeated-row", "the-first-row-lost", "the-row-before-the-last-lost"],
)
def test_a_latent_history_whose_epochs_are_not_the_trainers_is_refused(tmp_path, epochs, named):
    """Epoch 0, every val_interval epochs, the last: a lost row shows where it breaks that spacing (of 0, 2, 4, 5
    the row of 2 lost leaves 0, 4, 5, what val_interval 4 writes: no reader can tell those apart)."""
    from ikrl.histories import read_latent_history

    assert read_latent_history(_latent_history(tmp_path), ["val_loss"])["epoch"].tolist() == [0, 2, 4, 5]
    assert read_latent_history(_latent_history(tmp_path, (0, 3, 6), "even.csv"))["epoch"].tolist() == [0, 3, 6]
    bad = _latent_history(tmp_path, epochs, "bad.csv")
    with pytest.raises(ValueError, match=re.escape(f"training history {bad} is incomplete: {named}")):
        read_latent_history(bad)


def test_the_validation_curves_refuse_a_latent_history_cut_mid_row(tmp_path):
    from ikrl import figures
    from ikrl.histories import read_latent_history

    good = _latent_history(tmp_path)
    text = good.read_text()
    cut = _cut(good, text[: text.rindex(",")], "cut.csv")  # inside the last row's last number, no newline
    with pytest.raises(ValueError, match=f"training history {cut} is unreadable or incomplete: its last line"):
        read_latent_history(cut)
    out = tmp_path / "curves.png"
    with pytest.raises(ValueError, match=f"training history {cut} is unreadable or incomplete"):
        figures.validation_curves({"N = 2": {"latent 4": [good, cut]}}, out, "t")
    assert not out.exists()
    assert figures.validation_curves({"N = 2": {"latent 4": [good]}}, out, "t").stat().st_size > 0


def test_the_validation_curves_draw_a_panel_per_n_and_one_legend_below(tmp_path, monkeypatch):
    """A curve per latent model in each N's panel, one legend under them saying each curve's seeds."""
    from ikrl import figures

    def history(seed: int, n_joints: int) -> Path:
        rows = pd.DataFrame({"epoch": [0, 2, 4, 5], "train_loss": 0.5, "val_loss": 0.4,
                             "val_distance": [0.3 - 0.01 * seed] * 4})  # fmt: skip
        return write_csv(
            latent_history(rows, "vae", n_joints, "distance", 4, seed), tmp_path / f"{n_joints}_{seed}.csv"
        )

    drawn = []
    monkeypatch.setattr(figures, "_save", lambda fig, out: drawn.append(fig) or Path(out))
    panels = {"N = 2": {"latent 4": [history(0, 2), history(1, 2)]}, "N = 5": {"latent 4": [history(0, 5)]}}
    figures.validation_curves(panels, tmp_path / "curves.png", "validation")
    (fig,) = drawn
    assert [ax.get_title() for ax in fig.axes] == ["N = 2", "N = 5"]
    assert not any(ax.get_legend() for ax in fig.axes)
    (legend,) = fig.legends
    assert [t.get_text() for t in legend.get_texts()] == ["latent 4 (1-2 seeds)"]
    np.testing.assert_allclose(fig.axes[0].get_lines()[0].get_ydata(), 0.295)  # the mean of the two seeds
    figures.plt.close(fig)
