"""Tests of ikrl.stats: mean / std / IQM / percentile bootstrap CI over seeds."""

from __future__ import annotations

import math
import statistics

import numpy as np
import pytest

from ikrl import stats
from ikrl.stats import IntervalExcludesMean, SeedSummary, bootstrap_ci, iqm, summarize

VALUES = [0.73, 0.81, 0.65, 0.90, 0.77]


# --------------------------------------------------------------------------- summarize


def test_summarize_mean_and_sample_std():
    summary = summarize(VALUES, n_resamples=2000)
    assert isinstance(summary, SeedSummary)
    assert summary.n == 5
    mean = sum(VALUES) / 5
    assert summary.mean == pytest.approx(mean)
    std = math.sqrt(sum((v - mean) ** 2 for v in VALUES) / 4)  # ddof = 1
    assert summary.std == pytest.approx(std)
    assert summary.std == pytest.approx(np.std(VALUES, ddof=1))
    assert summary.iqm == pytest.approx(iqm(VALUES))
    assert summary.ci_low <= summary.mean <= summary.ci_high
    assert (summary.ci_low, summary.ci_high) == bootstrap_ci(VALUES, n_resamples=2000)


def test_summarize_two_values_by_hand():
    summary = summarize([1.0, 3.0])
    assert summary.mean == 2.0
    assert summary.std == pytest.approx(math.sqrt(2.0))  # ((1-2)^2 + (3-2)^2) / 1
    # Bootstrap means of two values are 1, 2 or 3 with probabilities 1/4, 1/2, 1/4,
    # so the 2.5 % and 97.5 % quantiles are the extremes.
    assert (summary.ci_low, summary.ci_high) == (1.0, 3.0)


def test_summarize_one_seed():
    summary = summarize([0.42])
    assert summary.n == 1
    assert summary.mean == 0.42
    assert math.isnan(summary.std)
    assert summary.iqm == 0.42
    assert summary.ci_low == summary.ci_high == 0.42


def test_summarize_accepts_arrays_and_series():
    import pandas as pd

    a = summarize(np.array(VALUES), n_resamples=500)
    b = summarize(pd.Series(VALUES), n_resamples=500)
    c = summarize(tuple(VALUES), n_resamples=500)
    assert a == b == c


def test_as_dict_prefix():
    summary = summarize([1.0, 2.0, 3.0], n_resamples=500)
    d = summary.as_dict("solved_")
    assert set(d) == {"solved_n", "solved_mean", "solved_std", "solved_iqm", "solved_ci_low", "solved_ci_high"}
    assert d["solved_mean"] == 2.0 and d["solved_n"] == 3
    assert summary.as_dict()["std"] == 1.0


# --------------------------------------------------------------------------- IQM


def test_iqm_one_to_eight():
    assert iqm(range(1, 9)) == pytest.approx((3 + 4 + 5 + 6) / 4)
    assert iqm([8, 1, 7, 2, 6, 3, 5, 4]) == pytest.approx(4.5)  # order does not matter


def test_iqm_is_robust_to_one_outlier():
    values = [1, 2, 3, 4, 5, 6, 7, 1000]
    assert iqm(values) == pytest.approx(4.5)
    assert np.mean(values) > 100
    assert iqm([-1000, 2, 3, 4, 5, 6, 7, 8]) == pytest.approx(4.5)


@pytest.mark.parametrize("values", [[5.0], [1.0, 4.0], [1.0, 2.0, 10.0]])
def test_iqm_small_samples_equal_the_mean(values):
    assert iqm(values) == pytest.approx(np.mean(values))


def test_iqm_five_values_drops_one_each_end():
    assert iqm([100.0, 1.0, 2.0, 3.0, 4.0]) == pytest.approx(3.0)  # mean of 2, 3, 4


@pytest.mark.parametrize("n", [4, 5, 6, 7, 9, 10, 11, 20, 33])
def test_iqm_matches_scipy_trim_mean(n):
    scipy_stats = pytest.importorskip("scipy.stats")
    values = np.random.default_rng(n).exponential(size=n)
    assert iqm(values) == pytest.approx(scipy_stats.trim_mean(values, 0.25))


# --------------------------------------------------------------------------- bootstrap CI


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_bootstrap_ci_contains_the_mean(seed):
    values = np.random.default_rng(seed + 100).normal(0.5, 0.2, 10)
    low, high = bootstrap_ci(values, n_resamples=2000, seed=seed)
    assert low < values.mean() < high
    assert values.min() <= low and high <= values.max()


def test_bootstrap_ci_reproducible_and_seed_dependent():
    a = bootstrap_ci(VALUES, n_resamples=2000, seed=3)
    b = bootstrap_ci(VALUES, n_resamples=2000, seed=3)
    c = bootstrap_ci(VALUES, n_resamples=2000, seed=4)
    assert a == b
    assert a != c


def test_bootstrap_ci_collapses_for_identical_values():
    assert bootstrap_ci([0.3] * 7) == pytest.approx((0.3, 0.3), abs=1e-15)
    assert bootstrap_ci([2.0]) == (2.0, 2.0)


def test_bootstrap_ci_narrows_with_more_data():
    small = [0.1, 0.4, 0.6, 0.9]
    low_s, high_s = bootstrap_ci(small, n_resamples=4000)
    low_l, high_l = bootstrap_ci(small * 25, n_resamples=4000)
    # 25x the data: the standard error shrinks by sqrt(25) = 5.
    assert (high_l - low_l) < 0.4 * (high_s - low_s)


def test_bootstrap_ci_width_matches_normal_theory():
    # For a large sample the percentile CI of the mean is about mean +- z * s / sqrt(n),
    # with s the plug-in (ddof = 0) standard deviation the bootstrap resamples from.
    values = np.random.default_rng(11).normal(3.0, 2.0, 400)
    low, high = bootstrap_ci(values, confidence=0.9, n_resamples=10_000, seed=5)
    half = statistics.NormalDist().inv_cdf(0.95) * values.std() / math.sqrt(values.size)
    assert (high - low) / 2 == pytest.approx(half, rel=0.1)
    assert (low + high) / 2 == pytest.approx(values.mean(), abs=0.1 * half)


def test_bootstrap_ci_wider_for_higher_confidence():
    low80, high80 = bootstrap_ci(VALUES, confidence=0.8, n_resamples=4000)
    low99, high99 = bootstrap_ci(VALUES, confidence=0.99, n_resamples=4000)
    assert low99 <= low80 and high80 <= high99
    assert (high99 - low99) > (high80 - low80)


# --------------------------------------------------------------------------- bad input


@pytest.mark.parametrize("function", [iqm, bootstrap_ci, summarize])
@pytest.mark.parametrize("values", [[], np.array([]), [0.5, np.nan], [np.inf, 1.0], [1.0, -np.inf]])
def test_bad_values_raise(function, values):
    with pytest.raises(ValueError):
        function(values)


@pytest.mark.parametrize("confidence", [0.0, 1.0, -0.5, 1.5, 95.0])
def test_confidence_outside_unit_interval_raises(confidence):
    with pytest.raises(ValueError):
        bootstrap_ci(VALUES, confidence=confidence)
    with pytest.raises(ValueError):
        summarize(VALUES, confidence=confidence)


@pytest.mark.parametrize("n_resamples", [0, 1, 99])
def test_too_few_resamples_are_refused(n_resamples):
    """One resample gave [0.754, 0.754] around a mean of 0.568: an "interval" that misses its own mean."""
    with pytest.raises(ValueError, match=f"n_resamples must be at least 100, got {n_resamples}"):
        bootstrap_ci(VALUES, n_resamples=n_resamples)


def test_an_interval_that_excludes_its_mean_is_refused(monkeypatch):
    """The case this guards against: one resample of two seeds' distances (0.382, 0.754) drew 0.754 twice, and the
    "95 % interval" [0.754, 0.754] excluded the mean 0.568. With the minimum of resamples lifted, the interval's
    own check refuses it."""
    monkeypatch.setattr(stats, "MIN_RESAMPLES", 1)
    with pytest.raises(
        IntervalExcludesMean, match=r"interval \[0.754, 0.754\] of 2 values .* excludes their mean 0.568"
    ):
        bootstrap_ci([0.382, 0.754], n_resamples=1, seed=0)
    with pytest.raises(IntervalExcludesMean):
        summarize([0.382, 0.754], n_resamples=1, seed=0)
    assert bootstrap_ci([0.382, 0.754], n_resamples=1, seed=1) == pytest.approx(
        (0.568, 0.568)
    )  # both drawn: no refusal


def test_a_narrow_interval_of_skewed_values_that_misses_the_mean_is_refused():
    """Enough resamples, a low confidence: the central 2 % of ten skewed values' resampled means lie below
    their mean (the resampled means' median is not their mean)."""
    skewed = [1.01, 0.66, 6.97, 4.53, 0.02, 0.06, 0.77, 0.53, 1.38, 1.39]
    with pytest.raises(IntervalExcludesMean, match=r"the 0.02 bootstrap interval \[1.654\d*, 1.688\] of 10 values "
                       r"\(1000 resamples, seed 0\) excludes their mean 1.732"):  # fmt: skip
        summarize(skewed, confidence=0.02, n_resamples=1000)
    low, high = bootstrap_ci(skewed, confidence=0.95, n_resamples=1000)
    assert low < np.mean(skewed) < high


def test_intervals_of_identical_values_are_not_refused_for_rounding():
    # a resample sums the values in another order than their mean: the last bits may differ
    for values in ([0.1, 0.2, 0.3] * 3, [1e-300] * 5, [0.7] * 11, [3.3, 3.3 + 4e-16, 3.3]):
        low, high = bootstrap_ci(values, n_resamples=500)
        assert low <= high
