"""What runs in the planning worker process (top-level functions, so they pickle)."""

from __future__ import annotations

import contextlib
import faulthandler
import importlib
import sys
import time
from typing import Any

DEFAULT_PLANNER = "companion.planner:plan_transfer_in_flight"  # keeps its best plan after 8 s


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


def solve(path: str, scenario: Any, cpu_deadline: bool = False) -> tuple[Any, float]:
    """Run the planner on ``scenario``; returns ``(plan, wall seconds)``. Exceptions travel back to the shell;
    a hard crash of the interpreter prints its traceback to stderr (faulthandler) and the shell restarts us.

    ``cpu_deadline`` (simulated flights in lockstep): the planner's time budget is measured on this worker's
    CPU time, not wall time, so a busy machine cannot cut a plan short (``companion.planner._budget``); the
    returned solve time is still the wall time, which the simulated clock charges as the plan's latency."""
    if not faulthandler.is_enabled():
        faulthandler.enable(sys.stderr)
    t0 = time.perf_counter()
    clock: contextlib.AbstractContextManager[None] = contextlib.nullcontext()
    if cpu_deadline:
        from companion.planner._budget import cpu_clock

        clock = cpu_clock()
    try:
        with clock:
            plan = load_planner(path)(scenario)
    except Exception as exc:  # mapped at the process boundary, see below
        # Sent back as plain text: the shell only logs and reports the failure, and a planner's own exception
        # types (or a third-party one that does not pickle) must never be able to break the pool on the way back.
        return PlanFailure(type(exc).__name__, str(exc)), time.perf_counter() - t0
    return plan, time.perf_counter() - t0


class PlanFailure:
    """What a planner raised, as plain picklable text."""

    def __init__(self, kind: str, text: str) -> None:
        self.kind = kind
        self.text = text

    def __str__(self) -> str:
        return f"{self.kind}: {self.text}"
