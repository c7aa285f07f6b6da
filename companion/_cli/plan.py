"""`companion plan` (not yet implemented)."""

from __future__ import annotations

import argparse
import sys

HELP = "plan (not yet implemented)"


def configure(parser: argparse.ArgumentParser) -> None:
    pass


def run(args: argparse.Namespace) -> int:
    print("companion plan: not implemented yet", file=sys.stderr)
    return 1
