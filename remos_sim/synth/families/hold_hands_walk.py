"""Holding hands while walking: side by side, the actor takes the reactor's near hand (the actor's
right in the reactor's left when the reactor walks on its right, and the other way round), palms
together, and leads off; the reactor starts a lag later as the held arm draws it along, keeps the
actor's pace (its own stride), slows and stops with it, and they let go."""

from __future__ import annotations

import numpy as np

from remos_sim.synth.families._common import (
    PALM_R,
    Ctx,
    ease,
    frame_axes,
    hand_to_hand,
    hold_interval,
    ramp,
    relaxed,
    to_world,
)
from remos_sim.synth.geometry import normalize
from remos_sim.synth.person import SIGN
from remos_sim.synth.scene import Scene

NAME = "hold_hands_walk"
MIN_SECONDS = 3.0
STAGED = True  # the real setup walks both persons in (from behind) and out (staging.py)
CORE_SECONDS = 3.0  # the least time [s] the staged interaction takes


def build(ctx: Ctx) -> Scene:
    rng, t, T = ctx.rng, ctx.t, ctx.seconds
    A, B = ctx.actor, ctx.reactor
    sa, sb = ctx.actor_style, ctx.reactor_style
    right = rng.uniform() < 0.5  # the reactor walks on the actor's right
    ka = 1 if right else 0  # the actor's hand on the reactor's side
    kb = 1 - ka
    origin, _, yaw = frame_axes(rng)
    gap = float(rng.uniform(0.6, 0.72)) * (A.body.height + B.body.height) / 3.4  # side by side [m]
    t_hold = float(rng.uniform(0.05, 0.2) * T)
    t_go = t_hold + float(rng.uniform(0.5, 0.8))
    speed = float(rng.uniform(0.6, 1.1) * sa.tempo)
    lag = 0.5 * sb.lag
    # Both walks end inside the hold (its release comes at least 0.2 s after and by 0.5 s before the end).
    dist = float(min(speed * rng.uniform(1.0, 2.2), speed * max(T - 0.8 - t_go - lag, 0.2) / 1.875))
    dur = 1.875 * dist / speed
    curve = float(rng.uniform(-0.3, 0.3))  # a gentle turn of the way over the walk [rad]
    y_a = 0.5 * gap * (1.0 if right else -1.0)  # + y: the actor's left; the reactor on -y when right
    s_a, s_b = dist * ease(t, t_go, dur), dist * ease(t, t_go + lag, dur)
    head_a, head_b = curve * s_a / max(dist, 1e-6), curve * s_b / max(dist, 1e-6)

    def path(s, h, y0):
        # Along a circular arc of total turn `curve`: forward x, lateral y, offset y0 to the side.
        k = curve / max(dist, 1e-6)
        x = np.where(abs(k) > 1e-6, np.sin(h) / np.where(abs(k) > 1e-6, k, 1.0), s)
        y = np.where(abs(k) > 1e-6, (1 - np.cos(h)) / np.where(abs(k) > 1e-6, k, 1.0), 0.0)
        return np.stack([x - y0 * np.sin(h), y + y0 * np.cos(h)], -1)

    A.root_xy[:] = to_world(origin, yaw, path(s_a, head_a, y_a))
    B.root_xy[:] = to_world(origin, yaw, path(s_b, head_b, -y_a))
    A.heading[:] = yaw + head_a
    B.heading[:] = yaw + head_b
    # The held arm draws the reactor: it leans forward a little as it is pulled off.
    B.lean[:] = 0.06 * ramp(t, t_go, 0.3) * (1 - ramp(t, t_go + lag + 0.3, 0.4))
    A.head_yaw[:] = -SIGN[ka] * 0.25 * ramp(t, t_hold - 0.3, 0.4) * (1 - ramp(t, t_go, 0.5))  # looks at the partner
    ctx.stage()
    A.build_trunk()
    B.build_trunk()
    relaxed(ctx)
    t_let = min(t_go + lag + dur + rng.uniform(0.2, 0.6), T - 0.5)
    w_a = np.minimum(ramp(t, t_hold - 0.45 / sa.tempo, 0.45 / sa.tempo), 1 - ramp(t, t_let, 0.35))
    w_b = np.minimum(ramp(t, t_hold - 0.35 / sb.tempo, 0.35 / sb.tempo), 1 - ramp(t, t_let, 0.3))
    # Joined hands low between them: the actor's palm faces back, the reactor's forward.
    up = np.array([0.0, 0.0, 1.0])
    M = 0.5 * (A.shoulder(ka) + B.shoulder(kb))
    M[:, 2] = np.minimum(A.shoulder(ka)[:, 2] - 0.72 * A.body.arm, B.shoulder(kb)[:, 2] - 0.72 * B.body.arm)
    fwd = np.zeros_like(M)
    fwd[:, :2] = np.stack([np.cos(A.heading), np.sin(A.heading)], -1)
    M = M + 0.08 * fwd
    lat = np.zeros_like(M)
    lat[:, :2] = B.root_xy - A.root_xy
    lat = normalize(lat - np.sum(lat * fwd, -1, keepdims=True) * fwd)
    n_a = -fwd  # the actor's palm normal, toward the reactor's palm behind it
    # As in a handshake the hands lie along each other, fingers across toward the partner (round the
    # back of its hand): the forearms, thicker than the palms, stay apart.
    e1_a = normalize(lat - 0.3 * up)
    e1_b = -e1_a
    g = PALM_R - 0.001
    la, lb = np.linalg.norm(A.body.finger_base[1]), np.linalg.norm(B.body.finger_base[1])
    # The apart ramp lets go by moving the hands apart along the palms' normal.
    apart = 0.1 * ramp(t, t_let, 0.25)[:, None]
    pa = M - (g + apart) * n_a
    pb = M + (g + apart) * n_a
    # Reaching in, the actor's hand comes from in front and the reactor's from behind (reach() blends
    # the target by w, so 4 (1 - w) on it is a bump of 4 w (1 - w)): the two never pass through each other.
    pa = pa + 4 * (1 - w_a)[:, None] * 0.06 * fwd
    pb = pb - 4 * (1 - w_b)[:, None] * 0.06 * fwd
    A.reach(ka, pa - 0.5 * la * e1_a, w_a, palm_w=n_a, hand_dir_w=e1_a, pole_w=A.local([-1.0, 0.0, -0.3]))
    B.reach(kb, pb - 0.5 * lb * e1_b, w_b, palm_w=-n_a, hand_dir_w=e1_b, pole_w=B.local([-1.0, 0.0, -0.3]))
    for p, k, w in ((A, ka, w_a), (B, kb, w_b)):
        p.curl[:, k] = (1 - w[:, None]) * p.curl[:, k] + w[:, None] * 0.05
        p.spread[:, k] = 0.15 + 0.2 * w
    A.build_arms()
    B.build_arms()
    start, end = hold_interval(np.minimum(w_a, w_b))
    contacts = hand_to_hand(ka, kb, start, end, "grasp", 0.8, 0.8)
    close = {("actor", ka): np.minimum(ramp(t, t_hold - 0.1, 0.15), 1 - ramp(t, t_let - 0.1, 0.1)),
             ("reactor", kb): np.minimum(ramp(t, t_hold - 0.05, 0.15), 1 - ramp(t, t_let - 0.1, 0.1))}
    return Scene(
        actor=A,
        reactor=B,
        contacts=contacts,
        close=close,
        params={"reactor_side": "right" if right else "left", "walk_m": round(dist, 4),
                "speed_mps": round(speed, 4), "lag_s": round(lag, 4), "turn_rad": round(curve, 4)},
    )
