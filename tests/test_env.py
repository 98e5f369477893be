"""Tests of the planar-arm Gymnasium environments (single and vector)."""

from __future__ import annotations

import dataclasses
import math
import shlex
import warnings
from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest
import yaml
from gymnasium.utils.env_checker import check_env
from gymnasium.vector import AutoresetMode

import ikrl
from ikrl.env import EnvRules, PlanarArmEnv, PlanarArmVectorEnv, env_flags, validate_env_args
from ikrl.kinematics import forward_kinematics

TWO_PI = 2.0 * math.pi
SCHEMA = Path(__file__).resolve().parents[1] / "workflow/schemas/config.schema.yaml"


def make(n_joints: int = 2, **kwargs) -> PlanarArmEnv:
    return PlanarArmEnv(n_joints, **kwargs)


def make_vec(num_envs: int, n_joints: int = 2, **kwargs) -> PlanarArmVectorEnv:
    return PlanarArmVectorEnv(n_joints, num_envs=num_envs, **kwargs)


# --- reward, termination, truncation ---------------------------------------------------------


def test_reward_is_taken_after_the_action_and_normalized_by_n():
    env = make(2)
    env.reset(seed=0, options={"target": (0.0, 1.0), "angles": (math.pi / 2 - 1, math.pi / 2 - 1)})
    _, reward, terminated, _, info = env.step(np.array([1.0, 1.0], dtype=np.float32))
    # q = (pi/2, pi/2): ee = (0, 2), one unit from the target.
    assert info["distance"] == pytest.approx(1.0, abs=1e-6)
    assert reward == pytest.approx(-0.5, abs=1e-6)
    assert not terminated

    env.reset(options={"target": (0.0, 1.0)})
    _, reward, _, _, info = env.step(np.array([1.0, -1.0], dtype=np.float32))
    # q = (1, -1): ee = (2 cos 1, 0) = (1.080605, 0); before the action it was (2, 0), distance 2.236.
    assert info["distance"] == pytest.approx(1.472313, abs=1e-6)
    assert reward == pytest.approx(-1.472313 / 2, abs=1e-6)


def test_reward_without_normalization_and_with_bonus():
    env = make(2, normalize=False, bonus=5.0, epsilon=0.1)
    env.reset(options={"target": (0.0, 1.0), "angles": (math.pi / 2 - 1, math.pi / 2 - 1)})
    _, reward, terminated, _, _ = env.step(np.ones(2, dtype=np.float32))
    assert reward == pytest.approx(-1.0, abs=1e-6) and not terminated  # no bonus without success

    env.reset(options={"target": (0.0, 2.0), "angles": (math.pi / 2 - 1, math.pi / 2 - 1)})
    _, reward, terminated, _, info = env.step(np.ones(2, dtype=np.float32))
    assert info["success"] and terminated
    assert reward == pytest.approx(5.0 - info["distance"], abs=1e-9)


def test_termination_at_distance_within_epsilon_inclusive():
    env = make(2, epsilon=0.25)
    zero = np.zeros(2, dtype=np.float32)
    env.reset(options={"target": (1.75, 0.0)})  # exactly epsilon from the start ee (2, 0)
    _, _, terminated, truncated, info = env.step(zero)
    assert terminated and info["success"] and not truncated
    assert info["distance"] == 0.25

    env.reset(options={"target": (1.7, 0.0)})
    _, _, terminated, _, info = env.step(zero)
    assert not terminated and not info["success"]


def test_truncation_at_n_time_steps():
    env = make(2, n_time_steps=5)
    env.reset(seed=1, options={"target": (-1.0, 0.0)})
    flags = [env.step(np.zeros(2, dtype=np.float32))[2:4] for _ in range(5)]
    assert flags == [(False, False)] * 4 + [(False, True)]
    assert env.elapsed_steps == 5


def test_success_on_the_last_step_reports_both_flags():
    env = make(2, n_time_steps=1)
    env.reset(options={"target": (2.0, 0.0)})
    _, _, terminated, truncated, _ = env.step(np.zeros(2, dtype=np.float32))
    assert terminated and truncated


# --- reset, observation --------------------------------------------------------------------


@pytest.mark.parametrize("n_joints", [1, 2, 5])
def test_default_start_pose_and_reachable_target(n_joints):
    env = make(n_joints)
    for seed in range(20):
        obs, info = env.reset(seed=seed)
        np.testing.assert_array_equal(obs[2:4], [n_joints, 0.0])
        np.testing.assert_array_equal(obs[4:], np.zeros(n_joints))
        radius = math.hypot(*env.target)
        if n_joints == 1:
            assert radius == pytest.approx(1.0)  # only the circle |p| = l is reachable
        else:
            assert radius <= n_joints
        assert info["distance"] == pytest.approx(math.dist(env.target, (n_joints, 0.0)))


def test_reset_options_fix_target_and_angles():
    env = make(3)
    obs, info = env.reset(seed=0, options={"target": (0.5, -1.0), "angles": (-0.5, 7.0, 1.0)})
    expected_q = np.array([TWO_PI - 0.5, 7.0 - TWO_PI, 1.0])
    np.testing.assert_allclose(env.angles, expected_q)
    np.testing.assert_allclose(obs[:2], [0.5, -1.0])
    np.testing.assert_allclose(obs[4:], expected_q, rtol=1e-6)
    assert info["distance"] == pytest.approx(math.dist((0.5, -1.0), forward_kinematics(expected_q)))


def test_observation_layout_and_dtype():
    env = make(3)
    env.reset(seed=3)
    obs, *_ = env.step(np.array([0.3, -0.7, 1.0], dtype=np.float32))
    assert obs.dtype == np.float32 and obs.shape == (7,) == env.observation_space.shape
    np.testing.assert_allclose(obs[:2], env.target, rtol=1e-6)
    np.testing.assert_allclose(obs[2:4], forward_kinematics(env.angles), rtol=1e-6, atol=1e-6)
    np.testing.assert_allclose(obs[4:], [0.3, TWO_PI - 0.7, 1.0], rtol=1e-6)


def test_observations_stay_inside_the_observation_space():
    env = make(4, n_time_steps=50)
    env.action_space.seed(0)
    for episode in range(10):
        obs, _ = env.reset(seed=episode)
        assert obs in env.observation_space
        for _ in range(50):
            obs, *_ = env.step(env.action_space.sample())
            assert obs in env.observation_space
    # Angles a hair below 2*pi (or 0) round to float32(2*pi) > 2*pi; they must come out as 0.
    obs, _ = env.reset(options={"angles": np.full(4, TWO_PI - 1e-12)})
    assert obs in env.observation_space and np.all(obs[4:] < np.float32(TWO_PI))
    obs, *_ = env.step(np.array([-1e-12, 1e-12, 0.0, -1e-300]))
    assert obs in env.observation_space and np.all(obs[4:] < np.float32(TWO_PI))
    # Positions on the reach boundary.
    obs, _ = env.reset(options={"target": (0.0, -4.0), "angles": np.full(4, 1.5 * math.pi)})
    assert obs in env.observation_space


@pytest.mark.parametrize("n_joints", [1, 2, 5, 20])
def test_check_env_passes_without_warnings(n_joints):
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        env = gym.make(ikrl.ENV_ID, n_joints=n_joints)
        check_env(env.unwrapped)
    # On the wrapped env the checker's only complaint is about the wrappers themselves.
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        check_env(gym.make(ikrl.ENV_ID, n_joints=n_joints))
    assert all("different from the unwrapped" in str(w.message) for w in caught)


# --- invalid input ---------------------------------------------------------------------------


@pytest.mark.parametrize(
    "action, message",
    [
        ([np.nan, 0.0], "finite"),
        ([np.inf, 0.0], "finite"),
        ([0.1, 0.2, 0.3], "shape"),
        ([[0.1, 0.2]], "shape"),
        (0.5, "shape"),
        (["a", "b"], "dtype"),
        ("ab", "dtype"),
        (None, "dtype"),
        ([True, False], "dtype"),
        ([[0.1], [0.2, 0.3]], "numeric"),
    ],
)
def test_bad_actions_raise_and_leave_the_state_unchanged(action, message):
    env = make(2)
    env.reset(seed=0)
    env.step(np.array([0.2, -0.4], dtype=np.float32))
    before = (env.angles, env.target, env.elapsed_steps)
    with pytest.raises(ValueError, match=message):
        env.step(action)
    np.testing.assert_array_equal(env.angles, before[0])
    np.testing.assert_array_equal(env.target, before[1])
    assert env.elapsed_steps == before[2]


@pytest.mark.parametrize(
    "n_joints, options, message",
    [
        (2, {"target": (3.0, 0.0)}, "reachable"),
        (1, {"target": (0.5, 0.0)}, "reachable"),
        (2, {"target": (np.nan, 0.0)}, "finite"),
        (2, {"target": (1.0,)}, "shape"),
        (2, {"angles": (0.0, 0.0, 0.0)}, "shape"),
        (2, {"angles": (np.inf, 0.0)}, "finite"),
        # beyond 1e6 rad the wrap to [0, 2 pi) loses the angle (at 1e300 to an arbitrary one)
        (2, {"angles": (1e300, 0.0)}, r"angles must lie within \+-1e\+06, got 1e\+300"),
        (2, {"angles": (0.0, -2e6)}, r"angles must lie within \+-1e\+06, got -2000000.0"),
        (2, {"targets": (1.0, 0.0)}, "unknown reset option"),
    ],
)
def test_bad_reset_options_raise_and_leave_the_state_unchanged(n_joints, options, message):
    env = make(n_joints)
    env.reset(seed=0)
    before = (env.angles, env.target)
    with pytest.raises(ValueError, match=message):
        env.reset(options=options)
    np.testing.assert_array_equal(env.angles, before[0])
    np.testing.assert_array_equal(env.target, before[1])


@pytest.mark.parametrize(
    "kwargs, message",
    [
        ({"n_joints": 0}, "n_joints"),
        ({"n_joints": 2.5}, "n_joints"),
        ({"n_joints": True}, "n_joints"),
        ({"epsilon": 0.0}, "epsilon"),
        ({"epsilon": -1.0}, "epsilon"),
        ({"n_time_steps": 0}, "n_time_steps"),
        ({"action_mode": "relative"}, "action_mode"),
        ({"task_type": "ImitationTask"}, "task_type"),
        ({"target_distribution": "gaussian"}, "target_distribution"),
        ({"render_mode": "ansi"}, "render_mode"),
        ({"segment_length": [1.0, 2.0]}, "segment_length"),
        ({"segment_length": -1.0}, "segment_length"),
        ({"segment_length": "long"}, "segment_length"),
        # typed as n_joints is: a string is refused even where it would parse as a number
        ({"segment_length": "1"}, "segment_length must be a positive number or 3 positive numbers, got '1'"),
        ({"segment_length": ["1", "1", "1"]}, "segment_length must be a positive number"),
        ({"segment_length": True}, "segment_length must be a positive number"),
        ({"n_joints": "3"}, "n_joints must be an int >= 1, got '3'"),
        ({"discrete_mode": True}, "discrete_mode.*not supported"),
        ({"order": 0}, "order"),
        ({"action_min": 1.0, "action_max": -1.0}, "action_min"),
        ({"normalize": "yes"}, "normalize"),
    ],
)
def test_bad_constructor_arguments_raise(kwargs, message):
    kwargs = {"n_joints": 3, **kwargs}
    with pytest.raises(ValueError, match=message):
        PlanarArmEnv(**kwargs)
    with pytest.raises(ValueError, match=message):
        PlanarArmVectorEnv(num_envs=2, **kwargs)


# --- randomness ------------------------------------------------------------------------------


def test_same_seed_gives_the_same_targets():
    def targets(seed: int) -> np.ndarray:
        env = make(3)
        env.reset(seed=seed)
        return np.array([env.target] + [env.reset()[0][:2] for _ in range(5)])

    np.testing.assert_array_equal(targets(7), targets(7))
    assert not np.allclose(targets(7), targets(8))


@pytest.mark.parametrize("distribution, mean_radius", [("thesis", 1 / 2), ("area_uniform", 2 / 3)])
def test_target_distributions(distribution, mean_radius):
    env = make(3, target_distribution=distribution)
    env.reset(seed=0)
    radii = np.array([math.hypot(*env.reset()[0][:2]) for _ in range(3000)]) / 3.0
    assert radii.max() <= 1.0
    assert radii.mean() == pytest.approx(mean_radius, abs=0.02)


# --- action modes ----------------------------------------------------------------------------


def test_one_shot_sets_the_angles():
    env = make(2, action_mode="one_shot")
    np.testing.assert_allclose(env.action_space.high, math.pi, rtol=1e-6)
    env.reset(options={"target": (0.0, 1.0), "angles": (1.0, 2.0)})
    obs, reward, *_ = env.step(np.array([-math.pi / 2, math.pi / 2]))
    np.testing.assert_allclose(env.angles, [1.5 * math.pi, 0.5 * math.pi])
    np.testing.assert_allclose(obs[2:4], [0.0, 0.0], atol=1e-6)  # (0, -1) + (0, 1)
    assert reward == pytest.approx(-0.5)


def test_out_of_bounds_actions_are_clipped():
    env = make(2)
    env.reset(options={"angles": (1.0, 1.0)})
    env.step(np.array([3.0, -3.0]))
    np.testing.assert_allclose(env.angles, [2.0, 0.0], atol=1e-12)


def test_rescaled_actions_map_onto_the_configured_range():
    env = make(2, rescale_actions=True, action_min=-0.5, action_max=0.25)
    np.testing.assert_array_equal(env.action_space.low, [-1.0, -1.0])
    np.testing.assert_array_equal(env.action_space.high, [1.0, 1.0])
    env.reset(options={"angles": (1.0, 1.0)})
    env.step(np.array([-1.0, 1.0]))
    np.testing.assert_allclose(env.angles, [0.5, 1.25])
    env.step(np.array([0.0, 0.0]))  # centre of [-0.5, 0.25]
    np.testing.assert_allclose(env.angles, [0.375, 1.125])


# --- rendering -------------------------------------------------------------------------------


def test_rgb_array_render_draws_the_arm():
    env = make(3, render_mode="rgb_array")
    env.reset(seed=0)
    first = env.render()
    assert first.shape == (400, 400, 3) and first.dtype == np.uint8
    assert len(np.unique(first.reshape(-1, 3), axis=0)) > 3  # not blank
    env.step(np.ones(3, dtype=np.float32))
    assert not np.array_equal(env.render(), first)  # the figure is redrawn, not cached
    env.close()
    env.close()  # closing twice is allowed


def test_human_render_is_silent_when_headless():
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        env = make(2, render_mode="human")
        env.reset(seed=0)
        env.step(np.zeros(2, dtype=np.float32))
        assert env.render() is None
        env.close()


# --- vector env ------------------------------------------------------------------------------


def test_make_vec_builds_the_vector_env():
    envs = gym.make_vec(ikrl.ENV_ID, num_envs=3, vectorization_mode="vector_entry_point", n_joints=4)
    assert isinstance(envs.unwrapped, PlanarArmVectorEnv)
    assert envs.metadata["autoreset_mode"] is AutoresetMode.NEXT_STEP
    assert envs.single_observation_space.shape == (8,) and envs.observation_space.shape == (3, 8)
    assert envs.single_action_space.shape == (4,) and envs.action_space.shape == (3, 4)
    obs, infos = envs.reset(seed=0)
    assert obs.dtype == np.float32 and obs in envs.observation_space
    obs, rewards, terminated, truncated, infos = envs.step(envs.action_space.sample())
    assert obs.shape == (3, 8) and rewards.shape == terminated.shape == truncated.shape == (3,)
    assert terminated.dtype == truncated.dtype == np.bool_
    assert infos["distance"].shape == infos["success"].shape == (3,)
    envs.close()


def test_vector_env_matches_single_envs():
    b, n, steps = 4, 3, 12
    rng = np.random.default_rng(0)
    targets = np.array([[0.5, 0.5], [-2.0, 1.0], [0.0, -2.9], [1.0, 0.0]])
    angles = rng.uniform(0, TWO_PI, (b, n))
    envs = make_vec(b, n, n_time_steps=steps, epsilon=0.3)
    obs_vec, _ = envs.reset(seed=0, options={"target": targets, "angles": angles})
    singles = [make(n, n_time_steps=steps, epsilon=0.3) for _ in range(b)]
    obs_single = [env.reset(options={"target": t, "angles": q})[0] for env, t, q in zip(singles, targets, angles)]
    np.testing.assert_allclose(obs_vec, obs_single, rtol=1e-6)

    done = np.zeros(b, dtype=bool)
    for _ in range(steps):
        actions = rng.uniform(-1, 1, (b, n)).astype(np.float32)
        obs_vec, rewards, terminated, truncated, infos = envs.step(actions)
        for i in np.flatnonzero(~done):
            obs, reward, term, trunc, info = singles[i].step(actions[i])
            np.testing.assert_allclose(obs_vec[i], obs, rtol=1e-6, atol=1e-6)
            assert rewards[i] == pytest.approx(reward, abs=1e-12)
            assert (terminated[i], truncated[i]) == (term, trunc)
            assert infos["distance"][i] == pytest.approx(info["distance"], abs=1e-12)
        done |= terminated | truncated
    assert done.all()  # every episode ended by the horizon


def test_vector_env_autoresets_on_the_next_step():
    envs = make_vec(2, 2, n_time_steps=3)
    # Arm 0 starts on its target and terminates at once; arm 1 runs into the horizon.
    envs.reset(seed=0, options={"target": np.array([[2.0, 0.0], [-2.0, 0.0]])})
    zero = np.zeros((2, 2), dtype=np.float32)
    _, _, terminated, truncated, _ = envs.step(zero)
    np.testing.assert_array_equal(terminated, [True, False])
    np.testing.assert_array_equal(truncated, [False, False])

    spin = np.array([[0.5, 0.5], [0.0, 0.0]], dtype=np.float32)
    obs, rewards, terminated, truncated, infos = envs.step(spin)  # arm 0's action is ignored
    np.testing.assert_array_equal(obs[0, 2:], [2.0, 0.0, 0.0, 0.0])  # reset pose
    assert not np.allclose(obs[0, :2], [2.0, 0.0])  # fresh random target
    assert rewards[0] == 0.0 and not terminated[0] and not truncated[0]
    assert rewards[1] == pytest.approx(-2.0)
    np.testing.assert_array_equal(envs.elapsed_steps, [0, 2])
    assert infos["distance"][0] == pytest.approx(math.dist(obs[0, :2], (2.0, 0.0)), rel=1e-6)

    _, _, terminated, truncated, _ = envs.step(zero)
    np.testing.assert_array_equal(truncated, [False, True])
    obs, rewards, terminated, truncated, _ = envs.step(zero)
    assert rewards[1] == 0.0 and not truncated[1] and envs.elapsed_steps[1] == 0


def test_vector_env_partial_reset_with_mask():
    envs = make_vec(3, 2)
    envs.reset(seed=0)
    envs.step(np.full((3, 2), 0.5, dtype=np.float32))
    before_q, before_target = envs.angles, envs.target
    mask = np.array([True, False, True])
    obs, infos = envs.reset(options={"reset_mask": mask, "target": (0.0, 1.0), "angles": np.ones((3, 2))})
    np.testing.assert_array_equal(envs.target[mask], [[0.0, 1.0]] * 2)
    np.testing.assert_array_equal(envs.angles[mask], np.ones((2, 2)))
    np.testing.assert_array_equal(envs.angles[1], before_q[1])
    np.testing.assert_array_equal(envs.target[1], before_target[1])
    np.testing.assert_array_equal(envs.elapsed_steps, [0, 1, 0])
    np.testing.assert_allclose(obs[1, 4:], before_q[1], rtol=1e-6)
    assert infos["distance"].shape == (3,)
    for bad in (np.array([1, 0, 1]), np.array([True, False]), np.zeros(3, dtype=bool)):
        with pytest.raises(ValueError, match="reset_mask"):
            envs.reset(options={"reset_mask": bad})


def test_vector_env_rejects_bad_actions_and_keeps_its_state():
    envs = make_vec(3, 2)
    envs.reset(seed=0)
    before = (envs.angles, envs.target, envs.elapsed_steps)
    bad_actions = [np.full((3, 2), np.nan), np.zeros((3, 3)), np.zeros(2), np.array([["a", "b"]] * 3)]
    for actions in bad_actions:
        with pytest.raises(ValueError, match="action"):
            envs.step(actions)
    np.testing.assert_array_equal(envs.angles, before[0])
    np.testing.assert_array_equal(envs.target, before[1])
    np.testing.assert_array_equal(envs.elapsed_steps, before[2])


def test_vector_env_seeding_and_target_options():
    first, _ = make_vec(5, 3).reset(seed=11)
    second, _ = make_vec(5, 3).reset(seed=11)
    np.testing.assert_array_equal(first, second)
    assert not np.allclose(first[:, :2], make_vec(5, 3).reset(seed=12)[0][:, :2])
    targets = np.array([[0.1 * i, 0.0] for i in range(5)])
    obs, _ = make_vec(5, 3).reset(options={"target": targets, "angles": np.zeros((5, 3))})
    np.testing.assert_allclose(obs[:, :2], targets, rtol=1e-6)
    with pytest.raises(ValueError, match="reachable"):
        make_vec(5, 3).reset(options={"target": np.full((5, 2), 3.0)})
    with pytest.raises(ValueError, match=r"angles must lie within \+-1e\+06, got 1e\+300"):
        make_vec(5, 3).reset(options={"angles": np.array([[0.0, 0.0, 1e300]] * 5)})
    obs, _ = make_vec(5, 3).reset(options={"angles": np.full((5, 3), 1e6)})  # the limit itself: wrapped
    np.testing.assert_allclose(obs[:, 4:], np.mod(1e6, TWO_PI), rtol=1e-6)


def test_vector_render_returns_a_frame_of_the_first_arm():
    envs = make_vec(2, 3, render_mode="rgb_array")
    envs.reset(seed=0)
    (frame,) = envs.render()
    assert frame.shape == (400, 400, 3) and frame.dtype == np.uint8
    envs.close()


# --- the rules a config and the CLI set: one list (EnvRules) -----------------------------------------------


def test_the_config_schema_states_the_env_rules_of_ikrl_env():
    """The schema's ``env`` is a file of its own; this keeps it to EnvRules's keys, order, types, defaults and
    bounds, so the two cannot drift apart."""
    schema = yaml.safe_load(SCHEMA.read_text())["properties"]["env"]["properties"]
    rules = dataclasses.fields(EnvRules)
    assert list(schema) == [rule.name for rule in rules]
    json_types = {bool: "boolean", int: "integer", float: "number"}
    for rule in rules:
        entry = schema[rule.name]
        assert entry["type"] == json_types[type(rule.default)], rule.name
        assert entry["default"] == rule.default and type(entry["default"]) is type(rule.default), rule.name
        assert entry.get("exclusiveMinimum") == rule.metadata.get("greater_than"), rule.name
        assert entry.get("minimum") == rule.metadata.get("at_least"), rule.name
        assert not set(entry) - {"type", "default", "exclusiveMinimum", "minimum", "description"}, rule.name


def test_the_env_s_defaults_and_checks_are_its_rules():
    config = validate_env_args(2)
    for rule in dataclasses.fields(EnvRules):
        value = getattr(config, rule.name) if rule.name != "segment_length" else config.lengths[0]
        assert value == rule.default, rule.name
    for name, bad in (("segment_length", 0.0), ("n_time_steps", 0), ("epsilon", 0.0), ("bonus", math.nan),
                      ("normalize", 1)):  # fmt: skip
        with pytest.raises(ValueError, match=f"^{name} must be"):
            validate_env_args(2, **{name: bad})
        with pytest.raises(ValueError, match=f"^{name} must be"):
            EnvRules(**{name: bad})


def test_env_flags_are_the_cli_s_flags_of_the_same_rules():
    """What the workflow's rules pass (env_flags of a config's ``env``) parses back to the same rules."""
    from ikrl import cli

    parser = cli.build_parser()
    command = ["evaluate-solver", "--solver", "ccd", "--n-joints", "2", "--out", "e.csv"]
    assert cli._env_kwargs(parser.parse_args(command)) == dataclasses.asdict(EnvRules())
    for rules in (EnvRules(), EnvRules(segment_length=0.5, n_time_steps=7, epsilon=0.25, bonus=-1.5, normalize=False)):
        flags = env_flags(dataclasses.asdict(rules))
        assert cli._env_kwargs(parser.parse_args([*command, *shlex.split(flags)])) == dataclasses.asdict(rules)
    assert (
        env_flags(dataclasses.asdict(EnvRules())) == "--segment-length 1.0 --n-time-steps 400 --epsilon 0.1 --bonus 0.0"
    )
    assert env_flags({**dataclasses.asdict(EnvRules()), "segment_length": 2}).startswith("--segment-length 2 ")
