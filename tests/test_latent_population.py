"""Latent models trained as a population (ikrl.latent.population): each seed as train_latent trains it."""

from __future__ import annotations

import pandas as pd
import pytest
import torch

from ikrl.data import generate_dataset, save_dataset
from ikrl.latent import LatentConfig, load_latent_model, train_latent
from ikrl.latent.population import train_latent_population

# Equalities between differently batched computations, learning: .ci/run runs these twice.
pytestmark = pytest.mark.numerics

SIZES = {"train": 240, "val": 60, "test": 40}


@pytest.fixture(scope="module")
def datasets(tmp_path_factory):
    root = tmp_path_factory.mktemp("data")
    paths = {}
    for mode in ("position", "action"):
        paths[mode] = root / f"{mode}.npz"
        save_dataset(paths[mode], generate_dataset(3, "target_gaussian", seed=0, target_mode=mode, sizes=SIZES))
    return paths


# Stacked (vmapped) against one-seed computations: equal to float32 rounding, 10x above the largest
# difference measured over the dispatch settings tests/dispatch_settings.txt lists (7 epochs of tiny models).
FLOAT32_HISTORY = {"check_exact": False, "rtol": 1e-4, "atol": 1e-6}
FLOAT32_WEIGHTS = {"rtol": 1e-4, "atol": 1e-5}


class Kill(Exception):
    """What a killed job's process dies of, here."""


class KillAt:
    """A logger that kills the training when it is given the validation row of ``step``."""

    def __init__(self, step: int) -> None:
        self.step = step

    def log_metrics(self, metrics, step=None):
        if step == self.step:
            raise Kill


def config(kind: str, **changes) -> LatentConfig:
    hidden = {"encoder_hidden": (16,), "decoder_hidden": (16, 16)} if kind == "vae" else {"regressor_hidden": (16, 16)}
    settings = {"num_epochs": 7, "batch_size": 64, "val_interval": 2, **hidden, **changes}
    return LatentConfig.thesis(kind, 3, latent_dim=2 if kind == "vae" else None, **settings)


@pytest.mark.parametrize(
    "kind, changes",
    [("vae", {}), ("vae", {"shuffle": True}), ("supervised", {}), ("vae", {"loss": "imitation"})],
    ids=["vae", "vae-shuffled", "supervised", "vae-imitation"],
)
def test_each_seed_is_its_single_run(datasets, tmp_path, kind, changes):
    """Same initial weights, noise and batches per seed: histories and checkpoints equal to float32 rounding.

    Not bit for bit: the stacked matmuls are batched (vmap), the single run's are not, and which kernel
    and summation order a CPU's MKL / oneDNN picks for each differs across CPUs (measured: 1e-7 to 7e-6
    relative in the histories after these 7 epochs)."""
    cfg = config(kind, **changes)
    dataset = datasets[cfg.target_mode]
    seeds = [3, 0, 5]
    results = train_latent_population(cfg, dataset, [tmp_path / f"pop{s}" for s in seeds], seeds=seeds)
    for seed, result in zip(seeds, results):
        single = train_latent(cfg, dataset, tmp_path / f"single{seed}", seed=seed)
        pd.testing.assert_frame_equal(result.history, single.history, **FLOAT32_HISTORY)
        assert result.best_epoch == single.best_epoch
        assert (result.best_val_loss, result.test_loss) == pytest.approx((single.best_val_loss, single.test_loss),
                                                                        rel=FLOAT32_HISTORY["rtol"])  # fmt: skip
        for role in ("best", "last"):
            mine, _ = load_latent_model(tmp_path / f"pop{seed}" / f"{role}.pt", expect_kind=kind)
            theirs, metadata = load_latent_model(tmp_path / f"single{seed}" / f"{role}.pt")
            assert metadata["seed"] == seed
            for a, b in zip(mine.state_dict().values(), theirs.state_dict().values()):
                torch.testing.assert_close(a, b, **FLOAT32_WEIGHTS)


def test_a_population_trained_twice_is_the_same_bit_for_bit(datasets, tmp_path):
    """The same computation run twice in one process: here exact equality is the arithmetic's guarantee."""
    cfg = config("vae", shuffle=True)
    seeds = [1, 2]
    runs = [train_latent_population(cfg, datasets["position"], [tmp_path / f"{i}_{s}" for s in seeds], seeds=seeds)
            for i in range(2)]  # fmt: skip
    for a, b in zip(*runs):
        pd.testing.assert_frame_equal(a.history, b.history, check_exact=True)
        for x, y in zip(torch.load(a.last_checkpoint, weights_only=True)["state_dict"].values(),
                        torch.load(b.last_checkpoint, weights_only=True)["state_dict"].values()):  # fmt: skip
            assert torch.equal(x, y)


def test_a_killed_latent_population_resumes_bit_identically(datasets, tmp_path):
    cfg = config("vae", num_epochs=9)
    seeds = [0, 1]
    reference = train_latent_population(cfg, datasets["position"], [tmp_path / f"ref{s}" for s in seeds], seeds=seeds)

    resume = tmp_path / "resume.pt"
    outs = [tmp_path / f"run{s}" for s in seeds]
    with pytest.raises(Kill):
        train_latent_population(cfg, datasets["position"], outs, seeds=seeds, loggers=[KillAt(6), None], resume=resume,
                                checkpoint_interval=3)  # fmt: skip
    assert resume.exists()
    infos = []
    resumed = train_latent_population(cfg, datasets["position"], outs, seeds=seeds, resume=resume,
                                      checkpoint_interval=3, on_resume=infos.append)  # fmt: skip
    assert infos[0].completed == 6
    for a, b in zip(reference, resumed):
        pd.testing.assert_frame_equal(a.history, b.history, check_exact=True)
        for x, y in zip(torch.load(a.best_checkpoint, weights_only=True)["state_dict"].values(),
                        torch.load(b.best_checkpoint, weights_only=True)["state_dict"].values()):  # fmt: skip
            assert torch.equal(x, y)
    with pytest.raises(ValueError, match="belongs to another run"):
        train_latent_population(cfg, datasets["position"], outs[:1], seeds=[0], resume=resume)


@pytest.mark.parametrize("precision", ["float32", "bfloat16"])
def test_sequential_batching_gives_the_stacked_populations_weights(datasets, tmp_path, precision):
    """Seed after seed (train_latent per seed) is a speed choice only: the stacked population's histories
    and weights to float32 rounding in float32, to bfloat16's in bfloat16 (the batched matmuls round
    differently from the single ones)."""
    cfg = config("vae", num_epochs=5, precision=precision)
    seeds = [2, 0]
    stacked = train_latent_population(cfg, datasets["position"], [tmp_path / f"st{s}" for s in seeds], seeds=seeds)
    sequential = train_latent_population(cfg, datasets["position"], [tmp_path / f"sq{s}" for s in seeds],
                                         seeds=seeds, batching="sequential")  # fmt: skip
    for seed, a, b in zip(seeds, stacked, sequential):
        assert b.metadata["seed"] == seed and b.best_checkpoint == tmp_path / f"sq{seed}" / "best.pt"
        float32 = precision == "float32"
        history = FLOAT32_HISTORY if float32 else {"check_exact": False, "rtol": 2e-2, "atol": 5e-3}
        pd.testing.assert_frame_equal(a.history, b.history, **history)
        mine = torch.load(a.last_checkpoint, weights_only=True)["state_dict"]
        theirs = torch.load(b.last_checkpoint, weights_only=True)["state_dict"]
        for key in mine:
            weights = FLOAT32_WEIGHTS if float32 else {"rtol": 0, "atol": 2e-2}
            torch.testing.assert_close(mine[key], theirs[key], **weights)


def test_a_killed_sequential_population_resumes_each_seed_from_its_own_state(datasets, tmp_path):
    """Against an uninterrupted sequential run (the same computations): bit for bit."""
    cfg = config("vae", num_epochs=9)
    seeds = [0, 1]
    reference = train_latent_population(cfg, datasets["position"], [tmp_path / f"ref{s}" for s in seeds], seeds=seeds,
                                        batching="sequential")  # fmt: skip

    outs = [tmp_path / f"run{s}" for s in seeds]
    resume = outs[0] / "resume.pt"
    with pytest.raises(Kill):  # seed 0 done, seed 1 killed after its epoch 6
        train_latent_population(cfg, datasets["position"], outs, seeds=seeds, loggers=[None, KillAt(6)],
                                resume=resume, checkpoint_interval=3, batching="sequential")  # fmt: skip
    from ikrl.latent.population import resume_files

    states = resume_files(resume, outs, "sequential")
    assert states == [outs[0] / "resume.pt", outs[1] / "resume.pt"] and all(p.exists() for p in states)
    infos = []
    resumed = train_latent_population(cfg, datasets["position"], outs, seeds=seeds, resume=resume,
                                      checkpoint_interval=3, on_resume=infos.append, batching="sequential")  # fmt: skip
    assert [info.completed for info in infos] == [6, 6]  # seed 0 from its last state (epoch 6 of 9), seed 1 too
    for a, b in zip(reference, resumed):
        pd.testing.assert_frame_equal(a.history, b.history, check_exact=True)
        for x, y in zip(torch.load(a.best_checkpoint, weights_only=True)["state_dict"].values(),
                        torch.load(b.best_checkpoint, weights_only=True)["state_dict"].values()):  # fmt: skip
            assert torch.equal(x, y)
    with pytest.raises(ValueError, match="batching must be one of"):
        train_latent_population(cfg, datasets["position"], outs, seeds=seeds, batching="parallel")


def test_a_resumed_sequential_population_job_records_each_seeds_resume_in_its_own_run(datasets, tmp_path, monkeypatch):
    """Seed 0 finished and seed 1 killed part-way resume from different epochs: each seed's MLflow run records its
    own (MLflow refuses a param logged twice with two values, which failed the job when they went to the job's run),
    the job's run is tagged resumed, and the job ends with every seed's outputs."""
    from mlflow import MlflowClient

    from ikrl import tracking
    from ikrl.resume import resume_path
    from ikrl.training_jobs import train_latent_job

    monkeypatch.delenv("MLFLOW_TRACKING_URI", raising=False)
    cfg = config("vae", num_epochs=9)
    seeds = [0, 1]
    outs = [tmp_path / f"seed{s}" / "best.pt" for s in seeds]
    histories = [tmp_path / f"seed{s}" / "history.csv" for s in seeds]
    with pytest.raises(Kill):  # seed 0 done (its last state after epoch 6), seed 1 killed at epoch 4 (state: 3)
        train_latent_population(cfg, datasets["position"], [out.parent for out in outs], seeds=seeds,
                                loggers=[None, KillAt(4)], resume=resume_path(outs[0].parent), checkpoint_interval=3,
                                batching="sequential")  # fmt: skip
    project = tmp_path / "project"
    project.mkdir()
    tracking.init_tracking("latent-resume", project)
    with tracking.job_run("latent-resume", project, "train_latent", tags={"snakemake.rule": "train_latent"}) as run:
        train_latent_job(cfg, datasets["position"], seeds, outs=outs, histories=histories, run=run,
                         checkpoint_interval=3, batching="sequential")  # fmt: skip
    client = MlflowClient(tracking.resolve_tracking_uri(project))
    runs = client.search_runs([client.get_experiment_by_name("latent-resume").experiment_id])
    job = next(r for r in runs if "population.seed" not in r.data.tags)
    by_seed = {r.data.tags["population.seed"]: r for r in runs if "population.seed" in r.data.tags}
    assert job.info.status == "FINISHED" and job.data.tags["resumed"] == "true"
    assert {seed: r.data.params["resumed_from_epoch"] for seed, r in by_seed.items()} == {"0": "6", "1": "3"}
    assert all(out.exists() and history.exists() for out, history in zip(outs, histories))


def test_a_resume_state_of_the_other_batching_is_refused_naming_the_setting(datasets, tmp_path):
    """A job whose latent.batching changed between attempts: told which setting resumes the state, nothing lost."""
    cfg = config("vae", num_epochs=6)

    for wrote, now in (("stacked", "sequential"), ("sequential", "stacked")):
        outs = [tmp_path / wrote / "a", tmp_path / wrote / "b"]
        resume = outs[0] / "resume.pt"
        with pytest.raises(Kill):
            train_latent_population(cfg, datasets["position"], outs, seeds=[0, 1], loggers=[KillAt(4), None],
                                    resume=resume, checkpoint_interval=2, batching=wrote)  # fmt: skip
        state = resume.read_bytes()
        with pytest.raises(
            ValueError, match=f"latent.batching: {wrote}.*trains {now}: rerun with latent.batching: {wrote}"
        ):
            train_latent_population(cfg, datasets["position"], outs, seeds=[0, 1], resume=resume,
                                    checkpoint_interval=2, batching=now)  # fmt: skip
        assert resume.read_bytes() == state  # the state is kept for the rerun


def test_bad_populations_are_refused_before_training(datasets, tmp_path):
    cfg = config("vae")
    with pytest.raises(ValueError, match=r"repeated: \[1\]"):
        train_latent_population(cfg, datasets["position"], [tmp_path / "a", tmp_path / "b"], seeds=[1, 1])
    with pytest.raises(ValueError, match="1 entries for 2 seeds"):
        train_latent_population(cfg, datasets["position"], [tmp_path / "a"], seeds=[1, 2])
    with pytest.raises(ValueError, match="must differ"):
        train_latent_population(cfg, datasets["position"], [tmp_path / "a", tmp_path / "a"], seeds=[1, 2])
    assert not list(tmp_path.iterdir())


def test_bfloat16_precision_trains_with_float32_weights(datasets, tmp_path):
    cfg = config("vae", precision="bfloat16")
    (result,) = train_latent_population(cfg, datasets["position"], [tmp_path / "bf16"], seeds=[0])
    model, metadata = load_latent_model(result.best_checkpoint)
    assert metadata["config"]["precision"] == "bfloat16"
    assert all(p.dtype == torch.float32 for p in model.parameters())
    assert result.history["val_loss"].notna().all()
    with pytest.raises(ValueError, match="precision"):
        LatentConfig.thesis("vae", 3, latent_dim=2, precision="float16")


def test_cli_trains_a_latent_population(datasets, tmp_path, monkeypatch):
    from ikrl.cli import main

    monkeypatch.chdir(tmp_path)
    hyper = '{"num_epochs": 3, "batch_size": 64, "val_interval": 1, "encoder_hidden": [8], "decoder_hidden": [8]}'
    assert main(["train-latent", "--kind", "vae", "--n-joints", "3", "--latent-dim", "2", "--loss", "distance",
                 "--seeds", "0", "2", "--dataset", str(datasets["position"]), "--hyperparameters", hyper,
                 "--history", "s{seed}/history.csv", "--out", "s{seed}/best.pt"]) == 0  # fmt: skip
    assert main(["train-latent", "--kind", "vae", "--n-joints", "3", "--latent-dim", "2", "--loss", "distance",
                 "--seeds", "0", "2", "--dataset", str(datasets["position"]), "--hyperparameters", hyper,
                 "--history", "q{seed}/history.csv", "--out", "q{seed}/best.pt", "--checkpoint-interval", "1",
                 "--batching", "sequential"]) == 0  # fmt: skip
    for seed in (0, 2):
        history = pd.read_csv(tmp_path / f"s{seed}/history.csv")
        assert history["seed"].unique().tolist() == [seed]
        assert load_latent_model(tmp_path / f"s{seed}/best.pt")[1]["seed"] == seed
        assert (tmp_path / f"s{seed}/last.pt").exists()
        pd.testing.assert_frame_equal(history, pd.read_csv(tmp_path / f"q{seed}/history.csv"))
        assert not (tmp_path / f"q{seed}/resume.pt").exists()  # every seed's resume state removed at the end


def test_a_resume_state_of_another_kind_says_what_it_found(tmp_path):
    from ikrl.resume import load_state

    path = tmp_path / "resume.pt"
    torch.save({"format": "ikrl.sac.resume", "format_version": 1}, path)
    with pytest.raises(
        ValueError, match=r"resume.pt is not a resume state of this job \(its format is 'ikrl.sac.resume'\)"
    ):
        load_state(path, "ikrl.latent.resume", 1)
    torch.save([1, 2], path)
    with pytest.raises(ValueError, match=r"no format 'ikrl.latent.resume' marker"):
        load_state(path, "ikrl.latent.resume", 1)
