"""Critics that also see the end effector their action leads to (SACConfig.critic_features, ikrl.sac.critic_features)."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from ikrl.env import PlanarArmEnv, validate_env_args
from ikrl.sac import SACConfig, TwinQ
from ikrl.sac.checkpoint import load_checkpoint
from ikrl.sac.critic_features import (
    LearnedNextEndEffector,
    NextEndEffector,
    critic_features,
    features_from_dict,
)
from ikrl.sac.policies import critic_input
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
    solved = solved_after_default_steps(10, 6000, learning_seeds(0, 1), critic_features="kinematic")
    record_property("measured", solved)
    record_property("bound", "mean >= 0.55")
    assert np.mean(solved) >= 0.55, solved


def solved_after_default_steps(n_joints: int, env_steps: int, seeds: list[int], **critic) -> list[float]:
    """Each seed's solved ratio on the 9 x 9 grid after ``env_steps`` of the default config's step schedule (an
    update of 128 every 4 steps, 100-step episodes) with relabelling, gamma 0 and the critic settings given, the
    seeds trained as one population."""
    from ikrl.evaluate import evaluate_policy

    config = SACConfig(
        schedule="step", update_every=4, batch_size=128, start_buffer_size=1000, n_episodes=10**6,
        max_env_steps=env_steps, gamma=0.0, relabel={"strategy": "future", "k": 4}, **critic,
    )  # fmt: skip
    results = train_population(config, n_joints, seeds, env_kwargs={"n_time_steps": 100})
    return [evaluate_policy(r.policy(), n_joints, grid_size=9).solved_ratio for r in results]


# ---------------------------------------------------------------------- the learned forward model ("learned")


@pytest.mark.slow
@pytest.mark.learning
@pytest.mark.timeout(300)
def test_a_learned_model_on_the_next_angles_learns_five_joints(learning_seeds, record_property):
    """baseline_her_gamma0_learned_angles's settings at N = 5 (relabelling, gamma 0, the forward model on the next
    angles), 3,000 env steps of the default config's step schedule (an update of 128 every 4 steps), seeds 0 and 1 as
    one population: it solves >= 0.5 of the 9 x 9 grid on average. Measured on an AMD EPYC (family 26), seeds 0-7:
    0.56 / 0.68 / 0.65 / 0.58 / 0.68 / 0.51 / 0.52 / 0.65 (the lowest two neighbours 0.515); the same without the
    feature 0.47 / 0.32 / 0.41 / 0.40 / 0.32 / 0.42 / 0.38 / 0.51; about 10 CPU-s."""
    solved = solved_after_default_steps(
        5, 3000, learning_seeds(0, 1), critic_features="learned", model_input="next_angles"
    )
    record_property("measured", solved)
    record_property("bound", "mean >= 0.5")
    assert np.mean(solved) >= 0.5, solved


LEARNED_ENV = {"n_time_steps": 30}


def learned(**changes) -> SACConfig:
    settings = {"critic_features": "learned", "actor_hidden": [32], "critic_hidden": [32], "model_hidden": [32],
                "n_episodes": 5, "start_buffer_size": 50, "train_iterations": 5, "gamma": 0.0,
                "relabel": {"k": 4}}  # fmt: skip
    return SACConfig(**{**settings, **changes})


def transitions(n_joints: int, count: int, seed: int) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
    """(obs, action, next_obs) of ``count`` uniformly random actions from random poses (the env's own step)."""
    env = PlanarArmEnv(n_joints=n_joints, n_time_steps=10**6)
    rng = np.random.default_rng(seed)
    rows = []
    obs, _ = env.reset(seed=seed)
    for i in range(count):
        if i % 20 == 0:
            obs, _ = env.reset(options={"angles": rng.uniform(0, 2 * np.pi, n_joints)})
        action = rng.uniform(-1, 1, n_joints).astype(np.float32)
        next_obs, *_ = env.step(action)
        rows.append((obs, action, next_obs))
        obs = next_obs
    return tuple(torch.from_numpy(np.stack(column)) for column in zip(*rows))


def test_the_learned_model_fits_the_replay_data_within_sac_updates():
    """300 SACAgent updates on a fixed buffer of random transitions (N = 3, a [64, 64] model, batches of 64): the
    model's MSE on held-out transitions falls below 0.15 of where it started and of predicting no move, and the
    critics' ee' comes within 0.3 (mean, units of the segment length) of the kinematic one. Measured (init seeds
    0, 1): 0.055 / 0.066 of the start, 0.069 / 0.067 of no move, 0.14 / 0.14 from the kinematic features."""
    from ikrl.sac.buffer import Batch
    from ikrl.sac.loop import runtime, seeded_run

    env_config = validate_env_args(3)
    config = learned(batch_size=64, model_hidden=[64, 64])
    agent = seeded_run(0, config, 7, 3, env_config=env_config).agent
    model = agent.forward_model
    assert model is agent.critic.features is agent.critic_target.features
    obs, action, next_obs = transitions(3, 2000, seed=1)
    held_out = transitions(3, 500, seed=2)
    reward = torch.zeros(len(obs))
    with torch.no_grad():
        before = float(model.loss(*held_out))
    rng = np.random.default_rng(0)
    with runtime(config):  # one thread: the tiny update pays for more
        for _ in range(300):
            i = torch.from_numpy(rng.integers(0, len(obs), 64))
            agent.update(Batch(obs[i], action[i], reward[i], reward[i], next_obs[i]))
    with torch.no_grad():
        after = float(model.loss(*held_out))
        no_move = float(model.inputs.target(held_out[0], held_out[2]).square().mean())
        truth = critic_features("kinematic", env_config)(held_out[0], held_out[1])
        gap = float((model(held_out[0], held_out[1]) - truth).abs().mean())
    assert after < 0.15 * before and after < 0.15 * no_move and gap < 0.3, (before, after, no_move, gap)


def test_a_model_on_the_next_angles_fits_ten_joints_where_the_pose_and_action_do_not():
    """The fixed-buffer fit above at N = 10, for both ``model_input`` settings: on cos and sin of the angles after
    the action (the end effector is linear in them) the critics' ee' comes within 0.35 of the kinematic one,
    on the pose and the action it stays beyond 0.6. Measured (init seeds 0, 1): 0.22 / 0.23 against 0.79 / 0.78
    (N = 3: 0.04 against 0.14)."""
    from ikrl.sac.buffer import Batch
    from ikrl.sac.loop import runtime, seeded_run

    env_config = validate_env_args(10)
    obs, action, next_obs = transitions(10, 2000, seed=1)
    held_out = transitions(10, 500, seed=2)
    truth = critic_features("kinematic", env_config)(held_out[0], held_out[1])
    reward = torch.zeros(len(obs))
    gaps = {}
    for model_input in ("action", "next_angles"):
        config = learned(batch_size=64, model_hidden=[64, 64], model_input=model_input)
        agent = seeded_run(0, config, 14, 10, env_config=env_config).agent
        rng = np.random.default_rng(0)
        with runtime(config):
            for _ in range(300):
                i = torch.from_numpy(rng.integers(0, len(obs), 64))
                agent.update(Batch(obs[i], action[i], reward[i], reward[i], next_obs[i]))
        with torch.no_grad():
            gaps[model_input] = float((agent.forward_model(held_out[0], held_out[1]) - truth).abs().mean())
    assert gaps["next_angles"] < 0.35 < 0.6 < gaps["action"], gaps


def test_the_next_angle_input_maps_the_action_as_the_environment_does_and_a_checkpoint_keeps_it():
    """The model's input is cos and sin of the angles the environment moves to (a rescaled arm too), 2 N wide;
    ``to_dict`` carries the input and the action map and rebuilds the model; a dict without them (written
    before ``model_input`` existed) is the pose-and-action model."""
    env = PlanarArmEnv(n_joints=3, rescale_actions=True, action_min=-0.3, action_max=0.6)
    env_config = validate_env_args(3, rescale_actions=True, action_min=-0.3, action_max=0.6)
    model = critic_features("learned", env_config, [16], "next_angles")
    obs, _ = env.reset(seed=0)
    action = np.array([0.5, -1.0, 0.2], dtype=np.float32)
    next_obs, *_ = env.step(action)
    x = model.inputs(torch.from_numpy(obs)[None], torch.from_numpy(action)[None])[0].double().numpy()
    after = next_obs[4:].astype(np.float64)
    np.testing.assert_allclose(x, np.concatenate((np.cos(after), np.sin(after))), atol=1e-5)
    assert model.layers[0].in_features == 6
    again = features_from_dict(model.to_dict())
    assert again.inputs == model.inputs and again.to_dict()["action_map"]["action_max"] == 0.6
    old = features_from_dict({"kind": "learned", "n_joints": 3, "hidden": [16], "reach": 3.0})
    assert old.inputs.kind == "action" and old.layers[0].in_features == 2 + 3 * 3
    with pytest.raises(ValueError, match="model_input 'next_angles' needs critic_features 'learned'"):
        SACConfig(model_input="next_angles")
    with pytest.raises(ValueError, match="model_input"):
        SACConfig(critic_features="learned", model_input="angles")


def test_the_learned_critics_input_has_the_kinematic_layout():
    """concat(obs, action, ee', ee' - target), 4 + N + N + 4 wide, with ee' = ee + reach * f's move."""
    env_config = validate_env_args(4, segment_length=0.5)
    config = learned()
    critic = TwinQ.from_config(8, 4, config, env_config)
    kinematic = TwinQ.from_config(8, 4, config.replace(critic_features="kinematic"), env_config)
    assert isinstance(critic.features, LearnedNextEndEffector) and critic.features.reach == pytest.approx(2.0)
    assert critic.net.weights[0].shape == kinematic.net.weights[0].shape == (2, 8 + 4 + 4, 32)
    obs, action, _ = transitions(4, 6, seed=0)
    with torch.no_grad():
        x = critic_input(obs, action, critic.features)
        ee = obs[:, 2:4] + 2.0 * critic.features.move(obs, action)
    torch.testing.assert_close(x[:, :12], torch.cat((obs, action), dim=1), rtol=0, atol=0)
    torch.testing.assert_close(x[:, 12:14], ee)
    torch.testing.assert_close(x[:, 14:], ee - obs[:, :2])


def test_the_actors_gradient_flows_through_the_model_whose_weights_only_its_own_loss_moves():
    """Through the critics' features the action has f's Jacobian and f's weights no gradient; an update moves
    f exactly as one Adam step on its own loss does (the critic and actor steps leave it where that puts it)."""
    import copy

    from ikrl.sac.buffer import Batch
    from ikrl.sac.loop import seeded_run
    from ikrl.sac.optim import FlatAdam, FlatParameters

    agent = seeded_run(0, learned(), 7, 3, env_config=validate_env_args(3)).agent
    model = agent.forward_model
    obs, action, next_obs = transitions(3, 32, seed=0)
    action = action.clone().requires_grad_(True)
    q = agent.critic.min_q(obs, action).sum()
    q.backward()
    assert all(p.grad is None or not p.grad.any() for p in model.parameters())
    jacobian = torch.autograd.functional.jacobian(lambda a: model.move(obs[:1], a)[0], action[:1].detach())[:, 0]
    features_jacobian = torch.autograd.functional.jacobian(lambda a: model(obs[:1], a)[0, :2], action[:1].detach())
    torch.testing.assert_close(features_jacobian[:, 0], model.reach * jacobian)
    assert action.grad.abs().sum() > 0

    alone = copy.deepcopy(model)
    adam = FlatAdam(FlatParameters(alone.parameters()), agent.config.lr_model)
    adam.zero_grad()
    alone.loss(obs, action.detach(), next_obs).backward()
    adam.step()
    reward = torch.zeros(32)
    agent.update(Batch(obs, action.detach(), reward, reward, next_obs))
    for mine, reference in zip(model.parameters(), alone.parameters()):
        assert torch.equal(mine, reference)


@pytest.mark.numerics
@pytest.mark.parametrize(("schedule", "model_input"), [("episode", "action"), ("step", "action"),
                                                       ("episode", "next_angles")])  # fmt: skip
def test_a_learned_population_seed_is_its_single_run_and_independent_of_its_neighbours(schedule, model_input):
    """Per seed the population's history, forward model and its Adam moments are the single-seed run's to float
    tolerance (the replay rows' targets exactly); a seed alone and beside others: bit for bit."""
    from ikrl.sac import SACTrainer
    from ikrl.sac.population import PopulationTrainer

    config = learned(schedule=schedule, update_every=2, gamma=0.98 if schedule == "step" else 0.0,
                     model_input=model_input)  # fmt: skip
    population = PopulationTrainer(config, 3, [0, 3], env_kwargs=LEARNED_ENV)
    while not population.done:
        population.advance()
    population.sync_agents()
    for s, seed in enumerate(population.seeds):
        alone = SACTrainer(config, 3, seed, env_kwargs=LEARNED_ENV)
        while not alone.done:
            alone.run_episode()
        counts = ["episode", "env_steps", "updates", "n_updates"]
        assert population.history(s)[counts].equals(alone.history[counts]) and alone.updates > 0
        np.testing.assert_array_equal(population.buffer.data[s, :, :2], alone.buffer.data[0, :, :2])
        values = ["return", "critic_loss", "actor_loss", "q_value"]
        np.testing.assert_allclose(population.history(s)[values].to_numpy(), alone.history[values].to_numpy(),
                                   rtol=2e-3, atol=2e-4)  # fmt: skip
        mine, theirs = population.agents[s], alone.agent
        for x, y in zip(mine.forward_model.parameters(), theirs.forward_model.parameters()):
            torch.testing.assert_close(x, y, rtol=1e-3, atol=1e-5)
        torch.testing.assert_close(mine.forward_model_optimizer.exp_avg_sq, theirs.forward_model_optimizer.exp_avg_sq,
                                   rtol=1e-2, atol=1e-9)  # fmt: skip
        assert mine.forward_model_optimizer.step_count == theirs.forward_model_optimizer.step_count == alone.updates
    beside = train_population(config, 3, [3], env_kwargs=LEARNED_ENV)[0]
    assert beside.history.equals(population.history(1))
    for x, y in zip(beside.agent.forward_model.parameters(), population.agents[1].forward_model.parameters()):
        assert torch.equal(x, y)


@pytest.mark.numerics
def test_learned_runs_resume_bit_identically_and_checkpoints_carry_the_model(tmp_path):
    """A single run and a population resumed from a state saved mid-run end as uninterrupted ones (histories,
    the model's weights and Adam state, bit for bit); a population seed's checkpoint rebuilds its model."""
    from ikrl.sac import SACTrainer, load_checkpoint
    from ikrl.sac import resume as sac_resume

    config = learned(n_episodes=4)

    def single(resume_after: int | None) -> SACTrainer:
        trainer = SACTrainer(config, 2, 5, env_kwargs=LEARNED_ENV)
        for _ in range(resume_after or 0):
            trainer.run_episode()
        if resume_after is not None:
            sac_resume.save(trainer, tmp_path / "single.pt")
            trainer = SACTrainer(config, 2, 5, env_kwargs=LEARNED_ENV)
            sac_resume.load(trainer, tmp_path / "single.pt")
        while not trainer.done:
            trainer.run_episode()
        return trainer

    def assert_same_agent(a, b) -> None:
        for x, y in zip(a.forward_model.parameters(), b.forward_model.parameters(), strict=True):
            assert torch.equal(x, y)
        assert a.forward_model_optimizer.state_dict().keys() == b.forward_model_optimizer.state_dict().keys()
        for key, value in a.forward_model_optimizer.state_dict().items():
            other = b.forward_model_optimizer.state_dict()[key]
            assert torch.equal(value, other) if isinstance(value, torch.Tensor) else value == other

    reference, resumed = single(None), single(3)
    assert resumed.history.equals(reference.history) and reference.agent.forward_model_optimizer.step_count > 0
    assert_same_agent(resumed.agent, reference.agent)

    class Kill(Exception):
        pass

    class KillAt:
        def log_metrics(self, metrics, step=None):
            if step == 4:
                raise Kill

    state, checkpoints = tmp_path / "population.pt", [tmp_path / "seed0.pt", tmp_path / "seed1.pt"]
    uninterrupted = train_population(config, 2, [0, 1], env_kwargs=LEARNED_ENV, checkpoints=checkpoints)
    with pytest.raises(Kill):
        train_population(config, 2, [0, 1], env_kwargs=LEARNED_ENV, resume=state, checkpoint_interval=3,
                         loggers=[KillAt(), None])  # fmt: skip
    again = train_population(config, 2, [0, 1], env_kwargs=LEARNED_ENV, resume=state, checkpoint_interval=3)
    for a, b in zip(uninterrupted, again):
        assert a.history.equals(b.history)
        assert_same_agent(a.agent, b.agent)
    loaded = load_checkpoint(checkpoints[1]).agent
    assert loaded.critic.features.to_dict() == {"kind": "learned", "n_joints": 2, "hidden": [32], "reach": 2.0}
    assert loaded.critic_target.features is loaded.forward_model
    assert_same_agent(loaded, uninterrupted[1].agent)
    obs, action, _ = transitions(2, 5, seed=0)
    with torch.no_grad():
        torch.testing.assert_close(loaded.critic(obs, action), uninterrupted[1].agent.critic(obs, action))


def test_the_learned_variants_are_the_kinematic_ones_with_the_learned_model():
    from ikrl.variants import POLICY_VARIANTS, sac_config

    thesis = {"gamma": 0.98, "target_entropy": -40.0, "schedule": "episode"}
    for row in ("baseline", "latent_4", "super_distance"):
        config = sac_config(f"{row}_her_gamma0_learned", thesis)
        assert config == sac_config(f"{row}_her_gamma0_kinematic", thesis).replace(critic_features="learned")
        assert (config.model_hidden, config.lr_model) == ((128, 128), 1e-3)
        assert POLICY_VARIANTS[f"{row}_her_gamma0_learned"].actor == POLICY_VARIANTS[row].actor
    assert SACConfig().critic_features == "none"
    with pytest.raises(ValueError, match="model_hidden"):
        SACConfig(model_hidden=[0])
    with pytest.raises(ValueError, match="lr_model"):
        SACConfig(lr_model=0.0)
    with pytest.raises(ValueError, match="kind 'other'"):
        features_from_dict({"kind": "other"})
    angles = sac_config("baseline_her_gamma0_learned_angles", thesis)
    assert angles == sac_config("baseline_her_gamma0_learned", thesis).replace(model_input="next_angles")
