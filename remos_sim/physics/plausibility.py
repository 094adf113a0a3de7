"""Physical plausibility metrics (SPEC "Metrics") on joint-position arrays.

All functions take world joint positions [m] (Z up, ground at z = 0) and the skeleton, and measure
on the body capsules of :func:`remos_sim.capsules.body_capsules`, so the kinematic input and the
simulated result are measured the same way. Lengths are reported in mm unless a name says otherwise.
"""

from __future__ import annotations

import numpy as np

from remos_sim.capsules import body_capsules
from remos_sim.skeleton import Skeleton

FLOAT_TOLERANCE = 0.005  # [m] SPEC: floating above a 5 mm tolerance
FOOT_CONTACT_HEIGHT = 0.02  # [m] a foot whose lowest capsule point is below this is on the ground
TRACKED_DISTANCE = 0.5  # [m] PHC's rule: a frame is tracked within 0.5 m mean joint deviation


def capsule_lowest(positions: np.ndarray, skeleton: Skeleton) -> np.ndarray:
    """(..., C) lowest z [m] of each body capsule for joint positions (..., J, 3)."""
    caps = body_capsules(skeleton)
    p0, p1 = caps.segments(np.asarray(positions, dtype=np.float64))
    return np.minimum(p0[..., 2], p1[..., 2]) - caps.radius


def ground_penetration_mm(positions: np.ndarray, skeleton: Skeleton) -> np.ndarray:
    """(N,) depth of the lowest capsule point below the ground per frame [mm] (0 where above)."""
    return np.maximum(0.0, -capsule_lowest(positions, skeleton).min(axis=-1)) * 1000.0


def floating_mm(positions: np.ndarray, skeleton: Skeleton, *, tolerance: float = FLOAT_TOLERANCE) -> np.ndarray:
    """(N,) height of the lowest capsule point above the ground beyond `tolerance` [mm] per frame."""
    return np.maximum(0.0, capsule_lowest(positions, skeleton).min(axis=-1) - tolerance) * 1000.0


def foot_skating_mm(positions: np.ndarray, skeleton: Skeleton, *,
                    contact_height: float = FOOT_CONTACT_HEIGHT) -> np.ndarray:
    """(K,) horizontal displacement [mm] of a foot (mean of ankle and toe) over two frames, for every
    pair of consecutive frames in which that foot is on the ground (its lowest capsule point below
    `contact_height`) in both."""
    x = np.asarray(positions, dtype=np.float64)
    caps = body_capsules(skeleton)
    low = capsule_lowest(x, skeleton)
    out = []
    for side in range(2):
        a, t = skeleton.ankles[side], skeleton.toes[side]
        sel = [c for c in range(len(caps)) if caps.part[c] == "foot" and caps.a[c] in (a, t)]
        if not sel:
            sel = [c for c in range(len(caps)) if caps.b[c] in (a, t)]
        on = low[:, sel].min(axis=-1) < contact_height
        foot = 0.5 * (x[:, a, :2] + x[:, t, :2])
        both = on[1:] & on[:-1]
        out.append(np.linalg.norm(foot[1:] - foot[:-1], axis=-1)[both])
    return np.concatenate(out) * 1000.0


def _segment_distance(p0: np.ndarray, p1: np.ndarray, q0: np.ndarray, q1: np.ndarray) -> np.ndarray:
    """Distance between segments [p0, p1] and [q0, q1] (broadcast over leading axes, last axis 3)."""
    d1, d2, r = p1 - p0, q1 - q0, p0 - q0
    a = np.einsum("...i,...i", d1, d1)
    e = np.einsum("...i,...i", d2, d2)
    f = np.einsum("...i,...i", d2, r)
    c = np.einsum("...i,...i", d1, r)
    b = np.einsum("...i,...i", d1, d2)
    eps = 1e-12
    denom = a * e - b * b
    s = np.where(denom > eps, np.clip((b * f - c * e) / np.maximum(denom, eps), 0.0, 1.0), 0.0)
    s = np.where(a > eps, s, 0.0)
    t = np.where(e > eps, (b * s + f) / np.maximum(e, eps), 0.0)
    # clamp t and recompute s where needed
    t_c = np.clip(t, 0.0, 1.0)
    s = np.where(t != t_c, np.where(a > eps, np.clip((b * t_c - c) / np.maximum(a, eps), 0.0, 1.0), 0.0), s)
    t = t_c
    cp = p0 + s[..., None] * d1
    cq = q0 + t[..., None] * d2
    return np.linalg.norm(cp - cq, axis=-1)


def inter_person_penetration_mm(actor: np.ndarray, reactor: np.ndarray, skeleton: Skeleton) -> np.ndarray:
    """(N,) deepest capsule overlap between the two persons per frame [mm] (0 where apart)."""
    caps = body_capsules(skeleton)
    a0, a1 = caps.segments(np.asarray(actor, dtype=np.float64))
    b0, b1 = caps.segments(np.asarray(reactor, dtype=np.float64))
    dist = _segment_distance(a0[:, :, None], a1[:, :, None], b0[:, None], b1[:, None])  # (N, C, C)
    depth = caps.radius[:, None] + caps.radius[None, :] - dist
    return np.maximum(0.0, depth.max(axis=(1, 2))) * 1000.0


def tracking_error_mm(sim: np.ndarray, target: np.ndarray) -> np.ndarray:
    """(N,) mean joint distance between simulated and target joint positions per frame [mm]."""
    return np.linalg.norm(np.asarray(sim) - np.asarray(target), axis=-1).mean(axis=-1) * 1000.0


def tracked_share(sim: np.ndarray, target: np.ndarray, *, distance: float = TRACKED_DISTANCE) -> float:
    """Share of frames whose mean joint deviation is within `distance` [m] (PHC's success rule)."""
    return float((tracking_error_mm(sim, target) <= distance * 1000.0).mean())


def _stats(x: np.ndarray) -> dict[str, float]:
    x = np.asarray(x, dtype=np.float64)
    if x.size == 0:
        return {"mean": 0.0, "max": 0.0}
    return {"mean": float(x.mean()), "max": float(x.max())}


def person_report(positions: np.ndarray, skeleton: Skeleton) -> dict:
    """Ground penetration, floating and foot skating of one person [mm] (mean and max)."""
    return {
        "ground_penetration_mm": _stats(ground_penetration_mm(positions, skeleton)),
        "floating_mm": _stats(floating_mm(positions, skeleton)),
        "foot_skating_mm": _stats(foot_skating_mm(positions, skeleton)),
    }


def motion_report(persons: list[np.ndarray], skeleton: Skeleton) -> dict:
    """Per-person reports plus the inter-person penetration [mm] where there are two persons."""
    names = ("actor", "reactor")
    out: dict = {names[i]: person_report(p, skeleton) for i, p in enumerate(persons)}
    if len(persons) == 2:
        out["inter_person_penetration_mm"] = _stats(inter_person_penetration_mm(persons[0], persons[1], skeleton))
    return out
