"""``companion`` command line: one subcommand per module in :mod:`companion._cli`.

Each subcommand module defines ``HELP`` (one line), ``configure(parser)`` and ``run(args) -> int``, and
imports anything heavy (scipy, rerun, pymavlink) inside ``run`` so that ``companion --help`` stays fast.
Exit codes: 0 success, 1 the job failed, 2 bad input or configuration (one line naming the field).
"""

from __future__ import annotations

import argparse
import importlib
import sys
from collections.abc import Sequence

from companion.errors import ConfigError

SUBCOMMANDS: tuple[str, ...] = (
    "plan",
    "bench",
    "demo",
    "run",
    "orbit",
    "stop",
    "review",
    "report",
    "compare",
    "study",
)


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="companion", description="Optimal transfer-to-orbit guidance over MAVLink."
    )
    sub = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")
    for name in SUBCOMMANDS:
        module = importlib.import_module(f"companion._cli.{name}")
        p = sub.add_parser(name, help=module.HELP, description=module.HELP)
        module.configure(p)
        p.set_defaults(_run=module.run)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        return int(args._run(args))
    except ConfigError as exc:
        print(f"companion {args.command}: error: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        return 130


if __name__ == "__main__":
    sys.exit(main())
