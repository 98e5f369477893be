"""The thesis's figures, one function each, drawn from results files into PNGs.

Polar heatmaps are drawn the right way round (the thesis's code swapped the axes,
docs/thesis.md §8.8): the angle of a cell is the polar angle, its radius the distance from the
base. Unsolved cells are grey with a cross.
"""

from __future__ import annotations

import textwrap
from pathlib import Path
from typing import Any, cast

import matplotlib

matplotlib.use("Agg")  # files only; never needs a display

import matplotlib.pyplot as plt
import numpy as np
import pandas as pd
from matplotlib.colors import LogNorm
from matplotlib.projections.polar import PolarAxes
from matplotlib.ticker import FuncFormatter

from ikrl.evaluate import Evaluation, PolarGrid, read_evaluation_file
from ikrl.io import atomic_output, numpy_load_error, read_table
from ikrl.kinematics import joint_positions

DPI = 120
PANEL_WIDTH = 4.6  # inches per panel of a figure with a panel per N
MIN_PANELS_WIDTH = 7.5  # a figure of one or two panels still has room for its title and legend


def _panels_figure(n_rows: int, n_panels: int, height: float, **kwargs: Any) -> tuple[plt.Figure, np.ndarray]:
    """A figure with a panel per N, laid out by matplotlib's constrained layout (room for a legend below)."""
    width = max(PANEL_WIDTH * n_panels, MIN_PANELS_WIDTH)
    fig, axes = plt.subplots(n_rows, n_panels, figsize=(width, height), squeeze=False, layout="constrained", **kwargs)
    return fig, axes


def _suptitle(fig: plt.Figure, title: str) -> None:
    """The figure's title, wrapped to the figure's width (a long title would widen a narrow figure)."""
    fig.suptitle(textwrap.fill(title, width=max(40, int(fig.get_figwidth() * 10))))


SeedCounts = dict[str, list[int]]  # a curve's label -> its number of seeds in each panel that draws it


def _legend_below(fig: plt.Figure, axes: np.ndarray, seeds: SeedCounts) -> None:
    """One legend under the panels for every curve they draw: the labels are long, and a panel's own
    legend would cover its curves. A curve drawn with 3 seeds in one panel and 2 in another is one entry,
    "(2-3 seeds)" (``seeds``: what :func:`_mean_std_band` counted)."""
    handles: dict[str, Any] = {}
    for ax in axes.ravel():
        for handle, label in zip(*ax.get_legend_handles_labels(), strict=True):
            handles.setdefault(label, handle)
    entries = {f"{curve} ({_seeds_label(np.array(seeds[curve]))})" if seeds.get(curve) else curve: handle
               for curve, handle in handles.items()}  # fmt: skip
    longest = max((len(label) for label in entries), default=0)
    fits_two = fig.get_figwidth() * 14 >= 2 * longest  # ~14 characters an inch at font size 8
    fig.legend(handles=list(entries.values()), labels=list(entries), loc="outside lower center",
               ncol=2 if fits_two and len(entries) > 1 else 1, fontsize=8, frameon=False)  # fmt: skip


def _save(fig: plt.Figure, out: str | Path) -> Path:
    try:
        with atomic_output(out) as tmp:
            fig.savefig(tmp, dpi=DPI, bbox_inches="tight", format="png")
    finally:  # closed also when the write fails: a batch goes on holding no figure it did not save
        plt.close(fig)
    return Path(out)


def _cell_edges(centres: np.ndarray, upper: float) -> np.ndarray:
    """Edges of equally wide cells whose centres are given, from 0 to ``upper``."""
    return np.linspace(0.0, upper, centres.size + 1)


def polar_heatmap(
    grid: PolarGrid,
    values: np.ndarray,
    unsolved: np.ndarray,
    *,
    title: str,
    colorbar_label: str,
    cmap: str = "viridis",
    vmin: float | None = None,
    vmax: float | None = None,
    grey_unsolved: bool = True,
    unsolved_label: str = "unsolved",
) -> plt.Figure:
    """A polar heatmap of one value per grid cell; ``unsolved`` cells crossed, their legend entry
    ``unsolved_label`` with their count (say which runs left them unsolved when there are several).

    With ``grey_unsolved`` their value is hidden (greyed): right for "steps needed",
    which an unsolved target has none of; wrong for "closest distance", which it has.
    """
    values = np.asarray(values, dtype=float).reshape(grid.shape)
    unsolved = np.asarray(unsolved, dtype=bool).reshape(grid.shape)
    theta_edges = _cell_edges(grid.angles, 2 * np.pi)
    radius_edges = _cell_edges(grid.radii, grid.max_radius)
    fig = plt.figure(figsize=(6.4, 5.4))
    ax = cast(PolarAxes, fig.add_subplot(projection="polar"))
    shown = np.ma.masked_where(unsolved, values) if grey_unsolved else values
    mesh = ax.pcolormesh(theta_edges, radius_edges, shown, cmap=cmap, vmin=vmin, vmax=vmax, shading="flat")
    if unsolved.any():
        if grey_unsolved:
            grey = np.ma.masked_where(~unsolved, np.ones_like(values))
            ax.pcolormesh(theta_edges, radius_edges, grey, cmap="Greys", vmin=0, vmax=2, shading="flat")
        radius, angle = grid.polar
        flat = unsolved.ravel()
        ax.scatter(
            angle[flat],
            radius[flat],
            marker="x",
            color="tab:cyan",
            s=14,
            linewidths=1.0,
            label=f"{unsolved_label} ({flat.sum()} of {flat.size})",
        )
        ax.legend(loc="upper left", bbox_to_anchor=(-0.18, 1.08), fontsize=8, frameon=False)
    ax.set_ylim(0, grid.max_radius)
    ax.set_rticks(np.linspace(0, grid.max_radius, 5)[1:])
    ax.set_rlabel_position(67.5)
    ax.set_title(title, pad=18)
    fig.text(0.45, 0.02, "polar angle = target angle, radius = target distance from the base", ha="center", fontsize=9)
    fig.colorbar(mesh, ax=ax, pad=0.1, label=colorbar_label)
    return fig


SOLVER_GRID_COLUMNS = (
    *("solver", "n_joints", "budget", "radius_index", "angle_index", "radius", "angle", "max_radius"),
    *("solved", "iterations", "error"),
)


def _numbers(frame: pd.DataFrame, column: str, what: str) -> np.ndarray:
    """A column's values as floats; ValueError naming ``what`` (the file) where one is no finite number."""
    values = pd.to_numeric(frame[column], errors="coerce").to_numpy(dtype=float)
    if not np.isfinite(values).all():
        raise ValueError(f"{what}: its {column!r} column holds a non-number, NaN or infinity")
    return values


def _whole_numbers(frame: pd.DataFrame, column: str, what: str, minimum: int) -> np.ndarray:
    values = _numbers(frame, column, what)
    if not (np.array_equal(values, np.round(values)) and (values >= minimum).all()):
        raise ValueError(f"{what}: its {column!r} column holds a value that is no integer >= {minimum}")
    return values.astype(int)


def read_solver_grid(grid_file: str | Path) -> tuple[pd.DataFrame, Evaluation]:
    """A ``solve-grid`` table (``ikrl.evaluate.solve_grid``) as its writer left it, and its grid as an
    :class:`Evaluation` (steps: the iterations). Complete, one run (solver, N, budget), iterations whole
    numbers within the budget, errors finite and not negative, the cells a full polar grid; ValueError naming
    the file otherwise."""
    what = f"solve-grid table {grid_file}"
    frame = read_table(grid_file, SOLVER_GRID_COLUMNS, what="solve-grid table")
    if len(runs := frame[["solver", "n_joints", "budget"]].drop_duplicates()) > 1:
        raise ValueError(f"{what} mixes runs {runs.to_dict('records')}")
    _whole_numbers(frame, "n_joints", what, 1)
    budget = int(_whole_numbers(frame, "budget", what, 1)[0])
    if (iterations := _whole_numbers(frame, "iterations", what, 0)).max() > budget:
        raise ValueError(f"{what}: its 'iterations' column holds {iterations.max()}, beyond its budget {budget}")
    if (_numbers(frame, "error", what) < 0).any():
        raise ValueError(f"{what}: its 'error' column holds a negative value")
    try:
        evaluation = Evaluation.from_frame(
            frame.assign(steps=frame["iterations"], min_distance=frame["error"], final_distance=frame["error"])
        )
    except ValueError as error:  # the grid's cells: missing, repeated, off their centres
        raise ValueError(f"{what}: {error}") from error
    return frame, evaluation


def ccd_sweeps(grid_file: str | Path, out: str | Path) -> Path:
    """Fig. 3.12 / 6.1: CCD sweeps needed from (N, 0) to each grid target."""
    frame, evaluation = read_solver_grid(grid_file)
    n_joints = int(frame["n_joints"].iloc[0])
    budget = int(frame["budget"].iloc[0])
    fig = polar_heatmap(
        evaluation.grid,
        evaluation.steps,
        ~evaluation.solved,
        title=f"CCD sweeps to each target from ({n_joints}, 0), N = {n_joints} (budget {budget})",
        colorbar_label="CCD sweeps needed",
        vmin=0,
    )
    return _save(fig, out)


def _runs(frames: list[pd.DataFrame]) -> str:
    """What a grid map aggregates, for its title: "mean of K seeds, ", one policy's "seed S, ", or nothing
    for a solver's one (deterministic) run."""
    if len(frames) > 1:
        return f"mean of {len(frames)} seeds, "
    frame = frames[0]  # read_evaluation_file checked it has the run keys and its source
    return f"seed {int(frame['seed'].iloc[0])}, " if frame["source"].iloc[0] == "policy" else ""


def _unsolved_by(n_runs: int) -> str:
    """The legend of the crossed cells of a map over ``n_runs`` runs: the targets that no run solved."""
    return "unsolved by every seed" if n_runs > 1 else "unsolved"


def _read_cell(evaluation_files: list[str | Path]) -> list[pd.DataFrame]:
    """The evaluation files of one grid map: one (variant, N), each file a different run of one config, task
    and grid (``ikrl.tables.read_evaluations`` checks them as Table 6.1 does: a file given twice, or files of two
    configs, would otherwise be averaged as seeds)."""
    from ikrl.tables import read_evaluations

    runs = read_evaluations(evaluation_files)
    if len(cells := runs[["variant", "n_joints"]].drop_duplicates()) > 1:
        raise ValueError(
            f"a grid map draws one (variant, N); the evaluation files hold {cells.to_dict('records')}: "
            f"{', '.join(map(str, evaluation_files))}"
        )
    return [read_evaluation_file(path) for path in evaluation_files]


def min_distance(evaluation_files: list[str | Path], out: str | Path) -> Path:
    """Fig. 6.3: closest distance reached per grid target (mean over the given runs); crossed: the targets
    that no run solved."""
    frames = _read_cell(evaluation_files)
    evaluations = [Evaluation.from_frame(frame) for frame in frames]
    variant, n_joints = frames[0]["variant"].iloc[0], int(frames[0]["n_joints"].iloc[0])
    distance = np.mean([e.min_distance for e in evaluations], axis=0)
    solved_share = np.mean([e.solved for e in evaluations], axis=0)
    runs = _runs(frames)
    fig = polar_heatmap(
        evaluations[0].grid,
        distance,
        solved_share == 0,
        title=f"Closest distance to each target, {variant}, N = {n_joints}\n"
        f"({runs}solved ratio {solved_share.mean():.2f})",
        colorbar_label="closest distance reached",
        cmap="magma_r",
        vmin=0,
        grey_unsolved=False,
        unsolved_label=_unsolved_by(len(evaluations)),
    )
    return _save(fig, out)


def ccd_trajectory(
    angles: np.ndarray, target: np.ndarray, lengths: np.ndarray, epsilon: float, out: str | Path
) -> Path:
    """Fig. 3.11: the end-effector path of CCD, one point per joint update.

    ``angles`` is (T, N): the arm's pose after every joint update, the start pose first.
    """
    positions = joint_positions(angles, lengths)  # (T, N+1, 2)
    path = positions[:, -1]
    n_joints, total = angles.shape[1], float(np.sum(lengths))
    fig, ax = plt.subplots(figsize=(6, 6))
    ax.add_patch(plt.Circle((0, 0), total, fill=False, ls="--", color="grey", label="reach"))
    ax.plot(path[:, 0], path[:, 1], ".-", color="tab:blue", ms=3, lw=1, label="end effector")
    for pose, style, name in ((positions[0], ":", "start pose"), (positions[-1], "-", "final pose")):
        ax.plot(pose[:, 0], pose[:, 1], style, marker="o", ms=4, color="black", lw=1.5, label=name)
    ax.add_patch(plt.Circle((float(target[0]), float(target[1])), epsilon, color="tab:red", alpha=0.3))
    ax.plot(*target, "*", color="tab:red", ms=12, label=f"target ({target[0]:g}, {target[1]:g})")
    ax.set_aspect("equal")
    margin = 0.1 * total
    ax.set_xlim(-total - margin, total + margin)
    ax.set_ylim(-total - margin, total + margin)
    ax.set_xlabel("x")
    ax.set_ylabel("y")
    ax.set_title(f"CCD trajectory, N = {n_joints}: {len(path) - 1} joint updates")
    ax.legend(loc="lower left", fontsize=8)
    return _save(fig, out)


def read_ccd_runtime(runtime_file: str | Path) -> pd.DataFrame:
    """A ``ccd-runtime`` table (``ikrl.evaluate.ccd_runtime``) as its writer left it: complete, N whole numbers
    >= 1, every time a finite number > 0 (a log axis and a mean read them); ValueError naming the file."""
    what = f"CCD runtime table {runtime_file}"
    frame = read_table(runtime_file, ("n_joints", "seconds"), what="CCD runtime table")
    frame["n_joints"] = _whole_numbers(frame, "n_joints", what, 1)
    if "target_index" in frame and frame.duplicated(["n_joints", "target_index"]).any():
        raise ValueError(f"{what}: a target of one N is timed twice (two runs in one file?)")
    if not (_numbers(frame, "seconds", what) > 0).all():
        raise ValueError(f"{what}: its 'seconds' column holds a time that is not > 0")
    return frame


def ccd_runtime(runtime_file: str | Path, out: str | Path) -> Path:
    """Fig. 4.6: distribution of CCD runtime per target for each N, and the mean vs N."""
    frame = read_ccd_runtime(runtime_file)
    n_values = sorted(frame["n_joints"].unique())
    per_n = [frame.loc[frame["n_joints"] == n, "seconds"].to_numpy() * 1e3 for n in n_values]
    fig, (left, right) = plt.subplots(1, 2, figsize=(11, 4.2))
    left.boxplot(per_n, tick_labels=[str(n) for n in n_values], showfliers=True)
    left.set_yscale("log")
    left.set_xlabel("number of joints N")
    left.set_ylabel("runtime per target [ms], log scale")
    left.set_title("CCD runtime per target")
    means = np.array([values.mean() for values in per_n])
    right.plot(n_values, means, "o-", label="mean runtime (ours)")
    # A cubic through the first mean, for comparison with the thesis's O(N^3) observation.
    reference = means[0] * (np.asarray(n_values, dtype=float) / n_values[0]) ** 3
    right.plot(n_values, reference, "--", color="grey", label="O(N³) through the first point")
    right.set_xscale("log")
    right.set_yscale("log")
    right.set_xticks(n_values, [str(n) for n in n_values])
    right.minorticks_off()
    right.set_xlabel("number of joints N")
    right.set_ylabel("mean runtime per target [ms]")
    right.set_title("Mean CCD runtime vs N")
    right.legend()
    fig.tight_layout()
    return _save(fig, out)


# ----------------------------------------------------------------------- SAC figures


def _read_histories(files: list[str | Path], columns: tuple[str, ...], index: str = "episode") -> list[pd.DataFrame]:
    """Training histories, each complete (``ikrl.histories``: a file cut short or with rows lost is refused,
    naming it): SAC histories by episode, latent models' validation histories by epoch."""
    from ikrl.histories import LATENT_KEYS, SAC_KEYS, check_distinct_runs, read_latent_history, read_sac_history

    read, keys = {"episode": (read_sac_history, SAC_KEYS), "epoch": (read_latent_history, LATENT_KEYS)}[index]
    histories = [read(path, columns) for path in files]
    check_distinct_runs(histories, files, keys)  # a curve's seeds: a file given twice is no second seed
    return histories


X_AXES = {
    "episode": "training episode",
    "env_steps": "environment steps",
    "epoch": "epoch",  # a latent model's validation history
}


def _label_x(ax: plt.Axes, x: str) -> None:
    """The x label of a training-curve axis; env steps in thousands ("15k"): full numbers overlap in narrow panels."""
    ax.set_xlabel(X_AXES[x])
    if x == "env_steps":
        ax.xaxis.set_major_formatter(FuncFormatter(lambda value, _: f"{value / 1000:g}k" if value else "0"))


def _aligned(histories: list[pd.DataFrame], column: str, x: str = "episode") -> pd.DataFrame:
    """One column of several seeds' histories side by side, one column per seed.

    ``x="episode"`` aligns seeds by episode number (the thesis's x axis; seeds that stopped
    earlier leave gaps), ``x="epoch"`` latent models' validation histories by epoch.
    ``x="env_steps"`` puts every seed on a common grid of environment
    steps (linear interpolation between episode ends), from the latest first point to the
    earliest last point of the seeds, so the mean always has every seed. Seeds with no range in
    common (runs whose episodes end early have one evaluation, each at its own last episode) give
    one x: the mean of their last points' env steps, with each seed's last value.
    """
    if x not in X_AXES:
        raise ValueError(f"x axis must be one of {sorted(X_AXES)}, got {x!r}")
    if x in ("episode", "epoch"):
        return pd.concat([h.set_index(x)[column] for h in histories], axis=1)
    curves = [h[["env_steps", column]].dropna().sort_values("env_steps") for h in histories]
    start = max(c["env_steps"].iloc[0] for c in curves)
    stop = min(c["env_steps"].iloc[-1] for c in curves)
    if stop < start:  # interpolating would clamp a seed that ended earlier to its last value at a later x
        last = np.array([float(np.mean([c["env_steps"].iloc[-1] for c in curves]))])
        return pd.DataFrame({i: [c[column].iloc[-1]] for i, c in enumerate(curves)}, index=pd.Index(last, name=x))
    grid = np.linspace(start, stop, 200) if stop > start else np.array([start], dtype=float)
    values = {i: np.interp(grid, c["env_steps"], c[column]) for i, c in enumerate(curves)}
    return pd.DataFrame(values, index=pd.Index(grid, name="env_steps"))


def _mean_std_band(
    ax: plt.Axes,
    histories: list[pd.DataFrame],
    column: str,
    label: str,
    x: str = "episode",
    seeds: SeedCounts | None = None,
    **style,
) -> plt.Line2D:
    """Mean ± std over seeds of one per-episode column; returns the mean's line.

    Its label says the number of seeds ("latent 4 (3 seeds)"), or, given ``seeds`` (a figure with one legend
    for all its panels, :func:`_legend_below`), is the bare label and the number goes into ``seeds``.
    Where the seeds share a single x (by env steps: e.g. learning curves of runs so short that every seed has
    one grid evaluation in common) it is a point with an error bar, not a line of no length."""
    values = _aligned(histories, column, x)
    mean, std = values.mean(axis=1), values.std(axis=1, ddof=1) if values.shape[1] > 1 else 0 * values.mean(axis=1)
    if seeds is None:
        label = f"{label} ({values.shape[1]} seeds)"
    else:
        seeds.setdefault(label, []).append(values.shape[1])
    if len(mean) == 1:
        colour = {"color": style["color"]} if "color" in style else {}
        bar = ax.errorbar(mean.index, mean, yerr=std, fmt="o", capsize=3, label=label, **colour)
        return bar.lines[0]
    (line,) = ax.plot(mean.index, mean, label=label, **style)
    ax.fill_between(mean.index, mean - std, mean + std, color=line.get_color(), alpha=0.2, linewidth=0)
    return line


def _history_columns(x: str) -> tuple[str, ...]:
    return ("score_per_step_mean20", "episode_length_mean20", *(("env_steps",) if x == "env_steps" else ()))


def training_curves(groups: dict[str, list[str | Path]], out: str | Path, title: str, x: str = "episode") -> Path:
    """Fig. 5.6: mean reward per step and episode length over training, a curve per group.

    ``groups`` maps a curve label (e.g. "N = 5") to the history CSVs of its seeds; each
    curve is the mean ± std over seeds of the running mean over the last 20 episodes, as
    the thesis plots them, against training episodes or environment steps (``x``).
    """
    fig, (top, bottom) = plt.subplots(2, 1, figsize=(8, 7), sharex=True)
    for label, files in groups.items():
        histories = _read_histories(files, _history_columns(x))
        _mean_std_band(top, histories, "score_per_step_mean20", label, x)
        _mean_std_band(bottom, histories, "episode_length_mean20", label, x)
    top.set_ylabel("mean reward per step\n(last 20 episodes)")
    bottom.set_ylabel("episode length\n(last 20 episodes)")
    _label_x(bottom, x)
    top.set_title(title)
    top.legend(fontsize=8)
    fig.tight_layout()
    return _save(fig, out)


REFERENCE_CURVE = "baseline"


def _curve_colours(panels: dict[str, dict[str, Any]]) -> dict[str, str]:
    """One colour per curve label across a figure's panels (the same curve the same colour in every panel);
    the reference curve is drawn black and dashed, so it takes none."""
    labels = sorted({label for curves in panels.values() for label in curves} - {REFERENCE_CURVE})
    return {label: f"C{i}" for i, label in enumerate(labels)}


def training_comparison(
    panels: dict[str, dict[str, list[str | Path]]], out: str | Path, title: str, x: str = "episode"
) -> Path:
    """Fig. 5.9-5.12, 5.14, 5.15: SAC variants against the baseline, a column per N.

    ``panels`` maps a panel title (e.g. "N = 5") to curves: a variant label to the history
    CSVs of its seeds. The top row is the mean reward per step, the bottom row the episode
    length (running means over the last 20 episodes), each mean ± std over seeds; a curve
    labelled "baseline" is drawn black and dashed, as the reference.
    """
    return _save(draw_training_comparison(panels, title, x), out)


def draw_training_comparison(
    panels: dict[str, dict[str, list[str | Path]]], title: str, x: str = "episode"
) -> plt.Figure:
    """The figure of :func:`training_comparison`, not saved (axes[0, j] score, axes[1, j] length of panel j)."""
    if not panels:
        raise ValueError("training comparison: no panels to draw")
    # Every file read before drawing: a bad one fails with its name and leaves no open figure.
    read = {panel: {label: _read_histories(files, _history_columns(x)) for label, files in curves.items()}
            for panel, curves in panels.items()}  # fmt: skip
    fig, axes = _panels_figure(2, len(panels), 6.6, sharex="col")
    colours = _curve_colours(panels)
    seeds: SeedCounts = {}
    for column, (panel, curves) in enumerate(read.items()):
        top, bottom = axes[0, column], axes[1, column]
        for label, histories in curves.items():
            style = {"color": "black", "ls": "--", "lw": 1.2} if label == REFERENCE_CURVE else {"color": colours[label]}
            _mean_std_band(top, histories, "score_per_step_mean20", label, x, seeds, **style)
            _mean_std_band(bottom, histories, "episode_length_mean20", label, x, seeds, **style)
        top.set_title(panel)
        _label_x(bottom, x)
    axes[0, 0].set_ylabel("mean reward per step\n(last 20 episodes)")
    axes[1, 0].set_ylabel("episode length\n(last 20 episodes)")
    _suptitle(fig, title)
    _legend_below(fig, axes, seeds)
    return fig


def solved_ratio_curves(panels: dict[str, dict[str, list[str | Path]]], out: str | Path, title: str) -> Path:
    """The learning curve: solved ratio on the evaluation grid against environment steps, a panel per N.

    ``panels`` maps a panel title (e.g. "N = 5") to curves: a variant label to the history CSVs
    of its seeds, each with the ``grid_solved_ratio`` column of a run trained with a learning
    curve (``ikrl.sac.learning_curve``: the policy evaluated on the grid every k env steps). A
    curve is the mean ± std over seeds, each seed interpolated between its evaluations, from the
    latest first to the earliest last evaluation of the seeds; "baseline" is drawn black and dashed.
    """
    if not panels:
        raise ValueError("solved-ratio curves: no panels to draw")
    columns = ("env_steps", "grid_solved_ratio")
    read = {panel: {label: _read_histories(files, columns) for label, files in curves.items()}
            for panel, curves in panels.items()}  # fmt: skip
    for panel, curves in read.items():
        for label, histories in curves.items():
            for path, history in zip(panels[panel][label], histories):
                if history["grid_solved_ratio"].notna().sum() == 0:
                    raise ValueError(f"{path}: no grid evaluations (train with a learning curve: sac.learning_curve)")
    fig, axes = _panels_figure(1, len(panels), 4.4, sharey=True)
    colours = _curve_colours(panels)
    seeds: SeedCounts = {}
    for ax, (panel, curves) in zip(axes[0], read.items()):
        for label, histories in curves.items():
            style = {"color": "black", "ls": "--", "lw": 1.2} if label == REFERENCE_CURVE else {"color": colours[label]}
            _mean_std_band(ax, histories, "grid_solved_ratio", label, "env_steps", seeds, **style)
        ax.set_title(panel)
        ax.set_ylim(-0.02, 1.02)
        _label_x(ax, "env_steps")
    axes[0, 0].set_ylabel("solved ratio on the evaluation grid\n(mean ± std over seeds)")
    _suptitle(fig, title)
    _legend_below(fig, axes, seeds)
    return _save(fig, out)


def alpha_loss(history_files: list[str | Path], out: str | Path, title: str) -> Path:
    """Fig. 9.1: the temperature loss and α per episode, one line per seed."""
    fig, (top, bottom) = plt.subplots(2, 1, figsize=(8, 6), sharex=True)
    for history in _read_histories(history_files, ("alpha_loss", "alpha")):
        label = f"seed {int(history['seed'].iloc[0])}"
        top.plot(history["episode"], history["alpha_loss"], lw=0.8, label=label)
        bottom.plot(history["episode"], history["alpha"], lw=0.8, label=label)
    top.set_ylabel("α loss (mean per episode)")
    bottom.set_ylabel("α")
    bottom.set_yscale("log")
    bottom.set_xlabel("episode")
    top.set_title(title)
    top.legend(fontsize=8)
    fig.tight_layout()
    return _save(fig, out)


def _angles(frame: pd.DataFrame) -> np.ndarray:
    return frame[[c for c in frame.columns if c.startswith("q_")]].to_numpy()


def _read_trajectory(path: str | Path) -> pd.DataFrame:
    return read_table(path, ("step", "distance", "ee_x", "ee_y", "target_x", "target_y"), what="trajectory")


def inference(trajectory_file: str | Path, out: str | Path, title: str, segment_length: float = 1.0) -> Path:
    """Fig. 5.7: the arm along one evaluation episode, start and target marked."""
    frame = _read_trajectory(trajectory_file)
    angles = _angles(frame)
    n_joints = angles.shape[1]
    lengths = np.full(n_joints, segment_length)
    positions = joint_positions(angles, lengths)
    total = lengths.sum()
    fig, ax = plt.subplots(figsize=(6, 6))
    ax.add_patch(plt.Circle((0, 0), total, fill=False, ls="--", color="grey", label="reach"))
    shown = np.unique(np.linspace(0, len(frame) - 1, min(len(frame), 12)).astype(int))
    colours = plt.cm.viridis(np.linspace(0, 1, shown.size))
    for colour, index in zip(colours, shown):
        ax.plot(positions[index, :, 0], positions[index, :, 1], "-o", ms=2.5, lw=1.2, color=colour, alpha=0.8)
    ax.plot(frame["ee_x"], frame["ee_y"], ":", color="black", lw=1, label="end effector")
    target = (frame["target_x"].iloc[0], frame["target_y"].iloc[0])
    ax.plot(*positions[0, -1], "s", color="tab:blue", ms=8, label="start")
    ax.plot(*target, "*", color="tab:red", ms=14, label=f"target ({target[0]:g}, {target[1]:g})")
    sm = plt.cm.ScalarMappable(cmap="viridis", norm=plt.Normalize(0, frame["step"].iloc[-1]))
    fig.colorbar(sm, ax=ax, shrink=0.7, label="step")
    ax.set_aspect("equal")
    ax.set_xlim(-1.1 * total, 1.1 * total)
    ax.set_ylim(-1.1 * total, 1.1 * total)
    ax.set_xlabel("x")
    ax.set_ylabel("y")
    ax.set_title(f"{title}: {len(frame) - 1} steps, final distance {frame['distance'].iloc[-1]:.3f}")
    ax.legend(loc="lower left", fontsize=8)
    return _save(fig, out)


def distance_per_step(trajectory_file: str | Path, out: str | Path, title: str, epsilon: float = 0.1) -> Path:
    """Fig. 5.8: distance to the target at every step of one episode, with the threshold."""
    frame = _read_trajectory(trajectory_file)
    fig, ax = plt.subplots(figsize=(7, 4))
    ax.plot(frame["step"], frame["distance"], "-", label="distance to target")
    ax.axhline(epsilon, color="tab:red", ls="--", label=f"success threshold {epsilon:g}")
    ax.set_yscale("log")
    ax.set_xlabel("step")
    ax.set_ylabel("distance to target")
    ax.set_title(title)
    ax.legend()
    fig.tight_layout()
    return _save(fig, out)


def steps_needed(evaluation_files: list[str | Path], out: str | Path) -> Path:
    """Fig. 6.4: steps needed per grid target, mean over the seeds that solved it."""
    frames = _read_cell(evaluation_files)
    evaluations = [Evaluation.from_frame(frame) for frame in frames]
    solved = np.array([e.solved for e in evaluations])  # (seeds, targets)
    steps = np.array([e.steps for e in evaluations], dtype=float)
    solved_by = solved.sum(axis=0)
    any_solved = solved_by > 0
    mean_steps = np.divide((steps * solved).sum(axis=0), solved_by, out=np.zeros(solved_by.shape), where=any_solved)
    variant, n_joints = frames[0]["variant"].iloc[0], int(frames[0]["n_joints"].iloc[0])
    fig = polar_heatmap(
        evaluations[0].grid,
        mean_steps,
        ~any_solved,
        title=f"Steps needed per target, {variant}, N = {n_joints}\n"
        f"({len(evaluations)} seed{'s' if len(evaluations) > 1 else ''}; grey: solved by none)",
        colorbar_label="steps to reach the target (mean over seeds that did)",
        vmin=0,
        unsolved_label="solved by no seed" if len(evaluations) > 1 else "unsolved",
    )
    return _save(fig, out)


def _load_angles(path: str | Path) -> np.ndarray:
    try:
        angles = np.load(path)
    except Exception as error:  # missing, truncated, not an .npy
        raise ValueError(f"cannot read visited angles {path}: {numpy_load_error(error)}") from error
    if angles.ndim != 2:
        raise ValueError(f"visited angles {path}: expected an (M, N) array, got shape {angles.shape}")
    return angles


def angle_histograms(groups: dict[str, list[str | Path]], out: str | Path, title: str) -> Path:
    """Fig. 5.13 / 6.2: 2-D histograms of the joint-angle pair (q_0, q_1) of visited states.

    ``groups`` maps a panel label to ``.npy`` files of visited angles (M, N), one per seed of one
    variant; a panel pools its seeds' states, and its title says how many of each.
    """
    fig, axes = _panels_figure(1, len(groups), 4.2)
    bins = np.linspace(0, 2 * np.pi, 49)
    for ax, (label, files) in zip(axes[0], groups.items()):
        angles = np.concatenate([_load_angles(path) for path in files])
        if angles.shape[1] < 2:
            raise ValueError(f"angle histograms need N >= 2, got {angles.shape[1]} joints in {files[0]}")
        # Log colours: the start pose and slow convergence pile up states in a few bins.
        histogram = ax.hist2d(angles[:, 0], angles[:, 1], bins=[bins, bins], cmap="viridis", norm=LogNorm(), cmin=1)
        fig.colorbar(histogram[3], ax=ax, label="states per bin (log scale)")
        ax.set_xlabel("q₀ [rad]")
        ax.set_ylabel("q₁ [rad]")
        ax.set_title(f"{label} ({len(files)} seed{'s' if len(files) > 1 else ''}, {len(angles):,} states)")
    _suptitle(fig, title)
    return _save(fig, out)


SUMMARY_COLUMNS = ("variant", "n_joints", "n_seeds", "solved_ratio_mean", "solved_ratio_ci_low", "solved_ratio_ci_high")


def solved_ratio_summary(table_file: str | Path, out: str | Path, title: str = "") -> Path:
    """Summary figure (not in the thesis): solved ratio against N for every variant and solver.

    Read from Table 6.1 (``reports/table_6_1.csv``): a line per variant through its mean over
    seeds, the error bars its confidence interval over seeds (the table's ``ci`` columns);
    solvers (one deterministic run each, no interval) dashed; the thesis's values, where it
    has them, as hollow markers of the variant's colour.
    """
    table = read_table(table_file, SUMMARY_COLUMNS, what="Table 6.1")
    if table.empty:
        raise ValueError(f"Table 6.1 {table_file} has no rows")
    return _save(draw_solved_ratio(table, title), out)


def draw_solved_ratio(table: pd.DataFrame, title: str = "") -> plt.Figure:
    """The figure of :func:`solved_ratio_summary` from Table 6.1's rows, not saved.

    One errorbar container per variant, labelled "VARIANT (K seeds)" or "SOLVER (deterministic)".
    """
    from ikrl.tables import SOLVER_VARIANTS

    fig, ax = plt.subplots(figsize=(8.5, 5.2))
    policies = [v for v in table["variant"].unique() if v not in SOLVER_VARIANTS]
    solvers = [v for v in table["variant"].unique() if v in SOLVER_VARIANTS]
    ordered = [*policies, *solvers]
    # Side by side around each N, within half the smallest gap between N values, so that
    # equal values (solvers at 1.0) stay visible.
    ns = np.unique(table["n_joints"].to_numpy())
    step = 0.5 * (np.diff(ns).min() if len(ns) > 1 else 1.0) / max(len(ordered), 1)
    for i, variant in enumerate(ordered):
        rows = table[table["variant"] == variant].sort_values("n_joints")
        offset = step * (i - (len(ordered) - 1) / 2)
        n, mean = rows["n_joints"].to_numpy() + offset, rows["solved_ratio_mean"].to_numpy()
        low = np.clip(mean - rows["solved_ratio_ci_low"].to_numpy(), 0, None)
        high = np.clip(rows["solved_ratio_ci_high"].to_numpy() - mean, 0, None)
        seeds = rows["n_seeds"].to_numpy()
        solver = variant in SOLVER_VARIANTS
        label = f"{variant} ({'deterministic' if solver else _seeds_label(seeds)})"
        colour = f"C{i % 10}"
        ax.errorbar(
            n,
            mean,
            yerr=np.vstack([np.nan_to_num(low), np.nan_to_num(high)]),
            fmt="s--" if solver else "o-",
            color=colour,
            ms=4,
            lw=1.2,
            capsize=3,
            label=label,
            alpha=0.75 if solver else 1.0,
        )
        if "thesis_solved_ratio" in rows and rows["thesis_solved_ratio"].notna().any():
            ax.plot(n, rows["thesis_solved_ratio"], "o", mfc="none", color=colour, ms=8, mew=1.0)
    ax.plot([], [], "o", mfc="none", color="grey", ms=8, label="thesis (one seed), same colour")
    ticks = sorted(table["n_joints"].unique())
    ax.set_xticks(ticks, [str(n) for n in ticks])
    ax.set_ylim(-0.03, 1.03)
    ax.set_xlabel("number of joints N")
    ax.set_ylabel("solved ratio on the polar grid")
    ax.set_title(title or "Solved ratio vs N; error bars: confidence interval over seeds")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=7, loc="center left", bbox_to_anchor=(1.01, 0.5))
    fig.tight_layout()
    return fig


def _seeds_label(seeds: np.ndarray) -> str:
    low, high = int(seeds.min()), int(seeds.max())
    return f"{low} seeds" if low == high else f"{low}-{high} seeds"


# ------------------------------------------------------------ dataset and latent figures


def uniform_end_effectors(samples: dict[int, np.ndarray], stds: pd.DataFrame, out: str | Path) -> Path:
    """Fig. 4.4: end effectors of uniformly sampled angles, divided by N, and their std vs N.

    ``samples`` maps N to (K, 2) normalised end effectors; ``stds`` has n_joints, std_x, std_y.
    """
    fig, (left, right) = plt.subplots(1, 2, figsize=(11, 4.8))
    for n_joints, points in samples.items():
        left.scatter(points[:, 0], points[:, 1], s=2, alpha=0.35, label=f"N = {n_joints}")
    left.add_patch(plt.Circle((0, 0), 1.0, fill=False, ls="--", color="grey"))
    left.set_aspect("equal")
    left.set_xlim(-1.05, 1.05)
    left.set_ylim(-1.05, 1.05)
    left.set_xlabel("x / N")
    left.set_ylabel("y / N")
    left.set_title("End effector of uniform random angles (reach = 1)")
    left.legend(markerscale=5, fontsize=8)
    right.plot(stds["n_joints"], stds["std_x"], "o-", label="std of x / N")
    right.plot(stds["n_joints"], stds["std_y"], "s--", label="std of y / N")
    n = stds["n_joints"].to_numpy(dtype=float)
    right.plot(n, 1 / np.sqrt(2 * n), ":", color="grey", label="1/√(2N) (independent angles)")
    right.set_xlabel("number of joints N")
    right.set_ylabel("standard deviation")
    right.set_title("Spread of the end effector shrinks with N")
    right.legend(fontsize=8)
    fig.tight_layout()
    return _save(fig, out)


def ccd_angle_pairs(pairs: np.ndarray, out: str | Path, title: str) -> Path:
    """Fig. 4.5: 2-D histogram of the joint angles (q_0, q_1) of CCD solutions."""
    fig, ax = plt.subplots(figsize=(5.6, 4.8))
    bins = np.linspace(0, 2 * np.pi, 61)
    histogram = ax.hist2d(pairs[:, 0], pairs[:, 1], bins=[bins, bins], cmap="viridis", cmin=1)
    fig.colorbar(histogram[3], ax=ax, label="samples per bin")
    ax.set_xlabel("q₀ [rad]")
    ax.set_ylabel("q₁ [rad]")
    ax.set_title(f"{title} ({len(pairs):,} samples)")
    fig.tight_layout()
    return _save(fig, out)


def validation_curves(
    panels: dict[str, dict[str, list[str | Path]]], out: str | Path, title: str, column: str = "val_distance"
) -> Path:
    """Fig. 5.1-5.5: a validation loss over epochs, mean ± std over seeds, a panel per N.

    ``panels`` maps a panel title (e.g. "N = 5") to curves: label (e.g. "latent 4") to the
    history CSVs of its seeds.
    """
    read = {panel: {label: _read_histories(files, (column,), index="epoch") for label, files in curves.items()}
            for panel, curves in panels.items()}  # fmt: skip
    fig, axes = _panels_figure(1, len(panels), 4.4)
    colours = _curve_colours(panels)
    seeds: SeedCounts = {}
    for ax, (panel, curves) in zip(axes[0], read.items()):
        for label, histories in curves.items():
            _mean_std_band(ax, histories, column, label, "epoch", seeds, color=colours[label])
        ax.set_yscale("log")
        _label_x(ax, "epoch")
        ax.set_title(panel)
    axes[0, 0].set_ylabel(column.replace("_", " "))
    _suptitle(fig, title)
    _legend_below(fig, axes, seeds)
    return _save(fig, out)
