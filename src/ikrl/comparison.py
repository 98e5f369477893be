"""A variant against its matching baseline: the statistics a results page's comparisons rest on.

``ikrl.stats`` summarises one metric over one cell's seeds (what Table 6.1 reports, no pandas); this module
compares two cells, and two rows across N, from per-seed tables (``per_seed.csv`` of a results archive, or
``ikrl.tables.read_evaluations``). It is a module of its own because it adds two-sample statistics, the
stratified bootstrap over tasks and the pandas tables built from them, none of which Table 6.1 needs.

**Per N** (a cell of 5-10 seeds against the baseline's): the difference of means, variant minus baseline, with
Welch's t interval (Welch 1947, "The generalization of 'Student's' problem when several different population
variances are involved", Biometrika 34). The pages use Welch: the two arms' variances differ (a baseline that
solves the whole grid on every seed has almost none), and at 5-10 seeds per arm Welch's t-test stays close to
its nominal false-positive rate where the bootstrap's exceeds it (Colas, Sigaud and Oudeyer 2019, "A
Hitchhiker's Guide to Statistical Comparisons of Reinforcement Learning Algorithms", who recommend Welch's
t-test at such sample sizes). Seeds of the two arms are separate training runs, so the samples are independent,
not paired.
``bootstrap_difference_ci`` (a percentile bootstrap resampling each arm on its own) is there as a check of the
Welch interval, not for the verdict.

**Across N**, as rliable defines them (Agarwal et al. 2021, "Deep RL at the Edge of the Statistical Precipice";
``rliable.metrics``), each N a task: the interquartile mean of all runs of all tasks pooled (``aggregate_iqm``:
``scipy.stats.trim_mean(scores, 0.25, axis=None)``, which drops ``floor(n / 4)`` runs at each end, so with 10
runs it averages the middle 6; no fractional weighting), and the probability of improvement P(X > Y)
(``probability_of_improvement``: per task the Mann-Whitney U statistic of X over Y divided by n * m, a tie
counting 1/2, averaged over tasks). Their intervals come from rliable's stratified bootstrap: each task's
runs resampled with replacement within that task (``StratifiedBootstrap``), the two algorithms of a
probability of improvement independently (``StratifiedIndependentBootstrap``), percentile intervals. Tasks may
have different numbers of runs here (rliable needs a runs x tasks matrix). Every resample is drawn from a
``numpy.random.Generator`` seeded by the ``seed`` argument, one spawned stream per algorithm. The IQM pools
scores of different N, which rliable does with normalised scores: the solved ratio is one (a share of the
grid); the closest distance is not, so its IQM leans on the Ns with the largest distances.

Scores are oriented by the metric: a higher solved ratio is better, a lower closest distance is
(``METRICS``); differences and IQMs keep the metric's units, verdicts and the probability of improvement mean
"better".
"""

from __future__ import annotations

from collections.abc import Iterable, Sequence
from dataclasses import dataclass
from typing import Any, cast

import numpy as np
import pandas as pd
from scipy import stats as scipy_stats

from ikrl.stats import check_bootstrap, iqm, iqm_rows, percentile_interval

# Per-seed metrics a comparison reads (per_seed.csv's and read_evaluations' columns): +1 where higher is better.
METRICS = {"solved_ratio": +1, "min_distance": -1}

HELPS, HURTS, WITHIN_NOISE = "helps", "hurts", "within noise"

PER_N_COLUMNS = (
    "variant", "baseline", "n_joints", "metric", "variant_seeds", "baseline_seeds", "variant_mean",
    "baseline_mean", "difference", "ci_low", "ci_high", "df", "verdict",
)  # fmt: skip

ACROSS_N_COLUMNS = (
    "variant", "baseline", "metric", "n_joints", "variant_runs", "baseline_runs",
    "variant_iqm", "variant_iqm_ci_low", "variant_iqm_ci_high",
    "baseline_iqm", "baseline_iqm_ci_low", "baseline_iqm_ci_high",
    "iqm_difference", "iqm_difference_ci_low", "iqm_difference_ci_high",
    "probability_of_improvement", "probability_of_improvement_ci_low", "probability_of_improvement_ci_high",
)  # fmt: skip


# --------------------------------------------------------------------------- checks


def _values(values, what: str) -> np.ndarray:
    array = np.asarray(values, dtype=np.float64).ravel()
    if not np.all(np.isfinite(array)):
        raise ValueError(f"{what} must be finite, got {array.tolist()}")
    return array


def _tasks(tasks: Sequence, what: str) -> list[np.ndarray]:
    """One 1-D array of run scores per task, each with at least one run."""
    arrays = [_values(task, f"{what}'s scores") for task in tasks]
    if not arrays:
        raise ValueError(f"{what} has no tasks")
    for index, array in enumerate(arrays):
        if array.size == 0:
            raise ValueError(f"{what} has no runs on task {index}")
    return arrays


def _streams(seed: int, count: int) -> list[np.random.Generator]:
    """Independent generators from one seed (one per algorithm resampled)."""
    return [np.random.default_rng(child) for child in np.random.SeedSequence(seed).spawn(count)]


# --------------------------------------------------------------------------- per N: two samples


@dataclass(frozen=True)
class WelchInterval:
    """Difference of means (variant minus baseline) with Welch's t interval; ``df`` is Welch-Satterthwaite's,
    NaN where both arms have no spread (the interval is then the difference itself)."""

    difference: float
    ci_low: float
    ci_high: float
    std_error: float
    df: float


def welch_interval(variant, baseline, confidence: float = 0.95) -> WelchInterval:
    """Welch's t interval of mean(variant) - mean(baseline), each arm's sample variance its own (ddof = 1).

    The standard error is sqrt(s_v^2 / n_v + s_b^2 / n_b), the degrees of freedom Welch-Satterthwaite's
    se^4 / ((s_v^2 / n_v)^2 / (n_v - 1) + (s_b^2 / n_b)^2 / (n_b - 1)). Needs at least 2 values per arm.
    """
    check_bootstrap(confidence)
    arms = {"variant": _values(variant, "variant values"), "baseline": _values(baseline, "baseline values")}
    for name, array in arms.items():
        if array.size < 2:
            raise ValueError(f"the {name} has {array.size} seed(s); a Welch interval needs at least 2 per arm")
    v, b = arms["variant"], arms["baseline"]
    difference = float(v.mean() - b.mean())
    share_v, share_b = v.var(ddof=1) / v.size, b.var(ddof=1) / b.size
    std_error = float(np.sqrt(share_v + share_b))
    if std_error == 0.0:
        # no spread in either arm: the samples' difference is all there is (a t quantile of 0 / 0 freedoms is not)
        return WelchInterval(difference, difference, difference, 0.0, float("nan"))
    df = float((share_v + share_b) ** 2 / (share_v**2 / (v.size - 1) + share_b**2 / (b.size - 1)))
    half_width = float(scipy_stats.t.ppf(0.5 + confidence / 2.0, df)) * std_error
    return WelchInterval(difference, difference - half_width, difference + half_width, std_error, df)


def bootstrap_difference_ci(
    variant, baseline, confidence: float = 0.95, n_resamples: int = 10_000, seed: int = 0
) -> tuple[float, float]:
    """Percentile bootstrap interval of mean(variant) - mean(baseline): each arm's seeds resampled with
    replacement on their own (the arms are independent runs), from generators spawned from ``seed``."""
    check_bootstrap(confidence, n_resamples)
    v, b = _values(variant, "variant values"), _values(baseline, "baseline values")
    if v.size == 0 or b.size == 0:
        raise ValueError("a bootstrap of a difference needs at least one value per arm")
    rng_v, rng_b = _streams(seed, 2)
    means_v = v[rng_v.integers(0, v.size, size=(n_resamples, v.size))].mean(axis=1)
    means_b = b[rng_b.integers(0, b.size, size=(n_resamples, b.size))].mean(axis=1)
    return percentile_interval(means_v - means_b, confidence)


def verdict(ci_low: float, ci_high: float, direction: int = +1) -> str:
    """``helps`` where the interval of the difference lies wholly on the better side of 0, ``hurts`` where it
    lies wholly on the worse side, else ``within noise``; ``direction`` +1 where higher is better, -1 where lower
    is."""
    if direction not in (+1, -1):
        raise ValueError(f"direction must be +1 or -1, got {direction}")
    low, high = sorted((direction * ci_low, direction * ci_high))
    if low > 0.0:
        return HELPS
    if high < 0.0:
        return HURTS
    return WITHIN_NOISE


# --------------------------------------------------------------------------- across N: rliable's aggregates


def aggregate_iqm(tasks: Sequence) -> float:
    """Interquartile mean of all runs of all tasks pooled (rliable's ``aggregate_iqm``): ``tasks`` holds one
    array of run scores per task."""
    return iqm(np.concatenate(_tasks(tasks, "the scores")))


def _task_improvement(x: np.ndarray, y: np.ndarray) -> np.ndarray:
    """P(X > Y) + P(X = Y) / 2 over all pairs of the last two axes' runs: x (..., n), y (..., m) -> (...)."""
    greater = x[..., :, None] > y[..., None, :]
    equal = x[..., :, None] == y[..., None, :]
    return (greater.mean(axis=(-2, -1))) + 0.5 * equal.mean(axis=(-2, -1))


def probability_of_improvement(tasks_x: Sequence, tasks_y: Sequence) -> float:
    """P(X > Y) averaged over tasks (rliable's ``probability_of_improvement``): per task the Mann-Whitney U
    of X's runs over Y's divided by n * m, i.e. the share of (x, y) pairs with x > y, a tie counting 1/2."""
    xs, ys = _tasks(tasks_x, "X"), _tasks(tasks_y, "Y")
    if len(xs) != len(ys):
        raise ValueError(f"X has {len(xs)} tasks and Y {len(ys)}; a probability of improvement pairs them")
    return float(np.mean([_task_improvement(x, y) for x, y in zip(xs, ys)]))


def _resample_within_tasks(tasks: list[np.ndarray], n_resamples: int, rng: np.random.Generator) -> list[np.ndarray]:
    """Each task's runs resampled with replacement, as many as it has: (n_resamples, runs) per task."""
    return [task[rng.integers(0, task.size, size=(n_resamples, task.size))] for task in tasks]


def aggregate_iqm_ci(
    tasks: Sequence, confidence: float = 0.95, n_resamples: int = 10_000, seed: int = 0
) -> tuple[float, float]:
    """Stratified bootstrap percentile interval of ``aggregate_iqm``: runs resampled within each task."""
    check_bootstrap(confidence, n_resamples)
    (rng,) = _streams(seed, 1)
    pooled = np.concatenate(_resample_within_tasks(_tasks(tasks, "the scores"), n_resamples, rng), axis=1)
    return percentile_interval(iqm_rows(pooled), confidence)


def iqm_difference_ci(
    tasks_x: Sequence, tasks_y: Sequence, confidence: float = 0.95, n_resamples: int = 10_000, seed: int = 0
) -> tuple[float, float]:
    """Stratified bootstrap percentile interval of aggregate_iqm(X) - aggregate_iqm(Y), X and Y resampled
    independently (as rliable's ``StratifiedIndependentBootstrap``)."""
    check_bootstrap(confidence, n_resamples)
    xs, ys = _tasks(tasks_x, "X"), _tasks(tasks_y, "Y")
    rng_x, rng_y = _streams(seed, 2)
    iqm_x = iqm_rows(np.concatenate(_resample_within_tasks(xs, n_resamples, rng_x), axis=1))
    iqm_y = iqm_rows(np.concatenate(_resample_within_tasks(ys, n_resamples, rng_y), axis=1))
    return percentile_interval(iqm_x - iqm_y, confidence)


def probability_of_improvement_ci(
    tasks_x: Sequence, tasks_y: Sequence, confidence: float = 0.95, n_resamples: int = 10_000, seed: int = 0
) -> tuple[float, float]:
    """Stratified bootstrap percentile interval of ``probability_of_improvement``: X's and Y's runs resampled
    independently within each task (rliable's ``StratifiedIndependentBootstrap``)."""
    check_bootstrap(confidence, n_resamples)
    xs, ys = _tasks(tasks_x, "X"), _tasks(tasks_y, "Y")
    if len(xs) != len(ys):
        raise ValueError(f"X has {len(xs)} tasks and Y {len(ys)}; a probability of improvement pairs them")
    rng_x, rng_y = _streams(seed, 2)
    resampled_x = _resample_within_tasks(xs, n_resamples, rng_x)
    resampled_y = _resample_within_tasks(ys, n_resamples, rng_y)
    per_task = np.stack([_task_improvement(x, y) for x, y in zip(resampled_x, resampled_y)])
    return percentile_interval(per_task.mean(axis=0), confidence)


# --------------------------------------------------------------------------- tables from per-seed rows


def _direction(metric: str) -> int:
    if metric not in METRICS:
        raise ValueError(f"unknown metric {metric!r}; one of {', '.join(METRICS)}")
    return METRICS[metric]


def _check_rows(rows: pd.DataFrame, metric: str) -> pd.DataFrame:
    missing = [column for column in ("variant", "n_joints", "seed", metric) if column not in rows.columns]
    if missing:
        raise ValueError(f"per-seed rows lack the column(s) {', '.join(missing)}")
    rows = rows[["variant", "n_joints", "seed", metric]]
    duplicated = rows.duplicated(["variant", "n_joints", "seed"], keep=False)
    if duplicated.any():
        first = rows[duplicated].iloc[0]
        raise ValueError(
            f"per-seed rows hold seed {first['seed']} of {first['variant']} at N = {first['n_joints']} more than once"
        )
    bad = ~np.isfinite(pd.to_numeric(rows[metric], errors="coerce").to_numpy(dtype=np.float64))
    if bad.any():
        first = rows[bad].iloc[0]
        raise ValueError(
            f"{metric} of {first['variant']} at N = {first['n_joints']}, seed {first['seed']} is "
            f"{first[metric]}, not a finite number"
        )
    return rows.astype({metric: np.float64})


def _check_pairs(pairs: Iterable[tuple[str, str]], rows: pd.DataFrame) -> list[tuple[str, str]]:
    checked: list[tuple[str, ...]] = [tuple(pair) for pair in pairs]
    if not checked:
        raise ValueError("no (variant, baseline) pairs to compare")
    present = set(rows["variant"])
    for pair in checked:
        if len(pair) != 2:
            raise ValueError(f"a comparison is a (variant, baseline) pair, got {pair!r}")
        variant, baseline = pair
        if variant == baseline:
            raise ValueError(f"{variant} is paired with itself")
        for name in pair:
            if name not in present:
                raise ValueError(f"{name} has no per-seed rows (rows hold {', '.join(sorted(map(str, present)))})")
    return cast(list[tuple[str, str]], checked)  # each of length 2, checked above


def _cells(rows: pd.DataFrame, variant: str, baseline: str, metric: str) -> list[tuple[int, np.ndarray, np.ndarray]]:
    """(N, variant's values, baseline's values) at each N the variant has, seeds in order; a baseline missing at
    one of them is refused."""
    cells = []
    for n_joints in sorted(rows.loc[rows["variant"] == variant, "n_joints"].unique()):
        at_n = rows[rows["n_joints"] == n_joints].sort_values("seed")
        base = at_n.loc[at_n["variant"] == baseline, metric].to_numpy()
        if base.size == 0:
            raise ValueError(f"{variant} at N = {n_joints} has no {baseline} rows at that N to compare against")
        cells.append((int(n_joints), at_n.loc[at_n["variant"] == variant, metric].to_numpy(), base))
    return cells


def per_n_comparison(
    rows: pd.DataFrame, pairs: Iterable[tuple[str, str]], metric: str = "solved_ratio", confidence: float = 0.95
) -> pd.DataFrame:
    """One row per (variant, N) of each (variant, baseline) pair: both means, the difference (variant minus
    baseline, the metric's units) with its Welch interval, and the verdict (``helps`` / ``hurts`` / ``within
    noise``: the interval excludes 0 on the better side / the worse side / contains it).

    ``rows`` are per-seed rows (``variant``, ``n_joints``, ``seed`` and ``metric``, as ``per_seed.csv`` has them);
    each pair is compared at every N of its variant, where the baseline must have rows too and each arm at least 2
    seeds.
    """
    direction = _direction(metric)
    check_bootstrap(confidence)
    rows = _check_rows(rows, metric)
    table = []
    for variant, baseline in _check_pairs(pairs, rows):
        for n_joints, v, b in _cells(rows, variant, baseline, metric):
            try:
                interval = welch_interval(v, b, confidence)
            except ValueError as error:
                raise ValueError(f"{variant} against {baseline} at N = {n_joints}: {error}") from error
            table.append(
                {
                    "variant": variant,
                    "baseline": baseline,
                    "n_joints": n_joints,
                    "metric": metric,
                    "variant_seeds": v.size,
                    "baseline_seeds": b.size,
                    "variant_mean": float(v.mean()),
                    "baseline_mean": float(b.mean()),
                    "difference": interval.difference,
                    "ci_low": interval.ci_low,
                    "ci_high": interval.ci_high,
                    "df": interval.df,
                    "verdict": verdict(interval.ci_low, interval.ci_high, direction),
                }
            )
    return pd.DataFrame(table, columns=list(PER_N_COLUMNS))


def _interval(name: str, interval: tuple[float, float]) -> dict[str, float]:
    return {f"{name}_ci_low": interval[0], f"{name}_ci_high": interval[1]}


def across_n_comparison(
    rows: pd.DataFrame,
    pairs: Iterable[tuple[str, str]],
    metric: str = "solved_ratio",
    confidence: float = 0.95,
    n_resamples: int = 10_000,
    seed: int = 0,
) -> pd.DataFrame:
    """One row per (variant, baseline) pair over the variant's Ns (each N a task): the IQM of each with its
    stratified bootstrap interval, the IQMs' difference and the probability that the variant's run beats the
    baseline's (higher solved ratio, lower distance), each with its interval; ``n_joints`` lists the tasks.

    Every interval is drawn from generators spawned from ``seed``, so a baseline's IQM interval is the same in
    every pair over the same Ns.
    """
    direction = _direction(metric)
    check_bootstrap(confidence, n_resamples)
    rows = _check_rows(rows, metric)
    table = []
    for variant, baseline in _check_pairs(pairs, rows):
        cells = _cells(rows, variant, baseline, metric)
        xs, ys = [v for _, v, _ in cells], [b for _, _, b in cells]
        oriented_x, oriented_y = [direction * v for v in xs], [direction * b for b in ys]
        settings: dict[str, Any] = {"confidence": confidence, "n_resamples": n_resamples, "seed": seed}
        table.append(
            {
                "variant": variant,
                "baseline": baseline,
                "metric": metric,
                "n_joints": " ".join(str(n) for n, _, _ in cells),
                "variant_runs": sum(v.size for v in xs),
                "baseline_runs": sum(b.size for b in ys),
                "variant_iqm": aggregate_iqm(xs),
                **_interval("variant_iqm", aggregate_iqm_ci(xs, **settings)),
                "baseline_iqm": aggregate_iqm(ys),
                **_interval("baseline_iqm", aggregate_iqm_ci(ys, **settings)),
                "iqm_difference": aggregate_iqm(xs) - aggregate_iqm(ys),
                **_interval("iqm_difference", iqm_difference_ci(xs, ys, **settings)),
                "probability_of_improvement": probability_of_improvement(oriented_x, oriented_y),
                **_interval(
                    "probability_of_improvement", probability_of_improvement_ci(oriented_x, oriented_y, **settings)
                ),
            }
        )
    return pd.DataFrame(table, columns=list(ACROSS_N_COLUMNS))
