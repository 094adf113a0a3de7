"""Chained scenes: two interactions in one clip (approach, interaction 1, transition, interaction 2, leave).

A chain ``first+second`` (:data:`CHAINS`) is built from two staged scenes of the same two persons
on the same clip clock, each planned by its family as usual:

- the first (``first``): the real setup's approach (:func:`~remos_sim.synth.staging.draw_staging`
  over the clip's first part) and its core; both persons then stay;
- the second (``second``): its core from the transition's end, nobody walking in
  (:func:`~remos_sim.synth.staging.draw_follow_on`), then each stays, steps back or walks off.

The second scene is turned about Z and moved (rigidly, no mirror) so that its persons' midpoint and
the line from actor to reactor at its core's start are those of the first scene at its core's end.
In the transition (0.9-1.5 s, between the two cores) each person's pelvis path, heading, lean and
head blend from the first plan to the second (minimum-jerk): the persons step and turn from their
first places to their second ones (face to face to side by side for a walk hand in hand). The
trunks are then built once from the blended plan, so bones, planted feet and the pelvis limits
hold as in any clip. The arms follow the first plan until the transition begins, hang (the
combined walk's own arm swing) through it, and follow the second plan from 0.3 s before its
core, so both scenes' planned contacts and finger closing are kept as each family planned them.

Which families chain (:data:`CHAINS`): pairs whose second interaction a person plausibly moves on
to from the first's end without letting go of anything: greeting then walking off together, a high
five then a pull, a greeting then a comforting hand, an object handed over then a handshake.
"""

from __future__ import annotations

import dataclasses

import numpy as np

from remos_sim.synth.families import family_module
from remos_sim.synth.families._common import Ctx, ease, new_ctx, same_persons, to_world
from remos_sim.synth.geometry import normalize, smoothstep
from remos_sim.synth.person import Person
from remos_sim.synth.scene import Scene
from remos_sim.synth.staging import draw_follow_on, stay

# Registry order is part of the seed derivation of a chain's clips (CHAIN_INDEX_BASE + index): append only.
CHAINS: tuple[str, ...] = (
    "handshake+hold_hands_walk",
    "high_five+pull",
    "handshake+shoulder_touch",
    "handover+handshake",
)
CHAIN_INDEX_BASE = 100  # a chain's index in the seed stream [seed, 100 + i, attempt] (families use 0-99)
TRANSITION_S = (0.9, 1.5)  # [s] from the first core's end to the second's start
TAIL_S = (0.6, 1.4)  # [s] the second core leaves at least this long for the leave
_APPROACH_S = 1.0  # [s] the least time the first part leaves for walking in
_ARMS_IN_S = 0.3  # [s] the arms blend back to the second plan over this long before its core


def split(chain: str) -> tuple[str, str]:
    """(first, second) family of `chain` ("a+b")."""
    first, second = chain.split("+")
    return first, second


def min_seconds(chain: str) -> float:
    """The shortest clip [s] `chain` can be generated for: a short approach, both cores, the shortest
    transition and leave, rounded up to half a second."""
    return float(np.ceil(2 * _least_seconds(*split(chain))) / 2)


def _least_seconds(first: str, second: str) -> float:
    return _APPROACH_S + family_module(first).CORE_SECONDS + TRANSITION_S[0] + family_module(second).CORE_SECONDS \
        + TAIL_S[0]


@dataclasses.dataclass(frozen=True, kw_only=True)
class Built:
    """A chain's build: the first scene's context (bodies, styles, its staging), the combined
    scene, and the staging's meta record (``meta_json["params"]["setup"]``)."""

    ctx: Ctx
    scene: Scene
    setup: dict


def build_chain(chain: str, *, rngs: tuple[np.random.Generator, ...], fps: float, n_frames: int) -> Built:
    """The chained scene `chain` of `n_frames` at `fps` from four random streams: the first family's,
    its staging's, the second family's and its staging's."""
    rng1, st_rng1, rng2, st_rng2 = rngs
    first, second = split(chain)
    m1, m2 = family_module(first), family_module(second)
    T = n_frames / fps
    # The clip's time: the second core and its leave are drawn first; the first part fills the rest.
    # What the clip has beyond the least (min_seconds) goes first to a longer transition, leave and
    # second core (as drawn, scaled down to fit), then to the first part.
    extra = np.array([st_rng2.uniform(0, TRANSITION_S[1] - TRANSITION_S[0]), st_rng2.uniform(0, TAIL_S[1] - TAIL_S[0]),
                      st_rng2.uniform(0.0, 1.0)])
    extra *= min(1.0, 0.5 * max(T - _least_seconds(first, second), 0.0) / max(extra.sum(), 1e-9))
    tr, tail, core2 = TRANSITION_S[0] + extra[0], TAIL_S[0] + extra[1], m2.CORE_SECONDS + extra[2]
    part1 = T - core2 - tail - tr
    ctx1 = new_ctx(rng1, fps, n_frames, staging_rng=st_rng1, body_rng=st_rng1, core_min=m1.CORE_SECONDS,
                   core_lead=getattr(m1, "CORE_LEAD", 0.5), staging_seconds=part1)
    ctx1.staging = stay(ctx1.staging)
    ta = ctx1.staging.t0 + ctx1.staging.core_seconds  # the transition begins as the first core ends
    t0_2 = ta + tr
    core2 = float(np.clip(T - t0_2 - tail, m2.CORE_SECONDS, core2))
    ctx2 = same_persons(ctx1, rng2, draw_follow_on(st_rng2, t0_2, core2))
    s1, s2 = m1.build(ctx1), m2.build(ctx2)
    ia, ib = min(ctx1.frame(ctx1.staging.core_seconds), n_frames - 1), min(ctx2.frame(0.0), n_frames - 1)
    yaw, shift = _fit(s1, ia, s2, ib)
    for p in (s2.actor, s2.reactor):
        _move(p, yaw, shift)
    t = np.arange(n_frames) / fps
    w = ease(t, ta, tr)  # (N,) 0: the first plan, 1: the second
    persons, record = [], {}
    for who, p1, p2 in (("actor", s1.actor, s2.actor), ("reactor", s1.reactor, s2.reactor)):
        p = Person(p1.body, n_frames, fps, p1.gait, arm_swing=p1.arm_swing)
        # The second plan's headings on the branch nearest the first's at the hand-over.
        p2.heading += 2 * np.pi * np.round((p1.heading[ia] - p2.heading[ib]) / (2 * np.pi))
        for name in ("root_xy", "heading", "crouch", "lean", "side_lean", "twist", "head_yaw", "head_pitch"):
            a, b = getattr(p1, name), getattr(p2, name)
            getattr(p, name)[:] = a + (w if a.ndim == 1 else w[:, None]) * (b - a)
        p.build_trunk()
        _arms(p, p1, p2, t, ta, t0_2, w)
        p.build_arms()
        persons.append(p)
        record[who] = {"moved_m": round(float(np.linalg.norm(p2.root_xy[ib] - p1.root_xy[ia])), 4),
                       "turn_rad": round(float(p2.heading[ib] - p1.heading[ia]), 4)}
    close = dict(s1.close)
    for key, v in s2.close.items():
        close[key] = np.maximum(close[key], v) if key in close else v
    scene = Scene(actor=persons[0], reactor=persons[1], contacts=[*s1.contacts, *s2.contacts], close=close,
                  params={first: s1.params, second: s2.params})
    r = lambda v: round(float(v), 4)  # noqa: E731
    setup = dict(ctx1.staged)
    for who in ("actor", "reactor"):  # the clip's leave is the second interaction's
        setup[who] = {**setup[who], "leave": ctx2.staged[who]["leave"], "leave_s": ctx2.staged[who]["leave_s"]}
    setup["chain"] = {
        "families": [first, second],
        "first_core_start_s": r(ctx1.staging.t0), "first_core_seconds": r(ctx1.staging.core_seconds),
        "transition_start_s": r(ta), "transition_s": r(tr),
        "second_core_start_s": r(t0_2), "second_core_seconds": r(core2),
        "second_turned_rad": r(yaw), **record,
    }
    return Built(ctx=ctx1, scene=scene, setup=setup)


def _fit(s1: Scene, ia: int, s2: Scene, ib: int) -> tuple[float, np.ndarray]:
    """The turn about Z [rad] and shift (2,) [m] that put the second scene's persons at frame `ib`
    where the first's stand at frame `ia`: the midpoints on each other, the actor-to-reactor lines along."""
    p = np.stack([s1.actor.root_xy[ia], s1.reactor.root_xy[ia]])
    q = np.stack([s2.actor.root_xy[ib], s2.reactor.root_xy[ib]])
    dp, dq = p[1] - p[0], q[1] - q[0]
    yaw = float(np.arctan2(dp[1], dp[0]) - np.arctan2(dq[1], dq[0]))
    return yaw, p.mean(0) - to_world(np.zeros(2), yaw, q.mean(0))


def _move(p: Person, yaw: float, shift: np.ndarray) -> None:
    """Turns person `p`'s plan (paths, headings, arm targets and directions) by `yaw` [rad] about
    the world origin and shifts it by `shift` (2,) [m]."""
    p.root_xy[:] = to_world(shift, yaw, p.root_xy)
    p.heading += yaw
    p.wrist_w[..., :2] = to_world(shift, yaw, p.wrist_w[..., :2])
    for v in (p.elbow_pole_w, p.palm_w, p.hand_dir_w):
        v[..., :2] = to_world(np.zeros(2), yaw, v[..., :2])


def _arms(p: Person, p1: Person, p2: Person, t: np.ndarray, ta: float, t0_2: float, w: np.ndarray) -> None:
    """Person `p`'s arm and finger plan (after its trunk is built: its own hanging arms): the first
    plan's until `ta`, hanging over the transition, the second's from `t0_2` [s] (0.3 s ramps); the
    fingers' curl and spread blend with the trunk's weight `w` (N,)."""
    own1 = (1 - smoothstep((t - ta) / _ARMS_IN_S))[:, None, None]
    own2 = smoothstep((t - (t0_2 - _ARMS_IN_S)) / _ARMS_IN_S)[:, None, None]
    rest = 1 - own1 - own2
    p.wrist_w[:] = own1 * p1.wrist_w + own2 * p2.wrist_w + rest * p.wrist_w
    for name in ("elbow_pole_w", "palm_w"):
        getattr(p, name)[:] = normalize(own1 * getattr(p1, name) + own2 * getattr(p2, name) + rest * getattr(p, name))
    wa, wb = p1.hand_dir_weight[..., None], p2.hand_dir_weight[..., None]
    p.hand_dir_w[:] = normalize(own1 * wa * p1.hand_dir_w + own2 * wb * p2.hand_dir_w)
    p.hand_dir_weight[:] = own1[..., 0] * p1.hand_dir_weight + own2[..., 0] * p2.hand_dir_weight
    p.curl[:] = p1.curl + w[:, None, None] * (p2.curl - p1.curl)
    p.spread[:] = p1.spread + w[:, None] * (p2.spread - p1.spread)
