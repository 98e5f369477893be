"""One thesis-size latent training step, eager against its levers: fused Adam, torch.compile (inductor, CPU).

The step of ``ikrl.latent.train.train_latent``: the objective on a batch (``ikrl.latent.objective``), backward, Adam.
Table 9.2's VAE (latent ``--latent-dim``, [128, 128] encoder, [256, 256] decoder) at ``--n-joints``, batch 2,096
(``--batch-size``), ``precision`` bfloat16 as ``config/thesis.yaml`` trains it, on one thread (as the workflow's
jobs run). Per variant the median ms per step over ``--steps`` steps after ``--warmup`` (compilation happens in the
warm-up), and the loss after the timed steps from the same initial weights and batches, so a variant that changes the arithmetic shows.
The VAE's reparameterisation noise uses torch's global generator here (torch.compile cannot trace a
``torch.Generator`` argument), seeded the same for every variant.

    python benchmarks/bench_latent_step.py [--n-joints 5] [--steps 40] [--warmup 10] [--variants eager fused compile]

Prints a line per variant (ms per step, its speed-up over eager, the loss after) and then one line of JSON with
the machine, the arguments and the results.
"""

from __future__ import annotations

import argparse
import json
import statistics
import sys
import time

import torch
from machine import machine_info

from ikrl.data import generate_dataset
from ikrl.latent import LatentConfig
from ikrl.latent.objective import objective, split_tensors

VARIANTS = ("eager", "fused", "compile", "compile+fused")


def run(variant: str, config: LatentConfig, batches, steps: int, warmup: int) -> dict:
    torch.manual_seed(0)
    model = config.build_model()
    model.train()
    optimizer = torch.optim.Adam(
        model.parameters(), lr=config.learning_rate, fused=variant in ("fused", "compile+fused")
    )

    def loss_of(batch):
        return objective(model, batch, config)[0]

    loss_fn = torch.compile(loss_of) if variant.startswith("compile") else loss_of
    torch.manual_seed(1)
    times, loss = [], None
    for i in range(warmup + steps):
        batch = batches[i % len(batches)]
        start = time.perf_counter()
        loss = loss_fn(batch)
        optimizer.zero_grad(set_to_none=True)
        loss.backward()
        optimizer.step()
        if i >= warmup:
            times.append(time.perf_counter() - start)
    return {"ms_per_step": 1000 * statistics.median(times), "final_loss": float(loss.detach())}


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--n-joints", type=int, default=5)
    parser.add_argument("--latent-dim", type=int, default=4)
    parser.add_argument("--steps", type=int, default=40)
    parser.add_argument("--warmup", type=int, default=10)
    parser.add_argument("--variants", nargs="+", default=list(VARIANTS), choices=VARIANTS)
    parser.add_argument("--batch-size", type=int, default=2096, help="Table 9.2")
    args = parser.parse_args(argv)
    if min(args.n_joints, args.latent_dim, args.steps, args.batch_size) < 1 or args.warmup < 0:
        parser.error("--n-joints, --latent-dim, --steps and --batch-size must be >= 1, --warmup >= 0")
    batch = args.batch_size
    torch.set_num_threads(1)
    config = LatentConfig.thesis("vae", args.n_joints, latent_dim=args.latent_dim, precision="bfloat16")
    data = generate_dataset(args.n_joints, "target_gaussian", seed=0, target_mode="position",
                            sizes={"train": batch * 4, "val": 10, "test": 10})  # fmt: skip
    train = split_tensors(data.split("train"))
    batches = [train.rows(slice(i * batch, (i + 1) * batch)) for i in range(4)]
    results = {variant: run(variant, config, batches, args.steps, args.warmup) for variant in args.variants}
    eager = results["eager"]["ms_per_step"] if "eager" in results else None
    for variant, result in results.items():
        speedup = f"{eager / result['ms_per_step']:.2f}x" if eager else ""
        print(f"{variant:>14}: {result['ms_per_step']:7.2f} ms/step {speedup:>6}  loss after: {result['final_loss']!r}")
    print(json.dumps({"machine": machine_info(torch=torch.__version__), "args": vars(args), "results": results}))
    return 0


if __name__ == "__main__":
    sys.exit(main())
