"""Partner dance with a hand hold and an underarm turn: the lead (actor) holds the follower's right
hand in its left, palm over palm, and steps a basic on the beat (forward, back, to the side); the
follower answers each step a lag later, moving with the lead (back when the lead comes forward).
For the turn the lead raises the joined hands; at the top the follower lets go, spins once under
the lead's raised hand and takes it again."""

from __future__ import annotations

import numpy as np

from remos_sim.synth.families._common import (
    Ctx,
    ease,
    frame_axes,
    hand_on_hand,
    hold_intervals,
    ramp,
    relaxed,
    to_world,
)
from remos_sim.synth.scene import Contact, Scene

NAME = "dance"
MIN_SECONDS = 3.0
STAGED = True  # the real setup walks both persons in and out (staging.py)
CORE_SECONDS = 2.6  # the least time [s] the staged interaction takes


def build(ctx: Ctx) -> Scene:
    rng, t, T = ctx.rng, ctx.t, ctx.seconds
    A, B = ctx.actor, ctx.reactor
    sa, sb = ctx.actor_style, ctx.reactor_style
    origin, _, yaw = frame_axes(rng)
    beat = 1.0 / (rng.uniform(1.6, 2.2) * sa.tempo)  # seconds per beat
    lag = 0.6 * sb.lag
    # Hold distance from a comfortable reach of both to the joined hands (room for a lagging step).
    sh_z = [0.82 * p.body.height for p in (A, B)]
    meet_z = min(z - 0.42 * p.body.arm for z, p in zip(sh_z, (A, B), strict=True))
    reach = [rng.uniform(0.64, 0.7) * p.body.arm for p in (A, B)]
    d_hold = float(
        sum(np.sqrt(max(r**2 - 0.15**2 - (z - meet_z) ** 2, 0.02)) for r, z in zip(reach, sh_z, strict=True))
    )
    d_hold = max(d_hold, 0.5)
    # The lead's basic: a move per two beats, along (x) or across (y) the line between them.
    xa, ya = np.zeros_like(t), np.zeros_like(t)
    xb, yb = np.zeros_like(t), np.zeros_like(t)
    moves = []
    tm = float(rng.uniform(0.1, 0.4))
    turn = rng.uniform() < 0.75 and T >= 3.0
    t_turn = float(rng.uniform(0.3, 0.45) * T) if turn else np.inf
    dur_turn = float(rng.uniform(1.1, 1.5) / sb.tempo)
    while tm < T - 0.3:
        if turn and t_turn - 2 * beat < tm < t_turn + dur_turn:
            tm += beat
            continue
        kind = int(rng.integers(0, 3))
        amp = rng.uniform(0.08, 0.15)
        moves.append((tm, kind, amp))
        tm += 2 * beat
    off_x, off_y = 0.0, 0.0
    for tm, kind, amp in moves:
        w_a = ease(t, tm, 1.6 * beat)
        w_b = ease(t, tm + lag, 1.6 * beat / sb.tempo * sa.tempo)
        dx, dy = [(amp, 0.0), (-amp, 0.0), (0.0, amp * float(rng.choice([-1.0, 1.0])))][kind]
        # Keep the couple near home: a move away is followed by one back.
        if abs(off_x + dx) > 0.3:
            dx = -dx
        if abs(off_y + dy) > 0.3:
            dy = -dy
        off_x, off_y = off_x + dx, off_y + dy
        xa += dx * w_a
        ya += dy * w_a
        xb += dx * w_b  # the follower moves the same way in the world: back when the lead comes forward
        yb += dy * w_b
    A.root_xy[:] = to_world(origin, yaw, np.stack([xa - 0.5 * d_hold, ya], -1))
    B.root_xy[:] = to_world(origin, yaw, np.stack([xb + 0.5 * d_hold, yb], -1))
    spin = ease(t, t_turn, dur_turn) if turn else np.zeros_like(t)
    d = B.root_xy - A.root_xy
    face = np.unwrap(np.arctan2(d[:, 1], d[:, 0]))
    A.heading[:] = face
    B.heading[:] = face + np.pi - 2 * np.pi * spin  # the follower turns clockwise once
    sway = 0.04 * np.sin(np.pi * t / beat)
    A.side_lean[:] = 0.5 * sway
    B.side_lean[:] = -0.5 * np.sin(np.pi * (t - lag) / beat) * 0.04
    ctx.stage()
    A.build_trunk()
    B.build_trunk()
    relaxed(ctx)
    t_grip = float(rng.uniform(0.0, 0.25))
    w_hold = ramp(t, t_grip - 0.3, 0.3) if t_grip > 0.3 else np.ones_like(t)
    if ctx.real:  # staged: take the hand on arriving, let it go before leaving
        w_hold = np.minimum(ramp(t, t_grip, 0.4), 1 - ramp(t, T - 0.6, 0.4))
    # Joined hands at waist height between them. For the turn the lead raises them; at the top the
    # follower lets go, spins under the lead's raised hand, and takes it again after the turn.
    ka, kb = 0, 1
    M = 0.5 * (A.shoulder(ka) + B.shoulder(kb))
    M[:, 2] = np.minimum(A.shoulder(ka)[:, 2] - 0.42 * A.body.arm, B.shoulder(kb)[:, 2] - 0.42 * B.body.arm)
    w_a, w_b = w_hold, w_hold.copy()
    if turn:
        raise_w = np.minimum(ramp(t, t_turn - 0.45, 0.45), 1 - ramp(t, t_turn + dur_turn, 0.45))
        up_pt = 0.62 * A.shoulder(ka) + 0.38 * B.shoulder(kb)  # nearer the lead: clear of the spinning head
        up_pt[:, 2] = np.minimum(A.shoulder(ka)[:, 2], B.shoulder(kb)[:, 2]) + 0.22
        M = (1 - raise_w[:, None]) * M + raise_w[:, None] * up_pt
        w_b = np.minimum(w_b, 1 - np.minimum(ramp(t, t_turn - 0.05, 0.2), 1 - ramp(t, t_turn + dur_turn - 0.3, 0.3)))
    u = np.zeros((ctx.n_frames, 3))
    u[:, :2] = B.root_xy - A.root_xy
    hand_on_hand(M, u, A, ka, B, kb, w_a, w_b, apart=0.1 * (1 - w_b))
    for p, k, w in ((A, ka, w_a), (B, kb, w_b)):
        p.curl[:, k] = (1 - w[:, None]) * p.curl[:, k] + w[:, None] * 0.05
    if turn:
        A.aim_hand(ka, np.broadcast_to([0.0, 0.0, 1.0], u.shape), raise_w * (1 - w_b))  # fingers up, let go
    A.build_arms()
    B.build_arms()
    contacts = []
    both = np.minimum(w_a, w_b)
    for start, end in hold_intervals(both):
        contacts += [
            Contact(who="actor", hand="left_hand", part="right_hand", start=start, end=end, kind="grasp", curl=0.8),
            Contact(who="reactor", hand="right_hand", part="left_hand", start=start, end=end, kind="grasp", curl=0.7),
        ]
    close = {("actor", ka): np.minimum(w_a, w_b), ("reactor", kb): np.minimum(w_a, w_b)}
    return Scene(
        actor=A,
        reactor=B,
        contacts=contacts,
        close=close,
        params={
            "beat_s": round(float(beat), 4),
            "moves": len(moves),
            "underarm_turn": bool(turn),
            "turn_s": round(float(t_turn), 3) if turn else None,
        },
    )
