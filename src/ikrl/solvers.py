"""Classical inverse-kinematics solvers for the planar N-joint arm, batched over targets.

Angle convention (docs/thesis.md §1): ``q[:, i]`` is the **absolute** heading of segment ``i``
against +x, so ``ee = sum_i l_i (cos q_i, sin q_i)``. Rotating the physical joint ``i``
(at position ``p_i``, index 0 being the base) by ``d`` turns every segment after it,
i.e. adds ``d`` to ``q[:, i:]``.

Three solvers, each an iteration rule (a "step") looped by one shared driver that
freezes every sample as soon as its error is at most ``epsilon``:

* **CCD** (cyclic coordinate descent, thesis Alg. 4): one step is a sweep over the joints
  from the last to the first; joint ``i`` rotates by the signed angle between
  ``ee - p_i`` and ``target - p_i``. Because a sweep never moves the joints that are
  still to come (they lie before joint ``i``), their positions are computed once per
  sweep and the end effector is rotated in place, so a sweep costs O(N).
* **FABRIK** (forward and backward reaching IK): one step is a backward pass (put the end
  effector on the target and pull every joint toward its successor at segment length)
  and a forward pass (put the base back at the origin and push every joint out again).
  It works on joint positions; the angles are the headings of the resulting segments.
  A target beyond reach gets the arm stretched straight toward it.
* **DLS** (damped least squares): ``dq = J^T (J J^T + lambda^2 I)^-1 e`` with the 2 x N
  Jacobian of the end effector w.r.t. the absolute angles,
  ``d ee / d q_i = l_i (-sin q_i, cos q_i)``, and the step scaled down so that no joint
  turns by more than ``max_step``. With absolute angles ``dq_i`` depends on joint ``i``
  only through its own heading, so segments that share a heading get identical updates
  and stay locked together: from the straight start pose (all headings 0, ``J`` of rank
  one) DLS could only turn the arm rigidly about the base, never bend it, and a target
  on the arm's line gives ``dq = 0``. So where the arm is collinear and the target lies
  inside the reach (or on the line), the step first bends the arm into a shallow arc,
  consecutive headings ``UNLOCK_BEND`` apart, centred on the pose: every heading becomes
  distinct and ``J`` full rank, for an end-effector displacement of O(N^3 UNLOCK_BEND^2).

Degenerate lines: when the arm is collinear and the target lies on its line (e.g. the
straight start pose and a target on the +x axis), CCD only ever rotates by 0 or pi and
FABRIK keeps every point on the line, so neither can leave it. Their steps apply the
same arc there, unless the pose is already optimal (stretched toward a target at or
beyond the reach). Off that measure-zero set CCD and FABRIK run unmodified.

Every solver takes ``targets`` (B, 2) and start angles ``q0`` (B, N) and returns a
:class:`SolverResult`; the default budget is the thesis's 20·N iterations and the default
precision its 0.1. The single steps (:func:`ccd_sweep`, :func:`fabrik_iteration`,
:func:`dls_step`) are exposed for :class:`SolverPolicy`, which lets a solver play the
Gymnasium environment by the agent's rules (one step per environment step, actions
clipped to the action bounds). :data:`SOLVERS` maps the names to both forms.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from functools import partial

import numpy as np

from ikrl.kinematics import forward_kinematics, joint_positions, reach, segment_lengths, wrap_to_2pi, wrap_to_pi

DEFAULT_EPSILON = 0.1
DLS_DAMPING = 0.1
DLS_MAX_STEP = 0.5
UNLOCK_BEND = 0.05
# J J^T counts as singular below this share of its trace (exact ties give ~1e-32).
_SINGULAR_RATIO = 1e-12
# A target this close (relative to the reach) to the line of a collinear arm is on it.
_COLLINEAR_TOLERANCE = 1e-9
# Two points closer than this have no direction of their own (FABRIK).
_COINCIDENT = 1e-12

StepFunction = Callable[[np.ndarray, np.ndarray, np.ndarray], np.ndarray]
"""An iteration rule: ``(q (B, N), targets (B, 2), lengths (N,)) -> new q (B, N)``."""


@dataclass(frozen=True)
class SolverResult:
    """Outcome of a batched solve.

    ``angles`` (B, N): final absolute angles in [0, 2*pi). ``error`` (B,): final distance
    between end effector and target. ``iterations`` (B,): iterations (CCD sweeps) used
    until solved, ``max_iterations`` for the unsolved. ``solved`` (B,): ``error <= epsilon``.
    """

    angles: np.ndarray
    error: np.ndarray
    iterations: np.ndarray
    solved: np.ndarray


@dataclass(frozen=True)
class Solver:
    """A registry entry: the full batched solve and its single iteration step."""

    name: str
    solve: Callable[..., SolverResult]
    step: Callable[..., np.ndarray]


@dataclass(frozen=True)
class CCDTrajectory:
    """CCD path of one target, recorded after every single joint update.

    ``positions`` (K+1, 2) and ``angles`` (K+1, N) start with the initial pose; ``K`` is
    ``N * sweeps``. ``solved`` tells whether the last pose is within ``epsilon``.
    """

    positions: np.ndarray
    angles: np.ndarray
    sweeps: int
    solved: bool


def default_max_iterations(n_joints: int) -> int:
    """The thesis's budget: 20·N iterations (sweeps for CCD)."""
    return 20 * n_joints


# --------------------------------------------------------------------------- validation


def _as_batch(
    targets: np.ndarray, q: np.ndarray, lengths: float | np.ndarray, q_name: str
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Check shapes and finiteness; return float64 targets (B, 2), q (B, N), lengths (N,)."""
    targets = np.asarray(targets, dtype=np.float64)
    q = np.asarray(q, dtype=np.float64)
    if targets.ndim != 2 or targets.shape[1] != 2:
        raise ValueError(f"targets must have shape (B, 2), got {targets.shape}")
    if q.ndim != 2 or q.shape[1] < 1:
        raise ValueError(f"{q_name} must have shape (B, N) with N >= 1, got {q.shape}")
    if q.shape[0] != targets.shape[0]:
        raise ValueError(f"{q_name} has {q.shape[0]} rows but targets has {targets.shape[0]}")
    if not np.all(np.isfinite(targets)):
        raise ValueError("targets contain non-finite values")
    if not np.all(np.isfinite(q)):
        raise ValueError(f"{q_name} contains non-finite values")
    return targets, q, segment_lengths(q.shape[1], lengths)


def _check_budget(max_iterations: int | None, epsilon: float, n_joints: int) -> int:
    """Validate ``epsilon`` and return the iteration budget (20·N when ``None``)."""
    if not (math.isfinite(epsilon) and epsilon > 0):
        raise ValueError(f"epsilon must be finite and > 0, got {epsilon!r}")
    if max_iterations is None:
        return default_max_iterations(n_joints)
    if isinstance(max_iterations, bool) or not isinstance(max_iterations, (int, np.integer)) or max_iterations < 0:
        raise ValueError(f"max_iterations must be a non-negative integer or None, got {max_iterations!r}")
    return int(max_iterations)


def _check_dls_parameters(damping: float, max_step: float) -> None:
    if not (math.isfinite(damping) and damping > 0):
        raise ValueError(f"damping must be finite and > 0, got {damping!r}")
    if not (math.isfinite(max_step) and max_step > 0):
        raise ValueError(f"max_step must be finite and > 0, got {max_step!r}")


# --------------------------------------------------------------------------- shared driver


def _distance(q: np.ndarray, targets: np.ndarray, lengths: np.ndarray) -> np.ndarray:
    return np.linalg.norm(forward_kinematics(q, lengths) - targets, axis=-1)


def _iterate(
    step: StepFunction,
    targets: np.ndarray,
    q0: np.ndarray,
    lengths: np.ndarray,
    max_iterations: int,
    epsilon: float,
) -> SolverResult:
    """Loop ``step`` on the still-unsolved samples only, so that solved ones stay put."""
    q = wrap_to_2pi(q0)
    error = _distance(q, targets, lengths)
    solved = error <= epsilon
    iterations = np.zeros(len(targets), dtype=np.int64)
    active = np.flatnonzero(~solved)
    for iteration in range(1, max_iterations + 1):
        if active.size == 0:
            break
        q_active = step(q[active], targets[active], lengths)
        error_active = _distance(q_active, targets[active], lengths)
        q[active] = q_active
        error[active] = error_active
        iterations[active] = iteration
        done = error_active <= epsilon
        solved[active[done]] = True
        active = active[~done]
    return SolverResult(angles=q, error=error, iterations=iterations, solved=solved)


# --------------------------------------------------------------------------- degenerate poses


def _line_degeneracy(q: np.ndarray, targets: np.ndarray, lengths: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Masks (B,) ``collinear`` and ``stuck``.

    ``collinear``: all segments parallel or antiparallel, i.e. ``sum_i l_i^2 u_i u_i^T``
    (``u_i`` the segment directions; its eigenvalues equal those of ``J J^T``) has rank one.
    ``stuck``: collinear with the target on the same line through the base, and the pose
    not optimal. There every CCD rotation is 0 or pi, every FABRIK point stays on the line
    and the DLS error is orthogonal to the range of ``J``, so none of them can leave the
    line. Such a pose is optimal only stretched toward a target at or beyond the reach.
    """
    cos, sin = np.cos(q), np.sin(q)
    weights = lengths**2
    a, b, d = (weights * cos**2).sum(-1), (weights * cos * sin).sum(-1), (weights * sin**2).sum(-1)
    smallest_eigenvalue = 0.5 * (a + d - np.hypot(a - d, 2.0 * b))
    collinear = smallest_eigenvalue <= _SINGULAR_RATIO * (a + d)
    if not collinear.any():  # the usual case: skip the rest
        return collinear, collinear
    total = reach(lengths)
    offset = cos[:, 0] * targets[:, 1] - sin[:, 0] * targets[:, 0]
    on_line = collinear & (np.abs(offset) <= _COLLINEAR_TOLERANCE * total)
    ee = np.stack(((lengths * cos).sum(-1), (lengths * sin).sum(-1)), axis=-1)
    stretched_toward = (np.linalg.norm(ee, axis=-1) >= total * (1.0 - _COLLINEAR_TOLERANCE)) & (
        np.einsum("bj,bj->b", ee, targets) > 0
    )
    beyond_reach = np.linalg.norm(targets, axis=-1) >= total
    return collinear, on_line & ~(stretched_toward & beyond_reach)


def _bend(q: np.ndarray, rows: np.ndarray) -> np.ndarray:
    """Bend the selected rows into a shallow arc centred on their pose (distinct headings)."""
    if not rows.any():
        return q
    arc = UNLOCK_BEND * (np.arange(q.shape[1]) - 0.5 * (q.shape[1] - 1))
    return np.where(rows[:, None], q + arc, q)


def _leave_line(q: np.ndarray, targets: np.ndarray, lengths: np.ndarray) -> np.ndarray:
    """The CCD and FABRIK guard: bend the rows stuck on a line, keep the others."""
    _, stuck = _line_degeneracy(q, targets, lengths)
    return _bend(q, stuck)


# --------------------------------------------------------------------------- CCD


def _ccd_sweep_updates(
    q: np.ndarray, targets: np.ndarray, lengths: np.ndarray
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """One CCD sweep, last joint first.

    Returns the pose the sweep starts from (``q``, bent if it was stuck on a line), the
    rotation of every joint, ``deltas`` (B, N), and the end effector after each joint
    update in update order (joint N-1 first), ``ee_after`` (N, B, 2).
    """
    q = _leave_line(q, targets, lengths)
    n_joints = q.shape[1]
    # Joints 0..i do not move while joints i..N-1 are rotated, so one FK per sweep is enough.
    # Per-coordinate (N+1, B) arrays keep every per-joint slice contiguous.
    points_x, points_y = joint_positions(q, lengths).transpose(2, 1, 0).copy()
    ee_x, ee_y = points_x[-1], points_y[-1]
    target_x, target_y = targets[:, 0], targets[:, 1]
    deltas = np.empty((n_joints, len(q)))
    ee_after = np.empty((n_joints, len(q), 2))
    for k, i in enumerate(range(n_joints - 1, -1, -1)):
        current_x, current_y = ee_x - points_x[i], ee_y - points_y[i]
        wanted_x, wanted_y = target_x - points_x[i], target_y - points_y[i]
        # Signed angle from current to wanted; 0 when either vector vanishes.
        delta = np.arctan2(current_x * wanted_y - current_y * wanted_x, current_x * wanted_x + current_y * wanted_y)
        cos, sin = np.cos(delta), np.sin(delta)
        ee_x = points_x[i] + cos * current_x - sin * current_y
        ee_y = points_y[i] + sin * current_x + cos * current_y
        deltas[i] = delta
        ee_after[k, :, 0], ee_after[k, :, 1] = ee_x, ee_y
    return q, deltas.T, ee_after


def _ccd_sweep(q: np.ndarray, targets: np.ndarray, lengths: np.ndarray) -> np.ndarray:
    q, deltas, _ = _ccd_sweep_updates(q, targets, lengths)
    # Rotating joint i adds its delta to q[i:], so heading j turns by the sum of deltas[:j+1].
    return wrap_to_2pi(q + np.cumsum(deltas, axis=-1))


def ccd_sweep(q: np.ndarray, targets: np.ndarray, lengths: float | np.ndarray = 1.0) -> np.ndarray:
    """One CCD sweep (joints N-1 down to 0) of angles ``q`` (B, N) toward ``targets`` (B, 2)."""
    targets, q, lengths = _as_batch(targets, q, lengths, "q")
    return _ccd_sweep(q, targets, lengths)


def ccd(
    targets: np.ndarray,
    q0: np.ndarray,
    lengths: float | np.ndarray = 1.0,
    max_iterations: int | None = None,
    epsilon: float = DEFAULT_EPSILON,
) -> SolverResult:
    """Cyclic coordinate descent (thesis Alg. 4); ``iterations`` counts sweeps."""
    targets, q0, lengths = _as_batch(targets, q0, lengths, "q0")
    budget = _check_budget(max_iterations, epsilon, q0.shape[1])
    return _iterate(_ccd_sweep, targets, q0, lengths, budget, epsilon)


def ccd_trajectory(
    target: np.ndarray,
    q0: np.ndarray,
    lengths: float | np.ndarray = 1.0,
    max_iterations: int | None = None,
    epsilon: float = DEFAULT_EPSILON,
) -> CCDTrajectory:
    """CCD from angles ``q0`` (N,) to one ``target`` (2,), recording every joint update.

    It runs the same sweeps as :func:`ccd` and stops when :func:`ccd` would, so its last
    pose equals ``ccd(target[None], q0[None]).angles[0]``. (A bend off a degenerate line,
    see the module docstring, is not a joint update of its own: it shows in the next one.)
    """
    target = np.asarray(target, dtype=np.float64)
    q0 = np.asarray(q0, dtype=np.float64)
    if target.shape != (2,):
        raise ValueError(f"target must have shape (2,), got {target.shape}")
    if q0.ndim != 1:
        raise ValueError(f"q0 must have shape (N,), got {q0.shape}")
    targets, q, lengths = _as_batch(target[None], q0[None], lengths, "q0")
    n_joints = q.shape[1]
    budget = _check_budget(max_iterations, epsilon, n_joints)
    # Row k of the mask selects the joints already rotated after the k-th update (i >= N-1-k).
    rotated = np.arange(n_joints)[None, :] >= (n_joints - 1 - np.arange(n_joints))[:, None]
    q = wrap_to_2pi(q)
    positions, angles = [forward_kinematics(q, lengths)], [q]
    sweeps = 0
    while sweeps < budget and _distance(q, targets, lengths)[0] > epsilon:
        q, deltas, ee_after = _ccd_sweep_updates(q, targets, lengths)
        sweep_angles = wrap_to_2pi(q + np.cumsum(np.where(rotated, deltas, 0.0), axis=-1))
        positions.append(ee_after[:, 0])
        angles.append(sweep_angles)
        q = sweep_angles[-1:]
        sweeps += 1
    return CCDTrajectory(
        positions=np.concatenate(positions),
        angles=np.concatenate(angles),
        sweeps=sweeps,
        solved=bool(_distance(q, targets, lengths)[0] <= epsilon),
    )


# --------------------------------------------------------------------------- FABRIK


def _unit(vector: np.ndarray, fallback: np.ndarray) -> np.ndarray:
    """Unit vectors of ``vector`` (B, 2); ``fallback`` where it has no direction."""
    norm = np.linalg.norm(vector, axis=-1, keepdims=True)
    return np.where(norm > _COINCIDENT, vector / np.maximum(norm, _COINCIDENT), fallback)


def _fabrik_iteration(q: np.ndarray, targets: np.ndarray, lengths: np.ndarray) -> np.ndarray:
    q = _leave_line(q, targets, lengths)
    n_joints = q.shape[1]
    points = joint_positions(q, lengths)
    directions = np.stack((np.cos(q), np.sin(q)), axis=-1)  # (B, N, 2), segment i: p_i -> p_i+1
    # Backward: end effector onto the target, each joint pulled toward its new successor.
    # Where a joint lands on its successor the segment keeps its previous heading.
    points[:, -1] = targets
    for i in range(n_joints - 1, -1, -1):
        directions[:, i] = _unit(points[:, i + 1] - points[:, i], directions[:, i])
        points[:, i] = points[:, i + 1] - lengths[i] * directions[:, i]
    # Forward: base back to the origin, each joint pushed out from its new predecessor.
    points[:, 0] = 0.0
    for i in range(n_joints):
        directions[:, i] = _unit(points[:, i + 1] - points[:, i], directions[:, i])
        points[:, i + 1] = points[:, i] + lengths[i] * directions[:, i]
    q_new = np.arctan2(directions[..., 1], directions[..., 0])
    # Out of reach the best pose is the arm stretched straight toward the target.
    unreachable = np.linalg.norm(targets, axis=-1) > reach(lengths)
    toward = np.arctan2(targets[:, 1], targets[:, 0])
    q_new = np.where(unreachable[:, None], toward[:, None], q_new)
    return wrap_to_2pi(q_new)


def fabrik_iteration(q: np.ndarray, targets: np.ndarray, lengths: float | np.ndarray = 1.0) -> np.ndarray:
    """One FABRIK iteration (backward and forward pass) of angles ``q`` (B, N)."""
    targets, q, lengths = _as_batch(targets, q, lengths, "q")
    return _fabrik_iteration(q, targets, lengths)


def fabrik(
    targets: np.ndarray,
    q0: np.ndarray,
    lengths: float | np.ndarray = 1.0,
    max_iterations: int | None = None,
    epsilon: float = DEFAULT_EPSILON,
) -> SolverResult:
    """FABRIK with the base fixed at the origin; ``iterations`` counts backward+forward passes."""
    targets, q0, lengths = _as_batch(targets, q0, lengths, "q0")
    budget = _check_budget(max_iterations, epsilon, q0.shape[1])
    return _iterate(_fabrik_iteration, targets, q0, lengths, budget, epsilon)


# --------------------------------------------------------------------------- DLS


def _jacobian(q: np.ndarray, lengths: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Rows of the 2 x N Jacobian of ee w.r.t. absolute angles, each (B, N)."""
    return -lengths * np.sin(q), lengths * np.cos(q)


def _dls_step(
    q: np.ndarray,
    targets: np.ndarray,
    lengths: np.ndarray,
    damping: float = DLS_DAMPING,
    max_step: float = DLS_MAX_STEP,
) -> np.ndarray:
    # Equal headings get equal updates (see the module docstring), so a collinear arm must
    # be bent before it can fold toward a target inside its reach, or off its line.
    collinear, stuck = _line_degeneracy(q, targets, lengths)
    total = reach(lengths)
    distance = np.linalg.norm(targets, axis=-1)
    q = _bend(q, (collinear & (distance < total)) | stuck)
    # Aim at the nearest reachable point: the full Gauss-Newton step toward a target far
    # beyond reach overshoots the pointing direction and can cycle around it.
    aim = targets * np.minimum(1.0, total / np.maximum(distance, total))[:, None]
    jac_x, jac_y = _jacobian(q, lengths)
    # Entries of the symmetric 2 x 2 matrix J J^T = [[a, b], [b, d]].
    a, b, d = (jac_x**2).sum(-1), (jac_x * jac_y).sum(-1), (jac_y**2).sum(-1)
    # ee = sum_i l_i (cos q_i, sin q_i) = (J_y, -J_x) summed over the joints.
    error = aim - np.stack((jac_y.sum(-1), -jac_x.sum(-1)), axis=-1)
    a, d = a + damping**2, d + damping**2
    det = a * d - b * b  # >= damping^4 > 0: damping makes the 2 x 2 solve always well posed
    w_x = (d * error[:, 0] - b * error[:, 1]) / det
    w_y = (a * error[:, 1] - b * error[:, 0]) / det
    dq = jac_x * w_x[:, None] + jac_y * w_y[:, None]
    # Scale the whole step (keeping its direction) so that no joint turns more than max_step.
    largest = np.abs(dq).max(axis=-1, keepdims=True)
    dq = dq * (max_step / np.maximum(largest, max_step))
    return wrap_to_2pi(q + dq)


def dls_step(
    q: np.ndarray,
    targets: np.ndarray,
    lengths: float | np.ndarray = 1.0,
    damping: float = DLS_DAMPING,
    max_step: float = DLS_MAX_STEP,
) -> np.ndarray:
    """One damped-least-squares step of angles ``q`` (B, N) toward ``targets`` (B, 2)."""
    targets, q, lengths = _as_batch(targets, q, lengths, "q")
    _check_dls_parameters(damping, max_step)
    return _dls_step(q, targets, lengths, damping, max_step)


def dls(
    targets: np.ndarray,
    q0: np.ndarray,
    lengths: float | np.ndarray = 1.0,
    max_iterations: int | None = None,
    epsilon: float = DEFAULT_EPSILON,
    damping: float = DLS_DAMPING,
    max_step: float = DLS_MAX_STEP,
) -> SolverResult:
    """Damped least squares on the absolute-angle Jacobian (see the module docstring)."""
    targets, q0, lengths = _as_batch(targets, q0, lengths, "q0")
    budget = _check_budget(max_iterations, epsilon, q0.shape[1])
    _check_dls_parameters(damping, max_step)
    step = partial(_dls_step, damping=damping, max_step=max_step)
    return _iterate(step, targets, q0, lengths, budget, epsilon)


SOLVERS: dict[str, Solver] = {
    "ccd": Solver("ccd", ccd, ccd_sweep),
    "fabrik": Solver("fabrik", fabrik, fabrik_iteration),
    "dls": Solver("dls", dls, dls_step),
}


# --------------------------------------------------------------------------- policy


class SolverPolicy:
    """A classical solver playing ``ikrl/PlanarArm-v0`` in "strategic" mode.

    Maps observations (B, 4+N) = (target x, y, ee x, y, q) to actions (B, N) float32:
    one solver step from ``q`` toward the target, expressed as the wrapped angle change
    and clipped to the action bounds, so the env's ``q <- (q + a) mod 2*pi`` applies it
    under the same limits as the agent's. A single observation (4+N,) gives (N,).
    """

    def __init__(
        self,
        name: str,
        n_joints: int,
        segment_length: float | np.ndarray = 1.0,
        action_low: float = -1.0,
        action_high: float = 1.0,
    ) -> None:
        if name not in SOLVERS:
            raise ValueError(f"unknown solver {name!r}; expected one of {sorted(SOLVERS)}")
        if not action_low < action_high:
            raise ValueError(f"action_low must be < action_high, got {action_low} and {action_high}")
        self.name = name
        self.n_joints = n_joints
        self.lengths = segment_lengths(n_joints, segment_length)
        self.action_low = action_low
        self.action_high = action_high
        self._step = SOLVERS[name].step

    def __call__(self, observation: np.ndarray) -> np.ndarray:
        observation = np.asarray(observation, dtype=np.float64)
        single = observation.ndim == 1
        batch = observation[None] if single else observation
        width = 4 + self.n_joints
        if batch.ndim != 2 or batch.shape[1] != width:
            raise ValueError(f"observation must have shape (B, {width}) or ({width},), got {observation.shape}")
        if not np.all(np.isfinite(batch)):
            raise ValueError("observation contains non-finite values")
        q = batch[:, 4:]
        q_new = self._step(q, batch[:, :2], self.lengths)
        action = np.clip(wrap_to_pi(q_new - q), self.action_low, self.action_high).astype(np.float32)
        return action[0] if single else action
