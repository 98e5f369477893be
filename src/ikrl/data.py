"""Datasets for the latent models (thesis Sec. 4.3 and 4.5, docs/thesis.md §3).

A dataset is K samples of a state (``target`` (K, 2), ``ee`` (K, 2), ``q`` (K, N)) and,
where the mode has one, an ``action`` (K, N). Conventions as everywhere in ikrl: ``q``
are absolute headings in [0, 2*pi), ``ee = FK(q)`` exactly (it is the observation's
p_current), actions are joint-angle changes wrapped to [-pi, pi), so that
``FK(q + action)`` is the pose the action produces.

Modes (``mode``):

``"uniform"`` (Sec. 4.3.1, eq. 4.3)
    ``q ~ U[0, 2*pi)^N``, ``a ~ U[0, 2*pi)^N`` (stored wrapped to [-pi, pi), the same
    action modulo 2*pi), target by eq. 4.4, independent of ``q``. The action is random,
    not a label that reaches the target. Fig. 4.4 shows why the thesis dropped it.
``"expert_guided"`` (Alg. 5, as written)
    Per sample: ``p_current`` by eq. 4.4; ``q ~ U[0, 2*pi)^N``; ``q <- CCD(q -> p_current)``;
    ``p_target`` by eq. 4.4; ``a <- wrap_to_pi(CCD(q -> p_target) - q)``. ``ee`` is
    ``FK(q)`` of the CCD result (within the state precision of ``p_current`` when CCD
    solved it; where it did not, the state is still a valid pose and kept).
``"target_gaussian"`` (Fig. 4.7; the dataset of every latent-model experiment)
    The states ``(ee, q)`` of Alg. 5 (its first CCD), then a new target
    ``p_target = ee + r (cos phi, sin phi)``, ``r ~ |N(0, std)|``, ``phi ~ U[0, 2*pi)``.
    Target mode ``"position"``: no action (the models learn from the distance loss).
    Target mode ``"action"``: also ``a = wrap_to_pi(CCD(q -> p_target) - q)``, the label
    of the imitation loss.

Design decisions (where the thesis is silent):

* **Truncation.** ``truncation = 0`` means none (the half-normal radius as drawn).
  ``truncation > 0`` draws ``r`` from the half-normal *truncated* at ``truncation``: every
  draw with ``r > truncation`` is redrawn (rejection sampling), so the radius density is
  the half-normal's restricted to [0, truncation] and renormalised. Nothing is clipped,
  so no mass piles up at the bound.
* **Within reach.** A Gaussian target outside the reachable annulus
  ``inner_reach <= |p| <= reach`` (the disc ``|p| <= N`` for unit segments) is redrawn,
  radius and angle together (rejection), i.e. the target is drawn from the Gaussian
  conditioned on being reachable. Near the rim about half the directions are rejected,
  so there the targets point inward; projecting onto the rim instead would put a point
  mass on fully stretched, singular poses. (After ``MAX_REDRAW_ROUNDS`` rounds, a case
  that needs a rim pose at exactly full reach, the leftovers are projected radially.)
* **Labels always reach their targets.** A sample whose label CCD did not reach its
  target within ``label_epsilon`` in its budget is redrawn as a whole (new state, new
  target), so every stored action label satisfies ``|FK(q + a) - target| <= label_epsilon``.
  Metadata ``redrawn`` counts these redraws (such targets are the ones CCD finds hard,
  e.g. near the base for N = 2). The states' CCD (Alg. 5's first) is
  never redrawn: any pose is a valid state.
* **Precision.** The state CCD uses the thesis's precision 0.1 (``state_epsilon``); the
  label CCD defaults to 0.01 (``label_epsilon``). With 0.1 a Gaussian target is within
  the precision of the start pose whenever ``r <= 0.1``, and CCD then returns the zero action:
  with std 0.2 that is P(|N(0, 0.2)| <= 0.1) = 38 % of the draws; with 0.01 it is 4 %.
  Both budgets default to the thesis's 20·N sweeps.

Splits: one generation of ``K = sum(sizes)`` samples from ``np.random.default_rng(seed)``,
cut in the order train, val, test (default 10,000 / 2,000 / 1,000, Sec. 4.3).

Storage (``.npz``, :func:`save_dataset` / :func:`load_dataset`, format version 1):

* arrays ``target`` (K, 2), ``ee`` (K, 2), ``q`` (K, N) float64, and ``action`` (K, N)
  float64 when the dataset has actions (modes ``uniform``, ``expert_guided`` and
  ``target_gaussian`` with target mode ``action``); rows are the splits concatenated in
  the order train, val, test, with the sizes of ``metadata["sizes"]``;
* ``metadata``: a 0-d unicode array holding a JSON object: ``format_version``,
  ``generator``, ``ikrl_version``, ``n_joints``, ``segment_lengths``, ``mode``,
  ``target_mode``, ``seed``, ``sizes``, ``std``, ``truncation``, ``target_distribution``,
  ``state_max_iterations``, ``state_epsilon``, ``label_max_iterations``,
  ``label_epsilon``, ``redrawn``. (No pickled objects: ``np.load(allow_pickle=False)``.)
"""

from __future__ import annotations

import json
import os
import zipfile
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from ikrl.io import atomic_output, numpy_load_error
from ikrl.kinematics import TWO_PI, forward_kinematics, inner_reach, reach, segment_lengths, wrap_to_pi
from ikrl.solvers import DEFAULT_EPSILON, ccd, default_max_iterations
from ikrl.targets import sample_targets
from ikrl.validation import require_int, require_real

FORMAT_VERSION = 1
GENERATOR = "ikrl.data.generate_dataset"
MODES = ("uniform", "expert_guided", "target_gaussian")
TARGET_MODES = ("position", "action")
SPLITS = ("train", "val", "test")
DEFAULT_SIZES: Mapping[str, int] = {"train": 10_000, "val": 2_000, "test": 1_000}
DEFAULT_STD = 0.2
DEFAULT_LABEL_EPSILON = 0.01
MAX_REDRAW_ROUNDS = 100
ARRAYS = ("target", "ee", "q", "action")


@dataclass(frozen=True, eq=False)
class IKDataset:
    """Samples of states (target, ee, q) and optionally actions, with their metadata.

    ``metadata["sizes"]`` gives the splits (rows in the order train, val, test); a split
    taken with :meth:`split` carries ``metadata["split"]``.
    """

    target: np.ndarray
    ee: np.ndarray
    q: np.ndarray
    action: np.ndarray | None
    metadata: dict[str, Any] = field(default_factory=dict)

    def __len__(self) -> int:
        return len(self.q)

    @property
    def n_joints(self) -> int:
        return int(self.q.shape[1])

    @property
    def has_action(self) -> bool:
        return self.action is not None

    def split(self, name: str) -> IKDataset:
        """The rows of split ``name`` ("train", "val" or "test")."""
        if "split" in self.metadata:
            raise ValueError(f"this dataset is already the {self.metadata['split']!r} split")
        sizes = self.metadata["sizes"]
        if name not in SPLITS:
            raise ValueError(f"unknown split {name!r}; expected one of {SPLITS}")
        start = sum(sizes[s] for s in SPLITS[: SPLITS.index(name)])
        rows = slice(start, start + sizes[name])
        return IKDataset(
            target=self.target[rows],
            ee=self.ee[rows],
            q=self.q[rows],
            action=None if self.action is None else self.action[rows],
            metadata={**self.metadata, "split": name},
        )


# --------------------------------------------------------------------------- sampling pieces


def _ikrl_version() -> str:
    from ikrl import __version__

    return __version__


def _uniform_angles(rng: np.random.Generator, size: int, n_joints: int) -> np.ndarray:
    return rng.uniform(0.0, TWO_PI, (size, n_joints))


def _eq_4_4(rng: np.random.Generator, size: int, lengths: np.ndarray) -> np.ndarray:
    """Eq. 4.4 over the reachable annulus (the disc |p| <= N for unit segments)."""
    return sample_targets(rng, size, reach(lengths), "thesis", min_radius=inner_reach(lengths))


def _alg5_states(
    rng: np.random.Generator, size: int, lengths: np.ndarray, budget: int, epsilon: float
) -> tuple[np.ndarray, np.ndarray]:
    """The state half of Alg. 5: ``(ee, q)`` with ``q = CCD(U[0, 2pi)^N -> p_current)``."""
    p_current = _eq_4_4(rng, size, lengths)
    q0 = _uniform_angles(rng, size, len(lengths))
    q = ccd(p_current, q0, lengths, budget, epsilon).angles
    return forward_kinematics(q, lengths), q


def _half_normal_radius(rng: np.random.Generator, size: int, std: float, truncation: float) -> np.ndarray:
    """``|N(0, std)|``, truncated at ``truncation`` (> 0) by redrawing larger values."""
    radius = np.abs(rng.normal(0.0, std, size))
    if truncation > 0:
        pending = np.flatnonzero(radius > truncation)
        while pending.size:
            radius[pending] = np.abs(rng.normal(0.0, std, pending.size))
            pending = pending[radius[pending] > truncation]
    return radius


# Below this share of the half-normal's draws kept, rejection sampling redraws each radius a thousand times
# on average, and a truncation far below std (1e-12) would redraw for ever.
MIN_TRUNCATION_KEPT = 1e-3


def check_truncation(std: float, truncation: float) -> None:
    """Refuse a truncation that keeps too few draws of ``|N(0, std)|`` (its share ``erf(t / (std sqrt 2))``)."""
    import math

    kept = math.erf(truncation / (std * math.sqrt(2))) if truncation > 0 else 1.0
    if kept < MIN_TRUNCATION_KEPT:
        raise ValueError(
            f"truncation {truncation:g} keeps only {kept:.3g} of the radii |N(0, {std:g})| draws (about "
            f"{1 / kept if kept > 0 else math.inf:.3g} draws per target): make it larger, or 0 for none"
        )


def gaussian_targets(
    rng: np.random.Generator,
    ee: np.ndarray,
    lengths: np.ndarray,
    std: float = DEFAULT_STD,
    truncation: float = 0.0,
) -> np.ndarray:
    """Targets ``ee + r (cos phi, sin phi)`` of the TargetGaussian dataset, all within reach.

    ``r ~ |N(0, std)|`` (truncated at ``truncation`` if > 0), ``phi ~ U[0, 2*pi)``; targets
    outside the reachable annulus are redrawn (see the module docstring).
    """
    ee = np.asarray(ee, dtype=np.float64)
    lengths = np.asarray(lengths, dtype=np.float64)
    outer, inner = reach(lengths), inner_reach(lengths)
    targets = np.empty_like(ee)
    pending = np.arange(len(ee))
    for _ in range(MAX_REDRAW_ROUNDS):
        if pending.size == 0:
            break
        radius = _half_normal_radius(rng, pending.size, std, truncation)
        phi = rng.uniform(0.0, TWO_PI, pending.size)
        targets[pending] = ee[pending] + radius[:, None] * np.stack((np.cos(phi), np.sin(phi)), axis=-1)
        norm = np.linalg.norm(targets[pending], axis=-1)
        pending = pending[(norm > outer) | (norm < inner)]
    if pending.size:  # practically only when no draw can land inside (e.g. a rim circle)
        norm = np.linalg.norm(targets[pending], axis=-1, keepdims=True)
        targets[pending] *= np.clip(norm, inner, outer) / np.maximum(norm, 1e-300)
    return targets


def _label_actions(
    targets: np.ndarray, q: np.ndarray, lengths: np.ndarray, budget: int, epsilon: float
) -> tuple[np.ndarray, np.ndarray]:
    """CCD from the true absolute angles ``q`` to ``targets``: wrapped actions and solved mask."""
    result = ccd(targets, q, lengths, budget, epsilon)
    return wrap_to_pi(result.angles - q), result.solved


# --------------------------------------------------------------------------- generation


@dataclass(frozen=True)
class _Settings:
    mode: str
    target_mode: str
    lengths: np.ndarray
    std: float
    truncation: float
    state_budget: int
    state_epsilon: float
    label_budget: int
    label_epsilon: float


def _draw(rng: np.random.Generator, size: int, s: _Settings) -> tuple[dict[str, np.ndarray], np.ndarray]:
    """Draw ``size`` candidate samples; return their arrays and the mask of valid ones."""
    n_joints = len(s.lengths)
    if s.mode == "uniform":
        q = _uniform_angles(rng, size, n_joints)
        action = wrap_to_pi(_uniform_angles(rng, size, n_joints))
        target = _eq_4_4(rng, size, s.lengths)
        arrays = {"target": target, "ee": forward_kinematics(q, s.lengths), "q": q, "action": action}
        return arrays, np.ones(size, dtype=bool)
    ee, q = _alg5_states(rng, size, s.lengths, s.state_budget, s.state_epsilon)
    if s.mode == "expert_guided":
        target = _eq_4_4(rng, size, s.lengths)
    else:
        target = gaussian_targets(rng, ee, s.lengths, s.std, s.truncation)
    arrays = {"target": target, "ee": ee, "q": q}
    if s.target_mode == "position":
        return arrays, np.ones(size, dtype=bool)
    arrays["action"], solved = _label_actions(target, q, s.lengths, s.label_budget, s.label_epsilon)
    return arrays, solved


def _generate(rng: np.random.Generator, total: int, s: _Settings) -> tuple[dict[str, np.ndarray], int]:
    """Draw until ``total`` valid samples exist; invalid ones are redrawn in batches."""
    parts: list[dict[str, np.ndarray]] = []
    have, redrawn = 0, 0
    for _ in range(MAX_REDRAW_ROUNDS):
        arrays, ok = _draw(rng, total - have, s)
        parts.append({k: v[ok] for k, v in arrays.items()})
        have += int(ok.sum())
        redrawn += int((~ok).sum())
        if have == total:
            break
    if have < total:
        raise RuntimeError(
            f"could not draw {total} samples whose label CCD reaches its target within "
            f"{s.label_epsilon} in {s.label_budget} sweeps after {MAX_REDRAW_ROUNDS} rounds; "
            "raise label_max_iterations or label_epsilon"
        )
    return {k: np.concatenate([p[k] for p in parts]) for k in parts[0]}, redrawn


def _check_sizes(sizes: Mapping[str, int]) -> dict[str, int]:
    if set(sizes) != set(SPLITS):
        raise ValueError(f"sizes must have exactly the keys {SPLITS}, got {sorted(sizes)}")
    out = {name: require_int(f"sizes[{name!r}]", sizes[name], 0) for name in SPLITS}
    if out["train"] < 1:
        raise ValueError("sizes['train'] must be >= 1")
    return out


# Generating a dataset holds, at its peak, about 3 (uniform) to 5.2 (the CCD modes) times the float64 values it
# stores, 4 + 2N per sample (target, ee, q, action; measured with tracemalloc at N = 2, 10, 20): 6 with margin.
PEAK_BYTES_PER_VALUE = 6 * 8


def memory_needed(n_joints: int, total: int) -> int:
    """Bytes that generating and saving ``total`` samples at N = ``n_joints`` needs at its peak (an upper estimate)."""
    return PEAK_BYTES_PER_VALUE * (4 + 2 * int(n_joints)) * int(total)


def available_memory() -> int | None:
    """Bytes of memory this machine can give a new allocation now: /proc/meminfo's MemAvailable, else the free
    physical pages (``os.sysconf``); None where neither is known."""
    try:
        with open("/proc/meminfo", encoding="ascii") as handle:
            for line in handle:
                if line.startswith("MemAvailable:"):
                    return int(line.split()[1]) * 1024
    except (OSError, ValueError, IndexError):
        pass
    try:
        return int(os.sysconf("SC_AVPHYS_PAGES")) * int(os.sysconf("SC_PAGE_SIZE"))
    except (AttributeError, OSError, ValueError):
        return None


def format_bytes(count: float) -> str:
    for unit in ("B", "KiB", "MiB", "GiB", "TiB", "PiB"):
        if count < 1024 or unit == "PiB":
            return f"{count:.3g} {unit}"
        count /= 1024
    raise AssertionError  # unreachable


def check_memory(n_joints: int, sizes: Mapping[str, int], labels: Mapping[str, str] | None = None) -> None:
    """Refuse, before any allocation, sizes whose generation needs more memory than the machine has available
    (where it can tell): ValueError naming the largest split (``labels``: how to call each split, e.g. its flag),
    the samples and both amounts of memory. A MemoryError after minutes of CCD would name none of them."""
    available = available_memory()
    total = sum(int(v) for v in sizes.values())
    needed = memory_needed(n_joints, total)
    if available is None or needed <= available:
        return
    labels = labels or {name: f"sizes[{name!r}]" for name in sizes}
    largest = max(sizes, key=lambda name: sizes[name])
    others = ", ".join(f"{labels[name]} {sizes[name]}" for name in sizes if name != largest)
    raise ValueError(
        f"{labels[largest]} {sizes[largest]}{f' (with {others})' if others else ''}: {total} samples at N = {n_joints} "
        f"need about {format_bytes(needed)} of memory to generate, more than the {format_bytes(available)} this machine has "
        "available; generate fewer samples"
    )


def resolve_target_mode(mode: str, target_mode: str | None) -> str:
    """The target mode of ``mode``: ``uniform`` and ``expert_guided`` always carry an action."""
    if mode not in MODES:
        raise ValueError(f"unknown dataset mode {mode!r}; expected one of {MODES}")
    if target_mode is None:
        return "position" if mode == "target_gaussian" else "action"
    if target_mode not in TARGET_MODES:
        raise ValueError(f"unknown target mode {target_mode!r}; expected one of {TARGET_MODES}")
    if mode != "target_gaussian" and target_mode != "action":
        raise ValueError(f"mode {mode!r} always stores an action: target_mode must be 'action', got {target_mode!r}")
    return target_mode


def generate_dataset(
    n_joints: int,
    mode: str = "target_gaussian",
    *,
    seed: int,
    target_mode: str | None = None,
    sizes: Mapping[str, int] = DEFAULT_SIZES,
    std: float = DEFAULT_STD,
    truncation: float = 0.0,
    segment_length: float | np.ndarray = 1.0,
    state_max_iterations: int | None = None,
    state_epsilon: float = DEFAULT_EPSILON,
    label_max_iterations: int | None = None,
    label_epsilon: float = DEFAULT_LABEL_EPSILON,
) -> IKDataset:
    """Generate a dataset (see the module docstring for the modes and decisions).

    ``target_mode`` None means ``"position"`` for ``target_gaussian`` and ``"action"``
    (the only choice) for the other modes. Iteration budgets None mean 20·N sweeps.
    Deterministic given ``seed`` (everything is drawn from ``np.random.default_rng(seed)``).
    """
    n_joints = require_int("n_joints", n_joints, 1)
    target_mode = resolve_target_mode(mode, target_mode)
    sizes = _check_sizes(sizes)
    require_int("seed", seed, 0)
    check_memory(n_joints, sizes)
    require_real("std", std, greater_than=0)
    require_real("truncation", truncation, at_least=0, note="0 = none")
    check_truncation(std, truncation)
    require_real("state_epsilon", state_epsilon, greater_than=0)
    require_real("label_epsilon", label_epsilon, greater_than=0)
    lengths = segment_lengths(n_joints, segment_length)
    if mode != "uniform" and inner_reach(lengths) >= reach(lengths):
        raise ValueError(f"mode {mode!r} needs a reachable disc or annulus; N = {n_joints} reaches only a circle")
    state_budget = default_max_iterations(n_joints) if state_max_iterations is None else state_max_iterations
    label_budget = default_max_iterations(n_joints) if label_max_iterations is None else label_max_iterations
    state_budget = require_int("state_max_iterations", state_budget, 0)
    label_budget = require_int("label_max_iterations", label_budget, 0)
    settings = _Settings(
        mode, target_mode, lengths, float(std), float(truncation), state_budget, float(state_epsilon),
        label_budget, float(label_epsilon),
    )  # fmt: skip
    rng = np.random.default_rng(int(seed))
    arrays, redrawn = _generate(rng, sum(sizes.values()), settings)
    metadata = {
        "format_version": FORMAT_VERSION,
        "generator": GENERATOR,
        "ikrl_version": _ikrl_version(),
        "n_joints": n_joints,
        "segment_lengths": [float(x) for x in lengths],
        "mode": mode,
        "target_mode": target_mode,
        "seed": int(seed),
        "sizes": sizes,
        "std": float(std) if mode == "target_gaussian" else None,
        "truncation": float(truncation) if mode == "target_gaussian" else None,
        "target_distribution": "thesis",
        "state_max_iterations": state_budget if mode != "uniform" else None,
        "state_epsilon": float(state_epsilon) if mode != "uniform" else None,
        "label_max_iterations": label_budget if target_mode == "action" and mode != "uniform" else None,
        "label_epsilon": float(label_epsilon) if target_mode == "action" and mode != "uniform" else None,
        "redrawn": redrawn,
    }
    return IKDataset(
        target=arrays["target"], ee=arrays["ee"], q=arrays["q"], action=arrays.get("action"), metadata=metadata
    )


# --------------------------------------------------------------------------- storage


def save_dataset(path: str | os.PathLike, dataset: IKDataset) -> Path:
    """Write ``dataset`` to ``path`` (``.npz``, format above), atomically. Returns the path."""
    if "split" in dataset.metadata:
        raise ValueError("save the whole dataset, not one split")
    arrays = _arrays_of(dataset)
    _validate_arrays(dataset.metadata, arrays, where="dataset")
    with atomic_output(path) as tmp:
        with open(tmp, "wb") as handle:
            # numpy's stubs match **arrays against savez's allow_pickle: bool keyword
            np.savez(handle, metadata=np.array(json.dumps(dataset.metadata, sort_keys=True)), **arrays)  # type: ignore[arg-type]
    return Path(path)


def _arrays_of(dataset: IKDataset) -> dict[str, np.ndarray]:
    arrays = {"target": dataset.target, "ee": dataset.ee, "q": dataset.q}
    if dataset.action is not None:
        arrays["action"] = dataset.action
    return arrays


def _validate_arrays(metadata: Mapping[str, Any], arrays: Mapping[str, np.ndarray], where: str) -> None:
    """Shapes and finiteness against the metadata; ValueError naming ``where``."""
    try:
        n_joints = int(metadata["n_joints"])
        total = sum(int(metadata["sizes"][s]) for s in SPLITS)
        has_action = metadata["target_mode"] == "action"
    except (KeyError, TypeError, ValueError) as exc:
        raise ValueError(f"{where}: incomplete dataset metadata ({exc!r})") from exc
    expected = {"target": (total, 2), "ee": (total, 2), "q": (total, n_joints)}
    if has_action:
        expected["action"] = (total, n_joints)
    if set(arrays) != set(expected):
        raise ValueError(f"{where}: arrays {sorted(arrays)} do not match the metadata, expected {sorted(expected)}")
    for name, shape in expected.items():
        if arrays[name].shape != shape:
            raise ValueError(f"{where}: array {name!r} has shape {arrays[name].shape}, expected {shape}")
        if not np.all(np.isfinite(arrays[name])):
            raise ValueError(f"{where}: array {name!r} contains non-finite values")
    # The metadata's arm must be the arrays' arm: ee is the end effector of q (FK with its segments).
    try:
        sizes = [int(metadata["sizes"][split]) for split in SPLITS]
        lengths = np.asarray(metadata["segment_lengths"], dtype=float)
    except (KeyError, TypeError, ValueError) as exc:
        raise ValueError(f"{where}: incomplete dataset metadata ({exc!r})") from exc
    if min(sizes) < 0:
        raise ValueError(f"{where}: dataset metadata has a negative split size: {dict(zip(SPLITS, sizes))}")
    if lengths.shape != (n_joints,) or not (np.isfinite(lengths).all() and (lengths > 0).all()):
        raise ValueError(
            f"{where}: metadata segment_lengths {metadata['segment_lengths']} is not {n_joints} lengths > 0"
        )
    if total:
        gap = np.abs(forward_kinematics(arrays["q"], lengths) - arrays["ee"]).max()
        if gap > 1e-6 * lengths.sum():
            raise ValueError(
                f"{where}: the arrays are not of the arm the metadata names: ee is {gap:.3g} away from the end "
                f"effector of q with segment_lengths {metadata['segment_lengths']}"
            )


def _normalise(value: Any) -> Any:
    """JSON round trip, so that tuples compare equal to lists and ints to stored ints."""
    return json.loads(json.dumps(value))


def load_dataset(path: str | os.PathLike, expect: Mapping[str, Any] | None = None) -> IKDataset:
    """Read a dataset written by :func:`save_dataset`.

    ``expect`` maps metadata keys (e.g. ``n_joints``, ``mode``, ``target_mode``, ``std``)
    to the values the consumer needs; a mismatch raises ValueError naming the file, the
    key and both values. A corrupt, truncated or foreign file raises ValueError naming it.
    """
    path = Path(path)
    try:
        with np.load(path, allow_pickle=False) as npz:
            names = set(npz.files)
            if "metadata" not in names:
                raise ValueError("no 'metadata' entry")
            metadata = json.loads(str(npz["metadata"][()]))
            arrays = {name: np.asarray(npz[name], dtype=np.float64) for name in ARRAYS if name in names}
            extra = names - set(ARRAYS) - {"metadata"}
    except FileNotFoundError:
        raise
    except (OSError, ValueError, EOFError, KeyError, zipfile.BadZipFile, json.JSONDecodeError) as exc:
        raise ValueError(f"{path}: not a readable ikrl dataset ({numpy_load_error(exc)})") from exc
    if not isinstance(metadata, dict):
        raise ValueError(f"{path}: dataset metadata is not a JSON object")
    if metadata.get("format_version") != FORMAT_VERSION:
        raise ValueError(
            f"{path}: dataset format_version is {metadata.get('format_version')!r}, this ikrl reads {FORMAT_VERSION}"
        )
    if extra:
        raise ValueError(f"{path}: unexpected arrays {sorted(extra)}")
    _validate_arrays(metadata, arrays, where=str(path))
    for key, wanted in (expect or {}).items():
        if key not in metadata:
            raise ValueError(f"{path}: dataset metadata has no key {key!r} (expected {key}={wanted!r})")
        if _normalise(metadata[key]) != _normalise(wanted):
            raise ValueError(f"{path}: dataset has {key}={metadata[key]!r}, expected {key}={wanted!r}")
    return IKDataset(
        target=arrays["target"], ee=arrays["ee"], q=arrays["q"], action=arrays.get("action"), metadata=metadata
    )


# --------------------------------------------------------------------------- figure data


def uniform_end_effectors(
    n_joints: int, n_samples: int = 5_000, *, seed: int = 0, segment_length: float = 1.0
) -> np.ndarray:
    """Fig. 4.4a: end effectors (n_samples, 2) of uniformly sampled angles, divided by the reach N."""
    lengths = segment_lengths(n_joints, segment_length)
    q = _uniform_angles(np.random.default_rng(seed), n_samples, n_joints)
    return forward_kinematics(q, lengths) / reach(lengths)


def uniform_end_effector_std(
    n_joints_values: list[int] | tuple[int, ...] | range,
    n_samples: int = 10_000,
    *,
    seed: int = 0,
    segment_length: float = 1.0,
):
    """Fig. 4.4b: std of the normalised end effector (ee / N) in x and y per N.

    Returns a pandas DataFrame with columns ``n_joints``, ``std_x``, ``std_y`` (for unit
    segments both approach ``1 / sqrt(2 N)``). Each N uses its own generator
    ``default_rng([seed, N])``.
    """
    import pandas as pd

    rows = []
    for n_joints in n_joints_values:
        lengths = segment_lengths(int(n_joints), segment_length)
        q = _uniform_angles(np.random.default_rng([seed, int(n_joints)]), n_samples, int(n_joints))
        ee = forward_kinematics(q, lengths) / reach(lengths)
        rows.append({"n_joints": int(n_joints), "std_x": float(ee[:, 0].std()), "std_y": float(ee[:, 1].std())})
    return pd.DataFrame(rows, columns=["n_joints", "std_x", "std_y"])


def ccd_angle_pairs(
    n_samples: int = 13_000,
    *,
    seed: int = 0,
    n_joints: int = 2,
    joints: tuple[int, int] = (0, 1),
    segment_length: float = 1.0,
    max_iterations: int | None = None,
    epsilon: float = DEFAULT_EPSILON,
) -> np.ndarray:
    """Fig. 4.5: joint-angle pairs ``(q[j0], q[j1])`` (n_samples, 2) in [0, 2*pi) of Alg. 5 states.

    The states are CCD solutions from uniform start angles to eq. 4.4 points (Alg. 5's
    first CCD), the angles in "environment format" (absolute headings).
    """
    lengths = segment_lengths(n_joints, segment_length)
    budget = default_max_iterations(n_joints) if max_iterations is None else max_iterations
    _, q = _alg5_states(np.random.default_rng(seed), n_samples, lengths, budget, epsilon)
    return q[:, list(joints)]
