"""`single_blas_thread`: one BLAS thread inside the block for every loaded BLAS, the previous counts after it."""

from __future__ import annotations

import threading

import numpy as np
import pytest
import scipy.linalg  # noqa: F401  (scipy ships its own OpenBLAS: both must be limited)
from threadpoolctl import threadpool_info, threadpool_limits

from remos_sim.physics.blas import single_blas_thread


def _blas_threads() -> dict[str, int]:
    return {d["filepath"]: d["num_threads"] for d in threadpool_info() if d["user_api"] == "blas"}


@pytest.fixture
def two_threads():
    """Every BLAS at 2 threads before the test (restored after), so that a limit to 1 shows."""
    with threadpool_limits(limits=2, user_api="blas"):
        yield _blas_threads()


def test_one_thread_inside_the_previous_counts_after(two_threads):
    if not two_threads:
        pytest.skip("no BLAS library with a thread pool is loaded")
    with single_blas_thread() as n:
        assert n == len(two_threads)
        assert set(_blas_threads().values()) == {1}
        np.linalg.solve(np.eye(50) + 0.1, np.ones(50))  # the algebra still works
    assert _blas_threads() == two_threads


def test_nested_and_concurrent_blocks_share_one_setting(two_threads):
    if not two_threads:
        pytest.skip("no BLAS library with a thread pool is loaded")
    seen = []

    def worker():
        with single_blas_thread() as n:
            seen.append((n, set(_blas_threads().values())))

    with single_blas_thread() as n_outer:
        with single_blas_thread():
            assert set(_blas_threads().values()) == {1}
        assert set(_blas_threads().values()) == {1}  # the inner block leaves the outer one's setting
        t = threading.Thread(target=worker)
        t.start()
        t.join(10)
        assert set(_blas_threads().values()) == {1}  # the worker left first: the outer block's setting stays
    assert seen == [(n_outer, {1})]
    assert _blas_threads() == two_threads  # the last to leave restored the counts
