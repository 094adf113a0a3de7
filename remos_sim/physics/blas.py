"""One BLAS thread for the small dense algebra of retargeting and tracking.

The matrices here are small (about 100 x 150): OpenBLAS's own threads make each product several
times slower on a machine whose cores are busy (measured 10x on 2 shared cores), and they fight the
worker processes of :func:`remos_sim.physics.tracker.track_batch`. :func:`single_blas_thread` sets
the OpenBLAS thread count to one for a block and restores it afterwards, for every
OpenBLAS that numpy and scipy have loaded (they ship separate copies). It uses OpenBLAS's
``openblas_set_num_threads_local`` (which returns the previous count) where present, else the global
setter and getter; in OpenBLAS's pthreads builds (numpy's and scipy's wheels) both act on the whole
process. Where no OpenBLAS is found (another BLAS, no ``/proc``) it does nothing.
"""

from __future__ import annotations

import contextlib
import ctypes
import os
import threading
from collections.abc import Iterator
from functools import cache

# (per-thread setter returning the previous count), or the global (setter, getter) pairs of OpenBLAS builds
_LOCAL = ("openblas_set_num_threads_local",)
_GLOBAL = (
    ("scipy_openblas_set_num_threads64_", "scipy_openblas_get_num_threads64_"),
    ("scipy_openblas_set_num_threads", "scipy_openblas_get_num_threads"),
    ("openblas_set_num_threads64_", "openblas_get_num_threads64_"),
    ("openblas_set_num_threads", "openblas_get_num_threads"),
)


def _loaded_openblas() -> tuple[str, ...]:
    """Paths of the OpenBLAS libraries mapped into this process (Linux), sorted."""
    try:
        with open("/proc/self/maps") as f:
            paths = {line.split()[-1] for line in f if "openblas" in line.rsplit("/", 1)[-1].lower()}
    except OSError:
        return ()
    return tuple(sorted(p for p in paths if os.path.isfile(p)))


@cache
def _controls(path: str):
    """('local', setter) or ('global', setter, getter) for one library, or None."""
    try:
        lib = ctypes.CDLL(path)
    except OSError:
        return None
    for name in _LOCAL:
        fn = getattr(lib, name, None)
        if fn is not None:
            fn.argtypes, fn.restype = [ctypes.c_int], ctypes.c_int
            return ("local", fn)
    for set_name, get_name in _GLOBAL:
        s, g = getattr(lib, set_name, None), getattr(lib, get_name, None)
        if s is not None and g is not None:
            s.argtypes, s.restype = [ctypes.c_int], None
            g.argtypes, g.restype = [], ctypes.c_int
            return ("global", s, g)
    return None


_lock = threading.Lock()
_depth = 0
_undo: list = []


@contextlib.contextmanager
def single_blas_thread() -> Iterator[int]:
    """Runs the block with one OpenBLAS thread; yields how many libraries were set.

    Nested and concurrent uses (a thread pool of trackers) share one setting: the first to enter
    sets one thread, the last to leave restores the previous counts.
    """
    global _depth
    with _lock:
        if _depth == 0:
            _undo.clear()
            for path in _loaded_openblas():
                c = _controls(path)
                if c is None:
                    continue
                if c[0] == "local":
                    _undo.append((c[1], c[1](1)))
                else:
                    _undo.append((c[1], c[2]()))
                    c[1](1)
        _depth += 1
        n = len(_undo)
    try:
        yield n
    finally:
        with _lock:
            _depth -= 1
            if _depth == 0:
                for setter, prev in reversed(_undo):
                    if prev > 0:
                        setter(prev)
                _undo.clear()
