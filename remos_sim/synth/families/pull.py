"""Pulling by both hands: the actor takes both of the reactor's hands (palm down on the reactor's
upturned palms, fingers wrapped round), leans back and walks backward; the reactor is drawn after
it a lag later, leaning in, stepping as far as the actor pulls, then is let go."""

from __future__ import annotations

import numpy as np

from remos_sim.synth.families._common import (
    Ctx,
    ease,
    face_each_other,
    frame_axes,
    hand_on_hand,
    hand_to_hand,
    hold_interval,
    ramp,
    relaxed,
    to_world,
)
from remos_sim.synth.scene import Scene

NAME = "pull"
MIN_SECONDS = 3.0
STAGED = True  # the real setup walks both persons in and out (staging.py)
CORE_SECONDS = 2.6  # the least time [s] the staged interaction takes


def build(ctx: Ctx) -> Scene:
    rng, t, T = ctx.rng, ctx.t, ctx.seconds
    A, B = ctx.actor, ctx.reactor
    sa, sb = ctx.actor_style, ctx.reactor_style
    origin, _, yaw = frame_axes(rng)
    strength = float(rng.uniform(0.3, 1.0))
    sh_z = [0.82 * p.body.height for p in (A, B)]
    meet_z = min(z - 0.4 * p.body.arm for z, p in zip(sh_z, (A, B), strict=True))
    reach = [rng.uniform(0.70, 0.78) * p.body.arm for p in (A, B)]
    horiz = [np.sqrt(max(r**2 - 0.12**2 - (z - meet_z) ** 2, 0.04)) for r, z in zip(reach, sh_z, strict=True)]
    d_hold = float(sum(horiz))
    t_grip = float(rng.uniform(0.25, 0.35) * T)
    t_pull = t_grip + rng.uniform(0.15, 0.35)
    dist = strength * rng.uniform(0.5, 1.0) * min(1.0, (T - t_pull - 0.6) / 1.5)
    dur = max(1.875 * dist / (0.8 * sa.tempo), 0.6)
    dur = min(dur, T - t_pull - 0.3)
    xa = -0.5 * d_hold - dist * ease(t, t_pull, dur)
    # The reactor follows a lag later; while it lags, the arms straighten (the hold allows it).
    xb = 0.5 * d_hold - dist * ease(t, t_pull + sb.lag, dur)
    A.root_xy[:] = to_world(origin, yaw, np.stack([xa, np.zeros_like(t)], -1))
    B.root_xy[:] = to_world(origin, yaw, np.stack([xb, np.zeros_like(t)], -1))
    face_each_other(A, B)
    pulling = ramp(t, t_pull - 0.1, 0.3) * (1 - ramp(t, t_pull + dur, 0.5))
    A.lean[:] = -0.22 * strength * pulling
    A.crouch[:] = 0.06 * strength * pulling
    drawn = ramp(t, t_pull + 0.5 * sb.lag, 0.3) * (1 - ramp(t, t_pull + dur + sb.lag, 0.5))
    B.lean[:] = 0.25 * strength * drawn
    B.head_pitch[:] = 0.1 * drawn
    ctx.stage()
    A.build_trunk()
    B.build_trunk()
    relaxed(ctx)
    t_reach = t_grip - rng.uniform(0.45, 0.65) / sa.tempo
    t_release = min(t_pull + dur + sb.lag + rng.uniform(0.1, 0.4), T - 0.45)
    w_a = np.minimum(ramp(t, t_reach, t_grip - t_reach), 1 - ramp(t, t_release + 0.12, 0.35))
    t_reach_b = t_reach + 0.5 * sb.lag
    w_b = np.minimum(
        ramp(t, t_reach_b, max(t_grip - t_reach_b, 0.25)), 1 - ramp(t, t_release, 0.3)
    )  # the lower hand lets go first
    t_grip = max(t_grip, t_reach_b + 0.25)
    u = np.zeros((ctx.n_frames, 3))
    u[:, :2] = B.root_xy - A.root_xy
    contacts, close = [], {}
    for ka in (0, 1):
        kb = 1 - ka  # the actor's left hand holds the reactor's right hand, across
        M = 0.5 * (A.shoulder(ka) + B.shoulder(kb))
        M[:, 2] = np.minimum(A.shoulder(ka)[:, 2] - 0.4 * A.body.arm, B.shoulder(kb)[:, 2] - 0.4 * B.body.arm)
        hand_on_hand(M, u, A, ka, B, kb, w_a, w_b, apart=0.1 * ramp(t, t_release, 0.25))
        for p, k, w in ((A, ka, w_a), (B, kb, w_b)):
            p.curl[:, k] = (1 - w[:, None]) * p.curl[:, k] + w[:, None] * 0.05
            p.spread[:, k] = 0.15 + 0.2 * w
        start, end = hold_interval(np.minimum(w_a, w_b))
        contacts += hand_to_hand(ka, kb, start, end, "grasp", 0.85, 0.8)
        close[("actor", ka)] = np.minimum(ramp(t, t_grip - 0.15, 0.15), 1 - ramp(t, t_release - 0.1, 0.1))
        close[("reactor", kb)] = np.minimum(ramp(t, t_grip - 0.1, 0.15), 1 - ramp(t, t_release - 0.1, 0.1))
    A.build_arms()
    B.build_arms()
    return Scene(
        actor=A,
        reactor=B,
        contacts=contacts,
        close=close,
        params={"strength": round(strength, 4), "pull_m": round(float(dist), 4)},
    )
