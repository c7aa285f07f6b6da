"""`companion soak`: the fault matrix (one flight per cell through `sitl-bridge relay`), or a long soak.

``companion soak [--quick] --out DIR`` flies every cell of :data:`companion.soak._cells.FULL_MATRIX` (three with
``--quick``) in lockstep and writes ``DIR/soak.md`` and ``DIR/soak.json``; exit 0 when every cell completed or
was safely held, 1 otherwise. ``companion soak --duration 30m --out DIR`` flies a moving-target mission
(FOLLOW_TARGET) for that long in vehicle time and reports the service's memory, task and file counts.
"""

from __future__ import annotations

import argparse
import re
import sys

HELP = "fly transfers through a faulty link (fault matrix) or a long moving-target soak, in lockstep"
EXAMPLES = """examples:
  companion soak --quick --out soak/          # three cells, about a minute
  companion soak --out soak/                  # the whole matrix
  companion soak --duration 30m --out soak/   # the long soak (30 min of vehicle time)"""


def _duration_s(text: str) -> float:
    from companion.errors import ConfigError

    m = re.fullmatch(r"\s*(\d+(?:\.\d+)?)\s*(s|m|h)?\s*", text)
    if m is None or float(m.group(1)) <= 0:
        raise ConfigError("--duration", f"must be a positive duration like 90s, 30m or 1h, got {text!r}")
    return float(m.group(1)) * {"s": 1.0, "m": 60.0, "h": 3600.0}[m.group(2) or "s"]


def configure(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--out", required=True, metavar="DIR", help="where soak.md and soak.json go")
    parser.add_argument("--quick", action="store_true", help="three cells only (clean, 30 %% loss, an outage)")
    parser.add_argument(
        "--duration",
        default=None,
        metavar="T",
        help="a long moving-target soak of T (e.g. 30m) of vehicle time instead of the matrix",
    )


def run(args: argparse.Namespace) -> int:
    import asyncio

    def progress(text: str) -> None:
        print(f"companion soak: {text}", file=sys.stderr, flush=True)

    if args.duration is not None:
        from companion.soak._long import long_soak

        duration_s = _duration_s(args.duration)
        result = asyncio.run(long_soak(duration_s, args.out, log=progress))
        print(result["summary"])
        return 0 if result["ok"] else 1
    from companion.soak._cells import FULL_MATRIX, QUICK_MATRIX, fly_cell
    from companion.soak._report import markdown_table, write_report

    cells = QUICK_MATRIX if args.quick else FULL_MATRIX

    async def all_cells() -> list[dict[str, object]]:
        rows = []
        for i, cell in enumerate(cells, 1):
            progress(f"cell {i}/{len(cells)}: {cell.name}")
            row = await fly_cell(cell, log=progress)
            progress(f"cell {i}/{len(cells)}: {cell.name}: {row['outcome']}")
            rows.append(row)
        return rows

    rows = asyncio.run(all_cells())
    write_report(args.out, rows)
    print(markdown_table(rows), end="")
    return 0 if all(r["outcome"] in ("completed", "safely held") for r in rows) else 1
