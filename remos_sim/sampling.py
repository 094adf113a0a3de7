"""Synthesis: an actor clip and a ReMoS model to S sampled reactions in world coordinates.

The clip is covered by windows of the model's W frames, each in its own normalized frame as in training
(Sec. 5.1's translation; with the checkpoint's ``face_actor`` turned to the actor's facing over the
window; with ``window_frame`` translated by the actor's root at the window's first frame), standardized
with the model's statistics. Each window starts `overlap` frames before the end of the last one (the
final window sits flush with the clip's end); the reactor is kept in the world frame between windows.
Two ways join them (``SampleConfig.windows``):

- ``fuse`` (the default; MultiDiffusion, Bar-Tal et al. 2023, not in the paper): all windows are denoised
  together as one batch; at every step each window's X^(0) estimate is carried to the world frame, the
  windows covering a frame are averaged there with weights that fade over the shared frames, and each
  window goes on from the average carried back into its frame. No window inherits another's errors.
- ``chain`` (the paper's mechanism): one window after another; the frames of the reactor synthesized so
  far that fall inside the new window, carried into its frame, are known keyframes (the in-betweening of
  Eq. D.2), so each window continues the last exactly at the shared frames.

The body stage runs over all windows first; the hand stage follows with masks (Eq. 4) from the generated
body. Body-only clips or checkpoints skip the hand stage: the fingers are then the model's mean finger pose.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable, Sequence
from typing import Any

import numpy as np
import torch
from torch import Tensor

from remos_sim.diffusion import (
    GradientGuidance,
    Known,
    NoiseSchedule,
    SamplerConfig,
    apply_hooks,
    combine,
    regress,
    sample,
    timesteps,
)
from remos_sim.errors import InputError, SkeletonError
from remos_sim.guidance import ClipEstimate, GuidanceContext, GuidanceTerm
from remos_sim.motion.augment import swap_roles
from remos_sim.motion.clip import PairClip
from remos_sim.motion.normalize import denormalize, facing_yaw, normalize, rotate_z, to_normalized
from remos_sim.nn.attention import Memory
from remos_sim.nn.cascade import ReMoS
from remos_sim.nn.context import window_context

__all__ = ["Edit", "SampleConfig", "synthesize", "synthesize_clip", "window_plan", "check_actor", "swap_roles",
           "fit_to_model", "touch_plan", "placement_plan", "check_clip"]


WINDOW_MODES = ("fuse", "chain")
TOUCH_SOURCES = ("predicted", "planned", "none")
PLACEMENT_SOURCES = ("predicted", "real", "none")
REAL_PLACEMENT_SPREAD = 0.05  # [m] the spread of a ``real`` placement plan


@dataclasses.dataclass(frozen=True, kw_only=True)
class SampleConfig:
    """Attributes:
      sampler: ``ddim`` (fast, `steps` steps) or ``ddpm`` (all T steps).
      steps: DDIM steps (10-50).
      eta: DDIM noise (0: deterministic given the start noise).
      samples: S reactions per actor, drawn as one batch.
      overlap: frames each window shares with the one before; None: half the model's window
        (:meth:`overlap_for`; 10 of the shipped model's 20).
      windows: how windows longer clips are joined. ``chain``: one after the other, the shared frames
        of the last window known keyframes of the next (Eq. D.2); ``fuse``: all windows denoised
        together, their X^(0) estimates averaged in the world frame at every step with weights that
        fade over the shared frames (MultiDiffusion, Bar-Tal et al. 2023; not in the paper).
    """

    sampler: str = "ddim"
    steps: int = 25
    eta: float = 0.0
    samples: int = 1
    overlap: int | None = None
    windows: str = "fuse"

    def __post_init__(self) -> None:
        try:
            self.sampler_config()
        except ValueError as e:
            raise InputError(str(e)) from None
        if self.samples < 1:
            raise InputError(f"samples must be >= 1, got {self.samples}")
        if self.overlap is not None and self.overlap < 1:
            raise InputError(f"overlap must be >= 1 frame, got {self.overlap}")
        if self.windows not in WINDOW_MODES:
            raise InputError(f"windows must be one of {', '.join(WINDOW_MODES)}, got {self.windows!r}")

    def overlap_for(self, window: int) -> int:
        """The frames shared by neighbouring windows of `window` frames: `overlap`, else half the window."""
        return self.overlap if self.overlap is not None else max(1, window // 2)

    def sampler_config(self) -> SamplerConfig:
        return SamplerConfig(kind=self.sampler, steps=self.steps, eta=self.eta)  # type: ignore[arg-type]


@dataclasses.dataclass(frozen=True)
class Edit:
    """Known reactor joints (App. D.4), in the world frame.

    Attributes:
      reactor_w: (N, J, 3) the known values [m] (entries outside `mask` are ignored).
      mask: (N, J) bool, True where the joint is known at that frame.
    """

    reactor_w: np.ndarray
    mask: np.ndarray

    def __post_init__(self) -> None:
        r, m = np.asarray(self.reactor_w, dtype=np.float32), np.asarray(self.mask, dtype=bool)
        if r.ndim != 3 or r.shape[2] != 3 or m.shape != r.shape[:2]:
            raise InputError(f"an edit needs reactor (N, J, 3) and mask (N, J), got {r.shape} and {m.shape}")
        if not np.isfinite(r[m]).all():
            raise InputError("known reactor values hold NaN or infinity")
        object.__setattr__(self, "reactor_w", r)
        object.__setattr__(self, "mask", m)

    @classmethod
    def controlled_joints(cls, reactor_w: np.ndarray, skeleton, joints: Sequence[str | int]) -> Edit:
        """Pose completion (Eq. D.1): the named joints are known on every frame."""
        idx = [j if isinstance(j, int) else skeleton.index(j) for j in joints]
        mask = np.zeros(np.shape(reactor_w)[:2], dtype=bool)
        mask[:, idx] = True
        return cls(reactor_w, mask)

    @classmethod
    def keyframes(cls, reactor_w: np.ndarray, frames: Sequence[int]) -> Edit:
        """In-betweening (Eq. D.2): every joint of the given frames is known."""
        N = np.shape(reactor_w)[0]
        bad = [f for f in frames if not 0 <= f < N]
        if bad:
            raise InputError(f"keyframes {bad} are outside the clip's frames 0..{N - 1}")
        mask = np.zeros(np.shape(reactor_w)[:2], dtype=bool)
        mask[list(frames)] = True
        return cls(reactor_w, mask)

    def __or__(self, other: Edit) -> Edit:
        return Edit(np.where(other.mask[..., None], other.reactor_w, self.reactor_w), self.mask | other.mask)


def window_plan(num_frames: int, window: int, overlap: int) -> list[int]:
    """Start frames: 0, then each `window - overlap` later, the last flush with the clip's end."""
    if num_frames < window:
        raise InputError(f"the clip has {num_frames} frames, shorter than the model's window of {window}")
    if not 1 <= overlap < window:
        raise InputError(f"overlap must be in [1, {window - 1}] frames, got {overlap}")
    starts = [0]
    while starts[-1] + window < num_frames:
        starts.append(min(starts[-1] + window - overlap, num_frames - window))
    return starts


def check_actor(actor_w: np.ndarray, model: ReMoS) -> np.ndarray:
    """The actor as (N, J, 3) float32 after checking it fits the model."""
    a = np.asarray(actor_w)
    J = model.skeleton.num_joints
    if a.ndim != 3 or a.shape[2] != 3:
        raise InputError(f"actor must have shape (N, J, 3), got {a.shape}")
    if a.shape[1] != J:
        raise SkeletonError(
            f"the actor has {a.shape[1]} joints; the checkpoint's skeleton {model.skeleton.name!r} has {J}"
        )
    if not np.isfinite(a).all():
        raise InputError("the actor holds NaN or infinite values")
    if a.shape[0] < model.window:
        raise InputError(f"the clip has {a.shape[0]} frames, shorter than the model's window of {model.window}")
    return a.astype(np.float32)


def fade_weights(window: int, overlap: int, *, device=None) -> Tensor:
    """(W,) the weight of each frame of a window in fused synthesis: 1 inside, fading over the `overlap`
    frames at each end along a raised cosine, ``(1 - cos(pi u)) / 2`` of the linear ramp u, so that shared
    frames cross-fade from one window to the next without a kink: where two windows place the reactor
    differently, a linear fade moves it at a constant speed over the shared frames and stops at their ends
    (a jolt of the root that a tracked humanoid stumbles over); the raised cosine starts and ends that move
    at rest. Two windows' weights still sum to 1 over their shared frames."""
    f = torch.arange(window, dtype=torch.float32, device=device)
    ramp = (torch.minimum(f + 1.0, window - f) / (overlap + 1.0)).clamp(max=1.0)
    return 0.5 - 0.5 * torch.cos(torch.pi * ramp)


def _guidance_hook(model: ReMoS, part: Tensor | slice, terms: Sequence[GuidanceTerm], ctx: GuidanceContext):
    """Eq. 11 in normalized coordinates [m]: X_B <- X_B - gamma grad G, for the body entries of z0."""
    part_all = isinstance(part, slice)

    def hook(z0: Tensor, t: Tensor) -> Tensor:
        zb = z0[..., model.body_idx, :] if part_all else z0
        x = model.destandardize(zb, "body")
        for term in terms:
            objective = lambda xb, tt, term=term: term.objective(xb, ctx, tt)  # noqa: E731
            x = GradientGuidance(gamma=term.gamma, objective=objective)(x, t)
        zb = model.standardize(x, "body")
        if not part_all:
            return zb
        out = z0.clone()
        out[..., model.body_idx, :] = zb
        return out

    return hook


def _hand_guidance_hook(model: ReMoS, terms: Sequence, ctx: GuidanceContext, body_n: Tensor):
    """Eq. 11 on the finger estimate of the hand stage, in normalized coordinates [m] (fingers relative
    to their wrist), for terms with ``hand_objective(reactor_hands, reactor_body, ctx, t)``; the
    generated (S, W, J_B, 3) normalized body `body_n` is held fixed."""

    def hook(z0: Tensor, t: Tensor) -> Tensor:
        x = model.destandardize(z0, "hands")
        for term in terms:
            objective = lambda xh, tt, term=term: term.hand_objective(xh, body_n, ctx, tt)  # noqa: E731
            x = GradientGuidance(gamma=term.gamma, objective=objective)(x, t)
        return model.standardize(x, "hands")

    return hook


def synthesize(
    actor_w: np.ndarray,
    model: ReMoS,
    config: SampleConfig = SampleConfig(),
    *,
    guidance: Sequence[GuidanceTerm] = (),
    edit: Edit | None = None,
    seed: int | None = 0,
    generator: torch.Generator | None = None,
    body_only: bool = False,
    fps: float = 20.0,
    callback: Callable[[int, int], None] | None = None,
) -> np.ndarray:
    """Samples reactions to an actor.

    Args:
      actor_w: (N, J, 3) the actor's world joints [m], on the model's skeleton; N >= model.window.
      model: a ReMoS model (run in eval mode; its mode is restored afterwards).
      config: sampler, steps, samples S, window overlap.
      guidance: Eq. 11 terms applied to the body stage at every step; terms that also define
        ``hand_objective(reactor_hands, reactor_body, ctx, t)`` (the contact guidance) are applied to the
        hand stage as well, with the generated body fixed.
      edit: known reactor joints/frames (App. D.4), returned exactly.
      seed, generator: the noise source; `generator` wins over `seed`. Same seed, same output.
      body_only: skip the hand stage (the clip has no real finger motion).
      fps: the clip's frame rate, passed to guidance terms.
      callback: progress, called as callback(done, total) after each denoising step.
    Returns:
      (S, N, J, 3) float32 world joints [m] of the sampled reactors.
    """
    actor_w = check_actor(actor_w, model)
    N, W = actor_w.shape[0], model.window
    if edit is not None and edit.reactor_w.shape != actor_w.shape:
        raise InputError(f"edit reactor must have the actor's shape {actor_w.shape}, got {edit.reactor_w.shape}")
    overlap = config.overlap_for(W)
    starts = window_plan(N, W, overlap)
    for term in guidance:  # statistics of an earlier run do not carry over
        if callable(getattr(term, "reset", None)):
            term.reset()
    was_training = model.training
    model.eval()
    try:
        return _synthesize(actor_w, model, config, starts, overlap, guidance, edit, seed, generator, body_only, fps,
                           callback)
    finally:
        model.train(was_training)


def _synthesize(actor_w, model: ReMoS, config: SampleConfig, starts: list[int], overlap: int, guidance, edit, seed,
                generator, body_only: bool, fps: float, callback) -> np.ndarray:
    sk = model.skeleton
    N, J, _ = actor_w.shape
    W, S = model.window, config.samples
    device = model.mean.device
    mcfg = model.config
    if generator is None:
        generator = torch.Generator(device=device)
        generator.manual_seed(0 if seed is None else int(seed))
    schedule = NoiseSchedule.from_config(mcfg)
    sconf = config.sampler_config()
    n_steps = len(timesteps(schedule, sconf)) if mcfg.diffusion else 1
    # Each window in its own normalized frame, as in training; the state between windows is the reactor
    # in the world frame (chained: carried into the next window's frame as known keyframes; fused: the
    # average the windows go on from at every step).
    actor_t = torch.as_tensor(actor_w, device=device)
    frames = [normalize(actor_t[s : s + W], None, sk, face=mcfg.face_actor, window_frame=mcfg.window_frame)
              for s in starts]
    reactor_w = torch.zeros(S, N, J, 3, device=device)  # world [m], filled window by window
    edit_w = edit_m = None
    if edit is not None:
        edit_w = torch.as_tensor(edit.reactor_w, device=device)
        edit_m = torch.as_tensor(edit.mask, device=device)[..., None]  # (N, J, 1)

    do_hands = model.has_hands and mcfg.cascade and not body_only
    stages = 2 if do_hands else 1
    total = stages * len(starts) * n_steps
    done = [0]

    def step_cb(i: int, n: int) -> None:
        done[0] += 1
        if callback is not None:
            callback(done[0], total)

    def in_frame(k: int) -> Tensor:
        """(S, W, J, 3) the reactor so far in window k's normalized frame [m]."""
        s = starts[k]
        return to_normalized(reactor_w[:, s : s + W], frames[k], sk)

    def write(k: int, part, x_part: Tensor) -> None:
        """Window k's (S, W, J_part, 3) normalized joints of `part` into the world-frame reactor."""
        s, f = starts[k], frames[k]
        x = in_frame(k)
        x[..., part, :] = x_part
        reactor_w[:, s : s + W] = denormalize(x, f.root_w[None].expand(S, W, 3), sk, f.yaw)

    def edit_known(k: int, part, stage: str, num_j: int) -> Known | None:
        """The user's known values (App. D.4) inside window k, standardized in its frame."""
        if edit_w is None:
            return None
        sl = slice(starts[k], starts[k] + W)
        km = edit_m[sl][:, part].expand(W, num_j, 1)[None].expand(S, W, num_j, 1)
        if not bool(km.any()):
            return None
        kz = model.standardize(to_normalized(edit_w[sl], frames[k], sk)[:, part], stage)
        return Known(kz[None].expand(S, W, num_j, 3), km)

    def window_hooks(k: int, part, terms, make_hook) -> tuple:
        if not terms:
            return ()
        f = frames[k]
        ctx = GuidanceContext(actor=f.actor[None].expand(S, W, J, 3), root_w=f.root_w[None].expand(S, W, 3),
                              skeleton=sk, start=starts[k], fps=fps, yaw=f.yaw)
        return (_guidance_hook(model, part, terms, ctx) if make_hook is None else make_hook(ctx, k),)

    def denoise(denoiser, shape, hooks, known, cb) -> Tensor:
        if mcfg.diffusion:
            return sample(denoiser, shape, schedule, sconf, generator=generator, hooks=hooks, known=known,
                          device=device, callback=cb)
        z0 = regress(denoiser, shape, hooks=hooks, known=known, device=device)
        cb(1, 1)
        return z0

    def run_chained(part, stage: str, make_denoiser, terms, make_hook=None) -> None:
        num_j = J if stage == "all" else len(part)
        filled = torch.zeros(N, dtype=torch.bool, device=device)
        for k, s in enumerate(starts):
            sl = slice(s, s + W)
            known = None
            if bool(filled[sl].any()):
                mask = filled[sl].clone()[None, :, None, None].expand(S, W, num_j, 1)
                known = Known(model.standardize(in_frame(k)[..., part, :], stage), mask)
            known = combine(known, edit_known(k, part, stage, num_j))
            hooks = window_hooks(k, part, terms, make_hook)
            z0 = denoise(make_denoiser([k]), (S, W, num_j, 3), hooks, known, step_cb)
            write(k, part, model.destandardize(z0, stage))
            filled[sl] = True

    def run_fused(part, stage: str, make_denoiser, terms, make_hook=None) -> None:
        """All K windows as one batch (K*S, W, ...), window-major, through one network call per step; each
        X^(0) estimate is guided per window, then replaced by the weighted world-frame average of the windows
        covering each frame."""
        K, num_j = len(starts), (J if stage == "all" else len(part))
        denoiser = make_denoiser(range(K))
        hooks = [window_hooks(k, part, terms, make_hook) for k in range(K)]
        edits = [edit_known(k, part, stage, num_j) for k in range(K)]
        known = None
        if any(e is not None for e in edits):
            vals = torch.zeros(K, S, W, num_j, 3, device=device)
            mask = torch.zeros(K, S, W, num_j, 1, dtype=torch.bool, device=device)
            for k, e in enumerate(edits):
                if e is not None:
                    vals[k], mask[k] = e.values, e.mask
            known = Known(vals.flatten(0, 1), mask.flatten(0, 1))
        weight = fade_weights(W, overlap, device=device)  # (W,)

        observers = [g for g in terms if callable(getattr(g, "observe", None))]

        def average(parts: list[Tensor]) -> None:
            """The windows' estimates into `reactor_w`, weighted and averaged in the world frame."""
            total = torch.zeros_like(reactor_w)
            wsum = torch.zeros(N, device=device)
            for k, s in enumerate(starts):
                write(k, part, model.destandardize(parts[k], stage))
                total[:, s : s + W] += weight[:, None, None] * reactor_w[:, s : s + W]
                wsum[s : s + W] += weight
            reactor_w.copy_(total / wsum[:, None, None])  # the windows cover every frame

        def fuse(z0: Tensor, t: Tensor) -> Tensor:
            parts = list(z0.split(S))
            if observers:  # the whole clip's estimate before this step's guidance
                average(parts)
                clip = ClipEstimate(reactor_w=reactor_w.clone(), actor_w=actor_t, skeleton=sk, fps=fps,
                                    t=int(t.max()), stage=stage)
                for g in observers:
                    g.observe(clip)
            for k in range(K):
                parts[k] = apply_hooks(parts[k], t[k * S : (k + 1) * S], hooks[k])
            average(parts)
            return torch.cat([model.standardize(in_frame(k)[..., part, :], stage) for k in range(K)])

        def fused_cb(i: int, n: int) -> None:
            for _ in range(K):
                step_cb(i, n)

        z0 = denoise(denoiser, (K * S, W, num_j, 3), (fuse,), known, fused_cb)
        for k, z in enumerate(z0.split(S)):  # the fused estimate (edits exact), window by window
            write(k, part, model.destandardize(z, stage))

    run_stage = run_fused if config.windows == "fuse" else run_chained

    def actor_z(k: int, part) -> Tensor:
        return model.standardize(frames[k].actor)[:, part][None].expand(S, W, -1, 3)

    def encode(stage: str, k: int, part):
        """The actor memory of window k; with the model's context (nn.context), of the frames around it too."""
        if not model.uses_context or stage == "hands":
            return model.encode_actor(stage, actor_z(k, part))
        ctx, inside = window_context(model, actor_t, starts[k], frames[k], part)
        return model.encode_actor(stage, actor_z(k, part), (ctx.expand(S, *ctx.shape), inside.expand(S, -1)))

    # A stage's denoiser over windows `ks` batched window-major ((len(ks)*S, W, ...), as the samplers pass them).
    with torch.no_grad():
        if mcfg.cascade:
            bidx, hidx = model.body_idx, model.hand_idx

            def body_den(ks):
                mem = _cat_memory([encode("body", k, bidx) for k in ks])
                return lambda zt, t: model.denoise_body(zt, t, None, memory=mem)

            run_stage(bidx, "body", body_den, guidance)
            if do_hands:
                hand_terms = [g for g in guidance if callable(getattr(g, "hand_objective", None))]

                def hand_den(ks):
                    mem = _cat_memory([encode("hands", k, hidx) for k in ks])
                    body_n = torch.cat([in_frame(k)[..., bidx, :] for k in ks])  # (S, W, J_B, 3) each: fixed
                    actor_n = torch.cat([frames[k].actor[None].expand(S, W, J, 3) for k in ks])
                    mask_a, mask_r = model.masks(actor_n, body_n)
                    cond = model.standardize(body_n, "body")
                    return lambda zt, t: model.denoise_hands(zt, t, None, cond, mask_a, mask_r, memory=mem)

                def hand_hook(ctx, k):
                    return _hand_guidance_hook(model, hand_terms, ctx, in_frame(k)[..., bidx, :])

                run_stage(hidx, "hands", hand_den, hand_terms, hand_hook)
            elif model.has_hands:  # body only: the model's mean finger pose at each wrist
                for k in range(len(starts)):
                    write(k, hidx, model.mean[hidx].expand(S, W, len(hidx), 3))
        else:

            def joint_den(ks):
                mem = _cat_memory([encode("joint", k, slice(None)) for k in ks])
                return lambda zt, t: model.denoise_joint(zt, t, None, memory=mem)

            run_stage(slice(None), "all", joint_den, guidance)
        out_w = reactor_w.cpu().numpy().astype(np.float32)
    if edit is not None:  # known values come back exactly (not up to float rounding of the transforms)
        out_w = np.where(edit.mask[None, :, :, None], edit.reactor_w[None], out_w)
    return out_w


def check_clip(clip: PairClip, model: ReMoS) -> None:
    """Raises what sampling `clip` with `model` would: a skeleton other than the checkpoint's (SkeletonError), an
    actor the model cannot read (:func:`check_actor`). Callers check before they read the actor otherwise (the
    touch and placement plans), so that the error names the cause."""
    want = model.skeleton
    if clip.skeleton.joint_names != want.joint_names or clip.skeleton.parents != want.parents:
        raise SkeletonError(
            f"the clip's skeleton {clip.skeleton.name!r} ({clip.skeleton.num_joints} joints) does not match the "
            f"checkpoint's {want.name!r} ({want.num_joints} joints)"
        )
    check_actor(clip.actor, model)


def synthesize_clip(
    clip: PairClip,
    model: ReMoS,
    config: SampleConfig = SampleConfig(),
    *,
    swap: bool = False,
    **kwargs: Any,
) -> np.ndarray:
    """:func:`synthesize` for a clip: checks its skeleton against the model's, skips the hand stage for
    body-only clips; with `swap`, the clip's reactor plays the actor (and the result is the new reactor)."""
    if swap:
        clip = swap_roles(clip)
    check_clip(clip, model)
    body_only = bool(kwargs.pop("body_only", False)) or clip.body_only
    return synthesize(clip.actor, model, config, body_only=body_only, fps=clip.fps, **kwargs)


def _cat_memory(memories: list) -> Tensor | Memory:
    """Actor memories of several windows (each a (B, ...) tensor or a :class:`Memory`) as one batch."""
    if not isinstance(memories[0], Memory):
        return torch.cat(memories)
    ctx = None if memories[0].context is None else torch.cat([m.context for m in memories])
    return Memory(torch.cat([m.window for m in memories]), ctx)


def fit_to_model(actor: PairClip, model: ReMoS) -> PairClip:
    """A body-only actor (e.g. smplh22 from a CMU BVH) brought onto a hand checkpoint's skeleton.

    On smplh52 every frame's hands are the generator's relaxed hands on the arms
    (:func:`remos_sim.synth.fingers.relaxed_fingers`: along the forearm, the palm toward the midline, as
    the training data's hands rest); on another hand skeleton the model's mean finger pose at each wrist,
    turned with the person's facing. The clip stays marked body-only.
    """
    from remos_sim.skeleton import SMPLH52
    from remos_sim.synth.fingers import relaxed_fingers

    target = model.skeleton
    if actor.skeleton.name == target.name or actor.skeleton.has_hands or not target.has_hands:
        return actor
    jb = len(target.body_indices)
    if actor.skeleton.joint_names != target.joint_names[:jb]:
        return actor  # the sampler reports the mismatch
    mean = model.mean.detach().cpu().numpy()  # (J, 3) normalized: fingers relative to the wrist
    smplh52 = target.joint_names == SMPLH52.joint_names

    def full(x):
        out = np.zeros((x.shape[0], target.num_joints, 3), np.float32)
        out[:, :jb] = x
        if smplh52:
            return relaxed_fingers(out).astype(np.float32)
        fingers = np.broadcast_to(mean[target.hand_indices], (x.shape[0], len(target.hand_indices), 3))
        if model.config.face_actor:  # the mean is in the facing frame: turn it with this person
            fingers = rotate_z(fingers, facing_yaw(x, actor.skeleton))
        out[:, target.hand_indices] = x[:, target.hand_wrist] + fingers
        return out

    return PairClip(actor=full(actor.actor), skeleton=target, fps=actor.fps, body_only=True,
                    reactor=None if actor.reactor is None else full(actor.reactor), meta=actor.meta)


def touch_plan(clip: PairClip, source: str = "predicted", *, predictor_dir=None):
    """Where a reaction to `clip`'s actor calls for touch: a
    :class:`~remos_sim.guidance.seek.TouchPlan` over the clip's frames for contact seeking, or None.

    Args:
      source: ``predicted`` (the touch predictor on the actor's motion alone; the shipped
        ``models/touch-synth`` unless `predictor_dir`), ``planned`` (the clip's own planned contacts from
        its meta_json: an oracle for synthetic clips; None where it has none) or ``none``.
    """
    from remos_sim.guidance.seek import TouchPlan

    if source not in TOUCH_SOURCES:
        raise InputError(f"touch must be one of {', '.join(TOUCH_SOURCES)}, got {source!r}")
    if source == "none":
        return None
    if source == "planned":
        if clip.meta.get("contacts") is None:
            return None
        from remos_sim.physics.fidelity import clip_planned_contacts  # in the clip's roles (a swapped clip's too)

        contacts = [dataclasses.asdict(c) for c in clip_planned_contacts(clip)]
        return TouchPlan.from_contacts(contacts, clip.num_frames)
    from remos_sim.nn.touch import default_touch_dir, load_touch

    pred = _predictor(predictor_dir or default_touch_dir(), load_touch)
    return TouchPlan.from_probabilities(pred.cfg.pairs, pred.predict(clip.actor, clip.skeleton, clip.fps),
                                        pred.cfg.threshold)


def placement_plan(clip: PairClip, source: str = "predicted", *, predictor_dir=None):
    """Where a reaction to `clip`'s actor stands: a :class:`~remos_sim.guidance.placement.PlacementPlan` over
    the clip's frames for the placement guidance, or None.

    Args:
      source: ``predicted`` (the placement predictor on the actor's motion alone; the shipped
        ``models/placement-synth`` unless `predictor_dir`), ``real`` (the clip's own reactor, within
        REAL_PLACEMENT_SPREAD: an oracle for benchmarks; None where the clip has none) or ``none``.
    """
    from remos_sim.guidance.placement import PlacementPlan
    from remos_sim.nn.placement import actor_heading, default_placement_dir, load_placement

    if source not in PLACEMENT_SOURCES:
        raise InputError(f"placement must be one of {', '.join(PLACEMENT_SOURCES)}, got {source!r}")
    if source == "none" or (source == "real" and clip.reactor is None):
        return None
    heading = actor_heading(clip.actor, clip.skeleton, clip.fps)
    if source == "real":
        return PlacementPlan(clip.reactor[:, 0, :2], heading, np.full((clip.num_frames, 2), REAL_PLACEMENT_SPREAD))
    pred = _predictor(predictor_dir or default_placement_dir(), load_placement)
    offset, spread = pred.predict(clip.actor, clip.skeleton, clip.fps)
    return PlacementPlan.from_offsets(clip.actor[:, 0], heading, offset, spread)


_PREDICTORS: dict[str, Any] = {}


def _predictor(directory, load):
    """The predictor in `directory` read by `load` (a touch or placement predictor), once per process."""
    key = str(directory)
    if key not in _PREDICTORS:
        _PREDICTORS[key] = load(key)
    return _PREDICTORS[key]
