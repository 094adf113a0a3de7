"""The README's first session runs as pasted: its commands, in order, in a fresh folder (tiny inputs)."""

from __future__ import annotations

import os
import re
import shlex
import subprocess
import sys
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]
MARKER = "<!-- readme-tour"


def tour_commands(readme: str) -> list[str]:
    """The commands of the fenced block after the tour marker, comments and blank lines left out."""
    start = readme.index(MARKER)
    block = re.search(r"```[a-z]*\n(.*?)```", readme[start:], re.S)
    assert block, "no fenced block after the tour marker"
    lines = [ln.split("  #")[0].strip() for ln in block.group(1).splitlines()]
    return [ln for ln in lines if ln and not ln.startswith("#")]


def test_the_tour_block_is_found_and_writes_distinct_outputs():
    cmds = tour_commands((REPO / "README.md").read_text())
    assert len(cmds) >= 6 and all(c.startswith("remos-sim ") for c in cmds)
    outs = [shlex.split(c)[shlex.split(c).index("-o") + 1] for c in cmds if " -o " in c]
    assert len(outs) == len(set(outs)), outs  # pasted in order, no command overwrites another's output


@pytest.mark.slow
def test_readme_tour_runs_in_order_in_a_fresh_folder(tmp_path):
    pytest.importorskip("mujoco")
    env = {**os.environ, "PYTHONPATH": str(REPO), "OMP_NUM_THREADS": "1", "MUJOCO_GL": "egl"}
    for cmd in tour_commands((REPO / "README.md").read_text()):
        argv = [sys.executable, "-m", "remos_sim.cli", *shlex.split(cmd)[1:]]
        if argv[3] == "render":
            from remos_sim.export.render import RenderUnavailableError, egl_context

            try:
                egl_context(16, 16).free()
            except RenderUnavailableError:
                continue  # no EGL on this machine: the README says render needs it
        res = subprocess.run(argv, cwd=tmp_path, env=env, capture_output=True, text=True, timeout=300)
        assert res.returncode == 0, f"{cmd}\n{res.stderr[-2000:]}"
        assert "wrote " in res.stdout, f"{cmd} printed no 'wrote' line:\n{res.stdout}"
