"""High five: the actor raises a hand (or both) and claps it against the reactor's, palms flat and
fingers spread. The reactor raises the hand on the same side of the world (the actor's right meets
the reactor's left) after a lag, at the height the actor sets, and rebounds with the actor's speed."""

from __future__ import annotations

import numpy as np

from remos_sim.synth.families._common import (
    Ctx,
    ease,
    face_each_other,
    frame_axes,
    hand_to_hand,
    hold_interval,
    move_duration,
    ramp,
    relaxed,
    to_world,
)
from remos_sim.synth.geometry import normalize
from remos_sim.synth.person import SIGN
from remos_sim.synth.scene import Scene

NAME = "high_five"
MIN_SECONDS = 2.5
STAGED = True  # the real setup walks both persons in and out (staging.py)
CORE_SECONDS = 2.2  # the least time [s] the staged interaction takes
PALM_R = 0.03


def build(ctx: Ctx) -> Scene:
    rng, t, T = ctx.rng, ctx.t, ctx.seconds
    A, B = ctx.actor, ctx.reactor
    sa, sb = ctx.actor_style, ctx.reactor_style
    hands = [1] if rng.uniform() < 0.45 else [0] if rng.uniform() < 0.6 else [0, 1]
    origin, _, yaw = frame_axes(rng)
    lift = float(rng.uniform(0.05, 0.35))  # palm height over the shoulders [m]
    reach = [rng.uniform(0.70, 0.80) * p.body.arm for p in (A, B)]
    sh_z = [0.82 * p.body.height for p in (A, B)]  # about the shoulder heights [m]
    meet_z = 0.5 * sum(sh_z) + lift
    horiz = [np.sqrt(max(r**2 - 0.1**2 - (meet_z - z) ** 2, 0.04)) for r, z in zip(reach, sh_z, strict=True)]
    d_meet = float(sum(horiz)) + 0.08
    walk = float(rng.uniform(0.0, 1.2))
    t_walk = float(rng.uniform(0.0, 0.3))
    speed = float(rng.uniform(0.6, 1.0) * sa.tempo)  # peak walking speed [m/s]
    # A short clip shortens the walk rather than speeding it up; a short walk takes long enough for
    # its acceleration to stay within what friction gives (move_duration).
    walk = min(walk, speed * 0.3 * T / 1.875)
    if ctx.real:
        walk = 0.0  # the staging walks both persons in
    dur_walk = move_duration(walk, 1.875 * walk / speed) if walk > 0 else 0.0
    xa = -0.5 * d_meet - walk + walk * ease(t, t_walk, max(dur_walk, 1e-3))
    xb = np.full_like(t, 0.5 * d_meet)
    A.root_xy[:] = to_world(origin, yaw, np.stack([xa, np.full_like(t, rng.uniform(-0.05, 0.05))], -1))
    B.root_xy[:] = to_world(origin, yaw, np.stack([xb, np.zeros_like(t)], -1))
    face_each_other(A, B)
    dur_a = rng.uniform(0.45, 0.75) / sa.tempo
    t_hit = max(t_walk + dur_walk, 0.35 * T) + rng.uniform(0.0, 0.1 * T)
    t_raise_a = t_hit - dur_a
    dur_b = min(rng.uniform(0.4, 0.7) / sb.tempo, dur_a + 0.2)
    t_raise_b = t_raise_a + sb.lag
    t_b_up = t_raise_b + dur_b
    t_hit = max(t_hit, t_b_up)
    hold = float(rng.uniform(0.15, 0.3))
    speed = 1.0 / dur_a  # the actor's swing speed sets the rebound
    back_a = rng.uniform(0.3, 0.5) / sa.tempo
    back_b = back_a * rng.uniform(0.8, 1.2)
    w_a = np.minimum(ramp(t, t_hit - dur_a, dur_a), 1 - ramp(t, t_hit + hold, back_a))
    w_b = np.minimum(ramp(t, t_b_up - dur_b, dur_b), 1 - ramp(t, t_hit + hold, back_b))
    # The reactor leans back a little on the hit, more for a faster swing.
    B.lean[:] = -0.08 * speed * ramp(t, t_hit, 0.1) * (1 - ramp(t, t_hit + hold, 0.6))
    ctx.stage()
    A.build_trunk()
    B.build_trunk()
    relaxed(ctx)
    u = np.zeros((ctx.n_frames, 3))
    u[:, :2] = B.root_xy - A.root_xy
    u = normalize(u)
    up = np.array([0.0, 0.0, 1.0])
    contacts, close = [], {}
    rebound = 0.06 * speed * ramp(t, t_hit + hold, 0.15) * (1 - ramp(t, t_hit + hold + 0.2, 0.4))
    for ka in hands:
        kb = 1 - ka
        sh_a, sh_b = A.shoulder(ka), B.shoulder(kb)
        M = 0.5 * (sh_a + sh_b)
        M[:, 2] = 0.5 * (sh_a[:, 2] + sh_b[:, 2]) + lift
        # Palms flush and parallel, one hand a little higher: the wrists (thicker than the palms)
        # stay apart.
        e1 = np.broadcast_to(up, u.shape)
        dz = float(rng.choice([-1.0, 1.0])) * 0.026 * up
        pa = M - (PALM_R - 0.001) * u - rebound[:, None] * u + dz
        pb = M + (PALM_R - 0.001) * u + rebound[:, None] * u - dz
        la, lb = np.linalg.norm(A.body.finger_base[1]), np.linalg.norm(B.body.finger_base[1])
        pole_a = A.local([-0.2, SIGN[ka] * 1.0, -0.6])
        pole_b = B.local([-0.2, SIGN[kb] * 1.0, -0.6])
        A.reach(ka, pa - 0.5 * la * e1, w_a, palm_w=u, hand_dir_w=e1, pole_w=pole_a)
        B.reach(kb, pb - 0.5 * lb * e1, w_b, palm_w=-u, hand_dir_w=e1, pole_w=pole_b)
        for p, k, w in ((A, ka, w_a), (B, kb, w_b)):
            p.curl[:, k] = (1 - w[:, None]) * p.curl[:, k]
            p.spread[:, k] = 0.15 + 0.85 * w
        start, end = hold_interval(np.minimum(w_a, w_b))
        contacts += hand_to_hand(ka, kb, start, end, "palm", 0.0, 0.0)
        close[("actor", ka)] = w_a
        close[("reactor", kb)] = w_b
    A.build_arms()
    B.build_arms()
    return Scene(
        actor=A,
        reactor=B,
        contacts=contacts,
        close=close,
        params={
            "hands": ["left", "right"] if len(hands) == 2 else ["left", "right"][hands[0]],
            "lift_m": round(lift, 4),
            "hold_s": round(hold, 4),
            "approach_m": round(walk, 4),
        },
    )
