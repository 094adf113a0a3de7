"""``remos-sim report RUN_DIR``: a Markdown or HTML report of one or more tracked runs, with plots."""

from __future__ import annotations

import argparse

from remos_sim.cli._common import add_overwrite, add_quiet

HELP = "write a report (Markdown or HTML, PNG plots) of the tracked runs in RUN_DIR"


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("run_dir", metavar="RUN_DIR", help="folder with SIM.npz files (e.g. unguided/, guided/)")
    p.add_argument("-o", "--output", default=None, metavar="REPORT.md",
                   help="report file, .md or .html (default RUN_DIR/report.md); Markdown links its figures in "
                        "<name>_figures/ beside it, HTML embeds them")
    add_overwrite(p)
    add_quiet(p)


def run(args: argparse.Namespace) -> int:
    import matplotlib

    matplotlib.use("Agg")
    from remos_sim.export.report import write_report

    rep = write_report(args.run_dir, output=args.output, overwrite=args.overwrite)
    if not args.quiet:
        figs = (f"{len(rep.figures)} figures in {rep.figures['series'].parent}" if rep.figures
                else "figures embedded")
        runs = ", ".join(f"{k}: {s.samples} sample(s)" for k, s in rep.summaries.items())
        print(f"wrote {rep.path} ({runs}; {figs})")
    return 0
