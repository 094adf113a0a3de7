"""Small vectorized geometry for the generator: rotations and smooth ramps (segment distances:
:func:`remos_sim.capsules.segment_distance`).

Frames: world is Z up. A person's local frame has x forward, y to the person's left, z up;
its heading is the yaw [rad] of local x in the world.
"""

from __future__ import annotations

import numpy as np


def normalize(v: np.ndarray, eps: float = 1e-12) -> np.ndarray:
    """`v` (..., 3) scaled to unit length along the last axis."""
    return v / np.maximum(np.linalg.norm(v, axis=-1, keepdims=True), eps)


def rot_z(a: np.ndarray) -> np.ndarray:
    """(..., 3, 3) rotations by yaw `a` (...) [rad] about world z."""
    a = np.asarray(a, dtype=np.float64)
    c, s, o, i = np.cos(a), np.sin(a), np.zeros_like(a), np.ones_like(a)
    return np.stack([np.stack([c, -s, o], -1), np.stack([s, c, o], -1), np.stack([o, o, i], -1)], -2)


def rot_y(a: np.ndarray) -> np.ndarray:
    """(..., 3, 3) rotations by pitch `a` (...) [rad] about y (positive tips x down toward -z)."""
    a = np.asarray(a, dtype=np.float64)
    c, s, o, i = np.cos(a), np.sin(a), np.zeros_like(a), np.ones_like(a)
    return np.stack([np.stack([c, o, s], -1), np.stack([o, i, o], -1), np.stack([-s, o, c], -1)], -2)


def rot_x(a: np.ndarray) -> np.ndarray:
    """(..., 3, 3) rotations by roll `a` (...) [rad] about x."""
    a = np.asarray(a, dtype=np.float64)
    c, s, o, i = np.cos(a), np.sin(a), np.zeros_like(a), np.ones_like(a)
    return np.stack([np.stack([i, o, o], -1), np.stack([o, c, -s], -1), np.stack([o, s, c], -1)], -2)


def apply(R: np.ndarray, v: np.ndarray) -> np.ndarray:
    """Rotates vectors `v` (..., 3) by `R` (..., 3, 3)."""
    return np.einsum("...ij,...j->...i", R, v)


def smoothstep(x: np.ndarray) -> np.ndarray:
    """C1 ramp from 0 (x <= 0) to 1 (x >= 1)."""
    x = np.clip(x, 0.0, 1.0)
    return x * x * (3.0 - 2.0 * x)


def window(t: np.ndarray, t0: float, t1: float, ramp_in: float, ramp_out: float | None = None) -> np.ndarray:
    """(N,) weight: 0 before t0 - ramp_in, 1 on [t0, t1], 0 after t1 + ramp_out [s]; smooth ramps."""
    ramp_out = ramp_in if ramp_out is None else ramp_out
    up = smoothstep((t - (t0 - ramp_in)) / max(ramp_in, 1e-9))
    down = 1.0 - smoothstep((t - t1) / max(ramp_out, 1e-9))
    return np.minimum(up, down)


def wrap_angle(a: np.ndarray) -> np.ndarray:
    """Angles [rad] wrapped to (-pi, pi]."""
    return np.pi - np.mod(np.pi - a, 2.0 * np.pi)


def yaw_toward(src_xy: np.ndarray, dst_xy: np.ndarray) -> np.ndarray:
    """(N,) heading [rad] from `src_xy` (N, 2) toward `dst_xy` (N, 2), continuous over frames."""
    d = dst_xy - src_xy
    return np.unwrap(np.arctan2(d[..., 1], d[..., 0]), axis=-1)
