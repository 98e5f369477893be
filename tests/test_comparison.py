"""Tests of ikrl.comparison: Welch's interval per N, rliable's IQM and probability of improvement across N with
their stratified bootstrap intervals, and the tables built from per-seed rows. Expected values are worked out by
hand in the comments (t quantiles from a t table)."""

from __future__ import annotations

import numpy as np
import pandas as pd
import pytest
from scipy import stats as scipy_stats

from ikrl import comparison
from ikrl.comparison import (
    HELPS,
    HURTS,
    WITHIN_NOISE,
    across_n_comparison,
    aggregate_iqm,
    aggregate_iqm_ci,
    bootstrap_difference_ci,
    iqm_difference_ci,
    per_n_comparison,
    probability_of_improvement,
    probability_of_improvement_ci,
    verdict,
    welch_interval,
)

# t quantiles at 0.975 from a t table
T_975_DF2 = 4.302652729911275
T_975_DF4 = 2.7764451051977987

# --------------------------------------------------------------------------- Welch per N


def test_welch_interval_equal_spread_by_hand():
    # means 2 and 1; each arm's variance 1, so se = sqrt(1/3 + 1/3); df = (2/3)^2 / (2 (1/3)^2 / 2) = 4
    interval = welch_interval([1.0, 2.0, 3.0], [0.0, 1.0, 2.0])
    se = np.sqrt(2.0 / 3.0)
    assert interval.difference == pytest.approx(1.0)
    assert interval.std_error == pytest.approx(se)
    assert interval.df == pytest.approx(4.0)
    assert interval.ci_low == pytest.approx(1.0 - T_975_DF4 * se)
    assert interval.ci_high == pytest.approx(1.0 + T_975_DF4 * se)


def test_welch_interval_one_arm_without_spread_has_the_other_arms_freedoms():
    # variant mean 0.9, variance 0.01 over 3 seeds; baseline constant: se = sqrt(0.01 / 3), df = 3 - 1 = 2
    interval = welch_interval([0.8, 0.9, 1.0], [0.5, 0.5, 0.5, 0.5])
    se = np.sqrt(0.01 / 3.0)
    assert interval.difference == pytest.approx(0.4)
    assert interval.df == pytest.approx(2.0)
    assert (interval.ci_low, interval.ci_high) == pytest.approx((0.4 - T_975_DF2 * se, 0.4 + T_975_DF2 * se))


def test_welch_satterthwaite_freedoms_by_hand():
    # variant var 5/3 over 4 (share 5/12), baseline var 2 over 2 (share 1):
    # df = (17/12)^2 / ((5/12)^2 / 3 + 1^2 / 1) = (289/144) / (457/432) = 867/457
    interval = welch_interval([1.0, 2.0, 3.0, 4.0], [2.0, 4.0])
    assert interval.difference == pytest.approx(-0.5)
    assert interval.std_error == pytest.approx(np.sqrt(17.0 / 12.0))
    assert interval.df == pytest.approx(867.0 / 457.0)


def test_welch_interval_agrees_with_scipys_welch_test():
    rng = np.random.default_rng(3)
    variant, baseline = rng.uniform(0.4, 1.0, size=7), rng.uniform(0.2, 0.9, size=5)
    interval = welch_interval(variant, baseline, confidence=0.9)
    expected = scipy_stats.ttest_ind(variant, baseline, equal_var=False).confidence_interval(0.9)
    assert (interval.ci_low, interval.ci_high) == pytest.approx((expected.low, expected.high))


def test_welch_interval_without_any_spread_is_the_difference():
    interval = welch_interval([1.0, 1.0, 1.0], [0.75, 0.75])
    assert (interval.difference, interval.ci_low, interval.ci_high) == (0.25, 0.25, 0.25)
    assert np.isnan(interval.df)
    assert verdict(interval.ci_low, interval.ci_high) == HELPS
    same = welch_interval([1.0, 1.0], [1.0, 1.0])
    assert verdict(same.ci_low, same.ci_high) == WITHIN_NOISE


@pytest.mark.parametrize("variant, baseline, arm", [([0.5], [0.1, 0.2], "variant"), ([0.5, 0.6], [0.1], "baseline")])
def test_welch_interval_refuses_one_seed(variant, baseline, arm):
    with pytest.raises(ValueError, match=f"the {arm} has 1 seed"):
        welch_interval(variant, baseline)


def test_welch_interval_refuses_bad_values_and_confidence():
    with pytest.raises(ValueError, match="finite"):
        welch_interval([0.5, float("nan")], [0.1, 0.2])
    with pytest.raises(ValueError, match="confidence"):
        welch_interval([0.5, 0.6], [0.1, 0.2], confidence=1.0)


def test_verdict_follows_the_metrics_direction():
    assert verdict(0.1, 0.3) == HELPS
    assert verdict(-0.3, -0.1) == HURTS
    assert verdict(-0.1, 0.3) == WITHIN_NOISE
    assert verdict(0.0, 0.3) == WITHIN_NOISE  # an interval that reaches 0 contains it
    # a lower closest distance is better
    assert verdict(-0.3, -0.1, direction=-1) == HELPS
    assert verdict(0.1, 0.3, direction=-1) == HURTS
    with pytest.raises(ValueError, match="direction"):
        verdict(0.1, 0.3, direction=2)


# --------------------------------------------------------------------------- bootstrap of a difference


def test_bootstrap_difference_by_hand():
    # variant [0, 1] resamples to means 0, 1/2, 1 with probabilities 1/4, 1/2, 1/4; baseline [0, 0] stays 0
    assert bootstrap_difference_ci([0.0, 1.0], [0.0, 0.0]) == (0.0, 1.0)
    # the central 40 % (quantiles 0.3 and 0.7) lies inside the half of the resamples at 1/2
    assert bootstrap_difference_ci([0.0, 1.0], [0.0, 0.0], confidence=0.4) == (0.5, 0.5)
    assert bootstrap_difference_ci([1.0, 1.0], [0.25, 0.25, 0.25]) == (0.75, 0.75)


def test_bootstrap_difference_is_seeded():
    variant, baseline = [0.9, 0.7, 0.8, 0.95, 0.6], [0.5, 0.7, 0.4, 0.6, 0.65]
    first = bootstrap_difference_ci(variant, baseline, n_resamples=2000, seed=5)
    assert first == bootstrap_difference_ci(variant, baseline, n_resamples=2000, seed=5)
    assert first != bootstrap_difference_ci(variant, baseline, n_resamples=2000, seed=6)
    with pytest.raises(ValueError, match="n_resamples"):
        bootstrap_difference_ci(variant, baseline, n_resamples=10)


# --------------------------------------------------------------------------- IQM and probability of improvement

# 3 tasks x 4 runs
X = [[0.1, 0.2, 0.3, 0.4], [0.5, 0.6, 0.7, 0.8], [0.9, 1.0, 1.0, 0.0]]
Y = [[0.2, 0.2, 0.3, 0.5], [0.6, 0.6, 0.6, 0.6], [0.0, 0.0, 0.0, 0.0]]


def test_aggregate_iqm_pools_the_tasks_by_hand():
    # 12 runs: floor(12 / 4) = 3 dropped at each end of 0.0 0.1 ... 0.9 1.0 1.0, leaving 0.3 ... 0.8
    assert aggregate_iqm(X) == pytest.approx(np.mean([0.3, 0.4, 0.5, 0.6, 0.7, 0.8]))
    assert aggregate_iqm(X) == pytest.approx(scipy_stats.trim_mean(np.concatenate(X), 0.25))


def test_aggregate_iqm_rounds_a_fractional_quartile_down():
    # 10 runs: 2.5 per quarter; trim_mean drops 2 at each end (no half weights): mean of 0 1 2 3 10 20 is 6
    # (half weights on the 3rd and 8th value would give (0/2 + 1 + 2 + 3 + 10 + 20/2) / 5 = 5.2)
    scores = [[0.0, 0.0, 0.0, 1.0, 2.0], [3.0, 10.0, 20.0, 30.0, 40.0]]
    assert aggregate_iqm(scores) == pytest.approx(6.0)
    # 7 runs: one dropped at each end
    assert aggregate_iqm([[1.0, 2.0, 3.0], [4.0, 5.0, 6.0, 70.0]]) == pytest.approx(4.0)


def test_probability_of_improvement_with_ties_by_hand():
    # task 1: x = 1 beats none; x = 2 ties the two 2s; x = 3 beats both 2s, ties the 3; x = 4 beats 2, 2, 3:
    #   5 wins and 3 ties of 16 pairs -> (5 + 3/2) / 16 = 0.40625
    # task 2: x = 0.5, 0.6, 0.7, 0.8 against four 0.6: 8 wins, 4 ties -> (8 + 2) / 16 = 0.625
    # task 3: 0.9, 1.0, 1.0 beat every 0.0 and 0.0 ties them: (12 + 2) / 16 = 0.875
    task_1 = [[1.0, 2.0, 3.0, 4.0]], [[2.0, 2.0, 3.0, 5.0]]
    assert probability_of_improvement(*task_1) == pytest.approx(0.40625)
    # X's and Y's task 1 are task_1 over ten: the same wins and ties
    assert probability_of_improvement([X[0]], [Y[0]]) == pytest.approx(0.40625)
    assert probability_of_improvement(X, Y) == pytest.approx((0.40625 + 0.625 + 0.875) / 3)


def test_probability_of_improvement_of_equal_runs_is_one_half_and_it_is_antisymmetric():
    assert probability_of_improvement([[0.5, 0.5]], [[0.5, 0.5, 0.5]]) == 0.5
    assert probability_of_improvement(X, X) == pytest.approx(0.5)
    assert probability_of_improvement(X, Y) + probability_of_improvement(Y, X) == pytest.approx(1.0)


def test_probability_of_improvement_refuses_unpaired_tasks():
    with pytest.raises(ValueError, match="X has 3 tasks and Y 2"):
        probability_of_improvement(X, Y[:2])
    with pytest.raises(ValueError, match="no runs on task 1"):
        probability_of_improvement([[1.0], []], [[1.0], [1.0]])


def test_stratified_bootstrap_resamples_within_each_task():
    # each task's runs are equal, so a resample within tasks changes nothing: IQM of 0 0 0 0 1 1 1 1 is 1/2 every
    # time, and so is a probability of improvement of 1 on one task and 0 on the other; a bootstrap pooling the
    # tasks' runs would not give one value
    ones_then_zeros = [[1.0] * 4, [0.0] * 4]
    zeros_then_ones = [[0.0] * 4, [1.0] * 4]
    assert aggregate_iqm_ci(ones_then_zeros, n_resamples=500) == (0.5, 0.5)
    assert probability_of_improvement_ci(ones_then_zeros, zeros_then_ones, n_resamples=500) == (0.5, 0.5)
    assert iqm_difference_ci(ones_then_zeros, zeros_then_ones, n_resamples=500) == (0.0, 0.0)


def test_stratified_bootstrap_intervals_by_hand():
    # one task of runs 0 and 1: its resamples have IQM (the mean of 2 runs) 0, 1/2, 1 with probabilities
    # 1/4, 1/2, 1/4, and so has its probability of improvement over a single run at 1/2 (0, 1/2 or 1 of 1 pair)
    assert aggregate_iqm_ci([[0.0, 1.0]]) == (0.0, 1.0)
    assert aggregate_iqm_ci([[0.0, 1.0]], confidence=0.4) == (0.5, 0.5)
    assert probability_of_improvement_ci([[0.0, 1.0]], [[0.5]]) == (0.0, 1.0)
    assert probability_of_improvement_ci([[0.0, 1.0]], [[0.5]], confidence=0.4) == (0.5, 0.5)


def test_stratified_bootstrap_is_seeded_and_covers_its_estimates():
    for seed in (0, 1):
        low, high = aggregate_iqm_ci(X, n_resamples=2000, seed=seed)
        assert low <= aggregate_iqm(X) <= high
        low, high = probability_of_improvement_ci(X, Y, n_resamples=2000, seed=seed)
        assert low <= probability_of_improvement(X, Y) <= high
    assert aggregate_iqm_ci(X, n_resamples=2000, seed=4) == aggregate_iqm_ci(X, n_resamples=2000, seed=4)
    assert aggregate_iqm_ci(X, n_resamples=2000, seed=4) != aggregate_iqm_ci(X, n_resamples=2000, seed=5)


# --------------------------------------------------------------------------- against rliable


def test_point_estimates_agree_with_rliable():
    """rliable's own functions (if installed) on a random runs x tasks example with ties and unequal run counts."""
    metrics = pytest.importorskip("rliable.metrics", reason="rliable is not installed (pip install rliable)")
    rng = np.random.default_rng(11)
    for runs_x, runs_y, tasks in ((5, 5, 3), (10, 7, 4), (3, 6, 2)):
        # one decimal, so runs tie within and across the two
        x = np.round(rng.uniform(size=(runs_x, tasks)), 1)
        y = np.round(rng.uniform(size=(runs_y, tasks)), 1)
        assert aggregate_iqm(list(x.T)) == pytest.approx(metrics.aggregate_iqm(x))
        assert probability_of_improvement(list(x.T), list(y.T)) == pytest.approx(
            metrics.probability_of_improvement(x, y)
        )


def test_stratified_intervals_agree_with_rliables_within_resampling_noise():
    metrics = pytest.importorskip("rliable.metrics", reason="rliable is not installed (pip install rliable)")
    try:
        from rliable import library
    except Exception as error:  # rliable 1.2 pins arch < 8, whose import fails on pandas 3 (a TypeError)
        pytest.skip(f"rliable.library does not import here ({type(error).__name__}: {error})")
    rng = np.random.default_rng(12)
    x, y = rng.uniform(size=(6, 3)), rng.uniform(0.2, 1.0, size=(6, 3))
    np.random.seed(0)  # rliable's resampling draws from numpy's global generator
    _, theirs = library.get_interval_estimates(
        {"iqm": x, "poi": [x, y]},
        lambda *scores: np.array(
            [metrics.aggregate_iqm(scores[0]) if len(scores) == 1 else metrics.probability_of_improvement(*scores)]
        ),
        reps=4000,
    )
    assert aggregate_iqm_ci(list(x.T), n_resamples=4000) == pytest.approx(tuple(theirs["iqm"].ravel()), abs=0.03)
    assert probability_of_improvement_ci(list(x.T), list(y.T), n_resamples=4000) == pytest.approx(
        tuple(theirs["poi"].ravel()), abs=0.03
    )


# --------------------------------------------------------------------------- tables from per-seed rows


def per_seed(cells: dict[tuple[str, int], list[float]], metric: str = "solved_ratio") -> pd.DataFrame:
    rows = [
        {"variant": variant, "n_joints": n, "seed": seed, metric: value, "episodes": 10}
        for (variant, n), values in cells.items()
        for seed, value in enumerate(values)
    ]
    return pd.DataFrame(rows)


CELLS = {
    ("base", 2): [0.0, 1.0, 2.0],
    ("base", 5): [0.5, 0.5, 0.5, 0.5],
    ("base", 10): [0.8, 0.8],
    ("good", 2): [1.0, 2.0, 3.0],
    ("good", 5): [0.8, 0.9, 1.0],
    ("poor", 5): [0.1, 0.2, 0.3],
}


def test_per_n_comparison_rows_by_hand():
    table = per_n_comparison(per_seed(CELLS), [("good", "base"), ("poor", "base")])
    assert list(table.columns) == list(comparison.PER_N_COLUMNS)
    assert table[["variant", "n_joints"]].values.tolist() == [["good", 2], ["good", 5], ["poor", 5]]
    good_2, good_5, poor_5 = (row for _, row in table.iterrows())
    # N = 2: the equal-spread example (df 4), an interval across 0
    assert (good_2["variant_mean"], good_2["baseline_mean"], good_2["difference"]) == pytest.approx((2.0, 1.0, 1.0))
    assert good_2["ci_low"] == pytest.approx(1.0 - T_975_DF4 * np.sqrt(2.0 / 3.0))
    assert good_2["verdict"] == WITHIN_NOISE
    # N = 5: 0.9 against a constant 0.5, df 2
    assert (good_5["difference"], good_5["df"]) == pytest.approx((0.4, 2.0))
    assert good_5["ci_low"] == pytest.approx(0.4 - T_975_DF2 * np.sqrt(0.01 / 3.0))
    assert good_5["verdict"] == HELPS
    assert (good_5["variant_seeds"], good_5["baseline_seeds"]) == (3, 4)
    # N = 5: 0.2 against 0.5: 0.3 below, more than 4.30 * 0.058 = 0.25
    assert poor_5["difference"] == pytest.approx(-0.3)
    assert poor_5["verdict"] == HURTS


def test_per_n_comparison_of_distances_counts_lower_as_better():
    cells = {("base", 5): [0.5, 0.5, 0.5, 0.5], ("near", 5): [0.0, 0.1, 0.2]}
    table = per_n_comparison(per_seed(cells, "min_distance"), [("near", "base")], metric="min_distance")
    assert table["difference"].item() == pytest.approx(-0.4)
    assert table["verdict"].item() == HELPS


def test_per_n_comparison_reads_the_archives_per_seed_file(tmp_path):
    path = tmp_path / "per_seed.csv"
    per_seed(CELLS).to_csv(path, index=False)
    table = per_n_comparison(pd.read_csv(path), [("good", "base")])
    assert table["verdict"].tolist() == [WITHIN_NOISE, HELPS]


@pytest.mark.parametrize(
    "cells, pairs, metric, message",
    [
        ({**CELLS, ("good", 10): [0.9]}, [("good", "base")], "solved_ratio", "good against base at N = 10: the variant has 1 seed"),
        ({**CELLS, ("base", 10): [0.9]}, [("good", "base")], "solved_ratio", None),  # base at N = 10 unused by good
        (CELLS, [("base", "good")], "solved_ratio", "base at N = 10 has no good rows"),
        ({("x", 20): [0.1, 0.2], ("base", 10): [0.1, 0.2]}, [("x", "base")], "solved_ratio", "x at N = 20 has no base rows"),
        (CELLS, [("good", "missing")], "solved_ratio", "missing has no per-seed rows"),
        (CELLS, [("good", "good")], "solved_ratio", "good is paired with itself"),
        (CELLS, [], "solved_ratio", "no \\(variant, baseline\\) pairs"),
        (CELLS, [("good", "base")], "min_distance", "lack the column\\(s\\) min_distance"),
        (CELLS, [("good", "base")], "episodes", "unknown metric 'episodes'"),
    ],
)  # fmt: skip
def test_per_n_comparison_refusals(cells, pairs, metric, message):
    rows = per_seed(cells)
    if message is None:
        per_n_comparison(rows, pairs, metric=metric)
        return
    with pytest.raises(ValueError, match=message):
        per_n_comparison(rows, pairs, metric=metric)


def test_per_n_comparison_refuses_one_seed_of_the_baseline_naming_variant_and_n():
    cells = {("base", 10): [0.8], ("good", 10): [0.9, 1.0]}
    with pytest.raises(ValueError, match=r"^good against base at N = 10: the baseline has 1 seed") as error:
        per_n_comparison(per_seed(cells), [("good", "base")])
    assert "\n" not in str(error.value)


def test_rows_with_a_repeated_seed_or_a_missing_value_are_refused():
    rows = per_seed(CELLS)
    repeated = pd.concat([rows, rows.iloc[[0]]])
    with pytest.raises(ValueError, match="seed 0 of base at N = 2 more than once"):
        per_n_comparison(repeated, [("good", "base")])
    rows.loc[rows.index[-1], "solved_ratio"] = float("nan")
    with pytest.raises(ValueError, match="solved_ratio of poor at N = 5, seed 2 is nan"):
        per_n_comparison(rows, [("good", "base")])


def test_across_n_comparison_by_hand():
    # good against base over N = 2 and 5: good's runs 1 2 3 0.8 0.9 1.0 (6 runs, 1 dropped at each end:
    # IQM mean(0.9, 1, 1, 2) = 1.225); base's 0 1 2 0.5 0.5 0.5 0.5 (7, 1 dropped each end: mean(0.5 x4, 1) = 0.6)
    # P(good > base): N = 2, 1 2 3 against 0 1 2: 1 beats 0 and ties 1, 2 beats 0 and 1 and ties 2, 3 beats all:
    # 6 wins and 2 ties of 9 -> 7 / 9;
    # N = 5: every run above 0.5 -> 1
    table = across_n_comparison(per_seed(CELLS), [("good", "base")], n_resamples=1000)
    assert list(table.columns) == list(comparison.ACROSS_N_COLUMNS)
    row = table.iloc[0]
    assert row["n_joints"] == "2 5"
    assert (row["variant_runs"], row["baseline_runs"]) == (6, 7)
    assert row["variant_iqm"] == pytest.approx(1.225)
    assert row["baseline_iqm"] == pytest.approx(0.6)
    assert row["iqm_difference"] == pytest.approx(0.625)
    assert row["probability_of_improvement"] == pytest.approx((7.0 / 9 + 1.0) / 2)
    for name in ("variant_iqm", "baseline_iqm", "iqm_difference", "probability_of_improvement"):
        assert row[f"{name}_ci_low"] <= row[name] <= row[f"{name}_ci_high"]
    # base's N = 5 runs are all 0.5 and good's N = 5 all beat them: only N = 2 moves, so the probability of
    # improvement stays within (0 + 1) / 2 and (1 + 1) / 2
    assert 0.5 <= row["probability_of_improvement_ci_low"] <= row["probability_of_improvement_ci_high"] <= 1.0


def test_across_n_comparison_of_distances_counts_lower_as_better():
    cells = {("base", 5): [0.5, 0.6], ("base", 10): [0.7, 0.8], ("near", 5): [0.1, 0.2], ("near", 10): [0.3, 0.4]}
    row = across_n_comparison(per_seed(cells, "min_distance"), [("near", "base")], metric="min_distance").iloc[0]
    assert row["probability_of_improvement"] == 1.0
    assert (row["probability_of_improvement_ci_low"], row["probability_of_improvement_ci_high"]) == (1.0, 1.0)
    # IQMs keep the metric's units: 4 runs, one dropped at each end
    assert row["variant_iqm"] == pytest.approx(0.25) and row["baseline_iqm"] == pytest.approx(0.65)


def test_across_n_comparison_gives_a_baseline_the_same_interval_in_every_pair():
    cells = {**CELLS, ("other", 2): [0.5, 0.7, 0.1], ("other", 5): [0.2, 0.6]}
    table = across_n_comparison(per_seed(cells), [("good", "base"), ("other", "base")], n_resamples=500, seed=3)
    columns = ["baseline_iqm", "baseline_iqm_ci_low", "baseline_iqm_ci_high"]
    assert table.loc[0, columns].tolist() == table.loc[1, columns].tolist()
