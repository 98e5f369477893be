"""Critics that also see the end effector their action leads to (SACConfig.critic_features, ikrl.sac.critic_features)."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from ikrl.env import PlanarArmEnv, validate_env_args
from ikrl.sac import SACConfig, TwinQ
from ikrl.sac.checkpoint import load_checkpoint
from ikrl.sac.critic_features import NextEndEffector, critic_features
from ikrl.sac.population import train_population

ARMS = [
    {},
    {"segment_length": [0.5, 1.0, 1.5, 0.7]},
    {"rescale_actions": True, "action_min": -0.3, "action_max": 0.6},
    {"action_mode": "one_shot", "rescale_actions": True, "action_min": -3.0, "action_max": 3.0},
]


@pytest.mark.parametrize("arm", ARMS, ids=["default", "lengths", "rescaled", "one_shot"])
def test_the_features_are_where_the_environment_puts_the_end_effector(arm):
    """ee' and ee' - target equal the next observation's end effector (and its offset to the target) that
    env.step gives for the same state and action, actions outside the action space included."""
    n = 4
    env = PlanarArmEnv(n_joints=n, **arm)
    features = critic_features("kinematic", env.config)
    rng = np.random.default_rng(0)
    for _ in range(20):
        obs, _ = env.reset(seed=int(rng.integers(1 << 30)))
        action = rng.uniform(-1.3, 1.3, n).astype(np.float32)  # some outside [-1, 1]: clipped like the env
        next_obs, *_ = env.step(action)
        got = features(torch.from_numpy(obs[None]).double(), torch.from_numpy(action[None]).double())[0].numpy()
        np.testing.assert_allclose(got[:2], next_obs[2:4], atol=2e-5)
        np.testing.assert_allclose(got[2:], next_obs[2:4] - obs[:2], atol=2e-5)


def test_the_features_are_differentiable_in_the_action():
    """The actor's gradient reaches every joint through the kinematics: the Jacobian of ee' is FK's."""
    features = NextEndEffector([1.0, 2.0, 0.5])
    obs = torch.tensor([[0.3, -0.2, 0.0, 0.0, 0.1, 1.2, 4.0]], dtype=torch.float64)
    action = torch.tensor([[0.2, -0.5, 0.9]], dtype=torch.float64)
    jacobian = torch.autograd.functional.jacobian(lambda a: features(obs, a)[0, :2], action)[:, 0]
    angles = obs[0, 4:] + action[0]
    lengths = features.lengths.double()
    expected = torch.stack((-lengths * torch.sin(angles), lengths * torch.cos(angles)))
    torch.testing.assert_close(jacobian, expected)


def test_the_critics_input_grows_by_the_features_and_a_checkpoint_rebuilds_them(tmp_path):
    config = SACConfig(critic_features="kinematic", n_episodes=3, start_buffer_size=40, train_iterations=5)
    plain = TwinQ.from_config(9, 5, config.replace(critic_features="none"))
    assert plain.features is None and plain.net.weights[0].shape[1] == 9 + 5
    checkpoints = [tmp_path / "seed0.pt", tmp_path / "seed1.pt"]
    arm = {"n_time_steps": 30, "segment_length": 0.8}
    results = train_population(config, 5, [0, 1], env_kwargs=arm, checkpoints=checkpoints)
    trained = results[1].agent.critic
    assert trained.net.weights[0].shape[1] == 9 + 5 + 4
    loaded = load_checkpoint(checkpoints[1]).agent.critic
    assert loaded.features.to_dict() == trained.features.to_dict()
    assert loaded.features.to_dict()["lengths"] == pytest.approx([0.8] * 5)
    obs, action = torch.rand(7, 9) * 4, torch.rand(7, 5) * 2 - 1
    with torch.no_grad():
        torch.testing.assert_close(loaded(obs, action), trained(obs, action))


def test_a_latent_actor_with_relabelling_and_the_kinematic_critic_trains_on_joint_actions():
    """latent_4_her_gamma0_kinematic: the critics see the decoder's joint moves (N of them) and the end effector
    they lead to, not the latent action; a population with goal relabelling trains and stays finite."""
    from ikrl.latent.models import CVAE
    from ikrl.sac import LatentActor
    from ikrl.variants import sac_config

    torch.manual_seed(0)
    model = CVAE(3, 4, features="relative")
    config = sac_config("latent_4_her_gamma0_kinematic", {"n_episodes": 4, "start_buffer_size": 40,
                                                           "train_iterations": 5, "latent_scale": 2.0})  # fmt: skip
    make = lambda obs, n, c: LatentActor.from_model(model, obs, c)  # noqa: E731
    results = train_population(config, 3, [0, 1], env_kwargs={"n_time_steps": 30}, make_actor=make)
    for result in results:
        critic = result.agent.critic
        assert critic.features is not None and critic.net.weights[0].shape[1] == (4 + 3) + 3 + 4  # obs, a, ee'
        assert result.agent.actor.latent_dim == 4
        assert len(result.history) == 4 and np.isfinite(result.history["critic_loss"].dropna()).all()
        assert result.history["critic_loss"].notna().any()


def test_bad_critic_features_are_refused_naming_the_key():
    with pytest.raises(ValueError, match="critic_features"):
        SACConfig(critic_features="forward_kinematics")
    with pytest.raises(ValueError, match="critic_features 'kinematic' needs the environment"):
        TwinQ.from_config(9, 5, SACConfig(critic_features="kinematic"))
    with pytest.raises(ValueError, match="kind"):
        NextEndEffector.from_dict({"kind": "other", "lengths": [1.0]})
    assert critic_features("none", validate_env_args(3)) is None


@pytest.mark.slow
@pytest.mark.learning
@pytest.mark.timeout(300)
def test_a_kinematic_critic_learns_ten_joints_faster(learning_seeds, record_property):
    """N = 10, relabelling and gamma 0, 6,000 env steps of the default config's step schedule (an update of 128
    every 4 steps), seeds 0 and 1 as one population: the kinematic critic solves >= 0.55 of the 9 x 9 grid on
    average. Measured (seeds 0-3): kinematic 0.58 / 0.70 / 0.65 / 0.68, the same without it 0.40 / 0.49 / 0.41 /
    0.43; at 10,000 steps (seeds 0-2) 0.68 / 0.72 / 0.69 against 0.49 / 0.49 / 0.47. On an AMD EPYC under every
    dispatch setting of tests/dispatch_settings.txt (tools/learning_margins.py): means 0.65-0.66."""
    from ikrl.evaluate import evaluate_policy

    config = SACConfig(
        schedule="step", update_every=4, batch_size=128, start_buffer_size=1000, n_episodes=10**6, max_env_steps=6000,
        gamma=0.0, relabel={"strategy": "future", "k": 4}, critic_features="kinematic",
    )  # fmt: skip
    results = train_population(config, 10, learning_seeds(0, 1), env_kwargs={"n_time_steps": 100})
    solved = [evaluate_policy(r.policy(), 10, grid_size=9).solved_ratio for r in results]
    record_property("measured", solved)
    record_property("bound", "mean >= 0.55")
    assert np.mean(solved) >= 0.55, solved
