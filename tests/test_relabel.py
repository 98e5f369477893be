"""Goal relabelling (ikrl.sac.relabel) and the thesis-code ablation options of SACConfig."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from ikrl.env import compute_reward, validate_env_args
from ikrl.sac import SACConfig, SACTrainer
from ikrl.sac.population import PopulationTrainer, train_population
from ikrl.sac.relabel import EpisodeIndex
from ikrl.variants import POLICY_VARIANTS, sac_config

ENV = {"n_time_steps": 30}


def filled(config: SACConfig, seed: int = 0, n_joints: int = 2, env=ENV) -> SACTrainer:
    trainer = SACTrainer(config, n_joints, seed, env_kwargs=env)
    while not trainer.done:
        trainer.run_episode()
    return trainer


def test_episode_index_future_stays_in_its_episode_at_or_after_the_transition():
    """Ring of 7 slots, episodes of 3, 4 and 5 transitions and one still running (2 so far):
    every stored transition's future is a later-or-same transition of its own episode."""
    index = EpisodeIndex(1, 7)
    episode_of, position = {}, 0
    for episode, length in enumerate([3, 4, 5, 2]):
        for _ in range(length):
            episode_of[int(index.count[0])] = episode
            index.add(np.array([0]), np.array([position]))
            position = (position + 1) % 7
        if episode < 3:
            index.end_episode(np.array([0]))
    stored = np.arange(7)
    rng = np.random.default_rng(0)
    for _ in range(200):
        u = rng.random((1, 7))
        future = index.future(stored[None], u)[0]
        i, j = index.global_index[0, stored], index.global_index[0, future]
        assert (j >= i).all()
        assert all(episode_of[int(a)] == episode_of[int(b)] for a, b in zip(i, j))
    # the oldest stored transition of the 5-transition episode reaches its last one with u -> 1
    i = index.global_index[0]
    first_of_third = int(np.flatnonzero(i == 7)[0])
    assert index.global_index[0, index.future(np.array([[first_of_third]]), np.array([[0.999]]))[0, 0]] == 11
    # the running episode's future ends at the newest transition
    newest = int(np.flatnonzero(i == 13)[0])
    assert index.future(np.array([[newest]]), np.array([[0.999]]))[0, 0] == newest


def test_a_relabelled_minibatch_has_a_reached_goal_and_its_reward_and_success():
    config = SACConfig(n_episodes=4, start_buffer_size=10_000, relabel={"strategy": "future", "k": 4})
    trainer = filled(config)
    buffer, env_config = trainer.buffer, validate_env_args(2, **ENV)
    stored = buffer.data[0].copy()
    rng = buffer.rngs[0]
    state = rng.bit_generator.state
    indices = rng.integers(0, buffer.size[0], size=4000)
    rng.bit_generator.state = state
    batch = buffer.sample(4000, np.ones(1, dtype=bool)).seed(0)
    assert np.array_equal(buffer.data[0], stored)  # the stored rows keep their true targets
    obs, reward, terminated, next_obs = (x.numpy() for x in (batch.obs, batch.reward, batch.terminated, batch.next_obs))
    original = stored[indices]
    relabelled = ~np.all(obs[:, :2] == original[:, :2], axis=1)
    assert 0.75 < relabelled.mean() < 0.85  # k / (k + 1) = 0.8, less the rare goal equal to the target
    np.testing.assert_array_equal(obs[:, :2], next_obs[:, :2])
    np.testing.assert_array_equal(obs[:, 2:], original[:, : obs.shape[1]][:, 2:])  # only the target changes
    # each new target is an end effector the arm reached in that episode, at or after the transition
    reached = {tuple(row) for row in stored[: buffer.size[0], 12:14]}  # s' end effector
    assert all(tuple(goal) in reached for goal in obs[relabelled, :2])
    distance = np.hypot(*(next_obs[:, 2:4] - next_obs[:, :2]).T)
    expected_reward, success = compute_reward(distance, env_config)
    np.testing.assert_allclose(reward[relabelled], expected_reward[relabelled], rtol=1e-6, atol=1e-7)
    np.testing.assert_array_equal(terminated[relabelled], success[relabelled].astype(np.float32))
    assert terminated[relabelled].mean() > 0.05  # goals reached at the transition itself: successes
    keep = ~relabelled
    np.testing.assert_array_equal(reward[keep], original[keep, obs.shape[1] + 2])


def test_thesis_done_mask_bootstraps_only_where_an_episode_ends():
    """bootstrap_mask="thesis_done": the stored flag that cuts the bootstrap is 1 - done, so only each
    episode's last transition bootstraps (docs/thesis.md §8.1)."""
    trainer = filled(SACConfig(n_episodes=3, start_buffer_size=10_000, bootstrap_mask="thesis_done"))
    cut = trainer.buffer.data[
        0, : trainer.buffer.size[0], 9
    ]  # [obs 0:6 | action 6:8 | reward 8 | terminated 9 | next_obs]
    lengths = [int(row["episode_length"]) for row in trainer.rows]
    ends = np.cumsum(lengths) - 1
    expected = np.ones(sum(lengths), dtype=np.float32)
    expected[ends] = 0.0
    np.testing.assert_array_equal(cut, expected)
    default = filled(SACConfig(n_episodes=3, start_buffer_size=10_000))
    assert default.buffer.data[0, : default.buffer.size[0], 9].sum() == sum(row["success"] for row in default.rows)


@pytest.mark.parametrize("actor_path", ["single", "population"])
def test_mean_exploration_acts_with_the_policy_mean(actor_path):
    config = SACConfig(n_episodes=2, start_buffer_size=10_000, exploration="mean")
    if actor_path == "single":
        trainer = filled(config)
        actor, data = trainer.agent.actor, trainer.buffer.data[0, : trainer.buffer.size[0]]
    else:
        population = PopulationTrainer(config, 2, [0], env_kwargs=ENV)
        while not population.done:
            population.advance()
        population.sync_agents()
        actor, data = population.agents[0].actor, population.buffer.data[0, : population.buffer.size[0]]
    with torch.inference_mode():
        mean_action = actor.deterministic(torch.from_numpy(data[:, :6].copy())).numpy()
    np.testing.assert_allclose(data[:, 6:8], mean_action, rtol=1e-5, atol=1e-6)
    sampled = filled(SACConfig(n_episodes=2, start_buffer_size=10_000))
    with torch.inference_mode():
        mean_of_sampled = sampled.agent.actor.deterministic(
            torch.from_numpy(sampled.buffer.data[0, :60, :6].copy())
        ).numpy()
    assert not np.allclose(sampled.buffer.data[0, :60, 6:8], mean_of_sampled, atol=1e-3)


OPTIONS = [
    {"relabel": {"strategy": "future", "k": 4}},
    {"bootstrap_mask": "thesis_done"},
    {"exploration": "mean"},
    {"critic_features": "kinematic"},
]


@pytest.mark.numerics
@pytest.mark.parametrize("options", OPTIONS, ids=lambda o: next(iter(o)))
@pytest.mark.parametrize("schedule", ["episode", "step"])
def test_options_in_a_population_match_the_single_seed_run(options, schedule):
    """Each option draws the same per seed in a population as alone: same replay rows (counts and
    targets exactly), histories to float tolerance over a few episodes."""
    config = SACConfig(n_episodes=4, start_buffer_size=50, train_iterations=5, schedule=schedule, update_every=2,
                       **options)  # fmt: skip
    population = PopulationTrainer(config, 2, [0, 3], env_kwargs=ENV)
    while not population.done:
        population.advance()
    for s, seed in enumerate(population.seeds):
        alone = filled(config, seed)
        result, reference = population.history(s), alone.history
        assert population.buffer.size[s] == alone.buffer.size[0]
        np.testing.assert_array_equal(
            population.buffer.data[s, : alone.buffer.size[0], :2], alone.buffer.data[0, : alone.buffer.size[0], :2]
        )
        counts = ["episode", "env_steps", "updates", "episode_length", "n_updates"]
        assert result[counts].equals(reference[counts])
        values = ["return", "final_distance", "critic_loss", "q_value", "td_target"]
        np.testing.assert_allclose(result[values].to_numpy(), reference[values].to_numpy(), rtol=2e-3, atol=2e-4)


@pytest.mark.numerics
@pytest.mark.parametrize("schedule", ["episode", "step"])
def test_a_relabelling_population_is_independent_of_its_members_and_resumes_bit_identically(tmp_path, schedule):
    """With the step schedule its critics are kinematic too (SACConfig.critic_features)."""
    config = SACConfig(n_episodes=6, start_buffer_size=50, train_iterations=5, schedule=schedule, update_every=3,
                       relabel={"k": 4}, critic_features="kinematic" if schedule == "step" else "none")  # fmt: skip
    reference = train_population(config, 2, [0, 4], env_kwargs=ENV)
    alone = train_population(config, 2, [4], env_kwargs=ENV)[0]
    assert alone.history.equals(reference[1].history)

    class Kill(Exception):
        pass

    class KillAt:
        calls = 0

        def log_metrics(self, metrics, step=None):
            KillAt.calls += 1
            if KillAt.calls == 5:
                raise Kill

    state = tmp_path / "resume.pt"
    with pytest.raises(Kill):
        train_population(
            config, 2, [0, 4], env_kwargs=ENV, resume=state, checkpoint_interval=2, loggers=[KillAt(), None]
        )
    resumed = train_population(config, 2, [0, 4], env_kwargs=ENV, resume=state, checkpoint_interval=2)
    for a, b in zip(reference, resumed):
        assert a.history.equals(b.history)
        for x, y in zip(a.agent.actor.state_dict().values(), b.agent.actor.state_dict().values()):
            assert torch.equal(x, y)


@pytest.mark.numerics
@pytest.mark.parametrize("critic_features", ["none", "kinematic"])
def test_a_relabelling_single_run_resumes_bit_identically(tmp_path, critic_features):
    from ikrl.sac import resume as sac_resume

    config = SACConfig(n_episodes=6, start_buffer_size=50, train_iterations=5, relabel={"k": 2},
                       critic_features=critic_features)  # fmt: skip
    reference = filled(config)
    first = SACTrainer(config, 2, 0, env_kwargs=ENV)
    for _ in range(3):
        first.run_episode()
    sac_resume.save(first, tmp_path / "resume.pt")
    second = SACTrainer(config, 2, 0, env_kwargs=ENV)
    sac_resume.load(second, tmp_path / "resume.pt")
    while not second.done:
        second.run_episode()
    assert second.history.equals(reference.history)
    for x, y in zip(reference.agent.actor.state_dict().values(), second.agent.actor.state_dict().values()):
        assert torch.equal(x, y)


def test_relabel_settings_are_checked():
    with pytest.raises(ValueError, match=r"relabel\.k must be an int >= 1"):
        SACConfig(relabel={"k": 0})
    with pytest.raises(ValueError, match=r"unknown SACConfig\.relabel keys \['goal'\]"):
        SACConfig(relabel={"goal": "final"})
    with pytest.raises(ValueError, match=r"relabel\.strategy must be one of"):
        SACConfig(relabel={"strategy": "episode"})
    with pytest.raises(ValueError, match="relabel needs bootstrap_mask 'terminated'"):
        SACConfig(relabel={"k": 4}, bootstrap_mask="thesis_done")
    with pytest.raises(ValueError, match="exploration must be one of"):
        SACConfig(exploration="greedy")
    config = SACConfig(relabel={"k": 3})
    assert SACConfig.from_dict(config.to_dict()) == config and config.to_dict()["relabel"] == {
        "strategy": "future",
        "k": 3,
    }


def test_variant_overrides_apply_over_the_config():
    thesis = {"gamma": 0.98, "target_entropy": -40.0, "schedule": "episode"}
    assert sac_config("baseline", thesis) == SACConfig.from_dict(thesis)
    assert sac_config("baseline_gamma0", thesis).gamma == 0.0
    assert sac_config("baseline_entropy_auto", thesis).target_entropy == "auto"
    assert sac_config("baseline_her", thesis).relabel.k == 4
    assert (
        sac_config("baseline_her_gamma0", thesis).relabel.k == 4
        and sac_config("baseline_her_gamma0", thesis).gamma == 0.0
    )
    assert sac_config("baseline_her_gamma05", thesis).relabel.k == 4
    assert sac_config("baseline_her_gamma05", thesis).gamma == 0.5
    entropy_auto = sac_config("baseline_her_gamma0_entropy_auto", thesis)
    assert entropy_auto.relabel.k == 4 and entropy_auto.gamma == 0.0 and entropy_auto.target_entropy == "auto"
    assert sac_config("baseline_thesis_done", thesis).bootstrap_mask == "thesis_done"
    assert sac_config("baseline_mean_acting", thesis).exploration == "mean"
    assert POLICY_VARIANTS["latent_4_her"].latent_dim == 4 and POLICY_VARIANTS["latent_4_her"].actor == "latent"
    with pytest.raises(ValueError, match=r"SAC variant 'baseline_her': SACConfig.relabel needs bootstrap_mask"):
        sac_config("baseline_her", {"bootstrap_mask": "thesis_done"})


@pytest.mark.parametrize("row", ["latent_2", "latent_4", "latent_8", "latent_imitation_4", "super_distance",
                                 "super_imitation"])  # fmt: skip
def test_each_latent_row_with_the_sound_agent_keeps_its_model_and_takes_the_baselines_settings(row):
    """<row>_her_gamma0 / _kinematic / _learned: the row's actor and frozen model, the SAC settings of
    baseline_her_gamma0 / _kinematic / _learned over the thesis's Table 9.3."""
    from pathlib import Path

    import yaml

    thesis = yaml.safe_load((Path(__file__).parents[1] / "config/thesis.yaml").read_text())["sac"]["hyperparameters"]
    base = POLICY_VARIANTS[row]
    for suffix, critic_features in (("her_gamma0", "none"), ("her_gamma0_kinematic", "kinematic"),
                                    ("her_gamma0_learned", "learned")):  # fmt: skip
        variant = POLICY_VARIANTS[f"{row}_{suffix}"]
        assert (variant.actor, variant.latent_kind, variant.loss, variant.latent_dim) == (
            base.actor, base.latent_kind, base.loss, base.latent_dim)  # fmt: skip
        config = sac_config(variant, thesis)
        assert config == sac_config(f"baseline_{suffix}", thesis)
        assert config.relabel.k == 4 and config.gamma == 0.0 and config.critic_features == critic_features
        assert config.batch_size == thesis["batch_size"] and config.target_entropy == thesis["target_entropy"]


def test_the_config_schema_admits_exactly_the_registered_variants():
    from pathlib import Path

    import yaml

    schema = yaml.safe_load((Path(__file__).parents[1] / "workflow/schemas/config.schema.yaml").read_text())
    enum = schema["properties"]["sac"]["properties"]["variants"]["items"]["enum"]
    assert sorted(enum) == sorted(POLICY_VARIANTS)
    from ikrl.solvers import SOLVERS

    solvers = schema["properties"]["solvers"]["properties"]["variants"]["items"]["enum"]
    assert sorted(solvers) == sorted(SOLVERS)
    thesis = yaml.safe_load((Path(__file__).parents[1] / "config/thesis.yaml").read_text())["sac"]["hyperparameters"]
    for name in POLICY_VARIANTS:  # every variant makes a valid config over the thesis's Table 9.3
        sac_config(name, thesis)


@pytest.mark.slow
@pytest.mark.learning
@pytest.mark.timeout(400)  # ~60 s alone on an AMD EPYC, ~150 s under MKL_CBWR=COMPATIBLE (its slower kernels)
def test_relabelling_learns_faster_than_plain_sac_at_five_joints(learning_seeds, record_property):
    """N = 5, Table 9.3's gamma, 6,000 env steps of the per-step schedule, seeds 0-2 as one population
    each: goal relabelling (k = 4) solves more of the 9 x 9 grid than plain SAC on average, by 0.05.
    Measured on an AMD EPYC, seeds 0-5 as one population (a seed's numbers do not depend on the others),
    the gap of the means of seeds 0-2 and of seeds 3-5 under the distinct dispatch settings of
    tests/dispatch_settings.txt: 0.16 / 0.19 plain (plain 0.20 / 0.30 / 0.35, relabelled 0.44 / 0.52 /
    0.35), 0.19 / 0.19 under MKL_CBWR=AVX2, 0.17 / 0.25 under MKL_CBWR=COMPATIBLE, 0.19 / 0.29 under
    ATEN_CPU_CAPABILITY=default. (At 10,000 env steps, the budget before: 0.12-0.26, at twice the cost.)"""
    from ikrl.evaluate import evaluate_policy

    def solved(relabel) -> list[float]:
        config = SACConfig(
            schedule="step", update_every=1, gradient_steps=1, batch_size=64, tau=0.005, start_buffer_size=1000,
            n_episodes=10**6, max_env_steps=6_000, relabel=relabel,
        )  # fmt: skip
        results = train_population(config, 5, learning_seeds(0, 1, 2), env_kwargs={"n_time_steps": 100})
        return [evaluate_policy(r.policy(), 5, grid_size=9).solved_ratio for r in results]

    plain, relabelled = solved(None), solved({"strategy": "future", "k": 4})
    record_property("measured", [plain, relabelled])
    record_property("bound", "mean(relabelled) >= mean(plain) + 0.05")
    assert np.mean(relabelled) >= np.mean(plain) + 0.05, (plain, relabelled)
