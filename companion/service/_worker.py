"""What runs in the planning worker process (top-level functions, so they pickle)."""

from __future__ import annotations

import contextlib
import importlib
import time
from typing import Any

DEFAULT_PLANNER = "companion.planner:plan_transfer"


def load_planner(path: str) -> Any:
    module, _, name = path.partition(":")
    return getattr(importlib.import_module(module), name or "plan_transfer")


def warm(path: str) -> float:
    """Import the planner (and its numerics) ahead of the first request; returns the import time in s."""
    t0 = time.perf_counter()
    load_planner(path)
    with contextlib.suppress(ImportError):
        importlib.import_module("companion.planner._shooting")
    return time.perf_counter() - t0


def solve(path: str, scenario: Any) -> tuple[Any, float]:
    """Run the planner on ``scenario``; returns ``(plan, wall seconds)``. Exceptions travel back to the shell."""
    t0 = time.perf_counter()
    plan = load_planner(path)(scenario)
    return plan, time.perf_counter() - t0
