"""``remos-sim synth``: generate a synthetic two-person data set (train/val/test splits)."""

from __future__ import annotations

import argparse

from remos_sim.cli._common import add_overwrite, add_quiet, add_seed, args_record, progress
from remos_sim.synth.chain import CHAINS
from remos_sim.synth.families import FAMILY_MODULES

HELP = "generate a synthetic two-person interaction data set (smplh52 with fingers)"

_FAMILIES = FAMILY_MODULES


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument(
        "-o", "--output", required=True, metavar="DIR", help="output folder (gets train/, val/, test/, dataset.json)"
    )
    p.add_argument("--clips", type=int, default=100, help="number of clips in all (default 100)")
    p.add_argument("--seconds", type=float, default=4.0, help="clip length [s] (default 4)")
    p.add_argument("--fps", type=float, default=20.0, help="frame rate (default 20)")
    p.add_argument(
        "--families",
        nargs="+",
        default=None,
        metavar="FAMILY",
        help=f"interaction families to draw from, in turn (default all: {' '.join(_FAMILIES)}; "
        f"with --seconds 7.5 or more also the chained scenes that fit: {' '.join(CHAINS)}; "
        f"with --setup v4 the first seven)",
    )
    p.add_argument(
        "--setup",
        default="real",
        choices=("real", "v4"),
        help="real: both persons walk in from 1-4 m apart, interact, and stay, step back or walk off "
        "(default); v4: the generator of data/synth_v4 and models/remos-synth, bit for bit",
    )
    p.add_argument(
        "--split",
        default="all",
        choices=("all", "train", "val", "test"),
        help="all: 80%% train, 10%% val, 10%% test (default); or every clip into one split",
    )
    p.add_argument("--workers", type=int, default=2, help="processes (default 2; clips depend only on their seed)")
    p.add_argument(
        "--preview",
        metavar="PNG",
        default=None,
        help="also draw the first clip of each family as stick figures into this PNG",
    )
    add_seed(p)
    add_overwrite(p)
    add_quiet(p)


def run(args: argparse.Namespace) -> int:
    from remos_sim.errors import InputError
    from remos_sim.motion.clip import provenance
    from remos_sim.synth import SynthConfig, generate_clip, generate_dataset
    from remos_sim.synth.preview import draw_preview

    if args.workers < 1:
        raise InputError(f"--workers must be at least 1, got {args.workers}")
    config = SynthConfig(seconds=args.seconds, fps=args.fps, setup=args.setup)
    families = tuple(args.families) if args.families else config.families
    index = generate_dataset(
        args.output,
        args.clips,
        config=config,
        families=families,
        seed=args.seed,
        split=args.split,
        workers=args.workers,
        overwrite=args.overwrite,
        progress=lambda it, total: progress(it, quiet=args.quiet, total=total, desc="synth"),
        record=provenance("synth", args=args_record(args)),
    )
    if args.preview:
        draw_preview([generate_clip(f, 0, config) for f in index["families"]], args.preview, overwrite=args.overwrite)
    counts = ", ".join(f"{k} {v}" for k, v in index["clips"].items())
    print(f"wrote {sum(index['clips'].values())} clips to {args.output} ({counts})")
    return 0
