"""``remos-sim sample --actor PAIR.npz -o OUT.npz``: synthesize the reactor for an actor."""

from __future__ import annotations

import argparse

from remos_sim.cli._common import (
    DDIM_STEPS,
    WINDOW_MODES,
    add_guidance_arguments,
    add_overwrite,
    add_quiet,
    add_seed,
    args_record,
    contact_config,
    device,
    model_dir,
    nonneg_float,
    positive_int,
)

HELP = (
    "synthesize S reactions for the actor of a pair file with a ReMoS checkpoint (body, then hands); "
    "writes reactor_samples (S, N, J, 3) and reactor = sample 0 into a copy of the input"
)



def _names(text: str) -> list[str]:
    names = [n.strip() for n in text.split(",") if n.strip()]
    if not names:
        raise argparse.ArgumentTypeError(f"expected comma-separated joint names, got {text!r}")
    return names


def _frames(text: str) -> list[int]:
    try:
        frames = [int(n) for n in text.split(",") if n.strip()]
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected comma-separated frame numbers, got {text!r}") from None
    if not frames:
        raise argparse.ArgumentTypeError(f"expected comma-separated frame numbers, got {text!r}")
    return frames


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("--actor", required=True, metavar="PAIR.npz", help="the pair (or actor-only) file")
    p.add_argument("-o", "--output", required=True, metavar="OUT.npz", help="the motion file to write")
    p.add_argument("--checkpoint", metavar="PATH", type=model_dir, default=None,
                   help="model directory (default: the shipped models/remos-synth)")
    p.add_argument("--sampler", choices=("ddpm", "ddim"), default="ddim",
                   help="ddim: fast, --steps steps; ddpm: all T=500 steps (default ddim)")
    p.add_argument("--steps", type=positive_int, default=DDIM_STEPS, help=f"DDIM steps (default {DDIM_STEPS})")
    p.add_argument("--eta", type=nonneg_float, default=0.0, help="DDIM noise, 0 deterministic (default 0)")
    p.add_argument("--samples", type=positive_int, default=1, help="reactions per actor S (default 1)")
    add_guidance_arguments(p)
    p.add_argument("--overlap", type=positive_int, default=None,
                   help="frames each window shares with the last, for clips longer than the window (default: half "
                        "the model's window, 10 for the shipped model)")
    p.add_argument("--windows", choices=WINDOW_MODES, default=WINDOW_MODES[0],
                   help="join the windows of a longer clip: chain (each continues the last through its shared "
                        "frames as keyframes, Eq. D.2) or fuse (denoised together, averaged over the shared "
                        f"frames at every step; not in the paper) (default {WINDOW_MODES[0]})")
    p.add_argument("--control-joints", type=_names, default=None, metavar="NAMES",
                   help="pose completion (Eq. D.1): keep these joints of the input's reactor on every frame")
    p.add_argument("--keyframes", type=_frames, default=None, metavar="FRAMES",
                   help="in-betweening (Eq. D.2): keep the input's reactor at these frames (0-based)")
    p.add_argument("--swap", action="store_true", help="swap roles: the input's reactor acts, the actor is resampled")
    p.add_argument("--device", type=device, default="cpu",
                   help="torch device: cpu, cuda, cuda:N or mps, checked before any work (default cpu)")
    add_seed(p)
    add_overwrite(p)
    add_quiet(p)


def run(args: argparse.Namespace) -> int:
    import sys

    import numpy as np

    from remos_sim.errors import CheckpointError, InputError
    from remos_sim.fileio import check_output
    from remos_sim.guidance import guidance_terms
    from remos_sim.motion.augment import swap_roles
    from remos_sim.motion.clip import load_pair, save_pair
    from remos_sim.nn.checkpoint import SHIPPED_CHECKPOINT, load_model, resolve
    from remos_sim.provenance import checkpoint_digest, package_versions
    from remos_sim.sampling import (
        Edit,
        SampleConfig,
        check_clip,
        fit_to_model,
        placement_plan,
        synthesize_clip,
        touch_plan,
    )

    check_output(args.output, overwrite=args.overwrite)
    clip = load_pair(args.actor)
    if args.swap:
        clip = swap_roles(clip)
    if args.checkpoint is None and not SHIPPED_CHECKPOINT.is_dir():
        raise CheckpointError(f"the shipped checkpoint {SHIPPED_CHECKPOINT} is missing; pass --checkpoint DIR "
                              "(a model directory or a training run directory)")
    ckpt = resolve(args.checkpoint if args.checkpoint else SHIPPED_CHECKPOINT)
    model, meta = load_model(ckpt, device=args.device)
    clip = fit_to_model(clip, model)
    check_clip(clip, model)
    config = SampleConfig(sampler=args.sampler, steps=args.steps, eta=args.eta, samples=args.samples,
                          overlap=args.overlap, windows=args.windows)
    edit = None
    if args.control_joints or args.keyframes:
        if clip.reactor is None:
            raise InputError(f"{args.actor}: --control-joints and --keyframes keep the input's reactor, "
                             "but the file has none (actor only)")
        if args.control_joints:
            edit = Edit.controlled_joints(clip.reactor, clip.skeleton, args.control_joints)
        if args.keyframes:
            kf = Edit.keyframes(clip.reactor, args.keyframes)
            edit = kf if edit is None else edit | kf
    contact = contact_config(args, model.config.mask_threshold) if args.guidance in ("contact", "all") else None
    plan = touch_plan(clip, args.touch) if contact is not None else None
    placement = placement_plan(clip, args.placement)
    guidance = guidance_terms(args.guidance, mask_threshold=model.config.mask_threshold, gamma=args.gamma,
                              contact=contact, plan=plan, placement=placement,
                              placement_gamma=args.placement_gamma)
    if contact is not None:
        import dataclasses

        contact = dataclasses.asdict(contact)

    bar = None
    if not args.quiet and sys.stdout.isatty():
        from tqdm import tqdm

        bar = tqdm(desc="sample", leave=False, dynamic_ncols=True)

    def callback(done: int, total: int) -> None:
        if bar is not None:
            bar.total = total
            bar.update(done - bar.n)

    try:
        samples = synthesize_clip(clip, model, config, guidance=guidance, edit=edit, seed=args.seed,
                                  callback=callback)
    finally:
        if bar is not None:
            bar.close()
    extras = dict(clip.extras)
    if clip.reactor is not None:
        extras["reactor_reference"] = clip.reactor.astype(np.float32)
    out = clip.replace(reactor=samples[0], reactor_samples=samples, extras=extras).with_record(
        "sample",
        checkpoint=str(ckpt),
        checkpoint_sha256=checkpoint_digest(ckpt),
        versions=package_versions(),
        checkpoint_meta={k: meta[k] for k in ("steps", "run", "data") if k in meta},
        seed=args.seed,
        sampler=args.sampler,
        steps=args.steps if args.sampler == "ddim" else model.config.T,
        eta=args.eta,
        samples=args.samples,
        guidance=args.guidance,
        gamma=args.gamma,
        contact_guidance=contact,
        touch=args.touch if plan is not None else "none",
        touch_pairs=list(plan.pairs) if plan is not None else [],
        placement=args.placement if placement is not None else "none",
        placement_gamma=args.placement_gamma,
        overlap=config.overlap_for(model.window),
        windows=args.windows,
        swap=args.swap,
        control_joints=args.control_joints,
        keyframes=args.keyframes,
        args=args_record(args),
    )
    save_pair(out, args.output, overwrite=args.overwrite)
    if not args.quiet:
        print(f"wrote {args.output}: {args.samples} sample(s) of {clip.num_frames} frames "
              f"({args.sampler}, seed {args.seed})")
    return 0
