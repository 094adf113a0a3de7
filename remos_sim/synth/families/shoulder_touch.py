"""Hand on the shoulder (comfort): the actor lays a hand on top of the reactor's shoulder (the one
across from it, face to face), rests it there (patting it a few times, or not), and takes it
back. The reactor answers a lag later: its head nods and turns a little toward the actor's arm (away
from the hand, which rests near its neck) and its trunk gives under the hand, toward the touched side."""

from __future__ import annotations

import numpy as np

from remos_sim.synth.families._common import (
    PALM_R,
    Ctx,
    face_each_other,
    frame_axes,
    hold_interval,
    ramp,
    relaxed,
    to_world,
    touch_offset,
)
from remos_sim.synth.geometry import normalize
from remos_sim.synth.person import IDX, SIGN
from remos_sim.synth.scene import Contact, Scene

NAME = "shoulder_touch"
MIN_SECONDS = 3.0
STAGED = True  # the real setup walks both persons in and out (staging.py)
CORE_SECONDS = 3.0  # the least time [s] the staged interaction takes


def build(ctx: Ctx) -> Scene:
    rng, t, T = ctx.rng, ctx.t, ctx.seconds
    A, B = ctx.actor, ctx.reactor
    sa, sb = ctx.actor_style, ctx.reactor_style
    ka = 1 if rng.uniform() < 0.7 else 0  # the actor's hand: mostly the right
    kb = 1 - ka  # the reactor's shoulder on the same side of the world (its left for a right hand)
    origin, _, yaw = frame_axes(rng)
    # Pelvis to pelvis: the actor's comfortable reach to the partner's shoulder top.
    d = float(rng.uniform(0.72, 0.84)) * A.body.arm + 0.02
    xa = np.full_like(t, -0.5 * d)
    xb = np.full_like(t, 0.5 * d)
    side = float(rng.uniform(-0.05, 0.05))
    A.root_xy[:] = to_world(origin, yaw, np.stack([xa, np.full_like(t, side)], -1))
    B.root_xy[:] = to_world(origin, yaw, np.stack([xb, np.zeros_like(t)], -1))
    face_each_other(A, B)
    t_reach = float(rng.uniform(0.05, 0.2) * T)
    dur = float(rng.uniform(0.5, 0.8) / sa.tempo)
    hold = float(rng.uniform(0.8, 1.5))
    t_off = min(t_reach + dur + hold, T - 0.7)
    back = float(rng.uniform(0.4, 0.6) / sa.tempo)
    w_a = np.minimum(ramp(t, t_reach, dur), 1 - ramp(t, t_off, back))
    # The reactor's answer: head toward the touched shoulder, a small lean in, a lag after the touch.
    t_feel = t_reach + dur + 0.5 * sb.lag
    answer = ramp(t, t_feel, 0.4 / sb.tempo) * (1 - ramp(t, t_off, 0.5))
    turn = float(rng.uniform(0.1, 0.3))
    B.head_yaw[:] = -SIGN[kb] * turn * answer  # + yaw turns toward the left
    B.head_pitch[:] = float(rng.uniform(0.05, 0.2)) * answer
    B.lean[:] = 0.06 * answer
    B.side_lean[:] = -SIGN[kb] * 0.05 * answer  # the touched shoulder gives under the hand (+ leans right)
    ctx.stage()
    A.build_trunk()
    B.build_trunk()
    relaxed(ctx)
    # The palm on top of the shoulder, fingers over it toward the back, a little in from its end.
    col, sh = B.joints[:, IDX[f"{('left', 'right')[kb]}_collar"]], B.shoulder(kb)
    top = col + float(rng.uniform(0.85, 1.0)) * (sh - col)
    up = np.array([0.0, 0.0, 1.0])
    u = np.zeros_like(top)
    u[:, :2] = B.root_xy - A.root_xy
    u = normalize(u)
    # Fingers back over the shoulder and a little outward: the thumb, on the neck side, stays off it.
    out = np.zeros_like(top)
    out[:, :2] = (sh - col)[:, :2]
    e1 = normalize(u - 0.15 * up + 0.45 * normalize(out))
    pats = int(rng.integers(0, 4))
    pat = np.zeros_like(t)
    if pats:
        f = float(rng.uniform(2.0, 3.0) * sa.tempo)
        t_pat = t_reach + dur + 0.15
        pat = 0.5 * (1 - np.cos(2 * np.pi * f * (t - t_pat))) * ((t >= t_pat) & (t < t_pat + pats / f))
    la = np.linalg.norm(A.body.finger_base[1])
    center = touch_offset(top + 0.15 * up, np.broadcast_to(up, top.shape), B, f"{('left', 'right')[kb]}_upper_arm",
                          radius=PALM_R, gap=-0.002, axis=e1, half_length=0.5 * la)
    # A pat lifts the heel of the hand a little and puts it back, never off by more than the 2 cm a
    # contact allows.
    lift = 0.012 * pat
    # On the way there and back the hand arcs over the shoulder (up and toward the actor): the straight
    # blend from hanging to resting would pass through it. reach() blends target_w by w_a, so the
    # arc's bump 4 w (1 - w) comes from adding 4 (1 - w) to the target.
    arc = 4 * (1 - w_a)[:, None] * (0.09 * up - 0.14 * u)
    A.reach(ka, center + lift[:, None] * up - 0.5 * la * e1 + arc, w_a, palm_w=np.broadcast_to(-up, top.shape),
            hand_dir_w=e1, pole_w=A.local([-0.3, SIGN[ka] * 0.9, -0.5]))
    A.curl[:, ka] = (1 - w_a[:, None]) * A.curl[:, ka] + w_a[:, None] * 0.1
    A.spread[:, ka] = 0.15 - 0.1 * w_a
    A.build_arms()
    B.build_arms()
    start, end = hold_interval(w_a)
    contacts = [Contact(who="actor", hand=f"{('left', 'right')[ka]}_hand", part=f"{('left', 'right')[kb]}_upper_arm",
                        start=start, end=end, kind="palm", curl=0.45)]
    return Scene(
        actor=A,
        reactor=B,
        contacts=contacts,
        close={("actor", ka): w_a},
        params={"hand": ("left", "right")[ka], "shoulder": ("left", "right")[kb], "pats": pats,
                "hold_s": round(hold, 4), "head_turn_rad": round(turn, 4)},
    )
