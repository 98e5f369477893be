"""Tests of ikrl.evaluate: the polar grid, the Table 6.1 roll-out protocol, solve_grid, ccd_runtime.

Expectations are derived by hand: a policy that never moves keeps the end effector at
(N*l, 0), so its closest distance to each target is |(N*l, 0) - target|; a scripted
"one_shot" policy puts the arm exactly on a target (closed-form two-link IK) at a
chosen step, so the step count and per-target bookkeeping are known in advance.
"""

from __future__ import annotations

import math

import numpy as np
import pandas as pd
import pytest

from ikrl.evaluate import (
    ROBUSTNESS_SETTINGS,
    Evaluation,
    PolarGrid,
    ccd_runtime,
    evaluate_policy,
    robustness_rows,
    solve_grid,
)
from ikrl.kinematics import forward_kinematics, wrap_to_pi
from ikrl.solvers import SolverPolicy
from ikrl.targets import sample_targets

TWO_PI = 2.0 * math.pi


def _distance_from(point, targets):
    return np.hypot(targets[:, 0] - point[0], targets[:, 1] - point[1])


def _two_link_ik(target):
    """Closed-form IK of two unit segments with absolute angles: q = phi -+ acos(r / 2)."""
    r, phi = math.hypot(*target), math.atan2(target[1], target[0])
    bend = math.acos(r / 2.0)
    return np.array([phi - bend, phi + bend])


def _zero_policy(n_joints):
    return lambda observation: np.zeros((observation.shape[0], n_joints), dtype=np.float32)


# --------------------------------------------------------------------------- grid geometry


def test_cell_centres_hand_computed():
    grid = PolarGrid.cell_centres(3.0, 5)
    np.testing.assert_allclose(grid.radii, [0.3, 0.9, 1.5, 2.1, 2.7])
    np.testing.assert_allclose(grid.angles, np.array([0.5, 1.5, 2.5, 3.5, 4.5]) * TWO_PI / 5)
    assert grid.max_radius == 3.0
    assert grid.shape == (5, 5)


@pytest.mark.parametrize(("max_radius", "size"), [(2.0, 17), (10.0, 17), (1.5, 4), (3.0, 1)])
def test_grid_targets_geometry(max_radius, size):
    grid = PolarGrid.cell_centres(max_radius, size)
    targets = grid.targets
    assert targets.shape == (size * size, 2)
    norms = np.linalg.norm(targets, axis=1)
    assert np.all(norms > 0) and np.all(norms < max_radius)
    assert norms.min() == pytest.approx(max_radius / (2 * size))  # nothing at the origin
    assert len(np.unique(np.round(targets, 9), axis=0)) == size * size  # no duplicate target
    # Angles: K distinct values strictly inside (0, 2*pi), so 0 and 2*pi are not both present.
    assert np.all(grid.angles > 0) and np.all(grid.angles < TWO_PI)
    directions = np.round(np.mod(np.arctan2(targets[:, 1], targets[:, 0]), TWO_PI), 9)
    assert len(np.unique(np.mod(directions, np.round(TWO_PI, 9)))) == size


@pytest.mark.parametrize("size", [2, 9, 17])
def test_grid_cells_are_equally_spaced(size):
    grid = PolarGrid.cell_centres(4.0, size)
    np.testing.assert_allclose(np.diff(grid.radii), 4.0 / size)
    np.testing.assert_allclose(np.diff(grid.angles), TWO_PI / size)
    # The gap across the 0 / 2*pi seam is one cell too: the angle 0 is not counted twice.
    assert grid.angles[0] + TWO_PI - grid.angles[-1] == pytest.approx(TWO_PI / size)
    # Half a cell from either border.
    assert grid.radii[0] == pytest.approx(2.0 / size)
    assert 4.0 - grid.radii[-1] == pytest.approx(2.0 / size)


def test_grid_is_radius_major():
    grid = PolarGrid.cell_centres(2.0, 4)
    radius, angle = grid.polar
    targets = grid.targets
    for i in range(4):
        for j in range(4):
            k = i * 4 + j
            assert radius[k] == grid.radii[i] and angle[k] == grid.angles[j]
            np.testing.assert_allclose(
                targets[k], grid.radii[i] * np.array([math.cos(grid.angles[j]), math.sin(grid.angles[j])])
            )


@pytest.mark.parametrize(("max_radius", "size"), [(2.0, 0), (2.0, -3), (0.0, 5), (-1.0, 5)])
def test_grid_rejects_bad_arguments(max_radius, size):
    with pytest.raises(ValueError):
        PolarGrid.cell_centres(max_radius, size)


# --------------------------------------------------------------------------- evaluate_policy


@pytest.mark.parametrize(("n_joints", "segment_length"), [(2, 1.0), (3, 0.5), (5, 1.0)])
def test_zero_policy_never_solves(n_joints, segment_length):
    budget = 25
    evaluation = evaluate_policy(
        _zero_policy(n_joints), n_joints, segment_length=segment_length, grid_size=7, n_time_steps=budget
    )
    reach = n_joints * segment_length
    assert evaluation.grid.max_radius == pytest.approx(reach)
    targets = evaluation.grid.targets
    np.testing.assert_allclose(targets, PolarGrid.cell_centres(reach, 7).targets)
    start_distance = _distance_from((reach, 0.0), targets)
    assert evaluation.solved.shape == (49,) and not evaluation.solved.any()
    assert evaluation.solved_ratio == 0.0
    np.testing.assert_array_equal(evaluation.steps, budget)
    np.testing.assert_allclose(evaluation.min_distance, start_distance, rtol=1e-9)
    np.testing.assert_allclose(evaluation.final_distance, start_distance, rtol=1e-9)
    assert evaluation.mean_min_distance == pytest.approx(start_distance.mean())


def test_zero_policy_default_protocol():
    evaluation = evaluate_policy(_zero_policy(2), 2)
    assert evaluation.grid.shape == (17, 17)
    np.testing.assert_array_equal(evaluation.steps, 400)
    np.testing.assert_allclose(evaluation.min_distance, _distance_from((2.0, 0.0), evaluation.grid.targets), rtol=1e-9)


def test_epsilon_is_the_success_radius():
    # Standing still with epsilon = 1 solves exactly the targets within 1 of (2, 0), at step 1.
    evaluation = evaluate_policy(_zero_policy(2), 2, grid_size=9, n_time_steps=10, epsilon=1.0)
    near = _distance_from((2.0, 0.0), evaluation.grid.targets) <= 1.0
    assert 0 < near.sum() < near.size
    np.testing.assert_array_equal(evaluation.solved, near)
    np.testing.assert_array_equal(evaluation.steps, np.where(near, 1, 10))


def test_min_distance_includes_the_start_and_final_is_the_last():
    # one_shot: every step puts the arm straight up, end effector (0, 2).
    policy = lambda obs: np.full((obs.shape[0], 2), math.pi / 2, dtype=np.float32)  # noqa: E731
    evaluation = evaluate_policy(policy, 2, grid_size=9, n_time_steps=5, env_kwargs={"action_mode": "one_shot"})
    targets = evaluation.grid.targets
    start = _distance_from((2.0, 0.0), targets)
    up = _distance_from((0.0, 2.0), targets)
    assert up.min() > 0.1  # nothing gets solved
    assert not evaluation.solved.any()
    assert np.any(start < up) and np.any(up < start)
    np.testing.assert_allclose(evaluation.min_distance, np.minimum(start, up), atol=1e-6)
    np.testing.assert_allclose(evaluation.final_distance, up, atol=1e-6)


class _ScriptedOneShot:
    """one_shot policy: row k jumps onto its target's IK solution at step ``plan[k]``, else stays at 0."""

    def __init__(self, targets, plan):
        self.targets = targets
        self.plan = plan
        self.calls = 0
        self.first_observation = None

    def __call__(self, observation):
        self.calls += 1
        if self.first_observation is None:
            self.first_observation = observation.copy()
        action = np.zeros((observation.shape[0], 2), dtype=np.float32)
        for row, step in self.plan.items():
            if self.calls == step:
                action[row] = wrap_to_pi(_two_link_ik(self.targets[row]))
        return action


def test_per_target_bookkeeping_with_scripted_policy():
    budget, size = 30, 5
    targets = PolarGrid.cell_centres(2.0, size).targets
    plan = {7: 4, 13: 1, 24: budget}  # target 24 is solved on the very last step
    policy = _ScriptedOneShot(targets, plan)
    evaluation = evaluate_policy(policy, 2, grid_size=size, n_time_steps=budget, env_kwargs={"action_mode": "one_shot"})
    # The policy saw the targets in grid order: row k of the batch is target k.
    np.testing.assert_allclose(policy.first_observation[:, :2], targets, atol=1e-6)
    np.testing.assert_allclose(policy.first_observation[:, 2:4], np.tile([2.0, 0.0], (size * size, 1)), atol=1e-6)
    assert policy.calls == budget

    expected_solved = np.zeros(size * size, dtype=bool)
    expected_solved[list(plan)] = True
    np.testing.assert_array_equal(evaluation.solved, expected_solved)
    expected_steps = np.full(size * size, budget)
    for row, step in plan.items():
        expected_steps[row] = step
    np.testing.assert_array_equal(evaluation.steps, expected_steps)
    assert evaluation.solved_ratio == pytest.approx(3 / 25)

    start = _distance_from((2.0, 0.0), targets)
    others = ~expected_solved
    np.testing.assert_allclose(evaluation.min_distance[others], start[others], rtol=1e-9)
    # Solved targets: reached (float32 actions), and frozen at the success even though the
    # arm went back to the zero pose (and was auto-reset) afterwards.
    assert np.all(evaluation.min_distance[expected_solved] < 1e-5)
    assert np.all(evaluation.final_distance[expected_solved] < 1e-5)
    expected_mean = (start[others].sum() + evaluation.min_distance[expected_solved].sum()) / 25
    assert evaluation.mean_min_distance == pytest.approx(expected_mean)


def test_ccd_policy_solves_the_grid():
    budget = 400
    evaluation = evaluate_policy(SolverPolicy("ccd", 3), 3, grid_size=9, n_time_steps=budget)
    assert evaluation.solved.shape == (81,)
    assert evaluation.solved_ratio >= 0.95
    solved = evaluation.solved
    assert np.all(evaluation.min_distance[solved] <= 0.1)
    assert np.all(evaluation.final_distance[solved] <= 0.1)
    assert np.all((evaluation.steps[solved] >= 1) & (evaluation.steps[solved] < budget))
    np.testing.assert_array_equal(evaluation.steps[~solved], budget)
    assert np.all(evaluation.min_distance[~solved] > 0.1)
    assert np.all(evaluation.min_distance <= evaluation.final_distance + 1e-12)
    assert np.all(evaluation.min_distance <= _distance_from((3.0, 0.0), evaluation.grid.targets) + 1e-12)
    # Actions are bounded by 1 rad per joint and step: a far target needs more than one step.
    far = np.argmax(_distance_from((3.0, 0.0), evaluation.grid.targets))
    assert evaluation.steps[far] >= 2


def test_robustness_starts_at_table_6_1s_protocol_and_loosens_or_tightens_only_epsilon():
    policy = SolverPolicy("ccd", 3)
    rows = robustness_rows(policy, 3, seed=0, grid_size=5, n_time_steps=2)
    assert [row["setting"] for row in rows] == list(ROBUSTNESS_SETTINGS)
    grid, half, double, _ = rows
    reference = evaluate_policy(policy, 3, grid_size=5, n_time_steps=2)
    assert grid["solved_ratio"] == reference.solved_ratio and grid["min_distance"] == reference.mean_min_distance
    assert (half["epsilon"], grid["epsilon"], double["epsilon"]) == (0.05, 0.1, 0.2)
    # the same trajectories until a success: within epsilon / 2 implies within epsilon, within 2 epsilon
    assert half["solved_ratio"] <= grid["solved_ratio"] < double["solved_ratio"]
    assert all(row["targets"] == 25 for row in rows)


def test_robustness_draws_its_targets_and_start_poses_from_the_policys_seed():
    """A policy that never moves stays at its random start pose: its closest distance to each eq. 4.4 target is
    the start pose's, both drawn from a generator seeded by the seed given."""
    rng = np.random.default_rng(7)
    targets = sample_targets(rng, 25, 3.0)
    starts = rng.uniform(0.0, TWO_PI, (25, 3))
    expected = np.linalg.norm(forward_kinematics(starts) - targets, axis=1)  # the env's angles are absolute
    drawn = robustness_rows(_zero_policy(3), 3, seed=7, grid_size=5, n_time_steps=3)[-1]
    assert drawn["min_distance"] == pytest.approx(expected.mean(), rel=1e-9)
    assert drawn["solved_ratio"] == pytest.approx(np.mean(expected <= 0.1))
    assert robustness_rows(_zero_policy(3), 3, seed=7, grid_size=5, n_time_steps=3)[-1] == drawn
    assert robustness_rows(_zero_policy(3), 3, seed=8, grid_size=5, n_time_steps=3)[-1] != drawn


# --------------------------------------------------------------------------- Evaluation frames


def _random_evaluation(size=4, max_radius=3.0, seed=0):
    rng = np.random.default_rng(seed)
    n = size * size
    return Evaluation(
        grid=PolarGrid.cell_centres(max_radius, size),
        solved=rng.random(n) < 0.5,
        steps=rng.integers(1, 400, n),
        min_distance=rng.uniform(0, 2, n),
        final_distance=rng.uniform(0, 2, n),
    )


def _assert_same_evaluation(a, b):
    np.testing.assert_allclose(a.grid.radii, b.grid.radii)
    np.testing.assert_allclose(a.grid.angles, b.grid.angles)
    assert a.grid.max_radius == b.grid.max_radius
    np.testing.assert_array_equal(a.solved, b.solved)
    assert b.solved.dtype == bool
    np.testing.assert_array_equal(a.steps, b.steps)
    np.testing.assert_allclose(a.min_distance, b.min_distance)
    np.testing.assert_allclose(a.final_distance, b.final_distance)


def test_to_frame_layout():
    evaluation = _random_evaluation(size=3, max_radius=2.0)
    frame = evaluation.to_frame()
    assert len(frame) == 9
    grid = evaluation.grid
    for k, row in frame.iterrows():
        i, j = divmod(k, 3)
        assert (row.radius_index, row.angle_index) == (i, j)
        assert row.radius == pytest.approx(grid.radii[i]) and row.angle == pytest.approx(grid.angles[j])
        assert row.target_x == pytest.approx(grid.radii[i] * math.cos(grid.angles[j]))
        assert row.target_y == pytest.approx(grid.radii[i] * math.sin(grid.angles[j]))
        assert row.max_radius == 2.0
        assert row.solved == evaluation.solved[k] and row.steps == evaluation.steps[k]
        assert row.min_distance == evaluation.min_distance[k]


def test_frame_round_trip():
    evaluation = _random_evaluation()
    _assert_same_evaluation(evaluation, Evaluation.from_frame(evaluation.to_frame()))


def test_frame_round_trip_through_csv_with_shuffled_rows(tmp_path):
    evaluation = _random_evaluation(size=5, seed=1)
    frame = evaluation.to_frame().sample(frac=1.0, random_state=0)
    frame.insert(0, "variant", "ccd")  # the CLI adds run columns; they are ignored
    path = tmp_path / "evaluation.csv"
    frame.to_csv(path, index=False)
    _assert_same_evaluation(evaluation, Evaluation.from_frame(pd.read_csv(path)))


def test_from_frame_requires_final_distance():
    with pytest.raises(ValueError, match="final_distance"):
        Evaluation.from_frame(_random_evaluation().to_frame().drop(columns=["final_distance"]))


def test_evaluation_summaries_by_hand():
    grid = PolarGrid.cell_centres(2.0, 2)
    evaluation = Evaluation(
        grid=grid,
        solved=np.array([True, False, True, True]),
        steps=np.array([3, 400, 10, 1]),
        min_distance=np.array([0.05, 0.8, 0.1, 0.05]),
        final_distance=np.array([0.05, 0.9, 0.1, 0.05]),
    )
    assert evaluation.solved_ratio == 0.75
    assert evaluation.mean_min_distance == pytest.approx(0.25)


@pytest.mark.parametrize("column", ["radius_index", "angle_index", "radius", "solved", "steps", "min_distance"])
def test_from_frame_refuses_missing_columns(column):
    frame = _random_evaluation().to_frame().drop(columns=[column])
    with pytest.raises(ValueError, match=column):
        Evaluation.from_frame(frame)


@pytest.mark.parametrize("drop", [[0], [5], [15], [3, 9]])
def test_from_frame_refuses_missing_rows(drop):
    frame = _random_evaluation().to_frame().drop(index=drop)
    with pytest.raises(ValueError):
        Evaluation.from_frame(frame)


def test_from_frame_refuses_a_missing_ring():
    frame = _random_evaluation(size=4).to_frame()
    with pytest.raises(ValueError):
        Evaluation.from_frame(frame[frame["radius_index"] != 1])


def test_from_frame_refuses_duplicated_cells():
    frame = _random_evaluation(size=4).to_frame()
    frame.iloc[5] = frame.iloc[4]
    with pytest.raises(ValueError):
        Evaluation.from_frame(frame)


# --------------------------------------------------------------------------- solve_grid


def test_solve_grid_ccd_columns_and_outcome():
    frame = solve_grid("ccd", 3, grid_size=9)
    assert len(frame) == 81
    assert list(frame.columns[:3]) == ["solver", "n_joints", "budget"]
    assert {"iterations", "error", "solved", "target_x", "target_y", "radius_index", "angle_index"} <= set(frame)
    assert not {"steps", "min_distance", "final_distance"} & set(frame)
    assert (frame["solver"] == "ccd").all() and (frame["n_joints"] == 3).all()
    assert (frame["budget"] == 20 * 3).all()
    np.testing.assert_allclose(frame[["target_x", "target_y"]].to_numpy(), PolarGrid.cell_centres(3.0, 9).targets)
    solved = frame["solved"].to_numpy(dtype=bool)
    np.testing.assert_array_equal(solved, frame["error"].to_numpy() <= 0.1)
    assert solved.mean() >= 0.95  # unconstrained CCD solves (nearly) everything in 60 sweeps
    iterations = frame["iterations"].to_numpy()
    assert np.all((iterations[solved] >= 1) & (iterations[solved] <= 60))
    np.testing.assert_array_equal(iterations[~solved], 60)


@pytest.mark.parametrize(("n_joints", "factor"), [(2, 5), (4, 1), (3, 50)])
def test_solve_grid_budget_is_factor_times_n(n_joints, factor):
    frame = solve_grid("ccd", n_joints, grid_size=5, budget_factor=factor)
    assert (frame["budget"] == factor * n_joints).all()
    assert frame["iterations"].max() <= factor * n_joints


def test_solve_grid_zero_budget_reports_the_start_pose():
    frame = solve_grid("ccd", 2, segment_length=1.5, grid_size=5, budget_factor=0)
    targets = frame[["target_x", "target_y"]].to_numpy()
    assert (frame["max_radius"] == 3.0).all()
    np.testing.assert_allclose(frame["error"], _distance_from((3.0, 0.0), targets), rtol=1e-9)
    assert not frame["solved"].any()
    assert (frame["iterations"] == 0).all()


def test_solve_grid_rejects_unknown_solver():
    with pytest.raises(ValueError, match="unknown solver"):
        solve_grid("newton", 3)


@pytest.mark.parametrize("solver", ["fabrik", "dls"])
def test_solve_grid_other_solvers(solver):
    frame = solve_grid(solver, 3, grid_size=5)
    assert (frame["solver"] == solver).all()
    np.testing.assert_array_equal(frame["solved"], frame["error"] <= 0.1)


# --------------------------------------------------------------------------- ccd_runtime


def test_ccd_runtime_rows():
    frame = ccd_runtime([2, 4], n_targets=6, seed=3)
    assert len(frame) == 12
    assert set(frame.columns) >= {"n_joints", "target_index", "seconds", "sweeps", "solved"}
    for n_joints in (2, 4):
        part = frame[frame["n_joints"] == n_joints]
        assert part["target_index"].tolist() == list(range(6))
        assert (part["sweeps"] <= 20 * n_joints).all() and (part["sweeps"] >= 0).all()
        assert (part.loc[~part["solved"].astype(bool), "sweeps"] == 20 * n_joints).all()
    assert np.all(np.isfinite(frame["seconds"])) and (frame["seconds"] > 0).all()


def test_ccd_runtime_is_seeded():
    a = ccd_runtime([3], n_targets=8, seed=1)
    b = ccd_runtime([3], n_targets=8, seed=1)
    pd.testing.assert_frame_equal(a.drop(columns="seconds"), b.drop(columns="seconds"))


def test_ccd_runtime_budget_factor():
    frame = ccd_runtime([3], n_targets=5, seed=0, budget_factor=0)
    assert (frame["sweeps"] == 0).all()


# --------------------------------------------------------------------------- origin


def test_training_budget_says_which_limit_ends_the_run():
    from ikrl.evaluate import training_budget

    assert training_budget(5000, None) == "5000 episodes"
    assert training_budget(1_000_000, 45_000) == "1000000 episodes or 45000 env steps"


def test_origin_of_a_checkpoint_is_its_bytes_budget_and_progress(tmp_path):
    import hashlib

    from ikrl.evaluate import Origin, file_sha256

    path = tmp_path / "p.pt"
    path.write_bytes(b"weights" * 100_000)  # more than one read block
    assert file_sha256(path) == hashlib.sha256(path.read_bytes()).hexdigest()
    metadata = {"config": {"n_episodes": 1_000_000, "max_env_steps": 45_000}, "episodes_trained": 812,
                "env_steps": 45_000}  # fmt: skip
    origin = Origin.of_checkpoint(path, metadata, "default")
    assert origin.as_dict() == {"config_name": "default", "checkpoint_sha256": file_sha256(path),
                                "training_budget": "1000000 episodes or 45000 env steps", "trained_episodes": 812,
                                "trained_env_steps": 45_000}  # fmt: skip
    with pytest.raises(ValueError, match=r"p.pt does not record the training budget it reached"):
        Origin.of_checkpoint(path, {**metadata, "env_steps": None}, "default")
    assert Origin("default").as_dict() == {"config_name": "default", "checkpoint_sha256": "-",
                                           "training_budget": "-", "trained_episodes": 0, "trained_env_steps": 0}  # fmt: skip
