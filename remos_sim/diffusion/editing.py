"""Editing by known values (App. D.4): pose completion (Eq. D.1) and in-betweening (Eq. D.2).

Known entries of X^(0) are never denoised: at every step the sampler feeds their forward-diffused
values (Eq. 1, with one noise draw eps fixed for the whole run - "the identical noise vectors as the
ones used during forward diffusion") as the network input, and replaces them in every X^(0) estimate,
so the result holds them exactly. Window-by-window synthesis uses the same mechanism: the overlap
frames of the previous window are the known keyframes of the next one.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Iterable

import torch
from torch import Tensor

from remos_sim.diffusion.schedule import NoiseSchedule


@dataclasses.dataclass(frozen=True)
class Known:
    """Known entries of the sample, in the sampler's (standardized) space.

    Attributes:
      values: (B, N, J, 3) the known values (entries outside `mask` are ignored).
      mask: bool, broadcastable to `values`; True where the value is known.
    """

    values: Tensor
    mask: Tensor

    def __post_init__(self) -> None:
        torch.broadcast_shapes(self.mask.shape, self.values.shape)  # raises on a shape mismatch
        object.__setattr__(self, "mask", self.mask.to(device=self.values.device, dtype=torch.bool))

    def apply_input(self, z_t: Tensor, t: Tensor, schedule: NoiseSchedule, noise: Tensor) -> Tensor:
        """z_t with the known entries set to q_sample(values, t, noise) (Eq. 1, fixed noise)."""
        return torch.where(self.mask, schedule.q_sample(self.values, t, noise), z_t)

    def apply_output(self, z0: Tensor) -> Tensor:
        """z0 with the known entries set to their values exactly."""
        return torch.where(self.mask, self.values, z0)

    def any(self) -> bool:
        return bool(self.mask.any())


def joint_mask(num_frames: int, num_joints: int, joints: Iterable[int]) -> Tensor:
    """Eq. D.1: (N, J, 1) bool, True for the controlled joints on all frames."""
    m = torch.zeros(num_frames, num_joints, 1, dtype=torch.bool)
    idx = list(joints)
    _check(idx, num_joints, "joint")
    m[:, idx] = True
    return m


def frame_mask(num_frames: int, num_joints: int, frames: Iterable[int]) -> Tensor:
    """Eq. D.2: (N, J, 1) bool, True for every joint of the keyframes."""
    m = torch.zeros(num_frames, num_joints, 1, dtype=torch.bool)
    idx = list(frames)
    _check(idx, num_frames, "frame")
    m[idx] = True
    return m


def _check(idx: list[int], n: int, what: str) -> None:
    bad = [i for i in idx if not -n <= i < n]
    if bad:
        raise IndexError(f"{what} indices {bad} out of range for {n} {what}s")


def combine(*knowns: Known | None) -> Known | None:
    """One Known from several (later ones win where masks overlap); None if all are None."""
    ks = [k for k in knowns if k is not None]
    if not ks:
        return None
    values, mask = ks[0].values, ks[0].mask
    for k in ks[1:]:
        values = torch.where(k.mask, k.values, values)
        mask = mask | k.mask
    return Known(values, mask)
