"""``remos-sim demo -o OUT_DIR``: the default scene with the shipped checkpoint; needs no data set."""

from __future__ import annotations

import argparse

from remos_sim.cli._common import add_overwrite, add_quiet

HELP = "run the default scene (a synthetic handshake) with the shipped checkpoint"


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("-o", "--output", default="demo", metavar="OUT_DIR", help="run folder (default: demo)")
    add_overwrite(p)
    add_quiet(p)


def run(args: argparse.Namespace) -> int:
    from pathlib import Path

    from remos_sim.pipeline import run_scene
    from remos_sim.scene import Scene

    result = run_scene(Scene(name="demo", description="the default scene: a synthetic handshake"), args.output,
                       overwrite=args.overwrite,
                       log=(lambda s: None) if args.quiet else (lambda s: print(s, flush=True)))
    if not args.quiet:
        out = Path(result.out_dir)
        usd = next(out.glob("scene.usd*"), None)
        print(f"\nopen the scene: usdview {usd}   (or File > Import > USD in Blender)")
        print(f"read the report: {out / 'report.md'}")
    return 0
