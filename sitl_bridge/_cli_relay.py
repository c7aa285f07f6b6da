"""`sitl-bridge relay` (not yet implemented)."""

from __future__ import annotations

import argparse
import sys

HELP = "relay (not yet implemented)"


def configure(parser: argparse.ArgumentParser) -> None:
    pass


def run(args: argparse.Namespace) -> int:
    print("sitl-bridge relay: not implemented yet", file=sys.stderr)
    return 1
