"""``remos-sim synth-preview``: a few frames of each family as stick figures in one PNG."""

from __future__ import annotations

import argparse

from remos_sim.cli._common import add_overwrite, add_quiet, add_seed

NAME = "synth-preview"
HELP = "draw a few frames of generated clips of each family as stick figures into a PNG"


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("-o", "--output", required=True, metavar="PNG", help="the image to write")
    p.add_argument(
        "--families",
        nargs="+",
        default=None,
        metavar="FAMILY",
        help="families or chained scenes (a+b) to draw (default every family, and the chains that fit into "
        "--seconds: 7.5-8 s)",
    )
    p.add_argument("--per-family", type=int, default=1, help="clips per family (default 1)")
    p.add_argument("--frames", type=int, default=6, help="frames per clip (default 6)")
    p.add_argument("--seconds", type=float, default=4.0, help="clip length [s] (default 4)")
    p.add_argument("--fps", type=float, default=20.0, help="frame rate (default 20)")
    add_seed(p)
    add_overwrite(p)
    add_quiet(p)


def run(args: argparse.Namespace) -> int:
    from remos_sim.errors import InputError
    from remos_sim.synth import SynthConfig, check_families, generate_clip
    from remos_sim.synth.preview import draw_preview

    if not 1 <= args.per_family <= 20 or not 1 <= args.frames <= 20:
        raise InputError(f"--per-family and --frames must be in 1..20, got {args.per_family} and {args.frames}")
    if not str(args.output).lower().endswith(".png"):
        raise InputError(f"the output must be a .png file, got {args.output}")
    config = SynthConfig(seconds=args.seconds, fps=args.fps)
    families = check_families(args.families) if args.families else config.families
    clips = [generate_clip(f, args.seed + i, config) for f in families for i in range(args.per_family)]
    draw_preview(clips, args.output, frames_per_clip=args.frames, overwrite=args.overwrite)
    if not args.quiet:
        print(f"wrote {args.output} ({len(clips)} clips)")
    return 0
