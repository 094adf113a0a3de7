"""What the bench scripts share: their output arguments, the command line they were run with, finding a checkpoint
folder, and writing PREFIX.md and PREFIX.json."""

from __future__ import annotations

import json
import sys
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))

from remos_sim.errors import RemosError  # noqa: E402
from remos_sim.fileio import check_output, write_text_atomic  # noqa: E402

QUIET_FLAGS = ("--overwrite", "-q", "--quiet")


def add_report_arguments(ap, default_prefix: str) -> None:
    """``--out PREFIX`` (default `default_prefix`), ``--overwrite`` and ``-q/--quiet`` on the parser `ap`."""
    ap.add_argument("--out", default=default_prefix, metavar="PREFIX",
                    help=f"writes PREFIX.md and PREFIX.json (default {default_prefix})")
    ap.add_argument("--overwrite", action="store_true", help="replace existing output files")
    ap.add_argument("-q", "--quiet", action="store_true")


def checkpoint_dir(name: str) -> Path:
    """The model folder `name` names: as given, else relative to the repository (RemosError where neither is)."""
    where = Path(name) if Path(name).is_dir() else REPO / name
    if not where.is_dir():
        raise RemosError(f"--checkpoint {name}: no such folder")
    return where


def command_line(script: str, argv: list[str] | None) -> str:
    """``python bench/SCRIPT ARGS`` as run (the flags that change no result left out), for the report."""
    shown = [a for a in (argv if argv is not None else sys.argv[1:]) if a not in QUIET_FLAGS]
    return f"python bench/{script} {' '.join(shown)}".strip()


def check_report(prefix: str, *, overwrite: bool) -> None:
    """Refuses (RemosError) before any work where PREFIX.md or PREFIX.json may not be written."""
    for p in (Path(f"{prefix}.md"), Path(f"{prefix}.json")):
        check_output(p, overwrite=overwrite)


def write_report(prefix: str, result: dict, text: str, *, overwrite: bool, quiet: bool) -> None:
    """PREFIX.json (`result`) and PREFIX.md (`text`), each written whole or not at all; the text printed."""
    md, js = Path(f"{prefix}.md"), Path(f"{prefix}.json")
    write_text_atomic(js, json.dumps(result, indent=1) + "\n", overwrite=overwrite)
    write_text_atomic(md, text.rstrip("\n") + "\n", overwrite=overwrite)
    if not quiet:
        print(text)
        print(f"wrote {md} and {js}")
