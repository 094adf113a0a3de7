"""Samplers for an x0-predicting denoiser: DDPM (Eq. 2, all T steps), DDIM (10-50 steps), direct.

The sampler gets a callable ``denoiser(z_t (B, ...), t (B,) long) -> z0_hat (B, ...)`` and never sees
the network. At every step: known entries of z_t are set to their forward-diffused values (editing,
Eq. D.1/D.2), the denoiser predicts X^(0), the hooks (guidance, Eq. 11) move it, known entries are
put back exactly, then the update to the next step.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable, Sequence
from typing import Literal

import numpy as np
import torch
from torch import Tensor

from remos_sim.diffusion.editing import Known
from remos_sim.diffusion.guidance import Hook, apply_hooks
from remos_sim.diffusion.schedule import NoiseSchedule

Denoiser = Callable[[Tensor, Tensor], Tensor]
Callback = Callable[[int, int], None]
KINDS = ("ddpm", "ddim")


@dataclasses.dataclass(frozen=True, kw_only=True)
class SamplerConfig:
    """Attributes:
      kind: ``ddpm`` (ancestral sampling over all T steps, Eq. 2) or ``ddim`` (Song et al., `steps` steps).
      steps: DDIM steps (ignored by ``ddpm``, which always runs T).
      eta: DDIM stochasticity: 0 deterministic, 1 DDPM-like noise.
    """

    kind: Literal["ddpm", "ddim"] = "ddim"
    steps: int = 50
    eta: float = 0.0

    def __post_init__(self) -> None:
        if self.kind not in KINDS:
            raise ValueError(f"sampler must be one of {KINDS}, got {self.kind!r}")
        if self.steps < 1:
            raise ValueError(f"steps must be >= 1, got {self.steps}")
        if self.eta < 0:
            raise ValueError(f"eta must be >= 0, got {self.eta}")


def timesteps(schedule: NoiseSchedule, config: SamplerConfig) -> list[int]:
    """The descending steps the sampler visits: all T for DDPM; `steps` evenly spaced from T-1 to 0 for
    DDIM (the first step is T-1, where the training noise level matches the N(0, I) start)."""
    if config.kind == "ddpm":
        return list(range(schedule.T - 1, -1, -1))
    k = min(config.steps, schedule.T)
    return [int(s) for s in np.unique(np.round(np.linspace(0, schedule.T - 1, k)).astype(np.int64))[::-1]]


def _randn(shape: Sequence[int], generator: torch.Generator | None, device, dtype) -> Tensor:
    return torch.randn(tuple(shape), generator=generator, device=device, dtype=dtype)


def sample(
    denoiser: Denoiser,
    shape: Sequence[int],
    schedule: NoiseSchedule,
    config: SamplerConfig = SamplerConfig(),
    *,
    generator: torch.Generator | None = None,
    hooks: Sequence[Hook] = (),
    known: Known | None = None,
    device: torch.device | str = "cpu",
    dtype: torch.dtype = torch.float32,
    callback: Callback | None = None,
) -> Tensor:
    """Draws samples of `shape` (B, ...) by reverse diffusion; returns the final X^(0) (B, ...).

    Args:
      denoiser: the x0 predictor f(z_t, t).
      schedule: the noise schedule the denoiser was trained with.
      config: which sampler and how many steps.
      generator: the source of all noise (initial z_T, fixed editing noise, per-step noise).
      hooks: applied to each X^(0) estimate in order (Eq. 11 guidance).
      known: entries held fixed (Eq. D.1/D.2); they come out exactly.
      callback: called as callback(i, total) after each step.
    """
    shape = tuple(shape)
    z = _randn(shape, generator, device, dtype)  # z_T ~ N(0, I)
    eps_known = _randn(shape, generator, device, dtype) if known is not None else None
    steps = timesteps(schedule, config)
    z0 = z
    for i, t in enumerate(steps):
        tt = torch.full((shape[0],), t, dtype=torch.long, device=device)
        if known is not None:
            z = known.apply_input(z, tt, schedule, eps_known)
        with torch.no_grad():
            z0 = denoiser(z, tt)
        z0 = apply_hooks(z0, tt, hooks)
        if known is not None:
            z0 = known.apply_output(z0)
        t_prev = steps[i + 1] if i + 1 < len(steps) else -1
        if config.kind == "ddpm":
            z = _ddpm_step(schedule, z0, z, tt, t, generator)
        else:
            z = _ddim_step(schedule, z0, z, tt, t, t_prev, config.eta, generator)
        if callback is not None:
            callback(i + 1, len(steps))
    return z0 if known is None else known.apply_output(z0)


def _ddpm_step(schedule: NoiseSchedule, z0: Tensor, z_t: Tensor, tt: Tensor, t: int,
               generator: torch.Generator | None) -> Tensor:
    """z_{t-1} ~ q(z_{t-1} | z_t, z0_hat) (Eq. 2 with the x0 estimate); at t = 0 the mean is z0_hat."""
    mean, _, log_var = schedule.posterior(z0, z_t, tt)
    if t == 0:
        return mean
    noise = torch.randn(z_t.shape, generator=generator, device=z_t.device, dtype=z_t.dtype)
    return mean + torch.exp(0.5 * log_var) * noise


def _ddim_step(schedule: NoiseSchedule, z0: Tensor, z_t: Tensor, tt: Tensor, t: int, t_prev: int, eta: float,
               generator: torch.Generator | None) -> Tensor:
    """DDIM (Song et al. 2021, Eq. 12) from step t to t_prev with the x0 estimate."""
    a_t, a_prev = schedule.abar(t), schedule.abar(t_prev)
    eps = schedule.eps_from_z0(z_t, tt, z0)
    sigma = eta * math.sqrt((1.0 - a_prev) / (1.0 - a_t) * (1.0 - a_t / a_prev))
    dir_coef = math.sqrt(max(1.0 - a_prev - sigma**2, 0.0))
    z = math.sqrt(a_prev) * z0 + dir_coef * eps
    if sigma > 0:
        z = z + sigma * torch.randn(z_t.shape, generator=generator, device=z_t.device, dtype=z_t.dtype)
    return z


def regress(
    denoiser: Denoiser,
    shape: Sequence[int],
    *,
    hooks: Sequence[Hook] = (),
    known: Known | None = None,
    device: torch.device | str = "cpu",
    dtype: torch.dtype = torch.float32,
) -> Tensor:
    """The ``no-diffusion`` ablation: one call f(0, t = 0), then the hooks and the known values."""
    shape = tuple(shape)
    tt = torch.zeros(shape[0], dtype=torch.long, device=device)
    with torch.no_grad():
        z0 = denoiser(torch.zeros(shape, device=device, dtype=dtype), tt)
    z0 = apply_hooks(z0, tt, hooks)
    return z0 if known is None else known.apply_output(z0)
