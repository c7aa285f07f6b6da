"""`companion review` (not yet implemented)."""

from __future__ import annotations

import argparse
import sys

HELP = "review (not yet implemented)"


def configure(parser: argparse.ArgumentParser) -> None:
    pass


def run(args: argparse.Namespace) -> int:
    print("companion review: not implemented yet", file=sys.stderr)
    return 1
