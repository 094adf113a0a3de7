"""The repository's committed text names no absolute path of the machine that made it.

Model cards, results, benchmark records and docs are read on other machines: a command or a data path
there must be repository-relative (``data/synth_v4``, ``runs/...``, ``models/remos-synth``).
"""

from __future__ import annotations

import re
import shutil
import subprocess
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]
# an absolute path under a machine's working, temporary or home folders (not a URL's path: no "//" before it)
MACHINE_PATH = re.compile(r"(?<![\w/.:-])/(?:work|tmp|home|root|Users|scratch|mnt)/[\w.-]+")
ALLOWED = {"tests/test_repository.py"}  # this file names the patterns


def _committed_text_files() -> list[Path]:
    if shutil.which("git") is None or not (REPO / ".git").exists():
        pytest.skip("not a git checkout: the committed files are unknown")
    out = subprocess.run(["git", "-C", str(REPO), "ls-files", "-z"], capture_output=True, check=True).stdout
    files = []
    for name in out.decode().split("\0"):
        p = REPO / name
        if not name or name in ALLOWED or not p.is_file():
            continue
        head = p.read_bytes()[:8192]
        if b"\0" not in head:  # text, not safetensors or images
            files.append(p)
    return files


def test_no_machine_paths_in_committed_files():
    hits = []
    for p in _committed_text_files():
        for i, line in enumerate(p.read_text(errors="replace").splitlines(), 1):
            for m in MACHINE_PATH.finditer(line):
                hits.append(f"{p.relative_to(REPO)}:{i}: {m.group(0)}")
    assert not hits, "absolute machine paths (use repository-relative ones):\n" + "\n".join(hits[:20])


def test_the_pattern_finds_machine_paths_and_spares_others():
    root = "/"  # the examples are put together here, so that this file names no machine folder itself
    found = [f"--data {root}work/data/synth_v4", f'"checkpoint": "{root}tmp/m1ck300"', f"`{root}home/me/x`",
             f"({root}work/main/runs/a)"]
    spared = ["https://mocap.cs.cmu.edu/tmp/x", "data/synth_v4", "runs/work/x", "../shared/data", "a/tmp/b",
              "/dev/null", "/proc/self/maps"]
    assert all(MACHINE_PATH.search(s) for s in found)
    assert not any(MACHINE_PATH.search(s) for s in spared)
