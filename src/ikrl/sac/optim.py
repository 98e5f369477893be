"""Adam, written once for both trainers: over parameters with a member axis (:class:`MemberAdam`; a
flat buffer is its one-member case, :class:`FlatAdam`), and on Python / numpy floats (the temperature).

Why not ``torch.optim.Adam``: SAC's networks here are tiny (tens of thousands of weights) and
updated with minibatches of 32, so an update is dominated by per-call overhead, not arithmetic,
and ``Optimizer.step`` + ``zero_grad`` pay Python overhead per parameter tensor (the profile is in
docs/benchmarks.md). Here each network's trainable parameters are moved into one contiguous
buffer (the ``Parameter`` objects stay, their ``.data`` become views into it) and their gradients
into a second one, so zeroing the gradients, an Adam step and the soft target update are a handful
of whole-buffer tensor ops -- one fused kernel for Adam where torch has it for the CPU
(``torch._fused_adam_``, the kernel behind ``Adam(fused=True)``; the same update in separate ops
remains as the fallback). The arithmetic is ``torch.optim.Adam``'s (no weight decay, no amsgrad):

    m <- b1 m + (1 - b1) g;  v <- b2 v + (1 - b2) g^2
    p <- p - lr / (1 - b1^t) * m / (sqrt(v) / sqrt(1 - b2^t) + eps)

(``tests/test_sac.py`` checks it against ``torch.optim.Adam``.)
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Sequence
from typing import Any

import numpy as np
import torch


def _probe_fused_adam() -> bool:
    """Whether this torch has the one-kernel CPU Adam (``torch._fused_adam_``, torch >= 2.4) that
    computes exactly the update below; a one-element check against the reference formula."""
    fused = getattr(torch, "_fused_adam_", None)
    if fused is None:
        return False
    try:
        p, g = torch.tensor([1.0]), torch.tensor([0.5])
        m, v, t = torch.zeros(1), torch.zeros(1), torch.ones(())
        fused([p], [g], [m], [v], [], [t], amsgrad=False, lr=0.1, beta1=0.9, beta2=0.999, weight_decay=0.0,
              eps=1e-8, maximize=False)  # fmt: skip
    except Exception:
        return False
    # first step: m = 0.05, v = 0.00025, m_hat = 0.5, v_hat = 0.25 -> p = 1 - 0.1 * 0.5 / (0.5 + 1e-8)
    return bool(torch.allclose(p, torch.tensor([0.9]), atol=1e-6))


_HAS_FUSED_ADAM = _probe_fused_adam()


class FlatParameters:
    """Parameters re-homed into one contiguous data buffer (and, if ``with_grad``, one grad buffer).

    After construction ``p.data`` of every parameter is a view into ``self.data`` and ``p.grad``
    a view into ``self.grad``; autograd accumulates into an existing ``.grad`` in place, so a
    backward pass fills ``self.grad``. ``zero_grad`` re-attaches the views should anyone have
    replaced or cleared a ``.grad`` (e.g. ``module.zero_grad()``, which sets them to None).
    """

    def __init__(self, params: Iterable[torch.nn.Parameter], with_grad: bool = True) -> None:
        self.params = list(params)
        if not self.params:
            raise ValueError("no parameters to flatten")
        dtype = self.params[0].dtype
        total = sum(p.numel() for p in self.params)
        self.data = torch.empty(total, dtype=dtype)
        self.grad = torch.zeros(total, dtype=dtype) if with_grad else None
        self._grad_views: list[torch.Tensor] = []
        offset = 0
        with torch.no_grad():
            for p in self.params:
                n = p.numel()
                view = self.data[offset : offset + n].view_as(p)
                view.copy_(p)
                p.data = view
                if self.grad is not None:
                    grad_view = self.grad[offset : offset + n].view_as(p)
                    p.grad = grad_view
                    self._grad_views.append(grad_view)
                offset += n

    def zero_grad(self) -> None:
        assert self.grad is not None, "zero_grad of FlatParameters made without gradients"
        for p, view in zip(self.params, self._grad_views):
            if p.grad is not view:
                p.grad = view
        self.grad.zero_()


class MemberAdam:
    """Adam (``torch.optim.Adam``'s arithmetic, see the module doc) over parameters with a leading member axis.

    Each member is its own Adam with its own step count, so ``step(members)`` moves only the members
    named and leaves the others' weights and moments as they are (a population's seeds, each seed's
    twin critics). One fused kernel call for all (member, tensor) pairs where torch has it.
    ``grads``: where the gradients accumulate (default: a zero ``.grad`` given to each parameter).
    """

    def __init__(
        self,
        params: Sequence[torch.Tensor],
        n_members: int,
        lr: float,
        betas: tuple[float, float] = (0.9, 0.999),
        eps: float = 1e-8,
        grads: Sequence[torch.Tensor] | None = None,
    ) -> None:
        self.params, self.n = list(params), int(n_members)
        self.lr, self.eps = float(lr), float(eps)
        self.beta1, self.beta2 = float(betas[0]), float(betas[1])
        for p in self.params:
            if p.shape[0] != self.n:
                raise ValueError(
                    f"a stacked parameter of shape {tuple(p.shape)} has no leading axis of {self.n} members"
                )
        if grads is None:
            grads = [torch.zeros_like(p) for p in self.params]
            for p, grad in zip(self.params, grads):
                p.grad = grad
        self.exp_avg = [torch.zeros_like(p) for p in self.params]
        self.exp_avg_sq = [torch.zeros_like(p) for p in self.params]
        self.steps = torch.zeros(self.n, device=self.params[0].device)  # float32, as the fused kernel wants them
        self._grads = list(grads)
        self._views = [
            ([p.data[m] for p in self.params], [g[m] for g in self._grads],
             [e[m] for e in self.exp_avg], [e[m] for e in self.exp_avg_sq], [self.steps[m]] * len(self.params))
            for m in range(self.n)
        ]  # fmt: skip
        self._all = self._lists(range(self.n))

    def _lists(self, members: Iterable[int]) -> tuple[list[torch.Tensor], ...]:
        out: tuple[list[torch.Tensor], ...] = ([], [], [], [], [])
        for m in members:
            for acc, part in zip(out, self._views[m]):
                acc.extend(part)
        return out

    def zero_grad(self) -> None:
        torch._foreach_zero_(self._grads)

    @torch.no_grad()
    def step(self, members: np.ndarray | None = None) -> None:
        """One Adam step of the members whose entries of the bool mask ``members`` are set (None: all)."""
        if members is None or members.all():
            self.steps.add_(1.0)
            lists = self._all
        else:
            index = np.flatnonzero(members)
            self.steps[torch.from_numpy(index).to(self.steps.device)] += 1.0
            lists = self._lists(index)
        if _HAS_FUSED_ADAM:
            params, grads, exp_avgs, exp_avg_sqs, steps = lists
            torch._fused_adam_(
                params, grads, exp_avgs, exp_avg_sqs, [], steps, amsgrad=False, lr=self.lr, beta1=self.beta1,
                beta2=self.beta2, weight_decay=0.0, eps=self.eps, maximize=False,
            )  # fmt: skip
            return
        for p, g, m, v, t in zip(*lists):
            count = float(t)
            m.lerp_(g, 1.0 - self.beta1)
            v.mul_(self.beta2).addcmul_(g, g, value=1.0 - self.beta2)
            denom = (v.sqrt() / math.sqrt(1.0 - self.beta2**count)).add_(self.eps)
            p.addcdiv_(m, denom, value=-self.lr / (1.0 - self.beta1**count))


class FlatAdam:
    """Adam on a :class:`FlatParameters` buffer: a :class:`MemberAdam` of one member, the whole buffer."""

    def __init__(self, flat: FlatParameters, lr: float, betas: tuple[float, float] = (0.9, 0.999), eps: float = 1e-8):
        if flat.grad is None:
            raise ValueError("FlatAdam needs FlatParameters with gradients")
        self.flat = flat
        self.adam = MemberAdam([flat.data[None]], 1, lr, betas, eps, grads=[flat.grad[None]])
        self.exp_avg, self.exp_avg_sq = self.adam.exp_avg[0][0], self.adam.exp_avg_sq[0][0]  # flat views

    @property
    def step_count(self) -> int:
        return int(self.adam.steps[0])

    @step_count.setter
    def step_count(self, value: int) -> None:
        self.adam.steps[0] = float(value)

    def zero_grad(self) -> None:
        self.flat.zero_grad()

    def step(self) -> None:
        self.adam.step()

    def state_dict(self) -> dict[str, Any]:
        adam = self.adam
        return {
            "step": self.step_count,
            "exp_avg": self.exp_avg.clone(),
            "exp_avg_sq": self.exp_avg_sq.clone(),
            "lr": adam.lr,
            "betas": [adam.beta1, adam.beta2],
            "eps": adam.eps,
        }

    def load_state_dict(self, state: dict[str, Any]) -> None:
        if state["exp_avg"].shape != self.exp_avg.shape:
            raise ValueError(
                f"optimizer state for {state['exp_avg'].numel()} parameters, expected {self.exp_avg.numel()}"
            )
        self.step_count = int(state["step"])
        self.exp_avg.copy_(state["exp_avg"])
        self.exp_avg_sq.copy_(state["exp_avg_sq"])


class ScalarAdam:
    """Adam on a single Python float: the learned log alpha needs no tensor machinery."""

    def __init__(self, lr: float, betas: tuple[float, float] = (0.9, 0.999), eps: float = 1e-8) -> None:
        self.lr, self.eps = float(lr), float(eps)
        self.beta1, self.beta2 = float(betas[0]), float(betas[1])
        self.step_count = 0
        self.exp_avg = 0.0
        self.exp_avg_sq = 0.0

    def step(self, value: float, grad: float) -> float:
        """``value`` after one Adam step along ``grad``."""
        self.step_count += 1
        self.exp_avg += (1.0 - self.beta1) * (grad - self.exp_avg)
        self.exp_avg_sq = self.beta2 * self.exp_avg_sq + (1.0 - self.beta2) * grad * grad
        bias_correction1 = 1.0 - self.beta1**self.step_count
        bias_correction2_sqrt = math.sqrt(1.0 - self.beta2**self.step_count)
        denom = math.sqrt(self.exp_avg_sq) / bias_correction2_sqrt + self.eps
        return value - self.lr / bias_correction1 * self.exp_avg / denom

    def state_dict(self) -> dict[str, Any]:
        return {"step": self.step_count, "exp_avg": self.exp_avg, "exp_avg_sq": self.exp_avg_sq, "lr": self.lr}

    def load_state_dict(self, state: dict[str, Any]) -> None:
        self.step_count = int(state["step"])
        self.exp_avg = float(state["exp_avg"])
        self.exp_avg_sq = float(state["exp_avg_sq"])


class VectorScalarAdam:
    """:class:`ScalarAdam` for S floats at once (float64 numpy, per-seed step counts)."""

    def __init__(self, n: int, lr: float, betas=(0.9, 0.999), eps: float = 1e-8) -> None:
        self.lr, self.eps = float(lr), float(eps)
        self.beta1, self.beta2 = float(betas[0]), float(betas[1])
        self.step_count = np.zeros(n, dtype=np.int64)
        self.exp_avg = np.zeros(n)
        self.exp_avg_sq = np.zeros(n)

    def step(self, value: np.ndarray, grad: np.ndarray, members: np.ndarray) -> np.ndarray:
        """``value`` after one Adam step along ``grad`` where ``members`` is set (unchanged elsewhere)."""
        m = members
        self.step_count[m] += 1
        self.exp_avg[m] += (1.0 - self.beta1) * (grad[m] - self.exp_avg[m])
        self.exp_avg_sq[m] = self.beta2 * self.exp_avg_sq[m] + (1.0 - self.beta2) * grad[m] * grad[m]
        t = self.step_count[m].astype(np.float64)
        bias_correction1 = 1.0 - np.power(self.beta1, t)
        bias_correction2_sqrt = np.sqrt(1.0 - np.power(self.beta2, t))
        denom = np.sqrt(self.exp_avg_sq[m]) / bias_correction2_sqrt + self.eps
        out = value.copy()
        out[m] = value[m] - self.lr / bias_correction1 * self.exp_avg[m] / denom
        return out
