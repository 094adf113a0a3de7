"""Finger kinematics in the hand frame, and curling fingers until they touch the partner's hand.

Hand frame (columns of a (3, 3) matrix, world): e1 along the hand (wrist to knuckles), e2 toward
the thumb side, e3 the palm normal (the way the palm faces). Fingers flex toward e3 (they close
over the palm), spread about e3, and the thumb swings across the palm as it curls.
"""

from __future__ import annotations

import numpy as np

from remos_sim.capsules import segment_distance
from remos_sim.motion.normalize import heading_axes
from remos_sim.skeleton import SMPLH52
from remos_sim.synth.body import Body, hand_for_arm
from remos_sim.synth.geometry import normalize

# (2, 5, 3) smplh52 finger joint indices per side (left, right), in (finger, k) order.
FINGER_IDX = np.array([[[SMPLH52.index(f"{s}_{f}{k}") for k in (1, 2, 3)]
                        for f in ("index", "middle", "pinky", "ring", "thumb")] for s in ("left", "right")])

# Flexion at full curl [rad]: knuckle (MCP) and middle joint (PIP); spread: abduction per unit [rad].
_MCP, _PIP = np.deg2rad(80.0), np.deg2rad(95.0)
_SPREAD = np.deg2rad(np.array([9.0, 0.0, -18.0, -9.0, 20.0]))
_THUMB_MCP, _THUMB_IP = np.deg2rad(45.0), np.deg2rad(60.0)
_TIP = 0.8  # the fingertip capsule runs 0.8 of the middle phalanx past the last joint (capsules.py)
_FINGER_R = np.array([0.009, 0.009, 0.008, 0.0085, 0.011])  # capsules.py radii, smplh52 finger order


def finger_joints(wrist: np.ndarray, frame: np.ndarray, body: Body, curl: np.ndarray, spread: np.ndarray) -> np.ndarray:
    """(..., 5, 3, 3) knuckle, middle and distal joint of each finger, world [m].

    Args:
      wrist: (..., 3) wrist positions [m].
      frame: (..., 3, 3) hand frames, columns e1, e2, e3.
      curl: (..., 5) flexion in [0, 1] (0 straight, 1 a fist) per finger, smplh52 order.
      spread: (...) finger abduction (0 together, 1 spread wide).
    """
    e1, e2, e3 = frame[..., :, 0], frame[..., :, 1], frame[..., :, 2]
    base = wrist[..., None, :] + np.einsum("...ij,fj->...fi", frame, body.finger_base)  # (..., 5, 3)
    ab = _SPREAD * spread[..., None]  # (..., 5)
    d0 = np.cos(ab)[..., None] * e1[..., None, :] + np.sin(ab)[..., None] * e2[..., None, :]
    flex = e3[..., None, :].repeat(5, -2)
    # The thumb points out between e1 and e2 and closes across the palm.
    thumb0 = normalize(0.55 * e1 + 0.75 * e2 + 0.30 * e3)
    thumb0 = normalize(np.cos(ab[..., 4:5]) * thumb0 + np.sin(ab[..., 4:5]) * e2)
    d0[..., 4, :] = thumb0
    tf = e3 - 0.6 * e2
    tf = normalize(tf - np.sum(tf * thumb0, -1, keepdims=True) * thumb0)
    flex[..., 4, :] = tf
    a1 = curl * _MCP
    a2 = curl * (_MCP + _PIP)
    a1[..., 4] = curl[..., 4] * _THUMB_MCP
    a2[..., 4] = curl[..., 4] * (_THUMB_MCP + _THUMB_IP)
    dir1 = np.cos(a1)[..., None] * d0 + np.sin(a1)[..., None] * flex
    dir2 = np.cos(a2)[..., None] * d0 + np.sin(a2)[..., None] * flex
    j2 = base + body.phalanx[:, 0, None] * dir1
    j3 = j2 + body.phalanx[:, 1, None] * dir2
    return np.stack([base, j2, j3], -2)


def relaxed_fingers(joints_w: np.ndarray, *, curl: float = 0.3, spread: float = 0.15) -> np.ndarray:
    """(N, 52, 3) smplh52 joints [m]: `joints_w` (N, 52, 3) with both hands' finger joints replaced by the
    generator's relaxed hand on its body joints (the given fingers are not read).

    Each hand as the generator holds it at rest: along its forearm (elbow to wrist), the palm toward the
    body's midline (the hip line's sideways axis; the facing direction where the forearm lies along it),
    every finger curled `curl` and spread `spread`, sized for the arm's length (:func:`hand_for_arm`). For a body-only
    person (a BVH without fingers) this puts hands where its arms point.
    """
    x = np.array(joints_w, dtype=np.float64)
    left, forward = heading_axes(x, SMPLH52)  # (N, 3) each
    for k, (side, sign) in enumerate((("left", 1.0), ("right", -1.0))):
        elbow, wrist = x[:, SMPLH52.index(f"{side}_elbow")], x[:, SMPLH52.index(f"{side}_wrist")]
        e1 = normalize(wrist - elbow)
        n = -sign * left  # the palm faces the midline
        # both orthogonal to e1; the small forward share decides only where the forearm lies sideways
        e3 = normalize(n - np.sum(n * e1, -1, keepdims=True) * e1
                       + 0.1 * (forward - np.sum(forward * e1, -1, keepdims=True) * e1))
        e2 = np.cross(e3, e1) if k == 0 else np.cross(e1, e3)  # toward the thumb
        shoulder = x[:, SMPLH52.index(f"{side}_shoulder")]
        arm = np.linalg.norm(elbow - shoulder, axis=-1) + np.linalg.norm(wrist - elbow, axis=-1)
        hand = hand_for_arm(float(np.median(arm)))
        fj = finger_joints(wrist, np.stack([e1, e2, e3], -1), hand, np.full((len(x), 5), curl),
                           np.full(len(x), spread))
        x[:, FINGER_IDX[k].reshape(-1)] = fj.reshape(len(x), 15, 3)
    return x


def finger_segments(joints: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The moving finger capsules of `joints` (..., 5, 3, 3): start, end (..., 5, 3, 3) and radii (5, 3)."""
    j1, j2, j3 = joints[..., 0, :], joints[..., 1, :], joints[..., 2, :]
    tip = j3 + _TIP * (j3 - j2)
    start = np.stack([j1, j2, j3], -2)
    end = np.stack([j2, j3, tip], -2)
    r = np.stack([_FINGER_R, _FINGER_R, 0.9 * _FINGER_R], -1)
    return start, end, r


def contact_curl(
    wrist: np.ndarray,
    frame: np.ndarray,
    body: Body,
    max_curl: np.ndarray,
    spread: np.ndarray,
    other_a: np.ndarray,
    other_b: np.ndarray,
    other_r: np.ndarray,
    *,
    gap: float = 0.001,
    steps: int = 7,
    lowest: float = -0.3,
    nearest: int = 12,
) -> np.ndarray:
    """(M, 5) the largest curl <= `max_curl` (M, 5) at which each finger stays `gap` [m] off the partner.

    The partner's capsules are segments `other_a`, `other_b` (M, P, 3) with radii `other_r` (P,);
    per frame only the `nearest` of them to the knuckles are tested.
    Curls are swept up from `lowest` (fingers bent back, away from the palm) to `max_curl`; from the
    first sample where a finger is clear of the partner, the first sample that touches again stops
    it, placed on the contact by interpolating the signed surface distance between the last free
    and the first touching sample, so the finger rests on the partner's surface (touching, never
    passing through). A finger never clear of the partner gets `lowest`.
    """
    if other_a.shape[1] > nearest:
        # Only the partner capsules nearest the knuckles can be reached by a finger (<= 0.12 m out).
        knuckle = wrist + np.einsum("mij,j->mi", frame, body.finger_base[1])
        dw = segment_distance(knuckle[:, None], knuckle[:, None], other_a, other_b) - other_r
        keep = np.argpartition(dw, nearest - 1, axis=1)[:, :nearest]  # (M, K)
        other_a = np.take_along_axis(other_a, keep[..., None], 1)
        other_b = np.take_along_axis(other_b, keep[..., None], 1)
        other_r = other_r[keep][:, None, None, None, :]

    def surface(c: np.ndarray, rows: np.ndarray | None = None) -> np.ndarray:
        """(R, K, 5) signed surface distance minus `gap` of each finger at curls `c` (R, K, 5), for the
        frames `rows` (R,) (default all M)."""
        R, K = c.shape[:2]
        w, fr, sp, oa, ob, orr = wrist, frame, spread, other_a, other_b, other_r
        if rows is not None:
            w, fr, sp, oa, ob = w[rows], fr[rows], sp[rows], oa[rows], ob[rows]
            orr = orr[rows] if orr.ndim > 1 else orr
        j = finger_joints(
            np.broadcast_to(w[:, None], (R, K, 3)),
            np.broadcast_to(fr[:, None], (R, K, 3, 3)),
            body,
            c,
            np.broadcast_to(sp[:, None], (R, K)),
        )
        s, e, r = finger_segments(j)  # (R, K, 5, 3 segs, 3)
        d = segment_distance(s[..., None, :], e[..., None, :], oa[:, None, None, None], ob[:, None, None, None])
        return (d - r[None, None, :, :, None] - orr).min(axis=(-1, -2)) - gap

    frac = np.linspace(0.0, 1.0, steps)
    cand = lowest + (max_curl[:, None, :] - lowest) * frac[None, :, None]  # (M, K, 5), ascending
    sd = surface(cand)
    free = sd >= 0.0
    k_free = np.where(free.any(1), free.argmax(1), steps)  # (M, 5) first sample clear of the partner
    # First touching sample after the finger got clear: where closing further would pass through.
    after = free | (np.arange(steps)[None, :, None] < k_free[:, None, :])
    k_hit = np.where((~after).any(1), (~after).argmax(1), steps)
    out = max_curl.copy()
    out[k_free == steps] = lowest
    m_idx, f_idx = np.nonzero((k_hit < steps) & (k_free < steps))
    k1 = k_hit[m_idx, f_idx]
    s0, s1 = sd[m_idx, k1 - 1, f_idx], sd[m_idx, k1, f_idx]
    c0, c1 = cand[m_idx, k1 - 1, f_idx], cand[m_idx, k1, f_idx]
    rows, at = np.unique(m_idx, return_inverse=True)  # only the frames with a finger to place
    for it in range(4):  # bisection, then a secant step, on the bracket [free, touching]
        c = 0.5 * (c0 + c1) if it < 3 else c0 + np.clip(s0 / np.maximum(s0 - s1, 1e-9), 0.0, 1.0) * (c1 - c0)
        trial = out.copy()
        trial[m_idx, f_idx] = c
        sc = surface(trial[rows][:, None, :], rows)[at, 0, f_idx]
        hit = sc < 0.0
        c1, s1 = np.where(hit, c, c1), np.where(hit, sc, s1)
        c0, s0 = np.where(hit, c0, c), np.where(hit, s0, sc)
    out[m_idx, f_idx] = c0  # the free end of the bracket: resting on the partner, never through
    return out
