"""One BLAS thread for the small dense algebra of retargeting and tracking.

The matrices here are small (about 100 x 150): OpenBLAS's own threads make each product several
times slower on a machine whose cores are busy (measured 10x on 2 shared cores), and they fight the
worker processes of :func:`remos_sim.physics.tracker.track_batch`. :func:`single_blas_thread` limits
every BLAS library loaded in the process (numpy and scipy ship separate OpenBLAS copies) to one
thread for a block and restores the previous counts afterwards, through ``threadpoolctl``. Where no
BLAS library is found it does nothing.
"""

from __future__ import annotations

import contextlib
import threading
from collections.abc import Iterator

from threadpoolctl import ThreadpoolController

_lock = threading.Lock()
_depth = 0
_limiter = None  # threadpoolctl's limiter of the outermost block (it restores the previous counts)
_libraries = 0


@contextlib.contextmanager
def single_blas_thread() -> Iterator[int]:
    """Runs the block with one BLAS thread; yields how many libraries were limited.

    Nested and concurrent uses (a thread pool of trackers) share one setting: the first to enter
    sets one thread, the last to leave restores the previous counts.
    """
    global _depth, _limiter, _libraries
    with _lock:
        if _depth == 0:
            blas = ThreadpoolController().select(user_api="blas")  # the libraries loaded now (a few ms)
            _libraries = len(blas.info())
            _limiter = blas.limit(limits=1)
        _depth += 1
        n = _libraries
    try:
        yield n
    finally:
        with _lock:
            _depth -= 1
            if _depth == 0:
                _limiter.restore_original_limits()
                _limiter = None
