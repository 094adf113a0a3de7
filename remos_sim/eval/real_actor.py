"""The real-actor evaluation (issue 20): a real pair, each person as the actor in turn, after a random rigid
move of both; how far the sampled reactor is from the real one and whether it faces the actor.

All positions are world-frame joints [m], Z up, (N, J, 3) per person (N frames). The definitions:

- **Rigid move**: a yaw about +Z through the world origin, then a translation on the floor (x, y); the
  same move for both persons, so every metric of the real pair is unchanged by it.
- **Meeting frames**: the frames where the real persons' horizontal root (pelvis) gap is within
  `margin_m` (default 0.1 m) of its minimum over the clip (for the CMU handshake 18_01/19_01 at 20 fps:
  frames 17-28 of 51, the gap 0.74-0.84 m).
- **MPJPE** [mm]: :func:`remos_sim.eval.metrics.mpjpe` over the body joints (the 22 of smplh22; fingers
  left out: the real pair has none) and all frames.
- **Pelvis error** [m]: the 3-D distance of the sampled reactor's root from the real one's, averaged over
  the meeting frames.
- **Heading error** [deg]: per meeting frame, the absolute horizontal angle between the reactor's facing
  direction (from its hip line: :func:`remos_sim.motion.normalize.facing_yaw` of that frame alone) and the
  horizontal direction from its pelvis to the actor's pelvis, averaged over the meeting frames. The real
  reactor's own value is the reference (a person shaking hands stands a little turned).
"""

from __future__ import annotations

import dataclasses
import time
from collections.abc import Callable, Mapping, Sequence
from typing import Any

import numpy as np

from remos_sim.errors import InputError
from remos_sim.eval.metrics import bootstrap_mean, mpjpe
from remos_sim.motion.augment import swap_roles
from remos_sim.motion.clip import PairClip
from remos_sim.motion.normalize import facing_yaw
from remos_sim.skeleton import Skeleton

__all__ = ["RigidMove", "RealActorConfig", "RealActorBar", "RealActorMetrics", "draw_moves", "move_pair",
           "meeting_frames", "pelvis_error_m", "heading_error_deg", "measure", "evaluate_direction",
           "summarize", "model_sampler", "evaluate_real_actor", "markdown_report", "load_real_pair", "DIRECTIONS",
           "SampleFn"]

METRICS = ("mpjpe_mm", "pelvis_m", "heading_deg", "heading_real_deg")
DIRECTIONS = ("A", "B")  # A: the clip's actor acts (its reactor is sampled); B: the roles swapped
BOOTSTRAP_RESAMPLES = 2000
SampleFn = Callable[[PairClip, int], np.ndarray]  # (moved pair, seed) -> (N, J', 3) one sampled reactor [m]


def load_real_pair(files: Sequence[str]) -> PairClip:
    """The real pair to evaluate: one pair file, or two synchronized BVH files (actor, reactor) converted as
    ``remos-sim convert A.bvh B.bvh --fps 20`` does.

    Raises:
      InputError: another number or kind of files, or a pair file without a reactor.
    """
    from remos_sim.motion.clip import load_pair

    files = [str(f) for f in files]
    if len(files) == 2 and all(f.lower().endswith(".bvh") for f in files):
        from remos_sim.motion.convert import ConvertConfig, convert_bvh

        return convert_bvh(files[0], files[1], config=ConvertConfig(fps=20.0))
    if len(files) == 1 and not files[0].lower().endswith(".bvh"):
        pair = load_pair(files[0])
        if pair.reactor is None:
            raise InputError(f"{files[0]}: --real-actor needs a pair (actor and reactor); the file is actor only")
        return pair
    raise InputError(f"--real-actor takes one pair file or two BVH files (actor, reactor), got {' '.join(files)}")


@dataclasses.dataclass(frozen=True, kw_only=True)
class RigidMove:
    """A yaw `yaw_rad` about +Z through the world origin, then the floor translation `shift_xy_m` (2,) [m]."""

    yaw_rad: float
    shift_xy_m: tuple[float, float]

    def apply(self, x_w: np.ndarray) -> np.ndarray:
        """(..., 3) world points [m] moved (a float64 copy)."""
        x = np.asarray(x_w, np.float64)
        c, s = np.cos(self.yaw_rad), np.sin(self.yaw_rad)
        out = x.copy()
        out[..., 0] = c * x[..., 0] - s * x[..., 1] + self.shift_xy_m[0]
        out[..., 1] = s * x[..., 0] + c * x[..., 1] + self.shift_xy_m[1]
        return out


@dataclasses.dataclass(frozen=True, kw_only=True)
class RealActorConfig:
    """Attributes:
      samples: S rigid moves (and sampled reactions) per direction; sample i uses move i and seed seed + i.
      seed: the seed of the moves and the first sampling seed.
      max_shift_m: each floor translation coordinate is uniform in [-max_shift_m, max_shift_m] [m]; the
        yaw is uniform in [-pi, pi).
      margin_m: the meeting frames' root gap is within this of its minimum [m].
      directions: which persons act, a subset of ``("A", "B")``.
    """

    samples: int = 3
    seed: int = 0
    max_shift_m: float = 2.0
    margin_m: float = 0.1
    directions: tuple[str, ...] = DIRECTIONS

    def __post_init__(self) -> None:
        if self.samples < 1:
            raise InputError(f"samples must be >= 1, got {self.samples}")
        if not self.max_shift_m >= 0:
            raise InputError(f"max_shift_m must be >= 0 m, got {self.max_shift_m}")
        if not self.margin_m >= 0:
            raise InputError(f"margin_m must be >= 0 m, got {self.margin_m}")
        bad = [d for d in self.directions if d not in DIRECTIONS]
        if bad or not self.directions:
            raise InputError(f"directions must be some of {', '.join(DIRECTIONS)}, got {list(self.directions)}")


@dataclasses.dataclass(frozen=True, kw_only=True)
class RealActorBar:
    """Issue 20's bar on the pooled (both-direction) means."""

    mpjpe_mm: float = 400.0
    pelvis_m: float = 0.25
    heading_deg: float = 30.0

    def check(self, means: dict[str, float]) -> dict[str, bool]:
        """{metric: passes} for the means of :data:`METRICS` (a NaN fails)."""
        return {k: bool(means[k] <= getattr(self, k)) for k in ("mpjpe_mm", "pelvis_m", "heading_deg")}


@dataclasses.dataclass(frozen=True, kw_only=True)
class RealActorMetrics:
    """One sampled reaction against the real reactor (definitions in the module docstring)."""

    mpjpe_mm: float
    pelvis_m: float
    heading_deg: float
    heading_real_deg: float


def draw_moves(config: RealActorConfig) -> list[RigidMove]:
    """`config.samples` seeded rigid moves (the same list for every direction and checkpoint)."""
    rng = np.random.default_rng(config.seed)
    moves = []
    for _ in range(config.samples):
        yaw = float(rng.uniform(-np.pi, np.pi))
        sx, sy = (float(v) for v in rng.uniform(-config.max_shift_m, config.max_shift_m, 2))
        moves.append(RigidMove(yaw_rad=yaw, shift_xy_m=(sx, sy)))
    return moves


def move_pair(clip: PairClip, move: RigidMove) -> PairClip:
    """The pair with both persons moved by `move` (samples dropped)."""
    if clip.reactor is None:
        raise InputError("the real-actor evaluation needs a pair (actor and reactor), got an actor-only clip")
    return clip.replace(actor=move.apply(clip.actor).astype(np.float32),
                        reactor=move.apply(clip.reactor).astype(np.float32), reactor_samples=None)


def meeting_frames(actor_w: np.ndarray, reactor_w: np.ndarray, *, margin_m: float = 0.1) -> np.ndarray:
    """(N,) bool: frames where the horizontal root gap of (N, J, 3) `actor_w` and `reactor_w` [m] is within
    `margin_m` [m] of its minimum over the N frames."""
    gap = np.linalg.norm(np.asarray(actor_w, np.float64)[:, 0, :2] - np.asarray(reactor_w, np.float64)[:, 0, :2],
                         axis=-1)
    return gap <= gap.min() + margin_m


def pelvis_error_m(pred_w: np.ndarray, real_w: np.ndarray, meeting: np.ndarray) -> float:
    """Mean 3-D root distance [m] of (N, J, 3) `pred_w` from `real_w` over the (N,) bool `meeting` frames."""
    d = np.linalg.norm(np.asarray(pred_w, np.float64)[:, 0] - np.asarray(real_w, np.float64)[:, 0], axis=-1)
    return float(d[meeting].mean())


def heading_error_deg(reactor_w: np.ndarray, actor_w: np.ndarray, skeleton: Skeleton,
                      meeting: np.ndarray) -> float:
    """Mean absolute angle [deg] over the (N,) bool `meeting` frames between the facing direction of the
    (N, J, 3) `reactor_w` (its hip line, horizontal) and the horizontal direction from its root to the root
    of (N, J, 3) `actor_w`."""
    r = np.asarray(reactor_w, np.float64)
    a = np.asarray(actor_w, np.float64)
    face = facing_yaw(r[:, None], skeleton)  # (N,): each frame alone
    to = a[:, 0, :2] - r[:, 0, :2]
    toward = np.arctan2(to[:, 1], to[:, 0])
    diff = np.angle(np.exp(1j * (face - toward)))  # wrapped to (-pi, pi]
    return float(np.degrees(np.abs(diff[meeting])).mean())


def measure(pred_w: np.ndarray, pair: PairClip, *, margin_m: float = 0.1) -> RealActorMetrics:
    """The metrics of one (N, J', 3) sampled reactor `pred_w` [m] for `pair` (actor and real reactor, the
    same frame as `pred_w`); `pred_w` may carry finger joints after the body joints of `pair.skeleton`."""
    body = pair.skeleton.body_indices
    pred = np.asarray(pred_w, np.float64)[:, body]
    real = np.asarray(pair.reactor, np.float64)[:, body]
    actor = np.asarray(pair.actor, np.float64)
    if pred.shape != real.shape:
        raise InputError(f"the sampled reactor has shape {pred.shape}, the real one {real.shape}")
    meet = meeting_frames(actor, real, margin_m=margin_m)
    return RealActorMetrics(
        mpjpe_mm=mpjpe(pred, real),
        pelvis_m=pelvis_error_m(pred, real, meet),
        heading_deg=heading_error_deg(pred, actor, pair.skeleton, meet),
        heading_real_deg=heading_error_deg(real, actor, pair.skeleton, meet),
    )


def evaluate_direction(clip: PairClip, direction: str, sample: SampleFn,
                       config: RealActorConfig, moves: Sequence[RigidMove] | None = None) -> list[RealActorMetrics]:
    """Per rigid move i, `sample(moved_pair, seed + i)` -> (N, J', 3) reactor [m], measured against the moved
    real reactor. `direction` ``A`` keeps the roles of `clip`, ``B`` swaps them."""
    if direction not in DIRECTIONS:
        raise InputError(f"direction must be one of {', '.join(DIRECTIONS)}, got {direction!r}")
    pair = swap_roles(clip) if direction == "B" else clip
    out = []
    for i, move in enumerate(moves if moves is not None else draw_moves(config)):
        moved = move_pair(pair, move)
        out.append(measure(sample(moved, config.seed + i), moved, margin_m=config.margin_m))
    return out


def summarize(rows: Sequence[RealActorMetrics], *, resamples: int = BOOTSTRAP_RESAMPLES) -> dict[str, dict[str, float]]:
    """{metric: {mean, low, high, n}}: the mean over `rows` with its 95 % bootstrap interval over them."""
    out = {}
    for k in METRICS:
        mean, lo, hi = bootstrap_mean(np.asarray([getattr(r, k) for r in rows]), resamples=resamples)
        out[k] = {"mean": mean, "low": lo, "high": hi, "n": len(rows)}
    return out


def model_sampler(model, eval_config: Any, *, keyframes: Sequence[int] = ()) -> SampleFn:
    """A :data:`SampleFn` drawing one reaction with `model` as :func:`remos_sim.eval.evaluate.model_samples`
    does under `eval_config` (an ``EvalConfig``: sampler, steps, windows, guidance, touch plan; its `samples`
    and `seed` are replaced by 1 and the given seed). A body-only pair is fitted to a hand checkpoint first
    (:func:`remos_sim.sampling.fit_to_model`). `keyframes`: the real reactor's pose at these frames is given
    (in-betweening, Eq. D.2, as ``remos-sim sample --keyframes``; frame 0: where the partner starts)."""
    from remos_sim.eval.evaluate import model_samples
    from remos_sim.sampling import Edit, fit_to_model

    def sample(pair: PairClip, seed: int) -> np.ndarray:
        clip = fit_to_model(pair, model)
        cfg = dataclasses.replace(eval_config, samples=1, seed=seed)
        edits = [Edit.keyframes(clip.reactor, keyframes)] if keyframes else None
        return model_samples(model, [clip], cfg, edits=edits)[0][0][0]

    return sample


def evaluate_real_actor(clip: PairClip, samplers: Mapping[str, SampleFn], config: RealActorConfig, *,
                        bar: RealActorBar = RealActorBar(),
                        progress: Callable[[str, str, dict], None] | None = None) -> dict[str, Any]:
    """Every sampler (by label) on every direction of `config`, with the same moves and seeds.

    Returns {"moves": [...], "results": {label: {"directions": {d: {"summary", "per_sample"}}, "pooled",
    "passes", "seconds_per_sample"}}}: summaries as :func:`summarize`, ``pooled`` over both directions,
    ``passes`` the `bar` on the pooled means. `progress(label, direction, summary)` after each direction.
    """
    moves = draw_moves(config)
    out: dict[str, Any] = {"moves": [dataclasses.asdict(m) for m in moves], "results": {}}
    for label, sample in samplers.items():
        res: dict[str, Any] = {"directions": {}}
        pooled: list[RealActorMetrics] = []
        t0 = time.perf_counter()
        for d in config.directions:
            rows = evaluate_direction(clip, d, sample, config, moves)
            pooled += rows
            res["directions"][d] = {"summary": summarize(rows), "per_sample": [dataclasses.asdict(r) for r in rows]}
            if progress is not None:
                progress(label, d, res["directions"][d]["summary"])
        res["seconds_per_sample"] = (time.perf_counter() - t0) / len(pooled)
        res["pooled"] = summarize(pooled)
        res["passes"] = bar.check({k: v["mean"] for k, v in res["pooled"].items()})
        out["results"][label] = res
    return out


LABELS = {"mpjpe_mm": "MPJPE [mm]", "pelvis_m": "pelvis at meeting [m]", "heading_deg": "heading [deg]",
          "heading_real_deg": "real reactor's heading [deg]"}
_DIGITS = {"mpjpe_mm": 0, "pelvis_m": 2, "heading_deg": 1, "heading_real_deg": 1}


def _table(rows: Sequence[tuple[str, dict]], first: str) -> list[str]:
    out = [f"| {first} | n | " + " | ".join(LABELS[k] for k in METRICS) + " |", "|---|---|" + "---|" * len(METRICS)]
    for name, s in rows:
        cells = [f"{s[k]['mean']:.{_DIGITS[k]}f} [{s[k]['low']:.{_DIGITS[k]}f}, {s[k]['high']:.{_DIGITS[k]}f}]"
                 for k in METRICS]
        out.append(f"| {name} | {s['mpjpe_mm']['n']} | " + " | ".join(cells) + " |")
    return out


def _verdict(passes: Mapping[str, bool]) -> str:
    return "PASS" if all(passes.values()) else "FAIL (" + ", ".join(k for k, ok in passes.items() if not ok) + ")"


def markdown_report(results: Mapping[str, dict], *, who: Mapping[str, str] | None = None) -> str:
    """Markdown tables of :func:`evaluate_real_actor`'s ``results`` ({label: result}): the pooled values of
    every label with its verdict, then one table per label with a row per direction. `who`: each direction
    in words (default ``A acts, B sampled`` / ``B acts, A sampled``)."""
    who = who or {"A": "A acts, B sampled", "B": "B acts, A sampled"}
    lines = ["### Pooled over the directions", ""]
    lines += _table([(n, r["pooled"]) for n, r in results.items()], "run")
    lines += [""] + [f"- {n}: **{_verdict(r['passes'])}**; {r['seconds_per_sample']:.1f} s per sampled reaction"
                     for n, r in results.items()] + [""]
    for n, r in results.items():
        lines += [f"### {n}", ""]
        lines += _table([(who[d], x["summary"]) for d, x in r["directions"].items()] + [("pooled", r["pooled"])],
                        "direction")
        lines.append("")
    return "\n".join(lines)
