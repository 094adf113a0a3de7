"""Shared fixtures: the data folder of ../shared, the real CMU pair, and the run-the-CLI helper.

The CMU pair (18_01.bvh, 19_01.bvh) is not in the repository: tests that need it read it from
``$REMOS_CMU_DIR`` or ``../shared/data/cmu_pairs`` and skip without it (under CI=true: a failure)."""

from __future__ import annotations

import os
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]
SHARED_DATA = REPO.parent / "shared" / "data"
CMU_FILES = ("18_01.bvh", "19_01.bvh")


def cmu_dir() -> Path:
    """Where the CMU pair is sought: ``$REMOS_CMU_DIR`` (as the scene ``scenes/cmu_handshake.toml``), else
    ``../shared/data/cmu_pairs``."""
    return Path(os.environ["REMOS_CMU_DIR"]) if os.environ.get("REMOS_CMU_DIR") else SHARED_DATA / "cmu_pairs"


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
def cmu_pair() -> tuple[Path, Path]:
    """The real CMU two-subject pair (18_01 actor, 19_01 reactor), as BVH paths."""
    d = cmu_dir()
    missing = [f for f in CMU_FILES if not (d / f).is_file()]
    if missing:
        why = (f"the CMU pair {' and '.join(missing)} is not in {d}: download subjects 18 and 19, trial 01 (BVH) "
               f"from mocap.cs.cmu.edu and set REMOS_CMU_DIR to their folder")
        if os.environ.get("CI") == "true":
            pytest.fail(f"CI=true but {why}")
        pytest.skip(why)
    return d / CMU_FILES[0], d / CMU_FILES[1]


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
