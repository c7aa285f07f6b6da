"""``companion`` command line: one subcommand per module in :mod:`companion._cli` (``install-service``
is ``install_service.py``).

Each subcommand module defines ``HELP`` (one line), ``configure(parser)`` and ``run(args) -> int``, and
imports anything heavy (scipy, rerun, pymavlink) inside ``run`` so that ``companion --help`` stays fast. A module
may set ``DEFAULT_LOG_LEVEL`` (default ``warning``), ``LOG_FORMAT`` and ``EXAMPLES`` (the epilog of its ``--help``; else the one
in :data:`EXAMPLES` here). Every subcommand gets ``-v/--verbose``, ``-q/--quiet`` and ``--log-level``
(:mod:`companion._cli._args`), and the root logger is set up once, here, before the subcommand runs.
Exit codes: 0 success, 1 the job failed, 2 bad input or configuration (one line naming the field).
"""

from __future__ import annotations

import argparse
import importlib
import sys
from collections.abc import Sequence

from companion._cli._args import ArgumentParser, add_verbosity, configure_logging, reject_extras
from companion.errors import ConfigError

SUBCOMMANDS: tuple[str, ...] = (
    "plan",
    "bench",
    "demo",
    "run",
    "orbit",
    "stop",
    "keygen",
    "review",
    "report",
    "compare",
    "install-service",
    "study",
    "soak",
    "fuzz",
)

#: ``--help`` examples of the subcommands that do not carry their own ``EXAMPLES``.
EXAMPLES: dict[str, str] = {
    "plan": """examples:
  companion plan --thesis --no-samples
  companion plan --scenario scenario.json > plan.json
  companion plan --batch scenarios.jsonl --cost time > plans.jsonl""",
    "bench": """examples:
  companion bench                     # thesis set + 200 random transfers, distance cost
  companion bench --seed 3 --cost time --json bench.json""",
    "demo": """examples:
  companion demo                      # PX4 plane, thesis transfer, writes companion-demo.rrd
  companion demo --exit-angle -45 --summary-json demo.json""",
    "run": """examples:
  companion run --config /etc/companion/companion.toml
  companion run --endpoint udpin:0.0.0.0:14540 --record flight-{time}.rrd -v""",
    "orbit": """examples:
  companion orbit --local 0,1500 --radius 500                 # the companion at udpout:127.0.0.1:14540
  companion orbit --local -500,0 --radius 200 --direction cw
  companion orbit --global 47.3977,8.5456 --radius 300 --endpoint udpout:192.168.1.10:14540""",
    "stop": """examples:
  companion stop                      # hand the vehicle back to the autopilot's hold""",
    "review": """examples:
  companion review companion-demo.rrd           # the Rerun viewer (needs a display)
  companion review companion-demo.rrd --web     # the web viewer on http://127.0.0.1:9090""",
    "report": """examples:
  companion report companion-demo.rrd --out report/""",
    "compare": """examples:
  companion compare --thesis --out compare/
  companion compare --angles=-90,-45 --quick --out compare/""",
}


def _version() -> str:
    from companion import __version__

    return f"%(prog)s {__version__}"


def build_parser() -> tuple[argparse.ArgumentParser, dict[str, argparse.ArgumentParser]]:
    parser = ArgumentParser(prog="companion", description="Optimal transfer-to-orbit guidance over MAVLink.")
    parser.add_argument("--version", action="version", version=_version())
    sub = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")
    parsers: dict[str, argparse.ArgumentParser] = {}
    for name in SUBCOMMANDS:
        module = importlib.import_module(f"companion._cli.{name.replace('-', '_')}")
        epilog = getattr(module, "EXAMPLES", None) or EXAMPLES.get(name)
        p = sub.add_parser(name, help=module.HELP, description=module.HELP, epilog=epilog)
        module.configure(p)
        add_verbosity(p, default=getattr(module, "DEFAULT_LOG_LEVEL", "warning"))
        p.set_defaults(_run=module.run, _log_format=getattr(module, "LOG_FORMAT", None))
        parsers[name] = p
    return parser, parsers


def main(argv: Sequence[str] | None = None) -> int:
    parser, parsers = build_parser()
    args, extras = parser.parse_known_args(argv)
    reject_extras(parsers, args.command, extras)
    configure_logging(args, fmt=args._log_format) if args._log_format else configure_logging(args)
    try:
        return int(args._run(args))
    except ConfigError as exc:
        print(f"companion {args.command}: error: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print(f"companion {args.command}: interrupted (Ctrl-C)", file=sys.stderr)
        return 130


if __name__ == "__main__":
    sys.exit(main())
