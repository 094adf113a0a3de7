"""Handing an object over: the actor holds something in one hand and holds it out, palm up; the
reactor reaches a lag later with the hand on the same side of the world, closes its fingers over the
actor's hand (the object between the palms), and takes it: the actor's hand drops away empty while the
reactor draws its still closed hand back to its chest and holds it there."""

from __future__ import annotations

import dataclasses

import numpy as np

from remos_sim.synth.families._common import (
    Ctx,
    face_each_other,
    frame_axes,
    hand_on_hand,
    hand_to_hand,
    hold_interval,
    ramp,
    relaxed,
    to_world,
)
from remos_sim.synth.person import SIGN
from remos_sim.synth.scene import Scene

NAME = "handover"
MIN_SECONDS = 3.0
STAGED = True  # the real setup walks both persons in and out (staging.py)
CORE_SECONDS = 2.8  # the least time [s] the staged interaction takes


def build(ctx: Ctx) -> Scene:
    rng, t, T = ctx.rng, ctx.t, ctx.seconds
    A, B = ctx.actor, ctx.reactor
    sa, sb = ctx.actor_style, ctx.reactor_style
    ka = 1 if rng.uniform() < 0.75 else 0  # the giving hand
    kb = 1 - ka  # the taking hand, on the same side of the world
    origin, _, yaw = frame_axes(rng)
    lift = float(rng.uniform(-0.1, 0.2))  # how high the actor holds it out over its waist [m]
    sh_z = [0.82 * p.body.height for p in (A, B)]
    meet_z = min(z - 0.45 * p.body.arm for z, p in zip(sh_z, (A, B), strict=True)) + lift
    reach = [rng.uniform(0.68, 0.8) * p.body.arm for p in (A, B)]
    horiz = [np.sqrt(max(r**2 - 0.12**2 - (z - meet_z) ** 2, 0.04)) for r, z in zip(reach, sh_z, strict=True)]
    d = float(sum(horiz))
    A.root_xy[:] = to_world(origin, yaw, np.stack([np.full_like(t, -0.5 * d), np.zeros_like(t)], -1))
    B.root_xy[:] = to_world(origin, yaw, np.stack([np.full_like(t, 0.5 * d), np.zeros_like(t)], -1))
    face_each_other(A, B)
    B.head_pitch[:] = 0.2  # both look at the object
    A.head_pitch[:] = 0.2
    ctx.stage()
    A.build_trunk()
    B.build_trunk()
    relaxed(ctx)
    t_offer = float(rng.uniform(0.05, 0.25) * T)
    dur_a = float(rng.uniform(0.5, 0.8) / sa.tempo)
    t_reach = t_offer + 0.4 * dur_a + sb.lag  # the reactor reaches once it sees the hand coming
    dur_b = float(rng.uniform(0.4, 0.7) / sb.tempo)
    t_take = max(t_offer + dur_a, t_reach + dur_b)
    hold = float(rng.uniform(0.25, 0.6))
    t_let = max(min(t_take + hold, T - 0.9), t_take + 0.2)
    w_a = np.minimum(ramp(t, t_offer, t_take - t_offer), 1 - ramp(t, t_let + 0.05, 0.45 / sa.tempo))
    w_b = np.minimum(ramp(t, t_reach, t_take - t_reach), 1 - ramp(t, t_let, 0.2))
    # The reactor takes it to its chest, fingers still closed round it.
    keep = ramp(t, t_let, 0.5 / sb.tempo)
    chest = B.chest(0.0) + B.local([0.12, SIGN[kb] * 0.1, -0.12]) * (B.body.arm / 0.52)
    B.reach(kb, chest, keep, palm_w=B.local([0.0, -SIGN[kb], 0.3]), pole_w=B.local([-0.3, SIGN[kb] * 0.8, -0.8]))
    M = 0.5 * (A.shoulder(ka) + B.shoulder(kb))
    M[:, 2] = np.minimum(A.shoulder(ka)[:, 2], B.shoulder(kb)[:, 2]) - 0.45 * min(
        A.body.arm, B.body.arm) + lift
    u = np.zeros((ctx.n_frames, 3))
    u[:, :2] = A.root_xy - B.root_xy  # the taker's fingers point toward the giver
    hand_on_hand(M, u, B, kb, A, ka, w_b, w_a, apart=0.15 * ramp(t, t_let, 0.2))
    A.curl[:, ka] = (1 - w_a[:, None]) * A.curl[:, ka] + w_a[:, None] * 0.2
    A.spread[:, ka] = 0.15 + 0.2 * w_a
    B.curl[:, kb] = (1 - w_b[:, None]) * B.curl[:, kb] + w_b[:, None] * 0.05
    B.curl[:, kb] = (1 - keep[:, None]) * B.curl[:, kb] + keep[:, None] * 0.7
    A.build_arms()
    B.build_arms()
    start, end = hold_interval(np.minimum(w_a, w_b))
    # The giver's open palm under the object, the taker's fingers closed over it (and the giver's hand).
    give, take = hand_to_hand(ka, kb, start, end, "grasp", 0.35, 0.85)
    contacts = [dataclasses.replace(give, kind="palm"), take]
    close = {("actor", ka): np.minimum(ramp(t, t_take - 0.15, 0.15), 1 - ramp(t, t_let - 0.05, 0.1)),
             ("reactor", kb): np.minimum(ramp(t, t_take - 0.1, 0.15), 1 - ramp(t, t_let + 0.1, 0.1))}
    return Scene(
        actor=A,
        reactor=B,
        contacts=contacts,
        close=close,
        params={"hand": ("left", "right")[ka], "lift_m": round(lift, 4), "hold_s": round(hold, 4),
                "offer_s": round(t_offer, 4), "reach_s": round(t_reach, 4)},
    )
