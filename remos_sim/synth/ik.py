"""Two-bone inverse kinematics (hip-knee-ankle, shoulder-elbow-wrist) at exact bone lengths."""

from __future__ import annotations

import numpy as np

from remos_sim.synth.geometry import normalize

_REACH = 0.999  # the straightest a limb gets, as a fraction of its full length


def two_bone_ik(
    root: np.ndarray, target: np.ndarray, pole: np.ndarray, l1: float, l2: float
) -> tuple[np.ndarray, np.ndarray]:
    """Middle and end joint (..., 3) of a two-bone chain from `root` toward `target` (..., 3) [m].

    The chain bends in the plane of root, target and `pole` (a direction (..., 3) the middle joint
    points to: the knee forward, the elbow back and out). A target out of reach is clamped onto the
    sphere the chain can reach (and a target too close pushed out), so ``|mid - root| = l1`` and
    ``|end - mid| = l2`` always hold; ``end`` equals `target` wherever the target is reachable.
    """
    d_vec = target - root
    dist = np.linalg.norm(d_vec, axis=-1)
    lo, hi = abs(l1 - l2) * 1.001 + 1e-6, _REACH * (l1 + l2)
    d = np.clip(dist, lo, hi)
    u = normalize(np.where(dist[..., None] > 1e-9, d_vec, pole))
    cos_a = np.clip((l1 * l1 + d * d - l2 * l2) / (2.0 * l1 * d), -1.0, 1.0)
    sin_a = np.sqrt(1.0 - cos_a * cos_a)
    v = pole - np.sum(pole * u, -1, keepdims=True) * u
    # A pole along the limb gives no bend plane: fall back on any perpendicular direction.
    alt = np.cross(u, np.array([0.0, 0.0, 1.0]))
    alt = np.where(np.linalg.norm(alt, axis=-1, keepdims=True) > 1e-6, alt, np.cross(u, [1.0, 0.0, 0.0]))
    v = normalize(np.where(np.linalg.norm(v, axis=-1, keepdims=True) > 1e-6, v, alt))
    mid = root + l1 * (cos_a[..., None] * u + sin_a[..., None] * v)
    end = root + d[..., None] * u
    return mid, end
