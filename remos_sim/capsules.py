"""The body capsules of a person: one shape table shared by the generator, the MJCF and the kernels.

Each capsule spans a segment between two points placed along a bone, ``p(s) = x[a] + s (x[b] - x[a])``
for s in [s0, s1], with a radius [m]. ``s1 > 1`` extends past the child joint where the skeleton has no
joint at the end of a body part (the top of the head, a fingertip, a hand without fingers).
The MJCF builder, the synthetic generator's penetration checks and the differentiable contact terms
all read this table, so "penetration between body capsules" means the same thing everywhere; they
measure it with the one segment distance here (:func:`segment_distance`, :func:`segment_closest_points`).
"""

from __future__ import annotations

import dataclasses
from functools import cache

import numpy as np

from remos_sim.skeleton import Skeleton


@dataclasses.dataclass(frozen=True)
class CapsuleSet:
    """Capsules of one skeleton.

    Attributes:
      names: (C,) capsule names (the child joint's name, or a part name such as ``head``).
      a, b: (C,) joint indices that span each capsule's bone.
      s0, s1: (C,) where the segment starts and ends along the bone (0 at `a`, 1 at `b`).
      radius: (C,) capsule radii [m].
      part: (C,) body part: torso, head, arm, hand, finger, leg, foot.
    """

    names: tuple[str, ...]
    a: np.ndarray
    b: np.ndarray
    s0: np.ndarray
    s1: np.ndarray
    radius: np.ndarray
    part: tuple[str, ...]

    def __len__(self) -> int:
        return len(self.names)

    def segments(self, positions: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Capsule end points (..., C, 3) and (..., C, 3) [m] from joint positions (..., J, 3)."""
        xa, xb = positions[..., self.a, :], positions[..., self.b, :]
        d = xb - xa
        return xa + self.s0[:, None] * d, xa + self.s1[:, None] * d

    def surface_distance(self, x: np.ndarray, y: np.ndarray, ix: np.ndarray | slice = slice(None),
                         iy: np.ndarray | slice = slice(None)) -> np.ndarray:
        """(N, |ix|, |iy|) surface distances [m] (<= 0: overlap) between the capsules `ix` of the person
        with joints `x` (N, J, 3) [m] and the capsules `iy` of the person with joints `y` (N, J, 3) [m]."""
        xa, xb = self.segments(np.asarray(x, np.float64))
        ya, yb = self.segments(np.asarray(y, np.float64))
        d = segment_distance(xa[:, ix, None], xb[:, ix, None], ya[:, None, iy], yb[:, None, iy])
        return d - self.radius[ix][:, None] - self.radius[iy][None, :]


# (child joint, parent-side joint or None for the skeleton parent, s0, s1, radius [m], part)
_SMPLH_BODY = (
    ("pelvis_left", "pelvis", "left_hip", 0.3, 1.0, 0.09, "torso"),
    ("pelvis_right", "pelvis", "right_hip", 0.3, 1.0, 0.09, "torso"),
    ("spine1", "pelvis", "spine1", 0.0, 1.0, 0.095, "torso"),
    ("spine2", "spine1", "spine2", 0.0, 1.0, 0.10, "torso"),
    ("spine3", "spine2", "spine3", 0.0, 1.0, 0.11, "torso"),
    ("chest_left", "spine3", "left_collar", 0.0, 1.0, 0.07, "torso"),
    ("chest_right", "spine3", "right_collar", 0.0, 1.0, 0.07, "torso"),
    ("neck", "spine3", "neck", 0.3, 1.0, 0.055, "head"),
    ("head", "neck", "head", 1.0, 2.3, 0.095, "head"),
    ("left_shoulder", "left_collar", "left_shoulder", 0.0, 1.0, 0.055, "arm"),
    ("right_shoulder", "right_collar", "right_shoulder", 0.0, 1.0, 0.055, "arm"),
    ("left_elbow", "left_shoulder", "left_elbow", 0.0, 1.0, 0.045, "arm"),
    ("right_elbow", "right_shoulder", "right_elbow", 0.0, 1.0, 0.045, "arm"),
    ("left_wrist", "left_elbow", "left_wrist", 0.0, 1.0, 0.037, "arm"),
    ("right_wrist", "right_elbow", "right_wrist", 0.0, 1.0, 0.037, "arm"),
    ("left_knee", "left_hip", "left_knee", 0.0, 1.0, 0.065, "leg"),
    ("right_knee", "right_hip", "right_knee", 0.0, 1.0, 0.065, "leg"),
    ("left_ankle", "left_knee", "left_ankle", 0.0, 1.0, 0.05, "leg"),
    ("right_ankle", "right_knee", "right_ankle", 0.0, 1.0, 0.05, "leg"),
    ("left_foot", "left_ankle", "left_foot", -0.25, 1.25, 0.04, "foot"),
    ("right_foot", "right_ankle", "right_foot", -0.25, 1.25, 0.04, "foot"),
)
def _fingers(side: str) -> tuple[str, ...]:
    return tuple(
        f"{side}_{f}{k}" for f in ("index", "middle", "pinky", "ring", "thumb") for k in ("1", "2", "3", "_tip")
    )


# The capsules of a hand itself (the touching side of a contact): palm and fingers.
HAND_CAPSULES = {side: (f"{side}_palm", *_fingers(side)) for side in ("left", "right")}
# Part names a contact may name, and the capsules (names of this table) each one covers. A hand part
# takes in its wrist capsule, where a grasping hand's fingers end.
CONTACT_PARTS: dict[str, tuple[str, ...]] = {
    "left_hand": ("left_palm", *_fingers("left"), "left_wrist"),
    "right_hand": ("right_palm", *_fingers("right"), "right_wrist"),
    "left_forearm": ("left_wrist",),
    "right_forearm": ("right_wrist",),
    "left_upper_arm": ("left_elbow", "left_shoulder"),
    "right_upper_arm": ("right_elbow", "right_shoulder"),
    "chest": ("spine3", "chest_left", "chest_right", "spine2"),
    "abdomen": ("spine1", "spine2"),
    "head": ("head", "neck"),
}


def contact_part_indices(capsules: CapsuleSet, part: str) -> np.ndarray:
    """(C_p,) indices into `capsules` of contact part `part` (a key of :data:`CONTACT_PARTS`): the part's
    capsules that the table has; a hand part of a skeleton without fingers is its ``<side>_hand``."""
    names = set(CONTACT_PARTS[part])
    if part.endswith("_hand"):
        names.add(part)
    return np.asarray([i for i, n in enumerate(capsules.names) if n in names], dtype=np.int64)


# Hands: the palm from the wrist to middle1 where there are fingers, else past the wrist along the forearm.
_PALM = (0.0, 1.0, 0.03)
_HAND_NO_FINGERS = (1.0, 1.3, 0.04)
_FINGER_RADIUS = {"thumb": 0.011, "index": 0.009, "middle": 0.009, "ring": 0.0085, "pinky": 0.008}
_FINGERTIP_S1 = 1.8  # the distal phalanx past the last finger joint, 0.8 of the middle phalanx


@cache
def body_capsules(skeleton: Skeleton) -> CapsuleSet:
    """The capsule table of `skeleton` (cached; skeletons are immutable)."""
    rows: list[tuple[str, int, int, float, float, float, str]] = []
    names = skeleton.joint_names
    if all(n in names for n in ("pelvis", "left_wrist", "right_wrist", "neck", "head")):
        for name, pa, ch, s0, s1, r, part in _SMPLH_BODY:
            rows.append((name, names.index(pa), names.index(ch), s0, s1, r, part))
        for side in ("left", "right"):
            w = names.index(f"{side}_wrist")
            if f"{side}_middle1" in names:
                rows.append((f"{side}_palm", w, names.index(f"{side}_middle1"), *_PALM, "hand"))
                for finger, r in _FINGER_RADIUS.items():
                    j = [names.index(f"{side}_{finger}{k}") for k in (1, 2, 3)]
                    rows.append((f"{side}_{finger}1", w, j[0], 0.35 if finger != "thumb" else 0.2, 1.0, r, "finger"))
                    rows.append((f"{side}_{finger}2", j[0], j[1], 0.0, 1.0, r, "finger"))
                    rows.append((f"{side}_{finger}3", j[1], j[2], 0.0, 1.0, r, "finger"))
                    rows.append((f"{side}_{finger}_tip", j[1], j[2], 1.0, _FINGERTIP_S1, r * 0.9, "finger"))
            else:
                rows.append((f"{side}_hand", names.index(f"{side}_elbow"), w, *_HAND_NO_FINGERS, "hand"))
    else:
        rows = _generic_rows(skeleton)
    cols = list(zip(*rows, strict=True))
    return CapsuleSet(
        names=tuple(cols[0]),
        a=np.asarray(cols[1], dtype=np.int64),
        b=np.asarray(cols[2], dtype=np.int64),
        s0=np.asarray(cols[3], dtype=np.float64),
        s1=np.asarray(cols[4], dtype=np.float64),
        radius=np.asarray(cols[5], dtype=np.float64),
        part=tuple(cols[6]),
    )


def _generic_rows(skeleton: Skeleton) -> list[tuple[str, int, int, float, float, float, str]]:
    """One capsule per bone, radius by body part guessed from the joint names."""
    rows = []
    for p, c in skeleton.bones:
        n = skeleton.joint_names[c].lower()
        if skeleton.hand[c]:
            part, r = "finger", 0.009
        elif any(k in n for k in ("toe", "foot", "ankle")):
            part, r = ("foot", 0.04) if c in skeleton.toes else ("leg", 0.05)
        elif any(k in n for k in ("leg", "knee", "thigh", "hip")):
            part, r = "leg", 0.065
        elif any(k in n for k in ("arm", "elbow", "hand", "wrist", "shoulder")):
            part, r = "arm", 0.045
        elif any(k in n for k in ("head", "neck")):
            part, r = "head", 0.06
        else:
            part, r = "torso", 0.09
        rows.append((skeleton.joint_names[c], int(p), int(c), 0.0, 1.0, r, part))
    return rows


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
    generator's hot spot: fingers against a partner's capsules, bench/bench_synth.py). Where the closest
    points themselves are wanted: :func:`segment_closest_points`.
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


def segment_closest_points(p0: np.ndarray, p1: np.ndarray, q0: np.ndarray,
                           q1: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """The closest points of segments [p0, p1] and [q0, q1] (broadcast over leading axes, last axis 3):
    (s, t, cp, cq) with ``cp = p0 + s (p1 - p0)``, ``cq = q0 + t (q1 - q0)``, s and t in [0, 1]."""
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
    return s, t, p0 + s[..., None] * d1, q0 + t[..., None] * d2
