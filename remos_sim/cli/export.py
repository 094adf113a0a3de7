"""``remos-sim export SIM.npz -o SCENE.usda|.usdc``: the tracked pair, its ghost and contacts as USD."""

from __future__ import annotations

import argparse

from remos_sim.cli._common import add_overwrite, add_quiet, args_record

HELP = "write a tracked pair (SIM.npz) to a USD scene (.usda text, .usdc binary)"


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("sim", metavar="SIM.npz", help="output of `remos-sim track`")
    p.add_argument("-o", "--output", required=True, metavar="SCENE.usda", help=".usda, .usdc or .usd file")
    p.add_argument("--stats", metavar="STATS.json", default=None,
                   help="metrics for the layer's custom data (default: STATS.json beside SIM.npz, if any)")
    p.add_argument("--display", choices=("sim", "sim_and_ghost", "ghost"), default="sim_and_ghost",
                   help="default selection of the `display` variant set (default sim_and_ghost)")
    p.add_argument("--ghost-opacity", type=float, default=0.3, help="opacity of the kinematic target (0.3)")
    p.add_argument("--force-scale", type=float, default=0.001,
                   help="contact force arrow length per newton [m/N] (default 0.001)")
    p.add_argument("--validate", action="store_true",
                   help="run OpenUSD's validators on the written scene; exit 1 where they find errors")
    add_overwrite(p)
    add_quiet(p)


def run(args: argparse.Namespace) -> int:
    import sys
    from pathlib import Path

    from remos_sim.export.simdata import load_sim
    from remos_sim.export.usd import UsdExportConfig, export_usd, validate_stage
    from remos_sim.fileio import check_output
    from remos_sim.motion.clip import provenance

    check_output(args.output, overwrite=args.overwrite)
    config = UsdExportConfig(display=args.display, ghost_opacity=args.ghost_opacity, force_scale=args.force_scale)
    scene = load_sim(args.sim, stats=args.stats)
    path = export_usd(scene, args.output, config=config, overwrite=args.overwrite,
                      record=provenance("export", args=args_record(args)))
    if args.validate:
        from pxr import Usd

        errors = validate_stage(Usd.Stage.Open(str(path)))
        for e in errors:
            sys.stderr.write(f"usd validation: {e}\n")
        if errors:
            return 1
    if not args.quiet:
        print(f"wrote {path} ({Path(path).stat().st_size / 1e6:.2f} MB, {scene.num_frames} frames "
              f"at {scene.fps:g} fps, {len(scene.contacts)} contacts)")
    return 0
