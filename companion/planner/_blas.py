"""The planner's one process-wide side effect: OpenBLAS held to one thread (pure otherwise; no other I/O).

SLSQP's subproblems are small dense matrices, for which OpenBLAS's worker threads cost more than they save (the
same plan: 0.66 s with two threads, 0.47 s with one), and on a companion computer the planner shares its cores
with the service. Importing this module sets ``OPENBLAS_NUM_THREADS`` (an explicit setting wins), which SciPy's
OpenBLAS reads when it loads, and holds every OpenBLAS already loaded (NumPy's) to the same count
(:func:`_limit_blas_threads`). :mod:`companion.planner._inner` imports it before SciPy.
"""

from __future__ import annotations

import ctypes
import os

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")


def _limit_blas_threads() -> None:
    """Hold every OpenBLAS loaded into this process to OPENBLAS_NUM_THREADS threads (one, unless set otherwise).

    The environment variable only counts when a library loads, and NumPy's own OpenBLAS (a separate library
    from SciPy's in the wheels) has loaded before this module, with a thread per core. Its threads spin while
    they wait, so on a busy machine a small product or factorisation costs orders of magnitude more CPU than
    it should: the warm start's pseudo-inverse for 95 steps took 1.1 s of CPU with the machine loaded, 3 ms on
    one thread, and such calls were the distance plans' slow tail (issue 15). OpenBLAS's own
    ``openblas_set_num_threads`` (``scipy_openblas_set_num_threads64_`` in the scipy-openblas wheels) is called
    on each library found in ``/proc/self/maps``; where that cannot be read (not Linux) nothing changes.
    """
    try:
        threads = int(os.environ["OPENBLAS_NUM_THREADS"])
    except ValueError:
        return
    if threads < 1:
        return
    try:
        with open("/proc/self/maps", encoding="utf-8") as maps:
            paths = {line.split(maxsplit=5)[-1].strip() for line in maps if "openblas" in line.lower()}
    except OSError:
        return
    names = ("openblas_set_num_threads", "scipy_openblas_set_num_threads64_", "scipy_openblas_set_num_threads")
    for path in sorted(p for p in paths if p.startswith("/")):
        try:
            lib = ctypes.CDLL(path)
        except OSError:
            continue
        for name in names:
            setter = getattr(lib, name, None)
            if setter is not None:
                setter.argtypes = [ctypes.c_int]
                setter(threads)
                break


_limit_blas_threads()
