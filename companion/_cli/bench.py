"""`companion bench` (not yet implemented)."""

from __future__ import annotations

import argparse
import sys

HELP = "bench (not yet implemented)"


def configure(parser: argparse.ArgumentParser) -> None:
    pass


def run(args: argparse.Namespace) -> int:
    print("companion bench: not implemented yet", file=sys.stderr)
    return 1
