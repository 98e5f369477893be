"""Tests of ikrl.tables: per-run summaries from evaluation CSVs and the Table 6.1 aggregation."""

from __future__ import annotations

import hashlib
import math

import numpy as np
import pandas as pd
import pytest

from ikrl.evaluate import ORIGIN, Evaluation, Origin, PolarGrid, evaluation_table
from ikrl.tables import (
    SOLVER_VARIANTS,
    TABLE_6_1_COLUMNS,
    THESIS_TABLE_6_1,
    read_evaluations,
    table_6_1,
)
from ikrl.variants import POLICY_VARIANTS


def _origin(variant, n_joints, seed, config="c", budget="6 episodes", checkpoint=None) -> Origin:
    """Where a made-up evaluation came from: a solver trained nothing; a policy's checkpoint hash is made up
    (one per run unless ``checkpoint`` names one), trained to ``budget``."""
    if variant in SOLVER_VARIANTS:
        return Origin(config_name=config)
    episodes = int(budget.split()[0])
    digest = hashlib.sha256(f"{checkpoint or (variant, n_joints, seed)}".encode()).hexdigest()
    return Origin(config, digest, budget, trained_episodes=episodes, trained_env_steps=20 * episodes)


def _evaluation_frame(variant, n_joints, seed, solved, min_distance, **origin):
    """A per-target table as the CLI writes it (ikrl.evaluate.evaluation_table); ``origin``: ``_origin``'s."""
    size = math.isqrt(len(solved))
    assert size * size == len(solved)
    solved = np.asarray(solved, dtype=bool)
    min_distance = np.asarray(min_distance, dtype=float)
    evaluation = Evaluation(
        grid=PolarGrid.cell_centres(float(n_joints), size),
        solved=solved,
        steps=np.where(solved, 7, 400),
        min_distance=min_distance,
        final_distance=min_distance + 0.01,
    )
    source = "solver" if variant in SOLVER_VARIANTS else "policy"
    return evaluation_table(evaluation, variant=variant, n_joints=n_joints, seed=seed, source=source,
                            segment_length=1.0, epsilon=2.0, n_time_steps=400,
                            origin=_origin(variant, n_joints, seed, **origin))  # fmt: skip
    # epsilon 2: every hand-picked distance of a solved target lies within it, as a real run's must


def _write(tmp_path, name, frame):
    path = tmp_path / name
    frame.to_csv(path, index=False)
    return path


# Two seeds of baseline N = 2 on a 2 x 2 grid, numbers chosen for hand computation.
SEED0 = ([True, False, True, True], [0.05, 0.30, 0.08, 0.07])  # solved 0.75, distance 0.125
SEED1 = ([True, False, False, True], [0.04, 0.50, 0.20, 0.06])  # solved 0.50, distance 0.200


@pytest.fixture
def two_seed_paths(tmp_path):
    return [
        _write(tmp_path, "baseline_2_0.csv", _evaluation_frame("baseline", 2, 0, *SEED0)),
        _write(tmp_path, "baseline_2_1.csv", _evaluation_frame("baseline", 2, 1, *SEED1)),
    ]


# --------------------------------------------------------------------------- read_evaluations


def test_read_evaluations_per_run(two_seed_paths):
    runs = read_evaluations(two_seed_paths)
    assert len(runs) == 2
    assert {"variant", "n_joints", "seed", "solved_ratio", "min_distance", "path"} <= set(runs)
    by_seed = runs.set_index("seed")
    assert by_seed.loc[0, "solved_ratio"] == pytest.approx(0.75)
    assert by_seed.loc[0, "min_distance"] == pytest.approx(0.125)
    assert by_seed.loc[1, "solved_ratio"] == pytest.approx(0.50)
    assert by_seed.loc[1, "min_distance"] == pytest.approx(0.20)
    assert (runs["variant"] == "baseline").all() and (runs["n_joints"] == 2).all()
    assert by_seed.loc[1, "path"] == str(two_seed_paths[1])


def test_read_evaluations_uses_file_contents_not_names(tmp_path):
    # The file name claims another run; the columns win.
    path = _write(tmp_path, "latent_4_N10_seed9.csv", _evaluation_frame("ccd", 5, 3, [True] * 4, [0.01] * 4))
    runs = read_evaluations([path])
    assert runs.loc[0, ["variant", "n_joints", "seed"]].tolist() == ["ccd", 5, 3]
    assert runs.loc[0, "solved_ratio"] == 1.0


def test_read_evaluations_accepts_integer_solved_column(tmp_path):
    frame = _evaluation_frame("baseline", 2, 0, *SEED0)
    frame["solved"] = frame["solved"].astype(int)
    runs = read_evaluations([_write(tmp_path, "a.csv", frame)])
    assert runs.loc[0, "solved_ratio"] == pytest.approx(0.75)


def test_duplicated_run_raises(tmp_path):
    a = _write(tmp_path, "a.csv", _evaluation_frame("baseline", 2, 0, *SEED0))
    b = _write(tmp_path, "b.csv", _evaluation_frame("baseline", 2, 0, *SEED1))
    with pytest.raises(ValueError, match="same run") as info:
        read_evaluations([a, b])
    assert "a.csv" in str(info.value) and "b.csv" in str(info.value)


def test_same_file_twice_raises(two_seed_paths):
    with pytest.raises(ValueError):
        read_evaluations([two_seed_paths[0], two_seed_paths[0]])


@pytest.mark.parametrize("column", ["seed", "n_joints", "variant"])
def test_file_mixing_two_runs_raises(tmp_path, column):
    frame = _evaluation_frame("baseline", 2, 0, *SEED0)
    frame.loc[3, column] = {"seed": 1, "n_joints": 5, "variant": "latent_2"}[column]
    path = _write(tmp_path, "mixed.csv", frame)
    with pytest.raises(ValueError, match="mixes runs") as info:
        read_evaluations([path])
    assert "mixed.csv" in str(info.value)


@pytest.mark.parametrize("column", ["variant", "n_joints", "seed", "solved", "min_distance"])
def test_missing_column_raises_naming_the_file(tmp_path, column):
    frame = _evaluation_frame("baseline", 2, 0, *SEED0).drop(columns=[column])
    path = _write(tmp_path, "lacking.csv", frame)
    with pytest.raises(ValueError, match=r"lacking.csv"):
        read_evaluations([path])


def test_header_only_file_raises(tmp_path):
    frame = _evaluation_frame("baseline", 2, 0, *SEED0).iloc[:0]
    path = _write(tmp_path, "header.csv", frame)
    with pytest.raises(ValueError, match=r"header.csv .* it has a header and no rows"):
        read_evaluations([path])


@pytest.mark.parametrize(
    "content",
    [
        b"",  # empty file
        b"\x00\xff\xfe garbage \x89PNG\r\n\x1a\n\x00\x00",  # binary junk
        b"variant,n_joints,seed,solved,min_distance\nbaseline,2,0,True,0.1,9,9,9\n",  # too many fields
        b"variant,n_joints,seed,solved,min_di",  # cut inside the header
    ],
    ids=["empty", "binary", "extra-fields", "cut-header"],
)
def test_garbled_file_raises_naming_the_file(tmp_path, content):
    path = tmp_path / "garbled.csv"
    path.write_bytes(content)
    with pytest.raises(ValueError, match=r"garbled.csv"):
        read_evaluations([path])


def test_missing_file_raises_naming_the_file(tmp_path):
    with pytest.raises(ValueError, match=r"nowhere.csv"):
        read_evaluations([tmp_path / "nowhere.csv"])


# Solved targets (every other one) within epsilon, the others farther away.
TRUNCATION_DISTANCES = np.where(np.arange(16) % 2 == 0, 0.05, np.linspace(0.05, 1.5, 16))


def _truncated_copy(tmp_path, keep_rows, partial=None):
    """A 4 x 4 evaluation file cut after ``keep_rows`` complete rows (plus a partial row).

    ``partial`` cuts the next row: "fields:k" keeps its first k fields (and the comma after
    them), "half" keeps half of its characters.
    """
    text = _evaluation_frame("baseline", 2, 0, [True, False] * 8, TRUNCATION_DISTANCES).to_csv(index=False)
    lines = text.splitlines(keepends=True)
    cut = "".join(lines[: 1 + keep_rows])
    if partial is not None:
        row = lines[1 + keep_rows]
        if partial == "half":
            cut += row[: len(row) // 2]
        else:
            k = int(partial.split(":")[1])
            cut += ",".join(row.split(",")[:k]) + ","
    path = tmp_path / "truncated.csv"
    path.write_text(cut)
    return path


@pytest.mark.parametrize(
    ("keep_rows", "partial"),
    [(15, None), (10, None), (5, None), (13, "fields:6"), (14, "half")],
)
def test_truncated_file_raises_naming_the_file(tmp_path, keep_rows, partial):
    # The surviving rows do not form a full grid.
    path = _truncated_copy(tmp_path, keep_rows, partial)
    with pytest.raises(ValueError, match=r"truncated.csv"):
        read_evaluations([path])


@pytest.mark.parametrize("keep_rows", [1, 2, 4, 8])
def test_file_truncated_at_ring_boundary_raises(tmp_path, keep_rows):
    path = _truncated_copy(tmp_path, keep_rows)
    with pytest.raises(ValueError, match=r"truncated.csv"):
        read_evaluations([path])


@pytest.mark.filterwarnings("ignore:invalid value encountered in cast:RuntimeWarning")
@pytest.mark.parametrize(
    ("keep_rows", "partial"),
    [
        (15, "fields:12"),  # last row loses min_distance and final_distance
        (15, "fields:13"),  # last row loses final_distance only
        (7, "half"),  # second ring's last row cut inside max_radius: a "full" 2 x 4 grid
    ],
)
def test_file_truncated_mid_row_raises(tmp_path, keep_rows, partial):
    path = _truncated_copy(tmp_path, keep_rows, partial)
    with pytest.raises(ValueError, match=r"truncated.csv"):
        read_evaluations([path])


@pytest.mark.parametrize("cut", [1, 3, 8])
def test_file_cut_inside_its_last_number_raises(tmp_path, cut):
    # "...,0.0512345\n" cut to "...,0.05": every row parses, the grid is full, but the last number is another
    path = _truncated_copy(tmp_path, 16)
    path.write_text(path.read_text()[:-cut])
    with pytest.raises(ValueError, match=r"truncated.csv .*no newline at its end: the file was cut short"):
        read_evaluations([path])


def test_file_with_a_short_last_row_raises_naming_the_line(tmp_path):
    path = _truncated_copy(tmp_path, 15, "fields:13")
    path.write_text(path.read_text() + "\n")  # the newline back: only the field count tells
    with pytest.raises(ValueError, match=r"truncated.csv .*its line 17 has 14 fields, its header 23: cut short"):
        read_evaluations([path])


def test_truncated_summary_would_be_wrong(tmp_path):
    # Documents why the truncation checks above matter: the intact file gives 0.5 / the mean distance.
    intact = _truncated_copy(tmp_path, 16)
    runs = read_evaluations([intact])
    assert runs.loc[0, "solved_ratio"] == pytest.approx(0.5)
    assert runs.loc[0, "min_distance"] == pytest.approx(TRUNCATION_DISTANCES.mean())


# --------------------------------------------------------------------------- origin


def test_evaluations_of_two_configs_are_refused_naming_two_files_and_the_configs(tmp_path):
    # the symptom: two configs' evaluations (2 and 6 training episodes) averaged into one row of 2 seeds
    a = _write(tmp_path, "a.csv", _evaluation_frame("baseline", 2, 0, *SEED0, config="two", budget="2 episodes"))
    b = _write(tmp_path, "b.csv", _evaluation_frame("baseline", 2, 1, *SEED1, config="six", budget="6 episodes"))
    with pytest.raises(ValueError, match=r"a.csv and .*b.csv were made for different configs \(config_name: 'two' vs "
                       r"'six'\)"):  # fmt: skip
        read_evaluations([a, b])
    # a solver's evaluation belongs to a config too
    ccd = _write(tmp_path, "ccd.csv", _evaluation_frame("ccd", 2, 0, *SEED0, config="six"))
    with pytest.raises(ValueError, match="different configs"):
        read_evaluations([a, ccd])


def test_one_row_of_two_training_budgets_is_refused_other_rows_may_differ(tmp_path):
    a = _write(tmp_path, "a.csv", _evaluation_frame("baseline", 2, 0, *SEED0, budget="2 episodes"))
    b = _write(tmp_path, "b.csv", _evaluation_frame("baseline", 2, 1, *SEED1, budget="6 episodes"))
    with pytest.raises(ValueError, match=r"a.csv and .*b.csv of baseline N = 2 were trained to different budgets "
                       r"\(training_budget: '2 episodes' vs '6 episodes'\)"):  # fmt: skip
        read_evaluations([a, b])
    # another N (sac.by_n_joints) or variant may train to another budget: rows are compared, not the table
    other = _write(tmp_path, "n5.csv", _evaluation_frame("baseline", 5, 0, [True] * 4, [0.1] * 4, budget="9 episodes"))
    runs = read_evaluations([a, other])
    assert runs["training_budget"].tolist() == ["2 episodes", "9 episodes"] and set(ORIGIN) <= set(runs)


def test_one_checkpoint_evaluated_as_two_seeds_is_refused(tmp_path):
    a = _write(tmp_path, "a.csv", _evaluation_frame("baseline", 2, 0, *SEED0, checkpoint="p.pt"))
    b = _write(tmp_path, "b.csv", _evaluation_frame("baseline", 2, 1, *SEED1, checkpoint="p.pt"))
    with pytest.raises(ValueError, match=r"a.csv and .*b.csv evaluate the same checkpoint .* seed 0 and baseline N = 2 "
                       "seed 1"):  # fmt: skip
        read_evaluations([a, b])


@pytest.mark.parametrize(
    ("change", "named"),
    [
        ({"drop": list(ORIGIN)}, "missing the origin columns .*rerun its evaluation"),
        ({"drop": ["checkpoint_sha256"]}, r"missing the origin columns \['checkpoint_sha256'\]"),
        ({"checkpoint_sha256": "abc"}, "'checkpoint_sha256' is not a SHA-256 in hex, got 'abc'"),
        ({"config_name": np.nan}, "column 'config_name' is empty"),
        ({"trained_episodes": 0}, "a policy trained for 0 episodes and 120 env steps is impossible"),
        ({"trained_env_steps": -1}, "'trained_env_steps' must be an integer >= 0, got -1"),
    ],
    ids=["older-file", "no-hash", "bad-hash", "no-config", "untrained", "negative-steps"],
)
def test_an_evaluation_without_a_possible_origin_is_refused(tmp_path, change, named):
    frame = _evaluation_frame("baseline", 2, 0, *SEED0)
    frame = frame.drop(columns=change.pop("drop", [])).assign(**change)
    with pytest.raises(ValueError, match=f"odd.csv .*{named}"):
        read_evaluations([_write(tmp_path, "odd.csv", frame)])


def test_a_solver_evaluation_records_no_checkpoint(tmp_path):
    frame = _evaluation_frame("ccd", 2, 0, *SEED0)
    assert frame[list(ORIGIN)].iloc[0].tolist() == ["c", "-", "-", 0, 0]
    path = _write(tmp_path, "ccd.csv", frame.assign(trained_episodes=5))
    with pytest.raises(ValueError, match=r"ccd.csv .*a solver's evaluation records a checkpoint or training"):
        read_evaluations([path])


def test_text_columns_stay_text(tmp_path):
    # a config named "2024" and a hash of digits are names, not numbers: read back as written
    frame = _evaluation_frame("baseline", 2, 0, *SEED0, config="2024").assign(checkpoint_sha256="1" * 64)
    runs = read_evaluations([_write(tmp_path, "digits.csv", frame)])
    assert runs.loc[0, "config_name"] == "2024" and runs.loc[0, "checkpoint_sha256"] == "1" * 64


# --------------------------------------------------------------------------- table_6_1


def test_table_two_seeds_by_hand(two_seed_paths):
    table = table_6_1(read_evaluations(two_seed_paths), "thesis")
    assert tuple(table.columns) == TABLE_6_1_COLUMNS
    assert len(table) == 1
    row = table.iloc[0]
    assert row["variant"] == "baseline" and row["n_joints"] == 2 and row["n_seeds"] == 2
    assert row["config"] == "thesis"
    assert row["solved_ratio_mean"] == pytest.approx(0.625)
    assert row["solved_ratio_std"] == pytest.approx(0.25 / math.sqrt(2))  # |0.75 - 0.5| / sqrt(2), ddof 1
    assert row["min_distance_mean"] == pytest.approx(0.1625)
    assert row["min_distance_std"] == pytest.approx(0.075 / math.sqrt(2))
    # Bootstrap means of two values: the smaller, the mean or the larger, with probabilities
    # 1/4, 1/2, 1/4, so the 95 % interval spans the two values.
    assert (row["solved_ratio_ci_low"], row["solved_ratio_ci_high"]) == pytest.approx((0.5, 0.75))
    assert (row["min_distance_ci_low"], row["min_distance_ci_high"]) == pytest.approx((0.125, 0.2))
    # The thesis's Table 6.1 value for baseline, N = 2.
    assert (row["thesis_solved_ratio"], row["thesis_min_distance"]) == (0.73, 0.09)
    # The seeds solved 0.5 and 0.75: the thesis's 0.73 lies within their range.
    assert (row["solved_ratio_min"], row["solved_ratio_max"]) == (0.5, 0.75)
    assert row["thesis_within_seed_range"] == True  # noqa: E712  (numpy or Python bool)


def test_markdown_of_the_table(two_seed_paths):
    from ikrl.tables import table_6_1_markdown

    text = table_6_1_markdown(table_6_1(read_evaluations(two_seed_paths), "thesis"))
    assert (
        text.splitlines()[2] == "| baseline | 2 | 2 | 0.62 ± 0.18 [0.50, 0.75] | 0.50-0.75 | 0.16 | 0.73 / 0.09 | yes |"
    )


def test_table_one_seed_has_nan_std_and_collapsed_ci():
    runs = pd.DataFrame(
        [{"variant": "latent_4", "n_joints": 10, "seed": 0, "solved_ratio": 0.4, "min_distance": 0.6, "path": "x"}]
    )
    row = table_6_1(runs, "cfg").iloc[0]
    assert row["n_seeds"] == 1
    assert math.isnan(row["solved_ratio_std"]) and math.isnan(row["min_distance_std"])
    assert row["solved_ratio_ci_low"] == row["solved_ratio_ci_high"] == pytest.approx(0.4)
    assert (row["thesis_solved_ratio"], row["thesis_min_distance"]) == (0.54, 0.50)
    assert row["thesis_within_seed_range"] == False  # noqa: E712  (0.4 alone, thesis 0.54)


def test_a_variant_the_thesis_did_not_run_has_no_thesis_comparison():
    runs = pd.DataFrame(
        [
            {
                "variant": "baseline_her",
                "n_joints": 5,
                "seed": s,
                "solved_ratio": 0.9,
                "min_distance": 0.1,
                "path": str(s),
            }
            for s in (0, 1)
        ]
    )
    row = table_6_1(runs, "cfg").iloc[0]
    assert math.isnan(row["thesis_solved_ratio"]) and row["thesis_within_seed_range"] is None


def _runs(records):
    return pd.DataFrame(
        [
            {"variant": v, "n_joints": n, "seed": s, "solved_ratio": r, "min_distance": d, "path": f"{v}_{n}_{s}"}
            for v, n, s, r, d in records
        ]
    )


def test_table_rows_are_ordered_and_thesis_values_attached():
    runs = _runs(
        [
            ("ccd", 2, 0, 1.0, 0.05),
            ("super_imitation", 5, 0, 0.3, 0.3),
            ("baseline", 20, 0, 0.2, 0.9),
            ("latent_2", 15, 0, 0.1, 3.0),
            ("baseline", 5, 0, 0.8, 0.1),
            ("baseline", 5, 1, 0.9, 0.2),
            ("latent_imitation_4", 2, 0, 0.9, 0.07),
            ("baseline", 10, 0, 0.5, 0.4),
            ("fabrik", 3, 0, 1.0, 0.05),
        ]
    )
    table = table_6_1(runs, "thesis", n_resamples=500)
    keys = list(zip(table["variant"], table["n_joints"]))
    assert keys == [
        ("baseline", 5),
        ("baseline", 10),
        ("baseline", 20),
        ("latent_2", 15),
        ("latent_imitation_4", 2),
        ("super_imitation", 5),
        ("ccd", 2),
        ("fabrik", 3),
    ]
    assert table["n_seeds"].tolist() == [2, 1, 1, 1, 1, 1, 1, 1]
    expected_thesis = {
        ("baseline", 5): (0.83, 0.10),
        ("baseline", 10): (0.57, 0.32),
        ("baseline", 20): (0.30, 0.82),
        ("latent_2", 15): (0.04, 3.62),
        ("latent_imitation_4", 2): (0.85, 0.08),
        ("super_imitation", 5): (0.25, 0.34),
    }
    for _, row in table.iterrows():
        key = (row["variant"], row["n_joints"])
        if key in expected_thesis:
            assert (row["thesis_solved_ratio"], row["thesis_min_distance"]) == expected_thesis[key]
        else:  # classical solvers: not in the thesis
            assert math.isnan(row["thesis_solved_ratio"]) and math.isnan(row["thesis_min_distance"])
    assert (table["config"] == "thesis").all()
    assert table.index.tolist() == list(range(len(table)))


def test_policy_cell_without_thesis_value_is_nan():
    table = table_6_1(_runs([("latent_8", 20, 0, 0.1, 4.0)]), "ext")
    assert math.isnan(table.loc[0, "thesis_solved_ratio"]) and math.isnan(table.loc[0, "thesis_min_distance"])


def test_table_groups_by_variant_and_n(tmp_path):
    paths = [
        _write(tmp_path, f"{v}_{n}_{s}.csv", _evaluation_frame(v, n, s, solved, [d] * 4))
        for v, n, s, solved, d in [
            ("baseline", 2, 0, [True, True, False, False], 0.2),
            ("baseline", 2, 1, [True, True, True, False], 0.4),
            ("baseline", 5, 0, [True, False, False, False], 1.0),
            ("latent_4", 2, 0, [True, True, True, True], 0.05),
        ]
    ]
    table = table_6_1(read_evaluations(paths), "c", n_resamples=500).set_index(["variant", "n_joints"])
    assert table.loc[("baseline", 2), "n_seeds"] == 2
    assert table.loc[("baseline", 2), "solved_ratio_mean"] == pytest.approx(0.625)
    assert table.loc[("baseline", 2), "min_distance_mean"] == pytest.approx(0.3)
    assert table.loc[("baseline", 5), "solved_ratio_mean"] == pytest.approx(0.25)
    assert table.loc[("latent_4", 2), "min_distance_mean"] == pytest.approx(0.05)
    assert (table.loc[("latent_4", 2), "thesis_solved_ratio"], table.loc[("latent_4", 2), "thesis_min_distance"]) == (
        0.76,
        0.09,
    )


def test_table_unknown_variant_raises():
    with pytest.raises(ValueError, match="latent_16"):
        table_6_1(_runs([("baseline", 2, 0, 0.5, 0.1), ("latent_16", 2, 0, 0.5, 0.1)]), "x")


def test_table_confidence_is_passed_through():
    runs = _runs([("baseline", 2, s, r, 0.1) for s, r in enumerate([0.2, 0.4, 0.5, 0.7, 0.9])])
    narrow = table_6_1(runs, "x", confidence=0.5, n_resamples=2000).iloc[0]
    wide = table_6_1(runs, "x", confidence=0.99, n_resamples=2000).iloc[0]
    assert wide["solved_ratio_ci_low"] < narrow["solved_ratio_ci_low"] < 0.54 < narrow["solved_ratio_ci_high"]
    assert narrow["solved_ratio_ci_high"] < wide["solved_ratio_ci_high"]
    with pytest.raises(ValueError):
        table_6_1(runs, "x", confidence=1.0)


# Ten seeds' mean closest distances, skewed: at a confidence of 0.02 the percentile interval of their
# resampled means ([1.654, 1.688]) lies below their mean 1.732 (tests/test_stats.py)
SKEWED = [1.01, 0.66, 6.97, 4.53, 0.02, 0.06, 0.77, 0.53, 1.38, 1.39]


def test_table_refuses_an_interval_that_excludes_its_mean_naming_the_cell():
    runs = _runs([("baseline", 5, s, 0.5, d) for s, d in enumerate(SKEWED)])
    with pytest.raises(ValueError, match=r"baseline N = 5, min_distance: the 0.02 bootstrap interval \[1.654"
                       r"\d*, 1.688\d*\] of 10 values .*excludes their mean 1.732"):  # fmt: skip
        table_6_1(runs, "x", confidence=0.02, n_resamples=1000)
    assert table_6_1(runs, "x", confidence=0.95, n_resamples=1000).loc[0, "min_distance_ci_low"] < 1.732


# --------------------------------------------------------------------------- published values


def test_thesis_table_matches_the_digest():
    # docs/thesis.md §7, Table 6.1: a few cells spelled out, and the shape of the table.
    assert THESIS_TABLE_6_1[("baseline", 2)] == (0.73, 0.09)
    assert THESIS_TABLE_6_1[("baseline", 20)] == (0.30, 0.82)
    assert THESIS_TABLE_6_1[("latent_8", 15)] == (0.06, 4.22)
    assert THESIS_TABLE_6_1[("latent_imitation_4", 10)] == (0.45, 0.44)
    assert THESIS_TABLE_6_1[("super_distance", 5)] == (0.60, 0.20)
    assert THESIS_TABLE_6_1[("super_imitation", 10)] == (0.21, 0.71)
    counts = {variant: sum(1 for v, _ in THESIS_TABLE_6_1 if v == variant) for variant in POLICY_VARIANTS}
    counts = {variant: count for variant, count in counts.items() if count}  # ours (HER, ablations): none
    assert counts == {
        "baseline": 5,
        "latent_2": 4,
        "latent_4": 4,
        "latent_8": 4,
        "latent_imitation_4": 4,
        "super_distance": 3,
        "super_imitation": 3,
    }
    assert not any(v in SOLVER_VARIANTS for v, _ in THESIS_TABLE_6_1)
    for solved, distance in THESIS_TABLE_6_1.values():
        assert 0.0 <= solved <= 1.0 and distance > 0.0


def test_table_columns_constant():
    assert TABLE_6_1_COLUMNS[:3] == ("variant", "n_joints", "n_seeds")
    assert len(set(TABLE_6_1_COLUMNS)) == len(TABLE_6_1_COLUMNS)
    assert {"thesis_solved_ratio", "thesis_min_distance", "config"} <= set(TABLE_6_1_COLUMNS)
