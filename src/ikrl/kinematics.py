"""Forward kinematics of a planar N-joint arm with absolute joint angles.

Conventions (thesis Sec. 4.2, docs/thesis.md §1):

* The base is fixed at the origin. Segment ``i`` has length ``l_i`` (default 1).
* Joint angles are **absolute**: ``q[..., i]`` is the heading of segment ``i`` against
  the +x axis, not an angle relative to the previous segment. Hence
  ``ee = sum_i l_i * (cos q_i, sin q_i)`` and rotating joint ``i`` by ``d`` adds ``d``
  to ``q[i:]``.
* Angles are radians. Observations carry ``q`` wrapped to ``[0, 2*pi)``; actions and
  angle differences are wrapped to ``[-pi, pi)``.

Every function accepts a numpy array or a torch tensor of shape ``(..., N)`` and
returns the same kind. The torch path is differentiable. torch is imported lazily,
so numpy users (the environment, the solvers) do not pay for it.
"""

from __future__ import annotations

import math
import sys
from typing import Any

import numpy as np

TWO_PI = 2.0 * math.pi

ArrayLike = Any  # np.ndarray | torch.Tensor


def _is_torch(x: Any) -> bool:
    # A tensor can only exist if torch has been imported already.
    torch = sys.modules.get("torch")
    return torch is not None and isinstance(x, torch.Tensor)


def segment_lengths(n_joints: int, segment_length: float | ArrayLike = 1.0) -> np.ndarray:
    """Segment lengths as a float64 array of shape (n_joints,).

    ``segment_length`` is a scalar (every segment alike, the thesis's case) or a
    sequence of ``n_joints`` positive lengths.
    """
    if n_joints < 1:
        raise ValueError(f"n_joints must be >= 1, got {n_joints}")
    lengths = np.broadcast_to(np.asarray(segment_length, dtype=np.float64), (n_joints,)).copy()
    if not np.all(np.isfinite(lengths)) or np.any(lengths <= 0):
        raise ValueError(f"segment lengths must be finite and > 0, got {lengths}")
    return lengths


def reach(lengths: np.ndarray) -> float:
    """Outer radius of the reachable disc: the sum of the segment lengths."""
    return float(np.sum(lengths))


def inner_reach(lengths: np.ndarray) -> float:
    """Inner radius of the reachable annulus: ``max(0, 2*max(l) - sum(l))``.

    0 for unit segments with N >= 2 (the whole disc is reachable); for N = 1 it equals
    the outer radius (only the circle ``|p| = l`` is reachable).
    """
    lengths = np.asarray(lengths, dtype=np.float64)
    return float(max(0.0, 2.0 * lengths.max() - lengths.sum()))


def _lengths_like(q: ArrayLike, lengths: float | ArrayLike) -> ArrayLike:
    if _is_torch(q):
        import torch

        return torch.as_tensor(lengths, dtype=q.dtype, device=q.device)
    return np.asarray(lengths, dtype=np.result_type(q, np.float32))


def forward_kinematics(q: ArrayLike, lengths: float | ArrayLike = 1.0) -> ArrayLike:
    """End-effector position, shape (..., 2), of absolute joint angles ``q`` (..., N)."""
    lengths = _lengths_like(q, lengths)
    if _is_torch(q):
        import torch

        return torch.stack(((lengths * torch.cos(q)).sum(-1), (lengths * torch.sin(q)).sum(-1)), dim=-1)
    return np.stack(((lengths * np.cos(q)).sum(-1), (lengths * np.sin(q)).sum(-1)), axis=-1)


def joint_positions(q: ArrayLike, lengths: float | ArrayLike = 1.0) -> ArrayLike:
    """Positions of the base, every joint and the end effector: shape (..., N+1, 2).

    Index 0 is the base (0, 0), index ``i`` the joint at the start of segment ``i``
    (so joint ``i`` rotates segments ``i..N-1``), index N the end effector.
    """
    lengths = _lengths_like(q, lengths)
    if _is_torch(q):
        import torch

        segments = torch.stack((lengths * torch.cos(q), lengths * torch.sin(q)), dim=-1)
        base = torch.zeros_like(segments[..., :1, :])
        return torch.cat((base, torch.cumsum(segments, dim=-2)), dim=-2)
    steps = np.stack((lengths * np.cos(q), lengths * np.sin(q)), axis=-1)
    zero = np.zeros_like(steps[..., :1, :])
    return np.concatenate((zero, np.cumsum(steps, axis=-2)), axis=-2)


def wrap_to_pi(angle: ArrayLike) -> ArrayLike:
    """Wrap angles to ``[-pi, pi)``."""
    if _is_torch(angle):
        import torch

        return torch.remainder(angle + math.pi, TWO_PI) - math.pi
    wrapped = np.mod(np.asarray(angle) + math.pi, TWO_PI) - math.pi
    # np.mod can return exactly 2*pi for tiny negative inputs in float32; fold it back.
    return np.where(wrapped >= math.pi, wrapped - TWO_PI, wrapped)


def wrap_to_2pi(angle: ArrayLike) -> ArrayLike:
    """Wrap angles to ``[0, 2*pi)``."""
    if _is_torch(angle):
        import torch

        wrapped = torch.remainder(angle, TWO_PI)
        return torch.where(wrapped >= TWO_PI, wrapped - TWO_PI, wrapped)
    wrapped = np.mod(np.asarray(angle), TWO_PI)
    return np.where(wrapped >= TWO_PI, wrapped - TWO_PI, wrapped)


def relative_to_absolute(q_rel: ArrayLike) -> ArrayLike:
    """Absolute headings from relative joint angles (the usual robotics convention)."""
    if _is_torch(q_rel):
        import torch

        return torch.cumsum(q_rel, dim=-1)
    return np.cumsum(q_rel, axis=-1)


def absolute_to_relative(q_abs: ArrayLike) -> ArrayLike:
    """Relative joint angles from absolute headings (inverse of ``relative_to_absolute``)."""
    if _is_torch(q_abs):
        import torch

        return torch.diff(q_abs, dim=-1, prepend=torch.zeros_like(q_abs[..., :1]))
    return np.diff(q_abs, axis=-1, prepend=0.0)
