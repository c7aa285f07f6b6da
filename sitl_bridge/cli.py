"""``sitl-bridge`` command line: ``sim`` (the simulated vehicle) and ``relay`` (the fault-injecting relay).

Same habits as ``companion``'s (:mod:`companion._cli._args`): ``--version``, ``-v/-q/--log-level`` on every
subcommand, negative comma lists read as values (``--home -35.363261,149.165230,584``), examples in ``--help``,
and an unknown flag reported with the subcommand's usage.
"""

from __future__ import annotations

import argparse
import importlib
import sys
from collections.abc import Sequence

from companion._cli._args import ArgumentParser, add_verbosity, configure_logging, reject_extras

#: one module per subcommand in :mod:`sitl_bridge._cli`, as ``companion``'s are in :mod:`companion._cli`
SUBCOMMANDS = {"sim": "sitl_bridge._cli.sim", "relay": "sitl_bridge._cli.relay"}

EXAMPLES: dict[str, str] = {
    "sim": """examples:
  sitl-bridge sim --flavor px4 --vehicle copter --endpoint udpout:127.0.0.1:14540
  sitl-bridge sim --flavor ardupilot --vehicle copter --home -35.363261,149.165230,584 --endpoint udpin:127.0.0.1:14550
  sitl-bridge sim --speedup 10 --wind 3,-2 --endpoint udpout:127.0.0.1:14540 --endpoint udpout:127.0.0.1:14550""",
    "relay": """examples:
  sitl-bridge relay --a udpin:127.0.0.1:14640 --b udpout:127.0.0.1:14540 --loss 0.1 --delay-ms 40
  sitl-bridge relay --a udpin:127.0.0.1:0 --b udpout:127.0.0.1:14540 --outage 10:5 --seed 7""",
}


def build_parser() -> tuple[argparse.ArgumentParser, dict[str, argparse.ArgumentParser]]:
    from sitl_bridge import __version__

    parser = ArgumentParser(prog="sitl-bridge", description="Loopback MAVLink simulator and relay.")
    parser.add_argument("--version", action="version", version=f"%(prog)s {__version__}")
    sub = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")
    parsers: dict[str, argparse.ArgumentParser] = {}
    for name, path in SUBCOMMANDS.items():
        module = importlib.import_module(path)
        epilog = getattr(module, "EXAMPLES", None) or EXAMPLES.get(name)
        p = sub.add_parser(name, help=module.HELP, description=module.HELP, epilog=epilog)
        module.configure(p)
        add_verbosity(p, default=getattr(module, "DEFAULT_LOG_LEVEL", "warning"))
        p.set_defaults(_run=module.run)
        parsers[name] = p
    return parser, parsers


def main(argv: Sequence[str] | None = None) -> int:
    parser, parsers = build_parser()
    args, extras = parser.parse_known_args(argv)
    reject_extras(parsers, args.command, extras)
    configure_logging(args)
    try:
        return int(args._run(args))
    except KeyboardInterrupt:
        return 130


if __name__ == "__main__":
    sys.exit(main())
