"""Small vectorized geometry for the generator: rotations, smooth ramps, segment distances.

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


def _dot3(x: np.ndarray, y: np.ndarray) -> np.ndarray:
    """(...) x . y over the last axis of (..., 3) arrays (broadcast), summed in index order.

    Elementwise products and sums round the same whatever the arrays' layout (einsum's do not:
    it picks fused kernels by stride), so a subset of rows gives the same bits as the whole."""
    return x[..., 0] * y[..., 0] + x[..., 1] * y[..., 1] + x[..., 2] * y[..., 2]


def segment_distance(p0: np.ndarray, p1: np.ndarray, q0: np.ndarray, q1: np.ndarray) -> np.ndarray:
    """(...) closest distance [m] between segments p0-p1 and q0-q1 (all (..., 3), broadcast).

    Exact for every configuration, parallel and degenerate segments included: the clamped
    closed form of Ericson (Real-Time Collision Detection, 5.1.9), vectorized. The squared
    lengths are taken at each segment set's own shape before broadcasting (this is the
    generator's hot spot: fingers against a partner's capsules, bench/bench_synth.py).
    """
    d1, d2, r = p1 - p0, q1 - q0, p0 - q0
    a, e = _dot3(d1, d1), _dot3(d2, d2)  # at each segment set's own shape, before broadcasting
    f, c, b = _dot3(d2, r), _dot3(d1, r), _dot3(d1, d2)
    eps = 1e-12
    a_ok, e_ok = a > eps, e > eps
    # Degenerate (point-like) segments need their own cases; where there are none (the body
    # capsules: the masks are all true) those passes would select what they are given.
    a_all, e_all = bool(a_ok.all()), bool(e_ok.all())
    a, e = np.broadcast_to(a, b.shape), np.broadcast_to(e, b.shape)
    a_safe = a if a_all else np.where(a_ok, a, 1.0)
    denom = a * e - b * b
    d_ok = denom > eps
    s = np.where(d_ok, np.clip((b * f - c * e) / np.where(d_ok, denom, 1.0), 0.0, 1.0), 0.0)
    if not a_all:
        s = np.where(a_ok, s, 0.0)
    t = (b * s + f) / e if e_all else np.where(e_ok, (b * s + f) / np.where(e_ok, e, 1.0), 0.0)
    # t outside [0, 1]: clamp it and recompute s for the clamped t.
    t_c = np.clip(t, 0.0, 1.0)
    s = np.where(t != t_c, np.clip((t_c * b - c) / a_safe, 0.0, 1.0), s)
    if not e_all:  # a point-like q: t = 0 and s from projecting q0 on p.
        s = np.where(e_ok, s, np.clip(-c / a_safe, 0.0, 1.0))
    if not a_all:
        s = np.where(a_ok, s, 0.0)
    t = t_c if e_all else np.where(e_ok, t_c, 0.0)
    # |r + s d1 - t d2|, one coordinate at a time.
    out = None
    for i in range(3):
        di = r[..., i] + s * d1[..., i] - t * d2[..., i]
        out = di * di if out is None else out + di * di
    return np.sqrt(out)
