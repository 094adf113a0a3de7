"""``remos-sim run SCENE -o OUT_DIR``: the whole pipeline of one scene (a file, or a shipped scene's name)."""

from __future__ import annotations

import argparse

from remos_sim.cli._common import add_overwrite, add_quiet

HELP = "run a scene: sample the reaction, track it, resample with contact feedback, export USD, report"


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("scene", metavar="SCENE", help="a scene file (SCENE.toml) or the name of a shipped scene: "
                   "handshake, dance, spar, push, cmu_handshake")
    p.add_argument("-o", "--output", required=True, metavar="OUT_DIR",
                   help="run folder; stages already done there are reused")
    p.add_argument("--seed", type=int, default=None,
                   help="random seed of the sampling; the same seed gives the same output (default: the scene's, 0 "
                        "where it names none)")
    add_overwrite(p)
    add_quiet(p)


def run(args: argparse.Namespace) -> int:
    import dataclasses

    from remos_sim.pipeline import run_scene
    from remos_sim.scene import find_scene, load_scene

    scene = load_scene(find_scene(args.scene))
    if args.seed is not None:
        scene = dataclasses.replace(scene, sample=dataclasses.replace(scene.sample, seed=args.seed))
    run_scene(scene, args.output, overwrite=args.overwrite,
              log=(lambda s: None) if args.quiet else (lambda s: print(s, flush=True)))
    return 0
