"""`companion keygen FILE`: write a new MAVLink 2 signing key (64 hex characters, mode 0600)."""

from __future__ import annotations

import argparse

HELP = "write a new MAVLink 2 signing key to FILE (64 hex characters, mode 0600; never overwrites)"
EXAMPLES = """examples:
  companion keygen /etc/companion/signing.key      # then [security] signing_key_file = "/etc/companion/signing.key"
  companion orbit --local 0,1500 --radius 500 --signing-key-file ~/.config/companion/signing.key"""


def configure(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("file", metavar="FILE", help="where to write the key (must not exist)")


def run(args: argparse.Namespace) -> int:
    from companion.service._signing import generate_key_file

    generate_key_file(args.file)
    print(
        f"companion keygen: wrote a new key to {args.file} (mode 0600); give the autopilot the same key "
        "(docs/security.md)"
    )
    return 0
