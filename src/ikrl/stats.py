"""Aggregation of a per-seed metric across seeds: mean, std, IQM and a bootstrap CI.

RL results over a handful of seeds are noisy; the tables report the mean with the
sample standard deviation (ddof = 1, undefined for one seed) and a 95 % percentile
bootstrap confidence interval of the mean. The interquartile mean (IQM, the mean of
the middle 50 %, as recommended by Agarwal et al., 2021, "Deep RL at the Edge of the
Statistical Precipice") is reported beside it because it is robust to one bad seed.
The bootstrap is seeded, so the same values give the same interval.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass

import numpy as np


@dataclass(frozen=True)
class SeedSummary:
    """Summary of one metric over ``n`` seeds. ``std`` is NaN for a single seed."""

    n: int
    mean: float
    std: float
    iqm: float
    ci_low: float
    ci_high: float

    def as_dict(self, prefix: str = "") -> dict[str, float]:
        return {f"{prefix}{key}": value for key, value in asdict(self).items()}


def _as_values(values) -> np.ndarray:
    array = np.asarray(values, dtype=np.float64).ravel()
    if array.size == 0:
        raise ValueError("cannot summarise an empty list of values")
    if not np.all(np.isfinite(array)):
        raise ValueError(f"values must be finite, got {array.tolist()}")
    return array


def iqm(values) -> float:
    """Interquartile mean: the mean of the values between the 25th and 75th percentile.

    Defined as in rliable: sort, drop ``floor(0.25 n)`` values from each end (for
    n < 4 nothing is dropped), average the rest.
    """
    return float(iqm_rows(_as_values(values)[np.newaxis, :])[0])


def iqm_rows(scores: np.ndarray) -> np.ndarray:
    """:func:`iqm` of each row of a 2-D array (e.g. bootstrap resamples, one a row)."""
    cut = scores.shape[1] // 4
    return np.sort(scores, axis=1)[:, cut : scores.shape[1] - cut].mean(axis=1)


class IntervalExcludesMean(ValueError):
    """A bootstrap interval that does not contain the mean it is an interval of."""


# A percentile interval from fewer resamples is not an interval (one resample gives a point that need not
# contain the mean); the config schema's stats.n_resamples has the same minimum.
MIN_RESAMPLES = 100


def check_bootstrap(confidence: float, n_resamples: int | None = None) -> None:
    """A confidence in (0, 1) and, where given, at least ``MIN_RESAMPLES`` resamples; ValueError otherwise."""
    if not 0.0 < confidence < 1.0:
        raise ValueError(f"confidence must be in (0, 1), got {confidence}")
    if n_resamples is not None and n_resamples < MIN_RESAMPLES:
        raise ValueError(f"n_resamples must be at least {MIN_RESAMPLES}, got {n_resamples}")


def percentile_interval(resampled: np.ndarray, confidence: float) -> tuple[float, float]:
    """The central ``confidence`` quantiles of resampled statistics."""
    alpha = (1.0 - confidence) / 2.0
    low, high = np.quantile(resampled, [alpha, 1.0 - alpha])
    return float(low), float(high)


def bootstrap_ci(
    values,
    confidence: float = 0.95,
    n_resamples: int = 10_000,
    seed: int = 0,
) -> tuple[float, float]:
    """Percentile bootstrap confidence interval of the mean.

    Resamples the seeds with replacement ``n_resamples`` times from a generator seeded
    by ``seed``. With a single value (or identical values) the interval collapses to it.

    An interval that excludes the values' own mean is refused (:class:`IntervalExcludesMean`): it is no
    interval of the mean. Fewer than ``MIN_RESAMPLES`` resamples can give one (one resample: a point), and so
    can a low ``confidence`` over skewed values (the central quantiles of the resampled means, not their mean).
    """
    check_bootstrap(confidence, n_resamples)
    array = _as_values(values)
    rng = np.random.default_rng(seed)
    resampled = rng.choice(array, size=(n_resamples, array.size), replace=True).mean(axis=1)
    low, high = percentile_interval(resampled, confidence)
    mean = float(array.mean())
    # a resample of the values themselves sums them in another order: its mean may differ in the last bits
    slack = 4 * array.size * np.finfo(np.float64).eps * float(np.abs(array).max())
    if not low - slack <= mean <= high + slack:
        raise IntervalExcludesMean(
            f"the {confidence:.4g} bootstrap interval [{low:.6g}, {high:.6g}] of {array.size} values "
            f"({n_resamples} resamples, seed {seed}) excludes their mean {mean:.6g}: it is no interval of the mean "
            "(a higher confidence or more resamples)"
        )
    return float(low), float(high)


def summarize(values, confidence: float = 0.95, n_resamples: int = 10_000, seed: int = 0) -> SeedSummary:
    """Mean, sample std, IQM and bootstrap CI of per-seed values."""
    array = _as_values(values)
    std = float(array.std(ddof=1)) if array.size > 1 else float("nan")
    low, high = bootstrap_ci(array, confidence, n_resamples, seed)
    return SeedSummary(n=int(array.size), mean=float(array.mean()), std=std, iqm=iqm(array), ci_low=low, ci_high=high)
