"""Adam on flat parameter buffers, and Adam on one Python float (the temperature).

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
from collections.abc import Iterable
from typing import Any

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
        for p, view in zip(self.params, self._grad_views):
            if p.grad is not view:
                p.grad = view
        self.grad.zero_()


class FlatAdam:
    """Adam on a :class:`FlatParameters` buffer (``torch.optim.Adam``'s update, see the module doc)."""

    def __init__(self, flat: FlatParameters, lr: float, betas: tuple[float, float] = (0.9, 0.999), eps: float = 1e-8):
        if flat.grad is None:
            raise ValueError("FlatAdam needs FlatParameters with gradients")
        self.flat = flat
        self.lr, self.eps = float(lr), float(eps)
        self.beta1, self.beta2 = float(betas[0]), float(betas[1])
        self.step_count = 0
        self.exp_avg = torch.zeros_like(flat.data)
        self.exp_avg_sq = torch.zeros_like(flat.data)
        self._step_tensor = torch.zeros((), dtype=flat.data.dtype)

    def zero_grad(self) -> None:
        self.flat.zero_grad()

    @torch.no_grad()
    def step(self) -> None:
        self.step_count += 1
        if _HAS_FUSED_ADAM:
            self._step_tensor.fill_(self.step_count)
            torch._fused_adam_(
                [self.flat.data], [self.flat.grad], [self.exp_avg], [self.exp_avg_sq], [], [self._step_tensor],
                amsgrad=False, lr=self.lr, beta1=self.beta1, beta2=self.beta2, weight_decay=0.0, eps=self.eps,
                maximize=False,
            )  # fmt: skip
            return
        grad = self.flat.grad
        self.exp_avg.lerp_(grad, 1.0 - self.beta1)
        self.exp_avg_sq.mul_(self.beta2).addcmul_(grad, grad, value=1.0 - self.beta2)
        bias_correction1 = 1.0 - self.beta1**self.step_count
        bias_correction2_sqrt = math.sqrt(1.0 - self.beta2**self.step_count)
        denom = (self.exp_avg_sq.sqrt() / bias_correction2_sqrt).add_(self.eps)
        self.flat.data.addcdiv_(self.exp_avg, denom, value=-self.lr / bias_correction1)

    def state_dict(self) -> dict[str, Any]:
        return {
            "step": self.step_count,
            "exp_avg": self.exp_avg.clone(),
            "exp_avg_sq": self.exp_avg_sq.clone(),
            "lr": self.lr,
            "betas": [self.beta1, self.beta2],
            "eps": self.eps,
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
