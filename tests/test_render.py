"""The docs' generated tables (ikrl.render): rendered from the results archive, checked against it."""

from __future__ import annotations

import json
import re
import subprocess
from pathlib import Path

import pandas as pd
import pytest
from workflow_run import PROJECT

from ikrl import archive, cli, render
from ikrl.tables import table_6_1


def tracked_pages() -> list[str]:
    listed = subprocess.run(["git", "-C", str(PROJECT), "ls-files", "*.md"], capture_output=True, text=True)
    if listed.returncode != 0:  # not a git checkout: every page under the project
        return sorted(str(path.relative_to(PROJECT)) for path in PROJECT.rglob("*.md") if ".venv" not in path.parts)
    return listed.stdout.split()


def test_every_page_shows_what_its_data_renders_to(monkeypatch):
    monkeypatch.chdir(PROJECT)
    pages = tracked_pages()
    assert "README.md" in pages
    assert render.render_pages(pages, check=True) == {}


# A measured value as the blocks render it (a solved ratio, a distance: two decimals), typed into a results page's
# prose instead; a setting written so (Table 9.3's gamma 0.98) is not one.
TYPED_MEASUREMENT = re.compile(r"(?<!gamma )(?<![\w.])\d\.\d\d(?![\w.])")


def test_the_results_pages_type_no_measured_number_outside_their_blocks(monkeypatch):
    """What the pages report comes from their archives: outside the render blocks a results page names no
    two-decimal value (the prose points at the tables instead)."""
    monkeypatch.chdir(PROJECT)
    typed = []
    for page in sorted(Path("docs/results").glob("*.md")):
        prose = render.BLOCK.sub("", page.read_text(encoding="utf-8"))
        typed += [f"{page}: {line.strip()[:80]}" for line in prose.splitlines() if TYPED_MEASUREMENT.search(line)]
    assert typed == []


def write_archive(folder, solved: dict[tuple[str, int], list[float]]):
    """A small archive: Table 6.1 over the given per-seed solved ratios, its run.json and job times."""
    rows = [{"variant": v, "n_joints": n, "seed": s, "solved_ratio": r, "min_distance": 0.1 + r / 10}
            for (v, n), ratios in solved.items() for s, r in enumerate(ratios)]  # fmt: skip
    folder.mkdir(parents=True)
    stats = {"confidence": 0.95, "n_resamples": 200, "seed": 0}
    table_6_1(pd.DataFrame(rows), folder.name, n_resamples=200).to_csv(folder / "table_6_1.csv", index=False)
    pd.DataFrame(rows).to_csv(folder / archive.PER_SEED, index=False)
    info = {"config_name": folder.name, "commit": "0123456789abcdef", "cpu_model": "Some CPU", "cpus": 2,
            "torch": "2.13.0", "stats": stats}  # fmt: skip
    (folder / archive.RUN_INFO).write_text(json.dumps(info))
    pd.DataFrame([{"rule": "train_sac", "jobs": 2, "wall_seconds": 7200.0, "max_wall_seconds": 4000.0,
                   "cpu_seconds": 3600.0, "max_rss_mb": 500.0}]
                 ).to_csv(folder / archive.JOB_TIMES, index=False)  # fmt: skip
    return folder


def test_a_stale_block_is_named_and_rendering_fixes_it(tmp_path):
    write_archive(tmp_path / "results" / "a", {("baseline", 2): [0.9, 0.8, 0.7], ("baseline", 5): [0.5, 0.6, 0.4]})
    write_archive(tmp_path / "results" / "b", {("baseline", 2): [0.95, 0.9, 0.6], ("baseline", 5): [0.9, 0.95, 0.8]})
    page = tmp_path / "page.md"
    page.write_text(
        "# A page\n\ntext\n<!-- render: table-6-1 results/a -->\n| typed by hand | 0.99 |\n<!-- end render -->\n"
        "between\n<!-- render: compare-6-1 results/a results/b -->\n<!-- end render -->\n"
        "<!-- render: cost results/a -->\n<!-- end render -->\nend\n"
    )
    changed = render.render_pages([page], root=tmp_path, check=True)
    assert changed == {str(page): ["line 4: table-6-1 results/a", "line 8: compare-6-1 results/a results/b",
                                   "line 10: cost results/a"]}  # fmt: skip
    assert "typed by hand" in page.read_text()  # --check writes nothing
    render.render_pages([page], root=tmp_path)
    text = page.read_text()
    assert "typed by hand" not in text and text.startswith("# A page\n\ntext\n") and text.endswith("end\n")
    assert "| baseline | 2 | 3 | 0.80 ± 0.10" in text  # the mean and std of the seeds above
    # N = 2's means lie within each other's seed range, N = 5's do not
    assert "| baseline | 5 | 0.50 ± 0.10 (0.40-0.60) | 0.88 ± 0.08 (0.80-0.95) | +0.383 | **no** |" in text
    assert "1 of 2 cells within each other's seed range" in text
    assert (
        "Some CPU (2 CPUs)" in text
        and "| **all** | 2 | 7,200 | | 3,600 | |" in text
        and "1.00 CPU-hours in all" in text
    )
    assert render.render_pages([page], root=tmp_path, check=True) == {}


def test_two_archives_table_5_1_side_by_side_show_each_groups_inputs_loss_and_epoch(tmp_path):
    """compare-5-1 pairs the groups of two Table 5.1s; a group one archive lacks shows `–` on its side."""
    columns = ["kind", "n_joints", "latent_dim", "loss", "features", "seed", "epoch", "val_loss", "test_loss"]
    for name, features, rows in [
        ("raw", "raw", [("vae", 10, 4, "distance", 0, 5, 0.1634, 0.16), ("supervised", 10, None, "imitation", 0, 95, 0.1571, 0.15)]),
        ("relative", "relative", [("vae", 10, 4, "distance", 0, 1450, 0.0551, 0.05)]),
    ]:  # fmt: skip
        folder = tmp_path / "results" / name
        folder.mkdir(parents=True)
        table = pd.DataFrame([(k, n, d, loss, features, seed, epoch, val, test)
                              for k, n, d, loss, seed, epoch, val, test in rows], columns=columns)  # fmt: skip
        table.to_csv(folder / "table_5_1.csv", index=False)
    text = render.render_block("compare-5-1 results/raw results/relative", tmp_path)
    assert "| supervised | imitation | 10 | – | raw, 0.157 (95) | – |" in text
    assert "| vae | distance | 10 | 4 | raw, 0.163 (5) | relative, 0.055 (1,450) |" in text


def test_each_latent_row_is_rendered_against_its_matching_baseline(tmp_path):
    """The against-baseline block pairs latent_4 with baseline and latent_4_her_gamma0 with baseline_her_gamma0
    (the same SAC settings), at the Ns both have, with Welch's interval computed from the per-seed rows."""
    write_archive(tmp_path / "results" / "a", {
        ("baseline", 2): [0.5, 0.55, 0.6], ("baseline", 5): [0.2, 0.3, 0.4],
        ("latent_4", 2): [0.9, 0.85, 0.8], ("latent_4", 5): [0.3, 0.2, 0.4], ("latent_4", 10): [0.1, 0.2, 0.1],
        ("baseline_her_gamma0", 5): [0.9, 0.9, 1.0], ("latent_4_her_gamma0", 5): [0.5, 0.6, 0.4],
        ("dls", 5): [1.0],
    })  # fmt: skip
    page = tmp_path / "page.md"
    page.write_text("<!-- render: against-baseline results/a -->\n<!-- end render -->\n")
    render.render_pages([page], root=tmp_path)
    text = page.read_text()
    # +0.30 with Welch's interval over 3 + 3 seeds of std 0.05: +-t(0.975, 4 df) * sqrt(2 * 0.0025 / 3) = +-0.113
    assert "| latent_4 | baseline | 2 | 3 / 3 | 0.85 | 0.55 | +0.30 [+0.19, +0.41] | helps |" in text
    assert "| latent_4 | baseline | 5 | 3 / 3 | 0.30 | 0.30 | +0.00 [-0.23, +0.23] | within noise |" in text
    assert "| latent_4_her_gamma0 | baseline_her_gamma0 | 5 | 3 / 3 | 0.50 | 0.93 | -0.43" in text
    assert "| hurts |" in text
    assert "| latent_4 | baseline | 10 |" not in text  # no baseline at N = 10
    assert "| latent_4 | baseline | 2 5 | 0.59 | 0.44 |" in text  # IQM over both Ns: the middle 4 of 6 runs
    assert render.render_pages([page], root=tmp_path, check=True) == {}

    write_archive(tmp_path / "results" / "b", {("baseline", 2): [0.5, 0.6], ("latent_4", 5): [0.3, 0.2]})
    page.write_text("<!-- render: against-baseline results/b -->\n<!-- end render -->\n")
    with pytest.raises(ValueError, match="no latent or supervised row beside its matching baseline"):
        render.render_pages([page], root=tmp_path)

    # pairs given in the block: any two variants of the archive, only those
    page.write_text("<!-- render: against-baseline results/a baseline_her_gamma0:baseline -->\n<!-- end render -->\n")
    render.render_pages([page], root=tmp_path)
    text = page.read_text()
    assert "| baseline_her_gamma0 | baseline | 5 | 3 / 3 | 0.93 | 0.30 | +0.63" in text and "| latent_4 |" not in text
    page.write_text("<!-- render: against-baseline results/a latent_8:baseline -->\n<!-- end render -->\n")
    with pytest.raises(ValueError, match=r"has no rows of latent_8 \(pair 'latent_8:baseline'\)"):
        render.render_pages([page], root=tmp_path)
    page.write_text("<!-- render: table-6-1 results/a latent_4:baseline -->\n<!-- end render -->\n")
    with pytest.raises(ValueError, match="block kind 'table-6-1' takes folders only"):
        render.render_pages([page], root=tmp_path)


def test_against_baseline_names_the_pairs_a_run_in_progress_has_not_measured(tmp_path):
    """In an archive published while its run goes on (status.csv), a given pair whose variant is in the grid but
    has no rows yet, or none at a N its baseline has, is named below the table; a variant outside the grid is
    still refused, and with no pair measured the block says only that."""
    folder = write_archive(tmp_path / "results" / "a", {
        ("baseline", 5): [0.2, 0.3, 0.4], ("baseline_gamma0", 5): [0.9, 0.8, 0.85], ("baseline_her", 10): [0.5, 0.6],
    })  # fmt: skip
    status = [("sac", v, n, "", 3, 3 if (v, n) in {("baseline", 5), ("baseline_gamma0", 5), ("baseline_her", 10)}
               else 0) for v in ("baseline", "baseline_gamma0", "baseline_her", "baseline_thesis_done") for n in (5, 10)]  # fmt: skip
    pd.DataFrame([(*row, row[5] == row[4]) for row in status],
                 columns=["stage", "row", "n_joints", "latent_dim", "seeds", "measured_seeds", "measured"]
                 ).to_csv(folder / archive.STATUS, index=False)  # fmt: skip
    page = tmp_path / "page.md"
    block = "against-baseline results/a baseline_gamma0:baseline baseline_her:baseline baseline_thesis_done:baseline"
    page.write_text(f"<!-- render: {block} -->\n<!-- end render -->\n")
    render.render_pages([page], root=tmp_path)
    text = page.read_text()
    assert "| baseline_gamma0 | baseline | 5 | 3 / 3 | 0.85 | 0.30 | +0.55" in text and "| baseline_her |" not in text
    assert ("Not measured yet at a common N: `baseline_her` against `baseline`, `baseline_thesis_done` against "
            "`baseline`.") in text  # fmt: skip
    page.write_text("<!-- render: against-baseline results/a baseline_thesis_done:baseline -->\n<!-- end render -->\n")
    render.render_pages([page], root=tmp_path)
    assert "| variant |" not in page.read_text() and "`baseline_thesis_done` against `baseline`" in page.read_text()
    page.write_text("<!-- render: against-baseline results/a latent_8:baseline -->\n<!-- end render -->\n")
    with pytest.raises(ValueError, match=r"has no rows of latent_8 \(pair 'latent_8:baseline'\)"):
        render.render_pages([page], root=tmp_path)


def test_the_robustness_block_shows_each_cell_in_each_setting_table_6_1s_first(tmp_path):
    from ikrl.evaluate import ROBUSTNESS_SETTINGS

    folder = write_archive(tmp_path / "results" / "a", {("baseline", 2): [0.9, 0.7]})
    epsilons = (0.1, 0.05, 0.2, 0.1)
    rows = [{"variant": "baseline", "n_joints": 2, "seed": seed, "setting": setting, "epsilon": eps, "targets": 289,
             "solved_ratio": solved - 0.1 * i, "min_distance": 0.1}
            for seed, solved in ((0, 0.9), (1, 0.7)) for i, (setting, eps) in enumerate(zip(ROBUSTNESS_SETTINGS, epsilons))]  # fmt: skip
    pd.DataFrame(rows).to_csv(folder / "robustness.csv", index=False)
    page = tmp_path / "page.md"
    page.write_text("<!-- render: robustness results/a -->\n<!-- end render -->\n")
    render.render_pages([page], root=tmp_path)
    text = page.read_text()
    assert "| grid, ε = 0.1 | grid, ε = 0.05 | grid, ε = 0.2 | eq. 4.4 targets, random starts, ε = 0.1 |" in text
    assert "| baseline | 2 | 2 | 0.80 ± 0.14 | 0.70 ± 0.14 | 0.60 ± 0.14 | 0.50 ± 0.14 |" in text

    pd.DataFrame([{**rows[0], "setting": "a new setting"}]).to_csv(folder / "robustness.csv", index=False)
    with pytest.raises(ValueError, match=r"unknown settings \['a new setting'\]"):
        render.render_pages([page], root=tmp_path)


def test_the_analysis_blocks_show_each_cell_over_its_seeds(tmp_path):
    """myopic-gap and arm-extension: per (variant, N) file of the archive's analyses/, each column's mean ± std over
    its rows; a column a cell's file lacks (the model error of a critic without a model) is "–"."""
    folder = write_archive(tmp_path / "results" / "a", {("baseline", 2): [0.9, 0.7]})
    gap = folder / archive.ANALYSES_FOLDER / "myopic_gap"
    gap.mkdir(parents=True)
    common = {"states": 10, "action_difference": 0.1, "policy_std": 0.1, "critic_value_gap": 0.0,
              "critic_bias_at_optimum": 0.0}  # fmt: skip
    pd.DataFrame([{"seed": 0, **common, "reward_given_away": 1.0, "critic_prefers_optimum": 0.5,
                   "critic_error_at_policy": 0.2, "critic_error_at_optimum": 0.8},
                  {"seed": 1, **common, "reward_given_away": 3.0, "critic_prefers_optimum": 0.7,
                   "critic_error_at_policy": 0.4, "critic_error_at_optimum": 1.2}]).to_csv(gap / "plain_N20.csv", index=False)  # fmt: skip
    pd.DataFrame([{"seed": 0, **common, "reward_given_away": 0.5, "critic_prefers_optimum": 0.6,
                   "critic_error_at_policy": 0.1, "critic_error_at_optimum": 0.3, "model_error_at_policy": 0.25,
                   "model_error_at_optimum": 0.75}]).to_csv(gap / "learned_N20.csv", index=False)  # fmt: skip
    page = tmp_path / "page.md"
    page.write_text("<!-- render: myopic-gap results/a -->\n<!-- end render -->\n")
    render.render_pages([page], root=tmp_path)
    text = page.read_text()
    assert "| learned | 20 | 1 | 0.10 | 0.10 | 0.50 | 0.60 | 0.10 | 0.30 | 0.25 | 0.75 |" in text
    assert "| plain | 20 | 2 | 0.10 | 0.10 | 2.00 ± 1.41 | 0.60 ± 0.14 | 0.30 ± 0.14 | 1.00 ± 0.28 | – | – |" in text
    # one variant of several archives: each cell from the first that has it, named; no column that no cell has
    other = write_archive(tmp_path / "results" / "b", {("baseline", 2): [0.5]})
    (other / archive.ANALYSES_FOLDER / "myopic_gap").mkdir(parents=True)
    for cell in ("plain_N20.csv", "plain_N5.csv"):
        pd.read_csv(gap / "plain_N20.csv").assign(reward_given_away=9.0).to_csv(
            other / archive.ANALYSES_FOLDER / "myopic_gap" / cell, index=False
        )
    page.write_text("<!-- render: myopic-gap results/a results/b variants=plain -->\n<!-- end render -->\n")
    render.render_pages([page], root=tmp_path)
    rows = [line for line in page.read_text().splitlines() if line.startswith("| ")]
    assert rows[0].startswith("| variant | N | seeds | archive |") and "model error" not in rows[0]
    assert rows[1:] == ["| plain | 5 | 2 | `b` | 0.10 | 0.10 | 9.00 | 0.60 ± 0.14 | 0.30 ± 0.14 | 1.00 ± 0.28 |",
                        "| plain | 20 | 2 | `a` | 0.10 | 0.10 | 2.00 ± 1.41 | 0.60 ± 0.14 | 0.30 ± 0.14 | 1.00 ± 0.28 |"]  # fmt: skip
    for spec, message in (("myopic-gap results/a variants=nothing", "has a myopic_gap file of nothing"),
                          ("table-6-1 results/a variants=plain", "block kind 'table-6-1' takes no variants=plain")):  # fmt: skip
        page.write_text(f"<!-- render: {spec} -->\n<!-- end render -->\n")
        with pytest.raises(ValueError, match=message):
            render.render_pages([page], root=tmp_path)
    page.write_text("<!-- render: myopic-gap results/a -->\n<!-- end render -->\n")
    assert "first steps (the defaults of `analyses/myopic_gap.py`)" in text  # files without their settings
    # files with their settings: the note states them; settings that differ between cells are refused
    for name, steps in (("plain_N20.csv", 20), ("learned_N20.csv", 20)):
        rows = pd.read_csv(gap / name).assign(steps=steps, starts=17, iterations=50)
        rows.to_csv(gap / name, index=False)
    render.render_pages([page], root=tmp_path)
    assert "first 20 steps (the argmax from 17 starts, 50 Adam steps each)" in page.read_text()
    pd.read_csv(gap / "plain_N20.csv").assign(steps=5).to_csv(gap / "plain_N20.csv", index=False)
    with pytest.raises(ValueError, match="the myopic_gap files were measured with different settings"):
        render.render_pages([page], root=tmp_path)
    pd.read_csv(gap / "plain_N20.csv").assign(steps=20).to_csv(gap / "plain_N20.csv", index=False)

    page.write_text("<!-- render: arm-extension results/a -->\n<!-- end render -->\n")
    with pytest.raises(ValueError, match=r"has no analyses/arm_extension/ \(rule analyses, then publish\)"):
        render.render_pages([page], root=tmp_path)
    extension = folder / archive.ANALYSES_FOLDER / "arm_extension"
    extension.mkdir()
    pd.DataFrame([{"seed": s, "far_targets": 68, "solved": solved, "closest": 0.3, "target_r": 0.88, "closest_r": 0.86,
                   "radial_shortfall": 0.4, "off_angle_deg": 0.3} for s, solved in ((0, 0.4), (1, 0.6))]).to_csv(
        extension / "plain_N20.csv", index=False)  # fmt: skip
    render.render_pages([page], root=tmp_path)
    assert "| plain | 20 | 2 | 68 | 0.50 ± 0.14 | 0.30 | 0.88 | 0.86 | 0.40 |" in page.read_text()
    assert "for the config's episode length:" in page.read_text()  # a file without its setting
    pd.read_csv(extension / "plain_N20.csv").assign(n_time_steps=400).to_csv(extension / "plain_N20.csv", index=False)
    render.render_pages([page], root=tmp_path)
    assert "for the episode's 400 steps:" in page.read_text()

    # cells by variant, then by N as a number: N = 5 before N = 20 (the file names sort the other way)
    pd.read_csv(extension / "plain_N20.csv").to_csv(extension / "plain_N5.csv", index=False)
    render.render_pages([page], root=tmp_path)
    rows = [line.split(" | ")[1] for line in page.read_text().splitlines() if line.startswith("| plain |")]
    assert rows == ["5", "20"]


def test_the_training_block_gives_each_cells_training_success_per_tenth_over_its_seeds(tmp_path):
    """training-success: per (variant, N) of training.csv, each tenth's success mean over the seeds, the cell from
    the first archive listed that has it; check_archive refuses training of a run the archive did not evaluate."""
    first = write_archive(tmp_path / "results" / "a", {("baseline", 2): [0.9, 0.7], ("baseline_her", 2): [0.9]})
    second = write_archive(tmp_path / "results" / "b", {("baseline", 2): [0.5], ("baseline", 5): [0.5]})
    rows = lambda variant, n, seed, success: [  # noqa: E731
        {"variant": variant, "n_joints": n, "seed": seed, "tenth": t, "episodes_from": 10 * t - 9,
         "episodes_to": 10 * t, "success": success * t / 10} for t in range(1, 11)]  # fmt: skip
    pd.DataFrame(rows("baseline", 2, 0, 0.5) + rows("baseline", 2, 1, 1.0) + rows("baseline_her", 2, 0, 1.0)).to_csv(
        first / archive.TRAINING, index=False
    )
    pd.DataFrame(rows("baseline", 2, 0, 0.1) + rows("baseline", 5, 0, 0.2)).to_csv(
        second / archive.TRAINING, index=False
    )
    per_seed = pd.read_csv(first / archive.PER_SEED).reindex(columns=list(archive.PER_SEED_COLUMNS))
    per_seed.to_csv(first / archive.PER_SEED, index=False)  # the whole per-seed table, as check_archive reads it
    archive.check_archive(first)
    page = tmp_path / "page.md"
    page.write_text("<!-- render: training-success results/a results/b variants=baseline -->\n<!-- end render -->\n")
    render.render_pages([page], root=tmp_path)
    lines = [line for line in page.read_text().splitlines() if line.startswith("| ")]
    assert lines[0] == "| variant | N | seeds | archive | 1 | 2 | 3 | 4 | 5 | 6 | 7 | 8 | 9 | 10 |"
    means = " | ".join(f"{(0.5 * t / 10 + 1.0 * t / 10) / 2:.2f}" for t in range(1, 11))  # seeds 0 and 1
    assert lines[1] == f"| baseline | 2 | 2 | `a` | {means} |"
    assert lines[2].startswith("| baseline | 5 | 1 | `b` | 0.02 | 0.04 |") and len(lines) == 3

    pd.DataFrame(rows("latent_2", 2, 0, 1.0)).to_csv(first / archive.TRAINING, index=False)
    with pytest.raises(ValueError, match=r"training.csv has runs that per_seed.csv lacks: \[\('latent_2', 2, 0\)\]"):
        archive.check_archive(first)


def test_the_headline_gives_each_thesis_cell_ours_at_its_settings_and_the_best_documented(tmp_path):
    """Per cell of the thesis's Table 6.1: the thesis config's own variant (an archive of config name "thesis"), and
    the best mean over every archive given among the variants acting as that row (any SAC settings), with its
    config, budget (what all its seeds ran alike: env steps, episodes or both) and seeds; "–" where no archive has
    the cell."""
    thesis = write_archive(tmp_path / "results" / "thesis", {("baseline", 2): [0.6, 0.7], ("latent_4", 5): [0.5]})
    other = write_archive(tmp_path / "results" / "other", {("baseline_her_gamma0", 2): [0.9, 1.0],
                                                            ("latent_4_her_gamma0", 5): [0.3]})  # fmt: skip
    for folder, steps in ((thesis, [100, 120, 90]), (other, [50, 50, 50])):
        runs = pd.read_csv(folder / archive.PER_SEED)
        runs["episodes"], runs["env_steps"] = [10, 12, 10][: len(runs)], steps[: len(runs)]
        runs.to_csv(folder / archive.PER_SEED, index=False)
    page = tmp_path / "page.md"
    page.write_text("<!-- render: headline results/thesis results/other -->\n<!-- end render -->\n")
    render.render_pages([page], root=tmp_path)
    rows = {tuple(line.split(" | ")[:2]): line for line in page.read_text().splitlines() if line.startswith("| ")}
    assert rows[("| baseline", "2")].startswith("| baseline | 2 | 0.73 | 0.65 (2) | 0.95 [")
    assert rows[("| baseline", "2")].endswith("| `baseline_her_gamma0` | `other` | 50 env steps | 2 |")  # a step budget
    assert rows[("| latent_4", "5")].startswith("| latent_4 | 5 | 0.84 | 0.50 (1) | 0.50 [")
    assert rows[("| latent_4", "5")].endswith("| `latent_4` | `thesis` | 10 episodes, 90 env steps | 1 |")
    assert rows[("| baseline", "20")] == "| baseline | 20 | 0.30 | – | – | – | – | – | – |"

    # protocol=: the thesis's own rows from the first of those archives that has each (here an overlay's beside it)
    write_archive(tmp_path / "results" / "overlay", {("baseline", 2): [0.1], ("baseline", 5): [0.4, 0.6]})
    page.write_text("<!-- render: headline results/thesis results/other protocol=results/thesis,results/overlay -->\n"
                    "<!-- end render -->\n")  # fmt: skip
    render.render_pages([page], root=tmp_path)
    rows = {tuple(line.split(" | ")[:2]): line for line in page.read_text().splitlines() if line.startswith("| ")}
    assert rows[("| baseline", "2")].startswith("| baseline | 2 | 0.73 | 0.65 (2) |")  # the thesis archive's first
    assert rows[("| baseline", "5")].startswith("| baseline | 5 | 0.83 | 0.50 (2) | – |")  # the overlay's
    assert "from the first of `thesis`, `overlay` that has it" in page.read_text()

    # without the thesis config's archive the column of its own settings is left out
    page.write_text("<!-- render: headline results/other -->\n<!-- end render -->\n")
    render.render_pages([page], root=tmp_path)
    assert "Table 9.3's settings" not in page.read_text()
    assert "| baseline | 2 | 0.73 | 0.95 [" in page.read_text()


def test_the_command_fails_in_one_line_naming_the_page(tmp_path, monkeypatch, capsys):
    page = tmp_path / "page.md"
    page.write_text("x\n<!-- render: table-9-9 results/a -->\n<!-- end render -->\n")
    monkeypatch.chdir(tmp_path)
    assert cli.main(["render-docs", "--check", str(page)]) == 2
    error = capsys.readouterr().err
    assert error.count("\n") == 1
    assert f"{page}, line 2, block 'table-9-9 results/a': unknown block kind 'table-9-9'" in error
    page.write_text("x\n<!-- render: table-6-1 results/missing -->\n<!-- end render -->\n")
    with pytest.raises(ValueError, match=r"line 2, block 'table-6-1 results/missing': no .*missing/table_6_1.csv"):
        render.render_pages([page], root=tmp_path, check=True)


def test_a_table_cut_short_is_named_not_rendered(tmp_path):
    folder = write_archive(tmp_path / "results" / "a", {("baseline", 2): [0.9, 0.8, 0.7]})
    table = folder / "table_6_1.csv"
    table.write_text(table.read_text()[:-2])  # the last number shorter, and no newline
    page = tmp_path / "page.md"
    page.write_text("<!-- render: table-6-1 results/a -->\n<!-- end render -->\n")
    with pytest.raises(ValueError, match=r"table_6_1.csv is unreadable or incomplete: its last line has no newline"):
        render.render_pages([page], root=tmp_path, check=True)


def test_a_run_json_without_what_the_cost_block_shows_is_named(tmp_path):
    folder = write_archive(tmp_path / "results" / "a", {("baseline", 2): [0.9, 0.8, 0.7]})
    info = json.loads((folder / archive.RUN_INFO).read_text())
    del info["cpu_model"]
    (folder / archive.RUN_INFO).write_text(json.dumps(info))
    page = tmp_path / "page.md"
    page.write_text("<!-- render: cost results/a -->\n<!-- end render -->\n")
    with pytest.raises(ValueError, match=r"line 1, block 'cost results/a': its data lacks 'cpu_model'$"):
        render.render_pages([page], root=tmp_path, check=True)


def test_the_task_analyses_render_per_n_and_their_files_name_no_variant(tmp_path):
    """myopic-optimum and perfect-critic: a file per N (``N<n>.csv``) of the analyses of the task, each column's mean
    ± std over the seeds, the settings they ran with in the note; a file named as a policy's is refused."""
    folder = write_archive(tmp_path / "results" / "a", {("baseline", 20): [0.5, 0.6]})
    optimum, critic = (folder / archive.ANALYSES_FOLDER / name for name in ("myopic_optimum", "perfect_critic"))
    optimum.mkdir(parents=True)
    critic.mkdir()
    pd.DataFrame([{"seed": 0, "solved": 1.0, "closest": 0.03, "mean_steps": 2.1, "max_steps": 4, "solved_q1": 1.0,
                   "solved_q4": 1.0, "outer_r_after_1": 0.8, "outer_r_after_2": 0.86, "outer_r_after_3": 0.88,
                   "grid_size": 17, "epsilon": 0.1, "n_time_steps": 400, "starts": 16, "iterations": 150}]
                 ).to_csv(optimum / "N20.csv", index=False)  # fmt: skip
    pd.DataFrame([{"seed": s, "solved": v, "solved_q4": v - 0.02, "closest": 0.05, "training_success": 0.9,
                   "updates": 100000, "batch_size": 32, "lr": 5e-4, "actor_hidden": "128-128"}
                  for s, v in ((0, 0.99), (1, 1.0))]).to_csv(critic / "N20.csv", index=False)  # fmt: skip
    text = render.render_block("myopic-optimum results/a", tmp_path)
    assert text.startswith("| N | seeds | solved | outer quarter solved |")
    assert "| 20 | 1 | 1.00 | 1.00 | 0.03 | 2.10 | 4 | 0.80 | 0.86 | 0.88 |" in text
    assert "from 16 random starting actions and a = 0, 150 steps each" in text and "17 × 17 grid" in text
    text = render.render_block("perfect-critic results/a", tmp_path)
    assert "| 20 | 2 | 0.99 ± 0.01 | 0.97 ± 0.01 | 0.05 | 0.90 |" in text
    assert "([128, 128])" in text and "100,000 updates of batch 32" in text
    (critic / "N20.csv").rename(critic / "baseline_N20.csv")
    with pytest.raises(ValueError, match=r"baseline_N20.csv: not an analysis output \(N<n>.csv\)"):
        render.render_block("perfect-critic results/a", tmp_path)
    with pytest.raises(ValueError, match=r"<analysis>/N<n>.csv for myopic_optimum, perfect_critic"):
        archive.analysis_name(critic / "baseline_N20.csv")
    assert archive.analysis_name(optimum / "N20.csv") == "myopic_optimum"


def test_the_cost_block_says_what_a_resumed_jobs_times_count(tmp_path):
    folder = write_archive(tmp_path / "results" / "a", {("baseline", 2): [0.9, 0.8, 0.7]})
    assert "Both are its last attempt's" in render.cost(folder)  # an archive from before the ledger of attempts
    times = pd.read_csv(folder / archive.JOB_TIMES).assign(resumed_jobs=1, unrecorded_jobs=0)
    times.to_csv(folder / archive.JOB_TIMES, index=False)
    assert "count every attempt of a job resumed after an interruption (1 of 2 jobs)" in render.cost(folder)
    assert "lower bounds" not in render.cost(folder)
    times.assign(unrecorded_jobs=1).to_csv(folder / archive.JOB_TIMES, index=False)
    assert "1 of them resumed from attempts that kept no ledger, so their times are lower bounds." in render.cost(
        folder
    )


def test_a_page_that_does_not_exist_is_named(tmp_path, monkeypatch, capsys):
    monkeypatch.chdir(tmp_path)
    assert cli.main(["render-docs", "--check", "nowhere.md"]) == 2
    assert capsys.readouterr().err == "ikrl render-docs: error: page nowhere.md: No such file or directory\n"


def test_by_n_takes_each_cell_from_the_first_archive_that_has_it_beside_the_thesis(tmp_path):
    """``by-n VARIANT,... FOLDER...``: a row per variant over the Ns, each cell from the first archive listed that
    has it (named with its budget), under the thesis's row of the variants."""
    first = write_archive(
        tmp_path / "results" / "first", {("baseline", 2): [0.5, 0.7], ("baseline_her", 5): [0.9, 0.9]}
    )
    second = write_archive(tmp_path / "results" / "second", {("baseline", 2): [0.1, 0.1], ("baseline", 20): [0.2, 0.4]})
    for folder in (first, second):
        runs = pd.read_csv(folder / archive.PER_SEED).assign(episodes=5000, env_steps=range(4))
        runs.to_csv(folder / archive.PER_SEED, index=False)
    body = render.render_block("by-n baseline,baseline_her results/first results/second", tmp_path)
    lines = body.splitlines()
    assert lines[0] == "| variant | N = 2 | N = 5 | N = 10 | N = 15 | N = 20 | archive (budget): N |"
    assert lines[2] == "| thesis, `baseline` (one seed) | 0.73 | 0.83 | 0.57 | 0.42 | 0.30 | the thesis's Table 6.1 |"
    assert lines[3].startswith("| `baseline` | 0.60 [") and " | – | – | – | 0.30 [" in lines[3]
    assert lines[3].endswith("(2) | `first` (5,000 episodes): 2; `second` (5,000 episodes): 20 |")
    assert lines[4].startswith("| `baseline_her` | – | 0.90 [0.90, 0.90] (2) | – |")
    with pytest.raises(ValueError, match=r"unknown: nobody$"):
        render.render_block("by-n baseline,nobody results/first", tmp_path)
    with pytest.raises(ValueError, match=r"has a cell of latent_4$"):
        render.render_block("by-n latent_4 results/first results/second", tmp_path)


def test_the_cells_at_one_n_compare_every_archive_with_the_reference_at_their_cost(tmp_path):
    """``at-n N VARIANT FOLDER...``: each archive's policies at N, the difference from the first folder's VARIANT
    with its Welch interval and verdict, the budget and the CPU-hours of the population jobs."""
    base = write_archive(tmp_path / "results" / "base", {("baseline", 20): [0.5, 0.6], ("baseline", 5): [0.9, 0.9]})
    more = write_archive(tmp_path / "results" / "more", {("baseline", 20): [0.9, 0.95], ("ccd", 20): [1.0]})
    for folder, cpu in ((base, 1800.0), (more, 5400.0)):
        runs = pd.read_csv(folder / archive.PER_SEED)
        runs["episodes"] = [5000 if v != "ccd" else None for v in runs["variant"]]  # a solver trains nothing
        runs["env_steps"] = range(100, 100 + len(runs))  # an episode budget: each seed its own env steps
        runs["train_cpu_seconds"], runs["population_seeds"] = cpu, "0-1"
        runs.to_csv(folder / archive.PER_SEED, index=False)
    body = render.render_block("at-n 20 baseline results/base results/more", tmp_path)
    rows = [line for line in body.splitlines() if line.startswith("| `")]
    assert rows[0] == "| `base` | `baseline` | 2 | 0.55 ± 0.07 | 0.50-0.60 | (reference) | 5,000 episodes | 0.50 |"
    assert rows[1].startswith("| `more` | `baseline` | 2 | 0.93 ± 0.04 | 0.90-0.95 | +0.38 [")
    assert rows[1].endswith("| 5,000 episodes | 1.50 |") and len(rows) == 2  # N = 5 and the solver left out
    with pytest.raises(ValueError, match=r"has no rows of latent_4 at N = 20"):
        render.render_block("at-n 20 latent_4 results/base", tmp_path)
    with pytest.raises(ValueError, match=r"takes N, the reference variant and archive folders"):
        render.render_block("at-n twenty baseline results/base", tmp_path)
