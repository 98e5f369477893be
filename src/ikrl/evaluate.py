"""The one evaluation protocol of Table 6.1, shared by every row (policies and solvers).

From the start pose (all angles 0, end effector at (N*l, 0)) the policy is rolled out
towards each target of a K x K polar grid of cell centres, with the environment's
rules: budget ``n_time_steps`` (400) steps, success when the distance is <= epsilon
(0.1). Per target we record whether it was solved, the steps it took and the closest
distance reached during the episode (start included); per run the solved ratio and
the mean closest distance ("max eval R" of the thesis, lower is better).

The thesis's grid put 17 targets at the origin and counted the angle 0 twice
(docs/thesis.md §8.8); here every target is the centre of one polar cell:
radius ``(i + 1/2) * R / K`` for i < K and angle ``(j + 1/2) * 2*pi / K`` for j < K,
with ``R`` the arm's reach. Targets are ordered radius-major: ``index = i * K + j``.
"""

from __future__ import annotations

import re
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from typing import Any, SupportsFloat

import gymnasium
import numpy as np
import pandas as pd

from ikrl import ENV_ID
from ikrl.kinematics import reach, segment_lengths

Policy = Callable[[np.ndarray], np.ndarray]
"""Maps an observation batch (B, 4+N) to an action batch (B, N)."""

DEFAULT_GRID_SIZE = 17


def check_grid_memory(n_joints: int, grid_size: int, flag: str = "--grid-size") -> None:
    """Refuse, before any allocation, a grid whose targets cannot be held in this machine's available memory
    (``ikrl.data.available_memory``): ValueError naming ``flag``, the targets and both amounts. A lower bound
    per target: its polar and Cartesian coordinates and its episode's angles, observation and action, float64
    (a grid of 10^5 x 10^5 otherwise fails in numpy with a MemoryError traceback)."""
    from ikrl.data import available_memory, format_bytes

    targets = grid_size * grid_size
    needed = targets * 8 * (3 * n_joints + 12)
    available = available_memory()
    if available is not None and needed > available:
        raise ValueError(
            f"{flag} {grid_size}: its {targets} targets at N = {n_joints} need at least {format_bytes(needed)} of memory, "
            f"more than the {format_bytes(available)} this machine has available; use a smaller grid"
        )


@dataclass(frozen=True)
class PolarGrid:
    """Cell centres of a polar grid over the disc of radius ``max_radius``."""

    radii: np.ndarray  # (K_r,)
    angles: np.ndarray  # (K_a,)
    max_radius: float

    @classmethod
    def cell_centres(cls, max_radius: float, size: int = DEFAULT_GRID_SIZE, n_angles: int | None = None) -> PolarGrid:
        """``size`` radii x ``n_angles`` (default ``size``) angles, at the centres of equal cells."""
        n_angles = size if n_angles is None else n_angles
        if size < 1 or n_angles < 1:
            raise ValueError(f"grid size must be >= 1, got {size} x {n_angles}")
        if not max_radius > 0:
            raise ValueError(f"max_radius must be > 0, got {max_radius}")
        radii = (np.arange(size) + 0.5) / size * max_radius
        angles = (np.arange(n_angles) + 0.5) / n_angles * 2.0 * np.pi
        return cls(radii=radii, angles=angles, max_radius=float(max_radius))

    @property
    def shape(self) -> tuple[int, int]:
        return (self.radii.size, self.angles.size)

    @property
    def polar(self) -> tuple[np.ndarray, np.ndarray]:
        """Radius and angle of every target, flattened radius-major."""
        radius, angle = np.meshgrid(self.radii, self.angles, indexing="ij")
        return radius.ravel(), angle.ravel()

    @property
    def targets(self) -> np.ndarray:
        """Cartesian targets, shape (K_r * K_a, 2), radius-major."""
        radius, angle = self.polar
        return np.stack((radius * np.cos(angle), radius * np.sin(angle)), axis=-1)


@dataclass(frozen=True)
class Evaluation:
    """Per-target outcome of one evaluation on a polar grid."""

    grid: PolarGrid
    solved: np.ndarray  # (T,) bool
    steps: np.ndarray  # (T,) int: steps until success; the budget where unsolved
    min_distance: np.ndarray  # (T,) closest distance reached in the episode
    final_distance: np.ndarray  # (T,) distance at the episode's end
    visited_angles: np.ndarray | None = None  # (M, N) every state's angles, when recorded

    @property
    def solved_ratio(self) -> float:
        return float(self.solved.mean())

    @property
    def mean_min_distance(self) -> float:
        return float(self.min_distance.mean())

    def to_frame(self) -> pd.DataFrame:
        """One row per target, the format of ``results/.../evaluation/*.csv``."""
        radius, angle = self.grid.polar
        targets = self.grid.targets
        return pd.DataFrame(
            {
                "radius_index": np.repeat(np.arange(self.grid.shape[0]), self.grid.shape[1]),
                "angle_index": np.tile(np.arange(self.grid.shape[1]), self.grid.shape[0]),
                "radius": radius,
                "angle": angle,
                "max_radius": self.grid.max_radius,
                "target_x": targets[:, 0],
                "target_y": targets[:, 1],
                "solved": self.solved,
                "steps": self.steps,
                "min_distance": self.min_distance,
                "final_distance": self.final_distance,
            }
        )

    @classmethod
    def from_frame(cls, frame: pd.DataFrame) -> Evaluation:
        """Inverse of ``to_frame``; refuses a table that is not one complete, clean grid.

        A file cut short can still parse (a missing ring, a half row of NaN), so the
        cells must cover the grid exactly once, sit at the cell centres the grid's size
        implies, and hold no empty values.
        """
        required = [
            *("radius_index", "angle_index", "radius", "angle", "max_radius"),
            *("solved", "steps", "min_distance", "final_distance"),
        ]
        missing = sorted(set(required) - set(frame))
        if missing:
            raise ValueError(f"evaluation table lacks columns {missing}")
        empty = [column for column in required if frame[column].isna().any()]
        if empty or frame.empty:
            raise ValueError(
                f"evaluation table has empty values in columns {empty}" if empty else "evaluation table is empty"
            )
        if not frame["solved"].isin([True, False]).all():
            raise ValueError("evaluation table's 'solved' column is not boolean")
        _check_values(frame)
        n_radii, n_angles = int(frame["radius_index"].max()) + 1, int(frame["angle_index"].max()) + 1
        cells = set(zip(frame["radius_index"].astype(int), frame["angle_index"].astype(int)))
        if len(frame) != n_radii * n_angles or cells != {(i, j) for i in range(n_radii) for j in range(n_angles)}:
            raise ValueError(f"evaluation table does not cover a {n_radii} x {n_angles} polar grid exactly once")
        frame = frame.sort_values(["radius_index", "angle_index"])
        grid = PolarGrid.cell_centres(float(frame["max_radius"].iloc[0]), n_radii, n_angles)
        radius, angle = grid.polar
        if not (np.allclose(frame["radius"], radius) and np.allclose(frame["angle"], angle)):
            raise ValueError(f"evaluation table's targets are not the cell centres of a {n_radii} x {n_angles} grid")
        return cls(
            grid=grid,
            solved=frame["solved"].to_numpy(dtype=bool),
            steps=frame["steps"].to_numpy(dtype=int),
            min_distance=frame["min_distance"].to_numpy(dtype=float),
            final_distance=frame["final_distance"].to_numpy(dtype=float),
        )


RUN_KEYS = ("variant", "n_joints", "seed")
"""Columns that say which run an evaluation file belongs to."""

PROVENANCE = ("source", "segment_length", "epsilon", "n_time_steps")
"""Columns that say what made an evaluation file: ``source`` "policy" (a SAC checkpoint, variant
from ``ikrl.variants``) or "solver" (``ikrl.solvers``), the arm's segment length, and the task's
success radius and episode length."""

ORIGIN = ("config_name", "checkpoint_sha256", "training_budget", "trained_episodes", "trained_env_steps")
"""Columns that say where an evaluation came from (:class:`Origin`): the workflow config it was made for, the
SHA-256 of the checkpoint's bytes, the training budget its config set and what the checkpoint reached."""

NO_CHECKPOINT = "-"
"""``checkpoint_sha256`` and ``training_budget`` of a classical solver's evaluation: nothing was trained."""

UNNAMED_CONFIG = "unnamed"
"""``config_name`` of an evaluation made by hand, with neither ``--config-name`` nor ``--job``."""


@dataclass(frozen=True)
class Origin:
    """Where one evaluation came from: its config's name, and for a policy its checkpoint (content hash),
    the training budget the checkpoint's config set (``training_budget``: "5000 episodes", or "1000000
    episodes or 45000 env steps" where ``max_env_steps`` ends the run) and what it reached."""

    config_name: str
    checkpoint_sha256: str = NO_CHECKPOINT
    training_budget: str = NO_CHECKPOINT
    trained_episodes: int = 0
    trained_env_steps: int = 0

    @classmethod
    def of_checkpoint(cls, path, metadata: dict, config_name: str) -> Origin:
        """A SAC checkpoint's origin, from its bytes (``path``) and its metadata (``ikrl.sac.checkpoint``)."""
        config = metadata.get("config") or {}
        episodes, env_steps = metadata.get("episodes_trained"), metadata.get("env_steps")
        if episodes is None or env_steps is None or "n_episodes" not in config:
            raise ValueError(f"checkpoint {path} does not record the training budget it reached; retrain it")
        return cls(
            config_name=config_name,
            checkpoint_sha256=file_sha256(path),
            training_budget=training_budget(config["n_episodes"], config.get("max_env_steps")),
            trained_episodes=int(episodes),
            trained_env_steps=int(env_steps),
        )

    def as_dict(self) -> dict[str, object]:
        return {name: getattr(self, name) for name in ORIGIN}


def training_budget(n_episodes: int, max_env_steps: int | None) -> str:
    """The budget a SAC config sets, as evaluation files record it: "5000 episodes" or
    "1000000 episodes or 45000 env steps" (the run stops at whichever comes first)."""
    budget = f"{int(n_episodes)} episodes"
    return budget if max_env_steps is None else f"{budget} or {int(max_env_steps)} env steps"


def file_sha256(path) -> str:
    """The SHA-256 of a file's bytes, as hex."""
    import hashlib

    digest = hashlib.sha256()
    with open(path, "rb") as handle:
        for block in iter(lambda: handle.read(1 << 20), b""):
            digest.update(block)
    return digest.hexdigest()


def _check_values(frame: pd.DataFrame) -> None:
    """Values no evaluation can produce: ValueError naming the column."""
    for column in ("min_distance", "final_distance", "max_radius", "radius", "steps"):
        values = pd.to_numeric(frame[column], errors="coerce").to_numpy(dtype=float)
        if not np.isfinite(values).all():
            raise ValueError(f"evaluation table's {column!r} column holds a non-number, NaN or infinity")
        if (values < 0).any():
            raise ValueError(f"evaluation table's {column!r} column holds a negative value ({values.min()})")
    steps = frame["steps"].to_numpy(dtype=float)
    if not np.array_equal(steps, np.round(steps)):
        raise ValueError("evaluation table's 'steps' column holds a non-integer")


def evaluation_table(
    evaluation: Evaluation,
    *,
    variant: str,
    n_joints: int,
    seed: int,
    source: str,
    segment_length: float,
    epsilon: float,
    n_time_steps: int,
    origin: Origin,
) -> pd.DataFrame:
    """The per-target CSV of one run: its keys (``RUN_KEYS``), what made it (``PROVENANCE``), where it came
    from (``ORIGIN``), the grid rows."""
    frame = evaluation.to_frame()
    keys = {"variant": variant, "n_joints": int(n_joints), "seed": int(seed), "source": source,
            "segment_length": float(segment_length), "epsilon": float(epsilon), "n_time_steps": int(n_time_steps),
            **origin.as_dict()}  # fmt: skip
    for i, (name, value) in enumerate(keys.items()):
        frame.insert(i, name, value)
    return frame


def _check_provenance(frame: pd.DataFrame) -> None:
    """An evaluation file's keys: one value each, possible, and consistent with the registries and its grid."""
    from ikrl.solvers import SOLVERS
    from ikrl.variants import POLICY_VARIANTS

    missing = sorted(set(PROVENANCE) - set(frame.columns))
    if missing:
        raise ValueError(f"missing the provenance columns {missing} (written by an older ikrl: rerun its evaluation)")
    row = frame.iloc[0]
    variant, source = str(row["variant"]), str(row["source"])
    registry: dict[str, Mapping[str, Any]] = {"policy": POLICY_VARIANTS, "solver": SOLVERS}
    if source not in registry:
        raise ValueError(f"source {source!r} is neither 'policy' nor 'solver'")
    if variant not in registry[source]:
        raise ValueError(f"variant {variant!r} is not a registered {source} ({sorted(registry[source])})")
    numbers = {name: pd.to_numeric(pd.Series([row[name]]), errors="coerce").iloc[0]
               for name in ("n_joints", "seed", "segment_length", "epsilon", "n_time_steps")}  # fmt: skip
    for name, low in (("n_joints", 1), ("seed", 0), ("n_time_steps", 1)):
        value = numbers[name]
        if not (np.isfinite(value) and value == int(value) and value >= low):
            raise ValueError(f"column {name!r} must be an integer >= {low}, got {row[name]!r}")
    for name in ("segment_length", "epsilon"):
        if not (np.isfinite(numbers[name]) and numbers[name] > 0):
            raise ValueError(f"column {name!r} must be a number > 0, got {row[name]!r}")
    reach = numbers["n_joints"] * numbers["segment_length"]
    if not np.isclose(float(row["max_radius"]), reach, rtol=1e-9):
        raise ValueError(
            f"its grid's radius {row['max_radius']} is not the reach {reach:g} of N = {int(numbers['n_joints'])} "
            f"segments of length {numbers['segment_length']:g}"
        )
    if int(frame["steps"].max()) > numbers["n_time_steps"]:
        raise ValueError(f"'steps' exceeds the episode length n_time_steps = {int(numbers['n_time_steps'])}")
    if (frame["solved"].astype(bool) & (frame["min_distance"] > numbers["epsilon"] * (1 + 1e-9))).any():
        raise ValueError(f"a target marked solved has min_distance above epsilon = {numbers['epsilon']}")


_SHA256 = re.compile(r"[0-9a-f]{64}")


def _check_origin(frame: pd.DataFrame) -> None:
    """An evaluation file's origin (``ORIGIN``): present, and possible for its source (a policy's checkpoint
    hash and budget; a solver's nothing trained)."""
    missing = [column for column in ORIGIN if column not in frame.columns]
    if missing:
        raise ValueError(
            f"missing the origin columns {missing} (written by an older ikrl, before evaluation files recorded "
            "their config, checkpoint and training budget: rerun its evaluation)"
        )
    row = frame.iloc[0]
    text = {name: row[name] for name in ("config_name", "checkpoint_sha256", "training_budget")}
    for name, value in text.items():
        if not isinstance(value, str) or not value.strip():
            raise ValueError(f"column {name!r} is empty")
    numbers = {name: pd.to_numeric(pd.Series([row[name]]), errors="coerce").iloc[0]
               for name in ("trained_episodes", "trained_env_steps")}  # fmt: skip
    for name, value in numbers.items():
        if not (np.isfinite(value) and value == int(value) and value >= 0):
            raise ValueError(f"column {name!r} must be an integer >= 0, got {row[name]}")
    if row["source"] == "solver":
        trained = {**{k: text[k] for k in ("checkpoint_sha256", "training_budget")}, **numbers}
        if trained != {"checkpoint_sha256": NO_CHECKPOINT, "training_budget": NO_CHECKPOINT,
                       "trained_episodes": 0, "trained_env_steps": 0}:  # fmt: skip
            raise ValueError(f"a solver's evaluation records a checkpoint or training ({trained})")
        return
    if not _SHA256.fullmatch(text["checkpoint_sha256"]):
        raise ValueError(f"column 'checkpoint_sha256' is not a SHA-256 in hex, got {text['checkpoint_sha256']!r}")
    if numbers["trained_episodes"] < 1 or numbers["trained_env_steps"] < numbers["trained_episodes"]:
        raise ValueError(
            f"a policy trained for {int(numbers['trained_episodes'])} episodes and "
            f"{int(numbers['trained_env_steps'])} env steps is impossible (at least 1 episode, 1 step each)"
        )


# Read as text whatever they hold (a config named "1", a hash of digits), not as numbers.
_TEXT_COLUMNS = {"variant": str, "source": str, "config_name": str, "checkpoint_sha256": str, "training_budget": str}


def read_evaluation_file(path) -> pd.DataFrame:
    """Read one per-target evaluation CSV; a missing, truncated or garbled file is named.

    The file must be complete as the writer leaves it (``ikrl.validation.check_complete_csv``: every row
    as long as the header, the last one ended), describe exactly one run (``RUN_KEYS``, ``PROVENANCE``,
    ``ORIGIN``) over a full polar grid with possible values, its variant registered for its source and its
    grid the arm's reach.
    """
    from ikrl.validation import read_complete_csv

    try:
        frame = read_complete_csv(path, dtype=_TEXT_COLUMNS)
        missing = set(RUN_KEYS) - set(frame.columns)
        if missing:
            raise ValueError(f"missing columns {sorted(missing)}")
        if frame.empty:
            raise ValueError("it has a header and no rows")
        keys = [column for column in (*RUN_KEYS, *PROVENANCE, *ORIGIN) if column in frame.columns]
        runs = frame[keys].drop_duplicates()
        if len(runs) != 1:
            raise ValueError(f"it mixes runs {runs.to_dict('records')}")
        Evaluation.from_frame(frame)  # checks the grid columns, completeness and values
        _check_provenance(frame)
        _check_origin(frame)
    except (ValueError, OSError, pd.errors.ParserError) as error:
        raise ValueError(f"evaluation file {path} is unreadable or incomplete: {error}") from error
    return frame


def evaluate_policy(
    policy: Policy,
    n_joints: int,
    *,
    segment_length: float = 1.0,
    grid_size: int = DEFAULT_GRID_SIZE,
    n_time_steps: int = 400,
    epsilon: float = 0.1,
    env_kwargs: dict | None = None,
    record_angles: bool = False,
) -> Evaluation:
    """Roll ``policy`` out from the zero pose to every target of the polar grid at once.

    All targets run in one batched environment; an arm's outcome is frozen at its first
    success (the vector env's next-step autoreset then restarts it, which is ignored).
    With ``record_angles`` the joint angles of every state an arm visits (start
    included) are kept, for the angle-pair histograms (Fig. 5.13 / 6.2).
    """
    lengths = segment_lengths(n_joints, segment_length)
    grid = PolarGrid.cell_centres(reach(lengths), grid_size)
    start = np.zeros((grid.targets.shape[0], n_joints))
    solved, steps, min_distance, final_distance, visited = _roll_out_to_targets(
        policy, n_joints, grid.targets, start, segment_length, n_time_steps, epsilon, env_kwargs, record_angles
    )
    return Evaluation(
        grid=grid,
        solved=solved,
        steps=steps,
        min_distance=min_distance,
        final_distance=final_distance,
        visited_angles=visited,
    )


def _roll_out_to_targets(
    policy: Policy,
    n_joints: int,
    targets: np.ndarray,
    start_angles: np.ndarray,
    segment_length: float,
    n_time_steps: int,
    epsilon: float,
    env_kwargs: dict | None,
    record_angles: bool,
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray | None]:
    """Each target's arm from its start pose, all in one batched env: solved, steps, closest and final distance,
    and the visited angles (``record_angles``) or None."""
    n_targets = targets.shape[0]
    envs = gymnasium.make_vec(
        ENV_ID,
        num_envs=n_targets,
        vectorization_mode="vector_entry_point",
        n_joints=n_joints,
        segment_length=segment_length,
        n_time_steps=n_time_steps,
        epsilon=epsilon,
        **(env_kwargs or {}),
    )
    try:
        observation, info = envs.reset(options={"target": targets, "angles": start_angles})
        distance = np.asarray(info["distance"], dtype=float)
        min_distance = distance.copy()
        final_distance = distance.copy()
        steps = np.full(n_targets, n_time_steps, dtype=int)
        solved = np.zeros(n_targets, dtype=bool)
        running = np.ones(n_targets, dtype=bool)
        visited = [observation[:, 4:].copy()] if record_angles else []
        for step in range(1, n_time_steps + 1):
            observation, _, terminated, truncated, info = envs.step(policy(observation))
            if record_angles:
                visited.append(observation[running, 4:].copy())
            distance = np.asarray(info["distance"], dtype=float)
            min_distance[running] = np.minimum(min_distance[running], distance[running])
            final_distance[running] = distance[running]
            newly_solved = running & terminated
            solved |= newly_solved
            steps[newly_solved] = step
            running &= ~(terminated | truncated)
            if not running.any():
                break
    finally:
        envs.close()
    return solved, steps, min_distance, final_distance, np.concatenate(visited) if record_angles else None


# Table 6.1's protocol, then the departures from it that robustness_rows measures with no retraining: a stricter
# and a looser success radius on the same grid, and targets drawn by eq. 4.4 from random start poses.
ROBUSTNESS_SETTINGS = ("grid", "grid, half epsilon", "grid, double epsilon", "eq. 4.4 targets, random starts")


def robustness_rows(
    policy: Policy,
    n_joints: int,
    seed: int,
    *,
    segment_length: float = 1.0,
    grid_size: int = DEFAULT_GRID_SIZE,
    n_time_steps: int = 400,
    epsilon: float = 0.1,
    env_kwargs: dict | None = None,
) -> list[dict]:
    """A row per ``ROBUSTNESS_SETTINGS`` entry: the solved ratio and mean closest distance of ``policy``.

    The grid rows start from the zero pose (as Table 6.1); the last draws as many targets as the grid has by
    eq. 4.4 and a start pose per target with every angle uniform in [0, 2 pi), both from a generator seeded by
    ``seed`` (the policy's training seed, so every variant's seed s meets the same targets and poses).
    """
    from ikrl.targets import sample_targets

    lengths = segment_lengths(n_joints, segment_length)
    grid = PolarGrid.cell_centres(reach(lengths), grid_size).targets
    zero = np.zeros((grid.shape[0], n_joints))
    rng = np.random.default_rng(seed)
    drawn = sample_targets(rng, grid.shape[0], reach(lengths))
    starts = rng.uniform(0.0, 2.0 * np.pi, (grid.shape[0], n_joints))
    cases = zip(ROBUSTNESS_SETTINGS, (grid, grid, grid, drawn), (zero, zero, zero, starts),
                (epsilon, epsilon / 2, epsilon * 2, epsilon))  # fmt: skip
    rows = []
    for setting, targets, start, eps in cases:
        solved, _, min_distance, _, _ = _roll_out_to_targets(
            policy, n_joints, targets, start, segment_length, n_time_steps, eps, env_kwargs, False
        )
        rows.append({"setting": setting, "epsilon": eps, "targets": targets.shape[0],
                     "solved_ratio": float(solved.mean()), "min_distance": float(min_distance.mean())})  # fmt: skip
    return rows


def save_visited_angles(evaluation: Evaluation, path) -> None:
    """The angles of every state the evaluation visited (Fig. 5.13 / 6.2), an (M, N) float32 ``.npy``,
    written atomically."""
    from ikrl.io import atomic_output

    if evaluation.visited_angles is None:
        raise ValueError("the evaluation recorded no visited angles (evaluate_policy(record_angles=True))")
    with atomic_output(path) as tmp:
        with open(tmp, "wb") as handle:
            np.save(handle, evaluation.visited_angles.astype(np.float32))


def inference_target(n_joints: int, segment_length: float = 1.0) -> np.ndarray:
    """The one target of the single-episode figures (Fig. 3.11, 5.7, 5.8): (-1/2, 1/2) times the arm's reach,
    reached from the zero pose (end effector at (reach, 0))."""
    arm_reach = n_joints * segment_length
    return np.array([-0.5 * arm_reach, 0.5 * arm_reach])


def rollout(
    policy: Policy,
    n_joints: int,
    target: tuple[float, float] | np.ndarray,
    *,
    segment_length: float = 1.0,
    n_time_steps: int = 400,
    epsilon: float = 0.1,
    env_kwargs: dict | None = None,
) -> pd.DataFrame:
    """One episode from the zero pose to ``target`` (Fig. 5.7 / 5.8): a row per state.

    Row 0 is the start; columns step, distance, reward (NaN at the start), target_x,
    target_y, ee_x, ee_y, q_0 .. q_{N-1}. The episode ends at success or after ``n_time_steps`` steps.
    """
    env = gymnasium.make(
        ENV_ID,
        n_joints=n_joints,
        segment_length=segment_length,
        n_time_steps=n_time_steps,
        epsilon=epsilon,
        **(env_kwargs or {}),
    )
    try:
        observation, info = env.reset(options={"target": np.asarray(target, dtype=float), "angles": np.zeros(n_joints)})
        states: list[np.ndarray] = [observation]
        rewards: list[SupportsFloat] = [np.nan]
        distances = [info["distance"]]
        for _ in range(n_time_steps):
            action = np.asarray(policy(observation[None]))[0]
            observation, reward, terminated, truncated, info = env.step(action)
            states.append(observation)
            rewards.append(reward)
            distances.append(info["distance"])
            if terminated or truncated:
                break
    finally:
        env.close()
    visited_states = np.asarray(states, dtype=float)
    frame = pd.DataFrame({"step": np.arange(len(visited_states)), "distance": distances, "reward": rewards})
    frame["target_x"], frame["target_y"] = visited_states[:, 0], visited_states[:, 1]
    frame["ee_x"], frame["ee_y"] = visited_states[:, 2], visited_states[:, 3]
    for joint in range(n_joints):
        frame[f"q_{joint}"] = visited_states[:, 4 + joint]
    return frame


def solve_grid(
    solver: str,
    n_joints: int,
    *,
    segment_length: float = 1.0,
    grid_size: int = DEFAULT_GRID_SIZE,
    budget_factor: int = 20,
    epsilon: float = 0.1,
) -> pd.DataFrame:
    """Solve every grid target unconstrained from the zero pose (Fig. 3.12 / 6.1).

    Unlike :func:`evaluate_policy` the solver is not bound by the env's action limits:
    this is how many iterations (CCD sweeps) the expert itself needs, with the thesis's
    budget of ``budget_factor * N``.
    """
    from ikrl.solvers import SOLVERS

    if solver not in SOLVERS:
        raise ValueError(f"unknown solver {solver!r}; expected one of {sorted(SOLVERS)}")
    lengths = segment_lengths(n_joints, segment_length)
    grid = PolarGrid.cell_centres(reach(lengths), grid_size)
    budget = budget_factor * n_joints
    result = SOLVERS[solver].solve(
        grid.targets, np.zeros((grid.targets.shape[0], n_joints)), lengths, max_iterations=budget, epsilon=epsilon
    )
    frame = Evaluation(
        grid=grid, solved=result.solved, steps=result.iterations, min_distance=result.error, final_distance=result.error
    ).to_frame()
    frame = frame.drop(columns=["min_distance"]).rename(columns={"steps": "iterations", "final_distance": "error"})
    frame.insert(0, "budget", budget)
    frame.insert(0, "n_joints", n_joints)
    frame.insert(0, "solver", solver)
    return frame


def ccd_runtime(
    n_joints_values: list[int],
    *,
    n_targets: int = 200,
    seed: int = 0,
    budget_factor: int = 20,
    epsilon: float = 0.1,
) -> pd.DataFrame:
    """Wall time of single-target CCD solves from the zero pose, per N (Fig. 4.6).

    Targets are drawn by eq. 4.4 from a generator seeded by ``seed``. Each target is
    solved alone (batch of one), as the thesis timed it, so the numbers are per-target
    latencies, not the batched throughput of ``benchmarks/bench_solvers.py``.
    """
    import time

    from ikrl.solvers import ccd
    from ikrl.targets import sample_targets

    rng = np.random.default_rng(seed)
    rows = []
    for n_joints in n_joints_values:
        lengths = segment_lengths(n_joints)
        targets = sample_targets(rng, n_targets, reach(lengths))
        q0 = np.zeros((1, n_joints))
        ccd(targets[:1], q0, lengths, max_iterations=budget_factor * n_joints, epsilon=epsilon)  # warm-up
        for index, target in enumerate(targets):
            start = time.perf_counter()
            result = ccd(target[None], q0, lengths, max_iterations=budget_factor * n_joints, epsilon=epsilon)
            seconds = time.perf_counter() - start
            rows.append(
                {
                    "n_joints": n_joints,
                    "target_index": index,
                    "seconds": seconds,
                    "sweeps": int(result.iterations[0]),
                    "solved": bool(result.solved[0]),
                }
            )
    return pd.DataFrame(rows)
