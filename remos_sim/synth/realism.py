"""Gait and approach measures of a two-person clip, to hold generated clips against real capture.

Every measure works on joint positions alone (world frame, z up, [m]) of a skeleton that names
``pelvis``, ``left_hip``/``right_hip``, ``left_ankle``/``right_ankle`` and ``left_wrist``/
``right_wrist`` (and, for the proportions and the offered hand's height, the shoulders, elbows and
knees: ``smplh52``, ``smplh22``), so a converted BVH pair and a generated clip are measured
by the same code. Walking frames are those whose smoothed pelvis speed is over :data:`WALKING`.
"""

from __future__ import annotations

import dataclasses

import numpy as np

from remos_sim.motion.normalize import hip_line_yaw

WALKING = 0.5  # [m/s] smoothed pelvis speed above which a frame counts as walking
STANCE = 0.25  # [m/s] an ankle slower than this (horizontally) stands on the ground
LEAVE_MODES = ("stay", "step_back", "turn_away", "walk_past")
HAND_REACH = 0.5  # [m] the two persons' nearest wrists must come this close for their hands to meet
HAND_MEET = 0.03  # [m] the hands meet while the nearest wrists are within this of their closest



def _smooth(x: np.ndarray, fps: float, seconds: float) -> np.ndarray:
    """(N, ...) moving average over about `seconds` [s] (edges padded with the end values)."""
    k = max(1, int(round(seconds * fps)) | 1)
    pad = [(k // 2, k // 2)] + [(0, 0)] * (x.ndim - 1)
    xp = np.pad(x, pad, mode="edge")
    c = np.cumsum(np.concatenate([np.zeros((1,) + x.shape[1:]), xp]), 0)
    return (c[k:] - c[:-k]) / k


def pelvis_speed(joints: np.ndarray, fps: float, names) -> np.ndarray:
    """(N,) horizontal pelvis speed [m/s] of joints (N, J, 3), smoothed over 0.25 s."""
    p = joints[:, names.index("pelvis"), :2]
    v = np.gradient(p, axis=0) * fps
    return np.linalg.norm(_smooth(v, fps, 0.25), axis=-1)


def foot_strikes(joints: np.ndarray, fps: float, names) -> list[tuple[int, int]]:
    """(frame, foot) of each landing: an ankle's horizontal speed falling below :data:`STANCE`
    after it swung (above twice that), in time order."""
    out = []
    for k, side in enumerate(("left", "right")):
        a = joints[:, names.index(f"{side}_ankle"), :2]
        v = np.linalg.norm(np.gradient(a, axis=0) * fps, axis=-1)
        swinging = False
        for i, s in enumerate(v):
            if s > 2 * STANCE:
                swinging = True
            elif swinging and s < STANCE:
                out.append((i, k))
                swinging = False
    return sorted(out)


@dataclasses.dataclass(frozen=True)
class PersonGait:
    """Gait of one person while walking (NaN where the person never walks).

    Attributes:
      speed: peak smoothed pelvis speed [m/s]; step_length: median ankle-to-ankle distance at a
      landing of alternate feet [m]; cadence: steps per minute (median interval between alternate
      landings); pelvis_bob: 5-95 % range of the pelvis height [m] after removing its 1 s trend,
      over walking frames; arm_swing: 5-95 % range [m] of a wrist's forward offset from the pelvis
      (heading frame) over walking frames, the smaller of the two wrists (the other may be reaching).
    """

    speed: float
    step_length: float
    cadence: float
    pelvis_bob: float
    arm_swing: float


def person_gait(joints: np.ndarray, fps: float, names) -> PersonGait:
    x = np.asarray(joints, np.float64)
    v = pelvis_speed(x, fps, names)
    walking = v > WALKING
    nan = float("nan")
    if walking.sum() < max(3, int(0.3 * fps)):
        return PersonGait(float(v.max()), nan, nan, nan, nan)
    # Landings while walking or within 0.4 s of it (the slowing steps into a meeting count too).
    near = np.convolve(walking.astype(float), np.ones(2 * int(0.4 * fps) + 1), mode="same") > 0
    strikes = [(i, k) for i, k in foot_strikes(x, fps, names) if near[min(i, len(v) - 1)]]
    steps, gaps = [], []
    for (i0, k0), (i1, k1) in zip(strikes[:-1], strikes[1:], strict=True):
        if k0 != k1 and (i1 - i0) / fps < 1.2:
            gaps.append((i1 - i0) / fps)
            la, ra = x[i1, names.index("left_ankle"), :2], x[i1, names.index("right_ankle"), :2]
            steps.append(float(np.linalg.norm(la - ra)))
    pz = x[:, names.index("pelvis"), 2]
    bob = pz - _smooth(pz, fps, 1.0)
    hips = x[:, names.index("left_hip")] - x[:, names.index("right_hip")]
    fwd = np.stack([-hips[:, 1], hips[:, 0]], -1)  # z x (left - right): the person's forward
    fwd /= np.maximum(np.linalg.norm(fwd, axis=-1, keepdims=True), 1e-9)
    swing = []
    for side in ("left", "right"):
        rel = x[:, names.index(f"{side}_wrist"), :2] - x[:, names.index("pelvis"), :2]
        f = np.sum(rel * fwd, -1)[walking]
        swing.append(float(np.percentile(f, 95) - np.percentile(f, 5)))
    return PersonGait(
        speed=float(v.max()),
        step_length=float(np.median(steps)) if steps else nan,
        cadence=float(60.0 / np.median(gaps)) if gaps else nan,
        pelvis_bob=float(np.percentile(bob[walking], 95) - np.percentile(bob[walking], 5)),
        arm_swing=min(swing),
    )


@dataclasses.dataclass(frozen=True)
class Proportions:
    """A person's skeleton proportions: medians over the clip [m].

    Attributes:
      pelvis_z: the pelvis joint's height; shoulder_above_pelvis: the shoulder joints' height over it
        (the mean of the two sides); arm: shoulder-elbow plus elbow-wrist; leg: hip-knee plus knee-ankle.
    """

    pelvis_z: float
    shoulder_above_pelvis: float
    arm: float
    leg: float


def _bone(x: np.ndarray, names, a: str, b: str) -> np.ndarray:
    return np.linalg.norm(x[:, names.index(a)] - x[:, names.index(b)], axis=-1)


def _arm(x: np.ndarray, names, side: str) -> np.ndarray:
    """(N,) the shoulder-elbow-wrist length of the `side` arm [m]."""
    return _bone(x, names, f"{side}_shoulder", f"{side}_elbow") + _bone(x, names, f"{side}_elbow", f"{side}_wrist")


def proportions(joints: np.ndarray, names) -> Proportions:
    x = np.asarray(joints, np.float64)
    pelvis = x[:, names.index("pelvis"), 2]
    shoulders = 0.5 * (x[:, names.index("left_shoulder"), 2] + x[:, names.index("right_shoulder"), 2])
    arm = 0.5 * (_arm(x, names, "left") + _arm(x, names, "right"))
    leg = 0.5 * sum(_bone(x, names, f"{s}_hip", f"{s}_knee") + _bone(x, names, f"{s}_knee", f"{s}_ankle")
                    for s in ("left", "right"))
    return Proportions(float(np.median(pelvis)), float(np.median(shoulders - pelvis)), float(np.median(arm)),
                       float(np.median(leg)))


@dataclasses.dataclass(frozen=True)
class Meeting:
    """How two persons meet and part.

    Attributes:
      start_gap: pelvis-to-pelvis distance at the first frame [m]; meet_gap: its minimum [m];
      approach: (2,) pelvis path length [m] of each person up to arrival; arrival_s: the first time
      [s] the gap is within 5 cm of its minimum; contact_s: the first time [s] the nearest wrists of
      the two are within :data:`HAND_MEET` of their closest approach (which must be under
      :data:`HAND_REACH`; NaN if it is not): the same for a capture without fingers (whose wrists
      stay a hand's length apart) and for a generated grasp; release_s: the last such time [s];
      meet_ahead, meet_side: where the reactor's pelvis stands at the arrival, in the actor's hip frame
      [m]: ahead along the actor's facing, and sideways off it (+ toward the actor's left);
      offer_drop: (2,) how far each person's meeting wrist (of the nearest pair) is below its shoulder
      when the hands first meet, in lengths of that arm (0: at shoulder height, 1: hanging straight
      down; NaN if the hands do not meet);
      leave: (2,) how each leaves after the release: "stay", "walk_past" (moves on > 0.1 m toward
      where the partner stood at the release, passing it), "step_back" (moves off > 0.1 m, still
      facing the partner at the end) or "turn_away" (moves off, its hips turned more than 90
      degrees from facing the partner).
    """

    start_gap: float
    meet_gap: float
    approach: tuple[float, float]
    arrival_s: float
    contact_s: float
    release_s: float
    meet_ahead: float
    meet_side: float
    offer_drop: tuple[float, float]
    leave: tuple[str, str]

    @property
    def arrival_to_contact_s(self) -> float:
        return self.contact_s - self.arrival_s


def _forward(x: np.ndarray, names) -> np.ndarray:
    """(..., 2) unit horizontal facing of joints `x` (..., J, 3), from the hip line
    (:func:`remos_sim.motion.normalize.hip_line_yaw`)."""
    yaw = hip_line_yaw(x[..., names.index("left_hip"), :] - x[..., names.index("right_hip"), :])
    return np.stack([np.cos(yaw), np.sin(yaw)], -1)


def meeting(actor: np.ndarray, reactor: np.ndarray, fps: float, names) -> Meeting:
    xs = [np.asarray(actor, np.float64), np.asarray(reactor, np.float64)]
    pel = [x[:, names.index("pelvis"), :2] for x in xs]
    gap = np.linalg.norm(_smooth(pel[1] - pel[0], fps, 0.25), axis=-1)
    i_arr = int(np.flatnonzero(gap <= gap.min() + 0.05)[0])
    approach = tuple(float(np.linalg.norm(np.diff(_smooth(p, fps, 0.25)[: i_arr + 1], axis=0), axis=-1).sum())
                     for p in pel)
    w = [names.index("left_wrist"), names.index("right_wrist")]
    pairs = np.linalg.norm(xs[0][:, w, None] - xs[1][:, None, w], axis=-1).reshape(len(gap), -1)  # (N, 4)
    d = pairs.min(1)
    touch = np.flatnonzero(d <= d.min() + HAND_MEET) if d.min() < HAND_REACH else np.zeros(0, int)
    nan = float("nan")
    drop = (nan, nan)
    if len(touch):
        i, k = int(touch[0]), int(pairs[touch[0]].argmin())
        sides = ("left", "right")[k // 2], ("left", "right")[k % 2]  # the actor's wrist, the reactor's
        drop = tuple(float((x[i, names.index(f"{sd}_shoulder"), 2] - x[i, names.index(f"{sd}_wrist"), 2])
                           / _arm(x[i:i + 1], names, sd)[0]) for x, sd in zip(xs, sides, strict=True))
    contact_s = touch[0] / fps if len(touch) else nan
    i_rel = int(touch[-1]) if len(touch) else i_arr
    leave = []
    for p, x in enumerate(xs):
        me, other = pel[p], pel[1 - p]
        moved = me[-1] - me[i_rel]
        to_other = other[i_rel] - me[-1]  # where the partner stood at the release
        cos = float(_forward(x[-1], names) @ to_other / max(np.linalg.norm(to_other), 1e-9))
        onward = float(moved @ (other[i_rel] - me[i_rel])) > 0.0
        leave.append("stay" if np.linalg.norm(moved) <= 0.1 else "walk_past" if onward
                     else "turn_away" if cos < 0.0 else "step_back")
    fa = _forward(xs[0][i_arr], names)
    rel = pel[1][i_arr] - pel[0][i_arr]
    ahead, side = float(rel @ fa), float(fa[0] * rel[1] - fa[1] * rel[0])
    return Meeting(float(gap[0]), float(gap.min()), approach, i_arr / fps, contact_s,
                   i_rel / fps if len(touch) else nan, ahead, side, drop, (leave[0], leave[1]))
