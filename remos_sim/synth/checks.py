"""Measures of a generated pair: bone lengths, foot sliding, penetration, hand contact distances.

These are the generator's own acceptance checks (the tests hold every family to them, and the
generator redraws a clip whose persons overlap). Distances are between body capsules
(:func:`remos_sim.capsules.body_capsules`): surface distance = segment distance - radii.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from remos_sim.capsules import CONTACT_PARTS, HAND_CAPSULES, body_capsules
from remos_sim.skeleton import SMPLH52


def _names_idx(names: Sequence[str]) -> np.ndarray:
    all_names = body_capsules(SMPLH52).names
    return np.asarray([all_names.index(n) for n in names], dtype=np.int64)


def _body_and_palms() -> np.ndarray:
    caps = body_capsules(SMPLH52)
    return np.asarray([i for i, p in enumerate(caps.part) if p != "finger"], dtype=np.int64)


def surface_distance(x: np.ndarray, y: np.ndarray, ix: np.ndarray, iy: np.ndarray) -> np.ndarray:
    """(N, |ix|, |iy|) capsule surface distances [m] between capsules `ix` of joints `x` and `iy` of `y` (N, 52, 3)."""
    return body_capsules(SMPLH52).surface_distance(x, y, ix, iy)


def contact_mask(n_frames: int, contacts: Sequence[dict], *, margin: int = 2) -> tuple[np.ndarray, np.ndarray]:
    """Pairs a plan allows to touch: (N, C, C) bool over (actor capsule, reactor capsule)."""
    C = len(body_capsules(SMPLH52))
    allow = np.zeros((n_frames, C, C), dtype=bool)
    frames = np.zeros(n_frames, dtype=bool)
    for c in contacts:
        who, hand = c["hand"].split(":")
        _, part = c["other"].split(":")
        lo, hi = max(0, c["start"] - margin), min(n_frames, c["end"] + margin)
        if hi <= lo:
            continue
        frames[lo:hi] = True
        h = _names_idx(HAND_CAPSULES[hand.split("_")[0]])
        o = _names_idx(CONTACT_PARTS[part])
        if who == "actor":
            allow[lo:hi, h[:, None], o[None, :]] = True
        else:
            allow[lo:hi, o[:, None], h[None, :]] = True
    return allow, frames


def penetration_outside_contacts(
    actor: np.ndarray, reactor: np.ndarray, contacts: Sequence[dict], *, fingers: bool = False, margin: int = 2
) -> np.ndarray:
    """(N,) deepest overlap [m] (0 where none) per frame between the persons' capsules, leaving out
    the capsule pairs a planned contact lets touch. `fingers` adds the finger capsules (slower)."""
    caps = body_capsules(SMPLH52)
    idx = np.arange(len(caps)) if fingers else _body_and_palms()
    depth = -surface_distance(actor, reactor, idx, idx)
    allow, _ = contact_mask(actor.shape[0], contacts, margin=margin)
    depth = np.where(allow[:, idx[:, None], idx[None, :]], 0.0, depth)
    return np.maximum(depth.reshape(depth.shape[0], -1).max(1), 0.0)


def contact_distance(actor: np.ndarray, reactor: np.ndarray, contact: dict) -> np.ndarray:
    """(N,) surface distance [m] between a contact's hand (palm and fingers) and the partner's part."""
    who, hand = contact["hand"].split(":")
    _, part = contact["other"].split(":")
    h = _names_idx(HAND_CAPSULES[hand.split("_")[0]])
    o = _names_idx(CONTACT_PARTS[part])
    x, y = (actor, reactor) if who == "actor" else (reactor, actor)
    return surface_distance(x, y, h, o).reshape(actor.shape[0], -1).min(1)


def hand_to_partner(actor: np.ndarray, reactor: np.ndarray) -> np.ndarray:
    """(N, 2, 2) distance [m] from each hand (person, side) to the nearest capsule of the partner."""
    caps = body_capsules(SMPLH52)
    every = np.arange(len(caps))
    out = np.zeros((actor.shape[0], 2, 2))
    for p, (x, y) in enumerate(((actor, reactor), (reactor, actor))):
        for k, side in enumerate(("left", "right")):
            out[:, p, k] = surface_distance(x, y, _names_idx(HAND_CAPSULES[side]), every).reshape(len(x), -1).min(1)
    return out


def foot_sliding(joints: np.ndarray, *, contact_height: float = 0.005) -> np.ndarray:
    """(N-1, 2) horizontal displacement [m] per frame of each foot (ankle and ball, the larger) while
    it stays in ground contact (its ball joint within `contact_height` of its lowest height); 0 elsewhere."""
    out = np.zeros((joints.shape[0] - 1, 2))
    for k in range(2):
        a, t = joints[:, SMPLH52.ankles[k]], joints[:, SMPLH52.toes[k]]
        on = t[:, 2] < t[:, 2].min() + contact_height
        both = on[1:] & on[:-1]
        d = np.maximum(
            np.linalg.norm(np.diff(a[:, :2], axis=0), axis=-1), np.linalg.norm(np.diff(t[:, :2], axis=0), axis=-1)
        )
        out[:, k] = np.where(both, d, 0.0)
    return out


G = 9.81  # [m/s^2]


def pelvis_acceleration(joints: np.ndarray, fps: float) -> tuple[np.ndarray, np.ndarray]:
    """Pelvis accelerations over 3-frame windows (central second differences) of one person's
    joints (N, J, 3) [m] at `fps`: (N-2,) horizontal magnitude and (N-2,) vertical (+ up) [m/s^2].

    Friction bounds the horizontal one (about 0.8-1 g for a person on a floor); with only the
    ground to push on the vertical one is never below -1 g (falling is the most downward there is).
    """
    acc = np.diff(np.asarray(joints[:, 0], np.float64), 2, axis=0) * fps * fps
    return np.linalg.norm(acc[:, :2], axis=-1), acc[:, 2]


def planted_twist(joints: np.ndarray, *, stance_height: float = 0.01) -> float:
    """The largest turn [rad] of the hips' yaw relative to a planted foot's yaw over any run of
    frames in which that foot's ankle stays within `stance_height` [m] of its lowest height
    (what the hip and knee rotation ranges must absorb; beyond about 90 degrees no leg can)."""
    x = np.asarray(joints, np.float64)
    hips = x[:, SMPLH52.index("left_hip")] - x[:, SMPLH52.index("right_hip")]
    hip_yaw = np.unwrap(np.arctan2(hips[:, 1], hips[:, 0]))
    worst = 0.0
    for a, t in zip(SMPLH52.ankles, SMPLH52.toes, strict=True):
        foot = x[:, t] - x[:, a]
        foot_yaw = np.unwrap(np.arctan2(foot[:, 1], foot[:, 0]))
        planted = x[:, a, 2] < x[:, a, 2].min() + stance_height
        edges = np.flatnonzero(np.diff(np.r_[0, planted.astype(int), 0]))
        for s0, s1 in zip(edges[::2], edges[1::2], strict=True):
            rel = (hip_yaw[s0:s1] - hip_yaw[s0]) - (foot_yaw[s0:s1] - foot_yaw[s0])
            worst = max(worst, float(np.abs(rel).max()))
    return worst
