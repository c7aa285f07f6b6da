"""``companion plan``: plan transfers from scenario JSON, one plan (JSON) per line on stdout.

Exit codes: 0 when every scenario was planned (``optimal``, ``feasible`` or ``infeasible`` are all answers), 2
when any input was bad (its line gets an ``"error"`` plan and one line on stderr naming the field and the
limit; in batch mode the other lines go on), 1 when the planner itself failed on a valid scenario (a bug; also
one line, and the batch goes on).

Input is read as bytes and treated as hostile (size, UTF-8, nesting depth, unknown keys, magnitudes: see
:mod:`companion.planner._io` and :mod:`companion.planner._validate`). ``--batch`` streams the file: one line in
memory per plan in flight, plans written in input order. With ``--workers N`` or ``--scheduler`` the lines are
planned through the same :class:`~concurrent.futures.Executor` as ``companion study``.
"""

from __future__ import annotations

import argparse
import sys
from dataclasses import replace
from typing import BinaryIO

HELP = "plan optimal transfers onto a circle from scenario JSON (one plan per line on stdout)"


def configure(parser: argparse.ArgumentParser) -> None:
    src = parser.add_mutually_exclusive_group(required=True)
    src.add_argument("--scenario", metavar="FILE.json", help="one scenario (JSON object); '-' reads stdin")
    src.add_argument("--batch", metavar="FILE.jsonl", help="one scenario per line; '-' reads stdin")
    src.add_argument(
        "--thesis", action="store_true", help="the thesis' eleven exit angles (thesis x = east, y = north)"
    )
    parser.add_argument(
        "--cost",
        choices=("distance", "time", "speed", "switching"),
        default="distance",
        help="cost for --thesis (default distance)",
    )
    parser.add_argument("--no-samples", action="store_true", help="leave the trajectory samples out of the output")
    parser.add_argument(
        "--progress", action="store_true", help="print a line per plan on stderr (default: when stderr is a terminal)"
    )
    parser.add_argument(
        "--workers",
        type=int,
        metavar="N",
        help="--batch: plan in a local pool of N processes (default: in this process; 0 also means that)",
    )
    parser.add_argument(
        "--scheduler",
        metavar="tcp://HOST:8786",
        help="--batch: plan on this Dask distributed scheduler (needs companion-guidance[study])",
    )


def _open(path: str) -> BinaryIO:
    return sys.stdin.buffer if path == "-" else open(path, "rb")


def run(args: argparse.Namespace) -> int:
    from companion.planner._io import MAX_SCENARIO_BYTES, plan_json_line, plan_line

    progress = args.progress or sys.stderr.isatty()

    if args.thesis:
        from companion.planner import plan_transfer
        from companion.planner.scenarios import thesis_scenarios

        scenarios = thesis_scenarios(args.cost)
        for i, sc in enumerate(scenarios, 1):
            plan = plan_transfer(sc)
            if args.no_samples:
                plan = replace(plan, samples=None)
            sys.stdout.write(plan_json_line(plan) + "\n")
            if progress:
                print(f"[{i}/{len(scenarios)}] {sc.id} {plan.status} {plan.solve_time_ms:.0f} ms", file=sys.stderr)
        return 0
    path = args.scenario if args.scenario else args.batch
    try:
        f = _open(path)
    except OSError as exc:
        print(f"companion plan: error: {exc.filename}: {exc.strerror}", file=sys.stderr)
        return 2
    with f:
        if args.scenario:
            if args.workers is not None or args.scheduler is not None:
                print("companion plan: error: --workers/--scheduler: only with --batch", file=sys.stderr)
                return 2
            r = plan_line(f.read(MAX_SCENARIO_BYTES + 1))
            plan = replace(r.plan, samples=None) if args.no_samples else r.plan
            sys.stdout.write(plan_json_line(plan) + "\n")
            if r.error is not None:
                print(f"companion plan: error: {r.error}", file=sys.stderr)
                return 2 if r.bad_input else 1
            return 0
        return _batch(args, f, progress)


def _batch(args: argparse.Namespace, f: BinaryIO, progress: bool) -> int:
    """Plan every line through one executor (local pool, in-process for ``--workers 0``, or Dask), in order."""
    from companion.planner._io import iter_lines, plan_line_job

    bad = failed = 0

    def emit(result: tuple[int, str, str | None, bool, str, str], i: int) -> None:
        nonlocal bad, failed
        _lineno, line, err, bad_input, _status, note = result
        sys.stdout.write(line + "\n")
        sys.stdout.flush()
        if err is not None:
            if bad_input:
                bad += 1
            else:
                failed += 1
            print(f"companion plan: error: {err}", file=sys.stderr)
        elif progress:
            print(f"[{i}] {note}", file=sys.stderr)

    jobs = ((lineno, data, args.no_samples) for lineno, data in iter_lines(f))
    try:
        if args.workers == 0 and args.scheduler is None:  # in this process (the default: no pool start-up)
            for i, job in enumerate(jobs, 1):
                emit(plan_line_job(*job), i)
        else:
            from companion.study._pool import open_executor, ordered_results

            with open_executor(args.workers, args.scheduler) as (executor, n):
                for i, result in enumerate(ordered_results(executor, plan_line_job, jobs, window=4 * n), 1):
                    emit(result, i)
    except KeyboardInterrupt:
        print("companion plan: interrupted; the plans above were written", file=sys.stderr)
        return 130
    return 1 if failed else 2 if bad else 0
