"""`companion report` (not yet implemented)."""

from __future__ import annotations

import argparse
import sys

HELP = "report (not yet implemented)"


def configure(parser: argparse.ArgumentParser) -> None:
    pass


def run(args: argparse.Namespace) -> int:
    print("companion report: not implemented yet", file=sys.stderr)
    return 1
