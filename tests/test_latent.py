"""Tests of the latent models (ikrl.latent): losses, models, config, training, checkpoints, selection."""

from __future__ import annotations

import math

import numpy as np
import pandas as pd
import pytest
import torch

from ikrl.data import generate_dataset, save_dataset
from ikrl.latent import (
    CVAE,
    LatentConfig,
    NonFiniteLossError,
    PostProcessor,
    Regressor,
    distance_loss,
    history_columns,
    ik_loss,
    imitation_loss,
    kl_divergence,
    load_latent_model,
    save_checkpoint,
    select_best,
    train_latent,
)

# Equalities between differently batched computations, learning: .ci/run runs these twice.
pytestmark = pytest.mark.numerics


PI = math.pi


# --------------------------------------------------------------------------- losses


def test_imitation_loss_wraps_angle_differences():
    label = torch.tensor([[PI - 0.1, 0.0], [0.5, -0.5]])
    action = torch.tensor([[-PI + 0.1, 0.2], [0.5, 0.5]])
    # row 0: label - action = 2pi - 0.2 -> wrapped -0.2, and -0.2; row 1: 0 and -1
    expected = ((0.04 + 0.04) / 2 + (0.0 + 1.0) / 2) / 2
    assert imitation_loss(action, label).item() == pytest.approx(expected, abs=1e-6)


def test_distance_loss_by_hand():
    # N = 2, absolute angles: FK(0, pi/2) = (1, 1); FK(pi/2, pi/2) = (0, 2)
    q = torch.tensor([[0.0, PI / 2], [0.0, 0.0]])
    action = torch.tensor([[0.0, 0.0], [PI / 2, PI / 2]], requires_grad=True)
    target = torch.tensor([[1.0, 0.0], [0.0, 0.0]])
    loss = distance_loss(target, action, q)
    assert loss.item() == pytest.approx((1.0 + 2.0) / 2, abs=1e-6)
    loss.backward()
    assert torch.isfinite(action.grad).all() and action.grad.abs().sum() > 0


def test_ik_loss_weights():
    q = torch.tensor([[0.0, PI / 2]])
    action = torch.tensor([[0.0, 0.0]])
    target = torch.tensor([[1.0, 0.0]])
    label = torch.tensor([[0.0, -PI / 2]])  # the action that reaches (2, 0); imitation = (pi/2)^2 / 2
    loss, terms = ik_loss(target, action, q, label, distance_weight=2.0, imitation_weight=0.5)
    assert terms["distance"].item() == pytest.approx(1.0, abs=1e-6)
    assert terms["imitation"].item() == pytest.approx(PI**2 / 8, abs=1e-6)
    assert loss.item() == pytest.approx(2.0 + 0.5 * PI**2 / 8, abs=1e-6)
    loss, terms = ik_loss(target, action, q, label, distance_weight=1.0, imitation_weight=0.0)
    assert loss.item() == pytest.approx(1.0, abs=1e-6) and "imitation" in terms
    loss, terms = ik_loss(target, action, q, None, distance_weight=1.0, imitation_weight=0.5)
    assert loss.item() == pytest.approx(1.0, abs=1e-6) and "imitation" not in terms


def test_kl_closed_form():
    mu = torch.tensor([[1.0, 0.0], [0.0, 0.0]])
    log_sigma = torch.tensor([[0.0, math.log(2.0)], [0.0, 0.0]])
    # row 0: 1/2 (1 + 1 - 1 - 0) + 1/2 (0 + 4 - 1 - 2 log 2); row 1: 0. Summed over dims, mean over batch.
    expected = (0.5 + 0.5 * (3 - 2 * math.log(2.0))) / 2
    assert kl_divergence(mu, log_sigma).item() == pytest.approx(expected, abs=1e-6)
    g = torch.Generator().manual_seed(0)
    mu, log_sigma = torch.randn(64, 5, generator=g), 0.5 * torch.randn(64, 5, generator=g)
    reference = torch.distributions.kl_divergence(
        torch.distributions.Normal(mu, log_sigma.exp()), torch.distributions.Normal(0.0, 1.0)
    )
    assert kl_divergence(mu, log_sigma).item() == pytest.approx(reference.sum(-1).mean().item(), rel=1e-5)


# --------------------------------------------------------------------------- models


def _inputs(batch: int = 16, n_joints: int = 3, seed: int = 0):
    g = torch.Generator().manual_seed(seed)
    return (torch.randn(batch, 2, generator=g), torch.randn(batch, 2, generator=g),
            2 * PI * torch.rand(batch, n_joints, generator=g))  # fmt: skip


def test_cvae_architecture_and_sampling():
    torch.manual_seed(0)
    model = CVAE(n_joints=3, latent_dim=4)
    linear = [m for m in model.encoder if isinstance(m, torch.nn.Linear)]
    assert [(m.in_features, m.out_features) for m in linear] == [(7, 128), (128, 128), (128, 8)]
    linear = [m for m in model.decoder if isinstance(m, torch.nn.Linear)]
    assert [(m.in_features, m.out_features) for m in linear] == [(9, 256), (256, 256), (256, 3)]
    target, ee, q = _inputs()
    model.train()
    a, b = model(target, ee, q), model(target, ee, q)
    assert a.action.shape == (16, 3) and a.mu.shape == a.log_sigma.shape == a.z.shape == (16, 4)
    assert not torch.allclose(a.z, b.z) and not torch.allclose(a.z, a.mu)  # reparameterised draws
    g1, g2 = torch.Generator().manual_seed(7), torch.Generator().manual_seed(7)
    torch.testing.assert_close(model(target, ee, q, generator=g1).z, model(target, ee, q, generator=g2).z)
    model.eval()
    c, d = model(target, ee, q), model(target, ee, q)
    torch.testing.assert_close(c.z, c.mu, rtol=0, atol=0)
    torch.testing.assert_close(c.action, d.action, rtol=0, atol=0)
    torch.testing.assert_close(c.action, model.decode(c.mu, ee, q))
    assert not torch.allclose(model(target, ee, q, sample=True).z, c.mu)  # explicit flag overrides the mode


def test_postprocessor_on_off():
    torch.manual_seed(0)
    model = CVAE(n_joints=3, latent_dim=2)
    _, ee, q = _inputs()
    z = 3 * torch.randn(16, 2)
    raw = model.decoder(torch.cat((z, ee, q), dim=-1))
    torch.testing.assert_close(model.decode(z, ee, q), torch.tanh(raw))
    torch.testing.assert_close(model.decode(z, ee, q, postprocess=False), raw)
    model.postprocessor.enabled = False
    torch.testing.assert_close(model.decode(z, ee, q), raw)
    torch.testing.assert_close(model.decode(z, ee, q, postprocess=True), torch.tanh(raw))
    scaled = PostProcessor(True, 0.0, 2.0)(torch.tensor([-50.0, 0.0, 50.0]))
    torch.testing.assert_close(scaled, torch.tensor([0.0, 1.0, 2.0]))


def test_regressor_and_gradients():
    torch.manual_seed(0)
    model = Regressor(n_joints=3)
    linear = [m for m in model.net if isinstance(m, torch.nn.Linear)]
    assert [(m.in_features, m.out_features) for m in linear] == [(7, 256), (256, 256), (256, 3)]
    target, ee, q = _inputs()
    target.requires_grad_(True)
    action = model.predict(target, ee, q)
    assert action.shape == (16, 3) and action.abs().max() < 1
    raw = model.predict(target, ee, q, postprocess=False)
    torch.testing.assert_close(torch.tanh(raw), action)
    action.sum().backward()
    assert target.grad is not None and target.grad.abs().sum() > 0
    vae = CVAE(n_joints=3, latent_dim=4)
    z = torch.zeros(16, 4, requires_grad=True)
    vae.decode(z, ee, q, postprocess=False).sum().backward()
    assert z.grad is not None and z.grad.abs().sum() > 0


@pytest.mark.parametrize("kind", ["vae", "supervised"])
def test_relative_features_see_the_targets_offset_and_the_headings(kind):
    """features="relative": input widths 2 + 2N; the output depends on target - ee (shifting both
    changes nothing), on q only through cos / sin (q + 2 pi changes nothing), and it does depend on
    the offset. The raw model sees the target itself (the same shift changes its output)."""
    torch.manual_seed(0)
    n = 3
    make = (lambda f: CVAE(n, 4, features=f)) if kind == "vae" else (lambda f: Regressor(n, features=f))
    relative, raw = make("relative").eval(), make("raw").eval()
    first = (relative.encoder if kind == "vae" else relative.net)[0]
    assert first.in_features == 2 + 2 * n  # goal (2) + cos, sin of N headings
    if kind == "vae":
        assert relative.decoder[0].in_features == 4 + 2 * n
    assert relative.hparams["features"] == "relative" and raw.hparams["features"] == "raw"

    def out(model, target, ee, q):
        return model(target, ee, q).action if kind == "vae" else model(target, ee, q)

    target, ee, q = _inputs()
    shift = torch.tensor([0.7, -1.3])
    base = out(relative, target, ee, q)
    torch.testing.assert_close(out(relative, target + shift, ee + shift, q), base)
    torch.testing.assert_close(out(relative, target, ee, q + 2 * PI), base, rtol=1e-4, atol=1e-5)
    assert not torch.allclose(out(relative, target + shift, ee, q), base)
    assert not torch.allclose(out(raw, target + shift, ee + shift, q), out(raw, target, ee, q))
    with pytest.raises(ValueError, match="features 'cartesian'"):
        make("cartesian")


# --------------------------------------------------------------------------- config


def test_config_defaults_are_table_9_2():
    c = LatentConfig(n_joints=5, latent_dim=4)
    assert (c.num_epochs, c.learning_rate, c.val_interval, c.batch_size, c.shuffle) == (5001, 0.003, 5, 2096, False)
    assert (c.encoder_hidden, c.decoder_hidden, c.activation) == ((128, 128), (256, 256), "relu")
    assert (c.kl_loss_weight, c.reconstruction_loss_weight, c.distance_loss_weight) == (0.001, 1.0, 1.0)
    assert c.imitation_loss_weight == 0.001 and c.effective_imitation_weight == 0.0
    assert (c.target_mode, c.dataset_mode, c.postprocess, c.action_min, c.action_max) == (
        "position", "target_gaussian", True, -1.0, 1.0)  # fmt: skip
    s = LatentConfig.thesis("supervised", 5)
    assert (s.learning_rate, s.num_epochs, s.latent_dim) == (0.0015, 3001, None)
    i = LatentConfig.thesis("vae", 5, 4, loss="imitation")
    assert (i.target_mode, i.imitation_loss_weight, i.effective_imitation_weight) == ("action", 0.01, 0.01)


def test_config_round_trip_and_refusals():
    c = LatentConfig.thesis("vae", 3, 8, loss="imitation", num_epochs=7)
    assert LatentConfig.from_dict(c.to_dict()) == c
    assert isinstance(c.to_dict()["encoder_hidden"], list)
    with pytest.raises(ValueError, match="learning_rat"):
        LatentConfig.from_dict({"n_joints": 3, "latent_dim": 4, "learning_rat": 0.1})
    with pytest.raises(ValueError, match="target_mode"):
        LatentConfig(n_joints=3, latent_dim=4, loss="imitation")
    with pytest.raises(ValueError, match="latent_dim"):
        LatentConfig(n_joints=3)
    with pytest.raises(ValueError, match="latent_dim"):
        LatentConfig(n_joints=3, kind="supervised", latent_dim=4)
    assert LatentConfig(n_joints=3, kind="supervised", latent_dim=0).latent_dim is None
    with pytest.raises(ValueError, match="batch_size"):
        LatentConfig(n_joints=3, latent_dim=4, batch_size=0)
    with pytest.raises(ValueError, match=r"LatentConfig.features"):
        LatentConfig(n_joints=3, latent_dim=4, features="angles")
    assert LatentConfig(n_joints=3, latent_dim=4, features="relative").build_model().features == "relative"


# --------------------------------------------------------------------------- training

SMALL = {"train": 1000, "val": 500, "test": 500}


@pytest.fixture(scope="module")
def data_n2(tmp_path_factory):
    root = tmp_path_factory.mktemp("latent_data")
    position = save_dataset(root / "position.npz", generate_dataset(2, seed=0, sizes=SMALL))
    action = save_dataset(root / "action.npz", generate_dataset(2, seed=0, target_mode="action", sizes=SMALL))
    return {"position": position, "action": action}


class RecordingLogger:
    def __init__(self) -> None:
        self.calls: list[tuple[dict, int]] = []

    def log_metrics(self, metrics, step=None):
        self.calls.append((dict(metrics), step))


def _zero_action_distance(path) -> float:
    with np.load(path) as npz:
        return float(np.linalg.norm(npz["target"] - npz["ee"], axis=1).mean())


# The zero action leaves a mean distance of 0.157 on this dataset (asserted below). A model that has
# learnt to reach must end clearly below it: bound 0.11 for both kinds, 0.7 x the zero-action distance,
# from a first validation above it. tools/learning_margins.py measures the margins (docstrings).
LEARNED_BOUND = 0.11


@pytest.mark.learning
def test_vae_learns_n2(data_n2, tmp_path, learning_seeds, record_property):
    """The VAE with the default config's relative features, 100 epochs: best validation and test distance
    < 0.11. Measured (best validation, seeds 0-5, plain dispatch and MKL_CBWR=COMPATIBLE
    ATEN_CPU_CAPABILITY=avx2, AMD EPYC): 0.043-0.056 after 100 epochs. With the thesis's raw features a seed
    can sit on the zero action's plateau for hundreds of epochs, depending on the CPU's kernels (seed 0:
    0.115 after 200 epochs, 0.113 after 300 under MKL_CBWR=COMPATIBLE; 0.065 on an Intel CPU with AMX)."""
    assert _zero_action_distance(data_n2["position"]) == pytest.approx(0.157, abs=0.01)
    config = LatentConfig(n_joints=2, latent_dim=4, num_epochs=100, batch_size=100, val_interval=10,
                          features="relative")  # fmt: skip
    logger = RecordingLogger()
    (seed,) = learning_seeds(0)
    result = train_latent(config, data_n2["position"], tmp_path, seed=seed, logger=logger, progress=False)
    history = result.history
    record_property("measured", [result.test_distance, float(history["val_distance"].min())])
    record_property("bound", f"test and best validation distance < {LEARNED_BOUND}")
    assert history["val_distance"].iloc[0] > LEARNED_BOUND
    assert result.test_distance < LEARNED_BOUND
    assert history["val_distance"].min() < LEARNED_BOUND
    # one logger call per validation: epochs 0, 10, ..., 90 and the last (99)
    assert [step for _, step in logger.calls] == [*range(0, 100, 10), 99] == list(history["epoch"])
    keys = set(logger.calls[0][0])
    for split in ("train", "val"):
        assert {f"{split}_{k}" for k in ("loss", "reconstruction", "distance", "kl", "log_sigma")} <= keys
    assert list(history.columns) == history_columns()
    # the objective: loss = reconstruction + 0.001 KL; reconstruction = distance (no labels)
    np.testing.assert_allclose(history["val_loss"], history["val_distance"] + 0.001 * history["val_kl"], rtol=1e-5)
    assert history["val_imitation"].isna().all()
    # best checkpoint = lowest validation loss; both files load with weights_only
    assert result.best_val_loss == pytest.approx(history["val_loss"].min())
    assert result.best_epoch == int(history.loc[history["val_loss"].idxmin(), "epoch"])
    raw = torch.load(result.best_checkpoint, weights_only=True)
    md = raw["metadata"]
    assert (md["kind"], md["n_joints"], md["latent_dim"], md["loss"], md["seed"], md["role"]) == (
        "vae", 2, 4, "distance", seed, "best")  # fmt: skip
    assert md["epoch"] == result.best_epoch and md["val_loss"] == pytest.approx(result.best_val_loss)
    assert md["test_loss"] == pytest.approx(result.test_loss) and md["config"] == config.to_dict()
    assert md["dataset"]["n_joints"] == 2 and md["dataset"]["mode"] == "target_gaussian"
    assert torch.load(result.last_checkpoint, weights_only=True)["metadata"]["epoch"] == 99


@pytest.mark.learning
def test_supervised_learns_n2(data_n2, tmp_path, learning_seeds, record_property):
    """The regressor, 100 epochs: test distance < 0.11. Measured (seed 0, AMD EPYC, every dispatch setting of
    tests/dispatch_settings.txt): 0.069-0.071; seed 3 0.066-0.070."""
    config = LatentConfig.thesis("supervised", 2, num_epochs=100, batch_size=100, val_interval=10,
                                 learning_rate=0.003)  # fmt: skip
    (seed,) = learning_seeds(0)
    result = train_latent(config, data_n2["position"], tmp_path, seed=seed, progress=False)
    record_property("measured", result.test_distance)
    record_property("bound", f"test distance < {LEARNED_BOUND}")
    assert result.history["val_distance"].iloc[0] > LEARNED_BOUND
    assert result.test_distance < LEARNED_BOUND
    assert result.history["val_kl"].isna().all()
    model, md = load_latent_model(result.best_checkpoint, expect_kind="supervised", expect_n_joints=2)
    assert isinstance(model, Regressor) and md["latent_dim"] is None and not model.training


def test_training_is_reproducible_and_checkpoint_round_trip(data_n2, tmp_path):
    config = LatentConfig.thesis("vae", 2, 3, loss="imitation", num_epochs=6, batch_size=256, val_interval=2,
                                 shuffle=True)  # fmt: skip
    a = train_latent(config, data_n2["action"], tmp_path / "a", seed=4, progress=False)
    b = train_latent(config, data_n2["action"], tmp_path / "b", seed=4, progress=False)
    c = train_latent(config, data_n2["action"], tmp_path / "c", seed=5, progress=False)
    assert a.history.equals(b.history) and not a.history.equals(c.history)
    h = a.history
    # imitation runs: reconstruction = distance + 0.01 imitation
    np.testing.assert_allclose(h["val_reconstruction"], h["val_distance"] + 0.01 * h["val_imitation"], rtol=1e-5)
    model, md = load_latent_model(a.best_checkpoint, expect_kind="vae", expect_n_joints=2, expect_latent_dim=3)
    assert isinstance(model, CVAE) and not model.training and md["loss"] == "imitation"
    state = torch.load(b.best_checkpoint, weights_only=True)["state_dict"]
    for name, tensor in model.state_dict().items():
        torch.testing.assert_close(tensor, state[name], rtol=0, atol=0)
    # the loaded model reproduces the stored test loss
    from ikrl.data import load_dataset
    from ikrl.latent.objective import evaluate_model, split_tensors

    test = split_tensors(load_dataset(data_n2["action"]).split("test"))
    assert evaluate_model(model, test, config)["loss"] == pytest.approx(md["test_loss"], rel=1e-5)
    for kwargs, key in (({"expect_latent_dim": 30}, "latent_dim"), ({"expect_n_joints": 3}, "n_joints"),
                        ({"expect_kind": "supervised"}, "kind")):  # fmt: skip
        with pytest.raises(ValueError, match=key):
            load_latent_model(a.best_checkpoint, **kwargs)
    broken = tmp_path / "broken.pt"
    broken.write_bytes(a.best_checkpoint.read_bytes()[:500])
    with pytest.raises(ValueError, match=r"broken.pt"):
        load_latent_model(broken)


def test_training_refuses_wrong_dataset(data_n2, tmp_path):
    with pytest.raises(ValueError, match="n_joints"):
        train_latent(LatentConfig(n_joints=3, latent_dim=2, num_epochs=1), data_n2["position"], tmp_path, seed=0)
    imitation = LatentConfig.thesis("vae", 2, 2, loss="imitation", num_epochs=1)
    with pytest.raises(ValueError, match="target_mode"):
        train_latent(imitation, data_n2["position"], tmp_path, seed=0)


def test_non_finite_loss_stops_the_run(data_n2, tmp_path, monkeypatch):
    import ikrl.latent.objective as objective_module

    monkeypatch.setattr(objective_module, "kl_divergence", lambda mu, log_sigma: torch.tensor(float("nan")))
    config = LatentConfig(n_joints=2, latent_dim=2, num_epochs=3, batch_size=500)
    with pytest.raises(NonFiniteLossError, match="kl") as info:
        train_latent(config, data_n2["position"], tmp_path, seed=0, progress=False)
    assert isinstance(info.value, ValueError) and info.value.epoch == 0 and info.value.term == "kl"
    assert "epoch 0" in str(info.value)
    assert not (tmp_path / "best.pt").exists()


# --------------------------------------------------------------------------- selection


def _fake_checkpoint(path, kind, n_joints, latent_dim, loss, seed, val_loss, role="best", features="raw"):
    if kind == "vae":
        model = CVAE(n_joints, latent_dim, (8,), (8,), features=features)
    else:
        model = Regressor(n_joints, (8,), features=features)
    metadata = {"kind": kind, "n_joints": n_joints, "latent_dim": latent_dim, "loss": loss, "seed": seed,
                "epoch": 10 * seed, "val_loss": val_loss, "test_loss": val_loss + 0.5, "role": role,
                "model": model.hparams}  # fmt: skip
    return save_checkpoint(path, model, metadata)


def test_select_best_reads_metadata_not_file_names(tmp_path):
    paths = [
        # latent 4 and latent 40 of the same N: the file names lie on purpose (a glob "*latent_4*"
        # matches both, and the best-looking "latent_4" file is really latent 40)
        _fake_checkpoint(tmp_path / "vae_n5_latent_4_seed0.pt", "vae", 5, 40, "distance", 0, 0.10),
        _fake_checkpoint(tmp_path / "vae_n5_latent_40_seed0.pt", "vae", 5, 4, "distance", 0, 0.30),
        _fake_checkpoint(tmp_path / "vae_n5_latent_4_seed1.pt", "vae", 5, 4, "distance", 1, 0.20),
        _fake_checkpoint(tmp_path / "vae_n5_latent_4_seed2.pt", "vae", 5, 4, "distance", 2, 0.25),
        _fake_checkpoint(tmp_path / "x1.pt", "vae", 5, 40, "distance", 1, 0.05),
        _fake_checkpoint(tmp_path / "x2.pt", "vae", 5, 4, "imitation", 3, 0.40),
        _fake_checkpoint(tmp_path / "x3.pt", "vae", 10, 4, "distance", 0, 0.70, features="relative"),
        _fake_checkpoint(tmp_path / "s1.pt", "supervised", 5, None, "distance", 0, 0.15),
        _fake_checkpoint(tmp_path / "s2.pt", "supervised", 5, None, "distance", 1, 0.12),
        _fake_checkpoint(tmp_path / "s2_last.pt", "supervised", 5, None, "distance", 1, 0.12, role="last"),
    ]
    table = select_best(paths + paths[:2])  # duplicates are harmless
    assert list(table.columns) == ["kind", "n_joints", "latent_dim", "loss", "features", "seed", "epoch", "val_loss",
                                   "test_loss", "checkpoint"]  # fmt: skip
    assert list(table["features"]) == ["raw"] * 4 + ["relative"]  # from the model's hparams (vae N = 10 last)
    rows = {(r.kind, r.n_joints, None if pd.isna(r.latent_dim) else int(r.latent_dim), r.loss): r
            for r in table.itertuples()}  # fmt: skip
    assert set(rows) == {("supervised", 5, None, "distance"), ("vae", 5, 4, "distance"), ("vae", 5, 40, "distance"),
                         ("vae", 5, 4, "imitation"), ("vae", 10, 4, "distance")}  # fmt: skip
    best4 = rows[("vae", 5, 4, "distance")]
    assert (best4.seed, best4.val_loss, best4.epoch) == (1, 0.20, 10)
    assert best4.checkpoint.endswith("vae_n5_latent_4_seed1.pt")
    best40 = rows[("vae", 5, 40, "distance")]
    assert (best40.seed, best40.val_loss, best40.checkpoint.endswith("x1.pt")) == (1, 0.05, True)
    sup = rows[("supervised", 5, None, "distance")]
    assert (sup.seed, sup.val_loss, sup.test_loss) == (1, 0.12, pytest.approx(0.62))
    assert sup.checkpoint.endswith("s2.pt")  # a tie goes to the "best" checkpoint over "last"
    assert str(table["latent_dim"].dtype) == "Int64"
    with pytest.raises(ValueError):
        select_best([])
    bad = tmp_path / "bad.pt"
    bad.write_bytes(b"not a checkpoint")
    with pytest.raises(ValueError, match=r"bad.pt"):
        select_best([*paths, bad])


@pytest.mark.parametrize("split, named", [("val", "no validation split"), ("test", "no test .* split")])
def test_a_dataset_without_a_validation_or_test_split_is_refused(tmp_path, split, named):
    """Without a test split Table 5.1 would report a test loss of None for the model: refused before training."""
    sizes = {"train": 50, "val": 10, "test": 10, split: 0}
    path = save_dataset(tmp_path / "d.npz", generate_dataset(2, seed=0, sizes=sizes))
    with pytest.raises(ValueError, match=f"d.npz: the dataset has {named}"):
        train_latent(LatentConfig(n_joints=2, latent_dim=2, num_epochs=1), path, tmp_path / "out", seed=0)
    assert not (tmp_path / "out" / "best.pt").exists()
