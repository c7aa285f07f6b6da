"""Mutation check of the simulator's mode/arming tables (``sitl_bridge._transitions.TABLES``, issue 17).

Every mutant changes one thing in one table (one flavour/vehicle pair at a time):

- a requirement of a row deleted (``requires`` minus one name);
- the row's target changed: ``to_mode`` to every other mode of that table, or to "keep the mode" (``None``);
- the row's ``armed_after`` changed to each other value (``True``, ``False``, ``None`` = keep).

Each mutant is put in place of the real table and the tests are run in this process (pytest, no subprocess); a
mutant is *killed* when at least one test fails. Some mutants are equivalent and cannot be killed by any
test; they are listed and left out of the score:

- a row that fires only from one mode ``M`` behaves the same with ``to_mode = M`` and ``to_mode = None`` (keep M);
- ``armed_after None -> True`` on a row whose event only ever reaches an armed vehicle: it requires ``armed``, or
  ``in_air`` (the simulated vehicle leaves the ground only armed and cannot be disarmed in the air), or it is
  ``TAKEOFF_DONE`` (raised by the physics at the end of a climb, which only an armed vehicle makes).

Usage (from the repository root)::

    .venv/bin/python tools/mutate_tables.py [--tests tests/test_sim_transitions.py ...] [-v]

Prints every surviving mutant and ``mutation score: killed/total``; exit code 1 if any survived.
"""

from __future__ import annotations

import argparse
import contextlib
import io
import sys
from collections.abc import Iterator
from dataclasses import dataclass, replace
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from companion.modes import Flavor, VehicleKind  # noqa: E402
from sitl_bridge import _transitions as T  # noqa: E402

Key = tuple[Flavor, VehicleKind]

DEFAULT_TESTS = ("tests/test_sim_transitions.py",)


@dataclass(frozen=True)
class Mutant:
    key: Key
    index: int
    what: str
    row: T.Row
    equivalent: bool = False

    def __str__(self) -> str:
        original = T.TABLES[self.key][self.index]
        return f"{self.key[0]}/{self.key[1]} row {self.index} {original.from_mode} {original.event}: {self.what}"


def table_modes(key: Key) -> list[str]:
    rows = T.TABLES[key]
    modes = {T.BOOT_MODE[key]} | {r.from_mode for r in rows if r.from_mode != "*"}
    return sorted(modes | {r.to_mode for r in rows if r.to_mode is not None})


def mutants() -> Iterator[Mutant]:
    for key, rows in T.TABLES.items():
        modes = table_modes(key)
        for i, row in enumerate(rows):
            for req in row.requires:
                yield Mutant(
                    key,
                    i,
                    f"delete requirement {req!r}",
                    replace(row, requires=tuple(r for r in row.requires if r != req)),
                )
            for target in (None, *modes):
                if target == row.to_mode:
                    continue
                same = row.from_mode != "*" and {target, row.to_mode} == {None, row.from_mode}
                yield Mutant(key, i, f"to_mode {row.to_mode!r} -> {target!r}", replace(row, to_mode=target), same)
            only_armed = bool({"armed", "in_air"} & set(row.requires)) or row.event is T.Event.TAKEOFF_DONE
            for armed in (None, True, False):
                if armed != row.armed_after:
                    yield Mutant(
                        key,
                        i,
                        f"armed_after {row.armed_after!r} -> {armed!r}",
                        replace(row, armed_after=armed),
                        bool(row.armed_after is None and armed and only_armed),
                    )


def run_tests(tests: tuple[str, ...]) -> int:
    """pytest's exit code for the tests, output swallowed (0: all passed)."""
    sink = io.StringIO()
    with contextlib.redirect_stdout(sink), contextlib.redirect_stderr(sink):
        return int(pytest.main(["-q", "-x", "-p", "no:cacheprovider", "--no-header", *tests]))


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--tests", nargs="+", default=list(DEFAULT_TESTS), help="test files to run on each mutant")
    parser.add_argument("-v", "--verbose", action="store_true", help="print every mutant and its fate")
    args = parser.parse_args(argv)
    tests = tuple(str(ROOT / t) if not Path(t).is_absolute() else t for t in args.tests)

    if run_tests(tests) != 0:
        print("the tests fail on the unmutated tables: fix them first", file=sys.stderr)
        return 2
    killed, survived, equivalent = 0, [], []
    originals = dict(T.TABLES)
    for m in mutants():
        if m.equivalent:
            equivalent.append(m)
            continue
        rows = list(originals[m.key])
        rows[m.index] = m.row
        T.TABLES[m.key] = tuple(rows)
        try:
            code = run_tests(tests)
        finally:
            T.TABLES[m.key] = originals[m.key]
        if code == 0:
            survived.append(m)
        else:
            killed += 1
        if args.verbose:
            print(f"{'survived' if code == 0 else 'killed  '}  {m}")
    for m in survived:
        print(f"SURVIVED: {m}")
    for m in equivalent:
        print(f"equivalent (not counted): {m}")
    total = killed + len(survived)
    print(
        f"mutation score: {killed}/{total} killed ({100.0 * killed / total:.1f} %), "
        f"{len(equivalent)} equivalent mutants left out"
    )
    return 1 if survived else 0


if __name__ == "__main__":
    raise SystemExit(main())
