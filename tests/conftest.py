"""Shared fixtures: the data folder of ../shared, and the run-the-CLI helper."""

from __future__ import annotations

import os
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]
SHARED_DATA = REPO.parent / "shared" / "data"


@pytest.fixture(autouse=True)
def _one_torch_thread():
    """One torch thread per test: on the 2-core CI machine, two threads under contention run many times slower."""
    import torch

    n = torch.get_num_threads()
    torch.set_num_threads(1)
    yield
    torch.set_num_threads(n)


@pytest.fixture(scope="session")
def shared_data() -> Path:
    """``../shared/data``; tests that need it skip where it is missing, except under CI (a failure)."""
    if not SHARED_DATA.is_dir():
        if os.environ.get("CI") == "true":
            pytest.fail(f"CI=true but the shared data folder {SHARED_DATA} is missing")
        pytest.skip(f"shared data folder {SHARED_DATA} not found")
    return SHARED_DATA


@pytest.fixture(scope="session")
def cmu_pair(shared_data: Path) -> tuple[Path, Path]:
    """The real CMU two-subject pair (18_01 actor, 19_01 reactor), as BVH paths."""
    d = shared_data / "cmu_pairs"
    return d / "18_01.bvh", d / "19_01.bvh"


@pytest.fixture
def cli(capsys):
    """Runs ``remos-sim`` in-process; returns (exit code, stdout, stderr)."""
    from remos_sim.cli import main

    def run(*argv: str) -> tuple[int, str, str]:
        try:
            code = main([str(a) for a in argv])
        except SystemExit as e:  # argparse: --help, bad arguments
            code = int(e.code or 0)
        out = capsys.readouterr()
        return code, out.out, out.err

    return run
