"""``sitl-bridge`` command line: ``sim`` (the simulated vehicle) and ``relay`` (the fault-injecting relay)."""

from __future__ import annotations

import argparse
import importlib
import sys
from collections.abc import Sequence

SUBCOMMANDS = {"sim": "sitl_bridge._cli_sim", "relay": "sitl_bridge._cli_relay"}


def main(argv: Sequence[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="sitl-bridge", description="Loopback MAVLink simulator and relay.")
    sub = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")
    for name, path in SUBCOMMANDS.items():
        module = importlib.import_module(path)
        p = sub.add_parser(name, help=module.HELP, description=module.HELP)
        module.configure(p)
        p.set_defaults(_run=module.run)
    args = parser.parse_args(argv)
    try:
        return int(args._run(args))
    except KeyboardInterrupt:
        return 130


if __name__ == "__main__":
    sys.exit(main())
