"""Footstep planning: planted feet stay fixed in the world during stance, swing feet arc.

The planner walks the frames once. A foot steps when the place it should stand (under its hip,
given the pelvis path and heading a little ahead) has moved away from where it stands; only one
foot swings at a time, so a person who moves walks and one who turns steps round.
"""

from __future__ import annotations

import dataclasses

import numpy as np

from remos_sim.synth.body import Body
from remos_sim.synth.geometry import smoothstep, wrap_angle


@dataclasses.dataclass(frozen=True, kw_only=True)
class GaitStyle:
    """How a person steps.

    Attributes:
      swing_s: duration of one foot's swing [s].
      double_support_s: least time both feet stand between two steps [s].
      lift: peak height a swinging foot rises [m].
      width: half the lateral distance between the feet [m] (from the pelvis mid-line).
      threshold: how far [m] the ideal foot place must drift before the foot steps.
      stance_fwd: forward offset [m] of the ankle from under the hip (negative: stance behind).
      pivot_deg: largest turn [deg] of the pelvis heading against a planted foot; beyond it the
        planted foot pivots on its heel (ankle fixed in the world, ball lifted off the ground).
      pivot_lift: how high [m] the ball of a pivoting foot rises.
      heel: how far behind the ankle [m] the heel meets the ground: a pivoting foot turns its ball up
        about that point, the ankle rising so that the heel stays on the floor; 0: about the ankle,
        the heel dipping below the floor by up to about 8 mm (the v4 setup).
    """

    swing_s: float = 0.36
    double_support_s: float = 0.08
    lift: float = 0.07
    width: float = 0.10
    threshold: float = 0.07
    stance_fwd: float = -0.03
    pivot_deg: float = 30.0
    pivot_lift: float = 0.02
    heel: float = 0.0


@dataclasses.dataclass(frozen=True)
class Feet:
    """Planned feet of one person over N frames (index 0 left, 1 right).

    Attributes:
      ankle_w: (N, 2, 3) ankle positions, world [m].
      toe_w: (N, 2, 3) ball-of-foot (``left_foot``/``right_foot``) positions, world [m].
      yaw: (N, 2) foot headings [rad].
      stance: (N, 2) True where the foot is planted (fixed in the world).
    """

    ankle_w: np.ndarray
    toe_w: np.ndarray
    yaw: np.ndarray
    stance: np.ndarray


def plan_feet(
    root_xy: np.ndarray, heading: np.ndarray, body: Body, fps: float, style: GaitStyle, *, max_step: float = 1.25
) -> Feet:
    """Footsteps for a pelvis path `root_xy` (N, 2) [m] and `heading` (N,) [rad].

    `max_step` [m] caps how far one foot moves in a step (scaled by leg length / 0.8 m). That is a
    stride, twice the distance between the feet: a brisk walk at 1.2-1.4 m/s strides about 1.5 leg
    lengths, and a shorter cap leaves the planted foot behind the pelvis, out of the leg's reach.
    """
    N = len(heading)
    side = np.array([1.0, -1.0])  # left foot on +y of the person
    c, s = np.cos(heading), np.sin(heading)
    fwd = np.stack([c, s], -1)
    left = np.stack([-s, c], -1)
    # (N, 2, 2) where each foot would ideally stand.
    ideal = (
        root_xy[:, None, :] + style.stance_fwd * fwd[:, None, :] + style.width * side[None, :, None] * left[:, None, :]
    )
    swing_n = max(2, int(round(style.swing_s * fps)))
    ds_n = max(1, int(round(style.double_support_s * fps)))
    look = swing_n // 2 + 1
    cap = max_step * body.leg / 0.8

    pos = np.zeros((N, 2, 2))
    yaw = np.zeros((N, 2))
    lift_u = np.zeros((N, 2))
    stance = np.ones((N, 2), dtype=bool)
    pivot_turn = np.zeros((N, 2))  # yaw a planted foot pivots by in each frame [rad]
    limit = np.radians(style.pivot_deg)
    planted = ideal[0].copy()
    planted_yaw = np.array([heading[0], heading[0]])
    swing = None  # (foot, start frame, end frame, from xy, to xy, from yaw, to yaw)
    last_land = -ds_n
    for i in range(N):
        if swing is not None and i >= swing[2]:
            f = swing[0]
            planted[f], planted_yaw[f] = swing[4], swing[6]
            swing, last_land = None, swing[2]
        # A heading turned further than the limit from a planted foot makes that foot pivot on its
        # heel: the ankle stays put, the foot's yaw follows the heading at the limit.
        for f in range(2):
            if swing is not None and swing[0] == f:
                continue
            rel = wrap_angle(heading[i] - planted_yaw[f])
            if abs(rel) > limit:
                turn = rel - np.sign(rel) * limit
                planted_yaw[f] += turn
                pivot_turn[i, f] = turn
        if swing is None and i - last_land >= ds_n and i < N - 1:
            j = min(i + look, N - 1)
            err = np.linalg.norm(ideal[j] - planted, axis=-1) + 0.25 * np.abs(wrap_angle(heading[j] - planted_yaw))
            f = int(np.argmax(err))
            if err[f] > style.threshold:
                k = min(i + swing_n + look, N - 1)
                dst = ideal[k, f]
                step = dst - planted[f]
                n = np.linalg.norm(step)
                if n > cap:
                    dst = planted[f] + step * (cap / n)
                # The heading's own (unwrapped) change over the swing: a fast spin turns the foot the
                # way the body turns even past half a turn.
                to_yaw = planted_yaw[f] + wrap_angle(heading[i] - planted_yaw[f]) + (heading[k] - heading[i])
                # It lands within the pivot limit of the heading it lands at.
                h1 = to_yaw - (heading[k] - heading[min(i + swing_n, N - 1)])
                to_yaw = h1 + np.clip(to_yaw - h1, -limit, limit)
                swing = (f, i, i + swing_n, planted[f].copy(), dst, planted_yaw[f], to_yaw)
        pos[i], yaw[i] = planted, planted_yaw
        if swing is not None:
            f, i0, i1 = swing[0], swing[1], swing[2]
            u = (i - i0) / (i1 - i0)
            w = smoothstep(u)
            pos[i, f] = (1 - w) * swing[3] + w * swing[4]
            yaw[i, f] = (1 - w) * swing[5] + w * swing[6]
            lift_u[i, f] = np.sin(np.pi * u)
            stance[i, f] = u == 0.0
    z = style.lift * lift_u
    ankle = np.concatenate([pos, (body.ankle_z + z)[..., None]], -1)
    # The ball of a pivoting foot is up from 2 frames before its first turning frame to 2 after its
    # last (a smooth bump), so it never turns while on the ground; the foot keeps its length.
    turning = np.abs(pivot_turn) > 0.0
    up = np.zeros((N, 2))
    pad = np.pad(turning, ((2, 2), (0, 0)))
    for d in range(-2, 3):
        up = np.maximum(up, pad[2 + d : 2 + d + N] * (1.0 - 0.3 * abs(d)))
    drop0 = body.ankle_z - body.toe_z
    drop = drop0 - style.pivot_lift * up * stance
    if style.heel > 0:  # the foot's pitch up about the heel: the ankle rises by the heel's dip about it
        pitch = np.arcsin(drop0 / body.foot) - np.arcsin(drop / body.foot)
        ankle[..., 2] += style.heel * np.sin(pitch) - body.ankle_z * (1.0 - np.cos(pitch))
    horiz = np.sqrt(body.foot**2 - drop**2)
    toe = ankle + np.stack([horiz * np.cos(yaw), horiz * np.sin(yaw), -drop], -1)
    return Feet(ankle_w=ankle, toe_w=toe, yaw=yaw, stance=stance)
