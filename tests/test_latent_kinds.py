"""The latent-kind registry (``ikrl.latent.kinds``): the one list of kinds, and each record's pieces.

The config schema and the CLI's ``--kind`` choices state the same list as :data:`LATENT_KINDS`, and the
workflow's wildcard constraint is built from it; the variants name kinds of it with their actor types. Per kind: a tiny
model built from its config, its objective outputs, a checkpoint of it, the actor the factory makes
of that checkpoint, and the numpy form of that actor's map against its torch ``env_action``.
"""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import torch
import yaml

from ikrl.cli import build_parser
from ikrl.latent import LatentConfig, save_checkpoint
from ikrl.latent.kinds import LATENT_KINDS, has_latent_dim, latent_kind
from ikrl.sac import SACConfig, frozen_model_actor_factory
from ikrl.sac.numpy_acting import NumpyFrozenModel
from ikrl.sac.policies import ACTOR_TYPES
from ikrl.variants import POLICY_VARIANTS, matching_baseline

ROOT = Path(__file__).parents[1]
N = 3
OBS_DIM = 4 + N


def test_the_schema_the_rules_and_the_cli_list_exactly_the_registered_kinds():
    schema = yaml.safe_load((ROOT / "workflow/schemas/config.schema.yaml").read_text())["properties"]["latent"]
    experiment_kinds = schema["properties"]["experiments"]["items"]["properties"]["kind"]["enum"]
    hyperparameters = schema["properties"]["hyperparameters"]
    assert experiment_kinds == list(LATENT_KINDS)
    assert list(hyperparameters["properties"]) == list(LATENT_KINDS)
    assert list(hyperparameters["default"]) == list(LATENT_KINDS)

    # the rules' kind wildcard: the registry's names, joined in common.smk
    assert "kind=LATENT_KIND_PATTERN," in (ROOT / "workflow/rules/latent.smk").read_text()
    assert 'LATENT_KIND_PATTERN = "|".join(LATENT_KINDS)' in (ROOT / "workflow/rules/common.smk").read_text()

    commands = next(a for a in build_parser()._actions if a.dest == "command").choices
    kind_flag = next(a for a in commands["train-latent"]._actions if "--kind" in a.option_strings)
    assert list(kind_flag.choices) == list(LATENT_KINDS)


def test_every_latent_variant_names_a_kind_and_acts_through_its_actor():
    latent_variants = [v for v in POLICY_VARIANTS.values() if v.uses_latent_model]
    assert latent_variants
    for variant in latent_variants:
        kind = latent_kind(variant.latent_kind)
        assert variant.actor == kind.actor_class.actor_type, variant.name
        assert (variant.latent_dim is not None) == kind.has_latent_dim, variant.name


def test_reading_the_registry_imports_no_torch():
    code = "import sys, ikrl.cli, ikrl.grid, ikrl.latent.kinds; print('torch' in sys.modules)"
    result = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert result.stdout.strip() == "False"


def test_an_unknown_kind_is_refused_naming_the_known_ones():
    with pytest.raises(ValueError, match=r"unknown latent model kind 'gan'; expected 'vae' or 'supervised'"):
        latent_kind("gan")
    assert not has_latent_dim("gan") and not has_latent_dim(None)


@pytest.mark.numerics  # numpy against torch within a tolerance: .ci/run runs it under a second dispatch too
@pytest.mark.parametrize("name", list(LATENT_KINDS))
def test_each_kinds_pieces_fit_together(name, tmp_path):
    kind = LATENT_KINDS[name]
    config = LatentConfig.thesis(
        name, N, latent_dim=2 if kind.has_latent_dim else None,
        encoder_hidden=(8,), decoder_hidden=(8,), regressor_hidden=(8,),
    )  # fmt: skip
    for key, value in kind.thesis_settings.items():
        assert getattr(config, key) == value
    torch.manual_seed(0)
    model = config.build_model().eval()
    assert type(model) is kind.model_class and model.kind == name
    assert (model.latent_dim is not None) == kind.has_latent_dim
    assert isinstance(getattr(model, kind.acting_network), torch.nn.Module)

    rng = np.random.default_rng(0)
    obs = np.concatenate((rng.uniform(-N, N, (5, 4)), rng.uniform(0, 2 * np.pi, (5, N))), axis=1).astype(np.float32)
    target, ee, q = (torch.as_tensor(obs[:, part]) for part in (slice(0, 2), slice(2, 4), slice(4, None)))
    outputs = kind.objective_outputs(model, target, ee, q, None)
    assert outputs.action.shape == (5, N)
    assert (outputs.mu is not None) == (outputs.log_sigma is not None) == kind.has_latent_dim

    checkpoint = save_checkpoint(
        tmp_path / "best.pt", model,
        {"kind": name, "n_joints": N, "latent_dim": config.latent_dim, "loss": "distance", "seed": 0, "epoch": 0,
         "val_loss": 0.0, "model": dict(model.hparams)},
    )  # fmt: skip
    make_actor = frozen_model_actor_factory(
        checkpoint, kind=name, n_joints=N, latent_dim=config.latent_dim, position_scale=float(N)
    )
    actor = make_actor(OBS_DIM, N, SACConfig(actor_hidden=(8,)))
    assert type(actor) is kind.actor_class and ACTOR_TYPES[actor.actor_type] is kind.actor_class
    torch.testing.assert_close(actor.model.state_dict(), model.state_dict())

    y = rng.uniform(-1, 1, (5, actor.output_dim)).astype(np.float32)
    with torch.no_grad():
        torch_action = actor.env_action(torch.as_tensor(y), torch.as_tensor(obs)).numpy()
    numpy_action = NumpyFrozenModel.of(actor).env_action(y, obs)
    np.testing.assert_allclose(numpy_action, torch_action, rtol=0, atol=1e-5)
    np.testing.assert_array_equal(kind.numpy_form(actor.model, actor.scale).env_action(y, obs), numpy_action)


def test_the_vae_objectives_outputs_are_its_forward_pass():
    """vae_outputs (what the objective trains) writes CVAE.forward's reparameterisation again, without the
    model's own sampling switch: the same noise gives the same action, mu and log sigma, and no noise is mu."""
    from ikrl.latent.models import vae_outputs

    config = LatentConfig.thesis("vae", N, latent_dim=2, encoder_hidden=(8,), decoder_hidden=(8,))
    torch.manual_seed(0)
    model = config.build_model().train()
    rng = np.random.default_rng(1)
    obs = np.concatenate((rng.uniform(-N, N, (6, 4)), rng.uniform(0, 2 * np.pi, (6, N))), axis=1).astype(np.float32)
    target, ee, q = (torch.as_tensor(obs[:, part]) for part in (slice(0, 2), slice(2, 4), slice(4, None)))

    forward = model(target, ee, q, sample=True, generator=torch.Generator().manual_seed(7))
    noise = torch.Generator().manual_seed(7)
    trained = vae_outputs(model, target, ee, q, lambda mu: torch.randn(mu.shape, generator=noise, dtype=mu.dtype))
    for ours, theirs in (
        (trained.action, forward.action),
        (trained.mu, forward.mu),
        (trained.log_sigma, forward.log_sigma),
    ):
        assert torch.equal(ours, theirs)  # the same operations on the same inputs: bit for bit
    assert torch.equal(vae_outputs(model, target, ee, q, None).action, model(target, ee, q, sample=False).action)


def test_every_latent_variant_is_judged_against_the_baseline_that_trains_as_it_does():
    assert matching_baseline("latent_4") == "baseline"
    assert matching_baseline("latent_4_her") == "baseline_her"
    assert matching_baseline("super_imitation_her_gamma0_kinematic") == "baseline_her_gamma0_kinematic"
    assert matching_baseline("baseline_her_gamma0") is None  # a plain actor has no matching baseline
    for variant in (v for v in POLICY_VARIANTS.values() if v.uses_latent_model):
        baseline = POLICY_VARIANTS[matching_baseline(variant)]  # every latent row has one
        assert not baseline.uses_latent_model and baseline.sac_overrides == variant.sac_overrides, variant.name
