"""The planner holds NumPy's OpenBLAS to one thread even when NumPy loaded first (issue 15's slow tail).

OPENBLAS_NUM_THREADS only counts when a library loads; NumPy's OpenBLAS loads with ``import numpy``, before the
planner can set it. Its spinning threads made small factorisations cost up to 300 times more CPU on a loaded
machine. Each case runs in a fresh interpreter that imports NumPy first, with the variable unset or set.
"""

from __future__ import annotations

import os
import subprocess
import sys

import pytest

_PROBE = """
import ctypes, sys
import numpy
from companion.planner import plan_transfer  # loads the solver
with open("/proc/self/maps", encoding="utf-8") as maps:
    paths = sorted({l.split(maxsplit=5)[-1].strip() for l in maps if "openblas" in l.lower() and "numpy" in l})
for path in paths:
    lib = ctypes.CDLL(path)
    for name in ("scipy_openblas_get_num_threads64_", "openblas_get_num_threads"):
        get = getattr(lib, name, None)
        if get is not None:
            print(get())
            sys.exit(0)
print("none")
"""


def _threads(env_threads: str | None) -> str:
    env = {k: v for k, v in os.environ.items() if k not in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS")}
    if env_threads is not None:
        env["OPENBLAS_NUM_THREADS"] = env_threads
    out = subprocess.run([sys.executable, "-c", _PROBE], env=env, capture_output=True, text=True, timeout=120)
    assert out.returncode == 0, out.stderr
    return out.stdout.strip()


@pytest.mark.skipif(not os.path.exists("/proc/self/maps"), reason="finds the libraries in /proc/self/maps")
def test_numpy_openblas_runs_on_one_thread_after_the_planner_loads() -> None:
    got = _threads(None)
    if got == "none":
        pytest.skip("this NumPy is not linked to a wheel's OpenBLAS")
    assert got == "1"


@pytest.mark.skipif(not os.path.exists("/proc/self/maps"), reason="finds the libraries in /proc/self/maps")
@pytest.mark.skipif((os.cpu_count() or 1) < 2, reason="needs two cores to tell an explicit 2 from the default")
def test_an_explicit_openblas_thread_count_wins() -> None:
    got = _threads("2")
    if got == "none":
        pytest.skip("this NumPy is not linked to a wheel's OpenBLAS")
    assert got == "2"
