"""Shadow or mirror walking (no contact): the actor walks a winding path with arm gestures and
hand opening/closing; the reactor either shadows it beside or behind (the same path, offset, a lag
later, the same arm) or mirrors it face to face (reflected across the plane between them, the
opposite arm), with its own lag, stride and swing."""

from __future__ import annotations

import numpy as np

from remos_sim.synth.families._common import Ctx, ramp, random_walk_path, relaxed, to_world
from remos_sim.synth.person import SIGN
from remos_sim.synth.scene import Scene

NAME = "shadow_walk"
MIN_SECONDS = 2.0


def build(ctx: Ctx) -> Scene:
    rng, t = ctx.rng, ctx.t
    A, B = ctx.actor, ctx.reactor
    sa, sb = ctx.actor_style, ctx.reactor_style
    mode = "mirror" if rng.uniform() < 0.4 else "shadow"
    lag = sb.lag + rng.uniform(0.1, 0.4)
    pre = int(np.ceil((lag + 0.1) * ctx.fps))
    tt = np.arange(-pre, ctx.n_frames) / ctx.fps
    yaw0 = float(rng.uniform(-np.pi, np.pi))
    origin = rng.uniform(-1.0, 1.0, 2)
    if mode == "shadow":
        xy, hd = random_walk_path(rng, tt, speed=(0.4, 0.8) * np.array(sa.tempo), turn=0.5)
    else:  # mirror: small steps toward/away and sideways, facing the partner
        xy, _ = random_walk_path(rng, tt, speed=(0.3, 0.6), turn=1.2)
        xy[:, 0] = 0.3 * np.tanh(xy[:, 0] / 0.6)  # mostly side steps; in and out by at most 0.3 m
        hd = np.zeros_like(tt)
    xy_w = to_world(origin, yaw0, xy)
    A.root_xy[:] = xy_w[pre:]
    A.heading[:] = yaw0 + hd[pre:]
    # The reactor's copy of the actor's plan, a lag later.
    src = np.clip(np.arange(ctx.n_frames) + pre - lag * ctx.fps, 0, len(tt) - 1)
    i0 = np.floor(src).astype(int)
    i1 = np.minimum(i0 + 1, len(tt) - 1)
    f = (src - i0)[:, None]
    lag_xy = (1 - f) * xy[i0] + f * xy[i1]
    lag_hd = (1 - f[:, 0]) * hd[i0] + f[:, 0] * hd[i1]
    if mode == "shadow":
        side = float(rng.choice([-1.0, 1.0]))
        off = np.array([rng.uniform(-0.6, 0.2), side * rng.uniform(0.85, 1.2)])
        c, s = np.cos(lag_hd), np.sin(lag_hd)
        rel = np.stack([c * off[0] - s * off[1], s * off[0] + c * off[1]], -1)
        B.root_xy[:] = to_world(origin, yaw0, lag_xy + rel)
        B.heading[:] = yaw0 + lag_hd
    else:
        gap = rng.uniform(1.5, 1.9)
        mirrored = np.stack([gap - lag_xy[:, 0], lag_xy[:, 1]], -1)  # reflect across x = gap / 2
        B.root_xy[:] = to_world(origin, yaw0, mirrored)
        B.heading[:] = yaw0 + np.pi
        A.root_xy[:] = to_world(origin, yaw0, xy[pre:])
    A.build_trunk()
    B.build_trunk()
    relaxed(ctx)
    # Gestures: the actor raises a hand now and then and opens or closes it; the reactor answers.
    gestures = []
    tg = rng.uniform(0.3, 0.8)
    while tg < ctx.seconds - 0.8:
        k = int(rng.integers(0, 2))
        dur = rng.uniform(0.6, 1.2) / sa.tempo
        height = rng.uniform(-0.3, 0.25)
        fist = float(rng.uniform() < 0.5)
        gestures.append((tg, k, dur, height, fist))
        tg += dur + rng.uniform(0.4, 1.2)
    for tg, k, dur, height, fist in gestures:
        kb = k if mode == "shadow" else 1 - k
        for p, kk, t0, tempo in ((A, k, tg, sa.tempo), (B, kb, tg + lag, sb.tempo)):
            w = np.minimum(ramp(t, t0, 0.3 / tempo), 1 - ramp(t, t0 + dur, 0.3 / tempo))
            tgt = p.shoulder(kk) + p.local([0.35, SIGN[kk] * 0.25, height]) * (p.body.arm / 0.52)
            p.reach(kk, tgt, w, palm_w=p.local([0.6, -SIGN[kk] * 0.5, 0.0]), pole_w=p.local([-0.2, SIGN[kk], -0.6]))
            p.curl[:, kk] = (1 - w[:, None]) * p.curl[:, kk] + w[:, None] * (0.9 * fist)
            p.spread[:, kk] = 0.15 + 0.7 * (1 - fist) * w
    A.build_arms()
    B.build_arms()
    return Scene(
        actor=A,
        reactor=B,
        contacts=[],
        close={},
        params={"mode": mode, "lag_s": round(float(lag), 4), "gestures": len(gestures)},
    )
