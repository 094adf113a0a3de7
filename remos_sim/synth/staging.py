"""Real-capture staging of an interaction: how the two persons come together and part.

A family plans its interaction (the "core") as if both stood at their meeting places from the
start. With the ``real`` setup (:data:`SETUPS`) the core runs on a clock shifted to start at
``t0`` [s] of the clip and lasting ``core_seconds``; :func:`stage` then reshapes both persons' pelvis
paths and headings outside it: before, each person stands somewhere 1-4 m apart (in all, the start
gap) facing anywhere, idles, and walks a curved path at its own speed (with an optional slow-down)
to its meeting place, turning as it walks (a person who does not walk turns on the spot); either may
arrive first, and the core may begin a little before the later one has stopped. After the core each
person stays, steps back, turns away and walks off, or walks on past the partner. Idle weight shifts,
trunk sway and head turns fill the standing time. Everything is added onto the family's plan
(displacements and heading offsets that are zero during the core), so the core's contacts are unchanged.

The staging draws from its own random stream, so a ``real`` clip's bodies, styles and core parameters
are those the ``v4`` setup draws for the same seed (but for what the core draws in the real setup only:
the handshake's stance).
"""

from __future__ import annotations

import dataclasses

import numpy as np

from remos_sim.synth.geometry import smoothstep, wrap_angle
from remos_sim.synth.person import Person

SETUPS = ("real", "v4")  # v4: the generator of data/synth_v4 (no staging), bit for bit
START_GAP = (1.0, 4.0)  # [m] pelvis to pelvis at the first frame
MAX_WALK = 2.5  # [m] the farthest one person walks to the meeting
WALK_SPEED = (0.8, 1.35)  # [m/s] peak walking speed
LEAVES = ("stay", "step_back", "turn_away", "walk_past")
LEAVE_P = (0.2, 0.2, 0.3, 0.3)  # how often each leave is drawn (a walk past is redrawn most: it walks fastest)
_MAX_VEER = 1.2  # [rad] the sharpest veer of a walk past the partner
_D_MEET = 0.45  # [m] the closest meeting distance: the walks, timed before the core is known, only shrink


@dataclasses.dataclass(frozen=True, kw_only=True)
class Approach:
    """One person's way in. `walk_m` 0: it waits and turns on the spot at `start_s` [s].

    Attributes:
      walk_m: planned walking distance [m] (scaled at staging to the real meeting distance);
      side_rad: direction it comes from, off the line between them [rad];
      heading_rad: start heading off facing its partner (off its walking direction for a walker) [rad];
      start_s, arrive_s: when it starts walking and stops [s]; speed: peak speed [m/s];
      ramp_up_s, ramp_down_s: speeding up and slowing down [s]; pause: depth of a slow-down
      mid-walk in [0, 0.8] (0 none).
    """

    walk_m: float
    side_rad: float
    heading_rad: float
    start_s: float
    arrive_s: float
    speed: float
    ramp_up_s: float
    ramp_down_s: float
    pause: float


@dataclasses.dataclass(frozen=True, kw_only=True)
class Leave:
    """How one person parts: `mode` in :data:`LEAVES`, from `start_s` [s]; `turn_rad` the turn away,
    `turn_s` its duration; `distance_m` how far it steps back; `speed` its walking speed [m/s];
    `veer_rad` (walk past) the least it first turns off its facing to pass the partner."""

    mode: str
    start_s: float
    turn_rad: float
    turn_s: float
    distance_m: float
    speed: float
    veer_rad: float = 0.0


@dataclasses.dataclass(frozen=True, kw_only=True)
class Staging:
    """The drawn staging of a clip: the core's clock and each person's approach and leave."""

    start_gap_m: float
    walkers: str  # "both", "actor", "reactor"
    t0: float
    core_seconds: float
    approach: tuple[Approach, Approach]
    leave: tuple[Leave, Leave]
    idle_phase: tuple[float, float]

    def params(self) -> dict:
        """JSON-safe record for ``meta_json["params"]["setup"]`` (filled by :func:`stage`)."""
        r = lambda v: round(float(v), 4)  # noqa: E731
        out = {"setup": "real", "walkers": self.walkers, "core_start_s": r(self.t0),
               "core_seconds": r(self.core_seconds)}
        for who, a, lv in zip(("actor", "reactor"), self.approach, self.leave, strict=True):
            out[who] = {"walk_m": r(a.walk_m), "start_heading_rad": r(a.heading_rad), "start_s": r(a.start_s),
                        "arrive_s": r(a.arrive_s), "speed_mps": r(a.speed), "pause": r(a.pause),
                        "come_from_rad": r(a.side_rad),
                        "leave": lv.mode, "leave_s": r(lv.start_s)}
        return out


def draw_staging(rng: np.random.Generator, seconds: float, core_min: float, lead: float = 0.5) -> Staging:
    """A staging for a clip of `seconds` [s] whose core needs at least `core_min` [s] and may start up
    to `lead` [s] before the later person arrives.

    The approach is shortened (the start gap with it) where the clip leaves it too little time.
    """
    gap = float(rng.uniform(*START_GAP))
    walkers = str(rng.choice(["both", "actor", "reactor"], p=[0.55, 0.3, 0.15]))
    share = {"both": float(rng.uniform(0.3, 0.7)), "actor": 1.0, "reactor": 0.0}[walkers]
    total = max(gap - _D_MEET, 0.0)
    walks = [min(share * total, MAX_WALK), min((1 - share) * total, MAX_WALK)]
    budget = max(seconds - core_min - 0.3, 0.0)  # the latest the core may begin [s]
    approaches = []
    for w in walks:
        speed = float(rng.uniform(*WALK_SPEED))
        up, down = float(rng.uniform(0.35, 0.7)), float(rng.uniform(0.45, 0.9))
        pause = float(rng.uniform(0.3, 0.8)) if rng.uniform() < 0.2 and w > 1.0 else 0.0
        start = float(rng.uniform(0.0, 0.8))
        side = float(rng.uniform(-0.6, 0.6))
        heading = float(rng.uniform(-1.75, 1.75) if w > 0 else rng.uniform(-np.pi, np.pi))
        approaches.append(dict(walk_m=w, side_rad=side, heading_rad=heading, start_s=start, speed=speed,
                               ramp_up_s=up, ramp_down_s=down, pause=pause))
    for a in approaches:
        a["arrive_s"] = a["start_s"] + _walk_seconds(a)
    latest = max(a["arrive_s"] for a in approaches)
    t0 = latest + float(rng.uniform(-lead, 0.3))
    if t0 > budget:
        # Too little time: start sooner, walk less far in the time there is (never faster).
        k = budget / max(t0, 1e-6)
        for a in approaches:
            a["start_s"] *= k
            avail = max((a["arrive_s"] - a["start_s"]) * k - 0.5 * (a["ramp_up_s"] + a["ramp_down_s"]), 0.0)
            a["walk_m"] = min(a["walk_m"], a["speed"] * avail)
            a["pause"] = 0.0
            a["arrive_s"] = a["start_s"] + _walk_seconds(a)
        # Still at least the least start gap: walk faster (never past the fastest walk) where needed.
        short = (START_GAP[0] - _D_MEET) / max(sum(a["walk_m"] for a in approaches), 1e-6)
        if short > 1.0:
            for a in approaches:
                if a["walk_m"] > 0:
                    a["speed"] = min(a["speed"] * short, WALK_SPEED[1])
                    a["walk_m"] *= short
                    a["arrive_s"] = a["start_s"] + _walk_seconds(a)
        t0 = min(budget, max(a["arrive_s"] for a in approaches) - 0.2)
    t0 = max(t0, 0.0)
    gap = _D_MEET + sum(a["walk_m"] for a in approaches)  # what the time allows
    for a in approaches:
        if a["walk_m"] < 0.05:  # no walk: the turn on the spot ends by the core
            a["walk_m"] = 0.0
            a["start_s"] = float(max(0.0, t0 - rng.uniform(0.8, 1.4)))
            a["arrive_s"] = min(a["start_s"] + float(rng.uniform(0.7, 1.1)), t0 + 0.3)
    core = float(np.clip(seconds - t0 - rng.uniform(0.8, 2.2), core_min, 4.5))
    core = min(core, max(seconds - t0, core_min))
    leaves = _draw_leaves(rng, t0 + core)
    return Staging(start_gap_m=gap, walkers=walkers, t0=t0, core_seconds=core,
                   approach=(Approach(**approaches[0]), Approach(**approaches[1])),
                   leave=leaves, idle_phase=(float(rng.uniform(0, 6.3)), float(rng.uniform(0, 6.3))))


def _draw_leaves(rng: np.random.Generator, end_s: float) -> tuple[Leave, Leave]:
    """Both persons' leaves after a core that ends at `end_s` [s] (each within 0.3 s of it)."""
    leaves = []
    for _ in range(2):
        mode = str(rng.choice(LEAVES, p=LEAVE_P))
        leaves.append(Leave(mode=mode, start_s=end_s + float(rng.uniform(-0.3, 0.3)),
                            turn_rad=float(rng.choice([-1.0, 1.0]) * rng.uniform(1.9, np.pi)),
                            turn_s=float(rng.uniform(0.7, 1.1)), distance_m=float(rng.uniform(0.2, 0.5)),
                            speed=float(rng.uniform(*WALK_SPEED)), veer_rad=float(rng.uniform(0.15, 0.5))))
    return leaves[0], leaves[1]


_STILL = Approach(walk_m=0.0, side_rad=0.0, heading_rad=0.0, start_s=0.0, arrive_s=0.0, speed=WALK_SPEED[0],
                  ramp_up_s=0.5, ramp_down_s=0.5, pause=0.0)


def draw_follow_on(rng: np.random.Generator, t0: float, core_seconds: float) -> Staging:
    """The staging of a chained scene's second interaction (:mod:`remos_sim.synth.chain`): its core
    runs from `t0` for `core_seconds` [s]; nobody walks in (the persons are already together, the
    chain's transition brings them to their places) and afterwards each stays, steps back or walks off."""
    leaves = _draw_leaves(rng, t0 + core_seconds)
    return Staging(start_gap_m=0.0, walkers="none", t0=t0, core_seconds=core_seconds, approach=(_STILL, _STILL),
                   leave=leaves, idle_phase=(float(rng.uniform(0, 6.3)), float(rng.uniform(0, 6.3))))


def stay(st: Staging) -> Staging:
    """`st` with both persons staying after the core (a chained scene's first interaction)."""
    return dataclasses.replace(st, leave=tuple(dataclasses.replace(lv, mode="stay") for lv in st.leave))


def _walk_seconds(a: dict) -> float:
    """How long a walk of `a["walk_m"]` takes [s] at its peak speed, ramps and slow-down."""
    if a["walk_m"] <= 0:
        return 0.0
    return a["walk_m"] * (1.0 + a["pause"]) / a["speed"] + 0.5 * (a["ramp_up_s"] + a["ramp_down_s"])


def _speed_profile(t: np.ndarray, a: Approach, distance: float) -> np.ndarray:
    """(M,) distance walked [m] at times `t` (a fine grid): smooth speed-up, cruise, slow-down, and
    an optional slow-down mid-walk; scaled to end exactly at `distance` at ``a.arrive_s``."""
    t1 = a.arrive_s
    v = smoothstep((t - a.start_s) / a.ramp_up_s) * (1 - smoothstep((t - (t1 - a.ramp_down_s)) / a.ramp_down_s))
    if a.pause > 0:
        mid = 0.5 * (a.start_s + t1)
        v = v * (1 - a.pause * np.exp(-(((t - mid) / 0.35) ** 2)))
    s = np.concatenate([[0.0], np.cumsum(0.5 * (v[1:] + v[:-1]) * np.diff(t))])
    return distance * s / max(s[-1], 1e-9)


def _hermite(p0, m0, p1, m1, s):
    s = s[:, None]
    h00, h10, h01, h11 = 2 * s**3 - 3 * s**2 + 1, s**3 - 2 * s**2 + s, -2 * s**3 + 3 * s**2, s**3 - s**2
    d00, d10, d01, d11 = 6 * s**2 - 6 * s, 3 * s**2 - 4 * s + 1, -6 * s**2 + 6 * s, 3 * s**2 - 2 * s
    return h00 * p0 + h10 * m0 + h01 * p1 + h11 * m1, d00 * p0 + d10 * m0 + d01 * p1 + d11 * m1


def _dir(a: np.ndarray | float) -> np.ndarray:
    return np.stack([np.cos(a), np.sin(a)], -1)


def _approach(p: Person, a: Approach, face: float, away: np.ndarray, i0: int, t: np.ndarray):
    """(N, 2) displacement and (N,) heading offset of person `p` for its approach."""
    N = len(t)
    disp, dh = np.zeros((N, 2)), np.zeros(N)
    if a.walk_m <= 0:  # turns on the spot to face its partner
        dh[:] = a.heading_rad * (1 - smoothstep((t - a.start_s) / max(a.arrive_s - a.start_s, 0.3)))
        return disp, dh
    end = p.root_xy[i0]
    c, s = np.cos(a.side_rad), np.sin(a.side_rad)
    back = np.array([c * away[0] - s * away[1], s * away[0] + c * away[1]])
    start = end + a.walk_m * back
    walk_dir = float(np.arctan2(-back[1], -back[0]))
    h0 = walk_dir + a.heading_rad
    L = a.walk_m
    u = np.linspace(0.0, 1.0, 257)
    pts, der = _hermite(start, L * _dir(h0), end, L * _dir(face), u)
    arc = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(pts, axis=0), axis=-1))])
    fine = np.arange(0.0, t[-1] + 0.01, 0.005)
    walked = np.interp(t, fine, _speed_profile(fine, a, arc[-1]))
    uu = np.interp(walked, arc, u)
    pos = np.stack([np.interp(uu, u, pts[:, 0]), np.interp(uu, u, pts[:, 1])], -1)
    tan = np.unwrap(np.arctan2(der[:, 1], der[:, 0]))
    tan = tan - tan[-1] + face  # the walk ends facing the partner
    disp[:] = pos - end
    dh[:] = np.interp(uu, u, tan) - face
    return disp, dh


def _leave(p: Person, q: Person, lv: Leave, t: np.ndarray, fps: float):
    """(N, 2) displacement and (N,) heading offset of person `p` for its leave (`q`: the partner)."""
    N = len(t)
    disp, dh = np.zeros((N, 2)), np.zeros(N)
    i = min(int(np.ceil(lv.start_s * fps)), N - 1)
    face = float(p.heading[i])
    if lv.mode == "step_back":
        dur = max(0.8, 1.6 * lv.distance_m)
        disp[:] = -lv.distance_m * _dir(face) * _ease(t, lv.start_s, dur)[:, None]
    elif lv.mode == "turn_away":
        dh[:] = lv.turn_rad * smoothstep((t - lv.start_s) / lv.turn_s)
        v = lv.speed * smoothstep((t - lv.start_s - 0.35 * lv.turn_s) / 0.7)
        vel = v[:, None] * _dir(face + dh)
        disp[1:] = np.cumsum(0.5 * (vel[1:] + vel[:-1]), 0) / fps
    elif lv.mode == "walk_past":
        # Walks on past the partner (as real walkers part after a passing handshake): veers off its facing
        # to the side away from the partner, at least to 90 degrees off the partner's bearing (so that the
        # two do not come closer than at the meeting; at most `_MAX_VEER`), walks by, then straightens out.
        d = q.root_xy[i] - p.root_xy[i]
        c, s = np.cos(face), np.sin(face)
        ahead, aside = float(c * d[0] + s * d[1]), float(-s * d[0] + c * d[1])  # partner in p's frame
        sign = -np.sign(aside) if abs(aside) > 0.02 else 1.0
        need = np.pi / 2 - abs(float(np.arctan2(aside, ahead)))
        veer = sign * float(np.clip(need, lv.veer_rad, _MAX_VEER))
        back_s = lv.start_s + 0.5 * lv.turn_s + (max(ahead, 0.0) + 0.4) / lv.speed
        dh[:] = veer * (smoothstep((t - lv.start_s) / (0.5 * lv.turn_s)) - smoothstep((t - back_s) / lv.turn_s))
        v = lv.speed * smoothstep((t - lv.start_s) / 1.0)
        vel = v[:, None] * _dir(face + dh)
        disp[1:] = np.cumsum(0.5 * (vel[1:] + vel[:-1]), 0) / fps
    return disp, dh


def _ease(t: np.ndarray, t0: float, d: float) -> np.ndarray:
    x = np.clip((t - t0) / d, 0.0, 1.0)
    return x**3 * (10 - 15 * x + 6 * x * x)


def stage(st: Staging, actor: Person, reactor: Person, fps: float) -> dict:
    """Adds the approach, the leave and idle motion to both persons' plans (before their trunks are
    built; the family has set the core's paths and headings). Returns the setup's meta record."""
    N = actor.N
    t = np.arange(N) / fps
    i0 = min(int(np.ceil(st.t0 * fps)), N - 1)
    rec = st.params()
    persons = (actor, reactor)
    plans = []
    # The walks, drawn for the closest meeting distance, fitted to this one's (shortened, or where
    # the clip was too short for the gap, speeded up by at most a fifth, never past the fastest walk).
    d_core = float(np.linalg.norm(actor.root_xy[i0] - reactor.root_xy[i0]))
    walked = sum(a.walk_m for a in st.approach)
    k_walk = 1.0
    if walked > 0:
        k_walk = float(np.clip((max(st.start_gap_m, START_GAP[0] + 0.05) - d_core) / walked, 0.2, 1.2))
        k_walk = min(k_walk, WALK_SPEED[1] / max(a.speed for a in st.approach))
    for k, (p, q) in enumerate((persons, persons[::-1])):
        # Each walks in along its heading at the core's start (toward the partner, face to face), and
        # from its own side where the two stand side by side.
        face = float(p.heading[i0])
        side = p.root_xy[i0] - q.root_xy[i0]
        away = -_dir(face) + side / max(np.linalg.norm(side), 1e-9)
        away = away / max(np.linalg.norm(away), 1e-9)
        a = st.approach[k]
        a = dataclasses.replace(a, walk_m=a.walk_m * k_walk, speed=a.speed * k_walk)
        plans.append(_approach(p, a, face, away, i0, t))
        rec[("actor", "reactor")[k]].update(walk_m=round(a.walk_m, 4), speed_mps=round(a.speed, 4))
    leaves = [_leave(p, q, lv, t, fps) for p, q, lv in zip(persons, persons[::-1], st.leave, strict=True)]
    for k, p in enumerate(persons):
        d_in, h_in = plans[k]
        lv = st.leave[k]
        d_out, h_out = leaves[k]
        # Idle: a slow weight shift side to side and head turns while standing (not walking).
        a = st.approach[k]
        standing = (1 - smoothstep((t - a.start_s + 0.3) / 0.3)) if a.walk_m > 0 else np.ones(N)
        standing = np.maximum(standing, smoothstep((t - a.arrive_s) / 0.4))
        if lv.mode in ("turn_away", "walk_past"):
            standing = np.minimum(standing, 1 - smoothstep((t - lv.start_s) / 0.3))
        # ... before and after the interaction, not during it.
        standing = standing * np.maximum(1 - smoothstep((t - st.t0 + 0.3) / 0.3),
                                         smoothstep((t - st.t0 - st.core_seconds) / 0.3))
        ph = st.idle_phase[k]
        left = _dir(p.heading + np.pi / 2)
        shift = 0.015 * np.sin(2 * np.pi * 0.3 * t + ph) * standing
        p.root_xy[:] = p.root_xy + d_in + d_out + shift[:, None] * left
        p.heading[:] = p.heading + h_in + h_out
        p.side_lean[:] = p.side_lean + 0.04 * np.sin(2 * np.pi * 0.3 * t + ph) * standing
        # The head looks toward the partner while the body still turns, and wanders a little at rest.
        look = -0.5 * np.clip(h_in, -1.2, 1.2) + 0.2 * np.sin(2 * np.pi * 0.17 * t + 2 * ph) * standing
        p.head_yaw[:] = p.head_yaw + look
    gap0 = float(np.linalg.norm(actor.root_xy[0] - reactor.root_xy[0]))
    rec["start_gap_m"] = round(gap0, 4)
    rec["start_gap_drawn_m"] = round(st.start_gap_m, 4)
    for who, p, q in zip(("actor", "reactor"), persons, persons[::-1], strict=True):
        d = q.root_xy[0] - p.root_xy[0]
        rec[who]["start_heading_off_partner_rad"] = round(float(wrap_angle(p.heading[0] - np.arctan2(d[1], d[0]))), 4)
    return rec
