"""Bad input refused at the door: every ``ikrl`` subcommand, one table of cases.

Each case runs the command in an empty working directory (plus a directory ``adir`` and a file
``afile`` to aim outputs at) and must: exit 2, end in one line that names the problem, print no
traceback, and write nothing. Training commands get a budget of hours (``n_episodes`` 10^6,
``num_epochs`` 10^6), so a refusal that returns at all came before the training.
"""

from __future__ import annotations

import json
import shutil
import time
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
import torch

from ikrl.cli import main

HOURS_OF_SAC = json.dumps({"n_episodes": 1_000_000, "start_buffer_size": 10})
HOURS_OF_LATENT = json.dumps({"num_epochs": 1_000_000, "batch_size": 32})


def _run(argv: list[str]) -> int:
    try:
        return main(argv)
    except SystemExit as exit:  # argparse's own refusals
        return int(exit.code)


@pytest.fixture(scope="module")
def made(tmp_path_factory) -> Path:
    """Files the cases read: a policy (N = 2), its evaluation, datasets and latent models on arms
    of segment length 1 and 2, and evaluation files doctored into impossible ones."""
    root = tmp_path_factory.mktemp("made")
    sac = json.dumps({"n_episodes": 2, "start_buffer_size": 10})
    assert main(["train-sac", "--variant", "baseline", "--n-joints", "2", "--seed", "0", "--hyperparameters", sac,
                 "--n-time-steps", "20", "--history", str(root / "h.csv"), "--out", str(root / "policy.pt")]) == 0  # fmt: skip
    assert main(["evaluate-policy", "--checkpoint", str(root / "policy.pt"), "--variant", "baseline", "--n-joints", "2",
                 "--seed", "0", "--grid-size", "3", "--out", str(root / "ev.csv")]) == 0  # fmt: skip
    for name, length in (("d", "1.0"), ("d2", "2.0")):
        assert main(["make-dataset", "--n-joints", "2", "--seed", "0", "--train", "64", "--val", "32", "--test", "16",
                     "--segment-length", length, "--out", str(root / f"{name}.npz")]) == 0  # fmt: skip
        assert main(["train-latent", "--kind", "vae", "--n-joints", "2", "--latent-dim", "2", "--loss", "distance",
                     "--seed", "0", "--dataset", str(root / f"{name}.npz"), "--hyperparameters",
                     json.dumps({"num_epochs": 2, "batch_size": 32, "val_interval": 1}),
                     "--history", str(root / f"{name}_lh.csv"), "--out", str(root / f"{name}_vae" / "best.pt")]) == 0  # fmt: skip
    with np.load(root / "d.npz", allow_pickle=False) as npz:  # metadata that contradicts the arrays
        arrays = dict(npz)
    metadata = json.loads(str(arrays["metadata"][()]))
    arrays["metadata"] = np.array(json.dumps({**metadata, "segment_lengths": [2.0, 2.0]}))
    np.savez(root / "d_lies.npz", **arrays)
    # a checkpoint from before checkpoints recorded their variant
    unnamed = torch.load(root / "policy.pt", weights_only=True)
    unnamed.pop("variant")
    torch.save(unnamed, root / "unnamed.pt")
    # metadata whose test split is empty (make-dataset refuses --test 0; a dataset made otherwise may say so)
    sizes = metadata["sizes"]
    keep = sizes["train"] + sizes["val"]
    trimmed = {name: value[:keep] for name, value in arrays.items() if name != "metadata"}
    trimmed["metadata"] = np.array(json.dumps({**metadata, "sizes": {**sizes, "test": 0}}))
    np.savez(root / "d_no_test.npz", **trimmed)
    evaluation = pd.read_csv(root / "ev.csv")
    doctored = {
        "negative": evaluation.assign(min_distance=-0.5),
        "nan": evaluation.assign(final_distance=np.nan),
        "fractional_steps": evaluation.assign(steps=3.5),
        "as_solver": evaluation.assign(variant="ccd"),
        "wrong_radius": evaluation.assign(n_joints=5),
        "unprovenanced": evaluation.drop(columns=["source", "segment_length", "epsilon", "n_time_steps"]),
        "unknown_variant": evaluation.assign(variant="baseline_v2"),
    }
    for name, frame in doctored.items():
        frame.to_csv(root / f"ev_{name}.csv", index=False)
    assert main(["evaluate-policy", "--checkpoint", str(root / "policy.pt"), "--variant", "baseline", "--n-joints", "2",
                 "--seed", "1", "--grid-size", "4", "--out", str(root / "ev_grid4.csv")]) == 0  # fmt: skip
    # origin: a policy of 6 episodes, evaluated as seed 1 of the same config as ev.csv's and of another config
    six = json.dumps({"n_episodes": 6, "start_buffer_size": 10})
    assert main(["train-sac", "--variant", "baseline", "--n-joints", "2", "--seed", "1", "--hyperparameters", six,
                 "--n-time-steps", "20", "--history", str(root / "h6.csv"), "--out", str(root / "policy6.pt")]) == 0  # fmt: skip
    for name, config in (("ev_six_episodes", []), ("ev_other_config", ["--config-name", "six"])):
        assert main(["evaluate-policy", "--checkpoint", str(root / "policy6.pt"), "--variant", "baseline",
                     "--n-joints", "2", "--seed", "1", "--grid-size", "3", *config,
                     "--out", str(root / f"{name}.csv")]) == 0  # fmt: skip
    from ikrl.evaluate import ORIGIN

    evaluation.drop(columns=list(ORIGIN)).to_csv(root / "ev_unoriginated.csv", index=False)
    evaluation.assign(seed=1).to_csv(root / "ev_same_checkpoint.csv", index=False)
    text = (root / "ev.csv").read_text()
    (root / "ev_cut.csv").write_text(text[:-3])  # cut inside the last row's last number
    # ten seeds whose mean closest distances are skewed: at a confidence of 0.02 their interval misses the mean
    for seed, distance in enumerate([1.01, 0.66, 6.97, 4.53, 0.02, 0.06, 0.77, 0.53, 1.38, 1.39]):
        evaluation.assign(seed=seed, solved=False, steps=400, min_distance=distance, final_distance=distance,
                          checkpoint_sha256=f"{seed:064x}").to_csv(root / f"ev_skewed_{seed}.csv", index=False)  # fmt: skip
    # training histories cut short: inside the last row, a row lost
    lines = (root / "h6.csv").read_text().splitlines(keepends=True)
    (root / "h6_cut.csv").write_text("".join(lines)[: -len(lines[-1]) // 2])
    (root / "h6_gap.csv").write_text("".join(lines[:3] + lines[4:]))
    # checkpoints of diverged runs: one NaN weight each
    policy = torch.load(root / "policy.pt", weights_only=True)
    policy["state"]["actor"]["policy.net.layers.1.bias"][5] = float("nan")
    torch.save(policy, root / "policy_nan.pt")
    # a job's two seeds, the second diverged: the first seed's evaluation must not be left
    shutil.copyfile(root / "policy.pt", root / "pair0.pt")
    shutil.copyfile(root / "policy_nan.pt", root / "pair1.pt")
    latent = torch.load(root / "d_vae" / "best.pt", weights_only=True)
    name = next(iter(latent["state_dict"]))
    latent["state_dict"][name].view(-1)[0] = float("inf")
    (root / "vae_nan").mkdir()
    torch.save(latent, root / "vae_nan" / "best.pt")
    # an output directory holding directories where a training job keeps files of its own
    for name in ("resume.pt", "resume.progress.json", "last.pt"):
        (root / f"beside_{name}" / name).mkdir(parents=True)
    # per-seed rows of a results archive: latent_4 has one seed at N = 5
    pd.DataFrame(
        {"variant": ["baseline"] * 4 + ["latent_4"] * 3, "n_joints": [2, 2, 5, 5, 2, 2, 5], "seed": [0, 1, 0, 1, 0, 1, 0],
         "solved_ratio": [0.5, 0.6, 0.4, 0.3, 0.9, 1.0, 0.8]}
    ).to_csv(root / "per_seed.csv", index=False)  # fmt: skip
    (root / "per_seed_cut.csv").write_text((root / "per_seed.csv").read_text()[:-3])  # its last 0.8 read as 0
    return root


COMPARE = ["compare", "--per-seed", "{made}/per_seed.csv"]
SAC_RUN = ["train-sac", "--variant", "baseline", "--n-joints", "2", "--seed", "0"]
SAC = [*SAC_RUN, "--hyperparameters", HOURS_OF_SAC]
EVAL = ["evaluate-policy", "--checkpoint", "{made}/policy.pt", "--variant", "baseline", "--n-joints", "2", "--seed", "0",
        "--grid-size", "3"]  # fmt: skip
EVAL_TWO_SEEDS = ["evaluate-policy", "--checkpoint", "{made}/pair{seed}.pt", "--variant", "baseline", "--n-joints",
                  "2", "--seeds", "0", "1", "--grid-size", "3"]  # fmt: skip
LATENT = ["train-latent", "--kind", "vae", "--n-joints", "2", "--latent-dim", "2", "--loss", "distance", "--seed", "0",
          "--hyperparameters", HOURS_OF_LATENT]  # fmt: skip
TABLE = ["table-6-1", "--config-name", "x", "--n-resamples", "100"]


def table(*evaluations: str, named: str) -> tuple[list[str], str]:
    """A table-6-1 case over the made evaluation files ``evaluations`` (names under the fixture's folder)."""
    return [*TABLE, "--evaluations", *(f"{{made}}/{name}" for name in evaluations), "--out", "t.csv"], named


CASES = {
    # robustness: the checkpoints it reads, checked before any roll-out
    "robustness-missing-checkpoint": (
        ["robustness", "--checkpoints", "{made}/policy.pt", "nope.pt", "--out", "r.csv"],
        "--checkpoints: no such file: nope.pt",
    ),
    "robustness-unnamed-checkpoint": (
        ["robustness", "--checkpoints", "{made}/unnamed.pt", "--out", "r.csv"],
        "unnamed.pt records no variant",
    ),
    "robustness-other-arm": (
        ["robustness", "--checkpoints", "{made}/policy.pt", "--segment-length", "2.0", "--out", "r.csv"],
        "trained on an arm with segment length 1.0, not 2.0",
    ),
    # train-sac: outputs, flags, files it reads
    "sac-out-is-a-directory": ([*SAC, "--history", "h.csv", "--out", "adir"], "--out: adir is a directory"),
    "sac-out-under-a-file": ([*SAC, "--history", "h.csv", "--out", "afile/policy.pt"], "afile is a file"),
    "sac-history-is-a-directory": ([*SAC, "--history", "adir", "--out", "p.pt"], "--history: adir is a directory"),
    "sac-history-is-the-out": ([*SAC, "--history", "p.pt", "--out", "p.pt"], "--history and --out both name p.pt"),
    "sac-bad-json": (
        [*SAC_RUN, "--hyperparameters", '{"n_episodes": 2,', "--history", "h.csv", "--out", "p.pt"],
        "--hyperparameters: not valid JSON",
    ),
    "sac-unknown-key": (
        [*SAC_RUN, "--hyperparameters", '{"n_episode": 2}', "--history", "h.csv", "--out", "p.pt"],
        "unknown SACConfig keys ['n_episode']",
    ),
    "sac-zero-joints": (
        [*SAC[:4], "0", *SAC[5:], "--history", "h.csv", "--out", "p.pt"],
        "argument --n-joints: must be an integer >= 1",
    ),
    "sac-negative-seed": (
        [*SAC[:6], "-1", *SAC[7:], "--history", "h.csv", "--out", "p.pt"],
        "argument --seed: must be an integer >= 0",
    ),
    "sac-negative-interval": (
        [*SAC, "--checkpoint-interval", "-3", "--history", "h.csv", "--out", "p.pt"],
        "argument --checkpoint-interval: must be an integer >= 0",
    ),
    "sac-unknown-variant": (
        [
            "train-sac",
            "--variant",
            "baseline_v2",
            "--n-joints",
            "2",
            "--seed",
            "0",
            "--history",
            "h.csv",
            "--out",
            "p.pt",
        ],
        "argument --variant: invalid choice: 'baseline_v2'",
    ),
    "sac-missing-latent-model": (
        [
            "train-sac",
            "--variant",
            "latent_2",
            *SAC[3:],
            "--latent-checkpoint",
            "{made}/none.pt",
            "--history",
            "h.csv",
            "--out",
            "p.pt",
        ],
        "--latent-checkpoint: no such file",
    ),
    "sac-latent-model-of-another-arm": (
        [
            "train-sac",
            "--variant",
            "latent_2",
            *SAC[3:],
            "--latent-checkpoint",
            "{made}/d2_vae/best.pt",
            "--history",
            "h.csv",
            "--out",
            "p.pt",
        ],
        "trained on an arm with segment lengths [2.0, 2.0]",
    ),
    "sac-latent-model-for-the-baseline": (
        [*SAC, "--latent-checkpoint", "{made}/d_vae/best.pt", "--history", "h.csv", "--out", "p.pt"],
        "uses no latent model",
    ),
    "sac-latent-model-with-nan-weights": (
        [
            "train-sac",
            "--variant",
            "latent_2",
            *SAC[3:],
            "--latent-checkpoint",
            "{made}/vae_nan/best.pt",
            "--history",
            "h.csv",
            "--out",
            "p.pt",
        ],
        "vae_nan/best.pt: checkpoint holds non-finite weights: state_dict.",
    ),
    "sac-resume-state-is-a-directory": (
        [*SAC, "--checkpoint-interval", "1", "--history", "h.csv", "--out", "{made}/beside_resume.pt/p.pt"],
        "beside_resume.pt/resume.pt is a directory, but the job keeps its file resume.pt there",
    ),
    "sac-resume-progress-is-a-directory": (
        [*SAC, "--history", "h.csv", "--out", "{made}/beside_resume.progress.json/p.pt"],
        "resume.progress.json is a directory, but the job keeps its file resume.progress.json there",
    ),
    "sac-population-without-template": (
        [
            "train-sac",
            "--variant",
            "baseline",
            "--n-joints",
            "2",
            "--seeds",
            "0",
            "1",
            "--hyperparameters",
            HOURS_OF_SAC,
            "--history",
            "h{seed}.csv",
            "--out",
            "p.pt",
        ],
        "--out 'p.pt' needs a {seed} placeholder",
    ),
    # evaluate-policy
    "eval-checkpoint-is-a-directory": (
        [*EVAL[:2], "adir", *EVAL[3:], "--out", "e.csv"],
        "--checkpoint: adir is a directory",
    ),
    "eval-missing-checkpoint": (
        [*EVAL[:2], "none.pt", *EVAL[3:], "--out", "e.csv"],
        "--checkpoint: no such file: none.pt",
    ),
    "eval-checkpoint-with-nan-weights": (  # not "action must be finite" once the policy acts
        [*EVAL[:2], "{made}/policy_nan.pt", *EVAL[3:], "--out", "e.csv"],
        "policy_nan.pt holds non-finite weights: state.actor.policy.net.layers.1.bias has 1 NaN/inf of its 128",
    ),
    "evaluate-two-seeds-the-second-diverged": (
        [*EVAL_TWO_SEEDS, "--out", "e{seed}.csv", "--visited-angles", "a{seed}.csv", "--trajectory", "t{seed}.csv"],
        "pair1.pt holds non-finite weights",
    ),
    "eval-out-is-a-directory": ([*EVAL, "--out", "adir"], "--out: adir is a directory"),
    "eval-out-is-the-checkpoint": ([*EVAL, "--out", "{made}/policy.pt"], "is also the input --checkpoint"),
    "eval-trajectory-under-a-file": (
        [*EVAL, "--out", "e.csv", "--trajectory", "afile/t.csv"],
        "--trajectory: cannot write",
    ),
    "eval-unknown-variant": (
        [*EVAL[:4], "nonsense", *EVAL[5:], "--out", "e.csv"],
        "argument --variant: invalid choice",
    ),
    "eval-solver-as-variant": (
        [*EVAL[:4], "ccd", *EVAL[5:], "--out", "e.csv"],
        "argument --variant: invalid choice: 'ccd'",
    ),
    "eval-another-variant": (
        [*EVAL[:4], "baseline_her", *EVAL[5:], "--out", "e.csv"],
        "was trained as SAC variant 'baseline', not 'baseline_her'",
    ),
    "eval-another-actor": (
        [*EVAL[:4], "latent_4", *EVAL[5:], "--out", "e.csv"],
        "trained as SAC variant 'baseline', not 'latent_4'",
    ),
    "eval-another-arm": (
        [*EVAL, "--segment-length", "3", "--out", "e.csv"],
        "trained on an arm with segment length 1.0, not 3.0",
    ),
    "eval-another-n": ([*EVAL[:6], "3", *EVAL[7:], "--out", "e.csv"], "is for N = 2 joints, but N = 3"),
    "eval-zero-grid": ([*EVAL[:-1], "0", "--out", "e.csv"], "argument --grid-size: must be an integer >= 1"),
    "eval-negative-epsilon": (
        [*EVAL, "--epsilon", "-0.1", "--out", "e.csv"],
        "argument --epsilon: must be a finite number",
    ),
    # make-dataset, train-latent
    "dataset-out-is-a-directory": (
        ["make-dataset", "--n-joints", "2", "--seed", "0", "--train", "8", "--out", "adir"],
        "--out: adir is a directory",
    ),
    "dataset-empty-split": (
        ["make-dataset", "--n-joints", "2", "--seed", "0", "--train", "0", "--out", "d.npz"],
        "argument --train: must be an integer >= 1",
    ),
    "dataset-zero-std": (
        ["make-dataset", "--n-joints", "2", "--seed", "0", "--std", "0", "--out", "d.npz"],
        "argument --std: must be a finite number in (0.0, inf)",
    ),
    "dataset-beyond-memory": (  # not a MemoryError traceback from the first allocation
        ["make-dataset", "--n-joints", "2", "--seed", "0", "--train", "1000000000000", "--out", "d.npz"],
        "--train 1000000000000 (with --val 2000, --test 1000): 1000000003000 samples at N = 2 need about 349 TiB",
    ),
    "latent-resume-state-is-a-directory": (
        [
            *LATENT,
            "--checkpoint-interval",
            "1",
            "--dataset",
            "{made}/d.npz",
            "--history",
            "h.csv",
            "--out",
            "{made}/beside_resume.pt/best.pt",
        ],
        "beside_resume.pt/resume.pt is a directory, but the job keeps its file resume.pt there",
    ),
    "latent-last-checkpoint-is-a-directory": (
        [*LATENT, "--dataset", "{made}/d.npz", "--history", "h.csv", "--out", "{made}/beside_last.pt/best.pt"],
        "beside_last.pt/last.pt is a directory, but the job keeps its file last.pt there",
    ),
    "latent-dataset-is-a-directory": (
        [*LATENT, "--dataset", "adir", "--history", "h.csv", "--out", "m/best.pt"],
        "--dataset: adir is a directory",
    ),
    "latent-history-is-a-directory": (
        [*LATENT, "--dataset", "{made}/d.npz", "--history", "adir", "--out", "m/best.pt"],
        "--history: adir is a directory",
    ),
    "latent-dataset-of-another-n": (
        [*LATENT[:4], "3", *LATENT[5:], "--dataset", "{made}/d.npz", "--history", "h.csv", "--out", "m/best.pt"],
        "dataset has n_joints=2, expected n_joints=3",
    ),
    "latent-dataset-contradicts-its-metadata": (
        [*LATENT, "--dataset", "{made}/d_lies.npz", "--history", "h.csv", "--out", "m/best.pt"],
        "the arrays are not of the arm the metadata names",
    ),
    "latent-dataset-without-a-test-split": (  # Table 5.1 reported its model's test_loss as None
        [*LATENT, "--dataset", "{made}/d_no_test.npz", "--history", "h.csv", "--out", "m/best.pt"],
        "d_no_test.npz: the dataset has no test (Table 5.1 reports each model's test loss) split",
    ),
    "latent-bad-json": (
        [*LATENT[:-1], "{", "--dataset", "{made}/d.npz", "--history", "h.csv", "--out", "m/best.pt"],
        "--hyperparameters: not valid JSON",
    ),
    # tables and the classical solvers
    "table-zero-resamples": (
        [*TABLE[:-1], "0", "--evaluations", "{made}/ev.csv", "--out", "t.csv"],
        "argument --n-resamples: must be an integer >= 100",
    ),
    "table-one-resample": (  # its "interval" would be a point that need not contain the mean
        [*TABLE[:-1], "1", "--evaluations", "{made}/ev.csv", "--out", "t.csv"],
        "argument --n-resamples: must be an integer >= 100",
    ),
    "table-confidence-above-one": (
        [*TABLE, "--confidence", "1.5", "--evaluations", "{made}/ev.csv", "--out", "t.csv"],
        "argument --confidence: must be a finite number in (0.0, 1.0)",
    ),
    "table-evaluation-is-a-directory": (
        [*TABLE, "--evaluations", "adir", "--out", "t.csv"],
        "--evaluations: adir is a directory",
    ),
    "table-negative-distance": table("ev_negative.csv", named="'min_distance' column holds a negative value"),
    "table-nan-distance": table("ev_nan.csv", named="empty values in columns ['final_distance']"),
    "table-fractional-steps": table("ev_fractional_steps.csv", named="'steps' column holds a non-integer"),
    "table-policy-as-solver-row": table("ev_as_solver.csv", named="variant 'ccd' is not a registered policy"),
    "table-unknown-variant": table("ev_unknown_variant.csv", named="variant 'baseline_v2' is not a registered policy"),
    "table-radius-not-the-reach": table("ev_wrong_radius.csv", named="grid's radius 2.0 is not the reach 5 of N = 5"),
    "table-file-without-provenance": table("ev_unprovenanced.csv", named="missing the provenance columns"),
    "table-grids-differ": table("ev.csv", "ev_grid4.csv", named="different tasks or grids (grid: 3 x 3 vs 4 x 4)"),
    # origin: two configs' evaluations (2 and 6 episodes) were one row of 2 seeds
    "table-configs-differ": table(
        "ev.csv",
        "ev_other_config.csv",
        named="ev_other_config.csv were made for different configs (config_name: 'unnamed' vs 'six')",
    ),
    "table-budgets-differ-in-a-row": table(
        "ev.csv",
        "ev_six_episodes.csv",
        named="ev_six_episodes.csv of baseline N = 2 were trained to different budgets (training_budget: "
        "'2 episodes' vs '6 episodes')",
    ),
    "table-one-checkpoint-as-two-seeds": table(
        "ev.csv", "ev_same_checkpoint.csv", named="evaluate the same checkpoint"
    ),
    "table-file-without-origin": table(
        "ev_unoriginated.csv", named="missing the origin columns ['config_name', 'checkpoint_sha256', "
    ),
    "table-file-cut-inside-its-last-row": table(
        "ev_cut.csv",
        named="ev_cut.csv is unreadable or incomplete: its last line has no newline at its end: the file was cut short",
    ),
    "table-interval-excludes-its-mean": (
        [
            *TABLE[:-1],
            "1000",
            "--confidence",
            "0.02",
            "--evaluations",
            *(f"{{made}}/ev_skewed_{seed}.csv" for seed in range(10)),
            "--out",
            "t.csv",
        ],
        "baseline N = 2, min_distance: the 0.02 bootstrap interval [1.654",
    ),
    "table-5-2-history-cut-mid-row": (
        ["table-5-2", "--config-name", "x", "--histories", "{made}/h.csv", "{made}/h6_cut.csv", "--out", "t.csv"],
        "h6_cut.csv is unreadable or incomplete: its last line has no newline at its end",
    ),
    "table-5-2-history-lost-a-row": (
        ["table-5-2", "--config-name", "x", "--histories", "{made}/h6_gap.csv", "--out", "t.csv"],
        "h6_gap.csv is incomplete: its 5 rows disagree with its episode count (episodes 1 to 6",
    ),
    "table-5-2-one-resample": (
        ["table-5-2", "--config-name", "x", "--n-resamples", "1", "--histories", "{made}/h.csv", "--out", "t.csv"],
        "argument --n-resamples: must be an integer >= 100",
    ),
    "eval-empty-config-name": ([*EVAL, "--config-name", " ", "--out", "e.csv"], "--config-name must not be empty"),
    "table-5-2-history-is-a-directory": (
        ["table-5-2", "--config-name", "x", "--histories", "adir", "--out", "t.csv"],
        "--histories: adir is a directory",
    ),
    "figure-out-is-a-directory": (
        ["figure", "min-distance", "--evaluations", "{made}/ev.csv", "--out", "adir"],
        "--out: adir is a directory",
    ),
    "figure-missing-input": (
        ["figure", "solved-ratio", "--table", "none.csv", "--out", "f.png"],
        "--table: no such file: none.csv",
    ),
    "solve-grid-zero-budget": (
        ["solve-grid", "--solver", "ccd", "--n-joints", "2", "--budget-factor", "0", "--out", "g.csv"],
        "argument --budget-factor: must be an integer >= 1",
    ),
    "ccd-runtime-no-targets": (
        ["ccd-runtime", "--n-joints", "2", "--n-targets", "0", "--out", "r.csv"],
        "argument --n-targets: must be an integer >= 1",
    ),
    "cleanup-outside-a-project": (["mlflow-cleanup"], "nothing to clean up: No MLflow database at"),
    # a --configfile Snakemake itself cannot read fails inside Snakemake (a traceback): check-config names it
    "check-config-of-a-directory": (["check-config", "adir"], "config file adir: Is a directory"),
    "check-config-of-no-file": (["check-config", "none.yaml"], "config file none.yaml: No such file or directory"),
    "check-config-of-a-list": (["check-config", "afile"], "config file afile: not a mapping of keys at its top level"),
    "compare-pair-without-baseline": (
        [*COMPARE, "--pairs", "latent_4", "--out", "c.csv"],
        "--pairs: 'latent_4' is not VARIANT:BASELINE",
    ),
    "compare-one-seed-at-an-n": (
        [*COMPARE, "--pairs", "latent_4:baseline", "--across-n", "a.csv", "--out", "c.csv"],
        "per_seed.csv: latent_4 against baseline at N = 5: the variant has 1 seed(s)",
    ),
    "compare-variant-without-rows": (
        [*COMPARE, "--pairs", "latent_8:baseline", "--out", "c.csv"],
        "latent_8 has no per-seed rows",
    ),
    "compare-unknown-metric": (
        [*COMPARE, "--pairs", "latent_4:baseline", "--metric", "episodes", "--out", "c.csv"],
        "unknown metric 'episodes'; one of solved_ratio, min_distance",
    ),
    "compare-a-history-as-per-seed-rows": (
        ["compare", "--per-seed", "{made}/h.csv", "--pairs", "latent_4:baseline", "--out", "c.csv"],
        "h.csv: per-seed rows lack the column(s) solved_ratio",
    ),
    # held-out trials: a place nothing can be created in, a grid beyond memory, repeated inputs, flags' ranges
    "sac-out-where-no-file-can-be-created": (  # os.access says yes to root in /proc; the write would fail at the end
        [*SAC, "--history", "h.csv", "--out", "/proc/p.pt"],
        "--out: cannot write /proc/p.pt: ",
    ),
    "sac-learning-curve-not-json": (
        [*SAC, "--learning-curve", "every=100", "--history", "h.csv", "--out", "p.pt"],
        "train-sac: error: --learning-curve: not valid JSON",  # the flag named once
    ),
    "eval-grid-beyond-memory": (  # not numpy's MemoryError traceback
        [*EVAL[:-1], "200000", "--out", "e.csv"],
        "--grid-size 200000: its 40000000000 targets at N = 2 need at least 5.24 TiB of memory",
    ),
    "solver-grid-beyond-memory": (
        ["evaluate-solver", "--solver", "ccd", "--n-joints", "2", "--grid-size", "100000", "--out", "e.csv"],
        "--grid-size 100000: its 10000000000 targets at N = 2 need at least",
    ),
    "ccd-runtime-repeated-n": (
        ["ccd-runtime", "--n-joints", "2", "5", "2", "--n-targets", "3", "--out", "r.csv"],
        "--n-joints repeats N = [2]: each N is timed once",
    ),
    "table-5-2-one-history-twice": (  # n_seeds 2 of one run
        ["table-5-2", "--config-name", "x", "--histories", "{made}/h.csv", "{made}/h.csv", "--out", "t.csv"],
        "h.csv are of the same run (variant baseline, n_joints 2, seed 0); each run counts once",
    ),
    "figure-negative-seed": (
        ["figure", "ccd-angle-pairs", "--seed", "-5", "--out", "f.png"],
        "argument --seed: must be an integer >= 0, got -5",
    ),
    "figure-without-its-groups": (  # drew an empty figure
        ["figure", "training-curves", "--out", "f.png"],
        "figure training-curves needs groups",
    ),
    "figure-min-distance-of-two-configs": (  # averaged as two seeds
        ["figure", "min-distance", "--evaluations", "{made}/ev.csv", "{made}/ev_other_config.csv", "--out", "f.png"],
        "were made for different configs (config_name: 'unnamed' vs 'six')",
    ),
    "figure-steps-needed-one-file-twice": (
        ["figure", "steps-needed", "--evaluations", "{made}/ev.csv", "{made}/ev.csv", "--out", "f.png"],
        "several evaluation files for the same run",
    ),
    "check-config-of-binary-bytes": (["check-config", "{made}/policy.pt"], "policy.pt: not UTF-8 text"),
    "compare-per-seed-cut-in-its-last-row": (
        ["compare", "--per-seed", "{made}/per_seed_cut.csv", "--pairs", "latent_4:baseline", "--out", "c.csv"],
        "per_seed_cut.csv is unreadable or incomplete: its last line has no newline at its end",
    ),
    "compare-no-per-seed-file": (
        ["compare", "--per-seed", "none.csv", "--pairs", "latent_4:baseline", "--out", "c.csv"],
        "--per-seed: no such file: none.csv",
    ),
    "solver-out-under-a-file": (
        ["evaluate-solver", "--solver", "ccd", "--n-joints", "2", "--grid-size", "3", "--out", "afile/x/e.csv"],
        "afile is a file",
    ),
    "job-times-of-no-folder": (["job-times", "none"], "benchmark folder none: no such folder"),
    "job-times-of-a-file": (["job-times", "afile"], "benchmark folder afile: a file, not a folder"),
    "job-times-of-a-folder-without-benchmarks": (["job-times", "adir"], "no benchmark files under adir"),
}


@pytest.mark.parametrize("argv, named", list(CASES.values()), ids=list(CASES))
def test_bad_input_is_refused_with_one_line_and_nothing_written(argv, named, made, tmp_path, monkeypatch, capsys):
    monkeypatch.chdir(tmp_path)
    (tmp_path / "adir").mkdir()
    (tmp_path / "afile").write_text("a file\n")
    before = sorted(p.relative_to(tmp_path) for p in tmp_path.rglob("*"))
    capsys.readouterr()
    start = time.perf_counter()
    code = _run([arg.replace("{made}", str(made)) for arg in argv])
    elapsed = time.perf_counter() - start
    err = capsys.readouterr().err
    assert code == 2, err
    assert "Traceback" not in err
    last = err.strip().splitlines()[-1]
    assert named in last, err
    assert last.startswith("ikrl ")  # "ikrl <command>: error: ..." (argparse: "usage: ..." first)
    assert sorted(p.relative_to(tmp_path) for p in tmp_path.rglob("*")) == before
    assert elapsed < 60, f"refused after {elapsed:.0f} s: after some work, not before it"


def test_a_table_whose_figure_fails_leaves_neither_table_nor_markdown(made, tmp_path, monkeypatch, capsys):
    """table-6-1's three outputs are one job's: the figure's failure (a full disk, here made up) after the CSV
    and the Markdown were written leaves none of them."""
    from ikrl import figures

    def full_disk(*args, **kwargs):
        raise ValueError("cannot write s.png: No space left on device")

    monkeypatch.setattr(figures, "solved_ratio_summary", full_disk)
    monkeypatch.chdir(tmp_path)
    argv = [*table("ev.csv", named="")[0], "--markdown", "t.md", "--summary-figure", "s.png"]
    assert _run([arg.replace("{made}", str(made)) for arg in argv]) == 2
    assert "No space left on device" in capsys.readouterr().err.strip().splitlines()[-1]
    assert sorted(p.name for p in tmp_path.iterdir()) == []


def test_a_checkpoint_records_its_variant(made):
    from ikrl.sac.checkpoint import load_checkpoint

    assert load_checkpoint(made / "policy.pt").metadata["variant"] == "baseline"
    evaluation = pd.read_csv(made / "ev.csv")
    assert evaluation[["source", "segment_length", "epsilon", "n_time_steps"]].drop_duplicates().to_dict("records") == [
        {"source": "policy", "segment_length": 1.0, "epsilon": 0.1, "n_time_steps": 400}
    ]


def test_robustness_writes_a_row_per_checkpoint_and_setting_named_by_the_checkpoint(made, tmp_path):
    from ikrl.evaluate import ROBUSTNESS_SETTINGS

    out = tmp_path / "robustness.csv"
    assert main(["robustness", "--checkpoints", str(made / "policy.pt"), "--grid-size", "3", "--out", str(out)]) == 0
    table = pd.read_csv(out)
    assert table[["variant", "n_joints", "seed"]].drop_duplicates().to_dict("records") == [
        {"variant": "baseline", "n_joints": 2, "seed": 0}
    ]
    assert list(table["setting"]) == list(ROBUSTNESS_SETTINGS)
    # its grid row is the policy's Table 6.1 evaluation (made with --grid-size 3)
    evaluation = pd.read_csv(made / "ev.csv")
    assert table.loc[0, "solved_ratio"] == pytest.approx(evaluation["solved"].mean())


def test_an_evaluation_records_its_origin(made):
    """The config it was made for, its checkpoint's content hash, the budget the checkpoint's config set and
    what it reached (ikrl.evaluate.ORIGIN)."""
    from ikrl.evaluate import ORIGIN, file_sha256
    from ikrl.sac.checkpoint import load_checkpoint

    metadata = load_checkpoint(made / "policy6.pt").metadata
    assert metadata["episodes_trained"] == 6
    for name, config in (("ev_six_episodes", "unnamed"), ("ev_other_config", "six")):
        origin = pd.read_csv(made / f"{name}.csv")[list(ORIGIN)].drop_duplicates().to_dict("records")
        assert origin == [{"config_name": config, "checkpoint_sha256": file_sha256(made / "policy6.pt"),
                           "training_budget": "6 episodes", "trained_episodes": 6,
                           "trained_env_steps": metadata["env_steps"]}]  # fmt: skip
    assert file_sha256(made / "policy6.pt") != file_sha256(made / "policy.pt")


@pytest.mark.parametrize(
    ("job", "flag", "recorded"),
    [(None, None, "unnamed"), (None, "mine", "mine"), ("thesis", None, "thesis"), ("thesis", "thesis", "thesis")],
)
def test_the_config_name_of_an_evaluation_comes_from_the_job_or_the_flag(job, flag, recorded):
    import argparse

    from ikrl.cli import _evaluation_config_name

    described = None if job is None else json.dumps({"experiment": "e", "config_name": job, "rule": "r"})
    assert _evaluation_config_name(argparse.Namespace(job=described, config_name=flag)) == recorded


def test_a_config_name_that_contradicts_the_job_is_refused():
    import argparse

    from ikrl.cli import _evaluation_config_name

    job = json.dumps({"experiment": "e", "config_name": "thesis", "rule": "evaluate_policy"})
    with pytest.raises(ValueError, match="--config-name 'smoke' contradicts the --job's config_name 'thesis'"):
        _evaluation_config_name(argparse.Namespace(job=job, config_name="smoke"))


def test_commands_run_numpys_blas_on_one_thread(tmp_path, monkeypatch):
    """As torch runs on the trainers' one thread: BLAS threads would wait for cores other jobs hold."""
    import threadpoolctl

    import ikrl.cli

    def blas_threads() -> list[int]:
        return [pool["num_threads"] for pool in threadpoolctl.threadpool_info() if pool["user_api"] == "blas"]

    seen = []
    monkeypatch.setattr(ikrl.cli, "run_command", lambda args: seen.append(blas_threads()))
    config = tmp_path / "c.yaml"
    config.write_text("name: x\n")
    with threadpoolctl.threadpool_limits(2, user_api="blas"):  # as numpy starts on a machine of >= 2 cores
        assert main(["check-config", str(config)]) == 0
        assert blas_threads() == [2] * len(seen[0])  # restored afterwards
    assert seen and seen[0] and set(seen[0]) == {1}


def test_compare_writes_the_per_n_and_across_n_tables(tmp_path):
    # N = 2: 0.9, 1.0 against 0.5, 0.6: difference 0.4, se sqrt(0.005 / 2 + 0.005 / 2), df 2, so the interval
    # 0.4 +- 4.303 * 0.0707 lies above 0; every latent_4 run beats every baseline run: P(X > Y) = 1
    pd.DataFrame(
        {"variant": ["baseline", "baseline", "latent_4", "latent_4"], "n_joints": [2] * 4, "seed": [0, 1, 0, 1],
         "solved_ratio": [0.5, 0.6, 0.9, 1.0]}
    ).to_csv(tmp_path / "per_seed.csv", index=False)  # fmt: skip
    argv = ["compare", "--per-seed", str(tmp_path / "per_seed.csv"), "--pairs", "latent_4:baseline",
            "--n-resamples", "200", "--across-n", str(tmp_path / "across.csv"), "--out", str(tmp_path / "per_n.csv")]  # fmt: skip
    assert main(argv) == 0
    per_n, across = pd.read_csv(tmp_path / "per_n.csv"), pd.read_csv(tmp_path / "across.csv")
    assert per_n["difference"].item() == pytest.approx(0.4)
    assert per_n["verdict"].item() == "helps"
    assert across["probability_of_improvement"].item() == 1.0


def test_check_config_checks_the_merged_files_as_the_workflow_does(tmp_path, monkeypatch, capsys):
    """A config merged onto its base (as ``--configfile BASE OVERLAY``): beyond its YAML, the schema and what the
    schema cannot say, before Snakemake, naming the key (it said "1 config file(s) parse" of any mapping)."""
    root = Path(__file__).resolve().parents[1]
    monkeypatch.chdir(root)
    overlays = {
        "grid.yaml": ("evaluation: {grid_size: 0}\n", "config key evaluation.grid_size: 0 is less than the minimum"),
        "typo.yaml": ("evaluaton: {grid_size: 5}\n", "('evaluaton' was unexpected)"),
        "nan.yaml": ("datasets: {std: .nan}\n", "config key datasets.std: nan is not a finite number"),
    }
    for name, (text, named) in overlays.items():
        (tmp_path / name).write_text(text)
        assert main(["check-config", "config/smoke.yaml", str(tmp_path / name)]) == 2
        err = capsys.readouterr().err
        assert err.count("\n") == 1 and named in err and f"config/smoke.yaml {tmp_path / name}: " in err, err
    assert main(["check-config", "config/thesis.yaml", "config/thesis_n5.yaml"]) == 0
    assert "2 config file(s) valid" in capsys.readouterr().out
