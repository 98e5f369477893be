"""Tests of the datasets (ikrl.data): geometry, labels, determinism, storage and refusal."""

from __future__ import annotations

import json
import math
import zipfile

import numpy as np
import pytest

from ikrl.data import (
    DEFAULT_SIZES,
    IKDataset,
    ccd_angle_pairs,
    gaussian_targets,
    generate_dataset,
    load_dataset,
    save_dataset,
    uniform_end_effector_std,
    uniform_end_effectors,
)
from ikrl.kinematics import TWO_PI, forward_kinematics

SMALL = {"train": 600, "val": 200, "test": 100}
MODES = [("uniform", None), ("expert_guided", None), ("target_gaussian", "position"), ("target_gaussian", "action")]


@pytest.fixture(scope="module")
def datasets() -> dict[tuple[int, str, str | None], IKDataset]:
    return {
        (n, mode, target_mode): generate_dataset(n, mode, seed=3, target_mode=target_mode, sizes=SMALL)
        for n in (2, 7)
        for mode, target_mode in MODES
    }


@pytest.mark.parametrize("n_joints", [2, 7])
@pytest.mark.parametrize(("mode", "target_mode"), MODES)
def test_geometry(datasets, n_joints, mode, target_mode):
    d = datasets[(n_joints, mode, target_mode)]
    total = sum(SMALL.values())
    assert len(d) == total and d.q.shape == (total, n_joints) and d.target.shape == (total, 2)
    # targets within reach, states consistent: ee is exactly FK(q), q in [0, 2pi)
    assert np.all(np.linalg.norm(d.target, axis=1) <= n_joints + 1e-9)
    np.testing.assert_allclose(d.ee, forward_kinematics(d.q), atol=1e-12)
    assert np.all((d.q >= 0) & (d.q < TWO_PI))
    assert d.has_action == (target_mode != "position")
    if d.has_action:
        assert d.action.shape == (total, n_joints)
        assert np.all((d.action >= -math.pi) & (d.action < math.pi)), "actions must be wrapped to [-pi, pi)"
    if d.has_action and mode != "uniform":
        # CCD labels from the true absolute angles reach their targets within the label precision
        reached = np.linalg.norm(forward_kinematics(d.q + d.action) - d.target, axis=1)
        assert reached.max() <= d.metadata["label_epsilon"] + 1e-12
    md = d.metadata
    assert md["n_joints"] == n_joints and md["mode"] == mode and md["sizes"] == SMALL
    assert md["target_mode"] == (target_mode or "action")


def test_expert_guided_states_are_ccd_solutions(datasets):
    # Alg. 5: the state is CCD's answer to an eq. 4.4 point, so ee spreads over the whole disc
    # (uniform angles would concentrate it near the base, Fig. 4.4).
    for n_joints in (2, 7):
        ee_radius = np.linalg.norm(datasets[(n_joints, "expert_guided", None)].ee, axis=1) / n_joints
        uniform_radius = np.linalg.norm(datasets[(n_joints, "uniform", None)].ee, axis=1) / n_joints
        assert abs(ee_radius.mean() - 0.5) < 0.05  # eq. 4.4: r ~ U[0, N], mean N / 2
        if n_joints == 7:
            assert uniform_radius.mean() < 0.35
        # the label actions are the wrapped differences, not raw CCD angles minus q (up to 2pi)
        assert np.abs(datasets[(n_joints, "expert_guided", None)].action).max() <= math.pi


def test_target_gaussian_targets_around_end_effector():
    d = generate_dataset(5, "target_gaussian", seed=0, sizes={"train": 4000, "val": 0, "test": 0})
    offset = np.linalg.norm(d.target - d.ee, axis=1)
    inner = np.linalg.norm(d.ee, axis=1) < 5 - 1.5  # away from the rim, where targets are redrawn
    # |N(0, 0.2)|: mean 0.2 sqrt(2/pi) = 0.1596, 99.9 % quantile 0.658
    assert offset[inner].mean() == pytest.approx(0.2 * math.sqrt(2 / math.pi), rel=0.05)
    assert offset.max() < 1.0
    directions = np.arctan2(*(d.target - d.ee)[inner].T[::-1])
    assert np.histogram(directions, bins=4, range=(-math.pi, math.pi))[0].min() > 0.2 * inner.sum()


def test_gaussian_targets_truncation_and_reach():
    rng = np.random.default_rng(0)
    lengths = np.ones(3)
    ee = np.tile([[3.0, 0.0]], (5000, 1))  # on the rim: half of the directions leave the disc
    targets = gaussian_targets(rng, ee, lengths, std=0.2, truncation=0.1)
    offset = np.linalg.norm(targets - ee, axis=1)
    assert offset.max() <= 0.1
    # the truncated half-normal is redrawn, not clipped: no pile-up at the bound
    assert np.mean(offset > 0.099) < 0.02
    assert np.all(np.linalg.norm(targets, axis=1) <= 3.0)
    # conditioned on being reachable (redrawn, not projected): from the rim they all point inward
    assert np.all(targets[:, 0] < 3.0) and np.mean(np.linalg.norm(targets, axis=1) > 3.0 - 1e-9) < 0.01


def test_determinism_and_splits():
    a = generate_dataset(4, "target_gaussian", seed=11, target_mode="action", sizes=SMALL)
    b = generate_dataset(4, "target_gaussian", seed=11, target_mode="action", sizes=SMALL)
    c = generate_dataset(4, "target_gaussian", seed=12, target_mode="action", sizes=SMALL)
    for name in ("target", "ee", "q", "action"):
        np.testing.assert_array_equal(getattr(a, name), getattr(b, name))
        assert not np.allclose(getattr(a, name), getattr(c, name))
    assert a.metadata == b.metadata
    train, val, test = (a.split(s) for s in ("train", "val", "test"))
    assert (len(train), len(val), len(test)) == (600, 200, 100)
    np.testing.assert_array_equal(val.q, a.q[600:800])
    assert val.metadata["split"] == "val"
    with pytest.raises(ValueError, match="already"):
        val.split("train")
    assert dict(DEFAULT_SIZES) == {"train": 10_000, "val": 2_000, "test": 1_000}


def test_invalid_arguments():
    with pytest.raises(ValueError, match="mode"):
        generate_dataset(3, "random_start", seed=0, sizes=SMALL)
    with pytest.raises(ValueError, match="target_mode"):
        generate_dataset(3, "expert_guided", seed=0, target_mode="position", sizes=SMALL)
    with pytest.raises(ValueError, match="sizes"):
        generate_dataset(3, seed=0, sizes={"train": 10, "val": 5})
    with pytest.raises(ValueError, match="circle"):
        generate_dataset(1, "target_gaussian", seed=0, sizes=SMALL)


def test_save_load_round_trip_and_metadata(tmp_path):
    d = generate_dataset(3, "target_gaussian", seed=5, target_mode="action", sizes=SMALL, truncation=0.5)
    path = save_dataset(tmp_path / "d.npz", d)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["d.npz"]  # no temporary left behind
    with np.load(path, allow_pickle=False) as npz:  # plain arrays and a JSON string, no pickles
        assert set(npz.files) == {"target", "ee", "q", "action", "metadata"}
        metadata = json.loads(str(npz["metadata"][()]))
    for key in ("format_version", "n_joints", "mode", "target_mode", "seed", "sizes", "std", "truncation",
                "state_max_iterations", "state_epsilon", "label_max_iterations", "label_epsilon", "generator",
                "ikrl_version"):  # fmt: skip
        assert key in metadata, key
    assert metadata["truncation"] == 0.5 and metadata["std"] == 0.2 and metadata["label_max_iterations"] == 60
    loaded = load_dataset(path, expect={"n_joints": 3, "mode": "target_gaussian", "target_mode": "action"})
    for name in ("target", "ee", "q", "action"):
        np.testing.assert_array_equal(getattr(loaded, name), getattr(d, name))
    assert loaded.metadata == d.metadata


@pytest.mark.parametrize(
    ("expect", "key", "theirs", "ours"),
    [
        ({"n_joints": 5}, "n_joints", "3", "5"),
        ({"mode": "expert_guided"}, "mode", "'target_gaussian'", "'expert_guided'"),
        ({"target_mode": "action"}, "target_mode", "'position'", "'action'"),
        ({"std": 0.3}, "std", "0.2", "0.3"),
    ],
)
def test_load_refuses_metadata_mismatch(tmp_path, expect, key, theirs, ours):
    path = save_dataset(tmp_path / "d.npz", generate_dataset(3, seed=0, sizes=SMALL))
    with pytest.raises(ValueError) as info:
        load_dataset(path, expect=expect)
    message = str(info.value)
    assert str(path) in message and key in message and theirs in message and ours in message


def test_load_refuses_corrupt_files(tmp_path):
    good = save_dataset(tmp_path / "good.npz", generate_dataset(2, seed=0, sizes=SMALL))
    truncated = tmp_path / "truncated.npz"
    truncated.write_bytes(good.read_bytes()[: good.stat().st_size // 2])
    garbage = tmp_path / "garbage.npz"
    garbage.write_bytes(b"this is not a zip file" * 10)
    foreign = tmp_path / "foreign.npz"
    np.savez(foreign, q=np.zeros((3, 2)))
    wrong_shape = tmp_path / "wrong_shape.npz"
    with np.load(good) as npz:
        arrays = {k: npz[k] for k in npz.files}
    arrays["q"] = arrays["q"][:10]
    np.savez(wrong_shape, **arrays)
    for path in (truncated, garbage, foreign, wrong_shape):
        with pytest.raises(ValueError, match=path.name):
            load_dataset(path)
    with pytest.raises(FileNotFoundError):
        load_dataset(tmp_path / "missing.npz")
    assert zipfile.is_zipfile(good)


def test_a_csv_is_named_no_dataset_without_numpys_advice_to_load_it_unsafely(tmp_path):
    (tmp_path / "table.csv").write_text("a,b\n1,2\n")
    with pytest.raises(ValueError) as refused:
        load_dataset(tmp_path / "table.csv")
    assert "table.csv: not a readable ikrl dataset (neither an .npy nor an .npz file" in str(refused.value)
    assert "allow_pickle" not in str(refused.value)


def test_a_truncation_that_keeps_almost_no_draws_is_refused_not_redrawn_for_ever():
    with pytest.raises(ValueError, match=r"truncation 1e-12 keeps only 3.99e-12 of the radii \|N\(0, 0.2\)\| draws"):
        generate_dataset(2, seed=0, sizes=SMALL, std=0.2, truncation=1e-12)
    generate_dataset(2, seed=0, sizes={"train": 8, "val": 4, "test": 4}, std=0.2, truncation=0.01)  # keeps 4 %


def test_figure_4_4_data():
    ee = uniform_end_effectors(10, 2000, seed=0)
    assert ee.shape == (2000, 2) and np.all(np.linalg.norm(ee, axis=1) <= 1 + 1e-12)
    frame = uniform_end_effector_std([1, 2, 5, 10, 20], n_samples=5000, seed=0)
    assert list(frame.columns) == ["n_joints", "std_x", "std_y"]
    assert np.all(np.diff(frame["std_x"]) < 0) and np.all(np.diff(frame["std_y"]) < 0)
    # ee / N of uniform angles: std per axis 1 / sqrt(2 N)
    np.testing.assert_allclose(frame["std_x"], 1 / np.sqrt(2 * frame["n_joints"]), rtol=0.05)


def test_figure_4_5_data():
    pairs = ccd_angle_pairs(4000, seed=0)
    assert pairs.shape == (4000, 2) and np.all((pairs >= 0) & (pairs < TWO_PI))
    # CCD solutions avoid the straight arm (q0 = q1) that uniform angles would cover: 1/8 of
    # uniform pairs lie within pi/8 of the diagonal, under 2 % of the CCD pairs do.
    near_diagonal = np.abs(np.mod(pairs[:, 1] - pairs[:, 0] + math.pi, TWO_PI) - math.pi) < math.pi / 8
    assert near_diagonal.mean() < 0.04
