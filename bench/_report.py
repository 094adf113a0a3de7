"""What the bench scripts share: the command line they were run with, and writing PREFIX.md and PREFIX.json."""

from __future__ import annotations

import json
import sys
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))

from remos_sim.fileio import check_output, write_text_atomic  # noqa: E402

QUIET_FLAGS = ("--overwrite", "-q", "--quiet")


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
