"""Rollouts, Table 5.2 and the figures: what they compute and how they fail."""

from __future__ import annotations

import matplotlib.image
import numpy as np
import pandas as pd
import pytest

from ikrl import figures
from ikrl.evaluate import evaluate_policy, rollout
from ikrl.kinematics import forward_kinematics
from ikrl.solvers import SolverPolicy
from ikrl.tables import TABLE_5_2_COLUMNS, table_5_2


def test_rollout_records_every_state_until_success():
    frame = rollout(SolverPolicy("ccd", 3), 3, (-1.5, 1.5))
    assert frame["step"].tolist() == list(range(len(frame)))
    assert frame["distance"].iloc[-1] <= 0.1 < frame["distance"].iloc[:-1].min()  # stops at the first success
    angles = frame[["q_0", "q_1", "q_2"]].to_numpy()
    np.testing.assert_allclose(angles[0], 0.0)
    ee = forward_kinematics(angles)
    np.testing.assert_allclose(frame[["ee_x", "ee_y"]].to_numpy(), ee, atol=1e-5)
    np.testing.assert_allclose(np.linalg.norm(ee - [-1.5, 1.5], axis=1), frame["distance"], atol=1e-5)
    assert np.isnan(frame["reward"].iloc[0]) and (frame["reward"].iloc[1:] < 0).all()


def test_rollout_of_a_still_policy_is_truncated():
    frame = rollout(lambda obs: np.zeros((len(obs), 2)), 2, (0.0, 1.0), n_time_steps=7)
    assert len(frame) == 8 and frame["distance"].nunique() == 1


def test_visited_angles_count_every_running_state():
    still = evaluate_policy(lambda obs: np.zeros((len(obs), 2), np.float32), 2, grid_size=3, n_time_steps=5,
                            record_angles=True)
    assert still.visited_angles.shape == (9 * 6, 2)  # start + 5 steps for 9 never-solved targets
    np.testing.assert_allclose(still.visited_angles, 0.0)
    assert evaluate_policy(SolverPolicy("ccd", 2), 2, grid_size=3).visited_angles is None


def _histories(values_by_seed: dict[int, list[float]], variant="baseline", n_joints=2) -> pd.DataFrame:
    return pd.concat(
        pd.DataFrame({"variant": variant, "n_joints": n_joints, "seed": seed, "episode": range(len(values)),
                      "log_prob": values})
        for seed, values in values_by_seed.items()
    )


def test_table_5_2_averages_the_last_episodes_then_the_seeds():
    # Seed 0: last 2 episodes average -3; seed 1: -5. The early episodes must not count.
    histories = _histories({0: [100.0, -2.0, -4.0], 1: [100.0, -6.0, -4.0]})
    table = table_5_2(histories, "test", last_episodes=2)
    assert tuple(table.columns) == TABLE_5_2_COLUMNS
    row = table.iloc[0]
    assert row["n_seeds"] == 2 and row["log_prob_mean"] == pytest.approx(-4.0)
    assert row["log_prob_std"] == pytest.approx(np.std([-3.0, -5.0], ddof=1))
    assert (row["thesis_log_prob_mean"], row["thesis_log_prob_std"]) == (-5.2, 1.0)


def test_table_5_2_needs_log_probs():
    with pytest.raises(ValueError, match="log_prob"):
        table_5_2(_histories({0: [1.0]}).drop(columns="log_prob"), "test")


def _history_csv(path, seed, n=30):
    rng = np.random.default_rng(seed)
    pd.DataFrame(
        {"episode": range(n), "seed": seed, "score_per_step_mean20": -rng.random(n), "episode_length_mean20": 400 * rng.random(n),
         "alpha_loss": rng.normal(size=n), "alpha": np.exp(rng.normal(size=n))}
    ).to_csv(path, index=False)
    return path


def _is_picture(path) -> bool:
    image = matplotlib.image.imread(path)
    return image.ndim == 3 and image.shape[0] > 200 and image[..., :3].std() > 0.05


def test_training_figures_draw_every_group(tmp_path):
    files = [_history_csv(tmp_path / f"h{seed}.csv", seed) for seed in range(3)]
    out = figures.training_curves({"N = 2": files, "N = 5": files[:1]}, tmp_path / "curves.png", "baseline")
    assert _is_picture(out)
    assert _is_picture(figures.alpha_loss(files, tmp_path / "alpha.png", "baseline"))


def test_figures_name_an_unreadable_input(tmp_path):
    bad = tmp_path / "broken.csv"
    bad.write_bytes(b"\x00\x01garbage")
    with pytest.raises(ValueError, match="broken.csv"):
        figures.training_curves({"x": [bad]}, tmp_path / "x.png", "x")
    with pytest.raises(ValueError, match="broken.csv"):
        figures.steps_needed([bad], tmp_path / "y.png")
    assert not (tmp_path / "x.png").exists() and not (tmp_path / "y.png").exists()


def test_trajectory_figures(tmp_path):
    path = tmp_path / "trajectory.csv"
    rollout(SolverPolicy("fabrik", 4), 4, (-2.0, 2.0)).to_csv(path, index=False)
    assert _is_picture(figures.inference(path, tmp_path / "arms.png", "fabrik"))
    assert _is_picture(figures.distance_per_step(path, tmp_path / "distance.png", "fabrik"))


def test_angle_histograms_refuse_one_joint(tmp_path):
    np.save(tmp_path / "one.npy", np.zeros((10, 1)))
    with pytest.raises(ValueError, match="N >= 2"):
        figures.angle_histograms({"x": [tmp_path / "one.npy"]}, tmp_path / "h.png", "x")
