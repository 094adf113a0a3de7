"""Evaluation of a checkpoint, of pair files with samples, and of the trivial baselines (Sec. 5.3).

For every method (a row of Table 2) each test clip gets S sampled reactors (N, J, 3) in the world
frame. Metrics of a row:

- ``mpjpe``, ``mpjve`` [mm]: over all joints the model makes (body and fingers, fingers as absolute
  positions), every sample against the clip's ground-truth reactor, averaged over samples and clips
  (``*_ci95``: [low, high], the 95 % bootstrap interval over clips, 2,000 resamples);
  ``mpjpe_body``/``mpjpe_hands`` split it; ``mpjpe_best`` takes the best of the S samples per clip;
  ``mpjpe_by_family`` {family: mm} averages it over the clips of each interaction family (from each
  clip's ``meta["family"]``; only where every clip names one).
- ``fid_body``, ``fid_hands``: FID between the embeddings of the generated reactors' windows and those
  of the real test reactors (never real against real); hands only where the clips have fingers;
  ``fid_*_ci95``: the 95 % interval of FID over 200 bootstrap resamples of the clips.
- ``diversity``: the mean embedding distance of random pairs of generated windows (body features);
  the GT row gives the real data's value, and closer to it is better.
- ``multimodality``: per window, the mean distance between the embeddings of its S samples, averaged
  over windows, with the half-width of a 95 % confidence interval (needs S >= 2).
"""

from __future__ import annotations

import dataclasses
import time
from collections.abc import Callable, Sequence
from typing import Any

import numpy as np

from remos_sim.errors import InputError, SkeletonError
from remos_sim.eval import baselines, metrics
from remos_sim.eval.features import FeatureExtractor, clip_family
from remos_sim.motion.clip import PairClip
from remos_sim.motion.dataset import spread

SHADOW_WALK = "shadow_walk"  # the family issue 20 also leaves out of one overall MPJPE


@dataclasses.dataclass(frozen=True, kw_only=True)
class EvalConfig:
    """Attributes:
      samples: S reactors per actor (5 for Multimodality, as in the literature).
      sampler, steps: ``ddim`` with `steps` steps, or ``ddpm`` (all T steps).
      eta: DDIM noise (0: deterministic given the start noise).
      windows: how the windows of a clip are joined (sampling.SampleConfig.windows).
      guidance: ``spatial`` (the paper's Eq. 11 guidance, gamma), ``none`` (the no-guidance ablation),
        ``contact`` (feedback from MuJoCo, `contact`) or ``all`` (both); see guidance.guidance_terms.
      gamma: the spatial guidance scale.
      contact: a guidance.contact.ContactGuidanceConfig for ``contact``/``all`` (None: its defaults).
      touch: where contact seeking gets its touch plan (sampling.touch_plan): ``predicted`` (the touch
        predictor on each actor), ``planned`` (the clip's planned contacts: an oracle) or ``none``.
      placement: where the placement guidance gets its plan (sampling.placement_plan): ``predicted`` (the
        placement predictor on each actor; the default), ``real`` (the clip's own reactor: an oracle) or
        ``none`` (off).
      placement_gamma: the placement guidance's scale (the share of the excess closed per step).
      max_clips: evaluate only this many clips, evenly spread over the split (None: all).
      seed: clip i is sampled with seed + i.
      baselines: add the mean-pose and mirrored-actor rows.
      feature_window, feature_stride: windows [frames] the feature extractor embeds.
    """

    samples: int = 5
    sampler: str = "ddim"
    steps: int = 25
    eta: float = 0.0
    windows: str = "fuse"  # sampling.SampleConfig's default (not imported here: no torch)
    guidance: str = "spatial"
    gamma: float = 1e-3
    contact: Any = None
    touch: str = "predicted"
    placement: str = "predicted"
    placement_gamma: float = 0.3  # guidance.placement.PLACEMENT_GAMMA (not imported here: no torch)
    max_clips: int | None = None
    seed: int = 0
    baselines: bool = True
    feature_window: int = 40
    feature_stride: int = 20

    def __post_init__(self) -> None:
        if self.samples < 1:
            raise InputError(f"samples must be >= 1, got {self.samples}")
        from remos_sim.guidance import GUIDANCE_CHOICES

        if self.guidance not in GUIDANCE_CHOICES:
            raise InputError(f"guidance must be one of {', '.join(GUIDANCE_CHOICES)}, got {self.guidance!r}")
        if self.touch not in ("predicted", "planned", "none"):  # sampling.TOUCH_SOURCES (no torch here)
            raise InputError(f"touch must be one of predicted, planned, none, got {self.touch!r}")
        if self.placement not in ("predicted", "real", "none"):  # sampling.PLACEMENT_SOURCES
            raise InputError(f"placement must be one of predicted, real, none, got {self.placement!r}")
        if self.max_clips is not None and self.max_clips < 1:
            raise InputError(f"max_clips must be >= 1, got {self.max_clips}")


def _check_clips(clips: Sequence[PairClip]) -> None:
    if not clips:
        raise InputError("no clips to evaluate")
    for i, c in enumerate(clips):
        if c.reactor is None:
            raise InputError(f"clip {i} has no ground-truth reactor; evaluation needs pairs")


def _embed(ex: FeatureExtractor, actor: np.ndarray, reactor: np.ndarray, part: str, cfg: EvalConfig) -> np.ndarray:
    return ex.embed(actor, reactor, part, window=cfg.feature_window, stride=cfg.feature_stride)


PhysicsFn = Callable[[PairClip, np.ndarray], dict]


def _nanmean(values: Sequence[float | None]) -> float:
    x = np.asarray([np.nan if v is None else v for v in values], np.float64)
    return float(x[~np.isnan(x)].mean()) if (~np.isnan(x)).any() else float("nan")


def _mean_row(per_clip: Sequence[dict]) -> dict:
    out = {k: _nanmean([p[k] for p in per_clip]) for k in per_clip[0]}
    return {k: None if np.isnan(v) else v for k, v in out.items()}


def _interval(per_clip) -> list[float] | None:
    """[low, high]: the 95 % bootstrap interval over clips of the mean of per-clip values; None for < 2 clips."""
    if len(per_clip) < 2:
        return None
    _, lo, hi = metrics.bootstrap_mean(per_clip)
    return [lo, hi]


def _fid_interval(gen_per_clip: Sequence[np.ndarray], real_per_clip: Sequence[np.ndarray]) -> list[float] | None:
    """[low, high]: the 95 % bootstrap interval of FID when the clips are resampled (a resampled clip brings
    its generated (S, M_i, D) and real (M_i, D) window embeddings); None for < 2 clips."""
    gen = [g.reshape(-1, g.shape[-1]) for g in gen_per_clip]

    def fid_of(idx: np.ndarray) -> float:
        return metrics.fid(np.concatenate([gen[i] for i in idx]), np.concatenate([real_per_clip[i] for i in idx]))

    lo, hi = metrics.bootstrap_interval(fid_of, len(gen))
    return None if np.isnan(lo) else [lo, hi]


def _interval_row(per_clip: Sequence[dict]) -> dict:
    """{metric: [low, high] or None}: the 95 % bootstrap interval over clips of each metric's mean."""
    return {k: _interval([np.nan if p[k] is None else p[k] for p in per_clip]) for k in per_clip[0]}


def physics_metrics(clips: Sequence[PairClip], samples: Sequence[np.ndarray], physics: PhysicsFn) -> dict:
    """A row's physical metrics: ``"physics"``, the mean over clips of the mean over samples of
    ``physics(clip, reactor)`` (a dict of numbers, e.g. physics.plausibility.reaction_report wired by the
    command line); ``"physics_ci95"``, {metric: [low, high]}, the 95 % bootstrap interval over clips (None
    for < 2 clips); and, where every clip names its interaction family, ``"physics_by_family"``, the
    means per family. Undefined values (NaN: a contact recall of a clip that plans no contact) are left
    out of the means; None where no value is defined."""
    per_clip = []
    for c, s in zip(clips, samples, strict=True):
        runs = [physics(c, np.asarray(x)) for x in s]
        per_clip.append({k: _nanmean([r[k] for r in runs]) for k in runs[0]})
    out = {"physics": _mean_row(per_clip), "physics_ci95": _interval_row(per_clip)}
    families = [clip_family(c) for c in clips]
    if None not in families:
        out["physics_by_family"] = {f: _mean_row([p for p, g in zip(per_clip, families, strict=True) if g == f])
                                    for f in sorted(set(families))}
    return out


def score(clips: Sequence[PairClip], samples: Sequence[np.ndarray], extractor: FeatureExtractor | None,
          cfg: EvalConfig, *, physics: PhysicsFn | None = None) -> dict:
    """The metrics of one method: `samples[i]` is the (S, N, J, 3) world reactors of `clips[i]`; with
    `physics`, also ``out["physics"]``, ``out["physics_ci95"]`` and, where every clip names its family,
    ``out["physics_by_family"]`` (see :func:`physics_metrics`)."""
    _check_clips(clips)
    sk = clips[0].skeleton
    hands = sk.has_hands and not any(c.body_only for c in clips)
    joints = np.arange(sk.num_joints) if hands else sk.body_indices
    out: dict = {}
    pe, ve, pe_b, pe_h, best = [], [], [], [], []
    for c, s in zip(clips, samples, strict=True):
        s = np.asarray(s, np.float64)
        if s.ndim != 4 or s.shape[1:] != c.reactor.shape:
            raise InputError(f"samples must be (S, {c.num_frames}, {sk.num_joints}, 3), got {s.shape}")
        gt = c.reactor.astype(np.float64)
        err = np.linalg.norm(s - gt[None], axis=-1)  # (S, N, J)
        pe.append(err[..., joints].mean())
        best.append(err[..., joints].mean(axis=(1, 2)).min())
        pe_b.append(err[..., sk.body_indices].mean())
        if hands:
            pe_h.append(err[..., sk.hand_indices].mean())
        ve.append(metrics.mpjve(s[..., joints, :], gt[None][..., joints, :]))
    out["mpjpe"] = float(np.mean(pe) * 1000)
    out["mpjpe_ci95"] = _interval(np.asarray(pe) * 1000)
    out["mpjve"] = float(np.mean(ve))
    out["mpjve_ci95"] = _interval(ve)
    out["mpjpe_body"] = float(np.mean(pe_b) * 1000)
    out["mpjpe_hands"] = float(np.mean(pe_h) * 1000) if hands else None
    out["mpjpe_best"] = float(np.mean(best) * 1000)
    families = [clip_family(c) for c in clips]
    if None not in families:
        by = {f: np.asarray([e for e, g in zip(pe, families, strict=True) if g == f]) * 1000
              for f in sorted(set(families))}
        out["mpjpe_by_family"] = {f: float(v.mean()) for f, v in by.items()}
        out["mpjpe_by_family_ci95"] = {f: _interval(v) for f, v in by.items()}
        if SHADOW_WALK in by and len(by) > 1:  # the placement shadow walking's actor does not reveal, left out
            rest = np.concatenate([v for f, v in by.items() if f != SHADOW_WALK])
            out["mpjpe_but_shadow_walk"] = float(rest.mean())
            out["mpjpe_but_shadow_walk_ci95"] = _interval(rest)
    if physics is not None:
        out.update(physics_metrics(clips, samples, physics))
    if extractor is None:
        return out
    parts = ["body"] + (["hands"] if hands and "hands" in extractor.nets else [])
    for part in parts:
        real_per_clip = [_embed(extractor, c.actor, c.reactor, part, cfg) for c in clips]  # (M_i, D)
        real = np.concatenate(real_per_clip)
        gen_per_clip = [
            np.stack([_embed(extractor, c.actor, x, part, cfg) for x in np.asarray(s)])  # (S, M_i, D)
            for c, s in zip(clips, samples, strict=True)
        ]
        gen = np.concatenate([g.reshape(-1, g.shape[-1]) for g in gen_per_clip])
        # FID needs at least two embeddings on each side to estimate a covariance
        out[f"fid_{part}"] = metrics.fid(gen, real) if min(len(gen), len(real)) >= 2 else None
        if out[f"fid_{part}"] is not None:
            out[f"fid_{part}_ci95"] = _fid_interval(gen_per_clip, real_per_clip)
        if part == "body":
            out["diversity"] = metrics.diversity(gen, seed=cfg.seed)
            S = gen_per_clip[0].shape[0]
            if S >= 2:
                per_window = np.concatenate([g.transpose(1, 0, 2) for g in gen_per_clip])  # (A, S, D)
                out["multimodality"], out["multimodality_ci95"] = metrics.multimodality(per_window)
    if "fid_hands" not in out:
        out["fid_hands"] = None
    return out


def ground_truth_row(clips: Sequence[PairClip], extractor: FeatureExtractor | None, cfg: EvalConfig, *,
                     physics: PhysicsFn | None = None) -> dict:
    """The GT row: the real reactors' Diversity (the target of the Div column) and, with `physics`, their
    physical metrics (what a perfect reaction scores)."""
    out: dict = {}
    if physics is not None:
        out.update(physics_metrics(clips, [c.reactor[None] for c in clips], physics))
    if extractor is None:
        return out
    real = np.concatenate([_embed(extractor, c.actor, c.reactor, "body", cfg) for c in clips])
    return {**out, "diversity": metrics.diversity(real, seed=cfg.seed)}


def baseline_samples(clips: Sequence[PairClip], means: baselines.TrainingMeans | None = None
                     ) -> dict[str, list[np.ndarray]]:
    """(1, N, J, 3) reactors of the trivial baselines for each clip.

    `means`: the training set's statistics (baselines.training_means); with them, the mean pose and the
    mirrored actor at the mean place (which use nothing of the test reactor) are added to the mirrored
    actor at the ground-truth place.
    """
    sk = clips[0].skeleton
    out = {}
    if means is not None:
        out["Mean pose"] = [baselines.mean_pose(c.actor, means.pose_n, sk, face=True)[None] for c in clips]
        out["Mirrored actor (mean place)"] = [
            baselines.mirrored_actor(c.actor, baselines.place_root(c.actor, means.place, sk), sk)[None]
            for c in clips
        ]
    out["Mirrored actor (oracle place)"] = [
        baselines.mirrored_actor(c.actor, c.reactor[:, 0, :], sk)[None] for c in clips
    ]
    return out


def model_samples(model, clips: Sequence[PairClip], cfg: EvalConfig, *,
                  callback: Callable[[int, int], None] | None = None,
                  edits: Sequence[Any] | None = None) -> tuple[list[np.ndarray], float]:
    """(S, N, J, 3) reactors of `model` for each clip, and the mean sampling time per clip [s]; `edits[i]`: the
    known reactor joints of clip i (a :class:`remos_sim.sampling.Edit`: pose completion, in-betweening) or
    None."""
    from remos_sim.guidance import guidance_terms
    from remos_sim.sampling import SampleConfig, placement_plan, synthesize_clip, touch_plan

    want = model.skeleton
    for c in clips:
        if c.skeleton.joint_names != want.joint_names or c.skeleton.parents != want.parents:
            raise SkeletonError(f"the clips' skeleton {c.skeleton.name!r} ({c.skeleton.num_joints} joints) does "
                                f"not match the checkpoint's {want.name!r} ({want.num_joints} joints)")
        if c.num_frames < model.window:
            raise InputError(f"a clip has {c.num_frames} frames; the model's window needs at least {model.window}")
    sconf = SampleConfig(sampler=cfg.sampler, steps=cfg.steps, eta=cfg.eta, samples=cfg.samples,
                         windows=cfg.windows)
    contact = cfg.contact
    if contact is None and cfg.guidance in ("contact", "all"):
        from remos_sim.guidance.contact import ContactGuidanceConfig

        contact = ContactGuidanceConfig(mask_threshold=model.config.mask_threshold)
    out = []
    t0 = time.perf_counter()
    for i, c in enumerate(clips):
        plan = touch_plan(c, cfg.touch) if contact is not None else None
        guidance = guidance_terms(cfg.guidance, mask_threshold=model.config.mask_threshold, gamma=cfg.gamma,
                                  contact=contact, plan=plan, placement=placement_plan(c, cfg.placement),
                                  placement_gamma=cfg.placement_gamma)
        edit = None if edits is None else edits[i]
        out.append(synthesize_clip(c, model, sconf, guidance=guidance, edit=edit, seed=cfg.seed + i))
        if callback is not None:
            callback(i + 1, len(clips))
    return out, (time.perf_counter() - t0) / max(1, len(clips))


def evaluate_checkpoint(model, clips: Sequence[PairClip], extractor: FeatureExtractor | None, cfg: EvalConfig, *,
                        name: str = "ReMoS", callback: Callable[[int, int], None] | None = None,
                        means: baselines.TrainingMeans | None = None, sampler: Callable = model_samples,
                        guidances: Sequence[str] | None = None, physics: PhysicsFn | None = None) -> dict:
    """Table 2 rows (GT, the model, and the baselines) for `model` on the ground-truth `clips`.

    `means`: the training set's statistics (baselines.training_means) for the fair baselines.
    `sampler`: :func:`model_samples` or a function with its signature that fans the clips out (e.g.
    ``distributed.ray_jobs.model_samples_ray``); it must return the same samples.
    `guidances`: one model row per guidance choice (default: ``cfg.guidance``), labelled
    ``"<name> (<guidance> guidance)"`` where there are several; the same seeds for each.
    `physics`: per-sample physical metrics for every row (see :func:`physics_metrics`).
    """
    clips = spread(clips, cfg.max_clips)
    _check_clips(clips)
    guidances = list(guidances or [cfg.guidance])
    rows = {"GT": ground_truth_row(clips, extractor, cfg, physics=physics)}
    for g in guidances:
        c = dataclasses.replace(cfg, guidance=g)
        samples, sec = sampler(model, clips, c, callback=callback)
        label = name if len(guidances) == 1 else f"{name} ({g} guidance)"
        rows[label] = {**score(clips, samples, extractor, c, physics=physics), "guidance": g,
                       "seconds_per_clip": sec}
    if cfg.baselines:
        for bname, bs in baseline_samples(clips, means).items():
            rows[bname] = score(clips, bs, extractor, cfg, physics=physics)
    return {"rows": rows, "clips": len(clips), "frames": int(sum(c.num_frames for c in clips)),
            "config": dataclasses.asdict(cfg)}


def evaluate_pairs(pairs: Sequence[PairClip], references: Sequence[PairClip], extractor: FeatureExtractor | None,
                   cfg: EvalConfig, *, name: str = "samples", physics: PhysicsFn | None = None) -> dict:
    """Rows for pair files that already hold ``reactor_samples`` (or one ``reactor``), against references.

    `references[i]` holds the ground-truth reactor of `pairs[i]` (the same actor).
    """
    samples = []
    for p, r in zip(pairs, references, strict=True):
        if r.reactor is None:
            raise InputError("a reference clip has no reactor")
        if p.actor.shape != r.actor.shape or not np.allclose(p.actor, r.actor, atol=1e-4):
            raise InputError("a pair file's actor differs from its reference clip's actor; they must match")
        s = p.reactor_samples if p.reactor_samples is not None else p.reactor
        if s is None:
            raise InputError("a pair file holds neither reactor_samples nor reactor")
        samples.append(s if s.ndim == 4 else s[None])
    refs = list(references)
    rows = {"GT": ground_truth_row(refs, extractor, cfg, physics=physics),
            name: score(refs, samples, extractor, cfg, physics=physics)}
    return {"rows": rows, "clips": len(refs), "config": dataclasses.asdict(cfg)}
