"""LatentActor and SuperActor: the frozen latent model, the action map, the log-probability."""

from __future__ import annotations

import math

import numpy as np
import pytest
import torch

from ikrl.latent.checkpoint import save_checkpoint as save_latent_checkpoint
from ikrl.latent.models import CVAE, Regressor
from ikrl.sac import (
    LatentActor,
    SACConfig,
    SuperActor,
    frozen_model_actor_factory,
    load_checkpoint,
    squashed_gaussian_log_prob,
    train_sac,
)
from ikrl.sac.agent import SACAgent
from ikrl.sac.policies import TwinQ

N = 3
OBS_DIM = 4 + N


def observations(batch: int = 16, seed: int = 0) -> torch.Tensor:
    rng = np.random.default_rng(seed)
    obs = np.concatenate((rng.uniform(-N, N, (batch, 4)), rng.uniform(0, 2 * math.pi, (batch, N))), axis=1).astype(
        np.float32
    )
    return torch.from_numpy(obs)


def make_vae(latent_dim: int = 4, seed: int = 0, features: str = "raw") -> CVAE:
    torch.manual_seed(seed)
    return CVAE(N, latent_dim, features=features).eval()


def make_regressor(seed: int = 0, features: str = "raw") -> Regressor:
    torch.manual_seed(seed)
    return Regressor(N, features=features).eval()


def latent_actor(latent_dim: int = 4, features: str = "raw", **config) -> LatentActor:
    return LatentActor.from_model(make_vae(latent_dim, features=features), OBS_DIM, SACConfig(**config))


def super_actor(features: str = "raw", **config) -> SuperActor:
    model = make_regressor(features=features)
    return SuperActor.from_model(model, OBS_DIM, SACConfig(**config), position_scale=float(N))


# --------------------------------------------------------------------------- the action map


@pytest.mark.parametrize("scale", [1.0, 2.5])
def test_latent_actor_action_is_tanh_of_the_decoder_output_for_the_policys_latent(scale):
    vae = make_vae()
    actor = LatentActor.from_model(vae, OBS_DIM, SACConfig(latent_scale=scale))
    obs = observations()
    ee, q = obs[:, 2:4], obs[:, 4:]

    # deterministic: the policy's mean latent, through the decoder (no post-processor), then tanh
    y = actor.policy.mode(obs)
    expected = torch.tanh(vae.decode(scale * y, ee, q, postprocess=False))
    torch.testing.assert_close(actor.deterministic(obs), expected)

    # sampled: the same noise drawn again gives the latent the actor used
    actor.set_generator(torch.Generator().manual_seed(7))
    action, log_prob = actor(obs)
    actor.policy.generator = torch.Generator().manual_seed(7)
    y_sampled, y_log_prob = actor.policy(obs)
    torch.testing.assert_close(action, torch.tanh(vae.decode(scale * y_sampled, ee, q, postprocess=False)))
    # the log-probability is that of the sampled latent, nothing else
    torch.testing.assert_close(log_prob, y_log_prob)
    assert action.shape == (16, N) and log_prob.shape == (16,)


def test_super_actor_action_is_tanh_of_the_regressor_for_the_desired_position():
    regressor = make_regressor()
    actor = SuperActor.from_model(regressor, OBS_DIM, SACConfig(), position_scale=float(N))
    obs = observations()
    position = N * actor.policy.mode(obs)
    expected = torch.tanh(regressor.predict(position, obs[:, 2:4], obs[:, 4:], postprocess=False))
    torch.testing.assert_close(actor.deterministic(obs), expected)
    assert actor.output_dim == 2


def test_log_prob_is_the_squashed_gaussian_density_over_the_latent_dimensions():
    actor = latent_actor(latent_dim=2)
    obs = observations(8)
    mean, log_std = actor.policy.mean_and_log_std(obs)
    noise = torch.randn(mean.shape, generator=torch.Generator().manual_seed(3))
    actor.set_generator(torch.Generator().manual_seed(3))
    _, log_prob = actor(obs)
    u = mean + log_std.exp() * noise
    direct = (
        torch.distributions.Normal(mean, log_std.exp()).log_prob(u) - torch.log1p(-(torch.tanh(u) ** 2) + 1e-12)
    ).sum(-1)
    torch.testing.assert_close(log_prob, direct, rtol=1e-4, atol=1e-3)
    torch.testing.assert_close(log_prob, squashed_gaussian_log_prob(noise, log_std, u))


def test_target_entropy_auto_is_minus_the_sampled_dimension():
    for actor, dim in ((latent_actor(latent_dim=8), 8), (super_actor(), 2)):
        agent = SACAgent(actor, TwinQ(OBS_DIM, N), SACConfig(target_entropy="auto"))
        assert agent.target_entropy == -dim


# --------------------------------------------------------------------------- frozen


@pytest.mark.parametrize("make", [latent_actor, super_actor], ids=["latent", "super"])
def test_frozen_model_gets_no_optimiser_but_passes_gradients(make):
    actor = make()
    agent = SACAgent(actor, TwinQ(OBS_DIM, N), SACConfig())
    frozen = {id(p) for p in actor.model.parameters()}
    assert all(not p.requires_grad for p in actor.model.parameters())
    trainable = [p for p in actor.parameters() if p.requires_grad]
    assert trainable and not frozen & {id(p) for p in trainable}
    assert agent._actor_flat.data.numel() == sum(p.numel() for p in actor.policy.parameters())
    # gradients flow through the frozen network into the policy
    action, _ = actor(observations())
    action.sum().backward()
    assert all(p.grad is not None and p.grad.abs().sum() > 0 for p in actor.policy.parameters())
    assert all(p.grad is None for p in actor.model.parameters())


def test_train_mode_leaves_the_frozen_model_in_eval_mode():
    actor = latent_actor()
    actor.train()
    assert actor.policy.training and not actor.model.training


def _trained(make_actor, n_joints: int):
    config = SACConfig(schedule="step", batch_size=32, start_buffer_size=100, n_episodes=10**6, max_env_steps=400)
    return train_sac(config, n_joints, seed=0, env_kwargs={"n_time_steps": 50}, make_actor=make_actor)


@pytest.mark.parametrize("kind", ["vae", "supervised"])
def test_sac_training_leaves_the_frozen_model_bit_identical_and_changes_the_policy(kind):
    model = make_vae() if kind == "vae" else make_regressor()
    before_model = {k: v.clone() for k, v in model.state_dict().items()}
    if kind == "vae":
        make = lambda obs_dim, n, config: LatentActor.from_model(model, obs_dim, config)  # noqa: E731
    else:
        make = lambda obs_dim, n, config: SuperActor.from_model(model, obs_dim, config, float(N))  # noqa: E731
    initial = {}

    def recording(obs_dim, n, config):  # the actor as the trainer built it, before any update
        actor = make(obs_dim, n, config)
        initial.update({k: v.clone() for k, v in actor.state_dict().items()})
        return actor

    result = _trained(recording, N)
    actor = result.agent.actor
    assert result.updates > 0
    after = actor.state_dict()
    for name, value in before_model.items():
        assert torch.equal(after[f"model.{name}"], value), name  # frozen: bit-identical to the source model
        assert torch.equal(initial[f"model.{name}"], value), name
    policy_changed = [not torch.equal(after[k], initial[k]) for k in initial if k.startswith("policy.")]
    assert policy_changed and all(policy_changed)
    for name, value in before_model.items():
        assert torch.equal(model.state_dict()[name], value)  # the caller's model is untouched


def test_checkpoint_round_trip_rebuilds_the_latent_actor(tmp_path):
    result = _trained(lambda obs_dim, n, config: LatentActor.from_model(make_vae(), obs_dim, config), N)
    path = result.save_checkpoint(tmp_path / "policy.pt")
    torch.load(path, weights_only=True)  # plain tensors and values only
    loaded = load_checkpoint(path, expected_n_joints=N, expected_actor="latent")
    obs = observations()
    torch.testing.assert_close(loaded.actor.deterministic(obs), result.agent.actor.deterministic(obs))
    assert isinstance(loaded.actor, LatentActor) and loaded.actor.latent_dim == 4


# --------------------------------------------------------------------------- the checkpoint it consumes


def _latent_checkpoint(tmp_path, model, **metadata):
    meta = {
        "kind": model.kind, "n_joints": model.n_joints, "latent_dim": getattr(model, "latent_dim", None),
        "loss": "distance", "seed": 0, "epoch": 10, "val_loss": 0.1, "role": "best", "model": model.hparams,
        **metadata,
    }  # fmt: skip
    path = tmp_path / f"{model.kind}.pt"
    save_latent_checkpoint(path, model, meta)
    return path


def test_factory_builds_actors_from_a_checkpoint(tmp_path):
    vae_path = _latent_checkpoint(tmp_path, make_vae(latent_dim=2))
    make = frozen_model_actor_factory(vae_path, kind="vae", n_joints=N, latent_dim=2)
    actor = make(OBS_DIM, N, SACConfig())
    assert isinstance(actor, LatentActor) and actor.output_dim == 2
    assert actor.init_kwargs()["source"]["checkpoint"] == str(vae_path)
    reg_path = _latent_checkpoint(tmp_path, make_regressor())
    actor = frozen_model_actor_factory(reg_path, kind="supervised", n_joints=N, position_scale=3.0)(
        OBS_DIM, N, SACConfig()
    )
    assert isinstance(actor, SuperActor) and actor.scale == 3.0


def test_factory_refuses_a_missing_or_mismatched_checkpoint_before_training(tmp_path):
    with pytest.raises(FileNotFoundError, match=r"nowhere.pt"):
        frozen_model_actor_factory(tmp_path / "nowhere.pt", kind="vae", n_joints=N, latent_dim=4)
    path = _latent_checkpoint(tmp_path, make_vae(latent_dim=4))
    with pytest.raises(ValueError, match=r"vae.pt.*n_joints=3.*n_joints=5"):
        frozen_model_actor_factory(path, kind="vae", n_joints=5, latent_dim=4)
    with pytest.raises(ValueError, match=r"vae.pt.*latent_dim=4.*latent_dim=8"):
        frozen_model_actor_factory(path, kind="vae", n_joints=N, latent_dim=8)
    with pytest.raises(ValueError, match=r"vae.pt.*kind='vae'.*kind='supervised'"):
        frozen_model_actor_factory(path, kind="supervised", n_joints=N, position_scale=3.0)
    (tmp_path / "garbage.pt").write_bytes(b"not a checkpoint")
    with pytest.raises(ValueError, match=r"garbage.pt"):
        frozen_model_actor_factory(tmp_path / "garbage.pt", kind="vae", n_joints=N, latent_dim=4)


def _table_5_1(tmp_path, rows):
    import pandas as pd

    path = tmp_path / "table_5_1.csv"
    pd.DataFrame(rows, columns=["kind", "loss", "n_joints", "latent_dim", "checkpoint"]).to_csv(path, index=False)
    return path


def test_train_sac_command_fails_before_training_without_its_table_5_1_row(tmp_path, capsys):
    from ikrl.cli import main

    vae = _latent_checkpoint(tmp_path, make_vae(latent_dim=2))
    table = _table_5_1(tmp_path, [["vae", "distance", N, 2, str(vae)]])
    history, out = tmp_path / "history.csv", tmp_path / "policy.pt"
    common = ["train-sac", "--n-joints", str(N), "--seed", "0", "--history", str(history), "--out", str(out)]
    # latent_4 needs a latent-4 VAE at N = 3: the table has none
    assert main([*common, "--variant", "latent_4", "--latent-table", str(table)]) == 2
    assert f"{table} has no row for kind=vae, loss=distance, N=3, latent_dim=4" in capsys.readouterr().err
    # a table row pointing at a checkpoint of another latent size
    wrong = _table_5_1(tmp_path, [["vae", "distance", N, 4, str(vae)]])
    assert main([*common, "--variant", "latent_4", "--latent-table", str(wrong)]) == 2
    assert "latent_dim=2, expected latent_dim=4" in capsys.readouterr().err
    # the checkpoint file is gone
    gone = _table_5_1(tmp_path, [["vae", "distance", N, 2, str(tmp_path / "deleted.pt")]])
    assert main([*common, "--variant", "latent_2", "--latent-table", str(gone)]) == 2
    assert "deleted.pt does not exist" in capsys.readouterr().err
    assert not history.exists() and not out.exists()


def test_actor_refuses_a_model_of_another_arm():
    with pytest.raises(ValueError, match=r"N = 3.*N = 5"):
        LatentActor(9, 5, make_vae().hparams)


# --------------------------------------------------------------------------- it learns


@pytest.mark.slow
@pytest.mark.learning
@pytest.mark.timeout(400)
def test_latent_4_her_gamma0_learns_to_reach_on_two_joints(tmp_path, learning_seeds, record_property):
    """The variant latent_4_her_gamma0 (ikrl.variants: a VAE decoder's latent action, goal relabelling, a
    myopic critic) on a decoder trained here (N = 2, latent 4, distance loss), frozen inside a LatentActor;
    SAC then trains the latent policy. The deterministic policy must solve >= 70 % of the 9 x 9 evaluation
    grid (from (2, 0), 400-step budget, epsilon 0.1).

    Settings: the variant's (relabelling, k = 4 future goals; gamma 0) over the per-step schedule with an
    update of 128 transitions every 2 env steps, tau 0.005, 6,000 env steps in 100-step training episodes,
    latent scale 2 (z = 2 tanh(u): +-2 prior standard deviations); target entropy "auto" (-4, the latent
    size). Measured on an AMD EPYC: seeds 0-5 0.99 / 0.86 / 0.78 / 1.00 / 1.00 / 0.93; seeds 0 and 2 under
    MKL_CBWR=AVX2 0.94 / 0.93, MKL_CBWR=COMPATIBLE 0.93 / 0.89, ATEN_CPU_CAPABILITY=default 0.95 / 0.75; the
    decoder's validation loss 0.035-0.044. (Without relabelling it took 10,000 env steps for 0.90-0.94.)
    """
    from ikrl.data import generate_dataset, save_dataset
    from ikrl.evaluate import evaluate_policy
    from ikrl.latent import LatentConfig
    from ikrl.latent.train import train_latent
    from ikrl.variants import sac_config

    dataset = tmp_path / "N2_position.npz"
    sizes = {"train": 5000, "val": 1000, "test": 1000}
    save_dataset(dataset, generate_dataset(2, target_mode="position", seed=0, sizes=sizes))
    vae_config = LatentConfig.thesis("vae", 2, latent_dim=4, num_epochs=150, batch_size=256, val_interval=10)
    (seed,) = learning_seeds(0)
    vae = train_latent(vae_config, dataset, tmp_path / "vae", seed=seed, progress=False)
    assert vae.best_val_loss < 0.1, vae.history.tail(3)  # the decoder learnt to reach (the zero action: ~0.16)

    make_actor = frozen_model_actor_factory(vae.best_checkpoint, kind="vae", n_joints=2, latent_dim=4)
    config = sac_config(
        "latent_4_her_gamma0",
        {"schedule": "step", "update_every": 2, "batch_size": 128, "tau": 0.005, "start_buffer_size": 1000,
         "n_episodes": 10**6, "max_env_steps": 6_000, "latent_scale": 2.0},
    )  # fmt: skip
    assert config.gamma == 0.0 and config.relabel is not None  # the variant's own settings
    result = train_sac(config, 2, seed=seed, env_kwargs={"n_time_steps": 100}, make_actor=make_actor)
    assert isinstance(result.agent.actor, LatentActor)
    evaluation = evaluate_policy(result.policy(), 2, grid_size=9)
    record_property("measured", [vae.best_val_loss, evaluation.solved_ratio])
    record_property("bound", "decoder val loss < 0.1, solved >= 0.7")
    assert evaluation.solved_ratio >= 0.7, (evaluation.solved_ratio, result.history.tail(5).to_dict("records"))
