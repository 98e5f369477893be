"""SAC training throughput: ikrl.sac against Stable-Baselines3's SAC, configured alike, in one run.

Both train on ``gymnasium.make("ikrl/PlanarArm-v0", n_joints=N)`` with Table 9.3's hyperparameters
where both libraries have them: batch 32, buffer 50,000, gamma 0.98, tau 0.01, updates start once
the buffer holds more than 1,000 transitions, initial alpha 0.01 learned toward -N ("auto"),
actor [128, 128] ReLU and two critics [128, 128] ReLU, Adam; one gradient update per env step
(ours: ``schedule="step"``, ``update_every=1``, ``gradient_steps=1``; SB3: ``train_freq=1``,
``gradient_steps=1``), one torch thread each. Learning rates: ours 1e-3 (critics), 5e-4 (actor),
1e-3 (alpha); SB3 has one rate for all three, 1e-3 (it does not change the cost of an update).

Each measurement runs the warm-up (the first 1,000 steps, no updates, plus the rest of that
episode for ours, which measures at episode boundaries) and then times ``--steps`` further env
steps, all of them with an update; env steps/s and updates/s are over that window of wall time.
The two libraries alternate within each repeat (ours, SB3, ours, SB3, ...) so that load from
other processes hits both alike; the median over repeats is reported, with the ratio ours / SB3.

A population table (``--population``, or ``--population-only``) measures population training
(``ikrl.sac.population``: S seeds batched in one process) against today's single-seed trainer and
SB3, side by side in one run: what one process (one core) delivers summed over its seeds -- seed-episodes
per second (an episode with its 20 updates: the thesis's unit of budget), seed env steps and seed updates
per second -- so the cost per seed is its inverse; at S = 1, 3, 10, for both schedules -- the thesis's (``SACConfig.thesis()``: an episode, then 20
updates; ``--population-episodes`` episodes after the warm-up, 400-step episodes while the
policies fail) and the step schedule (one update per env step; ``--population-steps`` steps after
the warm-up) -- at N = 2, 10 and 20. SB3 runs the same schedule (``train_freq=(1, "episode")``,
``gradient_steps=20``; or ``train_freq=1``). The window starts once every seed is past the warm-up.

A second table times the thesis configuration itself (``SACConfig.thesis()``: after each episode,
20 updates; 400-step episodes while the policy fails) for ``--thesis-episodes`` episodes, to
extrapolate a 5,000-episode run.

    python benchmarks/bench_sac.py [--quick] [--repeats 3] [--steps 5000] [--out benchmarks/results/sac.json]
    python benchmarks/bench_sac.py --population-only [--repeats 3] [--out benchmarks/results/sac_population.json]

``--warmup`` (the 1,000 env steps before updates start: start_buffer_size, SB3's learning_starts) and
``--n-time-steps`` (the episode's 400 steps) shrink every table to a smoke run; ``--no-sb3`` leaves SB3 out of
them (the ratios are then absent). Prints a line per measurement and writes every table, with the machine's
description, as JSON.
"""

from __future__ import annotations

import argparse
import json
import statistics
import sys
import time
from pathlib import Path

import gymnasium as gym
import torch
from machine import machine_info
from threadpoolctl import threadpool_limits

import ikrl
from ikrl.sac import SACConfig, SACTrainer
from ikrl.sac.population import PopulationTrainer

N_JOINTS = (2, 10)
WARMUP = 1000  # = start_buffer_size = SB3's learning_starts


def bench_config(steps: int, warmup: int = WARMUP, n_time_steps: int = 400) -> SACConfig:
    return SACConfig(
        schedule="step",
        update_every=1,
        gradient_steps=1,
        start_buffer_size=warmup,
        n_episodes=10**9,
        max_env_steps=warmup + n_time_steps + steps,  # the window starts at the first episode end after the warm-up
        torch_threads=1,
    )


def time_ours(n_joints: int, steps: int, seed: int, warmup: int = WARMUP, n_time_steps: int = 400) -> dict[str, float]:
    """Throughput of ikrl.sac over ``steps`` env steps after the warm-up, at episode boundaries."""
    config = bench_config(steps, warmup, n_time_steps)
    trainer = SACTrainer(config, n_joints, seed, env_kwargs={"n_time_steps": n_time_steps})
    try:
        while trainer.env_steps < warmup:
            trainer.run_episode()
        start, steps0, updates0 = time.perf_counter(), trainer.env_steps, trainer.updates
        while trainer.env_steps < steps0 + steps and not trainer.done:
            trainer.run_episode()
        elapsed = time.perf_counter() - start
        return {
            "env_steps_per_s": (trainer.env_steps - steps0) / elapsed,
            "updates_per_s": (trainer.updates - updates0) / elapsed,
            "window_env_steps": trainer.env_steps - steps0,
            "window_seconds": elapsed,
        }
    finally:
        trainer.close()


def time_sb3(
    n_joints: int, steps: int, seed: int, flush_denormal: bool = False, warmup: int = WARMUP, n_time_steps: int = 400
) -> dict[str, float]:
    """Throughput of SB3's SAC over ``steps`` env steps after its ``learning_starts`` warm-up.

    ``flush_denormal``: run SB3 with denormals flushed to zero too (ours does by default, see
    ``SACConfig.flush_denormal``), to show how much of the gap that one setting explains.
    """
    from stable_baselines3 import SAC
    from stable_baselines3.common.callbacks import BaseCallback

    class Window(BaseCallback):
        def __init__(self) -> None:
            super().__init__()
            self.marks: dict[str, tuple[float, int, int]] = {}

        def _on_step(self) -> bool:
            if self.num_timesteps == warmup:
                self.marks["start"] = (time.perf_counter(), self.num_timesteps, self.model._n_updates)
            return True

        def _on_training_end(self) -> None:
            self.marks["end"] = (time.perf_counter(), self.num_timesteps, self.model._n_updates)

    env = gym.make(ikrl.ENV_ID, n_joints=n_joints, n_time_steps=n_time_steps)
    model = SAC(
        "MlpPolicy",
        env,
        learning_rate=1e-3,
        buffer_size=50_000,
        learning_starts=warmup,
        batch_size=32,
        tau=0.01,
        gamma=0.98,
        train_freq=1,
        gradient_steps=1,
        ent_coef="auto_0.01",
        target_entropy="auto",
        policy_kwargs={"net_arch": {"pi": [128, 128], "qf": [128, 128]}, "activation_fn": torch.nn.ReLU},
        seed=seed,
        device="cpu",
        verbose=0,
    )
    window = Window()
    torch.set_flush_denormal(flush_denormal)
    try:
        model.learn(total_timesteps=warmup + steps, callback=window)
    finally:
        torch.set_flush_denormal(False)
        env.close()
    (t0, s0, u0), (t1, s1, u1) = window.marks["start"], window.marks["end"]
    return {
        "env_steps_per_s": (s1 - s0) / (t1 - t0),
        "updates_per_s": (u1 - u0) / (t1 - t0),
        "window_env_steps": s1 - s0,
        "window_seconds": t1 - t0,
    }


def population_config(schedule: str, window: int, warmup: int = WARMUP) -> SACConfig:
    """Table 9.3's settings with the thesis's episode schedule or one update per env step."""
    if schedule == "episode":
        return SACConfig.thesis(n_episodes=10**9, torch_threads=1, start_buffer_size=warmup)
    return SACConfig.thesis(schedule="step", update_every=1, gradient_steps=1, n_episodes=10**9, torch_threads=1,
                            start_buffer_size=warmup)  # fmt: skip


def time_population(
    n_joints: int, schedule: str, window: int, n_seeds: int | None, warmup: int = WARMUP, n_time_steps: int = 400
) -> dict[str, float]:
    """Per-seed throughput of ``n_seeds`` seeds as one population (None: the single-seed SACTrainer).

    Warm-up: until every seed's buffer holds more than start_buffer_size transitions (and, for the
    episode schedule, its first training episode is done); then ``window`` episodes (rounds) of the
    episode schedule, or ``window`` env steps per seed of the step schedule."""
    config = population_config(schedule, window, warmup)
    env_kwargs = {"n_time_steps": n_time_steps}
    if n_seeds is None:
        trainer = SACTrainer(config, n_joints, 0, env_kwargs=env_kwargs)
        advance = trainer.run_episode

        def counters():
            return trainer.env_steps, trainer.updates

        def warm():
            return trainer.updates > 0
    else:
        trainer = PopulationTrainer(config, n_joints, list(range(n_seeds)), env_kwargs=env_kwargs)
        advance = trainer.advance

        def counters():
            return int(trainer.env_steps.sum()), int(trainer.updates.sum())

        def warm():
            return bool((trainer.updates > 0).all())

    seeds = 1 if n_seeds is None else n_seeds
    while not warm():
        advance()
    start, (steps0, updates0) = time.perf_counter(), counters()
    if schedule == "episode":
        for _ in range(window):
            advance()
    else:
        while counters()[0] - steps0 < window * seeds:
            advance()
    elapsed = time.perf_counter() - start
    steps, updates = counters()
    if n_seeds is None:
        trainer.close()
    # what one process delivers, summed over its seeds: the cost per seed is its inverse
    return {
        "seed_env_steps_per_s": (steps - steps0) / elapsed,
        "seed_updates_per_s": (updates - updates0) / elapsed,
        "seed_episodes_per_s": window * seeds / elapsed if schedule == "episode" else None,
        "seconds": elapsed,
    }


def time_sb3_schedule(
    n_joints: int, schedule: str, window: int, seed: int = 0, warmup: int = WARMUP, n_time_steps: int = 400
) -> dict[str, float]:
    """SB3's SAC with the same schedule: per-seed (one seed) env steps and updates per second."""
    from stable_baselines3 import SAC
    from stable_baselines3.common.callbacks import BaseCallback

    class Window(BaseCallback):
        def __init__(self) -> None:
            super().__init__()
            self.start: tuple[float, int, int] | None = None
            self.episodes = 0

        def _on_step(self) -> bool:
            if self.start is None and self.model._n_updates > 0:
                self.start = (time.perf_counter(), self.num_timesteps, self.model._n_updates)
            if self.start is not None:
                self.episodes += int(self.locals["dones"][0])
                done_steps = self.num_timesteps - self.start[1]
                if (schedule == "episode" and self.episodes >= window) or (schedule == "step" and done_steps >= window):
                    self.end = (time.perf_counter(), self.num_timesteps, self.model._n_updates)
                    return False
            return True

    env = gym.make(ikrl.ENV_ID, n_joints=n_joints, n_time_steps=n_time_steps)
    train = (
        {"train_freq": (1, "episode"), "gradient_steps": 20}
        if schedule == "episode"
        else {"train_freq": 1, "gradient_steps": 1}
    )
    model = SAC(
        "MlpPolicy", env, learning_rate=1e-3, buffer_size=50_000, learning_starts=warmup, batch_size=32, tau=0.01,
        gamma=0.98, ent_coef="auto_0.01", target_entropy=-40.0, seed=seed, device="cpu", verbose=0,
        policy_kwargs={"net_arch": {"pi": [128, 128], "qf": [128, 128]}, "activation_fn": torch.nn.ReLU}, **train,
    )  # fmt: skip
    window_cb = Window()
    try:
        model.learn(total_timesteps=10**9, callback=window_cb)
    finally:
        env.close()
    (t0, s0, u0), (t1, s1, u1) = window_cb.start, window_cb.end
    return {"seed_env_steps_per_s": (s1 - s0) / (t1 - t0), "seed_updates_per_s": (u1 - u0) / (t1 - t0),
            "seed_episodes_per_s": window / (t1 - t0) if schedule == "episode" else None, "seconds": t1 - t0}  # fmt: skip


def population_table(
    n_joints_list, repeats: int, episodes: int, steps: int, with_sb3: bool, sizes=(1, 3, 10), **shorter
) -> list[dict]:
    """A row per (N, schedule): the single-seed trainer, populations of ``sizes`` seeds (and SB3) side by side;
    ``shorter``: ``warmup`` and ``n_time_steps`` of a smoke run."""
    rows = []
    for n_joints in n_joints_list:
        for schedule, window in (("episode", episodes), ("step", steps)):
            runs: dict[str, list[dict[str, float]]] = {}
            for _ in range(repeats):  # alternate the trainers within each repeat: load hits all alike
                for name, n_seeds in (("single", None), *((f"population_S{s}", s) for s in sizes)):
                    runs.setdefault(name, []).append(time_population(n_joints, schedule, window, n_seeds, **shorter))
                if with_sb3:
                    runs.setdefault("sb3", []).append(time_sb3_schedule(n_joints, schedule, window, **shorter))
            row: dict[str, object] = {"n_joints": n_joints, "schedule": schedule, "window": window}
            keys = ("seed_env_steps_per_s", "seed_updates_per_s") + (
                ("seed_episodes_per_s",) if schedule == "episode" else ()
            )
            for name, results in runs.items():
                for key in keys:
                    row[f"{name}_{key}"] = statistics.median(r[key] for r in results)
                    row[f"{name}_{key}_repeats"] = [r[key] for r in results]
            # the thesis budgets episodes (each with its 20 updates), the step schedule env steps (each an update)
            unit = "seed_episodes_per_s" if schedule == "episode" else "seed_env_steps_per_s"
            row["unit"] = unit
            for name in runs:
                row[f"{name}_vs_single"] = row[f"{name}_{unit}"] / row[f"single_{unit}"]
                if with_sb3:
                    row[f"{name}_vs_sb3"] = row[f"{name}_{unit}"] / row[f"sb3_{unit}"]
            rows.append(row)
            print(
                f"N={n_joints:2d} {schedule:7s} {unit} (all seeds of the process): single {row[f'single_{unit}']:8.1f}  "
                + "  ".join(
                    f"S={s} {row[f'population_S{s}_{unit}']:8.1f} ({row[f'population_S{s}_vs_single']:.2f}x)"
                    for s in sizes
                )
                + (
                    f"  SB3 {row[f'sb3_{unit}']:8.1f} (S={sizes[-1]} vs SB3 {row[f'population_S{sizes[-1]}_vs_sb3']:.1f}x)"
                    if with_sb3
                    else ""
                ),
                flush=True,
            )
    return rows


def time_thesis(n_joints: int, episodes: int, seed: int, warmup: int = WARMUP, n_time_steps: int = 400) -> dict:
    """Wall time of ``episodes`` episodes of the thesis configuration (episode schedule)."""
    config = SACConfig.thesis(n_episodes=episodes, torch_threads=1, start_buffer_size=warmup)
    start = time.perf_counter()
    trainer = SACTrainer(config, n_joints, seed, env_kwargs={"n_time_steps": n_time_steps})
    try:
        while not trainer.done:
            trainer.run_episode()
    finally:
        trainer.close()
    elapsed = time.perf_counter() - start
    history = trainer.history
    trained = history[history["n_updates"] > 0]
    return {
        "episodes": episodes,
        "seconds": elapsed,
        "env_steps": trainer.env_steps,
        "updates": trainer.updates,
        "mean_episode_length": float(history["episode_length"].mean()),
        "seconds_per_episode": elapsed / episodes,
        "extrapolated_5000_episodes_s": 5000 * elapsed / episodes,
        "first_training_episode": int(trained["episode"].iloc[0]) if len(trained) else None,
    }


def machine() -> dict[str, object]:
    try:  # the [bench] extra; --no-sb3 runs without it
        import stable_baselines3

        sb3_version = stable_baselines3.__version__
    except ImportError:
        sb3_version = None
    return machine_info(
        torch=torch.__version__,
        gymnasium=gym.__version__,
        stable_baselines3=sb3_version,
        torch_threads=torch.get_num_threads(),
    )


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", type=Path, default=Path("benchmarks/results/sac.json"))
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--steps", type=int, default=5000)
    parser.add_argument("--n-joints", type=int, nargs="+", default=list(N_JOINTS))
    parser.add_argument("--thesis-episodes", type=int, default=100)
    parser.add_argument("--quick", action="store_true", help="1 repeat, 1,000 steps, 20 thesis episodes")
    parser.add_argument(
        "--sb3-flush-denormal", action="store_true", help="also time SB3 with denormals flushed to zero (as ours)"
    )
    parser.add_argument("--population", action="store_true", help="also the population table")
    parser.add_argument("--population-only", action="store_true", help="only the population table")
    parser.add_argument("--population-n-joints", type=int, nargs="+", default=[2, 10, 20])
    parser.add_argument("--population-episodes", type=int, default=10, help="episode schedule: rounds timed")
    parser.add_argument("--population-steps", type=int, default=2000, help="step schedule: env steps per seed timed")
    parser.add_argument("--population-seeds", type=int, nargs="+", default=[1, 3, 10], help="S of the populations")
    parser.add_argument("--no-sb3", action="store_true", help="every table without SB3")
    parser.add_argument("--warmup", type=int, default=WARMUP, help="env steps before updates start")
    parser.add_argument("--n-time-steps", type=int, default=400, help="the episode's length (Table 9.1)")
    args = parser.parse_args(argv)
    sizes = [args.repeats, args.steps, args.thesis_episodes, args.population_episodes, args.population_steps,
             args.warmup, args.n_time_steps, *args.n_joints, *args.population_n_joints, *args.population_seeds]  # fmt: skip
    if min(sizes) < 1:
        parser.error("every count and size must be >= 1")
    shorter = {"warmup": args.warmup, "n_time_steps": args.n_time_steps}
    if args.quick:
        args.repeats, args.steps, args.thesis_episodes = 1, 1000, 20
        args.population_episodes, args.population_steps = 3, 500
    torch.set_num_threads(1)
    threadpool_limits(1, user_api="blas")  # and numpy's BLAS, as ikrl commands (ikrl.cli.main)
    info = machine()
    if args.population_only:
        if args.out == Path("benchmarks/results/sac.json"):
            args.out = Path("benchmarks/results/sac_population.json")
        rows = population_table(args.population_n_joints, args.repeats, args.population_episodes,
                                args.population_steps, not args.no_sb3, tuple(args.population_seeds), **shorter)  # fmt: skip
        out = {"machine": info, "settings": {"repeats": args.repeats, "episodes": args.population_episodes,
               "steps": args.population_steps, "statistic": "median"}, "population": rows}  # fmt: skip
        args.out.parent.mkdir(parents=True, exist_ok=True)
        args.out.write_text(json.dumps(out, indent=2) + "\n")
        print(f"wrote {args.out}")
        return 0

    throughput = [throughput_row(n_joints, args, shorter) for n_joints in args.n_joints]

    thesis = []
    for n_joints in args.n_joints:
        result = {"n_joints": n_joints, **time_thesis(n_joints, args.thesis_episodes, seed=0, **shorter)}
        thesis.append(result)
        print(
            f"thesis config N={n_joints:2d}: {result['episodes']} episodes in {result['seconds']:.1f} s "
            f"({result['env_steps']} env steps, {result['updates']} updates); "
            f"5000 episodes ~ {result['extrapolated_5000_episodes_s'] / 60:.1f} min",
            flush=True,
        )

    population = []
    if args.population:
        population = population_table(args.population_n_joints, args.repeats, args.population_episodes,
                                      args.population_steps, not args.no_sb3, tuple(args.population_seeds),
                                      **shorter)  # fmt: skip

    out = {
        "population": population,
        "machine": info,
        "settings": {
            "repeats": args.repeats,
            "steps": args.steps,
            "warmup": args.warmup,
            "n_time_steps": args.n_time_steps,
            "statistic": "median",
            "thesis_episodes": args.thesis_episodes,
            "quick": args.quick,
            "sb3": not args.no_sb3,
            "sb3_flush_denormal": args.sb3_flush_denormal,
        },
        "throughput": throughput,
        "thesis_config": thesis,
    }
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(json.dumps(out, indent=2) + "\n")
    print(f"wrote {args.out}")
    return 0


def throughput_row(n_joints: int, args: argparse.Namespace, shorter: dict) -> dict[str, object]:
    """Ours and SB3's (unless --no-sb3) env steps and updates per second at one N, alternating over the repeats."""
    runs: dict[str, list[dict[str, float]]] = {"ikrl": []}
    sb3 = [] if args.no_sb3 else ["sb3", "sb3_ftz"] if args.sb3_flush_denormal else ["sb3"]
    for repeat in range(args.repeats):
        runs["ikrl"].append(time_ours(n_joints, args.steps, seed=repeat, **shorter))
        for name in sb3:
            runs.setdefault(name, []).append(
                time_sb3(n_joints, args.steps, seed=repeat, flush_denormal=name == "sb3_ftz", **shorter)
            )
    row: dict[str, object] = {"n_joints": n_joints, "steps": args.steps}
    for name, results in runs.items():
        for key in ("env_steps_per_s", "updates_per_s"):
            row[f"{name}_{key}"] = statistics.median(r[key] for r in results)
            row[f"{name}_{key}_repeats"] = [r[key] for r in results]
    line = f"N={n_joints:2d}  ikrl {row['ikrl_env_steps_per_s']:7.1f} steps/s {row['ikrl_updates_per_s']:7.1f} upd/s"
    if "sb3" in runs:
        row["ratio_env_steps_per_s"] = row["ikrl_env_steps_per_s"] / row["sb3_env_steps_per_s"]
        row["ratio_updates_per_s"] = row["ikrl_updates_per_s"] / row["sb3_updates_per_s"]
        line += (f"  SB3 {row['sb3_env_steps_per_s']:7.1f} steps/s {row['sb3_updates_per_s']:7.1f} upd/s  "
                 f"ratio ours/SB3 {row['ratio_env_steps_per_s']:.2f} (steps) {row['ratio_updates_per_s']:.2f} (updates)")  # fmt: skip
    print(line, flush=True)
    if "sb3_ftz" in runs:
        row["ratio_updates_per_s_vs_sb3_ftz"] = row["ikrl_updates_per_s"] / row["sb3_ftz_updates_per_s"]
        print(
            f"      SB3 with denormals flushed {row['sb3_ftz_env_steps_per_s']:7.1f} steps/s; "
            f"ratio ours/that {row['ratio_updates_per_s_vs_sb3_ftz']:.2f}",
            flush=True,
        )
    return row


if __name__ == "__main__":
    sys.exit(main())
