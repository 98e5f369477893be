"""The learning curve (ikrl.sac.learning_curve): grid evaluations inside training, which change nothing of it."""

from __future__ import annotations

import json
import math

import numpy as np
import pandas as pd
import pytest
import torch

from ikrl.evaluate import evaluate_policy
from ikrl.sac import SACConfig, train_sac
from ikrl.sac.learning_curve import COLUMNS, LearningCurve
from ikrl.sac.population import train_population

ENV = {"n_time_steps": 30}
CURVE = LearningCurve(every=100, grid_size=5, n_time_steps=40)


def small(**changes) -> SACConfig:
    return SACConfig(**{"n_episodes": 12, "start_buffer_size": 50, "train_iterations": 5, **changes})


def same_weights(a, b) -> None:
    for x, y in zip(a.agent.actor.state_dict().values(), b.agent.actor.state_dict().values(), strict=True):
        assert torch.equal(x, y)
    for x, y in zip(a.agent.critic.state_dict().values(), b.agent.critic.state_dict().values(), strict=True):
        assert torch.equal(x, y)


def check_curve_rows(history: pd.DataFrame, curve: LearningCurve) -> None:
    """Values exactly in the rows whose episode passed a multiple of ``every`` and in the last, NaN elsewhere."""
    previous = history["env_steps"].shift(fill_value=0)
    due = (history["env_steps"] // curve.every) > (previous // curve.every)
    due.iloc[-1] = True
    assert due.sum() >= 2
    for column in COLUMNS:
        assert history.loc[due, column].notna().all(), column
        assert history.loc[~due, column].isna().all(), column
    assert history["grid_solved_ratio"].dropna().between(0, 1).all()


@pytest.mark.parametrize("schedule", ["episode", "step"])
def test_a_population_with_a_curve_trains_exactly_as_one_without(schedule):
    config = small(schedule=schedule, update_every=3)
    plain = train_population(config, 2, [0, 3], env_kwargs=ENV)
    curved = train_population(config, 2, [0, 3], env_kwargs=ENV, learning_curve=CURVE)
    for a, b in zip(plain, curved, strict=True):
        assert a.history.equals(b.history.drop(columns=list(COLUMNS))), a.seed
        same_weights(a, b)
        check_curve_rows(b.history, CURVE)


def test_a_single_seed_run_with_a_curve_trains_exactly_as_one_without():
    plain = train_sac(small(), 2, 1, env_kwargs=ENV)
    curved = train_sac(small(), 2, 1, env_kwargs=ENV, learning_curve=CURVE)
    assert plain.history.equals(curved.history.drop(columns=list(COLUMNS)))
    same_weights(plain, curved)
    check_curve_rows(curved.history, CURVE)


def test_the_point_at_the_end_of_training_is_the_final_policy_s_evaluation():
    """A budget that ends on a multiple of ``every`` ends with an evaluation of the final policy: the
    one Table 6.1 makes of the checkpoint (same grid, episode length, protocol)."""
    config = small(schedule="step", n_episodes=10**6, max_env_steps=600, update_every=2)
    curve = LearningCurve(every=300, grid_size=7, n_time_steps=50)
    results = train_population(config, 2, [0, 1], env_kwargs=ENV, learning_curve=curve)
    for result in results:
        last = result.history.iloc[-1]
        assert last["env_steps"] == 600
        final = evaluate_policy(result.policy(), 2, grid_size=7, n_time_steps=50)
        assert last["grid_solved_ratio"] == final.solved_ratio
        assert last["grid_mean_min_distance"] == pytest.approx(final.mean_min_distance)


@pytest.mark.parametrize("trainer", ["population", "single seed"])
def test_a_run_that_never_reaches_every_steps_has_one_point_the_final_policy_s(trainer):
    """Episodes that end early (a solved target) can keep a whole run under ``every`` env steps: its curve is
    then the one point at its last episode, the evaluation of the policy it returns."""
    curve = LearningCurve(every=10**6, grid_size=5, n_time_steps=40)
    if trainer == "population":
        results = train_population(small(n_episodes=6), 2, [0, 1], env_kwargs=ENV, learning_curve=curve)
    else:
        results = [train_sac(small(n_episodes=6), 2, 1, env_kwargs=ENV, learning_curve=curve)]
    for result in results:
        points = result.history.dropna(subset=["grid_solved_ratio"])
        assert list(points.index) == [len(result.history) - 1]
        final = evaluate_policy(result.policy(), 2, grid_size=5, n_time_steps=40)
        assert points["grid_solved_ratio"].iloc[0] == final.solved_ratio
        assert points["grid_mean_min_distance"].iloc[0] == pytest.approx(final.mean_min_distance)


def test_a_killed_population_with_a_curve_resumes_with_the_same_curve(tmp_path):
    config = small(n_episodes=10)
    reference = train_population(config, 2, [0, 4], env_kwargs=ENV, learning_curve=CURVE)

    class Kill(Exception):
        pass

    calls = {"n": 0}

    class KillAfter:
        def log_metrics(self, metrics, step=None):
            calls["n"] += 1
            if calls["n"] == 7:
                raise Kill

    state = tmp_path / "resume.pt"
    with pytest.raises(Kill):
        train_population(config, 2, [0, 4], env_kwargs=ENV, resume=state, checkpoint_interval=3,
                         loggers=[KillAfter(), None], learning_curve=CURVE)  # fmt: skip
    resumed = train_population(config, 2, [0, 4], env_kwargs=ENV, resume=state, checkpoint_interval=3,
                               learning_curve=CURVE)  # fmt: skip
    for a, b in zip(reference, resumed, strict=True):
        assert a.history.equals(b.history)
        same_weights(a, b)


def test_a_state_of_a_run_with_another_curve_is_refused(tmp_path):
    from ikrl.sac import resume as sac_resume
    from ikrl.sac.population import PopulationTrainer

    trainer = PopulationTrainer(small(), 2, [0], env_kwargs=ENV, learning_curve=CURVE)
    state = tmp_path / "resume.pt"
    sac_resume.save(trainer, state)
    for other in (None, LearningCurve(every=200, grid_size=5, n_time_steps=40)):
        with pytest.raises(ValueError, match="belongs to another run"):
            sac_resume.load(PopulationTrainer(small(), 2, [0], env_kwargs=ENV, learning_curve=other), state)


@pytest.mark.parametrize(
    ("values", "message"),
    [
        ({"every": 0}, r"learning_curve.every must be an int >= 1, got 0"),
        ({"every": 10, "grid_size": 2.5}, r"learning_curve.grid_size must be an int >= 1"),
        ({"every": True}, r"learning_curve.every must be an int"),
        ({"grid_size": 9}, r"learning_curve needs 'every'"),
        ({"every": 10, "grid": 9}, r"unknown learning_curve keys \['grid'\]"),
    ],
)
def test_a_bad_curve_is_refused_with_the_setting_named(values, message):
    with pytest.raises(ValueError, match=message):
        LearningCurve.from_dict(values)


def test_the_cli_refuses_a_bad_curve_before_training(tmp_path, capsys):
    from ikrl.cli import main

    code = main(["train-sac", "--variant", "baseline", "--n-joints", "2", "--seed", "0",
                 "--learning-curve", json.dumps({"every": -5}), "--history", str(tmp_path / "h.csv"),
                 "--out", str(tmp_path / "p.pt")])  # fmt: skip
    assert code == 2
    assert "--learning-curve: learning_curve.every must be an int >= 1, got -5" in capsys.readouterr().err
    assert not list(tmp_path.iterdir())


def test_the_figure_draws_the_curves_and_names_a_history_without_them(tmp_path):
    from ikrl import figures

    def history(seed: int, with_curve: bool) -> str:
        steps = np.arange(1, 11) * 100
        frame = pd.DataFrame(
            {"variant": "baseline", "n_joints": 2, "seed": seed, "episode": np.arange(1, 11), "env_steps": steps}
        )
        if with_curve:
            frame["grid_solved_ratio"] = [v if i % 3 == 2 else math.nan for i, v in enumerate(np.linspace(0, 1, 10))]
        path = tmp_path / f"h{seed}_{with_curve}.csv"
        frame.to_csv(path, index=False)
        return str(path)

    panels = {"N = 2": {"baseline": [history(0, True), history(1, True)], "baseline + HER": [history(2, True)]}}
    out = figures.solved_ratio_curves(panels, tmp_path / "f.png", "t")
    assert out.stat().st_size > 0
    bad = history(3, False)
    with pytest.raises(ValueError, match=r"h3_False.csv lacks columns \['grid_solved_ratio'\]"):
        figures.solved_ratio_curves({"N = 2": {"baseline": [bad]}}, tmp_path / "g.png", "t")
    empty = pd.read_csv(history(4, True)).assign(grid_solved_ratio=math.nan)
    empty.to_csv(tmp_path / "h4.csv", index=False)
    with pytest.raises(ValueError, match=r"h4.csv: no grid evaluations"):
        figures.solved_ratio_curves({"N = 2": {"baseline": [str(tmp_path / "h4.csv")]}}, tmp_path / "g.png", "t")
    assert not (tmp_path / "g.png").exists()


@pytest.mark.parametrize(
    ("steps", "solved", "x"),
    [
        # Relabelled runs at N = 2 end after ~100k env steps: with an evaluation every 50k, seeds may share only
        # the first (seed 0 evaluated at 50 env steps only, seed 1 at 50 and 120): the point at the shared x.
        (([50], [50, 120]), ([0.8], [0.6, 1.0]), 50),
        # Runs whose episodes end early may each have one evaluation, at its own last episode: no range in common,
        # so the point is their last values at the mean x, not the earlier seed's value carried to the later's x.
        (([100], [200, 300]), ([0.8], [0.2, 0.6]), 200),
    ],
)
def test_a_curve_with_one_x_for_its_seeds_is_a_point_with_its_error_bar(steps, solved, x):
    """Not a line of no length: a point with an error bar, its label counting the seeds."""
    import matplotlib.pyplot as plt

    from ikrl import figures

    histories = [pd.DataFrame({"env_steps": s, "grid_solved_ratio": r}) for s, r in zip(steps, solved, strict=True)]
    fig, ax = plt.subplots()
    line = figures._mean_std_band(ax, histories, "grid_solved_ratio", "baseline + HER", "env_steps", color="C0")
    np.testing.assert_allclose(np.asarray(line.get_xdata(), dtype=float), [x])
    np.testing.assert_allclose(np.asarray(line.get_ydata(), dtype=float), [0.7])
    assert line.get_marker() == "o"
    assert [t.get_text() for t in ax.legend().get_texts()] == ["baseline + HER (2 seeds)"]
    plt.close(fig)
