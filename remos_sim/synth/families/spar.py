"""Sparring, strike and block or dodge: both stand guard; the actor throws punches (jab or cross,
at the head or the body). The reactor, a short lag after each punch starts, either raises the
forearm on the punch's side so the fist lands on it (a block), or slips away from the punching
hand and the fist stops in the air where the target was (a dodge)."""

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
    touch_offset,
)
from remos_sim.synth.geometry import normalize
from remos_sim.synth.person import SIGN
from remos_sim.synth.scene import Contact, Scene

NAME = "spar"
MIN_SECONDS = 2.0
STAGED = True  # the real setup walks both persons in and out (staging.py)
CORE_SECONDS = 2.2  # the least time [s] the staged interaction takes
HAND_CLEARANCE = 0.0  # [m] outside contacts a fist may graze the guard it lands beside
FIST_R = 0.045  # a fist as a sphere round the knuckles [m]


def _guard(p, k: int, w: np.ndarray) -> None:
    tgt = p.shoulder(k) + p.local([0.22, -SIGN[k] * 0.06, 0.05]) * (p.body.arm / 0.52)
    p.reach(
        k,
        tgt,
        w,
        palm_w=p.local([0.0, -SIGN[k], 0.0]),
        hand_dir_w=p.local([0.3, 0.0, 1.0]),
        pole_w=p.local([-0.2, SIGN[k] * 0.5, -1.0]),
    )


def build(ctx: Ctx) -> Scene:
    rng, t, T = ctx.rng, ctx.t, ctx.seconds
    A, B = ctx.actor, ctx.reactor
    sa, sb = ctx.actor_style, ctx.reactor_style
    origin, _, yaw = frame_axes(rng)
    gap = float(rng.uniform(0.78, 0.9)) * (A.body.arm + 0.2)
    # Punches: time, hand, target (head or body), and the reactor's answer.
    punches = []
    tp = float(rng.uniform(0.4, 0.8))
    while tp < T - 0.9:
        dur = float(rng.uniform(0.22, 0.32) / sa.tempo)
        punches.append(
            {
                "t": tp,
                "dur": dur,
                "hand": int(rng.integers(0, 2)),
                "head": bool(rng.uniform() < 0.6),
                "answer": "block" if rng.uniform() < 0.6 else "dodge",
            }
        )
        tp += dur + float(rng.uniform(0.45, 0.9))
    lag = 0.06 + 0.25 * sb.lag  # a trained fighter answers fast
    # The actor steps in a little on each punch; the reactor keeps its distance a lag later.
    xa = np.full_like(t, -0.5 * gap)
    xb = np.full_like(t, 0.5 * gap)
    yb = np.zeros_like(t)
    free_at = 0.0  # when the reactor's last move ends [s]
    # Pelvis moves are minimum-jerk and last long enough for friction to allow them (move_duration);
    # a quick slip of the head comes from the trunk's lean over the pelvis, not from the pelvis.
    for p in punches:
        step = 0.08 * ease(t, p["t"], move_duration(0.08, p["dur"]))
        step *= 1 - ease(t, p["t"] + p["dur"] + 0.1, move_duration(0.08, 0.4))
        xa += step
        # The reactor gives ground a lag later (and, dodging, slips away from the punching hand: the
        # actor's right fist passes the reactor's left side) in one move, and comes back once the fist
        # is gone. Moves never overlap, so their accelerations never add.
        away = SIGN[p["hand"]] * 0.1 if p["answer"] == "dodge" else 0.0
        back = 0.12 if p["answer"] == "dodge" and not p["head"] else 0.0
        dist = float(np.hypot(0.07 + back, away))
        t_out = max(p["t"] + lag, free_at)
        d_out = move_duration(dist, p["dur"])
        t_back = max(p["t"] + p["dur"] + (0.15 if p["answer"] == "dodge" else 0.6), t_out + d_out)
        d_back = move_duration(dist, 0.4)
        free_at = t_back + d_back
        w = ease(t, t_out, d_out) * (1 - ease(t, t_back, d_back))
        xb += (0.07 + back) * w
        yb += away * w
        if p["answer"] == "dodge":
            # The trunk leans away fast: it turns over the pelvis, the feet need not push for it.
            p["w_dodge"] = ramp(t, p["t"] + lag, 0.18) * (1 - ramp(t, p["t"] + p["dur"] + 0.15, 0.35))
    bob = 0.015 * np.sin(2 * np.pi * 1.6 * sa.tempo * t)
    A.root_xy[:] = to_world(origin, yaw, np.stack([xa, np.zeros_like(t)], -1))
    B.root_xy[:] = to_world(origin, yaw, np.stack([xb, yb], -1))
    face_each_other(A, B)
    A.crouch[:] = 0.06 + bob
    B.crouch[:] = 0.06 + 0.015 * np.sin(2 * np.pi * 1.5 * sb.tempo * t + 1.0)
    for p in punches:
        if p["answer"] == "dodge":
            B.side_lean[:] += -SIGN[p["hand"]] * 0.4 * p["w_dodge"] * (1.0 if p["head"] else 0.3)
            B.lean[:] += (0.15 if p["head"] else -0.1) * p["w_dodge"]
    # Where each punch aims: the reactor's head or chest as it stood before it moved.
    ctx.stage()
    B.build_trunk()
    aim = {"head": B.joints[:, 15].copy(), "body": B.chest(0.3).copy()}
    A.build_trunk()
    B.build_trunk()
    relaxed(ctx)
    for p in (A, B):
        p.curl[:] = np.maximum(p.curl, 0.75)  # fists in guard
        for k in range(2):
            _guard(p, k, np.ones(ctx.n_frames))
    contacts, close = [], {}
    sides = ("left", "right")
    for p in punches:
        k = p["hand"]
        kb = 1 - k  # the reactor's forearm on the punch's side
        tgt0 = aim["head" if p["head"] else "body"]
        hold = 0.15 if p["answer"] == "block" else 0.06  # the fist rests on the block a moment
        w = np.minimum(ramp(t, p["t"], p["dur"]), 1 - ramp(t, p["t"] + p["dur"] + hold + 0.1, 0.25 / sa.tempo))
        p["retreat"] = 0.22 * ramp(t, p["t"] + p["dur"] + hold, 0.12)  # straight back off the block first
        line = normalize(tgt0 - A.shoulder(k))
        if p["answer"] == "block":
            # The reactor's forearm across the punch line, in front of the target.
            # The block is in place just before the fist arrives.
            wb = np.minimum(
                ramp(t, p["t"] + lag, max(0.08, p["dur"] - lag - 0.06)), 1 - ramp(t, p["t"] + p["dur"] + 0.3, 0.3)
            )
            block = tgt0 - line * rng.uniform(0.2, 0.26)
            # Wrist just above the punch line, forearm down from it: the line crosses the forearm.
            B.reach(
                kb,
                block + np.array([0.0, 0.0, 0.07]),
                wb,
                palm_w=-line,
                hand_dir_w=np.array([0.0, 0.0, 1.0]),
                pole_w=B.local([0.0, SIGN[kb] * 0.8, -1.0]),
            )
            p["w_block"] = wb
        p["w"], p["line"], p["tgt0"] = w, line, tgt0
    B.build_arms()
    for p in punches:
        k, w, line = p["hand"], p["w"], p["line"]
        if p["answer"] == "block":
            fist = touch_offset(
                p["tgt0"] - 0.15 * line, -line, B, ("left_forearm", "right_forearm")[1 - k], radius=FIST_R, gap=-0.003
            )
            # A forearm off the line would not stop the fist: never closer than 0.2 m to the target.
            along = np.sum((fist - p["tgt0"]) * line, -1, keepdims=True)
            fist = fist - np.maximum(along + 0.2, 0.0) * line
        else:
            fist = p["tgt0"] - line * 0.33  # stops short of where the target was
        fist = fist - p["retreat"][:, None] * line
        la = np.linalg.norm(A.body.finger_base[1])
        # The fist turns along the line before it flies and stays turned until it is back.
        w_dir = np.minimum(ramp(t, p["t"] - 0.12, 0.12), 1 - ramp(t, p["t"] + p["dur"] + 0.4, 0.2))
        A.aim_hand(k, np.broadcast_to(line, w_dir.shape + (3,)) if line.ndim == 1 else line, w_dir)
        A.reach(k, fist - la * line, w, palm_w=np.array([0.0, 0.0, -1.0]), pole_w=A.local([-0.3, SIGN[k] * 1.0, -0.3]))
        A.curl[:, k] = np.maximum(A.curl[:, k], 0.9 * w[:, None])
        if p["answer"] == "block":
            start, end = hold_interval(np.minimum(w, p["w_block"]) * (p["retreat"] < 0.003))
            if end > start:
                contacts.append(
                    Contact(
                        who="actor",
                        hand=f"{sides[k]}_hand",
                        part=f"{sides[1 - k]}_hand",
                        start=start,
                        end=end,
                        kind="block",
                        curl=0.9,
                    )
                )
                close[("actor", k)] = np.maximum(close.get(("actor", k), 0 * w), w)
    A.build_arms()
    return Scene(
        actor=A,
        reactor=B,
        contacts=contacts,
        close=close,
        params={
            "punches": [
                {
                    "t_s": round(p["t"], 3),
                    "hand": sides[p["hand"]],
                    "target": "head" if p["head"] else "body",
                    "answer": p["answer"],
                }
                for p in punches
            ]
        },
    )
