"""An exponential moving average of a model's weights, the weights a diffusion model is sampled with.

After every optimizer step, each floating-point parameter and buffer w moves its shadow copy
``w_ema <- d w_ema + (1 - d) w`` with ``d = min(decay, (1 + n) / (10 + n))`` after n updates (a warm-up
that lets the average follow the fast early changes; Tarvainen and Valpola 2017, the usual practice of
DDPM and its successors). The average smooths out the step-to-step noise of a short, high-learning-rate
training, which a sample from the last iterate carries.
"""

from __future__ import annotations

import torch
from torch import Tensor


class WeightEMA:
    """The shadow weights of one model (a dict of its floating-point state, on the model's devices)."""

    def __init__(self, model: torch.nn.Module, decay: float) -> None:
        if not 0.0 < decay < 1.0:
            raise ValueError(f"the EMA decay must be in (0, 1), got {decay}")
        self.decay = decay
        self.reset(model)

    def reset(self, model: torch.nn.Module) -> None:
        """Starts the average afresh at the model's current weights."""
        self.updates = 0
        self.shadow: dict[str, Tensor] = {k: v.detach().clone() for k, v in model.state_dict().items()
                                          if v.is_floating_point()}

    @torch.no_grad()
    def update(self, model: torch.nn.Module) -> None:
        """One step of the average toward the model's current weights."""
        self.updates += 1
        d = min(self.decay, (1.0 + self.updates) / (10.0 + self.updates))
        state = model.state_dict()
        for k, w in self.shadow.items():
            w.mul_(d).add_(state[k].detach(), alpha=1.0 - d)

    def copy_to(self, model: torch.nn.Module) -> None:
        """Loads the shadow weights into `model` (its other state unchanged)."""
        model.load_state_dict({**model.state_dict(), **self.shadow})

    def load(self, shadow: dict[str, Tensor], updates: int) -> None:
        """Restores a saved average (same keys and shapes)."""
        if shadow.keys() != self.shadow.keys():
            raise KeyError(f"the saved EMA holds other weights ({sorted(set(shadow) ^ set(self.shadow))[:3]}...)")
        for k, w in self.shadow.items():
            w.copy_(shadow[k])
        self.updates = int(updates)
