"""``remos-sim demo -o OUT_DIR``: the default scene with the shipped checkpoint; needs no data set."""

from __future__ import annotations

import argparse

from remos_sim.cli._common import add_overwrite, add_quiet, add_seed

HELP = "run the default scene (a synthetic handshake) with the shipped checkpoint"


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("-o", "--output", default="demo", metavar="OUT_DIR", help="run folder (default: demo)")
    add_seed(p)
    add_overwrite(p)
    add_quiet(p)


def run(args: argparse.Namespace) -> int:
    from pathlib import Path

    from remos_sim.pipeline import run_scene
    from remos_sim.scene import SampleSpec, Scene

    scene = Scene(name="demo", description="the default scene: a synthetic handshake",
                  sample=SampleSpec(seed=args.seed))
    result = run_scene(scene, args.output,
                       overwrite=args.overwrite,
                       log=(lambda s: None) if args.quiet else (lambda s: print(s, flush=True)))
    if not args.quiet:
        out = Path(result.out_dir)
        usd = next(out.glob("scene.usd*"), None)
        print(f"\nopen the scene: usdview {usd}   (or File > Import > USD in Blender)")
        print(f"read the report: {out / 'report.md'} (every sample; the headline figures in {out / 'summary.json'})")
    return 0
