"""Mutation check of the service's control state table (``companion.service._offboard.TRANSITIONS``, issue 17).

Every mutant changes one entry of the table: the entry deleted (the event becomes illegal in that state), or its
target state changed to each of the other states. Each mutant is put in place of the real table and the tests
are run in this process (pytest, no subprocess); a mutant is *killed* when at least one test fails.

Usage (from the repository root)::

    .venv/bin/python tools/mutate_control.py [--tests tests/test_service_core.py ...] [-v]

Prints every surviving mutant and ``mutation score: killed/total``; exit code 1 if any survived.
"""

from __future__ import annotations

import argparse
import contextlib
import io
import sys
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from companion.service import _offboard as O  # noqa: E402

DEFAULT_TESTS = ("tests/test_service_offboard.py", "tests/test_service_control.py", "tests/test_service_core.py")


@dataclass(frozen=True)
class Mutant:
    key: tuple[O.ControlState, O.ControlEvent]
    target: O.ControlState | None  # None: the entry deleted

    def __str__(self) -> str:
        s, e = self.key
        was = O.TRANSITIONS[self.key].name
        return f"{s.name} {e.name}: " + ("deleted" if self.target is None else f"-> {self.target.name} (was {was})")


def mutants() -> Iterator[Mutant]:
    for key, after in list(O.TRANSITIONS.items()):
        yield Mutant(key, None)
        for other in O.ControlState:
            if other is not after:
                yield Mutant(key, other)


def run_tests(tests: tuple[str, ...]) -> int:
    sink = io.StringIO()
    with contextlib.redirect_stdout(sink), contextlib.redirect_stderr(sink):
        return int(pytest.main(["-q", "-x", "-p", "no:cacheprovider", "--no-header", *tests]))


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--tests", nargs="+", default=list(DEFAULT_TESTS), help="test files run on each mutant")
    parser.add_argument("-v", "--verbose", action="store_true", help="print every mutant and its fate")
    args = parser.parse_args(argv)
    tests = tuple(str(ROOT / t) if not Path(t).is_absolute() else t for t in args.tests)
    if run_tests(tests) != 0:
        print("the tests fail on the unmutated table: fix them first", file=sys.stderr)
        return 2
    original = dict(O.TRANSITIONS)
    killed, survived = 0, []
    all_mutants = list(mutants())
    for i, m in enumerate(all_mutants, 1):
        if m.target is None:
            del O.TRANSITIONS[m.key]
        else:
            O.TRANSITIONS[m.key] = m.target
        try:
            code = run_tests(tests)
        finally:
            O.TRANSITIONS.clear()
            O.TRANSITIONS.update(original)
        if code == 0:
            survived.append(m)
        else:
            killed += 1
        if args.verbose:
            print(f"[{i}/{len(all_mutants)}] {'survived' if code == 0 else 'killed  '}  {m}", flush=True)
    for m in survived:
        print(f"SURVIVED: {m}")
    total = killed + len(survived)
    print(f"mutation score: {killed}/{total} killed ({100.0 * killed / total:.1f} %)")
    return 1 if survived else 0


if __name__ == "__main__":
    raise SystemExit(main())
