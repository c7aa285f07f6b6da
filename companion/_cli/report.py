"""`companion report FILE.rrd --out DIR`: PNG plots and a Markdown summary, from the recording alone."""

from __future__ import annotations

import argparse
import sys

HELP = "write PNG plots and a Markdown summary of a recorded flight (.rrd)"


def configure(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("recording", metavar="FILE.rrd", help="a recording written by `companion run/demo --record`")
    parser.add_argument("--out", metavar="DIR", required=True, help="directory for the PNGs and summary.md")
    parser.add_argument(
        "--strict",
        action="store_true",
        help="exit 1 if a number differs from the summary the flight stored in the recording",
    )


def run(args: argparse.Namespace) -> int:
    from companion._cli._args import require_module

    require_module("matplotlib", extra="report", command="report")
    from companion.recording._report import write_report

    report = write_report(args.recording, args.out)  # a bad FILE raises ConfigError -> exit 2
    for path in report.files:
        print(path)
    if report.stored is None:
        print("companion report: the recording holds no stored summary to cross-check", file=sys.stderr)
    elif report.mismatches:
        print(f"companion report: differs from the stored summary: {', '.join(report.mismatches)}", file=sys.stderr)
        return 1 if args.strict else 0
    return 0
