"""``remos-sim convert ACTOR.bvh [REACTOR.bvh] -o PAIR.npz``: BVH files into a motion file."""

from __future__ import annotations

import argparse

from remos_sim.cli._common import add_overwrite, add_quiet, args_record

HELP = (
    "convert one or two synchronized BVH files (actor, reactor) into a pair file [m, Z up]; "
    "CMU BVH is mapped onto smplh52's 22 body joints"
)

# Kept in sync with remos_sim.motion.convert / units (not imported here: --help stays fast).
_UNITS = ("auto", "m", "cm", "mm", "inch", "cmu")
_SKELETONS = ("smplh52", "smplh22", "cmu31", "source")


def _fps(text: str) -> float | None:
    if text == "source":
        return None
    try:
        x = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a positive number or 'source', got {text!r}") from None
    if not x > 0 or x == float("inf"):
        raise argparse.ArgumentTypeError(f"expected a positive number or 'source', got {text!r}")
    return x


def _skip(text: str) -> int | str:
    if text == "auto":
        return text
    if not text.isdigit():
        raise argparse.ArgumentTypeError(f"expected 'auto' or a whole number >= 0, got {text!r}")
    return int(text)


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("actor", metavar="ACTOR.bvh", help="the actor's BVH file")
    p.add_argument(
        "reactor",
        metavar="REACTOR.bvh",
        nargs="?",
        help="the reactor's BVH file, synchronized with the actor's (left out: an actor-only file)",
    )
    p.add_argument("-o", "--output", required=True, metavar="PAIR.npz", help="the motion file to write")
    p.add_argument(
        "--fps",
        type=_fps,
        default=20.0,
        help="target frame rate; rotations are slerped, not frames dropped ('source' keeps the "
        "file's rate; default 20)",
    )
    p.add_argument(
        "--units",
        choices=_UNITS,
        default="auto",
        help="file units; 'cmu' is 1/0.45 inch, 'auto' picks the unit giving a 1.0-2.2 m tall person (default auto)",
    )
    p.add_argument(
        "--skip-frames",
        type=_skip,
        default="auto",
        metavar="auto|K",
        help="leading frames to drop; 'auto' drops frame 0 where it is a conversion T-pose "
        "(whole-degree angles, a jump to frame 1), as in CMU files (default auto)",
    )
    p.add_argument(
        "--end-frame",
        type=int,
        default=None,
        metavar="K",
        help="the file's frame (0-based) the clip ends before (default: the last frame)",
    )
    p.add_argument(
        "--skeleton",
        choices=_SKELETONS,
        default="smplh52",
        help="smplh52: map CMU joints onto smplh52's 22 body joints (written as smplh22); "
        "cmu31 or source: keep the BVH's own joints (default smplh52)",
    )
    p.add_argument("--up", choices=("y", "z"), default="y", help="the file's up axis (default y)")
    p.add_argument(
        "--floor",
        choices=("each", "shared", "none"),
        default="each",
        help="each: every person's lowest ankle/toe joint on z = 0; shared: one offset for both; "
        "none: keep the file's heights (default each)",
    )
    add_overwrite(p)
    add_quiet(p)


def run(args: argparse.Namespace) -> int:
    from remos_sim.fileio import check_output
    from remos_sim.motion.clip import save_pair
    from remos_sim.motion.convert import ConvertConfig, convert_bvh

    check_output(args.output, overwrite=args.overwrite)  # fail before the work, not after
    config = ConvertConfig(
        fps=args.fps,
        units=args.units,
        skip_frames=args.skip_frames,
        end_frame=args.end_frame,
        skeleton=args.skeleton,
        up=args.up,
        floor=args.floor,
    )
    clip = convert_bvh(args.actor, args.reactor, config=config, provenance_fields={"args": args_record(args)})
    save_pair(clip, args.output, overwrite=args.overwrite)
    if not args.quiet:
        rec = clip.meta["history"][-1]
        who = "actor only" if clip.actor_only else "actor and reactor"
        print(
            f"wrote {args.output}: {clip.num_frames} frames at {clip.fps:g} fps, {who}, skeleton "
            f"{clip.skeleton.name}, units {rec['units']}, skipped {rec['skip_frames']} frame(s)"
        )
    return 0
