"""Handshake: the actor walks up and offers a hand; the reactor answers it after a lag, the hands
close around each other, shake with the actor's rhythm, and release. The reactor steps in by part
of the remaining distance and uses the hand the actor offers. In the real setup the two stand off
each other's facing axis toward the offered hand (up to a passing shake) and face partly along it."""

from __future__ import annotations

import numpy as np

from remos_sim.synth.families._common import (
    Ctx,
    ease,
    face_each_other,
    frame_axes,
    hold_interval,
    move_duration,
    ramp,
    relaxed,
    to_world,
)
from remos_sim.synth.geometry import normalize
from remos_sim.synth.person import SIGN
from remos_sim.synth.scene import Contact, Scene

NAME = "handshake"
MIN_SECONDS = 3.0
STAGED = True  # the real setup walks both persons in and out (staging.py)
CORE_SECONDS = 2.2  # the least time [s] the staged interaction takes
CORE_LEAD = 1.3  # [s] hands are offered in the last steps: the shake may start before the arrival
PALM_R = 0.03  # capsules.py palm radius [m]


def build(ctx: Ctx) -> Scene:
    rng, t, T = ctx.rng, ctx.t, ctx.seconds
    A, B = ctx.actor, ctx.reactor
    sa, sb = ctx.actor_style, ctx.reactor_style
    k = 1 if rng.uniform() < 0.8 else 0  # the offered hand: mostly the right one
    side = "right" if k == 1 else "left"
    origin, _, yaw = frame_axes(rng)
    # Handshake distance from how far both can comfortably reach (pelvis to pelvis) [m].
    reach = [rng.uniform(0.70, 0.80) * p.body.arm for p in (A, B)]
    sh_z = [0.82 * p.body.height for p in (A, B)]  # about the shoulder heights [m]
    meet_z = min(z - 0.42 * p.body.arm for z, p in zip(sh_z, (A, B), strict=True))
    horiz = [np.sqrt(max(r**2 - 0.16**2 - (z - meet_z) ** 2, 0.04)) for r, z in zip(reach, sh_z, strict=True)]
    d_meet = float(sum(horiz)) + 0.08  # room for the fingers in front of the partner's chest
    walk = float(rng.uniform(0.3, 1.4))
    t_walk = float(rng.uniform(0.0, 0.3))
    speed = rng.uniform(0.6, 1.0) * sa.tempo
    # A short clip shortens the approach, never speeds it up past the drawn walking speed (a walk
    # squeezed into the clip outran the feet: the pelvis sank to a kneel to reach the planted foot).
    walk = min(walk, speed * 0.38 * T / 1.875)
    if ctx.real:
        walk = 0.0  # the staging walks both persons in
    dur_walk = move_duration(walk, 1.875 * walk / speed)
    t_arrive = t_walk + dur_walk
    # The reactor meets a long approach halfway (not at all when staged: walk is 0).
    b_step = float(rng.uniform(0.0, 0.25)) * (walk / 1.4)
    xa = -0.5 * d_meet - walk + (walk - b_step) * ease(t, t_walk, dur_walk)
    xb = np.full_like(t, 0.5 * d_meet) - b_step * ease(t, t_walk + sb.lag + 0.2, 0.8)
    side_off = float(rng.uniform(-0.08, 0.08))
    # The real stance: the partner stands off the actor's facing axis toward the offered hand, the
    # offering shoulders closer (CMU 18/19 meet 0.67 m ahead, 0.41 m aside), and each faces partly
    # along the axis, partly toward the other. v4 (stance 0): face to face on the axis.
    stance = SIGN[k] * float(rng.uniform(0.1, 0.6)) if ctx.real else 0.0
    A.root_xy[:] = to_world(origin, yaw, np.stack([xa, np.full_like(t, side_off)], -1))
    B.root_xy[:] = to_world(origin, yaw, np.stack([xb, np.full_like(t, stance)], -1))
    face_each_other(A, B)
    axis = to_world(origin, yaw, np.array([[0.0, stance]])) - to_world(origin, yaw, np.zeros((1, 2)))
    if stance:
        off = np.arctan2(stance - side_off, xb - xa)  # (N,) the partner's angle off the axis [rad]
        for p in (A, B):
            p.heading[:] = p.heading - float(rng.uniform(0.6, 1.0)) * off
    # After the shake the actor either stays, steps back, or turns away.
    t_raise_a = t_arrive - rng.uniform(0.2, 0.5)
    dur_a = rng.uniform(0.45, 0.7) / sa.tempo
    t_raise_b = t_raise_a + sb.lag
    dur_b = rng.uniform(0.45, 0.7) / sb.tempo
    t_grip = max(t_raise_a + dur_a, t_raise_b + dur_b)
    n_shakes = int(rng.integers(2, 5))
    f_shake = rng.uniform(1.6, 2.8) * sa.tempo
    amp = rng.uniform(0.02, 0.06)
    t_release = min(t_grip + n_shakes / f_shake + rng.uniform(0.1, 0.4), T - 0.8)
    rel_a = rng.uniform(0.35, 0.55) / sa.tempo
    rel_b = rel_a + 0.5 * sb.lag
    w_a = np.minimum(ramp(t, t_raise_a, dur_a), 1 - ramp(t, t_release, rel_a))
    w_b = np.minimum(ramp(t, t_raise_b, dur_b), 1 - ramp(t, t_release + 0.05, rel_b))
    ctx.stage()
    A.build_trunk()
    B.build_trunk()
    relaxed(ctx)
    # The meeting point: between the two offering shoulders, at about waist to chest height.
    ka, kb = k, 1 - k  # face to face, the actor's right hand meets the reactor's right hand across
    kb = k
    sh_a, sh_b = A.shoulder(ka), B.shoulder(kb)
    M = 0.5 * (sh_a + sh_b)
    M[:, 2] = np.minimum(sh_a[:, 2] - 0.42 * A.body.arm, sh_b[:, 2] - 0.42 * B.body.arm)
    shake = (
        amp * np.sin(2 * np.pi * f_shake * (t - t_grip)) * ramp(t, t_grip, 0.15) * (1 - ramp(t, t_release - 0.1, 0.2))
    )
    M[:, 2] += shake
    u = np.zeros_like(M)
    u[:, :2] = B.root_xy - A.root_xy - axis  # along the facing axis: the stance is sideways
    u = normalize(u)
    e1 = normalize(u + np.array([0.0, 0.0, -0.25]))
    # Palm normals: a right hand faces its owner's left (z x forward); a left hand its right.
    n_a = normalize(np.cross([0.0, 0.0, 1.0], u)) * (1.0 if k == 1 else -1.0)
    pa = M - (PALM_R - 0.001) * n_a
    pb = M + (PALM_R - 0.001) * n_a
    la = np.linalg.norm(A.body.finger_base[1])
    lb = np.linalg.norm(B.body.finger_base[1])
    A.reach(ka, pa - 0.5 * la * e1, w_a, palm_w=n_a, hand_dir_w=e1, pole_w=A.local([-0.3, SIGN[ka] * 0.7, -1.0]))
    B.reach(kb, pb + 0.5 * lb * e1, w_b, palm_w=-n_a, hand_dir_w=-e1, pole_w=B.local([-0.3, SIGN[kb] * 0.7, -1.0]))
    # Open the hand while offering it, close it around the partner's once they meet.
    for p, kk, w in ((A, ka, w_a), (B, kb, w_b)):
        p.curl[:, kk] = (1 - w[:, None]) * p.curl[:, kk] + w[:, None] * 0.05
        p.spread[:, kk] = 0.15 + 0.3 * w
    B.head_pitch[:] = (
        0.15
        * rng.uniform(0.0, 1.0)
        * np.sin(2 * np.pi * f_shake * 0.5 * (t - t_grip))
        * (ramp(t, t_grip, 0.2) * (1 - ramp(t, t_release, 0.2)))
    )
    A.build_arms()
    B.build_arms()
    start, end = hold_interval(np.minimum(w_a, w_b))
    grip = 0.85
    close_a = np.minimum(ramp(t, t_grip - 0.15, 0.15), 1 - ramp(t, t_release - 0.1, 0.1))
    close_b = np.minimum(ramp(t, t_grip - 0.1, 0.15), 1 - ramp(t, t_release - 0.05, 0.1))
    contacts = [
        Contact(who="actor", hand=f"{side}_hand", part=f"{side}_hand", start=start, end=end, kind="grasp", curl=grip),
        Contact(who="reactor", hand=f"{side}_hand", part=f"{side}_hand", start=start, end=end, kind="grasp", curl=grip),
    ]
    return Scene(
        actor=A,
        reactor=B,
        contacts=contacts,
        close={("actor", ka): close_a, ("reactor", kb): close_b},
        params={
            "hand": side,
            "shakes": n_shakes,
            "shake_hz": round(float(f_shake), 4),
            "shake_amplitude_m": round(float(amp), 4),
            "approach_m": round(walk, 4),
            "stance_side_m": round(float(stance), 4),
        },
    )
