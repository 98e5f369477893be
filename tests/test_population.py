"""Population SAC (ikrl.sac.population): S seeds batched in one process, each as if it ran alone."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from ikrl.evaluate import evaluate_policy
from ikrl.sac import SACConfig, SACTrainer, policy_from_checkpoint
from ikrl.sac import resume as sac_resume
from ikrl.sac.population import PopulationTrainer, check_seeds, train_population
from ikrl.sac.stacked import single_views

# Equalities between differently batched computations, learning: .ci/run runs these twice.
pytestmark = pytest.mark.numerics

ENV = {"n_time_steps": 30}
COLUMNS = ["episode", "env_steps", "updates", "episode_length", "n_updates"]
VALUES = ["return", "final_distance", "log_prob", "alpha", "critic_loss", "actor_loss", "q_value"]


def small(**changes) -> SACConfig:
    return SACConfig(**{"n_episodes": 6, "start_buffer_size": 50, "train_iterations": 5, **changes})


def single_run(config: SACConfig, seed: int, n_joints: int = 2, **kwargs) -> SACTrainer:
    trainer = SACTrainer(config, n_joints, seed, env_kwargs=ENV, **kwargs)
    while not trainer.done:
        trainer.run_episode()
    return trainer


def test_seeds_are_checked():
    with pytest.raises(ValueError, match="at least one seed"):
        check_seeds([])
    with pytest.raises(ValueError, match=r"repeated: \[3\]"):
        check_seeds([1, 3, 3])
    with pytest.raises(ValueError, match="ints >= 0"):
        check_seeds([0, 1.5])
    with pytest.raises(ValueError, match="2 entries for 3 seeds"):
        train_population(small(), 2, [0, 1, 2], env_kwargs=ENV, checkpoints=["a.pt", "b.pt"])


def test_each_seed_draws_what_its_single_run_draws():
    """Targets, initial weights and the first episode's actions of every seed are its single run's."""
    config = small(start_buffer_size=10_000, n_episodes=2)  # no update: the first episodes' draws only
    population = PopulationTrainer(config, 3, [4, 0, 7], env_kwargs=ENV)
    for s, seed in enumerate(population.seeds):
        alone = SACTrainer(config, 3, seed, env_kwargs=ENV)
        for i, layer in enumerate(alone.agent.actor.policy.net.layers):
            assert torch.equal(population.population.policy.net.weights[i][s], layer.weight.T)
        for i, weight in enumerate(alone.agent.critic.net.weights):
            assert torch.equal(population.population.critic.weights[i][2 * s : 2 * s + 2], weight)
        assert population.population.log_alpha[s] == alone.agent.log_alpha
    while not population.done:
        population.advance()
    for s, seed in enumerate(population.seeds):
        alone = single_run(config, seed, n_joints=3)
        rows = population.buffer.data[s, : population.buffer.size[s]]
        assert population.buffer.size[s] == alone.buffer.size[0]
        mine = alone.buffer.data[0, : alone.buffer.size[0]]
        np.testing.assert_array_equal(rows[:, :2], mine[:, :2])  # the targets, exactly
        np.testing.assert_allclose(rows, mine, rtol=1e-5, atol=1e-5)  # actions and what follows


@pytest.mark.parametrize("schedule", ["episode", "step"])
def test_a_seed_runs_the_same_whatever_seeds_share_its_population(schedule):
    """Bit for bit: each member's arithmetic is its own (batched matmuls per member), and a seed
    draws only from its own streams, so `sac.seeds_per_job` cannot change a seed's results."""
    config = small(schedule=schedule, update_every=2)
    alone = train_population(config, 2, [5], env_kwargs=ENV)[0]
    shared = train_population(config, 2, [2, 5, 9], env_kwargs=ENV)[1]
    assert alone.history.equals(shared.history)
    for x, y in zip(alone.agent.actor.state_dict().values(), shared.agent.actor.state_dict().values()):
        assert torch.equal(x, y)


def test_population_matches_single_seed_training_episode_schedule():
    """Alg. 1 per seed: histories equal the single-seed runs' (counts exactly, values to float tolerance)."""
    config = small(n_episodes=5)
    results = train_population(config, 2, [0, 3], env_kwargs=ENV)
    for result in results:
        reference = single_run(config, result.seed).history
        assert result.history[COLUMNS].equals(reference[COLUMNS])
        np.testing.assert_allclose(
            result.history[VALUES].to_numpy(), reference[VALUES].to_numpy(), rtol=2e-3, atol=2e-4
        )


def test_population_matches_single_seed_training_step_schedule_and_env_step_limit():
    """The step schedule, with seeds whose episodes end at different steps and a max_env_steps cut."""
    config = small(schedule="step", update_every=2, gradient_steps=2, n_episodes=100, max_env_steps=140)
    results = train_population(config, 2, [1, 6, 8], env_kwargs=ENV)
    for result in results:
        reference = single_run(config, result.seed).history
        assert result.env_steps == 140
        assert result.history[COLUMNS].equals(reference[COLUMNS])
        np.testing.assert_allclose(
            result.history[VALUES].to_numpy(), reference[VALUES].to_numpy(), rtol=2e-3, atol=2e-4
        )


def test_seeds_that_start_and_stop_updating_at_different_episodes():
    """Episode schedule with max_env_steps: seeds pass start_buffer_size and their step limit at
    different episodes; a waiting or finished seed's weights and moments stay as they are."""
    config = small(n_episodes=50, start_buffer_size=40, max_env_steps=150)
    env = {"n_time_steps": 30, "epsilon": 0.6}  # wide success radius: episode lengths differ per seed
    results = train_population(config, 2, [0, 1, 2, 3], env_kwargs=env)
    assert len({r.episodes for r in results}) > 1 or len({r.updates for r in results}) > 1
    for result in results:
        trainer = SACTrainer(config, 2, result.seed, env_kwargs=env)
        while not trainer.done:
            trainer.run_episode()
        reference = trainer.history
        assert result.history[COLUMNS].equals(reference[COLUMNS]), result.seed
        np.testing.assert_allclose(
            result.history[VALUES].to_numpy(), reference[VALUES].to_numpy(), rtol=2e-3, atol=2e-4
        )


@pytest.mark.parametrize("gamma", [0.98, 0.0])
def test_stacked_gradients_equal_each_seeds_own_gradients(gamma):
    """One update on the same minibatch and noise: each seed's gradients are its single agent's (with
    gamma 0 the population skips s', the single agent computes it and multiplies it by 0)."""
    config = small(start_buffer_size=10_000, n_episodes=2, gamma=gamma)
    population = PopulationTrainer(config, 3, [0, 1, 2], env_kwargs=ENV)
    assert population.population.skip_next_state == (gamma == 0.0)
    while not population.done:
        population.advance()
    singles = []
    for s, seed in enumerate(population.seeds):
        alone = SACTrainer(config, 3, seed, env_kwargs=ENV)
        alone.agent.actor.set_generator(torch.Generator().manual_seed(100 + s))
        singles.append(alone)
    agent = population.population
    agent.generators[:] = [torch.Generator().manual_seed(100 + s) for s in range(3)]
    active = np.ones(3, dtype=bool)
    batch = population.buffer.sample(32, active)
    agent.update(batch, active)
    for s, alone in enumerate(singles):
        alone.agent.update(type(batch)(*(t[s] for t in batch)))
        actor_grads = single_views([p.grad for p in agent.actor_optimizer.params], [s], "policy")
        critic_grads = single_views([p.grad for p in agent.critic_optimizer.params], [2 * s, 2 * s + 1], "critic")
        single_actor = torch.cat([g.reshape(-1) for g in actor_grads])
        single_critic = torch.cat([g.reshape(-1) for g in critic_grads])
        torch.testing.assert_close(single_critic, alone.agent._critic_flat.grad, rtol=1e-4, atol=1e-6)
        torch.testing.assert_close(single_actor, alone.agent._actor_flat.grad, rtol=1e-4, atol=1e-6)


@pytest.mark.parametrize("schedule", ["episode", "step"])
def test_a_myopic_critic_skips_the_next_state_and_trains_the_same(schedule):
    """gamma 0: the TD target is the reward, so the update leaves s' out (no policy or target-critic
    pass over it) and trains, bit for bit, what the full update (s' computed, multiplied by 0) trains."""
    config = small(gamma=0.0, schedule=schedule, update_every=2, relabel={"strategy": "future", "k": 4})

    def run(skip: bool) -> PopulationTrainer:
        trainer = PopulationTrainer(config, 3, [0, 1], env_kwargs=ENV)
        trainer.population.skip_next_state = skip
        while not trainer.done:
            trainer.advance()
        return trainer

    skipped, full = run(True), run(False)
    assert skipped.updates.sum() > 0
    for s in range(2):
        assert skipped.history(s).equals(full.history(s))
    agents = skipped.population, full.population
    for module in ("policy", "critic", "critic_target"):
        for x, y in zip(*(getattr(a, module).parameters() for a in agents)):
            assert torch.equal(x, y), module
    assert np.array_equal(agents[0].log_alpha, agents[1].log_alpha)


def test_population_training_is_deterministic():
    config = small(n_episodes=4)
    first = train_population(config, 2, [0, 1], env_kwargs=ENV)
    second = train_population(config, 2, [0, 1], env_kwargs=ENV)
    for a, b in zip(first, second):
        assert a.history.equals(b.history)
        for x, y in zip(a.agent.actor.state_dict().values(), b.agent.actor.state_dict().values()):
            assert torch.equal(x, y)


def test_each_seed_gets_a_checkpoint_that_loads_alone(tmp_path):
    config = small(n_episodes=4)
    paths = [tmp_path / f"seed{s}" / "policy.pt" for s in (0, 1)]
    results = train_population(config, 2, [0, 1], env_kwargs=ENV, checkpoints=paths)
    obs = np.array([[1.0, 0.5, 2.0, 0.0, 0.0, 0.0], [-0.5, 1.0, 2.0, 0.0, 0.0, 0.0]], dtype=np.float32)
    for result, path in zip(results, paths):
        policy = policy_from_checkpoint(path, expected_n_joints=2)
        np.testing.assert_array_equal(policy(obs), result.policy()(obs))
        with torch.no_grad():  # the checkpoint's actor is seed s's member of the stacked policy
            stacked = torch.tanh(result.agent.actor.policy.mean_and_log_std(torch.from_numpy(obs))[0])
        np.testing.assert_allclose(policy(obs), stacked.numpy(), rtol=1e-6)
    different = [r.agent.actor.policy.net.layers[0].weight for r in results]
    assert not torch.equal(*different)


@pytest.mark.parametrize("gamma", [0.98, 0.0])
@pytest.mark.parametrize("actor", ["latent", "super"])
def test_frozen_model_actor_population_matches_its_single_runs(tmp_path, actor, gamma):
    """A LatentActor / SuperActor population shares one frozen model; each seed runs as its single run
    (with gamma 0 the population's update skips s', the frozen model's pass over it included)."""
    from ikrl.latent import CVAE, Regressor
    from ikrl.sac import LatentActor, SuperActor

    torch.manual_seed(0)
    if actor == "latent":
        model = CVAE(n_joints=2, latent_dim=2, encoder_hidden=[16], decoder_hidden=[16, 16], features="relative")
    else:
        model = Regressor(n_joints=2, hidden=[16, 16], features="relative")

    def make_actor(obs_dim, n_joints, config):
        if actor == "latent":
            return LatentActor.from_model(model, obs_dim, config)
        return SuperActor.from_model(model, obs_dim, config, position_scale=2.0)

    config = small(n_episodes=4, gamma=gamma)
    results = train_population(config, 2, [0, 1], env_kwargs=ENV, make_actor=make_actor)
    for result in results:
        reference = single_run(config, result.seed, make_actor=make_actor).history
        assert result.history[COLUMNS].equals(reference[COLUMNS])
        np.testing.assert_allclose(
            result.history[VALUES].to_numpy(), reference[VALUES].to_numpy(), rtol=2e-3, atol=2e-4
        )
        assert result.agent.actor.actor_type == actor
        for frozen, original in zip(result.agent.actor.model.state_dict().values(), model.state_dict().values()):
            assert torch.equal(frozen, original)


@pytest.mark.slow
@pytest.mark.learning
@pytest.mark.timeout(300)
def test_population_learns_to_reach_on_two_joints(learning_seeds, record_property):
    """N = 2, three seeds in one population with goal relabelling and a myopic critic (HER, gamma 0:
    the fastest learner of docs/findings.md's default-budget table; the single-seed learning test keeps one update per
    env step), 8,000 env steps with an update of 128 transitions every 2 env steps: the seeds'
    deterministic policies solve >= 80 % of the 9 x 9 grid on average, each >= 60 %. Measured on an AMD
    EPYC, seeds 0-5 as one population (a seed's numbers do not depend on the others): 0.95 / 0.94 / 0.95
    and 0.99 / 0.79 / 0.90 plain and under MKL_CBWR=AVX2 (the same numbers), 0.82 / 0.95 / 0.96 and
    0.91 / 0.98 / 0.90 under MKL_CBWR=COMPATIBLE, 0.94 / 0.95 / 0.91 and 0.96 / 0.90 / 0.95 under
    ATEN_CPU_CAPABILITY=default (means of three 0.89-0.95); with one update of 64 every env step (the
    settings before, twice the updates) 0.75-0.99 a seed."""
    config = SACConfig(
        schedule="step", update_every=2, gradient_steps=1, batch_size=128, tau=0.005, start_buffer_size=1000,
        n_episodes=10**6, max_env_steps=8_000, gamma=0.0, relabel={"strategy": "future", "k": 4},
    )  # fmt: skip
    results = train_population(config, 2, learning_seeds(0, 1, 2), env_kwargs={"n_time_steps": 100})
    solved = [evaluate_policy(r.policy(), 2, grid_size=9).solved_ratio for r in results]
    record_property("measured", solved)
    record_property("bound", "mean >= 0.8, min >= 0.6")
    assert np.mean(solved) >= 0.8 and min(solved) >= 0.6, solved


def test_a_resume_state_without_a_later_sac_field_resumes_at_its_default(tmp_path):
    """A state written before a SACConfig field existed (its identity lacks the key) resumes when the field is at
    its default, and gives what an uninterrupted run gives; at another value it is another run."""
    from ikrl.resume import load_state_any, save_state

    config = small(n_episodes=4)
    reference = train_population(config, 2, [0, 1], env_kwargs=ENV)
    state = tmp_path / "resume.pt"

    class Kill(Exception):
        pass

    class KillAtThirdEpisode:
        calls = 0

        def log_metrics(self, metrics, step=None):
            KillAtThirdEpisode.calls += 1
            if KillAtThirdEpisode.calls == 3:
                raise Kill

    with pytest.raises(Kill):
        train_population(config, 2, [0, 1], env_kwargs=ENV, resume=state, checkpoint_interval=1,
                         loggers=[KillAtThirdEpisode(), None])  # fmt: skip
    data = load_state_any(state)
    for key in ("model_hidden", "lr_model", "model_input"):  # fields added after earlier runs' states were written
        del data["identity"]["config"][key]
    save_state(state, data)
    resumed = train_population(config, 2, [0, 1], env_kwargs=ENV, resume=state)
    for a, b in zip(reference, resumed):
        assert a.history.equals(b.history)
    with pytest.raises(ValueError, match=r"belongs to another run \(differs in \['config'\]"):
        train_population(config.replace(lr_model=0.01), 2, [0, 1], env_kwargs=ENV, resume=state)


@pytest.mark.parametrize("schedule", ["episode", "step"])
def test_a_killed_population_resumes_bit_identically(tmp_path, schedule):
    """Stop after some episodes (a kill), resume from the last state: same weights and histories
    as an uninterrupted run, for every seed; the state is refused by another population."""
    from ikrl.sac.population import PopulationTrainer

    config = small(n_episodes=7, schedule=schedule, update_every=3)
    seeds = [0, 4, 5]
    reference = train_population(config, 2, seeds, env_kwargs=ENV)

    state = tmp_path / "resume.pt"
    calls = {"n": 0}

    class Kill(Exception):
        pass

    class KillAfter:
        def log_metrics(self, metrics, step=None):
            calls["n"] += 1
            if calls["n"] == 5:  # seed 0 at episode 5: the last state is from episode 4
                raise Kill

    with pytest.raises(Kill):
        train_population(config, 2, seeds, env_kwargs=ENV, resume=state, checkpoint_interval=2,
                         loggers=[KillAfter(), None, None])  # fmt: skip
    assert state.exists()
    infos = []
    resumed = train_population(config, 2, seeds, env_kwargs=ENV, resume=state, checkpoint_interval=2,
                               on_resume=infos.append)  # fmt: skip
    assert infos and infos[0].completed >= 2 and infos[0].unit == "episode"
    for a, b in zip(reference, resumed):
        assert a.history.equals(b.history), a.seed
        for name, value in a.agent.state_dict().items():
            if isinstance(value, dict):
                continue
            assert value == b.agent.state_dict()[name] or torch.equal(value, b.agent.state_dict()[name])
        for x, y in zip(a.agent.actor.state_dict().values(), b.agent.actor.state_dict().values()):
            assert torch.equal(x, y)
        for x, y in zip(a.agent.critic_target.state_dict().values(), b.agent.critic_target.state_dict().values()):
            assert torch.equal(x, y)
        assert torch.equal(a.agent.critic_optimizer.exp_avg_sq, b.agent.critic_optimizer.exp_avg_sq)
    other = PopulationTrainer(config, 2, [0, 4], env_kwargs=ENV)
    with pytest.raises(ValueError, match="belongs to another run"):
        sac_resume.load(other, state)


@pytest.mark.parametrize("schedule", ["episode", "step"])
def test_a_population_restored_from_its_state_dict_goes_on_as_if_never_stopped(schedule):
    """``load_state_dict(state_dict())`` mid-run (the step schedule: episodes in progress), into a fresh
    population and into one that went on meanwhile: both end as the uninterrupted population does."""
    import copy
    import io

    config = small(n_episodes=5, schedule=schedule, update_every=3)
    seeds = [0, 4]

    def run(trainer: PopulationTrainer) -> PopulationTrainer:
        while not trainer.done:
            trainer.advance()
        trainer.sync_agents()
        return trainer

    reference = run(PopulationTrainer(config, 2, seeds, env_kwargs=ENV))
    first = PopulationTrainer(config, 2, seeds, env_kwargs=ENV)
    for _ in range(3 if schedule == "episode" else 70):
        first.advance()
    buffer = io.BytesIO()
    torch.save(first.state_dict(), buffer)
    buffer.seek(0)
    state = torch.load(buffer, weights_only=True)  # plain data only
    assert state.keys() >= {"agents", "buffer", "rngs", "counters", "rows", "in_progress"}
    snapshot = copy.deepcopy(state)
    first.advance()  # the trainer goes on: what it saved stays as saved
    for trainer in (PopulationTrainer(config, 2, seeds, env_kwargs=ENV), first):
        trainer.load_state_dict(copy.deepcopy(snapshot))
        run(trainer)
        for s in range(len(seeds)):
            assert trainer.history(s).equals(reference.history(s)), (schedule, s)
            mine, theirs = trainer.agents[s].actor.state_dict(), reference.agents[s].actor.state_dict()
            assert all(torch.equal(mine[k], theirs[k]) for k in theirs)


def test_cli_trains_and_evaluates_a_population_with_a_file_per_seed(tmp_path, monkeypatch):
    import pandas as pd

    from ikrl.cli import main

    monkeypatch.chdir(tmp_path)
    hyper = '{"n_episodes": 3, "start_buffer_size": 20, "train_iterations": 2}'
    common = ["--variant", "baseline", "--n-joints", "2", "--n-time-steps", "20"]
    assert main(["train-sac", *common, "--seeds", "3", "7", "--hyperparameters", hyper,
                 "--history", "s{seed}/history.csv", "--out", "s{seed}/policy.pt"]) == 0  # fmt: skip
    for seed in (3, 7):
        history = pd.read_csv(tmp_path / f"s{seed}/history.csv")
        assert history["seed"].unique().tolist() == [seed] and len(history) == 3
        policy_from_checkpoint(tmp_path / f"s{seed}/policy.pt", expected_n_joints=2)
    assert not list(tmp_path.glob("s3/resume*"))  # discarded once the outputs were written
    assert main(["evaluate-policy", *common, "--seeds", "3", "7", "--checkpoint", "s{seed}/policy.pt",
                 "--grid-size", "3", "--out", "ev{seed}.csv"]) == 0  # fmt: skip
    for seed in (3, 7):
        evaluation = pd.read_csv(tmp_path / f"ev{seed}.csv")
        assert evaluation["seed"].unique().tolist() == [seed] and len(evaluation) == 9


@pytest.mark.parametrize(
    "flags, named",
    [
        (["--seeds", "1", "2", "--out", "policy.pt", "--history", "h{seed}.csv"], "--out 'policy.pt' needs a {seed}"),
        (["--seeds", "1", "1", "--out", "p{seed}.pt", "--history", "h{seed}.csv"], "repeated: [1]"),
        (["--seed", "1", "--seeds", "2", "--out", "p{seed}.pt", "--history", "h{seed}.csv"], "exactly one of --seed"),
    ],
)
def test_cli_refuses_a_bad_population_before_training(tmp_path, monkeypatch, capsys, flags, named):
    from ikrl.cli import main

    monkeypatch.chdir(tmp_path)
    assert main(["train-sac", "--variant", "baseline", "--n-joints", "2", *flags]) == 2
    assert named in capsys.readouterr().err
    assert list(tmp_path.iterdir()) == []


def test_device_is_checked_before_training():
    with pytest.raises(ValueError, match=r"SACConfig.device must be 'cpu', 'cuda' or 'cuda:<index>'"):
        SACConfig(device="gpu")
    with pytest.raises(ValueError, match="the single-seed trainer runs on the CPU"):
        SACTrainer(small(device="cuda"), 2, 0, env_kwargs=ENV)
    if not torch.cuda.is_available():
        with pytest.raises(ValueError, match=r"SACConfig.device is 'cuda', but torch sees 0 GPU\(s\)"):
            PopulationTrainer(small(device="cuda"), 2, [0, 1], env_kwargs=ENV)


@pytest.mark.skipif(not torch.cuda.is_available(), reason="no GPU that torch can see")
def test_a_population_on_the_gpu_matches_the_cpu():
    config = small(n_episodes=4)
    on_cpu = train_population(config, 2, [0, 3], env_kwargs=ENV)
    on_gpu = train_population(config.replace(device="cuda"), 2, [0, 3], env_kwargs=ENV)
    for a, b in zip(on_cpu, on_gpu):
        assert a.history[COLUMNS].equals(b.history[COLUMNS])
        np.testing.assert_allclose(a.history[VALUES].to_numpy(), b.history[VALUES].to_numpy(), rtol=2e-3, atol=2e-4)
        assert next(b.agent.actor.parameters()).device.type == "cpu"  # the saved agents stay on the CPU
