"""What the interaction families share: the frame clock, styles, placement, paths and timing."""

from __future__ import annotations

import dataclasses

import numpy as np

from remos_sim.synth.body import Body, sample_body, with_upper_body_scale
from remos_sim.synth.gait import GaitStyle
from remos_sim.synth.geometry import smoothstep
from remos_sim.synth.person import Person
from remos_sim.synth.staging import Staging, draw_staging, stage

REAL_ARM_SWING = (0.10, 0.30)  # [m per 0.3 m of foot offset] the real setup's arm swing
REAL_SWING_S = (0.28, 0.36)  # [s] the real setup's swing time of one foot
REAL_UPPER_BODY = (0.55, 1.05)  # the real setup's upper-body height scale (body.with_upper_body_scale)
REAL_HEEL = 0.06  # [m] where the real setup's pivoting foot meets the floor, behind the ankle (gait.GaitStyle.heel)


@dataclasses.dataclass(frozen=True, kw_only=True)
class Style:
    """A person's manner, drawn per clip: what a model cannot read off the partner.

    Attributes:
      tempo: speed factor of the person's own movements (1 nominal; > 1 faster).
      arm_swing: forward hand swing while walking [m per 0.3 m of foot offset].
      relaxed_curl: finger curl of a hand at rest, in [0, 1].
      lag: reaction delay [s] (used by the reactor).
      gait: stepping style.
    """

    tempo: float
    arm_swing: float
    relaxed_curl: float
    lag: float
    gait: GaitStyle

    def params(self) -> dict:
        return {
            "tempo": round(self.tempo, 4),
            "arm_swing": round(self.arm_swing, 4),
            "relaxed_curl": round(self.relaxed_curl, 4),
            "lag_s": round(self.lag, 4),
            "swing_s": round(self.gait.swing_s, 4),
            "step_width_m": round(self.gait.width, 4),
        }


def sample_style(rng: np.random.Generator, body: Body) -> Style:
    tempo = float(rng.uniform(0.8, 1.25))
    k = body.leg / 0.8
    gait = GaitStyle(
        swing_s=float(rng.uniform(0.30, 0.42) / tempo**0.5),
        double_support_s=float(rng.uniform(0.05, 0.12)),
        lift=float(rng.uniform(0.05, 0.09) * k),
        width=float(rng.uniform(0.085, 0.12) * k),
        threshold=float(rng.uniform(0.05, 0.09)),
    )
    return Style(
        tempo=tempo,
        arm_swing=float(rng.uniform(0.05, 0.16)),
        relaxed_curl=float(rng.uniform(0.2, 0.45)),
        lag=float(rng.uniform(0.15, 0.45) / tempo),
        gait=gait,
    )


@dataclasses.dataclass
class Ctx:
    """One clip being built: its random stream, clock and the two persons (plans still empty)."""

    rng: np.random.Generator
    fps: float
    n_frames: int
    actor: Person
    reactor: Person
    actor_style: Style
    reactor_style: Style
    params: dict
    staging: Staging | None = None  # the real setup's approach and leave (None: the v4 setup)
    staged: dict | None = None  # the staging's meta record, once :meth:`stage` has run

    @property
    def real(self) -> bool:
        """Whether the clip is staged (persons walk in and leave) around the family's core."""
        return self.staging is not None

    @property
    def t(self) -> np.ndarray:
        """(N,) the core's clock [s]: clip time minus the core's start (the clip's time in v4)."""
        t = np.arange(self.n_frames) / self.fps
        return t if self.staging is None else t - self.staging.t0

    @property
    def seconds(self) -> float:
        """How long the core lasts [s] (the whole clip in v4)."""
        return self.n_frames / self.fps if self.staging is None else self.staging.core_seconds

    def frame(self, t: float) -> int:
        """The first frame at or after core time `t` [s], clipped to the clip."""
        t0 = 0.0 if self.staging is None else self.staging.t0
        return int(np.clip(np.ceil((t + t0) * self.fps - 1e-9), 0, self.n_frames))

    def stage(self) -> None:
        """Adds the staging's approach, leave and idle motion to both persons' plans (once; a no-op
        in v4). Families call it after setting the core's paths and headings, before the trunks."""
        if self.staging is not None and self.staged is None:
            self.staged = stage(self.staging, self.actor, self.reactor, self.fps)


def _real_style(rng: np.random.Generator, s: Style, body: Body, speed: float) -> Style:
    swing = float(rng.uniform(*REAL_SWING_S))
    period = float(np.clip(rng.uniform(0.55, 0.7) * body.leg / speed, swing + 0.05, swing + 0.3))
    gait = dataclasses.replace(s.gait, swing_s=swing, double_support_s=period - swing)
    return dataclasses.replace(s, arm_swing=float(rng.uniform(*REAL_ARM_SWING)), gait=gait)


def new_ctx(
    rng: np.random.Generator, fps: float, n_frames: int, *, staging_rng: np.random.Generator | None = None,
    body_rng: np.random.Generator | None = None,
    core_min: float = 2.2,
    core_lead: float = 0.5,
    staging_seconds: float | None = None,
) -> Ctx:
    """The clip's persons, styles and (with `staging_rng`, the real setup) its staging, drawn from it.

    The family's stream `rng` gives the same bodies and styles in either setup; the real setup then
    redraws the arm swing (real walkers swing their arms more, bench/bench_realism.py). With `body_rng`
    (the real setup's: the staging's stream where there is one, drawn after it) each upper body's height
    is scaled (``params[who]["upper_body_scale"]``).
    `staging_seconds` [s] is the time the staging may fill (default the whole clip).
    """
    bodies = [sample_body(rng) for _ in range(2)]
    styles = [sample_style(rng, b) for b in bodies]
    staging = None
    if staging_rng is not None:
        seconds = n_frames / fps if staging_seconds is None else staging_seconds
        staging = draw_staging(staging_rng, seconds, core_min, core_lead)
        # Walkers of the real setup swing their arms more and step quicker (a brisk walk's stride
        # would outgrow the leg at the v4 swing times and the pelvis would dip to reach the foot).
        # A person's step period follows its walking speed (a step of 55-70 % of the leg length).
        styles = [_real_style(staging_rng, s, b, max(a.speed, lv.speed))
                  for s, b, a, lv in zip(styles, bodies, staging.approach, staging.leave, strict=True)]
    if body_rng is not None:
        # Real captures' skeletons vary most in the upper body's height (CMU's BVH shoulders stand 0.30 m
        # over the pelvis, SMPL-H's 0.46 m): the real setup scales it, legs and arms kept.
        upper = [float(body_rng.uniform(*REAL_UPPER_BODY)) for _ in bodies]
        bodies = [with_upper_body_scale(b, f) for b, f in zip(bodies, upper, strict=True)]
        # A turning foot pivots about its heel, which stays on the floor (the humanoid's sole reaches 6 cm
        # behind the ankle, remos_sim.physics.ground.SOLE_HEEL).
        styles = [dataclasses.replace(s, gait=dataclasses.replace(s.gait, heel=REAL_HEEL)) for s in styles]
    people = [Person(b, n_frames, fps, s.gait, arm_swing=s.arm_swing) for b, s in zip(bodies, styles, strict=True)]
    params = {who: {**b.params(), **s.params()} for who, b, s in zip(("actor", "reactor"), bodies, styles, strict=True)}
    if body_rng is not None:
        for who, f in zip(("actor", "reactor"), upper, strict=True):
            params[who]["upper_body_scale"] = round(f, 4)
    return Ctx(rng, fps, n_frames, people[0], people[1], styles[0], styles[1], params, staging)


def same_persons(ctx: Ctx, rng: np.random.Generator, staging: Staging) -> Ctx:
    """A new clip context with `ctx`'s bodies and styles (fresh, empty plans), the random stream
    `rng` and `staging` (a chained scene's second interaction: :mod:`remos_sim.synth.chain`)."""
    people = [Person(p.body, ctx.n_frames, ctx.fps, s.gait, arm_swing=s.arm_swing)
              for p, s in ((ctx.actor, ctx.actor_style), (ctx.reactor, ctx.reactor_style))]
    return Ctx(rng, ctx.fps, ctx.n_frames, people[0], people[1], ctx.actor_style, ctx.reactor_style,
               ctx.params, staging)


def frame_axes(rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray, float]:
    """A random scene placement: origin (2,) [m], axis u (2,) from actor to reactor, its yaw [rad]."""
    yaw = float(rng.uniform(-np.pi, np.pi))
    origin = rng.uniform(-1.0, 1.0, size=2)
    return origin, np.array([np.cos(yaw), np.sin(yaw)]), yaw


def to_world(origin: np.ndarray, yaw: float, xy: np.ndarray) -> np.ndarray:
    """Scene-frame points (..., 2) into the world."""
    c, s = np.cos(yaw), np.sin(yaw)
    R = np.array([[c, -s], [s, c]])
    return origin + np.asarray(xy) @ R.T


def ease(t: np.ndarray, t0: float, duration: float) -> np.ndarray:
    """Minimum-jerk ramp from 0 at `t0` to 1 at `t0 + duration` [s] (peak rate 1.875 / duration)."""
    x = np.clip((t - t0) / max(duration, 1e-6), 0.0, 1.0)
    return x**3 * (10 - 15 * x + 6 * x * x)


PELVIS_ACC = 5.5  # [m/s^2] peak horizontal pelvis acceleration one planned move may ask for (~0.56 g)


def move_duration(distance: float, duration: float, acc: float = PELVIS_ACC) -> float:
    """The duration [s] of a minimum-jerk move (:func:`ease`) over `distance` [m]: `duration`, or
    longer so that its peak acceleration 10 / sqrt(3) * distance / T^2 stays within `acc` [m/s^2]
    (what friction lets a person push the pelvis sideways with is about 0.8-1 g)."""
    return max(duration, float(np.sqrt(10.0 / np.sqrt(3.0) * abs(distance) / acc)))


def ramp(t: np.ndarray, t0: float, duration: float) -> np.ndarray:
    """C1 ramp (smoothstep) from 0 at `t0` to 1 at `t0 + duration` [s]."""
    return smoothstep((t - t0) / max(duration, 1e-6))


def hold_interval(weight: np.ndarray, level: float = 0.99) -> tuple[int, int]:
    """[start, end) frames of the longest run where `weight` >= `level` ((0, 0) where none)."""
    on = np.concatenate([[False], weight >= level, [False]])
    d = np.diff(on.astype(np.int8))
    starts, ends = np.flatnonzero(d == 1), np.flatnonzero(d == -1)
    if len(starts) == 0:
        return 0, 0
    k = int(np.argmax(ends - starts))
    return int(starts[k]), int(ends[k])


def hold_intervals(weight: np.ndarray, level: float = 0.99, min_frames: int = 2) -> list[tuple[int, int]]:
    """Every [start, end) run of at least `min_frames` frames where `weight` >= `level`."""
    on = np.concatenate([[False], weight >= level, [False]])
    d = np.diff(on.astype(np.int8))
    return [
        (int(a), int(b))
        for a, b in zip(np.flatnonzero(d == 1), np.flatnonzero(d == -1), strict=True)
        if b - a >= min_frames
    ]


def face_each_other(a: Person, b: Person) -> None:
    """Headings of both persons toward each other (continuous over frames)."""
    d = b.root_xy - a.root_xy
    ya = np.unwrap(np.arctan2(d[:, 1], d[:, 0]))
    a.heading[:] = ya
    b.heading[:] = ya + np.pi


def relaxed(ctx: Ctx) -> None:
    """Relaxed finger curls from each person's style, with a slow idle drift."""
    for p, s in ((ctx.actor, ctx.actor_style), (ctx.reactor, ctx.reactor_style)):
        ph = ctx.rng.uniform(0, 2 * np.pi, size=(2, 5))
        drift = 0.05 * np.sin(2 * np.pi * 0.4 * s.tempo * ctx.t[:, None, None] + ph)
        p.curl[:] = np.clip(s.relaxed_curl + np.array([0.0, 0.03, 0.12, 0.07, -0.1]) + drift, 0.0, 1.0)


def touch_offset(
    center: np.ndarray,
    normal: np.ndarray,
    partner: Person,
    part: str,
    *,
    radius: float,
    gap: float = -0.002,
    axis: np.ndarray | None = None,
    half_length: float = 0.0,
) -> np.ndarray:
    """(N, 3) `center` (N, 3) moved along `normal` (N, 3) until a capsule of `radius` [m] there
    (a sphere, or a segment of `half_length` [m] each way along `axis` (N, 3)) sits `gap` [m] off
    the partner's capsules of contact part `part` (negative: a slight press)."""
    from remos_sim.capsules import body_capsules, segment_distance
    from remos_sim.skeleton import SMPLH52
    from remos_sim.synth.scene import part_capsules

    caps = body_capsules(SMPLH52)
    idx = part_capsules(part)
    a, b = caps.segments(partner.joints)
    a, b, r = a[:, idx], b[:, idx], caps.radius[idx]
    p = center.copy()
    h = np.zeros_like(p) if axis is None else half_length * axis
    for _ in range(5):
        d = (segment_distance((p - h)[:, None], (p + h)[:, None], a, b) - r - radius).min(1)
        p = p + (gap - d)[:, None] * normal
    return p


PALM_R = 0.03  # capsules.py palm radius [m]


def hand_on_hand(
    M: np.ndarray,
    u: np.ndarray,
    top: Person,
    k_top: int,
    bottom: Person,
    k_bot: int,
    w_top: np.ndarray,
    w_bot: np.ndarray,
    apart: np.ndarray | None = None,
) -> None:
    """Hands held one on the other at `M` (N, 3): `top`'s hand palm down, its fingers along `u`
    (N, 3, horizontal, toward `bottom`), `bottom`'s palm up under it pointing back along -u.
    `apart` (N,) [m] lifts the top hand and lowers the bottom one (to let go without overlap)."""
    from remos_sim.synth.geometry import normalize

    up = np.array([0.0, 0.0, 1.0])
    u = normalize(u - np.sum(u * up, -1, keepdims=True) * up)
    lt = np.linalg.norm(top.body.finger_base[1])
    lb = np.linalg.norm(bottom.body.finger_base[1])
    gap = (PALM_R - 0.001) + (0.0 if apart is None else np.asarray(apart)[:, None])
    # Fingers over the partner's palm, not along its forearm: each palm sits back from `M` by
    # two thirds of its length, so the knuckles of each hand meet over the middle.
    ct = M + gap * up - 0.6 * lt * u
    cb = M - gap * up + 0.6 * lb * u
    side_t = 1.0 if k_top == 0 else -1.0
    side_b = 1.0 if k_bot == 0 else -1.0
    top.reach(
        k_top,
        ct - 0.5 * lt * u,
        w_top,
        palm_w=np.broadcast_to(-up, u.shape),
        hand_dir_w=u,
        pole_w=top.local([-0.3, side_t * 0.8, -0.8]),
    )
    bottom.reach(
        k_bot,
        cb + 0.5 * lb * u,
        w_bot,
        palm_w=np.broadcast_to(up, u.shape),
        hand_dir_w=-u,
        pole_w=bottom.local([-0.3, side_b * 0.8, -0.8]),
    )


def random_walk_path(
    rng: np.random.Generator, t: np.ndarray, *, speed: tuple[float, float], turn: float, pauses: bool = True
) -> tuple[np.ndarray, np.ndarray]:
    """A smooth walking path: (N, 2) positions [m] from the origin and (N,) headings [rad].

    Speed [m/s] drawn in `speed`, eased in and out and with an optional pause; the turn rate is
    a sum of two slow sines of amplitude up to `turn` [rad/s].
    """
    dt = t[1] - t[0] if len(t) > 1 else 0.05
    v = rng.uniform(*speed)
    prof = np.ones_like(t)
    if pauses and rng.uniform() < 0.5:
        tp = rng.uniform(t[0] + 0.3 * (t[-1] - t[0]), t[0] + 0.7 * (t[-1] - t[0]))
        prof = 1.0 - 0.9 * np.exp(-(((t - tp) / 0.45) ** 2))
    prof *= smoothstep((t - t[0]) / 0.6)
    omega = np.zeros_like(t)
    for _ in range(2):
        omega += rng.uniform(-turn, turn) * np.sin(2 * np.pi * rng.uniform(0.1, 0.35) * t + rng.uniform(0, 2 * np.pi))
    heading = np.cumsum(omega) * dt
    vel = v * prof[:, None] * np.stack([np.cos(heading), np.sin(heading)], -1)
    xy = np.cumsum(vel, 0) * dt
    return xy - xy[0], heading


def hand_to_hand(ka: int, kb: int, start: int, end: int, kind: str, curl_actor: float, curl_reactor: float) -> list:
    """The two planned contacts of a hand hold: the actor's hand `ka` on the reactor's hand `kb` and back
    (0 left, 1 right), on frames [start, end)."""
    from remos_sim.synth.scene import Contact

    sides = ("left", "right")
    return [
        Contact(who="actor", hand=f"{sides[ka]}_hand", part=f"{sides[kb]}_hand", start=start, end=end, kind=kind,
                curl=curl_actor),
        Contact(who="reactor", hand=f"{sides[kb]}_hand", part=f"{sides[ka]}_hand", start=start, end=end, kind=kind,
                curl=curl_reactor),
    ]
