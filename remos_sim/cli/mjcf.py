"""remos-sim mjcf: (re)generate the shipped humanoid MJCF files of mjcf/."""

from __future__ import annotations

import argparse

from remos_sim.cli._common import add_overwrite, add_quiet

HELP = "write the canonical humanoid MJCF files (smplh52, smplh22, the default pair scene)"


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("-o", "--output", default="mjcf", help="folder to write into (default mjcf/)")
    add_overwrite(p)
    add_quiet(p)


def run(args: argparse.Namespace) -> int:
    from pathlib import Path

    from remos_sim.fileio import check_output
    from remos_sim.physics.mjcf import DEFAULT_FILES, write_default_mjcf

    for name in DEFAULT_FILES:
        check_output(Path(args.output) / name, overwrite=args.overwrite)
    for path in write_default_mjcf(args.output, overwrite=args.overwrite):
        if not args.quiet:
            print(f"wrote {path}")
    return 0
