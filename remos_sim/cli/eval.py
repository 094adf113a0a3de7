"""``remos-sim eval``: Table 2 metrics of a checkpoint (with baselines) or of pair files holding samples."""

from __future__ import annotations

import argparse
import json
from pathlib import Path

from remos_sim.cli._common import (
    DDIM_STEPS,
    WINDOW_MODES,
    add_guidance_arguments,
    add_overwrite,
    add_quiet,
    add_seed,
    model_dir,
    nonneg_float,
    positive_int,
)
from remos_sim.resources import shipped_path

HELP = "metrics (MPJPE, MPJVE, FID body/hands, Diversity, Multimodality) of a checkpoint or of pair files"

_MODELS = shipped_path("models")


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("--checkpoint", type=model_dir, default=None,
                   help=f"model checkpoint folder (default: the shipped {_MODELS / 'remos-synth'})")
    p.add_argument("--data", default=None,
                   help="data set folder with the ground truth (DIR/<split>/*.npz); needed unless --pairs files "
                        "carry their ground truth as reactor_reference (what `remos-sim sample` writes)")
    p.add_argument("--split", default="test", help="split to evaluate (default test)")
    p.add_argument("--pairs", nargs="+", default=None, metavar="PAIR",
                   help="evaluate these pair files (or folders of them) with reactor_samples instead of sampling; "
                        "the ground truth is the same-named clip in --data/--split, else the file's reactor_reference")
    p.add_argument("--real-actor", nargs="+", default=None, metavar="FILE",
                   help="the real-actor evaluation instead of a data set: a pair file, or two synchronized BVH files "
                        "(actor, reactor; converted as `remos-sim convert --fps 20` does). Each person acts in turn "
                        "after seeded rigid moves of both (a yaw and a floor shift); prints the MPJPE, the reactor's "
                        "pelvis error over the meeting and its heading toward the actor with 95 %% bootstrap "
                        "intervals over the samples, against issue 20's bar")
    p.add_argument("--samples", type=positive_int, default=None,
                   help="reactors per actor (default 5; with --real-actor: rigid moves per direction, default 3)")
    p.add_argument("--sampler", choices=("ddim", "ddpm"), default="ddim",
                   help="ddim: fast, --steps steps; ddpm: all T=500 steps (default ddim)")
    p.add_argument("--steps", type=positive_int, default=DDIM_STEPS, help=f"DDIM steps (default {DDIM_STEPS})")
    p.add_argument("--eta", type=nonneg_float, default=0.0, help="DDIM noise, 0 deterministic (default 0)")
    p.add_argument("--windows", choices=WINDOW_MODES, default=WINDOW_MODES[0],
                   help=f"how the windows of a clip are joined (see remos-sim sample; default {WINDOW_MODES[0]})")
    add_guidance_arguments(p, several=True)
    p.add_argument("--physics", action="store_true",
                   help="also track every reaction with its actor in MuJoCo and report the physical metrics "
                        "(inter-person and ground penetration, floating, skating, residual force and torque, "
                        "tracking error) and the contact fidelity (recall and precision of the planned contacts), "
                        "tracked contact-aware on the --touch plan, as `remos-sim run` tracks (--touch none: plain)")
    p.add_argument("--physics-hands", action="store_true",
                   help="with --physics: track on humanoids with fingers where the clips have them (a grasp needs "
                        "them; default: the body humanoids, whose hand is one capsule)")
    p.add_argument("--max-clips", type=positive_int, default=None,
                   help="evaluate N clips evenly spread over the split (it is sorted by name, so by family)")
    p.add_argument("--features", type=model_dir, default=None,
                   help=f"feature extractor folder for FID/Div (default {_MODELS / 'features-synth'})")
    p.add_argument("--no-features", action="store_true", help="skip FID, Diversity and Multimodality")
    p.add_argument("--no-baselines", action="store_true", help="no mean-pose and mirrored-actor rows")
    p.add_argument("--name", default=None, help="the row label of the evaluated method")
    p.add_argument("--ray", action="store_true",
                   help="sample each clip of a checkpoint evaluation as a Ray task (a local Ray without --address)")
    p.add_argument("--address", help="with --ray: the Ray cluster to join (auto, HOST:6379, ray://HOST:10001)")
    p.add_argument("-o", "--output", default=None, metavar="RESULTS.json", help="write the results as JSON")
    add_seed(p)
    add_overwrite(p)
    add_quiet(p)


def _pair_files(items: list[str]) -> list[Path]:
    from remos_sim.errors import InputError

    files: list[Path] = []
    for it in items:
        p = Path(it)
        if p.is_dir():
            found = sorted(p.glob("*.npz"))
            if not found:
                raise InputError(f"{p}: no .npz pair files")
            files += found
        elif p.is_file():
            files.append(p)
        else:
            raise InputError(f"{p}: no such file or folder")
    return files


def _reaction_physics(hands: bool = False, touch: str = "predicted"):
    """physics(clip, reactor): the physical metrics and the contact fidelity of one reaction to `clip`'s
    actor (ground measures on the true reactor's soles; reference contacts found once per clip; `hands`:
    tracked with fingers), tracked contact-aware on the touch plan `touch` names (sampling.touch_plan: the
    plan contact seeking samples with, found once per clip), as the pipeline tracks; every row of the
    table (the ground truth and the baselines too) is tracked so."""
    from remos_sim.physics.plausibility import reaction_report, reference_contacts
    from remos_sim.sampling import touch_plan

    # id(clip) -> (clip, its reference contacts, its touch plan); the clip kept so that its id stays
    refs: dict[int, tuple] = {}

    def physics(clip, reactor):
        if id(clip) not in refs:
            refs[id(clip)] = (clip, reference_contacts(clip, hands=hands), touch_plan(clip, touch))
        _, planned, plan = refs[id(clip)]
        return reaction_report(clip.actor, reactor, clip.skeleton, clip.fps, soles_from=clip.reactor,
                               planned=planned, hands=hands, touch=plan)

    return physics


def run(args: argparse.Namespace) -> int:
    from remos_sim.cli._common import args_record, progress
    from remos_sim.errors import InputError
    from remos_sim.eval.evaluate import EvalConfig, evaluate_checkpoint, evaluate_pairs
    from remos_sim.eval.features import load_extractor
    from remos_sim.eval.table import text_table
    from remos_sim.fileio import check_output, write_text_atomic
    from remos_sim.motion.clip import load_pair
    from remos_sim.motion.dataset import list_split, spread

    if args.output is not None:
        check_output(args.output, overwrite=args.overwrite)
    if args.real_actor:
        return _real_actor(args)
    cfg = EvalConfig(samples=args.samples or 5, sampler=args.sampler, steps=args.steps, eta=args.eta,
                     windows=args.windows, guidance=args.guidance[0], touch=args.touch, placement=args.placement,
                     placement_gamma=args.placement_gamma, gamma=args.gamma, max_clips=args.max_clips, seed=args.seed,
                     baselines=not args.no_baselines)
    if args.physics_hands and not args.physics:
        raise InputError("--physics-hands chooses the humanoids of --physics; add --physics or leave it out")
    physics = _reaction_physics(args.physics_hands, args.touch) if args.physics else None
    if args.data is None and not args.pairs:
        raise InputError("evaluating a checkpoint needs --data DIR with the ground-truth clips")
    if args.address is not None and not args.ray:
        raise InputError("--address names the Ray cluster of --ray; add --ray or leave --address out")
    if args.ray and args.pairs:
        raise InputError("--ray fans out the sampling of a checkpoint; --pairs files are already sampled")
    ref_files = list_split(args.data, args.split) if args.data is not None else []
    extractor = None if args.no_features else load_extractor(args.features or _MODELS / "features-synth")

    if args.pairs:
        by_name = {p.name: p for p in ref_files}
        pairs, refs = [], []
        for f in spread(_pair_files(args.pairs), cfg.max_clips):
            pair = load_pair(f)
            if f.name in by_name:
                ref = load_pair(by_name[f.name])
            elif "reactor_reference" in pair.extras:
                ref = pair.replace(reactor=pair.extras["reactor_reference"], reactor_samples=None)
            else:
                where = f" nor a clip named {f.name} in {args.data}/{args.split}" if args.data else ""
                raise InputError(f"{f}: no ground truth: the file has no reactor_reference{where}")
            pairs.append(pair)
            refs.append(ref)
        results = evaluate_pairs(pairs, refs, extractor, cfg, name=args.name or "samples", physics=physics)
        checkpoint = None
    else:
        from remos_sim.nn import load_model

        checkpoint = Path(args.checkpoint) if args.checkpoint else _MODELS / "remos-synth"
        model, meta = load_model(checkpoint)
        if any(g in ("contact", "all") for g in args.guidance):
            import dataclasses

            from remos_sim.cli._common import contact_config

            cfg = dataclasses.replace(cfg, contact=contact_config(args, model.config.mask_threshold))
        clips = [load_pair(p) for p in spread(ref_files, cfg.max_clips)]
        means = None
        if cfg.baselines:  # the fair baselines' statistics, from (a sample of) the training split
            from remos_sim.eval.baselines import training_means

            try:
                means = training_means([load_pair(p) for p in list_split(args.data, "train")[::10]])
            except InputError:
                means = None
        kw = {}
        if args.ray:
            from functools import partial

            from remos_sim.distributed.ray_jobs import RayConfig, model_samples_ray

            kw["sampler"] = partial(model_samples_ray, config=RayConfig(address=args.address))
        bar = iter(progress(range(len(clips) * len(args.guidance)), quiet=args.quiet,
                            total=len(clips) * len(args.guidance), desc="eval"))
        results = evaluate_checkpoint(model, clips, extractor, cfg, name=args.name or "ReMoS",
                                      callback=lambda i, n: next(bar, None), means=means, guidances=args.guidance,
                                      physics=physics, **kw)
    results["checkpoint"] = None if checkpoint is None else str(checkpoint)
    results["data"] = str(args.data)
    results["split"] = args.split
    results["features"] = None if extractor is None else str(args.features or _MODELS / "features-synth")
    results["args"] = args_record(args)
    print(text_table(results))
    if args.output is not None:
        write_text_atomic(args.output, json.dumps(results, indent=2) + "\n", overwrite=args.overwrite)
        if not args.quiet:
            print(f"wrote {args.output}")
    return 0


def _real_actor(args: argparse.Namespace) -> int:
    """``eval --real-actor``: remos_sim.eval.real_actor on the given pair, one table per --guidance."""
    import dataclasses
    import sys

    from remos_sim.cli._common import args_record, contact_config
    from remos_sim.errors import InputError
    from remos_sim.eval.evaluate import EvalConfig
    from remos_sim.eval.real_actor import (
        RealActorBar,
        RealActorConfig,
        evaluate_real_actor,
        load_real_pair,
        markdown_report,
        model_sampler,
    )
    from remos_sim.fileio import write_text_atomic
    from remos_sim.nn import load_model

    given = [f"--{k}" for k in ("data", "pairs", "physics", "physics_hands", "ray", "max_clips") if getattr(args, k)]
    if given:
        raise InputError(f"--real-actor evaluates its own pair; leave out {', '.join(given).replace('_', '-')}")
    clip = load_real_pair(args.real_actor)
    checkpoint = Path(args.checkpoint) if args.checkpoint else _MODELS / "remos-synth"
    model, _ = load_model(checkpoint)
    samplers = {}
    for g in args.guidance:
        contact = contact_config(args, model.config.mask_threshold) if g in ("contact", "all") else None
        cfg = EvalConfig(samples=1, sampler=args.sampler, steps=args.steps, eta=args.eta, windows=args.windows,
                         guidance=g, touch=args.touch, placement=args.placement,
                         placement_gamma=args.placement_gamma, gamma=args.gamma, contact=contact,
                         seed=args.seed,
                         baselines=False)
        samplers[f"guidance {g}"] = model_sampler(model, cfg)
    config = RealActorConfig(samples=args.samples or 3, seed=args.seed)
    bar = RealActorBar()

    def progress(label: str, d: str, s: dict) -> None:
        if not args.quiet:
            print(f"{label}, {d} acts: MPJPE {s['mpjpe_mm']['mean']:.0f} mm", file=sys.stderr)

    result = evaluate_real_actor(clip, samplers, config, bar=bar, progress=progress)
    print(markdown_report(result["results"]))
    if args.output is not None:
        result.update(checkpoint=str(args.checkpoint or "models/remos-synth"), real_actor=list(args.real_actor),
                      config=dataclasses.asdict(config), bar=dataclasses.asdict(bar), args=args_record(args))
        write_text_atomic(args.output, json.dumps(result, indent=2) + "\n", overwrite=args.overwrite)
        if not args.quiet:
            print(f"wrote {args.output}")
    return 0
