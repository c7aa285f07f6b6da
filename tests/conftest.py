"""Shared test fixtures. Keep tool state (Rerun analytics, MAVSDK cache) out of the user's home."""

from __future__ import annotations

import atexit
import os
import resource
import shutil
import tempfile
import time
from collections.abc import Iterator

import pytest
from hypothesis import settings

_TMP_HOME = tempfile.mkdtemp(prefix="companion-tests-")
atexit.register(shutil.rmtree, _TMP_HOME, ignore_errors=True)  # each pytest process's own; gone when it exits
os.environ.setdefault("XDG_CONFIG_HOME", os.path.join(_TMP_HOME, "config"))
os.environ.setdefault("XDG_CACHE_HOME", os.path.join(_TMP_HOME, "cache"))

#: Hypothesis in the suite: the same examples on every run (``derandomize``), so that a run's verdict is the
#: tree's and not the draw's, and no per-example deadline (its 200 ms default fails a fast function on a busy
#: machine, which is load, not a defect). ``HYPOTHESIS_PROFILE=explore`` draws new examples each run, with
#: 10x the examples: run it to look for new failures, and turn what it finds into an ``@example`` or a plain test.
settings.register_profile("companion", derandomize=True, deadline=None, database=None, print_blob=True)
settings.register_profile("explore", deadline=None, max_examples=1000, print_blob=True)
settings.load_profile(os.environ.get("HYPOTHESIS_PROFILE", "companion"))

#: The longest test files, longest first, started first so that two xdist workers (``.ci/run``: ``--dist
#: loadfile``) end together rather than one flying the last long file alone. The figures are CPU seconds
#: (``COMPANION_TEST_TIMES`` below, measured on the busy 2-core machine; a single-process test's idle wall time
#: is about its CPU time), or wall seconds for the tests paced by the wall clock; the study's is scaled from a
#: loaded run. Order within a file is kept; the files' order does not matter otherwise (every test stands
#: alone). A file not listed runs after these, in collection order.
LONGEST_FIRST = (
    "test_study_cli.py",  # ~100 s, studies of 2 worker processes each
    # ~60 s, real time by design (the setpoint interval in wall time), little CPU: it starts beside the study, whose
    # two processes then have both cores
    "test_link_attacks.py",
    "test_service_sim.py",  # ~35 s
    "test_sim_mavsdk.py",  # ~25 s wall, paced by the wall clock (MAVSDK cannot follow lockstep)
    "test_recording_demo.py",  # ~24 s: the README's demo, flown once, its recording and report
    "test_planner.py",  # ~15-25 s (its hypothesis test draws new scenarios each run)
    "test_planner_bound.py",  # ~16 s
    "test_demo.py",  # ~15 s, the two copter demos
    "test_cli_plan_hostile.py",  # ~15 s
    "test_exec_px4_loop.py",  # ~15 s
    "test_report.py",  # ~14 s
    "test_relay_cli.py",
    "test_recording.py",
    "test_relay_core.py",
    "test_fuzz.py",
    "test_compare.py",
    "test_exec_arduplane_loop.py",  # ~11 s
    "test_exec_demo.py",  # ~9 s
    "test_sim_loopback.py",
    "test_soak.py",  # ~9 s, the clean cell
    "test_lockstep_flight.py",
    "test_link_signing.py",
    "test_planner_bound_start.py",  # ~7.5 s
    "test_sim_fw_loopback.py",  # ~7.5 s (lockstep; 104 s of wall time when it was paced at 4-5x)
    "test_sim_autopilot.py",  # ~7 s
    "test_soak_delay.py",  # ~6 s, the delayed cell
    "test_baselines.py",  # ~5 s
)


def pytest_configure(config: pytest.Config) -> None:
    # pytest-xdist (3.x) re-sorts the files of ``--dist loadfile`` by their number of tests unless told not to
    # (``--loadscope-reorder`` is on by default): that sent the long flights, which are one or two tests a file,
    # to the end of the run, after the quick files of many tests, so one worker flew them alone while the other
    # had finished. Keep LONGEST_FIRST's order instead.
    if hasattr(config.option, "loadscopereorder"):
        config.option.loadscopereorder = False


def pytest_collection_modifyitems(items: list[pytest.Item]) -> None:
    rank = {name: i for i, name in enumerate(LONGEST_FIRST)}
    items.sort(key=lambda item: rank.get(item.path.name, len(rank)))  # (a stable sort)


#: ``COMPANION_TEST_TIMES=FILE``: append each test's wall and CPU seconds (this process and the subprocesses it
#: waited for: simulators, CLIs, pools) to FILE, one ``nodeid<TAB>wall<TAB>cpu`` line each. CPU time barely moves
#: with the machine's load, so it is the figure to keep LONGEST_FIRST by when the machine is busy.
_TIMES = os.environ.get("COMPANION_TEST_TIMES")


def _cpu_s() -> float:
    own, kids = resource.getrusage(resource.RUSAGE_SELF), resource.getrusage(resource.RUSAGE_CHILDREN)
    return own.ru_utime + own.ru_stime + kids.ru_utime + kids.ru_stime


@pytest.hookimpl(hookwrapper=True)
def pytest_runtest_protocol(item: pytest.Item, nextitem: pytest.Item | None) -> Iterator[None]:
    if not _TIMES:
        yield
        return
    wall0, cpu0 = time.monotonic(), _cpu_s()
    yield
    with open(_TIMES, "a", encoding="utf-8") as f:
        f.write(f"{item.nodeid}\t{time.monotonic() - wall0:.2f}\t{_cpu_s() - cpu0:.2f}\n")
