"""The planner's deadline clock: wall time on an aircraft, the worker's CPU time in simulated flights.

A simulated flight in lockstep charges a solve's wall time as its latency, so the deadline is the only place
where load on the machine could change a verdict (a plan cut short becomes "infeasible": seen in the soak's
clean cell under load). Sleeping takes wall time but no CPU time, which is what these tests use.
"""

from __future__ import annotations

import time

from companion.planner._budget import Budget, budget_clock, cpu_clock
from companion.service import _worker


def test_wall_deadline_passes_while_the_process_sleeps() -> None:
    budget = Budget(iterations=10, deadline=budget_clock() + 0.05)
    time.sleep(0.2)
    assert budget.exhausted


def test_cpu_deadline_does_not_pass_while_the_process_sleeps() -> None:
    with cpu_clock():
        budget = Budget(iterations=10, deadline=budget_clock() + 0.05)
        time.sleep(0.2)  # 0.2 s of wall time, next to no CPU time
        assert not budget.exhausted
        assert Budget(iterations=0, deadline=budget.deadline).exhausted  # iterations still count


def test_the_clock_is_wall_time_again_after_the_block() -> None:
    with cpu_clock():
        pass
    t0 = budget_clock()
    time.sleep(0.1)
    assert budget_clock() - t0 >= 0.09


def _sleepy_planner(scenario: object) -> float:
    """A stand-in planner that reports the clock it saw advance over a 0.2 s sleep."""
    t0 = budget_clock()
    time.sleep(0.2)
    return budget_clock() - t0


def test_the_worker_measures_the_deadline_on_cpu_time_only_when_asked() -> None:
    path = f"{__name__}:_sleepy_planner"
    on_cpu, _ = _worker.solve(path, None, True)
    on_wall, wall_s = _worker.solve(path, None)
    assert on_cpu < 0.1 and on_wall >= 0.19 and wall_s >= 0.19
