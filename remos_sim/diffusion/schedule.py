"""The noise schedule (Sec. 3.1, Sec. 5.1): T steps, betas linear from 1e-4 to 0.02.

Reading of the paper: Sec. 5.1 says "alpha-bar changes linearly from 0.0002 to 0.02". alpha-bar is a
product of alphas in (0, 1), so it falls from ~1 towards 0 and cannot rise from 0.0002 to 0.02; the
numbers are a beta range, and we use Ho et al.'s linear betas from 1e-4 to 0.02 (the issue's reading),
here over T = 500 steps (alpha-bar_{T-1} ~ 6.6e-3).

``zero_snr`` (not in the paper; Lin et al. 2024, "Common diffusion noise schedules and sample steps
are flawed", Alg. 1) rescales sqrt(alpha-bar) so that it falls to exactly 0 at the last step and keeps
its first value: with the plain schedule, z_{T-1} still holds sqrt(6.6e-3) = 8 % of the clean motion,
a global offset shared by all N x J tokens that a network learns to read (where the reactor stands)
instead of reading the actor, and pure noise at sampling has none of it. With zero terminal SNR the
first step sees only noise in training too, and must place the reactor from the actor. The last beta
is then 1 (alpha_{T-1} = 0), which x0 prediction handles.

Steps are 0-based: t in [0, T). ``alphas_cumprod[t] = prod_{s <= t} (1 - beta_s)``. Every constant is
computed in float64 with numpy and cast once to float32 tensors.
"""

from __future__ import annotations

import dataclasses

import numpy as np
import torch
from torch import Tensor


@dataclasses.dataclass(frozen=True, kw_only=True)
class ScheduleConfig:
    T: int = 500
    beta_start: float = 1e-4
    beta_end: float = 0.02
    zero_snr: bool = False


def zero_terminal_snr(betas: np.ndarray) -> np.ndarray:
    """(T,) betas rescaled so that sqrt(alpha-bar) keeps its first value and ends at exactly 0 (float64)."""
    sq = np.sqrt(np.cumprod(1.0 - betas))
    first, last = sq[0], sq[-1]
    sq = (sq - last) * first / (first - last)
    ac = sq**2
    a = np.append(ac[0], ac[1:] / ac[:-1])
    return 1.0 - a


class NoiseSchedule:
    """Linear-beta DDPM schedule (optionally rescaled to zero terminal SNR). The float64 arrays are kept as
    ``*_64`` numpy attributes."""

    def __init__(self, *, T: int = 500, beta_start: float = 1e-4, beta_end: float = 0.02,
                 zero_snr: bool = False) -> None:
        if T < 2 or not 0 < beta_start < beta_end < 1:
            raise ValueError(f"need T >= 2 and 0 < beta_start < beta_end < 1, got {T}, {beta_start}, {beta_end}")
        self.T = int(T)
        self.beta_start, self.beta_end = float(beta_start), float(beta_end)
        self.zero_snr = bool(zero_snr)
        b = np.linspace(beta_start, beta_end, T, dtype=np.float64)
        if zero_snr:
            b = zero_terminal_snr(b)
        a = 1.0 - b
        ac = np.cumprod(a)
        ac_prev = np.append(1.0, ac[:-1])
        # q(x_{t-1} | x_t, x_0) (Ho et al. Eq. 6-7): variance and the two mean coefficients.
        post_var = b * (1.0 - ac_prev) / (1.0 - ac)
        self.betas_64 = b
        self.alphas_64 = a
        self.alphas_cumprod_64 = ac
        self.alphas_cumprod_prev_64 = ac_prev
        self.posterior_variance_64 = post_var
        self.posterior_mean_coef1_64 = b * np.sqrt(ac_prev) / (1.0 - ac)
        self.posterior_mean_coef2_64 = (1.0 - ac_prev) * np.sqrt(a) / (1.0 - ac)
        f = lambda x: torch.as_tensor(x, dtype=torch.float32)  # noqa: E731  (the one cast)
        self.betas = f(b)
        self.alphas_cumprod = f(ac)
        self.alphas_cumprod_prev = f(ac_prev)
        self.sqrt_alphas_cumprod = f(np.sqrt(ac))
        self.sqrt_one_minus_alphas_cumprod = f(np.sqrt(1.0 - ac))
        self.posterior_variance = f(post_var)
        # log variance clipped at t = 0 (where it is 0) by the t = 1 value, as in Ho et al.'s code.
        self.posterior_log_variance_clipped = f(np.log(np.append(post_var[1], post_var[1:])))
        self.posterior_mean_coef1 = f(self.posterior_mean_coef1_64)
        self.posterior_mean_coef2 = f(self.posterior_mean_coef2_64)

    @classmethod
    def from_config(cls, cfg) -> NoiseSchedule:
        """From any object with ``T``, ``beta_start``, ``beta_end`` and optionally ``zero_snr`` (ModelConfig,
        ScheduleConfig)."""
        return cls(T=cfg.T, beta_start=cfg.beta_start, beta_end=cfg.beta_end, zero_snr=getattr(cfg, "zero_snr", False))

    @staticmethod
    def _at(c: Tensor, t: Tensor, like: Tensor) -> Tensor:
        """c[t] shaped (B, 1, ..., 1) to broadcast against `like` (B, ...)."""
        t = torch.as_tensor(t, device=c.device).long().reshape(-1)
        v = c[t].to(device=like.device, dtype=like.dtype)
        return v.reshape(-1, *([1] * (like.dim() - 1)))

    def check_t(self, t: Tensor) -> None:
        if int(t.min()) < 0 or int(t.max()) >= self.T:
            raise ValueError(f"diffusion steps must lie in [0, {self.T}), got [{int(t.min())}, {int(t.max())}]")

    def q_sample(self, z0: Tensor, t: Tensor, noise: Tensor) -> Tensor:
        """Eq. 1: z_t = sqrt(abar_t) z0 + sqrt(1 - abar_t) eps, for (B, ...) z0 and (B,) long t."""
        a = self._at(self.sqrt_alphas_cumprod, t, z0)
        return a * z0 + self._at(self.sqrt_one_minus_alphas_cumprod, t, z0) * noise

    def posterior(self, z0: Tensor, z_t: Tensor, t: Tensor) -> tuple[Tensor, Tensor, Tensor]:
        """q(z_{t-1} | z_t, z0): (mean, variance, clipped log variance), each broadcastable to z_t."""
        mean = self._at(self.posterior_mean_coef1, t, z_t) * z0 + self._at(self.posterior_mean_coef2, t, z_t) * z_t
        return mean, self._at(self.posterior_variance, t, z_t), self._at(self.posterior_log_variance_clipped, t, z_t)

    def eps_from_z0(self, z_t: Tensor, t: Tensor, z0: Tensor) -> Tensor:
        """The noise implied by an x0 estimate: (z_t - sqrt(abar_t) z0) / sqrt(1 - abar_t)."""
        return (z_t - self._at(self.sqrt_alphas_cumprod, t, z_t) * z0) / self._at(
            self.sqrt_one_minus_alphas_cumprod, t, z_t
        )

    def abar(self, t: int) -> float:
        """alpha-bar at step t as a float64 number; 1.0 for t = -1 (the clean end of the chain)."""
        return 1.0 if t < 0 else float(self.alphas_cumprod_64[t])
