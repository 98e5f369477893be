"""The numpy acting path (``ikrl.sac.numpy_acting``) against the torch networks it mirrors.

Every actor type (GaussianActor, LatentActor, SuperActor), single (``numpy_acting.explore``) and stacked
(``numpy_acting.act_population`` against ``PopulationAgent.act``), every activation and both latent-model
feature sets: the numpy action and log-density equal the torch ones for the same noise; the numpy views
follow the weights; the training loops, not the networks, choose numpy or torch.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
import torch
from torch import nn
from torch.distributions import Normal, TanhTransform, TransformedDistribution

from ikrl.latent.models import CVAE, Regressor
from ikrl.sac import GaussianActor, LatentActor, SACConfig, SuperActor, numpy_acting, squashed_gaussian_log_prob
from ikrl.sac.agent import SACAgent
from ikrl.sac.numpy_acting import NumpyFrozenModel, NumpyMLP, NumpyPolicy, NumpyStackedPolicy
from ikrl.sac.policies import TwinQ
from ikrl.sac.population import PopulationTrainer
from ikrl.sac.stacked import PopulationAgent
from ikrl.sac.train import SACTrainer

# Equalities between differently batched computations, learning: .ci/run runs these twice.
pytestmark = pytest.mark.numerics

N = 3
OBS_DIM = 4 + N
ACTIVATIONS = ["relu", "tanh", "elu", "leaky_relu"]


def observations(batch: int, seed: int = 0) -> np.ndarray:
    rng = np.random.default_rng(seed)
    ee = rng.uniform(-N, N, (batch, 4))
    q = rng.uniform(0, 2 * math.pi, (batch, N))
    return np.concatenate((ee, q), axis=1).astype(np.float32)


def make_actor(kind: str, activation: str = "relu", features: str = "raw", seed: int = 0):
    """A small actor of ``kind``; the latent model (seed 0) is the same whatever ``seed`` the policy has."""
    config = SACConfig(activation=activation, actor_hidden=(32, 16))
    torch.manual_seed(0)
    if kind == "latent":
        model = CVAE(N, 4, decoder_hidden=(24, 24), activation=activation, features=features).eval()
    elif kind == "super":
        model = Regressor(N, hidden=(24, 24), activation=activation, features=features).eval()
    torch.manual_seed(seed)
    if kind == "gaussian":
        return GaussianActor.from_config(OBS_DIM, N, config)
    if kind == "latent":
        return LatentActor.from_model(model, OBS_DIM, config)
    return SuperActor.from_model(model, OBS_DIM, config, position_scale=float(N))


ACTORS = [
    pytest.param(kind, features, id=f"{kind}-{features}")
    for kind, features in (("gaussian", "raw"), ("latent", "raw"), ("latent", "relative"), ("super", "raw"),
                           ("super", "relative"))
]  # fmt: skip


def reference_log_prob(mean, log_std, u):
    """log pi(tanh u) by torch.distributions: Normal pushed through a (cached) TanhTransform."""
    dist = TransformedDistribution(Normal(mean, log_std.exp()), [TanhTransform(cache_size=1)])
    return dist.log_prob(dist.transforms[0](u)).sum(-1)


def torch_sample(actor, obs: np.ndarray, noise: np.ndarray):
    """The actor's torch ``forward`` for one observation with the given noise: (action, u, mean, log_std)."""
    x = torch.from_numpy(obs)[None]
    with torch.no_grad():
        mean, log_std = actor.policy.mean_and_log_std(x)
        u = mean + log_std.exp() * torch.from_numpy(noise)[None]
        return actor.env_action(torch.tanh(u), x)[0].numpy(), u, mean, log_std


# --------------------------------------------------------------------------- single (numpy_acting.explore)


@pytest.mark.parametrize("activation", ACTIVATIONS)
@pytest.mark.parametrize(("kind", "features"), ACTORS)
def test_explore_samples_what_forward_samples(kind, features, activation):
    """``explore`` (numpy) draws from the same distribution and maps like ``forward``, also through the
    relative features (the numpy path must build the input the model was trained on)."""
    actor = make_actor(kind, activation, features)
    for obs in observations(5, seed=5):
        action, log_prob = numpy_acting.explore(actor, obs, np.random.default_rng(0))
        noise = np.random.default_rng(0).standard_normal(actor.output_dim, dtype=np.float32)
        expected, u, mean, log_std = torch_sample(actor, obs, noise)
        np.testing.assert_allclose(action, expected, rtol=1e-4, atol=1e-5)
        assert log_prob == pytest.approx(float(reference_log_prob(mean, log_std, u)), rel=1e-4, abs=1e-4)
        expected_log_prob = squashed_gaussian_log_prob(torch.from_numpy(noise)[None], log_std, u)
        assert log_prob == pytest.approx(float(expected_log_prob), rel=1e-4, abs=1e-4)


def test_plain_actor_explores_like_its_torch_forward_to_float32_rounding():
    torch.manual_seed(1)
    actor = GaussianActor(6, 2, (16, 16))
    obs = np.random.default_rng(0).normal(size=6).astype(np.float32)
    action, log_prob = numpy_acting.explore(actor, obs, np.random.default_rng(5))
    noise = np.random.default_rng(5).standard_normal(2, dtype=np.float32)
    expected, u, mean, log_std = torch_sample(actor, obs, noise)
    np.testing.assert_allclose(action, expected, atol=1e-6)
    assert log_prob == pytest.approx(float(reference_log_prob(mean, log_std, u)), abs=1e-4)
    assert isinstance(log_prob, float) and action.dtype == np.float32


def test_numpy_path_follows_updated_and_replaced_weights():
    """The numpy views see an in-place update (an optimiser step) and are rebuilt when a parameter
    moves to new memory; a stale copy would act with old weights."""
    torch.manual_seed(1)
    actor = GaussianActor(6, 2, (16, 16))
    obs = np.random.default_rng(0).normal(size=6).astype(np.float32)

    def numpy_and_torch_actions():
        explored, _ = numpy_acting.explore(actor, obs, np.random.default_rng(5))
        noise = np.random.default_rng(5).standard_normal(2, dtype=np.float32)
        return explored, torch_sample(actor, obs, noise)[0]

    before, _ = numpy_and_torch_actions()
    last = actor.policy.net.layers[-1]
    with torch.no_grad():
        last.bias.add_(0.5)  # in place, as an optimiser step
    explored, expected = numpy_and_torch_actions()
    np.testing.assert_allclose(explored, expected, atol=1e-6)
    assert not np.allclose(explored, before)
    last.bias = nn.Parameter(last.bias.detach().clone() - 1.0)  # new memory
    explored, expected = numpy_and_torch_actions()
    np.testing.assert_allclose(explored, expected, atol=1e-6)


def test_numpy_path_follows_the_flat_buffers_of_an_agent():
    """``SACAgent`` moves the actor's parameters into one flat buffer (new memory) and steps it in place."""
    actor = make_actor("latent")
    obs = observations(1, seed=2)[0]
    numpy_acting.explore(actor, obs, np.random.default_rng(0))  # views of the parameters before the agent moves them
    SACAgent(actor, TwinQ(OBS_DIM, N, (16, 16)), SACConfig())  # moves them into its flat buffer
    with torch.no_grad():
        actor.policy.net.layers[0].weight.add_(0.01)  # in place, in the flat buffer
    action, _ = numpy_acting.explore(actor, obs, np.random.default_rng(0))
    noise = np.random.default_rng(0).standard_normal(actor.output_dim, dtype=np.float32)
    np.testing.assert_allclose(action, torch_sample(actor, obs, noise)[0], rtol=1e-4, atol=1e-5)


class UnmirroredActor(GaussianActor):
    """An actor type numpy_acting knows nothing of: the loop must act through its torch forward."""

    actor_type = "unmirrored"


def test_the_training_loops_choose_numpy_acting_where_it_mirrors_the_actor():
    config = SACConfig(n_episodes=1, start_buffer_size=10_000, random_steps=0, actor_hidden=(16,))
    assert SACTrainer(config, N, 0, env_kwargs={"n_time_steps": 5}).acts_in_numpy
    assert PopulationTrainer(config, N, [0, 1], env_kwargs={"n_time_steps": 5}).acts_in_numpy  # on the CPU
    unmirrored = SACTrainer(config, N, 0, env_kwargs={"n_time_steps": 5}, make_actor=UnmirroredActor.from_config)
    assert not numpy_acting.mirrors(unmirrored.agent.actor) and not unmirrored.acts_in_numpy
    obs = observations(1)[0]
    state = unmirrored.generator.get_state()
    action, log_prob = unmirrored.explore(obs)  # torch: the noise from the actor's generator
    unmirrored.generator.set_state(state)
    with torch.no_grad():
        expected, expected_log_prob = unmirrored.agent.actor(torch.from_numpy(obs)[None])
    np.testing.assert_array_equal(action, expected[0].numpy())
    assert log_prob == float(expected_log_prob)
    assert unmirrored.run_episode()["episode_length"] == 5


@pytest.mark.parametrize("kind", ["latent", "super"])
def test_frozen_model_maps_one_sample_or_a_batch_like_env_action(kind):
    actor = make_actor(kind, features="relative")
    obs = observations(8, seed=3)
    y = np.random.default_rng(1).uniform(-1, 1, (8, actor.output_dim)).astype(np.float32)
    expected = actor.env_action(torch.from_numpy(y), torch.from_numpy(obs)).detach().numpy()
    head = NumpyFrozenModel.of(actor)
    np.testing.assert_allclose(head.env_action(y, obs), expected, rtol=1e-4, atol=1e-5)
    np.testing.assert_allclose(head.env_action(y[3], obs[3]), expected[3], rtol=1e-4, atol=1e-5)


def test_numpy_forms_are_cached_per_network_and_refuse_what_they_cannot_mirror():
    actor = make_actor("super")
    assert NumpyPolicy.of(actor.policy) is NumpyPolicy.of(actor.policy)
    assert NumpyFrozenModel.of(actor) is NumpyFrozenModel.of(actor)
    assert NumpyFrozenModel.of(make_actor("gaussian")) is None  # the plain actor maps nothing
    with pytest.raises(TypeError, match="no numpy form"):
        NumpyMLP.from_sequential(nn.Sequential(nn.Linear(2, 3), nn.Sigmoid(), nn.Linear(3, 1)))
    with pytest.raises(TypeError, match="no numpy form"):
        NumpyMLP.from_sequential(nn.Sequential(nn.Linear(2, 3), nn.LeakyReLU(0.2), nn.Linear(3, 1)))


# --------------------------------------------------------------------------- stacked (act_population)


def population(kind: str, activation: str = "relu", features: str = "raw", n: int = 3) -> PopulationAgent:
    """S seeds' agents of ``kind``: their own policies, one shared frozen model."""
    config = SACConfig(activation=activation)
    agents = [
        SACAgent(make_actor(kind, activation, features, seed=10 + s), TwinQ(OBS_DIM, N, (16, 16)), config)
        for s in range(n)
    ]
    return PopulationAgent(agents, config, [torch.Generator().manual_seed(s) for s in range(n)])


@pytest.mark.parametrize("mean", [False, True])
@pytest.mark.parametrize("activation", ACTIVATIONS)
@pytest.mark.parametrize(("kind", "features"), ACTORS)
def test_population_acts_in_numpy_as_in_torch(kind, features, activation, mean):
    """What a GPU population acts with (torch, on the device) is the CPU's numpy path: checked on the CPU."""
    agent = population(kind, activation, features)
    rng = np.random.default_rng(0)
    obs = observations(3, seed=4)
    noise = rng.standard_normal((3, agent.output_dim)).astype(np.float32)
    for acting in (np.array([0, 1, 2]), np.array([0, 2]), np.array([1])):
        fast, fast_log_prob = numpy_acting.act_population(agent, obs, noise, acting, mean=mean)
        torch_path, torch_log_prob = agent.act(obs, noise, acting, mean=mean)
        assert fast.shape == (len(acting), N) and fast_log_prob.shape == (3,)
        np.testing.assert_allclose(torch_path, fast, rtol=1e-4, atol=1e-5)
        np.testing.assert_allclose(torch_log_prob, fast_log_prob, rtol=1e-4, atol=1e-4)


@pytest.mark.parametrize("mean", [False, True])
def test_the_torch_acting_path_equals_the_numpy_path(mean):
    """The workflow's trainer: a plain population, the torch path to the tight tolerance."""
    agent = PopulationTrainer(
        SACConfig(n_episodes=6, start_buffer_size=50, train_iterations=5), 3, [0, 1, 2], env_kwargs={"n_time_steps": 30}
    ).population
    rng = np.random.default_rng(0)
    obs = rng.uniform(-1, 1, (3, 4 + 3)).astype(np.float32)
    noise = rng.standard_normal((3, 3)).astype(np.float32)
    acting = np.array([0, 2])
    fast, fast_log_prob = numpy_acting.act_population(agent, obs, noise, acting, mean=mean)
    torch_path, torch_log_prob = agent.act(obs, noise, acting, mean=mean)
    np.testing.assert_allclose(torch_path, fast, rtol=1e-5, atol=1e-6)
    np.testing.assert_allclose(torch_log_prob, fast_log_prob, rtol=1e-4, atol=1e-4)


def test_each_seed_of_a_population_samples_what_its_single_policy_samples():
    agent = population("gaussian")
    obs = observations(3, seed=6)
    noise = np.random.default_rng(2).standard_normal((3, N)).astype(np.float32)
    stacked, stacked_log_prob = NumpyStackedPolicy.of(agent.policy).sample(obs, noise)
    for s in range(3):
        single = make_actor("gaussian", seed=10 + s)
        expected, u, mean, log_std = torch_sample(single, obs[s], noise[s])
        np.testing.assert_allclose(stacked[s], expected, rtol=1e-5, atol=1e-6)
        assert stacked_log_prob[s] == pytest.approx(float(reference_log_prob(mean, log_std, u)), abs=1e-4)


def test_stacked_numpy_path_follows_the_population_update():
    """The population's Adam steps its stacked weights in place; the numpy views must see each step."""
    agent = population("gaussian")
    obs = observations(3, seed=7)
    noise = np.random.default_rng(3).standard_normal((3, N)).astype(np.float32)
    acting = np.arange(3)
    before, _ = numpy_acting.act_population(agent, obs, noise, acting)
    with torch.no_grad():
        agent.policy.net.biases[-1].add_(0.5)
    after, _ = numpy_acting.act_population(agent, obs, noise, acting)
    torch_path, _ = agent.act(obs, noise, acting)
    np.testing.assert_allclose(after, torch_path, rtol=1e-5, atol=1e-6)
    assert not np.allclose(after, before)
