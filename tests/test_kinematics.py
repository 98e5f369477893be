"""Tests of ikrl.kinematics: absolute-angle forward kinematics, wrapping, reach.

Expected values are derived by hand from ee = sum_i l_i (cos q_i, sin q_i) (docs/thesis.md §1)
or computed independently with ``math`` in plain Python loops.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
import torch

from ikrl.kinematics import (
    absolute_to_relative,
    forward_kinematics,
    inner_reach,
    joint_positions,
    reach,
    relative_to_absolute,
    segment_lengths,
    wrap_to_2pi,
    wrap_to_pi,
)

PI = math.pi
TWO_PI = 2.0 * math.pi
F32_PI = np.float32(math.pi)  # 3.14159274 > pi
F32_TWO_PI = np.float32(TWO_PI)  # 6.28318548 > 2*pi


def _fk_loop(q, lengths):
    """Independent plain-Python forward kinematics of one pose."""
    x = sum(length * math.cos(a) for length, a in zip(lengths, q))
    y = sum(length * math.sin(a) for length, a in zip(lengths, q))
    return x, y


# --------------------------------------------------------------------------- forward kinematics


@pytest.mark.parametrize(
    ("q", "lengths", "expected"),
    [
        # N = 1
        ((0.0,), 1.0, (1.0, 0.0)),
        ((PI / 2,), 1.0, (0.0, 1.0)),
        ((PI,), 1.0, (-1.0, 0.0)),
        ((PI / 3,), 2.0, (1.0, math.sqrt(3.0))),
        # N = 2
        ((0.0, 0.0), 1.0, (2.0, 0.0)),
        ((0.0, PI / 2), 1.0, (1.0, 1.0)),
        ((PI / 2, PI / 2), 1.0, (0.0, 2.0)),
        ((0.0, PI), 1.0, (0.0, 0.0)),  # folded back onto the base
        ((0.0, PI / 2), (2.0, 0.5), (2.0, 0.5)),
        # N = 3
        ((0.0, 0.0, 0.0), 1.0, (3.0, 0.0)),
        ((PI / 2, PI / 2, PI), 1.0, (-1.0, 2.0)),
        ((PI, PI / 2, 0.0), (1.0, 2.0, 3.0), (2.0, 2.0)),
        ((3 * PI / 2, 0.0, PI / 2), 0.5, (0.5, 0.0)),
    ],
)
def test_forward_kinematics_hand_computed(q, lengths, expected):
    ee = forward_kinematics(np.array(q), lengths)
    assert ee.shape == (2,)
    np.testing.assert_allclose(ee, expected, atol=1e-12)
    ee_torch = forward_kinematics(torch.tensor(q, dtype=torch.float64), lengths)
    assert isinstance(ee_torch, torch.Tensor)
    np.testing.assert_allclose(ee_torch.numpy(), expected, atol=1e-12)


def test_angles_are_absolute_not_relative():
    # With relative angles (0, pi/2, pi/2) would end at (1, 1) + (-1, 0) = (0, 1); absolute gives (1, 2).
    np.testing.assert_allclose(forward_kinematics(np.array([0.0, PI / 2, PI / 2])), (1.0, 2.0), atol=1e-12)


def test_integer_angles_are_accepted():
    np.testing.assert_allclose(forward_kinematics(np.array([0, 0, 0])), (3.0, 0.0))


@pytest.mark.parametrize("batch_shape", [(), (5,), (3, 4), (2, 3, 4)])
@pytest.mark.parametrize("n_joints", [1, 2, 5])
def test_forward_kinematics_batch_shapes(batch_shape, n_joints):
    rng = np.random.default_rng(n_joints)
    q = rng.uniform(-2 * PI, 4 * PI, (*batch_shape, n_joints))
    lengths = rng.uniform(0.2, 2.0, n_joints)
    ee = forward_kinematics(q, lengths)
    assert ee.shape == (*batch_shape, 2)
    flat_q, flat_ee = q.reshape(-1, n_joints), ee.reshape(-1, 2)
    for pose, position in zip(flat_q, flat_ee):
        np.testing.assert_allclose(position, _fk_loop(pose, lengths), atol=1e-12)


def test_forward_kinematics_default_length_is_one():
    q = np.random.default_rng(0).uniform(0, TWO_PI, (3, 4, 6))
    np.testing.assert_allclose(forward_kinematics(q), forward_kinematics(q, np.ones(6)), atol=1e-14)
    np.testing.assert_allclose(forward_kinematics(q, 2.5), 2.5 * forward_kinematics(q), atol=1e-12)


def test_forward_kinematics_is_periodic():
    q = np.random.default_rng(1).uniform(0, TWO_PI, (10, 4))
    shift = TWO_PI * np.array([1.0, -2.0, 3.0, 0.0])
    np.testing.assert_allclose(forward_kinematics(q + shift), forward_kinematics(q), atol=1e-12)


def test_end_effector_within_reach():
    rng = np.random.default_rng(2)
    lengths = np.array([1.0, 0.5, 2.0, 0.25])
    ee = forward_kinematics(rng.uniform(0, TWO_PI, (1000, 4)), lengths)
    assert np.all(np.linalg.norm(ee, axis=-1) <= reach(lengths) + 1e-12)


# --------------------------------------------------------------------------- joint positions


@pytest.mark.parametrize("batch_shape", [(), (7,), (3, 4)])
def test_joint_positions_structure(batch_shape):
    n_joints = 4
    rng = np.random.default_rng(3)
    q = rng.uniform(0, TWO_PI, (*batch_shape, n_joints))
    lengths = np.array([1.0, 0.5, 2.0, 0.75])
    points = joint_positions(q, lengths)
    assert points.shape == (*batch_shape, n_joints + 1, 2)
    np.testing.assert_array_equal(points[..., 0, :], 0.0)  # the base
    np.testing.assert_allclose(points[..., -1, :], forward_kinematics(q, lengths), atol=1e-12)
    segments = np.diff(points, axis=-2)
    np.testing.assert_allclose(
        np.linalg.norm(segments, axis=-1), np.broadcast_to(lengths, segments.shape[:-1]), atol=1e-12
    )
    # Each segment points along its own absolute heading.
    np.testing.assert_allclose(np.arctan2(segments[..., 1], segments[..., 0]) % TWO_PI, q % TWO_PI, atol=1e-9)


def test_joint_positions_hand_computed():
    points = joint_positions(np.array([PI / 2, PI / 2, PI]))
    np.testing.assert_allclose(points, [[0, 0], [0, 1], [0, 2], [-1, 2]], atol=1e-12)


def test_joint_positions_scalar_length():
    points = joint_positions(np.zeros(3), 2.0)
    np.testing.assert_allclose(points, [[0, 0], [2, 0], [4, 0], [6, 0]])


# --------------------------------------------------------------------------- numpy vs torch


@pytest.mark.parametrize("shape", [(6,), (3, 4, 6)])
def test_numpy_and_torch_agree(shape):
    rng = np.random.default_rng(4)
    q = rng.uniform(-10, 10, shape)
    lengths = rng.uniform(0.1, 2.0, shape[-1])
    qt = torch.tensor(q)
    pairs = [
        (forward_kinematics(q, lengths), forward_kinematics(qt, lengths)),
        (joint_positions(q, lengths), joint_positions(qt, lengths)),
        (wrap_to_pi(q), wrap_to_pi(qt)),
        (wrap_to_2pi(q), wrap_to_2pi(qt)),
        (relative_to_absolute(q), relative_to_absolute(qt)),
        (absolute_to_relative(q), absolute_to_relative(qt)),
    ]
    for expected, actual in pairs:
        assert isinstance(actual, torch.Tensor)
        assert tuple(actual.shape) == expected.shape
        np.testing.assert_allclose(actual.numpy(), expected, atol=1e-10)


def test_torch_keeps_float32():
    q = torch.zeros(2, 3, dtype=torch.float32)
    assert forward_kinematics(q, np.array([1.0, 2.0, 3.0])).dtype == torch.float32
    assert joint_positions(q).dtype == torch.float32


def test_torch_gradient_matches_analytic_jacobian():
    lengths = np.array([1.0, 0.5, 2.0, 1.5])
    q = torch.tensor([0.3, -1.2, 2.5, 4.0], dtype=torch.float64)
    jacobian = torch.autograd.functional.jacobian(lambda angles: forward_kinematics(angles, lengths), q)
    assert jacobian.shape == (2, 4)
    qn = q.numpy()
    expected = np.stack((-lengths * np.sin(qn), lengths * np.cos(qn)))  # d ee / d q_i = l_i (-sin q_i, cos q_i)
    np.testing.assert_allclose(jacobian.numpy(), expected, atol=1e-12)


def test_torch_batched_backward():
    lengths = torch.tensor([1.0, 2.0, 0.5], dtype=torch.float64)
    q = torch.tensor(np.random.default_rng(5).uniform(0, TWO_PI, (3, 4, 3)), requires_grad=True)
    ee = forward_kinematics(q, lengths)
    (ee[..., 0].sum() + 2.0 * ee[..., 1].sum()).backward()
    expected = -lengths * torch.sin(q.detach()) + 2.0 * lengths * torch.cos(q.detach())
    torch.testing.assert_close(q.grad, expected)


def test_torch_gradient_through_joint_positions():
    q = torch.tensor([0.4, 1.1], dtype=torch.float64, requires_grad=True)
    # Position of joint 1 (the end of segment 0) depends on q_0 only.
    joint_positions(q)[1, 1].backward()
    torch.testing.assert_close(q.grad, torch.tensor([math.cos(0.4), 0.0], dtype=torch.float64))


# --------------------------------------------------------------------------- wrapping


@pytest.mark.parametrize("dtype", [np.float64, np.float32])
def test_wrap_to_pi_edges(dtype):
    x = np.array([PI, -PI, 0.0, TWO_PI, -TWO_PI, 3 * PI, PI / 2, -PI / 2, 1.5 * PI], dtype=dtype)
    expected = np.array([-PI, -PI, 0.0, 0.0, 0.0, -PI, PI / 2, -PI / 2, -PI / 2])
    out = wrap_to_pi(x)
    atol = 1e-12 if dtype == np.float64 else 1e-6
    np.testing.assert_allclose(out, expected, atol=atol)
    lo, hi = (-PI, PI) if dtype == np.float64 else (-F32_PI, F32_PI)
    assert np.all(out >= lo) and np.all(out < hi)


@pytest.mark.parametrize("dtype", [np.float64, np.float32])
def test_wrap_to_2pi_edges(dtype):
    x = np.array([0.0, TWO_PI, -TWO_PI, 4 * PI, PI, -PI, 2.5 * PI, -0.5 * PI], dtype=dtype)
    expected = np.array([0.0, 0.0, 0.0, 0.0, PI, PI, 0.5 * PI, 1.5 * PI])
    out = wrap_to_2pi(x)
    atol = 1e-12 if dtype == np.float64 else 2e-6
    np.testing.assert_allclose(out, expected, atol=atol)
    assert np.all(out >= 0) and np.all(out.astype(np.float64) < TWO_PI)


def test_wrap_to_2pi_tiny_negative():
    out = wrap_to_2pi(np.array(-1e-8))
    assert TWO_PI - 2e-8 < out < TWO_PI
    # Too tiny to be distinguished from 2*pi in float64: must come out as 0, not 2*pi.
    assert wrap_to_2pi(np.array(-1e-30)) == 0.0
    for tiny in (-1e-8, -1e-7, -2e-7, -1e-30, -np.finfo(np.float32).tiny):
        value = wrap_to_2pi(np.array(tiny, dtype=np.float32))
        assert value.dtype == np.float32
        assert 0.0 <= value and float(value) < TWO_PI
        tensor = wrap_to_2pi(torch.tensor(tiny, dtype=torch.float32))
        assert 0.0 <= tensor.item() < TWO_PI


def test_wrap_to_pi_just_below_minus_pi():
    out = wrap_to_pi(np.array(-PI - 1e-9))
    assert PI - 2e-9 < out < PI


def _float32_stress_values():
    """Random float32 angles plus their float32 neighbours around every multiple of pi."""
    rng = np.random.default_rng(6)
    base = np.concatenate([rng.uniform(-50, 50, 2000), np.arange(-8, 9) * PI]).astype(np.float32)
    values, up, down = [base], base.copy(), base.copy()
    for _ in range(8):
        up = np.nextafter(up, np.float32(np.inf))
        down = np.nextafter(down, np.float32(-np.inf))
        values += [up, down]
    return np.concatenate(values)


@pytest.mark.parametrize("backend", ["numpy", "torch"])
def test_wrap_ranges_hold_in_float32(backend):
    x = _float32_stress_values()
    arg = torch.tensor(x) if backend == "torch" else x
    to_2pi, to_pi = wrap_to_2pi(arg), wrap_to_pi(arg)
    if backend == "torch":
        assert to_2pi.dtype == torch.float32
        to_2pi, to_pi = to_2pi.numpy(), to_pi.numpy()
    assert to_2pi.dtype == np.float32
    assert np.all(to_2pi >= 0) and np.all(to_2pi.astype(np.float64) < TWO_PI)
    # float32 cannot represent +-pi; the float32 neighbours bound the range.
    assert np.all(to_pi >= -F32_PI) and np.all(to_pi < F32_PI)


@pytest.mark.parametrize("dtype", [np.float64, np.float32])
def test_wrap_preserves_the_angle_and_is_idempotent(dtype):
    x = np.random.default_rng(7).uniform(-100, 100, 5000).astype(dtype)
    atol = 1e-9 if dtype == np.float64 else 1e-4
    for wrap, lo, hi in ((wrap_to_pi, -PI, PI), (wrap_to_2pi, 0.0, TWO_PI)):
        once = wrap(x)
        np.testing.assert_allclose(np.cos(once), np.cos(x), atol=atol)
        np.testing.assert_allclose(np.sin(once), np.sin(x), atol=atol)
        turns = (once.astype(np.float64) - x.astype(np.float64)) / TWO_PI
        np.testing.assert_allclose(turns, np.round(turns), atol=atol)
        twice = wrap(once)
        np.testing.assert_allclose(twice, once, atol=atol, rtol=0)
        if dtype == np.float64:
            assert np.all(once >= lo) and np.all(once < hi)


def test_wrap_values_inside_range_are_unchanged():
    x = np.linspace(0.0, TWO_PI, 1000, endpoint=False)
    np.testing.assert_array_equal(wrap_to_2pi(x), x)
    y = np.linspace(-PI, PI, 1000, endpoint=False)
    np.testing.assert_allclose(wrap_to_pi(y), y, atol=1e-15)


# --------------------------------------------------------------------------- relative / absolute


def test_relative_to_absolute_hand_computed():
    np.testing.assert_allclose(relative_to_absolute(np.array([0.5, 0.25, -1.0])), [0.5, 0.75, -0.25])
    np.testing.assert_allclose(absolute_to_relative(np.array([0.5, 0.75, -0.25])), [0.5, 0.25, -1.0])
    # Relative (pi/2, pi/2): second segment points along pi, so the end effector is at (-1, 1).
    q_abs = relative_to_absolute(np.array([PI / 2, PI / 2]))
    np.testing.assert_allclose(forward_kinematics(q_abs), (-1.0, 1.0), atol=1e-12)


@pytest.mark.parametrize("backend", ["numpy", "torch"])
def test_relative_absolute_round_trip(backend):
    q = np.random.default_rng(8).uniform(-PI, PI, (3, 4, 5))
    arg = torch.tensor(q) if backend == "torch" else q
    back = absolute_to_relative(relative_to_absolute(arg))
    forth = relative_to_absolute(absolute_to_relative(arg))
    for value in (back, forth):
        value = value.numpy() if backend == "torch" else value
        assert value.shape == q.shape
        np.testing.assert_allclose(value, q, atol=1e-12)


def test_relative_angles_match_textbook_kinematics():
    # Standard planar-arm FK with relative angles theta: heading_i = theta_0 + ... + theta_i.
    rng = np.random.default_rng(9)
    theta = rng.uniform(-PI, PI, 5)
    lengths = rng.uniform(0.5, 1.5, 5)
    x = y = heading = 0.0
    for t, length in zip(theta, lengths):
        heading += t
        x += length * math.cos(heading)
        y += length * math.sin(heading)
    np.testing.assert_allclose(forward_kinematics(relative_to_absolute(theta), lengths), (x, y), atol=1e-12)


# --------------------------------------------------------------------------- lengths and reach


def test_segment_lengths_scalar_and_sequence():
    lengths = segment_lengths(4)
    assert lengths.dtype == np.float64 and lengths.shape == (4,)
    np.testing.assert_array_equal(lengths, 1.0)
    np.testing.assert_array_equal(segment_lengths(3, 0.5), [0.5, 0.5, 0.5])
    source = np.array([1.0, 2.0, 3.0])
    lengths = segment_lengths(3, source)
    np.testing.assert_array_equal(lengths, source)
    lengths[0] = 99.0  # a copy, not a view of the caller's array
    assert source[0] == 1.0


@pytest.mark.parametrize("n_joints", [0, -1])
def test_segment_lengths_rejects_bad_joint_count(n_joints):
    with pytest.raises(ValueError):
        segment_lengths(n_joints)


@pytest.mark.parametrize("length", [0.0, -1.0, np.nan, np.inf, [1.0, 0.0, 1.0], [1.0, -0.5, 1.0]])
def test_segment_lengths_rejects_non_positive(length):
    with pytest.raises(ValueError):
        segment_lengths(3, length)


def test_segment_lengths_rejects_wrong_count():
    with pytest.raises(ValueError):
        segment_lengths(3, [1.0, 1.0])


@pytest.mark.parametrize(
    ("lengths", "outer", "inner"),
    [
        ([1.0], 1.0, 1.0),  # N = 1: only the circle |p| = l
        ([2.5], 2.5, 2.5),
        ([1.0, 1.0], 2.0, 0.0),
        ([1.0] * 10, 10.0, 0.0),
        ([3.0, 1.0], 4.0, 2.0),  # annulus 2 <= |p| <= 4
        ([2.0, 1.0, 0.5], 3.5, 0.5),
        ([1.0, 2.0, 1.0], 4.0, 0.0),
    ],
)
def test_reach_and_inner_reach(lengths, outer, inner):
    lengths = np.array(lengths)
    assert reach(lengths) == pytest.approx(outer)
    assert inner_reach(lengths) == pytest.approx(inner)


def test_inner_reach_is_attained():
    # Lengths (3, 1): folding segment 1 back gives |ee| = 2, the inner radius.
    lengths = np.array([3.0, 1.0])
    assert np.linalg.norm(forward_kinematics(np.array([0.0, PI]), lengths)) == pytest.approx(inner_reach(lengths))
