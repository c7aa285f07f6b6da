"""Shared test fixtures. Keep tool state (Rerun analytics, MAVSDK cache) out of the user's home."""

from __future__ import annotations

import os
import tempfile

import pytest

_TMP_HOME = tempfile.mkdtemp(prefix="companion-tests-")
os.environ.setdefault("XDG_CONFIG_HOME", os.path.join(_TMP_HOME, "config"))
os.environ.setdefault("XDG_CACHE_HOME", os.path.join(_TMP_HOME, "cache"))

#: The longest test files (measured with ``pytest --durations=0`` after closing note 18, on the 2-core machine),
#: started first so that two xdist workers (``.ci/run``: ``--dist loadfile``) do not finish on one of them alone.
#: Order within a file is kept; the files' order does not matter otherwise (every test stands alone).
LONGEST_FIRST = (
    "test_study_cli.py",
    "test_sim_fw_loopback.py",
    "test_soak.py",
    "test_planner.py",
    "test_demo.py",
    "test_planner_bound.py",
    "test_exec_demo.py",
    "test_recording_demo.py",
    "test_link_attacks.py",
    "test_service_sim.py",
    "test_lockstep_flight.py",
)


def pytest_collection_modifyitems(items: list[pytest.Item]) -> None:
    rank = {name: i for i, name in enumerate(LONGEST_FIRST)}
    items.sort(key=lambda item: rank.get(item.path.name, len(rank)))  # (a stable sort)
