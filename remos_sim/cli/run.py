"""``remos-sim run SCENE.toml -o OUT_DIR``: the whole pipeline of one scene."""

from __future__ import annotations

import argparse

from remos_sim.cli._common import add_overwrite, add_quiet

HELP = "run a scene: sample the reaction, track it, resample with contact feedback, export USD, report"


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("scene", metavar="SCENE.toml", help="scene file (see scenes/)")
    p.add_argument("-o", "--output", required=True, metavar="OUT_DIR",
                   help="run folder; stages already done there are reused")
    add_overwrite(p)
    add_quiet(p)


def run(args: argparse.Namespace) -> int:
    from remos_sim.pipeline import run_scene
    from remos_sim.scene import load_scene

    run_scene(load_scene(args.scene), args.output, overwrite=args.overwrite,
              log=(lambda s: None) if args.quiet else (lambda s: print(s, flush=True)))
    return 0
