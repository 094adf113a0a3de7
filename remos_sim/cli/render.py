"""``remos-sim render SIM.npz -o PREVIEW.mp4``: an offscreen MuJoCo preview and a contact sheet."""

from __future__ import annotations

import argparse

from remos_sim.cli._common import add_overwrite, add_quiet

HELP = "render a tracked pair (SIM.npz) to an MP4 preview and a PNG contact sheet (EGL, no display needed)"


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("sim", metavar="SIM.npz", help="output of `remos-sim track`")
    p.add_argument("-o", "--output", required=True, metavar="PREVIEW.mp4", help="the video (.mp4)")
    p.add_argument("--sheet", metavar="SHEET.png", default=None,
                   help="contact sheet of key frames (default: the video's name with .png)")
    p.add_argument("--no-sheet", action="store_true", help="write no contact sheet")
    p.add_argument("--width", type=int, default=640, help="video width [px], a multiple of 8 (640)")
    p.add_argument("--height", type=int, default=360, help="video height [px], a multiple of 8 (360)")
    p.add_argument("--sheet-frames", type=int, default=8, help="key frames on the contact sheet (8)")
    p.add_argument("--ghost", action="store_true", help="add the kinematic target, translucent (slower)")
    p.add_argument("--shadows", action="store_true", help="shadows and reflections (slower)")
    p.add_argument("--antialias", action="store_true", help="4x multisampling (slower)")
    p.add_argument("--force-scale", type=float, default=0.001, help="contact arrow length per newton [m/N]")
    add_overwrite(p)
    add_quiet(p)


def run(args: argparse.Namespace) -> int:
    import os
    from pathlib import Path

    os.environ.setdefault("MUJOCO_GL", "egl")  # before mujoco is first imported in this process

    from remos_sim.cli._common import progress
    from remos_sim.export.render import RenderConfig, render_preview
    from remos_sim.export.simdata import load_sim
    from remos_sim.fileio import check_output

    sheet = None if args.no_sheet else (args.sheet or str(Path(args.output).with_suffix(".png")))
    check_output(args.output, overwrite=args.overwrite)
    if sheet is not None:
        check_output(sheet, overwrite=args.overwrite)
    config = RenderConfig(width=args.width, height=args.height, ghost=args.ghost, shadows=args.shadows,
                          antialias=args.antialias, force_scale=args.force_scale, sheet_frames=args.sheet_frames)
    scene = load_sim(args.sim)
    result = render_preview(scene, args.output, sheet=sheet, config=config, overwrite=args.overwrite,
                            progress=lambda it: progress(it, quiet=args.quiet, total=scene.num_frames,
                                                         desc="render"))
    if not args.quiet:
        extra = f" and {result.sheet}" if result.sheet else ""
        print(f"wrote {result.video}{extra}: {result.frames} frames in {result.seconds:.1f} s "
              f"({result.frames_per_second:.1f} frames/s; video at {scene.fps:g} fps)")
    return 0
