"""The guidance hook of Eq. 11: X^(0) <- X^(0) - gamma * grad G(X^(0)) at every sampling step.

A hook is any callable ``hook(z0, t) -> z0`` applied to the network's X^(0) estimate before the
sampler's update. :class:`GradientGuidance` is the hook of Eq. 11 for a differentiable objective
G(z0, t) -> scalar (autograd gives the gradient) or for a function that returns the gradient itself
(e.g. a Warp kernel with its own adjoint). This module knows no network, no motion and no simulator.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable, Sequence

import torch
from torch import Tensor

Hook = Callable[[Tensor, Tensor], Tensor]
Objective = Callable[[Tensor, Tensor], Tensor]


@dataclasses.dataclass(frozen=True, kw_only=True)
class GradientGuidance:
    """Eq. 11 for one objective.

    Attributes:
      objective: G(z0 (B, ...), t (B,)) -> scalar tensor, differentiable in z0; or None with `gradient`.
      gradient: dG/dz0 (z0, t) -> tensor like z0, used instead of autograd when given.
      gamma: the guidance scale (the paper's spatial guidance uses 1e-3).
    """

    gamma: float
    objective: Objective | None = None
    gradient: Callable[[Tensor, Tensor], Tensor] | None = None

    def __post_init__(self) -> None:
        if (self.objective is None) == (self.gradient is None):
            raise ValueError("give exactly one of `objective` and `gradient`")

    def grad(self, z0: Tensor, t: Tensor) -> Tensor:
        """dG/dz0 at z0 (no graph is kept)."""
        if self.gradient is not None:
            return self.gradient(z0.detach(), t).detach()
        with torch.enable_grad():
            z = z0.detach().requires_grad_(True)
            g = self.objective(z, t)  # type: ignore[misc]
            if g.dim() != 0:
                raise ValueError(f"a guidance objective must return a scalar, got shape {tuple(g.shape)}")
            if not g.requires_grad:  # G does not depend on z0 here (e.g. no hand interacts)
                return torch.zeros_like(z0)
            (dz,) = torch.autograd.grad(g, z, allow_unused=True)
        return torch.zeros_like(z0) if dz is None else dz

    def __call__(self, z0: Tensor, t: Tensor) -> Tensor:
        return z0 - self.gamma * self.grad(z0, t)


def apply_hooks(z0: Tensor, t: Tensor, hooks: Sequence[Hook]) -> Tensor:
    """The hooks applied in order."""
    for h in hooks:
        z0 = h(z0, t)
    return z0
