"""``companion bench``: solve-time and optimality-gap percentiles of the planner.

Each plan is solved from a cold start (nothing is carried from one scenario to the next); one untimed warm-up
solve first loads the libraries. Prints a table: for the thesis' eleven exit angles and for N seeded random
scenarios, the solve time (p50, p95, max), the gap to the analytic lower bound (min, p50, max) and the share of
plans certified within 1 % of it (gap <= 1 %; for the ``distance`` cost the issue-15 target is >= 95 %; for the
``time`` cost the gap is in flight time). A scenario the planner refuses (``ScenarioError``, e.g. a transfer longer
than its grid holds) is counted as ``refused`` and left out of the percentiles.

The solve time is wall time (the plan's ``solve_time_ms``), which grows with whatever else loads the machine;
``cpu p50``/``cpu p95`` are the same solves in this process's CPU time, which a busy machine inflates far less.
Print ``uptime``'s load average next to any figure. The plans themselves do not depend on the load (the planner's
searches stop on iteration budgets, not on wall time).
"""

from __future__ import annotations

import argparse
import json
import sys
import time

HELP = "benchmark the planner: solve-time and gap percentiles (thesis set and random scenarios)"


def configure(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--random", type=int, default=200, metavar="N", help="random scenarios (default 200)")
    parser.add_argument("--seed", type=int, default=1, help="seed of the random scenarios (default 1)")
    parser.add_argument("--cost", choices=("distance", "time", "speed", "switching"), default="distance")
    parser.add_argument("--json", metavar="FILE", help="also write the numbers as JSON")


def _pct(values: list[float], q: float) -> float:
    import numpy as np

    return float(np.percentile(np.asarray(values), q)) if values else float("nan")


def run(args: argparse.Namespace) -> int:
    from companion.errors import ConfigError, ScenarioError
    from companion.planner import plan_transfer
    from companion.planner.dubins import clear_path_cache
    from companion.planner.scenarios import random_scenarios, thesis_scenario, thesis_scenarios

    if args.random < 0:
        raise ConfigError("--random", f"must be >= 0, got {args.random}")
    plan_transfer(thesis_scenario(-30, args.cost))  # warm-up: imports and first-call costs, not timed
    sets = {
        "thesis": thesis_scenarios(args.cost),
        f"random({args.random}, seed {args.seed})": random_scenarios(args.random, args.seed, args.cost),
    }
    report: dict[str, dict[str, float]] = {}
    print(f"companion bench: cost {args.cost}, one cold solve per scenario", file=sys.stderr)
    failures = 0
    for name, scenarios in sets.items():
        if not scenarios:
            continue
        times: list[float] = []
        cpu_ms: list[float] = []
        gaps: list[float] = []
        certified = 0
        statuses: dict[str, int] = {}
        t_set = time.perf_counter()
        for i, sc in enumerate(scenarios, 1):
            clear_path_cache()  # a cold solve: no analytic path of an earlier scenario is reused
            c0 = time.process_time()
            try:
                plan = plan_transfer(sc)
            except ScenarioError:
                # beyond what the planner accepts (e.g. a transfer longer than its grid holds): counted, not timed
                statuses["refused"] = statuses.get("refused", 0) + 1
                continue
            cpu_ms.append((time.process_time() - c0) * 1e3)
            times.append(plan.solve_time_ms)
            statuses[plan.status] = statuses.get(plan.status, 0) + 1
            if plan.gap is not None:
                gaps.append(100.0 * plan.gap)
                if plan.ok and plan.gap <= 0.01:
                    certified += 1
            if not plan.ok:
                failures += 1
            if sys.stderr.isatty() or i % 20 == 0 or i == len(scenarios):
                print(f"  {name}: {i}/{len(scenarios)} ({time.perf_counter() - t_set:.0f} s)", file=sys.stderr)
        report[name] = {
            "n": len(scenarios),
            "solve_ms_p50": _pct(times, 50),
            "solve_ms_p95": _pct(times, 95),
            "solve_ms_max": max(times) if times else float("nan"),
            "cpu_ms_p50": _pct(cpu_ms, 50),
            "cpu_ms_p95": _pct(cpu_ms, 95),
            "gap_pct_min": min(gaps) if gaps else float("nan"),
            "gap_pct_p50": _pct(gaps, 50),
            "gap_pct_max": max(gaps) if gaps else float("nan"),
            "certified_1pct_share": certified / max(1, len(times)),
            **{f"status_{k}": float(v) for k, v in statuses.items()},
        }
    print(
        f"{'set':<26} {'n':>4} {'p50 ms':>8} {'p95 ms':>8} {'max ms':>8} {'cpu p50':>8} {'cpu p95':>8} "
        f"{'gap min%':>9} {'gap p50%':>9} {'gap max%':>9} {'cert<=1%':>8}  statuses"
    )
    for name, r in report.items():
        st = ", ".join(f"{k[7:]} {int(v)}" for k, v in r.items() if k.startswith("status_"))
        print(
            f"{name:<26} {int(r['n']):>4} {r['solve_ms_p50']:>8.1f} {r['solve_ms_p95']:>8.1f} {r['solve_ms_max']:>8.1f} "
            f"{r['cpu_ms_p50']:>8.1f} {r['cpu_ms_p95']:>8.1f} "
            f"{r['gap_pct_min']:>9.3f} {r['gap_pct_p50']:>9.3f} {r['gap_pct_max']:>9.3f} "
            f"{100 * r['certified_1pct_share']:>7.1f}%  {st}"
        )
    if args.json:
        with open(args.json, "w", encoding="utf-8") as f:
            json.dump(report, f, indent=2)
    return 1 if failures else 0
