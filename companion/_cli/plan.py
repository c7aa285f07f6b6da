"""``companion plan``: plan transfers from scenario JSON, one plan (JSON) per line on stdout.

Exit codes: 0 when every scenario was planned (``optimal``, ``feasible`` or ``infeasible`` are all answers), 2
when any input was bad (its line gets an ``"error"`` plan and one line on stderr naming the field and the
limit; in batch mode the other lines go on).
"""

from __future__ import annotations

import argparse
import sys

HELP = "plan optimal transfers onto a circle from scenario JSON (one plan per line on stdout)"


def configure(parser: argparse.ArgumentParser) -> None:
    src = parser.add_mutually_exclusive_group(required=True)
    src.add_argument("--scenario", metavar="FILE.json", help="one scenario (JSON object); '-' reads stdin")
    src.add_argument("--batch", metavar="FILE.jsonl", help="one scenario per line; '-' reads stdin")
    src.add_argument("--thesis", action="store_true", help="the thesis' eleven exit angles (thesis x = east, y = north)")
    parser.add_argument("--cost", choices=("distance", "time", "speed", "switching"), default="distance",
                        help="cost for --thesis (default distance)")
    parser.add_argument("--no-samples", action="store_true", help="leave the trajectory samples out of the output")
    parser.add_argument("--progress", action="store_true", help="print a line per plan on stderr (default: when stderr is a terminal)")


def _read(path: str) -> str:
    if path == "-":
        return sys.stdin.read()
    with open(path, encoding="utf-8") as f:
        return f.read()


def run(args: argparse.Namespace) -> int:
    from companion.errors import ScenarioError
    from companion.planner._io import error_plan, plan_from_json_text, plan_json_line

    progress = args.progress or sys.stderr.isatty()
    bad = 0

    def emit(plan, err: str | None, label: str, i: int, n: int) -> None:  # type: ignore[no-untyped-def]
        nonlocal bad
        if args.no_samples:
            from dataclasses import replace

            plan = replace(plan, samples=None)
        sys.stdout.write(plan_json_line(plan) + "\n")
        sys.stdout.flush()
        if err is not None:
            bad += 1
            print(f"companion plan: error: {err}", file=sys.stderr)
        elif progress:
            gap = "" if plan.gap is None else f" gap {100 * plan.gap:.2f}%"
            length = "" if plan.length_m is None else f" {plan.length_m:.1f} m"
            print(f"[{i}/{n}] {label} {plan.status}{length}{gap} {plan.solve_time_ms:.0f} ms", file=sys.stderr)

    if args.thesis:
        from companion.planner import plan_transfer
        from companion.planner.scenarios import thesis_scenarios

        scenarios = thesis_scenarios(args.cost)
        for i, sc in enumerate(scenarios, 1):
            emit(plan_transfer(sc), None, sc.id, i, len(scenarios))
        return 0
    try:
        text = _read(args.scenario if args.scenario else args.batch)
    except OSError as exc:
        print(f"companion plan: error: {exc.filename}: {exc.strerror}", file=sys.stderr)
        return 2
    if args.scenario:
        plan, err = plan_from_json_text(text)
        emit(plan, err, plan.id, 1, 1)
        return 2 if err else 0
    lines = [(n, line) for n, line in enumerate(text.splitlines(), 1) if line.strip()]
    for i, (lineno, line) in enumerate(lines, 1):
        try:
            plan, err = plan_from_json_text(line, where=f"line {lineno}")
        except ScenarioError as exc:  # pragma: no cover - plan_from_json_text maps these already
            plan, err = error_plan("", str(exc)), str(exc)
        emit(plan, err, plan.id or f"line {lineno}", i, len(lines))
    return 2 if bad else 0
