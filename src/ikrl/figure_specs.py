"""Figure specs: a figure as data (a JSON object), and the registry of the functions that draw each kind.

A spec is ``{"kind": KIND, "out": PNG, ...fields}``; its fields are the keyword arguments of the kind's
draw function (:data:`KINDS`), e.g. ``{"kind": "min-distance", "evaluations": [...], "out": "f.png"}``.
``ikrl figure batch`` draws a list of them in one process (the workflow's figure rules, their specs
written by ``ikrl.figure_catalogue``), all or nothing (:func:`draw_batch`); ``ikrl figure KIND`` builds one
from its flags.
"""

from __future__ import annotations

import inspect
import json
from collections.abc import Callable, Iterator, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

Spec = Mapping[str, Any]


@dataclass(frozen=True)
class FigureKind:
    """How to draw one kind of figure: ``draw(out=..., **fields)``; ``inputs``: the fields that name files."""

    draw: Callable[..., Path]
    inputs: tuple[str, ...] = ()

    @property
    def fields(self) -> list[str]:
        return [name for name in inspect.signature(self.draw).parameters if name != "out"]

    @property
    def required(self) -> list[str]:
        parameters = inspect.signature(self.draw).parameters.values()
        return [p.name for p in parameters if p.default is inspect.Parameter.empty and p.name != "out"]


# ------------------------------------------------ figures drawn from what they compute here


def _ccd_trajectory(n_joints: int, out, budget_factor: int = 20, segment_length: float = 1.0, epsilon: float = 0.1):
    """Fig. 3.11: CCD from the zero pose to the single-episode target, with budget_factor * N iterations."""
    import numpy as np

    from ikrl import figures
    from ikrl.evaluate import inference_target
    from ikrl.kinematics import segment_lengths
    from ikrl.solvers import ccd_trajectory

    lengths = segment_lengths(n_joints, segment_length)
    target = inference_target(n_joints, segment_length)
    trajectory = ccd_trajectory(
        target, np.zeros(n_joints), lengths, max_iterations=budget_factor * n_joints, epsilon=epsilon
    )
    return figures.ccd_trajectory(trajectory.angles, target, lengths, epsilon, out)


def _uniform_end_effectors(out, n_joints_list: Sequence[int] = (2, 5, 10, 15, 20), seed: int = 0):
    """Fig. 4.4: end effectors of uniformly sampled angles for each N, and their spread."""
    from ikrl import figures
    from ikrl.data import uniform_end_effector_std, uniform_end_effectors

    n_joints_list = list(n_joints_list)
    samples = {n: uniform_end_effectors(n, seed=seed) for n in n_joints_list}
    return figures.uniform_end_effectors(samples, uniform_end_effector_std(n_joints_list, seed=seed), out)


def _ccd_angle_pairs(out, n_joints: int | None = None, seed: int = 0, title: str = ""):
    """Fig. 4.5: the joint angles (q0, q1) of CCD solutions (N = 2 unless given)."""
    from ikrl import figures
    from ikrl.data import ccd_angle_pairs

    pairs = ccd_angle_pairs(seed=seed, n_joints=n_joints or 2)
    return figures.ccd_angle_pairs(pairs, out, title or "Joint angles of CCD solutions")


# ------------------------------------------------- figures drawn from results files


def _figures():
    from ikrl import figures

    return figures


def _solved_ratio(out, table: str | None = None, title: str = ""):
    if not table:
        raise ValueError("ikrl figure solved-ratio needs --table (reports/table_6_1.csv)")
    return _figures().solved_ratio_summary(table, out, title)


KINDS: dict[str, FigureKind] = {
    "ccd-sweeps": FigureKind(lambda grid, out: _figures().ccd_sweeps(grid, out), ("grid",)),
    "min-distance": FigureKind(lambda evaluations, out: _figures().min_distance(evaluations, out), ("evaluations",)),
    "ccd-trajectory": FigureKind(_ccd_trajectory),
    "ccd-runtime": FigureKind(lambda runtime, out: _figures().ccd_runtime(runtime, out), ("runtime",)),
    "training-curves": FigureKind(
        lambda groups, out, title="", x="episode": _figures().training_curves(groups, out, title, x), ("groups",)
    ),
    "alpha-loss": FigureKind(
        lambda histories, out, title="": _figures().alpha_loss(histories, out, title), ("histories",)
    ),
    "inference": FigureKind(
        lambda trajectory, out, title="", segment_length=1.0: _figures().inference(
            trajectory, out, title, segment_length
        ),
        ("trajectory",),
    ),
    "distance-per-step": FigureKind(
        lambda trajectory, out, title="", epsilon=0.1: _figures().distance_per_step(trajectory, out, title, epsilon),
        ("trajectory",),
    ),
    "steps-needed": FigureKind(lambda evaluations, out: _figures().steps_needed(evaluations, out), ("evaluations",)),
    "angle-histograms": FigureKind(
        lambda groups, out, title="": _figures().angle_histograms(groups, out, title), ("groups",)
    ),
    "validation-curves": FigureKind(
        lambda panels, out, title="", column="val_distance": _figures().validation_curves(panels, out, title, column),
        ("panels",),
    ),
    "uniform-ee": FigureKind(_uniform_end_effectors),
    "ccd-angle-pairs": FigureKind(_ccd_angle_pairs),
    "training-comparison": FigureKind(
        lambda panels, out, title="", x="episode": _figures().training_comparison(panels, out, title, x),
        ("panels",),
    ),
    "solved-ratio-curves": FigureKind(
        lambda panels, out, title="": _figures().solved_ratio_curves(panels, out, title), ("panels",)
    ),
    "solved-ratio": FigureKind(_solved_ratio, ("table",)),
}


def input_files(spec: Spec) -> Iterator[tuple[str, str]]:
    """(field, path) of every file a spec reads: its input fields' strings, in lists and groups too."""

    def walk(value) -> Iterator[str]:
        if isinstance(value, str):
            yield value
        elif isinstance(value, Mapping):
            for item in value.values():
                yield from walk(item)
        elif isinstance(value, Sequence):
            for item in value:
                yield from walk(item)

    for field in KINDS[spec["kind"]].inputs:
        for path in walk(spec.get(field)) if spec.get(field) is not None else ():
            yield field, path


def check_spec(spec: Any) -> None:
    """ValueError unless ``spec`` is an object of a known kind with an ``out`` and exactly its kind's fields."""
    if not isinstance(spec, Mapping):
        raise ValueError(f"a figure spec must be a JSON object, got {spec!r}")
    kind = spec.get("kind")
    if kind not in KINDS:
        raise ValueError(f"unknown figure kind {kind!r} (known: {', '.join(KINDS)})")
    if not spec.get("out"):
        raise ValueError(f"figure {kind} needs an out (the PNG to write)")
    fields = KINDS[kind].fields
    if unknown := sorted(set(spec) - {"kind", "out", *fields}):
        raise ValueError(f"figure {kind} takes no {', '.join(unknown)} (its fields: {', '.join(fields)})")
    # an empty list or mapping of files is missing too: it would draw an empty figure
    if missing := [field for field in KINDS[kind].required if spec.get(field) in (None, [], {}, "")]:
        raise ValueError(f"figure {kind} needs {', '.join(missing)}")


def draw(spec: Spec) -> Path:
    """Draw one checked spec; returns the PNG written."""
    check_spec(spec)
    fields = {key: value for key, value in spec.items() if key != "kind"}
    return KINDS[spec["kind"]].draw(**fields)


def draw_batch(specs: Sequence[Spec]) -> list[Path]:
    """Draw checked specs as one job's outputs, all or nothing (``ikrl.io.all_or_nothing``, staged): every PNG
    is written under a temporary name and all are moved into place after the last is drawn, so a batch that
    fails (a bad input, a full disk) or is killed leaves none of its figures, not the first few that look
    complete. A failure is one ValueError naming the figure and its cause: ``figure KIND -> OUT: ...``.
    Returns the PNGs, in the specs' order, once all are in place."""
    import os

    from ikrl.io import all_or_nothing

    outs = [Path(spec["out"]) for spec in specs]
    seen: dict[str, Spec] = {}
    for spec in specs:
        if (key := os.path.abspath(spec["out"])) in seen:
            raise ValueError(f"figure {spec['kind']} -> {spec['out']}: figure {seen[key]['kind']} writes it too")
        seen[key] = spec
    with all_or_nothing(outs, staged=True):
        for spec in specs:
            try:
                draw(spec)
            except (ValueError, OSError) as error:  # OutputWriteError is a ValueError; a missing input an OSError
                raise ValueError(f"figure {spec['kind']} -> {spec['out']}: {error}") from error
    return outs


def dumps(specs: Sequence[Spec]) -> str:
    """The JSON text of a list of specs (what ``ikrl figure batch --specs`` takes), keys in the order the
    catalogue built them: panels and curves are drawn in that order ("N = 2" before "N = 10"; sorted
    keys put 10 first), and it is fixed, since the catalogue is built from the config in a fixed order."""
    return json.dumps(list(specs))


def loads(text: str, source: str) -> list[dict[str, Any]]:
    """The specs of a JSON list; ValueError naming ``source`` on bad JSON, a non-list or an empty list."""
    try:
        specs = json.loads(text)
    except json.JSONDecodeError as error:
        raise ValueError(f"{source}: not valid JSON ({error})") from None
    if not isinstance(specs, list) or not specs:
        raise ValueError(f"{source}: expected a non-empty JSON list of figure specs")
    for spec in specs:
        check_spec(spec)
    return specs
