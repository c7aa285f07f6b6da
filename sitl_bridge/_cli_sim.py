"""`sitl-bridge sim` (not yet implemented)."""

from __future__ import annotations

import argparse
import sys

HELP = "sim (not yet implemented)"


def configure(parser: argparse.ArgumentParser) -> None:
    pass


def run(args: argparse.Namespace) -> int:
    print("sitl-bridge sim: not implemented yet", file=sys.stderr)
    return 1
