"""Tests of ikrl.sac: config, the tanh-Gaussian log-prob, the TD target, the update, the loop, checkpoints.

Expectations are computed another way than the code under test: TD targets by hand from
monkeypatched critics and a scripted actor; log-probabilities with
``torch.distributions.TransformedDistribution`` (and float64) instead of the fused formula; Adam
against ``torch.optim.Adam``. The learning test trains N = 2 for real (marked slow).
"""

from __future__ import annotations

import math

import numpy as np
import pandas as pd
import pytest
import torch
from torch.distributions import Normal, TanhTransform, TransformedDistribution

import ikrl
from ikrl.env import PlanarArmEnv
from ikrl.evaluate import evaluate_policy
from ikrl.sac import (
    Actor,
    Batch,
    GaussianActor,
    NonFiniteError,
    ReplayBuffer,
    SACAgent,
    SACConfig,
    SACTrainer,
    TwinQ,
    load_checkpoint,
    policy_from_checkpoint,
    register_actor,
    save_checkpoint,
    squashed_gaussian_log_prob,
    tanh_log_abs_det_jacobian,
    train_sac,
)
from ikrl.sac.optim import FlatAdam, FlatParameters
from ikrl.sac.train import ACTIVE, ONE


@pytest.fixture(autouse=True)
def _one_torch_thread():
    """Tiny tensors: one thread is faster, and far faster when the other core is busy."""
    previous = torch.get_num_threads()
    torch.set_num_threads(1)
    yield
    torch.set_num_threads(previous)


# A tiny, fast configuration for loop-level tests: short episodes, updates from the start.
TINY = SACConfig(
    actor_hidden=(16, 16),
    critic_hidden=(16, 16),
    batch_size=8,
    buffer_size=500,
    start_buffer_size=20,
    schedule="step",
    n_episodes=4,
)
TINY_ENV = {"n_time_steps": 25}


# --------------------------------------------------------------------------- config


def test_config_defaults_are_table_9_3():
    config = SACConfig()
    assert (config.lr_q, config.lr_actor, config.lr_alpha) == (1e-3, 5e-4, 1e-3)
    assert (config.init_alpha, config.gamma, config.tau) == (0.01, 0.98, 0.01)
    assert (config.batch_size, config.buffer_size, config.start_buffer_size) == (32, 50_000, 1000)
    assert (config.train_iterations, config.n_episodes, config.schedule) == (20, 5000, "episode")
    assert config.actor_hidden == (128, 128) and config.activation == "relu"
    assert config.random_steps == 0
    assert config.target_entropy == "auto"  # docs/thesis.md §8.4; the thesis's -40 is in SACConfig.thesis()
    assert SACConfig.thesis().target_entropy == -40.0
    assert SACConfig.thesis(n_episodes=7).n_episodes == 7


def test_config_round_trip_and_refusals():
    config = SACConfig(actor_hidden=[64, 32], target_entropy=-3.5, schedule="step", max_env_steps=100)
    assert config.actor_hidden == (64, 32)
    data = config.to_dict()
    assert data["actor_hidden"] == [64, 32] and isinstance(data["actor_hidden"], list)
    assert SACConfig.from_dict(data) == config
    with pytest.raises(ValueError, match="unknown SACConfig keys \\['lr_pi'\\]"):
        SACConfig.from_dict({**data, "lr_pi": 1e-3})
    with pytest.raises(ValueError, match="schedule"):
        SACConfig(schedule="epoch")
    with pytest.raises(ValueError, match="target_entropy"):
        SACConfig(target_entropy="big")
    with pytest.raises(ValueError, match="batch_size"):
        SACConfig(batch_size=0)
    with pytest.raises(ValueError, match="batch_size"):
        SACConfig(batch_size=True)
    with pytest.raises(ValueError, match="actor_hidden"):
        SACConfig(actor_hidden=(128, 0))
    with pytest.raises(ValueError, match="gamma"):
        SACConfig(gamma=float("nan"))


@pytest.mark.parametrize("n_joints", [2, 5])
def test_target_entropy_auto_is_minus_n_for_the_plain_actor(n_joints):
    obs_dim = 4 + n_joints
    agent = SACAgent(GaussianActor(obs_dim, n_joints, (8,)), TwinQ(obs_dim, n_joints, (8,)), SACConfig())
    assert agent.target_entropy == -n_joints
    agent = SACAgent(GaussianActor(obs_dim, n_joints, (8,)), TwinQ(obs_dim, n_joints, (8,)), SACConfig.thesis())
    assert agent.target_entropy == -40.0


# --------------------------------------------------------------------------- log-probabilities


def _reference_log_prob(mean, log_std, u):
    """log pi(tanh u) by torch.distributions: Normal pushed through a (cached) TanhTransform."""
    dist = TransformedDistribution(Normal(mean, log_std.exp()), [TanhTransform(cache_size=1)])
    y = dist.transforms[0](u)  # caches u, so log_prob does not invert tanh numerically
    return dist.log_prob(y).sum(-1)


def test_squashed_log_prob_matches_transformed_distribution():
    gen = torch.Generator().manual_seed(0)
    mean = torch.randn(256, 3, generator=gen, dtype=torch.float64)
    log_std = torch.empty(256, 3, dtype=torch.float64).uniform_(-2.0, 0.5, generator=gen)
    noise = torch.randn(256, 3, generator=gen, dtype=torch.float64)
    u = mean + log_std.exp() * noise
    assert u.abs().max() < 6  # moderate values, where the reference is accurate
    ours = squashed_gaussian_log_prob(noise, log_std, u)
    torch.testing.assert_close(ours, _reference_log_prob(mean, log_std, u), rtol=1e-9, atol=1e-9)


def test_tanh_correction_is_finite_where_the_naive_formula_is_not():
    u = torch.tensor([-60.0, -20.0, -9.5, 0.0, 9.5, 20.0, 60.0])
    naive = torch.log(1 - torch.tanh(u) ** 2)
    assert torch.isinf(naive[[0, 1, -2, -1]]).all()  # float32 tanh(u) rounds to +-1
    ours = tanh_log_abs_det_jacobian(u)
    assert torch.isfinite(ours).all()
    # log(1 - tanh(u)^2) = log(4) - 2|u| - 2 log(1 + exp(-2|u|)) -> log 4 - 2|u| for large |u|
    torch.testing.assert_close(ours, math.log(4.0) - 2 * u.abs() - 2 * torch.log1p(torch.exp(-2 * u.abs())))
    moderate = torch.linspace(-4, 4, 81, dtype=torch.float64)
    torch.testing.assert_close(tanh_log_abs_det_jacobian(moderate), torch.log(1 - torch.tanh(moderate) ** 2))
    # and the full log-prob stays finite at extreme pre-tanh values
    noise = torch.tensor([[0.0, 0.0]])
    assert torch.isfinite(squashed_gaussian_log_prob(noise, torch.zeros(1, 2), torch.tensor([[40.0, -40.0]]))).all()


def test_actor_samples_reparameterised_and_log_prob_consistent():
    torch.manual_seed(0)
    actor = GaussianActor(6, 2, (16, 16))
    actor.set_generator(torch.Generator().manual_seed(3))
    obs = torch.randn(64, 6)
    action, log_prob = actor(obs)
    assert action.shape == (64, 2) and log_prob.shape == (64,)
    assert (action.abs() < 1).all()
    # replay the same noise and compute the density with torch.distributions
    noise = torch.randn(64, 2, generator=torch.Generator().manual_seed(3))
    mean, log_std = actor.policy.mean_and_log_std(obs)
    u = mean + log_std.exp() * noise
    torch.testing.assert_close(action, torch.tanh(u))
    torch.testing.assert_close(log_prob, _reference_log_prob(mean, log_std, u), rtol=1e-5, atol=1e-5)
    assert log_std.min() >= -5.0 and log_std.max() <= 2.0
    # reparameterised: gradients reach the policy weights through the action
    action.sum().backward()
    assert actor.policy.net.layers[0].weight.grad.abs().sum() > 0
    # deterministic action is tanh(mean)
    torch.testing.assert_close(actor.act(obs, deterministic=True), torch.tanh(mean).detach())


# --------------------------------------------------------------------------- the update


class _ScriptedActor(Actor):
    """Returns fixed actions and log-probs (one trainable scalar so the optimiser has something)."""

    actor_type = "scripted-test"

    def __init__(self, obs_dim, action_dim, action, log_prob):
        super().__init__()
        self.obs_dim, self.action_dim, self.output_dim = obs_dim, action_dim, action_dim
        self.scale = torch.nn.Parameter(torch.tensor(1.0))
        self._action, self._log_prob = action, log_prob

    def forward(self, obs):
        n = obs.shape[0]
        return self.scale * self._action[:n], self._log_prob[:n] * self.scale

    def deterministic(self, obs):
        return self._action[: obs.shape[0]]

    def init_kwargs(self):
        return {}

    def set_generator(self, generator):
        pass


def test_td_target_terminated_vs_truncated_by_hand(monkeypatch):
    """Transition 0 ended in success (terminated), transition 1 ended by truncation only."""
    obs_dim, n = 6, 2
    gamma, alpha = 0.9, 0.5
    reward = torch.tensor([-0.1, -0.7])
    terminated = torch.tensor([1.0, 0.0])  # what the buffer stores for these two
    next_action = torch.tensor([[0.2, -0.2], [0.4, 0.1]])
    next_log_prob = torch.tensor([-1.5, -2.0])
    q_target = torch.tensor([[3.0, -4.0], [2.0, -5.0]])  # (critic j, sample)
    agent = SACAgent(GaussianActor(obs_dim, n, (8,)), TwinQ(obs_dim, n, (8,)), SACConfig(gamma=gamma, init_alpha=alpha))

    def fake_target_critic(obs, action):
        torch.testing.assert_close(action, next_action)  # evaluated at a' ~ pi(.|s')
        return q_target

    monkeypatch.setattr(agent.critic_target, "forward", fake_target_critic)
    y = agent.td_target(reward, terminated, torch.zeros(2, obs_dim), next_action, next_log_prob, alpha)
    # terminated: no bootstrap at all
    assert y[0].item() == pytest.approx(-0.1)
    # truncated: r + gamma (min(2, -5) - alpha * log pi) = -0.7 + 0.9 (-5 + 0.5 * 2) = -4.3
    assert y[1].item() == pytest.approx(-0.7 + 0.9 * (-5.0 + 0.5 * 2.0))


def test_update_uses_the_td_target_and_clipped_double_q(monkeypatch):
    """Through ``update``: a scripted actor, a monkeypatched target critic; check y and the critic loss."""
    obs_dim, n, gamma = 6, 2, 0.9
    alpha = 0.25
    actions = torch.tensor([[0.1, 0.2], [0.3, -0.1], [0.5, 0.5], [-0.5, 0.0]])  # rows: s (2), then s' (2)
    log_probs = torch.tensor([-1.0, -1.0, -3.0, -4.0])
    agent = SACAgent(
        _ScriptedActor(obs_dim, n, actions, log_probs),
        TwinQ(obs_dim, n, (8,)),
        SACConfig(gamma=gamma, init_alpha=alpha, learn_alpha=False),
    )
    q_target = torch.tensor([[1.0, 7.0], [2.0, 6.0]])
    monkeypatch.setattr(agent.critic_target, "forward", lambda obs, action: q_target)
    batch = Batch(
        obs=torch.randn(2, obs_dim),
        action=torch.tensor([[0.0, 0.1], [0.2, 0.2]]),
        reward=torch.tensor([-0.5, -0.25]),
        terminated=torch.tensor([0.0, 1.0]),
        next_obs=torch.randn(2, obs_dim),
    )
    with torch.no_grad():
        q = agent.critic(batch.obs, batch.action)
    stats = agent.update(batch)
    expected_y = torch.tensor([-0.5 + gamma * (1.0 - alpha * -3.0), -0.25])  # min(1, 2) = 1; terminated: r
    assert stats.td_target == pytest.approx(expected_y.mean().item(), rel=1e-6)
    assert stats.critic_loss == pytest.approx(((q - expected_y) ** 2).mean().item(), rel=1e-5)
    assert stats.alpha == pytest.approx(alpha)  # learn_alpha=False keeps it
    assert stats.log_prob == pytest.approx(-1.0)


def test_update_moves_the_networks_and_soft_updates_the_targets():
    torch.manual_seed(0)
    obs_dim, n = 6, 2
    agent = SACAgent(GaussianActor(obs_dim, n, (16, 16)), TwinQ(obs_dim, n, (16, 16)), SACConfig(tau=0.1))
    buffer = ReplayBuffer(100, obs_dim, n, [np.random.default_rng(0)])
    rng = np.random.default_rng(1)
    for _ in range(50):
        buffer.add(ONE, rng.normal(size=obs_dim), rng.uniform(-1, 1, n), -rng.random(), rng.normal(size=obs_dim), False)
    critic_before = [p.detach().clone() for p in agent.critic.parameters()]
    target_before = [p.detach().clone() for p in agent.critic_target.parameters()]
    actor_before = [p.detach().clone() for p in agent.actor.parameters()]
    log_alpha_before = agent.log_alpha
    agent.update(buffer.sample(16, ACTIVE).seed(0))
    for p, before, target, target_old in zip(
        agent.critic.parameters(), critic_before, agent.critic_target.parameters(), target_before
    ):
        assert not torch.equal(p, before)
        # target <- (1 - tau) target + tau * critic (the critic after its step)
        torch.testing.assert_close(target, 0.9 * target_old + 0.1 * p.detach())
    assert all(not torch.equal(p, b) for p, b in zip(agent.actor.parameters(), actor_before))
    assert agent.log_alpha != log_alpha_before
    # the targets never get gradients
    assert all(p.grad is None and not p.requires_grad for p in agent.critic_target.parameters())


@pytest.mark.numerics
@pytest.mark.parametrize("fused", [True, False])
def test_flat_adam_matches_torch_adam(monkeypatch, fused):
    import ikrl.sac.optim as optim

    monkeypatch.setattr(optim, "_HAS_FUSED_ADAM", fused and optim._HAS_FUSED_ADAM)
    torch.manual_seed(0)
    ours, ref = TwinQ(5, 2, (8,)), TwinQ(5, 2, (8,))
    ref.load_state_dict(ours.state_dict())
    opt = FlatAdam(FlatParameters(ours.parameters()), lr=0.01)
    ref_opt = torch.optim.Adam(ref.parameters(), lr=0.01)
    x, a = torch.randn(16, 5), torch.randn(16, 2)
    for _ in range(30):
        opt.zero_grad()
        ours(x, a).square().mean().backward()
        opt.step()
        ref_opt.zero_grad()
        ref(x, a).square().mean().backward()
        ref_opt.step()
    for p, q in zip(ours.parameters(), ref.parameters()):
        torch.testing.assert_close(p, q, rtol=1e-5, atol=1e-6)
    ours.zero_grad()  # sets .grad to None; the flat buffer must re-attach
    opt.zero_grad()
    assert all(p.grad is not None for p in ours.parameters())


def test_actor_interface_admits_a_latent_style_actor():
    """An actor that samples a 3-D latent and decodes it with a frozen map to N = 2 actions plugs in."""

    class ToyLatentActor(Actor):
        actor_type = "toy-latent-test"

        def __init__(self, obs_dim, action_dim, latent_dim=3):
            super().__init__()
            from ikrl.sac import SquashedGaussian

            self.obs_dim, self.action_dim, self.output_dim = obs_dim, action_dim, latent_dim
            self.policy = SquashedGaussian(obs_dim, latent_dim, (16,))
            self.decoder = torch.nn.Linear(latent_dim + obs_dim - 2, action_dim).requires_grad_(False)

        def _decode(self, z, obs):
            return torch.tanh(self.decoder(torch.cat((z, obs[:, 2:]), -1)))

        def forward(self, obs):
            z, log_prob = self.policy(obs)
            return self._decode(z, obs), log_prob  # log-prob of the sampled latent

        def deterministic(self, obs):
            return self._decode(self.policy.mode(obs), obs)

        def init_kwargs(self):
            return {"obs_dim": self.obs_dim, "action_dim": self.action_dim, "latent_dim": self.output_dim}

        def set_generator(self, generator):
            self.policy.generator = generator

    register_actor(ToyLatentActor)
    config = SACConfig(batch_size=8, buffer_size=200, start_buffer_size=20, schedule="step", n_episodes=2)
    trainer = SACTrainer(config, 2, 0, env_kwargs=TINY_ENV, make_actor=lambda o, n, c: ToyLatentActor(o, n))
    decoder_before = trainer.agent.actor.decoder.weight.clone()
    assert trainer.agent.target_entropy == -3.0  # "auto" = -(latent dim)
    while not trainer.done:
        trainer.run_episode()
    assert trainer.updates > 0
    torch.testing.assert_close(trainer.agent.actor.decoder.weight, decoder_before)  # frozen stays frozen
    trainer.close()


# --------------------------------------------------------------------------- buffer and loop


def test_replay_buffer_ring_and_seeded_sampling():
    buffer = ReplayBuffer(3, 2, 1, [np.random.default_rng(0), np.random.default_rng(1)])
    for i in range(5):
        buffer.add(ONE, np.full(2, i), np.full(1, -i), float(i), np.full(2, 10 + i), i % 2 == 0)
    assert buffer.size.tolist() == [3, 0] and buffer.position.tolist() == [2, 0]
    assert sorted(buffer.data[0, :, -1].tolist()) == [12.0, 13.0, 14.0]  # oldest two overwritten
    assert not buffer.data[1].any()  # seed 1 never added
    batch = buffer.as_batch(buffer.data[0, [0, 1, 2]])
    for row in range(3):
        i = int(batch.reward[row])
        assert batch.obs[row].tolist() == [i, i] and batch.action[row].tolist() == [-i]
        assert batch.next_obs[row].tolist() == [10 + i, 10 + i] and batch.terminated[row] == (i % 2 == 0)
    buffer.add(np.array([0, 1]), np.zeros((2, 2)), np.zeros((2, 1)), np.array([7.0, 8.0]), np.zeros((2, 2)), False)
    assert buffer.data[1, 0, buffer.columns["reward"]] == 8.0 and buffer.size.tolist() == [3, 1]
    same = ReplayBuffer(3, 2, 1, [np.random.default_rng(7), np.random.default_rng(8)])
    other = ReplayBuffer(3, 2, 1, [np.random.default_rng(7), np.random.default_rng(9)])
    same.size[:] = other.size[:] = 3
    first = np.array([True, False])
    assert torch.equal(same.sample(10, first).reward, other.sample(10, first).reward)  # seed 1 draws nothing
    with pytest.raises(ValueError, match="empty replay buffer"):
        ReplayBuffer(3, 2, 1, [np.random.default_rng(0)]).sample(4, ACTIVE)


def test_truncated_episode_is_stored_as_not_terminated():
    config = TINY.replace(n_episodes=1, start_buffer_size=10**6)
    trainer = SACTrainer(config, 2, seed=0, env_kwargs={"n_time_steps": 3})
    row = trainer.run_episode()
    assert row["episode_length"] == 3 and row["success"] == 0.0  # three steps cannot reach the target here
    terminated = trainer.buffer.data[0, : trainer.buffer.size[0], trainer.buffer.columns["terminated"]]
    assert np.all(terminated == 0.0)  # the last transition was truncated, and it will bootstrap
    trainer.close()


def test_episode_schedule_updates_after_episodes_once_the_buffer_is_large_enough():
    config = SACConfig.thesis(
        actor_hidden=(8,), critic_hidden=(8,), batch_size=4, start_buffer_size=30, train_iterations=5, n_episodes=4
    )
    result = train_sac(config, 2, 0, env_kwargs={"n_time_steps": 20}, progress=False)
    history = result.history
    buffer_sizes = history["env_steps"].to_numpy()
    expected = np.where(buffer_sizes > 30, 5, 0)
    assert history["n_updates"].tolist() == expected.tolist()
    assert history.loc[history["n_updates"] == 0, "critic_loss"].isna().all()
    assert history.loc[history["n_updates"] > 0, "critic_loss"].notna().all()


def test_step_schedule_counts_updates():
    config = TINY.replace(update_every=2, gradient_steps=3, n_episodes=3, start_buffer_size=10)
    trainer = SACTrainer(config, 2, 0, env_kwargs=TINY_ENV)
    while not trainer.done:
        trainer.run_episode()
    # updates at every even step t with t > 10 transitions stored, 3 each
    expected = 3 * sum(1 for t in range(1, trainer.env_steps + 1) if t % 2 == 0 and t > 10)
    assert trainer.updates == expected
    trainer.close()


def test_max_env_steps_and_random_steps():
    config = TINY.replace(n_episodes=100, max_env_steps=60, random_steps=30)
    result = train_sac(config, 2, 0, env_kwargs=TINY_ENV)
    assert result.env_steps == 60
    assert np.isnan(result.history["log_prob"].iloc[0])  # the first episode acted at random only


def test_logger_gets_one_call_per_episode_without_nan():
    calls = []

    class Logger:
        def log_metrics(self, metrics, step=None):
            calls.append((step, metrics))

    result = train_sac(TINY.replace(start_buffer_size=40), 2, 0, env_kwargs=TINY_ENV, logger=Logger(), progress=False)
    assert [step for step, _ in calls] == [1, 2, 3, 4]
    required = {"score_per_step", "episode_length", "success", "log_prob", "alpha", "score_per_step_mean20",
                "episode_length_mean20"}  # fmt: skip
    for _, metrics in calls:
        assert required <= set(metrics)
        assert all(math.isfinite(v) for v in metrics.values())
    assert "critic_loss" not in calls[0][1]  # no update in episode 1 (25 steps, start at 40)
    assert {"critic_loss", "actor_loss", "alpha_loss"} <= set(calls[-1][1])
    history = result.history
    assert history["score_per_step_mean20"].iloc[-1] == pytest.approx(history["score_per_step"].mean())
    first = history.iloc[0]
    assert first["score_per_step"] == pytest.approx(first["return"] / first["episode_length"])


def test_refuses_an_action_space_the_tanh_cannot_cover():
    with pytest.raises(ValueError, match="action space"):
        SACTrainer(TINY, 2, 0, env_kwargs={"action_mode": "one_shot"})


# --------------------------------------------------------------------------- determinism


@pytest.mark.numerics
def test_same_seed_same_history_other_seed_differs():
    config = TINY.replace(n_episodes=3)
    rng_state = torch.random.get_rng_state()
    first = train_sac(config, 2, seed=11, env_kwargs=TINY_ENV).history
    assert torch.equal(torch.random.get_rng_state(), rng_state)  # the caller's global RNG is untouched
    second = train_sac(config, 2, seed=11, env_kwargs=TINY_ENV).history
    other = train_sac(config, 2, seed=12, env_kwargs=TINY_ENV).history
    assert first["n_updates"].sum() > 0
    pd.testing.assert_frame_equal(first, second)
    assert not first["return"].equals(other["return"])


@pytest.mark.numerics
def test_a_trainer_restored_from_its_state_dict_goes_on_as_if_never_stopped():
    """``load_state_dict(state_dict())`` between episodes, into a fresh trainer and into one that went on
    meanwhile: both end with the uninterrupted run's history and weights, bit for bit."""
    import copy
    import io

    config = TINY.replace(n_episodes=5)

    def run(trainer: SACTrainer) -> SACTrainer:
        while not trainer.done:
            trainer.run_episode()
        return trainer

    reference = run(SACTrainer(config, 2, 0, env_kwargs=TINY_ENV))
    first = SACTrainer(config, 2, 0, env_kwargs=TINY_ENV)
    for _ in range(3):
        first.run_episode()
    assert first.updates > 0
    buffer = io.BytesIO()
    torch.save(first.state_dict(), buffer)
    buffer.seek(0)
    state = torch.load(buffer, weights_only=True)  # plain data only
    assert state.keys() >= {"agent", "buffer", "rngs", "counters", "rows"}
    first.run_episode()  # the trainer goes on: what it saved stays as saved
    for trainer in (SACTrainer(config, 2, 0, env_kwargs=TINY_ENV), first):
        trainer.load_state_dict(copy.deepcopy(state))
        run(trainer)
        pd.testing.assert_frame_equal(trainer.history, reference.history)
        mine, theirs = trainer.agent.state_dict(), reference.agent.state_dict()
        for part in ("actor", "critic", "critic_target"):
            assert all(torch.equal(mine[part][k], theirs[part][k]) for k in theirs[part]), part
        assert mine["log_alpha"] == theirs["log_alpha"]


def test_each_trainer_declares_its_resume_format_and_an_older_version_is_refused(tmp_path):
    from ikrl.sac import resume as sac_resume
    from ikrl.sac.population import PopulationTrainer

    single = SACTrainer(TINY.replace(n_episodes=2), 2, 0, env_kwargs=TINY_ENV)
    single.run_episode()
    population = PopulationTrainer(TINY.replace(n_episodes=2), 2, [0], env_kwargs=TINY_ENV)
    for trainer, expected in ((single, ("ikrl.sac.resume", 2)), (population, ("ikrl.sac.population.resume", 1))):
        payload = sac_resume.payload(trainer)
        assert (payload["format"], payload["format_version"]) == expected
    older = {**sac_resume.payload(single), "format_version": 1}  # the buffer before it had a seed axis
    torch.save(older, tmp_path / "resume.pt")
    with pytest.raises(ValueError, match="has format version 1, this ikrl reads 2"):
        sac_resume.load(SACTrainer(TINY.replace(n_episodes=2), 2, 0, env_kwargs=TINY_ENV), tmp_path / "resume.pt")
    sac_resume.save(single, tmp_path / "resume.pt")  # the current version loads
    assert (
        sac_resume.load(
            SACTrainer(TINY.replace(n_episodes=2), 2, 0, env_kwargs=TINY_ENV), tmp_path / "resume.pt"
        ).completed
        == 1
    )


def test_a_state_dict_of_another_length_is_refused():
    trainer = SACTrainer(TINY.replace(n_episodes=2), 2, 0, env_kwargs=TINY_ENV)
    trainer.run_episode()
    state = trainer.state_dict()
    state["rows"] = []
    with pytest.raises(ValueError, match="0 history rows for 1 episodes"):
        SACTrainer(TINY.replace(n_episodes=2), 2, 0, env_kwargs=TINY_ENV).load_state_dict(state)


# --------------------------------------------------------------------------- non-finite guard


def test_nan_reward_stops_the_run_naming_reward_and_episode(monkeypatch, tmp_path):
    original = PlanarArmEnv.step
    count = {"steps": 0}

    def step(self, action):
        obs, reward, terminated, truncated, info = original(self, action)
        count["steps"] += 1
        return obs, (math.nan if count["steps"] == 30 else reward), terminated, truncated, info

    monkeypatch.setattr(PlanarArmEnv, "step", step)
    path = tmp_path / "sac.pt"
    with pytest.raises(NonFiniteError, match=r"non-finite reward nan at episode 2, step 5") as info:
        train_sac(TINY, 2, 0, env_kwargs=TINY_ENV, checkpoint=path)
    assert isinstance(info.value, ValueError)
    assert not path.exists() and not list(tmp_path.iterdir())  # no checkpoint, no partial file


def test_nan_critic_weight_is_named_as_q_value_at_its_episode():
    trainer = SACTrainer(TINY, 2, 0, env_kwargs=TINY_ENV)
    trainer.run_episode()
    trainer.run_episode()
    assert trainer.updates > 0
    with torch.no_grad():
        trainer.agent.critic.net.weights[1][0, 3, 2] = math.nan
    with pytest.raises(NonFiniteError, match=r"non-finite Q value at episode 3, update 1 of the episode"):
        trainer.run_episode()
    trainer.close()


def test_exploding_alpha_is_named():
    trainer = SACTrainer(TINY, 2, 0, env_kwargs=TINY_ENV)
    trainer.run_episode()
    trainer.agent.log_alpha = 1e6  # exp overflows: alpha = inf
    with pytest.raises(NonFiniteError, match=r"non-finite alpha at episode 2"):
        trainer.run_episode()
    trainer.close()


@pytest.mark.filterwarnings("ignore:invalid value encountered:RuntimeWarning")
def test_nan_actor_weight_is_named_as_action():
    trainer = SACTrainer(TINY.replace(start_buffer_size=10**6), 2, 0, env_kwargs=TINY_ENV)
    with torch.no_grad():
        trainer.agent.actor.policy.net.layers[0].bias[0] = math.nan
    with pytest.raises(NonFiniteError, match=r"non-finite action .* at episode 1, step 1"):
        trainer.run_episode()
    trainer.close()


# --------------------------------------------------------------------------- checkpoints


@pytest.fixture(scope="module")
def trained(tmp_path_factory):
    path = tmp_path_factory.mktemp("sac") / "sac.pt"
    result = train_sac(TINY.replace(n_episodes=3), 2, 5, env_kwargs=TINY_ENV, checkpoint=path)
    return result, path


def test_checkpoint_round_trip(trained):
    result, path = trained
    loaded = load_checkpoint(path, expected_n_joints=2, expected_actor="gaussian")
    obs = np.random.default_rng(0).uniform(-1, 1, (32, 6)).astype(np.float32)
    np.testing.assert_array_equal(policy_from_checkpoint(path)(obs), result.policy()(obs))
    for name in ("critic", "critic_target"):
        for p, q in zip(getattr(loaded.agent, name).parameters(), getattr(result.agent, name).parameters()):
            assert torch.equal(p, q)
    assert loaded.agent.log_alpha == result.agent.log_alpha
    assert loaded.config == result.config
    meta = loaded.metadata
    assert (meta["n_joints"], meta["obs_dim"], meta["action_dim"], meta["actor_type"]) == (2, 6, 2, "gaussian")
    assert (meta["seed"], meta["episodes_trained"], meta["ikrl_version"]) == (5, 3, ikrl.__version__)
    assert meta["env_kwargs"] == TINY_ENV
    assert loaded.agent.critic_optimizer.step_count == result.agent.critic_optimizer.step_count == result.updates


def test_checkpoint_loads_with_weights_only(trained):
    _, path = trained
    data = torch.load(path, weights_only=True)
    assert data["format"] == "ikrl.sac"
    assert isinstance(data["state"]["actor"]["policy.net.layers.0.weight"], torch.Tensor)
    assert SACConfig.from_dict(data["config"]) == TINY.replace(n_episodes=3)


def test_checkpoint_policy_drives_evaluate_policy(trained):
    result, path = trained
    policy = policy_from_checkpoint(path, expected_n_joints=2)
    evaluation = evaluate_policy(policy, 2, grid_size=3)
    reference = evaluate_policy(result.policy(), 2, grid_size=3)
    np.testing.assert_array_equal(evaluation.min_distance, reference.min_distance)
    assert policy(np.zeros(6, dtype=np.float32)).shape == (2,)
    with pytest.raises(ValueError, match="shape"):
        policy(np.zeros((4, 7), dtype=np.float32))


def test_checkpoint_refuses_other_n_and_actor(trained):
    _, path = trained
    with pytest.raises(ValueError, match=rf"{path.name} is for N = 2 joints, but N = 5 was expected"):
        load_checkpoint(path, expected_n_joints=5)
    with pytest.raises(ValueError, match=r"holds a 'gaussian' actor, but a 'latent' actor was expected"):
        policy_from_checkpoint(path, expected_actor="latent")


def test_checkpoint_corrupt_or_foreign_files_are_named(trained, tmp_path):
    _, path = trained
    truncated = tmp_path / "truncated.pt"
    truncated.write_bytes(path.read_bytes()[: path.stat().st_size // 2])
    garbage = tmp_path / "garbage.pt"
    garbage.write_bytes(b"not a checkpoint at all")
    foreign = tmp_path / "foreign.pt"
    torch.save({"weights": torch.zeros(3)}, foreign)
    for bad in (truncated, garbage):
        with pytest.raises(ValueError, match=rf"checkpoint .*{bad.name} is unreadable"):
            load_checkpoint(bad)
    with pytest.raises(ValueError, match=rf"{foreign.name} is not an ikrl SAC checkpoint"):
        load_checkpoint(foreign)
    with pytest.raises(FileNotFoundError):
        load_checkpoint(tmp_path / "missing.pt")


def test_save_checkpoint_is_atomic_and_leaves_no_partial_files(trained, tmp_path):
    result, _ = trained
    out = save_checkpoint(tmp_path / "nested" / "a.pt", result.agent, seed=1, episodes_trained=3)
    assert out.exists()
    assert [p.name for p in out.parent.iterdir()] == ["a.pt"]


def test_the_same_agent_saves_to_the_same_bytes_whatever_the_file_name(trained, tmp_path):
    """An evaluation records its checkpoint's SHA-256: the same weights and metadata must give the same file
    (torch.save to a path names the archive's records after the temporary file the atomic write uses)."""
    import hashlib

    from ikrl.resume import save_state

    result, _ = trained
    digests = {hashlib.sha256(save_checkpoint(tmp_path / name, result.agent, seed=1, episodes_trained=3).read_bytes())
               .hexdigest() for name in ("a.pt", "b.pt", "policy.pt")}  # fmt: skip
    assert len(digests) == 1
    states = {hashlib.sha256(save_state(tmp_path / name, {"x": torch.arange(3)}).read_bytes()).hexdigest()
              for name in ("r1.pt", "resume.pt")}  # fmt: skip
    assert len(states) == 1


# --------------------------------------------------------------------------- it learns


@pytest.mark.slow
@pytest.mark.learning
@pytest.mark.timeout(240)
def test_sac_learns_to_reach_on_two_joints(learning_seeds, record_property):
    """N = 2: the deterministic policy must solve >= 60 % of the 9 x 9 evaluation grid within 50 steps (from
    (2, 0), epsilon 0.1). Within the thesis's 400 steps an untrained actor already solves 0.41-0.47 of this
    grid by wandering; within 50 it solves 0.14-0.15 (seeds 0, 1), and a trained one as much as within 400.

    Settings: the per-step schedule with an update of 128 transitions every 2 env steps once the buffer
    holds 1,000, tau 0.005, a myopic critic (gamma 0, as the default config), [64, 64] networks, 12,000 env
    steps in 100-step training episodes (more targets per step than 400-step ones); otherwise Table 9.3 with
    target entropy "auto" (-2). Measured within 50 steps on an AMD EPYC of family 26 (Zen 5): seeds 0-5 0.74 /
    0.91 / 0.85 / 0.91 / 0.77 / 0.72; under MKL_CBWR=AVX2 ATEN_CPU_CAPABILITY=avx2 seeds 0-3 0.85 / 0.91 / 0.91 /
    0.93; MKL_CBWR=COMPATIBLE 0.83 / 0.88 / 0.86; ATEN_CPU_CAPABILITY=default 0.91 / 0.94 / 0.85 (~8 CPU s a
    seed). On an earlier EPYC model (within 400 steps) seed 0 gave 0.91 plain and 0.83 under the AVX2
    setting: one seed moves by 0.17 across CPU models. With [128, 128] networks on this schedule 102 CPU s for six seeds; [64,
    64] with an update of 64 every env step 74 CPU s and 0.70 for seed 0. With Table 9.3's gamma it took 25,000
    env steps for 0.86-1.00 (0.80 for seed 3 on an Intel CPU).
    """
    config = SACConfig(
        schedule="step",
        update_every=2,
        gradient_steps=1,
        batch_size=128,
        tau=0.005,
        start_buffer_size=1000,
        n_episodes=10**6,
        max_env_steps=12_000,
        gamma=0.0,
        actor_hidden=(64, 64),
        critic_hidden=(64, 64),
    )
    (seed,) = learning_seeds(0)
    result = train_sac(config, 2, seed=seed, env_kwargs={"n_time_steps": 100})
    evaluation = evaluate_policy(result.policy(), 2, grid_size=9, n_time_steps=50)
    record_property("measured", evaluation.solved_ratio)
    record_property("bound", ">= 0.6 within 50 steps")
    assert evaluation.solved_ratio >= 0.6, (evaluation.solved_ratio, result.history.tail(5).to_dict("records"))
