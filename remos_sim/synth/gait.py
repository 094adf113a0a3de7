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
    """

    swing_s: float = 0.36
    double_support_s: float = 0.08
    lift: float = 0.07
    width: float = 0.10
    threshold: float = 0.07
    stance_fwd: float = -0.03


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
    root_xy: np.ndarray, heading: np.ndarray, body: Body, fps: float, style: GaitStyle, *, max_step: float = 0.75
) -> Feet:
    """Footsteps for a pelvis path `root_xy` (N, 2) [m] and `heading` (N,) [rad].

    `max_step` [m] caps one step's length (scaled by leg length / 0.8 m).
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
    planted = ideal[0].copy()
    planted_yaw = np.array([heading[0], heading[0]])
    swing = None  # (foot, start frame, end frame, from xy, to xy, from yaw, to yaw)
    last_land = -ds_n
    for i in range(N):
        if swing is not None and i >= swing[2]:
            f = swing[0]
            planted[f], planted_yaw[f] = swing[4], swing[6]
            swing, last_land = None, swing[2]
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
                to_yaw = planted_yaw[f] + wrap_angle(heading[k] - planted_yaw[f])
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
    drop = body.ankle_z - body.toe_z
    horiz = np.sqrt(body.foot**2 - drop**2)
    toe = ankle + np.stack([horiz * np.cos(yaw), horiz * np.sin(yaw), np.full_like(yaw, -drop)], -1)
    return Feet(ankle_w=ankle, toe_w=toe, yaw=yaw, stance=stance)
