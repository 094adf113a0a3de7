"""The real-actor evaluation of issue 20: the CMU pair, each person as the actor in turn, rigidly moved.

    python bench/bench_real_actor.py                                   # the shipped model, guidance all, 3 samples
    python bench/bench_real_actor.py --guidance spatial --out bench/results/real_actor_spatial
    python bench/bench_real_actor.py --checkpoint models/remos-synth --checkpoint runs/next   # old and new
    python bench/bench_real_actor.py --guidance none --samples 10 --baselines data/synth_real   # with the baselines
    python bench/bench_real_actor.py --samples 10 --retrieval data/synth_real   # with nearest-neighbour reactors

Converts 18_01.bvh and 19_01.bvh (from ``--cmu-dir``: ``$REMOS_CMU_DIR``, else ../shared/data/cmu_pairs;
read at run time, never copied) as ``remos-sim convert --fps 20`` does, onto the body joints of the model's
skeleton. For each direction (A: subject 18 acts, B: subject 19 acts) and each of ``--samples`` seeded rigid
moves of both persons (a yaw about +Z and a floor translation), every ``--checkpoint`` samples the reactor
with the same move and seed and the defaults of ``remos-sim sample`` (DDIM 20 steps, eta 0, fused windows,
overlap as ``remos-sim sample``; ``--guidance`` all with the predicted touch plan and ``--placement`` predicted
unless told; ``--placement none predicted real`` adds a row each, ``real`` the oracle plan). Measured
(:mod:`remos_sim.eval.real_actor`): MPJPE over the 22 body joints and all frames [mm], the pelvis error over
the meeting frames [m], the heading error toward the actor over the meeting frames [deg] (and the real
reactor's own), each a mean with a 95 % bootstrap interval over the samples; the pooled both-direction
means against issue 20's bar. Prints a Markdown table and writes ``--out PREFIX`` .md and .json.
"""

from __future__ import annotations

import argparse
import dataclasses
import itertools
import os
import sys
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))

from _report import add_report_arguments, check_report, checkpoint_dir, command_line, write_report  # noqa: E402

from remos_sim.errors import RemosError  # noqa: E402
from remos_sim.eval.evaluate import EvalConfig  # noqa: E402
from remos_sim.eval.real_actor import (  # noqa: E402
    BOOTSTRAP_RESAMPLES,
    DIRECTIONS,
    METRICS,
    RealActorBar,
    RealActorConfig,
    evaluate_real_actor,
    load_real_pair,
    markdown_report,
    model_sampler,
)

GUIDANCE = ("none", "spatial", "all")
WHO = {"A": "A acts (18_01), B sampled", "B": "B acts (19_01), A sampled"}


def default_cmu_dir() -> Path:
    env = os.environ.get("REMOS_CMU_DIR")
    return Path(env) if env else REPO.parent / "shared" / "data" / "cmu_pairs"


def load_cmu(cmu_dir: Path):
    """The CMU pair at 20 fps on smplh22 (what ``remos-sim convert A.bvh B.bvh --fps 20`` writes)."""
    from remos_sim.errors import InputError

    files = [cmu_dir / "18_01.bvh", cmu_dir / "19_01.bvh"]
    missing = [str(f) for f in files if not f.is_file()]
    if missing:
        raise InputError(f"missing {', '.join(missing)}: download subjects 18 and 19, trial 01 (BVH) from "
                         "mocap.cs.cmu.edu and pass --cmu-dir (or set REMOS_CMU_DIR)")
    return load_real_pair(files)


def baseline_samplers(data: Path, skeleton) -> dict:
    """The fair trivial reactors of ``remos-sim eval`` (:mod:`remos_sim.eval.baselines`) as samplers, their
    statistics from every 10th training clip of `data` (as ``remos-sim eval`` takes them): the mean pose and
    the mirrored actor at the mean place. Neither uses the real reactor; both are deterministic."""
    from remos_sim.eval import baselines
    from remos_sim.motion.clip import load_pair
    from remos_sim.motion.dataset import list_split

    clips = [load_pair(p) for p in list_split(data, "train")[::10]]
    means = baselines.training_means(clips)
    train_names = clips[0].skeleton.joint_names
    pose_n = means.pose_n[[train_names.index(n) for n in skeleton.joint_names]]

    def mean_pose(pair, seed):
        return baselines.mean_pose(pair.actor, pose_n, pair.skeleton, face=True)

    def mirrored(pair, seed):
        root = baselines.place_root(pair.actor, means.place, pair.skeleton)
        return baselines.mirrored_actor(pair.actor, root, pair.skeleton)

    return {"Mean pose": mean_pose, "Mirrored actor (mean place)": mirrored}


CMU_FAMILY = "handshake"  # what the CMU pair does (walk up, shake hands), for the family-oracle retrieval
RETRIEVAL_K = 20


def retrieval_samplers(data: Path, clip) -> dict:
    """Nearest-neighbour reactors (:mod:`remos_sim.eval.retrieval`) from every training clip of `data`, both
    roles: sample i takes the reactor of the (i mod 20)-th nearest training actor (an empirical sample of the
    data's conditional), "mean" the mean of the 20 nearest (its conditional mean); "family known" searches
    only the handshakes (an oracle: the label is not the actor's). Deterministic but for the rank."""
    from remos_sim.eval.retrieval import MotionBank
    from remos_sim.motion.clip import load_pair
    from remos_sim.motion.dataset import list_split

    bank = MotionBank.from_clips((load_pair(p) for p in list_split(data, "train")), clip.skeleton,
                                 clip.num_frames)
    out = {}
    k = RETRIEVAL_K
    names = {None: (f"Nearest training reactor (one of {k})", f"Mean of the {k} nearest"),
             CMU_FAMILY: (f"Nearest {CMU_FAMILY} reactor (family known; one of {k})",
                          f"Mean of the {k} nearest {CMU_FAMILY}s (family known)")}
    for family, (one_name, mean_name) in names.items():
        def one(pair, seed, family=family):
            return bank.reactor(pair.actor, bank.nearest(pair.actor, k, family=family)[seed % k])

        def mean(pair, seed, family=family):
            return bank.reactor(pair.actor, bank.nearest(pair.actor, k, family=family))

        out[one_name], out[mean_name] = one, mean
    return out


def run(clip, checkpoints: dict[str, str], config: RealActorConfig, *, guidance: list[str], steps: int,
        placement: tuple[str, ...] = ("predicted",), placement_gamma: float = EvalConfig.placement_gamma,
        quiet: bool = False, baselines_data: Path | None = None, retrieval_data: Path | None = None,
        keyframes: tuple[int, ...] = ()) -> dict:
    """{settings, moves, results: {label: {checkpoint, guidance, directions, pooled, passes, ...}}}."""
    from remos_sim.nn.checkpoint import load_model

    samplers, runs = {}, {}
    for ckpt, path in checkpoints.items():  # label (as given) -> folder
        model, _ = load_model(path)
        for g, p in itertools.product(guidance, placement):
            label = f"`{ckpt}`, guidance `{g}`" + ("" if p == "none" else f", placement `{p}`")
            cfg = EvalConfig(samples=1, steps=steps, guidance=g, placement=p, placement_gamma=placement_gamma,
                             baselines=False)
            samplers[label] = model_sampler(model, cfg)
            runs[label] = {"checkpoint": ckpt, "guidance": g, "placement": p, "placement_gamma": placement_gamma}
            if keyframes:
                given = f"{label}, the real reactor given at frame(s) {', '.join(map(str, keyframes))}"
                samplers[given] = model_sampler(model, cfg, keyframes=keyframes)
                runs[given] = {"checkpoint": ckpt, "guidance": g, "placement": p, "keyframes": list(keyframes)}
    if baselines_data is not None:
        for label, fn in baseline_samplers(baselines_data, clip.skeleton).items():
            samplers[label] = fn
            runs[label] = {"baseline": label, "statistics": f"{baselines_data} (train split, every 10th clip)"}
    if retrieval_data is not None:
        for label, fn in retrieval_samplers(retrieval_data, clip).items():
            samplers[label] = fn
            runs[label] = {"baseline": label, "bank": f"{retrieval_data} (train split, windows every 5 frames, "
                                                      "both roles)"}

    def progress(label: str, d: str, s: dict) -> None:
        if not quiet:
            print(f"{label} {d}: " + ", ".join(f"{k} {s[k]['mean']:.3g}" for k in METRICS), file=sys.stderr)

    bar = RealActorBar()
    out = evaluate_real_actor(clip, samplers, config, bar=bar, progress=progress)
    for label, r in out["results"].items():
        r.update(runs[label])
    settings = {**dataclasses.asdict(config), "steps": steps, "sampler": "ddim", "eta": 0.0, "windows": "fuse",
                "overlap": "half the window", "touch": "predicted", "fps": clip.fps, "frames": clip.num_frames,
                "bootstrap_resamples": BOOTSTRAP_RESAMPLES, "bar": dataclasses.asdict(bar)}
    return {"settings": settings, **out}


def _frames(text: str) -> tuple[int, ...]:
    try:
        frames = tuple(sorted({int(f) for f in text.split(",")}))
    except ValueError:
        raise RemosError(f"--keyframes {text}: expected comma-separated frame numbers, e.g. 0 or 0,50") from None
    if frames[0] < 0:
        raise RemosError(f"--keyframes {text}: frames count from 0")
    return frames


def markdown(result: dict, command: str) -> str:
    st = result["settings"]
    lines = [
        "# Real actors: the CMU pair (18_01 / 19_01), rigidly moved",
        "",
        f"`{command}`",
        "",
        f"{st['frames']} frames at {st['fps']:g} fps. {st['samples']} rigid moves per direction (yaw uniform in "
        f"[-180, 180) deg about +Z through the origin, then a floor shift uniform in +-{st['max_shift_m']:g} m per "
        f"axis; seed {st['seed']}; sample i: move i and sampling seed {st['seed']} + i, the same for every "
        f"checkpoint and guidance). DDIM {st['steps']} steps, eta 0, fused windows sharing {st['overlap']}; "
        f"contact guidance (in `all`) with the predicted touch plan. Meeting: the frames whose real root gap is within "
        f"{st['margin_m']:g} m of its minimum. MPJPE over the 22 body joints and all frames; pelvis: the 3-D root "
        "distance over the meeting; heading: the angle between the sampled reactor's hip-line facing and the "
        "direction to the actor's pelvis over the meeting (the real reactor's own beside it). Each cell: the mean "
        f"over the samples [95 % bootstrap interval over them, {BOOTSTRAP_RESAMPLES} resamples]; with "
        f"{st['samples']} samples per direction the intervals are coarse. Bar (issue 20, on the pooled means): "
        f"MPJPE <= {st['bar']['mpjpe_mm']:g} mm, pelvis <= {st['bar']['pelvis_m']:g} m, heading <= "
        f"{st['bar']['heading_deg']:g} deg.",
        "",
    ]
    return "\n".join(lines) + "\n" + markdown_report(result["results"], who=WHO)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--checkpoint", action="append", default=None, metavar="DIR",
                    help="model directory; repeat to measure several side by side (default models/remos-synth)")
    ap.add_argument("--cmu-dir", type=Path, default=None,
                    help="folder of 18_01.bvh and 19_01.bvh (default $REMOS_CMU_DIR, else ../shared/data/cmu_pairs)")
    ap.add_argument("--samples", type=int, default=3, help="rigid moves (samples) per direction (default 3)")
    ap.add_argument("--directions", choices=("both", *DIRECTIONS), default="both",
                    help="A: 18_01 acts; B: 19_01 acts (default both)")
    ap.add_argument("--placement", choices=("none", "predicted", "real"), nargs="+", default=["predicted"],
                    help="placement guidance plan (several: a row each; default predicted, as remos-sim sample; "
                         "real: the real reactor's root, an oracle)")
    ap.add_argument("--placement-gamma", type=float, default=EvalConfig.placement_gamma,
                    help=f"placement guidance scale (default {EvalConfig.placement_gamma:g})")
    ap.add_argument("--guidance", choices=GUIDANCE, nargs="+", default=["all"],
                    help="as remos-sim sample; several: one table each (default all: spatial and contact guidance, "
                         "MuJoCo in the loop)")
    ap.add_argument("--steps", type=int, default=20, help="DDIM steps (default 20, as remos-sim sample)")
    ap.add_argument("--seed", type=int, default=0, help="seed of the moves and the sampling (default 0)")
    ap.add_argument("--max-shift", type=float, default=2.0, help="floor shift per axis [m] (default 2)")
    ap.add_argument("--margin", type=float, default=0.1, help="meeting: root gap within this of its minimum [m] "
                                                              "(default 0.1)")
    ap.add_argument("--baselines", type=Path, default=None, metavar="DATA",
                    help="also the fair trivial reactors (mean pose, mirrored actor at the mean place), their "
                         "statistics from DATA's training split (the model's training data)")
    ap.add_argument("--retrieval", type=Path, default=None, metavar="DATA",
                    help="also nearest-neighbour reactors from DATA's training split (what the data says of the "
                         "reactor given the actor; remos_sim.eval.retrieval), and the same among its handshakes")
    ap.add_argument("--keyframes", default=None, metavar="FRAMES",
                    help="also each model with the real reactor's pose given at these frames (in-betweening, "
                         "Eq. D.2; comma-separated, 0: where the partner starts); not the issue's protocol")
    add_report_arguments(ap, "bench/results/real_actor")
    args = ap.parse_args(argv)
    try:
        if args.steps < 1:
            raise RemosError(f"--steps must be >= 1, got {args.steps}")
        check_report(args.out, overwrite=args.overwrite)
        config = RealActorConfig(samples=args.samples, seed=args.seed, max_shift_m=args.max_shift,
                                 margin_m=args.margin,
                                 directions=DIRECTIONS if args.directions == "both" else (args.directions,))
        checkpoints = {}  # as given (the tables' label) -> the folder (else relative to the repository)
        for c in args.checkpoint or [str(Path("models") / "remos-synth")]:
            if c in checkpoints:
                raise RemosError(f"--checkpoint {c} is given twice")
            checkpoints[c] = str(checkpoint_dir(c))
        for flag, data in (("--baselines", args.baselines), ("--retrieval", args.retrieval)):
            if data is not None and not data.is_dir():
                raise RemosError(f"{flag} {data}: no such folder")
        keyframes = _frames(args.keyframes) if args.keyframes else ()
        clip = load_cmu(args.cmu_dir or default_cmu_dir())
        if any(f >= clip.num_frames for f in keyframes):
            raise RemosError(f"--keyframes {args.keyframes}: the pair has frames 0..{clip.num_frames - 1}")
        result = run(clip, checkpoints, config, guidance=args.guidance, steps=args.steps,
                     placement=tuple(args.placement), placement_gamma=args.placement_gamma, quiet=args.quiet,
                     baselines_data=args.baselines, retrieval_data=args.retrieval, keyframes=keyframes)
    except RemosError as e:
        print(f"error: {e}", file=sys.stderr)
        return 2
    text = markdown(result, command_line("bench_real_actor.py", argv))
    write_report(args.out, result, text, overwrite=args.overwrite, quiet=args.quiet)
    return 0


if __name__ == "__main__":
    sys.exit(main())
