"""Push and stagger: the actor steps in and shoves the reactor's chest with one or both palms.
The reactor is driven back along the push direction by a distance that scales with the push, leans
back, throws its arms out for balance (more for a harder push) and steps to catch itself; a
one-handed push also turns it."""

from __future__ import annotations

import numpy as np

from remos_sim.synth.families._common import (
    Ctx,
    ease,
    frame_axes,
    hold_interval,
    ramp,
    relaxed,
    to_world,
    touch_offset,
)
from remos_sim.synth.geometry import normalize
from remos_sim.synth.person import SIGN
from remos_sim.synth.scene import Contact, Scene

NAME = "push"
MIN_SECONDS = 2.5
STAGED = True  # the real setup walks both persons in and out (staging.py)
CORE_SECONDS = 2.2  # the least time [s] the staged interaction takes
PALM_R = 0.03


def build(ctx: Ctx) -> Scene:
    rng, t, T = ctx.rng, ctx.t, ctx.seconds
    A, B = ctx.actor, ctx.reactor
    sa, sb = ctx.actor_style, ctx.reactor_style
    hands = [0, 1] if rng.uniform() < 0.65 else [int(rng.integers(0, 2))]
    strength = float(rng.uniform(0.2, 1.0))
    origin, _, yaw = frame_axes(rng)
    # A harder push shows in the actor: a longer lunge, more lean, a faster thrust.
    lunge = (0.1 + 0.3 * strength) * float(rng.uniform(0.9, 1.1))
    # Pelvis to pelvis at the contact: the actor's comfortable reach plus the reactor's chest depth.
    d0 = float(rng.uniform(0.64, 0.74)) * A.body.arm + 0.10 * B.body.height / 1.7 + lunge
    t_contact = float(rng.uniform(0.25, 0.4) * T)
    dur_c = float(rng.uniform(0.2, 0.35))
    t_step = t_contact - rng.uniform(0.35, 0.55) / sa.tempo
    # Push direction: along the line between them, turned by up to 25 degrees.
    ang = float(rng.uniform(-0.45, 0.45))
    push_dir = np.array([np.cos(ang), np.sin(ang)])
    back = strength * rng.uniform(0.35, 0.6) * (1.0 + 0.15 * (len(hands) == 2))
    # The reactor: gives a little while touched, then staggers back (at its own recovery speed).
    dur_s = max(rng.uniform(0.8, 1.2) / sb.tempo, 1.6 * back)
    move = 0.08 * ease(t, t_contact, dur_c) + 0.92 * ease(t, t_contact + 0.7 * dur_c, dur_s)
    xa = -0.5 * d0 + lunge * ease(t, t_step, t_contact + dur_c - t_step)
    A.root_xy[:] = to_world(origin, yaw, np.stack([xa, np.zeros_like(t)], -1))
    B.root_xy[:] = to_world(origin, yaw, np.array([0.5 * d0, 0.0]) + back * move[:, None] * push_dir)
    A.heading[:] = yaw
    twist = 0.0 if len(hands) == 2 else -SIGN[hands[0]] * 0.5 * strength
    B.heading[:] = (
        yaw + np.pi + ang * 0.3 * move + twist * ease(t, t_contact, 0.5) * (1 - ease(t, t_contact + 0.8, 1.0))
    )
    jolt = ramp(t, t_contact + 0.5 * dur_c, 0.2) * (1 - ramp(t, t_contact + 0.3, 0.9 / sb.tempo))
    B.lean[:] = -0.35 * strength * jolt
    B.head_pitch[:] = -0.25 * strength * jolt
    B.crouch[:] = 0.05 * strength * jolt
    A.lean[:] = (0.06 + 0.2 * strength) * ramp(t, t_step, 0.4) * (1 - ramp(t, t_contact + dur_c, 0.6))
    ctx.stage()
    A.build_trunk()
    B.build_trunk()
    relaxed(ctx)
    fwd_b = B.forward()
    la = np.linalg.norm(A.body.finger_base[1])
    # Fingers up and tipped toward the chest: the heel of the hand and the (thicker) wrist stay out.
    e1 = normalize(np.array([0.0, 0.0, 1.0]) - 0.3 * fwd_b)
    targets = {}
    for ka in hands:
        # The palm on the reactor's chest, on the side facing the pushing hand.
        lateral = B.local([0.0, SIGN[1 - ka] * (0.075 if len(hands) == 2 else 0.05), 0.0])
        base = B.chest(0.1) + lateral - 0.05 * fwd_b
        center = touch_offset(base, fwd_b, B, "chest", radius=PALM_R, gap=-0.002, axis=e1, half_length=0.5 * la)
        targets[ka] = center - 0.5 * la * e1
    # The hands leave the chest when the push ends or the reactor gets out of reach, if sooner.
    out = np.zeros(ctx.n_frames, dtype=bool)
    for ka, wt in targets.items():
        out |= np.linalg.norm(wt - A.shoulder(ka), axis=-1) > 0.97 * A.body.arm
    late = np.flatnonzero(out & (t > t_contact + 0.1))
    t_release = min(t_contact + dur_c, t[late[0]] - 0.1) if len(late) else t_contact + dur_c
    thrust = (0.6 - 0.3 * strength) / sa.tempo
    w_a = np.minimum(ramp(t, t_contact - thrust, thrust), 1 - ramp(t, t_release, 0.3))
    contacts, close = [], {}
    for ka, wt in targets.items():
        A.reach(ka, wt, w_a, palm_w=-fwd_b, hand_dir_w=e1, pole_w=A.local([-0.4, SIGN[ka] * 0.8, -0.6]))
        A.spread[:, ka] = 0.15 + 0.35 * w_a
        A.curl[:, ka] = (1 - w_a[:, None]) * A.curl[:, ka] + w_a[:, None] * 0.1
        start, end = hold_interval(w_a)
        contacts.append(
            Contact(
                who="actor",
                hand=("left_hand", "right_hand")[ka],
                part="chest",
                start=start,
                end=end,
                kind="push",
                curl=0.15,
            )
        )
        close[("actor", ka)] = w_a
    # Balance: arms fly out and forward with the stagger, more for a harder push.
    flail = strength * ramp(t, t_contact + 0.05, 0.25) * (1 - ramp(t, t_contact + 0.5, 0.8 / sb.tempo))
    for kb in range(2):
        ph = rng.uniform(0.8, 1.2)
        tgt = B.shoulder(kb) + B.local([0.35 * ph, SIGN[kb] * 0.35, -0.25]) * B.body.arm
        B.reach(kb, tgt, flail, pole_w=B.local([-0.3, SIGN[kb], -0.4]))
    A.build_arms()
    B.build_arms()
    return Scene(
        actor=A,
        reactor=B,
        contacts=contacts,
        close=close,
        params={
            "hands": [("left", "right")[k] for k in hands],
            "strength": round(strength, 4),
            "stagger_m": round(float(back), 4),
            "push_angle_rad": round(ang, 4),
        },
    )
