"""Tests of the classical IK solvers (CCD, FABRIK, DLS), their steps and SolverPolicy."""

from __future__ import annotations

import math

import numpy as np
import pytest

from ikrl.kinematics import forward_kinematics, joint_positions, wrap_to_2pi, wrap_to_pi
from ikrl.solvers import (
    SOLVERS,
    SolverPolicy,
    ccd,
    ccd_sweep,
    ccd_trajectory,
    default_max_iterations,
    dls,
    dls_step,
    fabrik,
    fabrik_iteration,
)
from ikrl.targets import sample_targets

NAMES = sorted(SOLVERS)
EPSILON = 0.1

# Share of eq. 4.4 targets (seed 0) solved from the straight pose within 20·N iterations.
# Measured: 100 % everywhere except CCD at N = 10 (97.8 %; 97.3-98.6 % over seeds 0-9, the
# misses lie near the rim |p| ~ N, where CCD converges slowly) and FABRIK at N = 2 (98.3 %;
# 97.2-98.6 %, misses within 0.4 of the base and nearly on the +x axis of the start pose).
MIN_SOLVED = {("ccd", 10): 0.97, ("fabrik", 2): 0.97}


def _straight(batch: int, n_joints: int) -> np.ndarray:
    return np.zeros((batch, n_joints))


@pytest.mark.parametrize("n_joints", [2, 10])
@pytest.mark.parametrize("name", NAMES)
def test_solves_thesis_targets_from_straight_pose(name: str, n_joints: int) -> None:
    targets = sample_targets(np.random.default_rng(0), 1000, n_joints)
    result = SOLVERS[name].solve(targets, _straight(1000, n_joints))
    budget = default_max_iterations(n_joints)
    assert budget == 20 * n_joints
    assert result.solved.mean() >= MIN_SOLVED.get((name, n_joints), 0.98)
    assert np.all(result.iterations <= budget)
    assert np.all(result.iterations[~result.solved] == budget)
    # The reported error is the real distance of the returned angles.
    distance = np.linalg.norm(forward_kinematics(result.angles) - targets, axis=-1)
    np.testing.assert_allclose(result.error, distance, atol=1e-12)
    np.testing.assert_array_equal(result.solved, result.error <= EPSILON)
    assert np.all((result.angles >= 0) & (result.angles < 2 * math.pi))
    assert result.angles.shape == (1000, n_joints) and result.iterations.dtype.kind == "i"


@pytest.mark.parametrize(("name", "n_joints"), sorted(MIN_SOLVED))
def test_success_rate_at_least_98_percent_over_ten_seeds(name: str, n_joints: int) -> None:
    # The two cells that sit at the 98 % bar with one seed of 1,000 targets: estimated on
    # 10 x 1,000 targets (seeds 0-9) the success rate clears it (CCD N=10 98.06 %, FABRIK N=2 98.2 %).
    targets = np.concatenate([sample_targets(np.random.default_rng(seed), 1000, n_joints) for seed in range(10)])
    result = SOLVERS[name].solve(targets, _straight(len(targets), n_joints))
    assert result.solved.mean() >= 0.98


@pytest.mark.parametrize("name", NAMES)
def test_target_at_end_effector_needs_no_iteration(name: str) -> None:
    rng = np.random.default_rng(1)
    q0 = rng.uniform(-10, 10, (50, 6))
    result = SOLVERS[name].solve(forward_kinematics(q0), q0)
    assert result.solved.all()
    np.testing.assert_array_equal(result.iterations, 0)
    np.testing.assert_allclose(result.angles, wrap_to_2pi(q0))


@pytest.mark.parametrize("name", NAMES)
def test_solved_samples_stop_early_and_stay_put(name: str) -> None:
    n_joints = 5
    targets = sample_targets(np.random.default_rng(2), 300, n_joints)
    q0 = _straight(300, n_joints)
    short = SOLVERS[name].solve(targets, q0, max_iterations=3)
    full = SOLVERS[name].solve(targets, q0)
    assert short.solved.any() and (full.iterations < default_max_iterations(n_joints)).all()
    # A sample solved within 3 iterations is frozen: more budget changes nothing for it.
    np.testing.assert_array_equal(full.angles[short.solved], short.angles[short.solved])
    np.testing.assert_array_equal(full.iterations[short.solved], short.iterations[short.solved])
    # An easy target next to the start takes a handful of iterations (CCD: 5), not the budget.
    near = SOLVERS[name].solve(np.array([[n_joints - 0.3, 0.4]]), _straight(1, n_joints))
    assert near.solved[0] and 1 <= near.iterations[0] <= 5


@pytest.mark.parametrize("name", NAMES)
def test_solve_loops_the_step(name: str) -> None:
    rng = np.random.default_rng(3)
    targets, q0 = sample_targets(rng, 100, 4), rng.uniform(0, 2 * math.pi, (100, 4))
    one = SOLVERS[name].solve(targets, q0, max_iterations=1)
    stepped = SOLVERS[name].step(q0, targets)
    moved = one.iterations == 1
    np.testing.assert_allclose(one.angles[moved], stepped[moved])


def test_ccd_sweep_by_hand() -> None:
    # N = 2, straight arm, target (0, 1). Joint 1 at (1, 0): from (1, 0) to (-1, 1) is 3pi/4,
    # so ee = (1 - sqrt(2)/2, sqrt(2)/2) at angle 3pi/8 seen from the base, and joint 0 adds
    # pi/8 to reach the +y axis: q = (pi/8, 3pi/4 + pi/8).
    q = ccd_sweep(np.zeros((1, 2)), np.array([[0.0, 1.0]]))
    np.testing.assert_allclose(q, [[math.pi / 8, 7 * math.pi / 8]], atol=1e-12)
    np.testing.assert_allclose(forward_kinematics(q), [[0.0, 2 * math.sin(math.pi / 8)]], atol=1e-12)


def _reference_ccd_sweep(q: np.ndarray, targets: np.ndarray) -> np.ndarray:
    """Alg. 4 as written: recompute every joint position before every joint update."""
    q = q.copy()
    for i in range(q.shape[1] - 1, -1, -1):
        points = joint_positions(q)
        current, wanted = points[:, -1] - points[:, i], targets - points[:, i]
        cross = current[:, 0] * wanted[:, 1] - current[:, 1] * wanted[:, 0]
        q[:, i:] += np.arctan2(cross, (current * wanted).sum(-1))[:, None]
    return wrap_to_2pi(q)


def test_ccd_sweep_matches_reference() -> None:
    rng = np.random.default_rng(4)
    targets, q = sample_targets(rng, 200, 10), rng.uniform(0, 2 * math.pi, (200, 10))
    np.testing.assert_allclose(wrap_to_pi(ccd_sweep(q, targets) - _reference_ccd_sweep(q, targets)), 0.0, atol=1e-10)


@pytest.mark.parametrize("n_joints", [2, 5])
@pytest.mark.parametrize("name", NAMES)
def test_unreachable_target_stretches_toward_it(name: str, n_joints: int) -> None:
    targets = np.array([[n_joints + 2.0, 1.0], [-(n_joints + 1.0), 0.0], [0.0, -(n_joints + 0.5)]])
    result = SOLVERS[name].solve(targets, _straight(3, n_joints))
    optimum = np.linalg.norm(targets, axis=-1) - n_joints
    assert not result.solved.any()
    assert np.all(result.error >= optimum - 1e-9) and np.all(result.error <= optimum + 0.05)
    ee = forward_kinematics(result.angles)
    bearing = wrap_to_pi(np.arctan2(ee[:, 1], ee[:, 0]) - np.arctan2(targets[:, 1], targets[:, 0]))
    np.testing.assert_allclose(bearing, 0.0, atol=0.01)


def test_fabrik_stretches_toward_unreachable_target_in_one_iteration() -> None:
    targets = np.array([[3.0, 4.0], [-7.0, 0.0]])
    q = fabrik_iteration(np.array([[0.3, 2.0, 4.0], [0.0, 0.0, 0.0]]), targets)
    np.testing.assert_allclose(q, wrap_to_2pi(np.arctan2(targets[:, 1:], targets[:, :1])).repeat(3, axis=1))


@pytest.mark.parametrize("n_joints", [2, 5, 10])
@pytest.mark.parametrize("name", NAMES)
def test_targets_on_the_line_of_the_straight_arm(name: str, n_joints: int) -> None:
    # Arm and target collinear: without the bend CCD and FABRIK stay on the line and DLS
    # cannot bend at all (see the module docstring).
    half = n_joints / 2
    targets = np.array([[half, 0.0], [-half, 0.0], [0.0, 0.0], [n_joints - 0.5, 0.0], [half, 1e-13]])
    result = SOLVERS[name].solve(targets, _straight(len(targets), n_joints))
    assert result.solved.all(), result.error


@pytest.mark.parametrize("name", NAMES)
def test_coincident_points_stay_finite(name: str) -> None:
    # Targets on a joint and on the base of a bent arm: zero-length vectors everywhere.
    q = np.array([[0.0, math.pi / 2, math.pi], [0.0, math.pi / 2, math.pi]])
    targets = np.array([[1.0, 0.0], [0.0, 0.0]])
    stepped = SOLVERS[name].step(q, targets)
    assert np.all(np.isfinite(stepped))
    assert SOLVERS[name].solve(targets, q).solved.all()


@pytest.mark.parametrize("name", NAMES)
def test_unequal_segment_lengths(name: str) -> None:
    lengths = np.array([1.0, 0.5, 2.0, 0.7])  # reach 4.2, inner reach 0
    targets = sample_targets(np.random.default_rng(5), 300, 4.1, min_radius=0.3)
    result = SOLVERS[name].solve(targets, _straight(300, 4), lengths)
    assert result.solved.mean() >= 0.98
    np.testing.assert_allclose(
        result.error, np.linalg.norm(forward_kinematics(result.angles, lengths) - targets, axis=-1)
    )


def test_dls_bends_the_straight_arm_and_clamps_its_step() -> None:
    targets = np.array([[2.0, 3.0]])
    q = dls_step(np.zeros((1, 6)), targets)
    assert np.unique(np.round(q, 12)).size == 6  # every heading distinct: no locked segments
    rng = np.random.default_rng(6)
    q0 = rng.uniform(0, 2 * math.pi, (200, 6))
    step = wrap_to_pi(dls_step(q0, sample_targets(rng, 200, 6), max_step=0.2) - q0)
    assert np.abs(step).max() <= 0.2 + 1e-12


def test_ccd_trajectory_of_figure_3_11() -> None:
    n_joints = 10
    target = np.array([-n_joints / 2, n_joints / 2])
    trajectory = ccd_trajectory(target, np.zeros(n_joints))
    np.testing.assert_allclose(trajectory.positions[0], [n_joints, 0.0])
    assert trajectory.solved and np.linalg.norm(trajectory.positions[-1] - target) <= EPSILON
    assert len(trajectory.positions) == len(trajectory.angles) == n_joints * trajectory.sweeps + 1
    np.testing.assert_allclose(forward_kinematics(trajectory.angles), trajectory.positions, atol=1e-9)
    # A CCD joint update never moves the end effector away from the target.
    assert np.all(np.diff(np.linalg.norm(trajectory.positions - target, axis=-1)) <= 1e-12)
    batched = ccd(target[None], np.zeros((1, n_joints)))
    assert batched.iterations[0] == trajectory.sweeps
    np.testing.assert_allclose(trajectory.angles[-1], batched.angles[0])


def _roll_out(policy: SolverPolicy, targets: np.ndarray, n_steps: int) -> tuple[np.ndarray, np.ndarray]:
    """The env's strategic dynamics, q <- (q + a) mod 2pi from q = 0, in float32 like the env."""
    q = np.zeros((len(targets), policy.n_joints), dtype=np.float32)
    done = np.zeros(len(targets), dtype=bool)
    actions = []
    for _ in range(n_steps):
        ee = forward_kinematics(q)
        done |= np.linalg.norm(ee - targets, axis=-1) <= EPSILON
        if done.all():
            break
        action = policy(np.concatenate((targets, ee, q), axis=-1).astype(np.float32))
        actions.append(action)
        q = np.where(done[:, None], q, wrap_to_2pi(q + action)).astype(np.float32)
    return done, np.concatenate(actions)


@pytest.mark.parametrize("name", NAMES)
def test_policy_reaches_targets_under_env_rules(name: str) -> None:
    n_joints = 5
    targets = sample_targets(np.random.default_rng(7), 300, n_joints)
    policy = SolverPolicy(name, n_joints)
    done, actions = _roll_out(policy, targets, 400)
    assert done.mean() >= 0.95
    assert actions.dtype == np.float32 and np.all(np.abs(actions) <= 1.0)


@pytest.mark.parametrize("name", NAMES)
def test_policy_respects_custom_bounds_and_single_observation(name: str) -> None:
    n_joints = 4
    rng = np.random.default_rng(8)
    q = rng.uniform(0, 2 * math.pi, (20, n_joints))
    observation = np.concatenate((sample_targets(rng, 20, n_joints), forward_kinematics(q), q), axis=-1)
    policy = SolverPolicy(name, n_joints, action_low=-0.1, action_high=0.2)
    actions = policy(observation)
    assert actions.shape == (20, n_joints) and actions.dtype == np.float32
    assert np.all((actions >= -0.1) & (actions <= 0.2))
    single = policy(observation[3])
    assert single.shape == (n_joints,)
    np.testing.assert_array_equal(single, actions[3])
    # Unclipped, the action is exactly the solver step.
    wide = SolverPolicy(name, n_joints, action_low=-4.0, action_high=4.0)(observation)
    np.testing.assert_allclose(wide, wrap_to_pi(SOLVERS[name].step(q, observation[:, :2]) - q), atol=1e-6)


@pytest.mark.parametrize(
    ("targets", "q0", "match"),
    [
        (np.zeros((3, 3)), np.zeros((3, 4)), "targets must have shape"),
        (np.zeros(2), np.zeros((1, 4)), "targets must have shape"),
        (np.zeros((3, 2)), np.zeros(4), "q0 must have shape"),
        (np.zeros((3, 2)), np.zeros((2, 4)), "q0 has 2 rows but targets has 3"),
        (np.array([[np.nan, 0.0]]), np.zeros((1, 4)), "targets contain non-finite"),
        (np.zeros((1, 2)), np.array([[0.0, np.inf, 0.0, 0.0]]), "q0 contains non-finite"),
    ],
)
@pytest.mark.parametrize("solve", [ccd, fabrik, dls])
def test_bad_inputs_raise(solve, targets: np.ndarray, q0: np.ndarray, match: str) -> None:
    with pytest.raises(ValueError, match=match):
        solve(targets, q0)


def test_bad_parameters_raise() -> None:
    targets, q0 = np.zeros((1, 2)), np.zeros((1, 3))
    with pytest.raises(ValueError, match="max_iterations"):
        ccd(targets, q0, max_iterations=-1)
    with pytest.raises(ValueError, match="epsilon"):
        fabrik(targets, q0, epsilon=0.0)
    with pytest.raises(ValueError, match="damping"):
        dls(targets, q0, damping=-1.0)
    with pytest.raises(ValueError, match="segment lengths"):
        ccd(targets, q0, lengths=[1.0, -1.0, 1.0])
    with pytest.raises(ValueError, match="q must have shape"):
        fabrik_iteration(np.zeros(3), targets)
    with pytest.raises(ValueError, match="unknown solver"):
        SolverPolicy("newton", 3)
    with pytest.raises(ValueError, match=r"observation must have shape \(B, 7\)"):
        SolverPolicy("ccd", 3)(np.zeros((2, 6)))
    with pytest.raises(ValueError, match="observation contains non-finite"):
        SolverPolicy("ccd", 3)(np.full(7, np.nan))
    with pytest.raises(ValueError, match="target must have shape"):
        ccd_trajectory(np.zeros(3), np.zeros(3))
