"""What every subcommand of ``companion`` and ``sitl-bridge`` shares: the parser class, verbosity, version.

- :class:`ArgumentParser` reads a value that starts with a minus sign and a digit as a value, not a flag, so
  comma lists with negative numbers work as typed: ``companion orbit --local -500,0``, ``sitl-bridge sim --home
  -35.363261,149.165230,584`` (ArduPilot's default SITL home). argparse alone takes only a lone negative number
  (``-5``) as a value, and ``-500,0`` as an unknown flag.
- :func:`add_verbosity` gives a subcommand ``-v/--verbose`` (repeatable), ``-q/--quiet`` and ``--log-level``;
  :func:`log_level` turns them into one level, and :func:`configure_logging` sets the root logger once.
- :class:`HelpFormatter` shows defaults (only where there is one) and keeps epilog examples as written.
"""

from __future__ import annotations

import argparse
import logging
import re
import sys
from typing import Any

__all__ = [
    "LOG_LEVELS",
    "ArgumentParser",
    "HelpFormatter",
    "add_verbosity",
    "configure_logging",
    "log_level",
    "reject_extras",
    "require_module",
]

LOG_LEVELS = ("debug", "info", "warning", "error")

#: a number, or a comma list of numbers, that starts with a minus sign: ``-5``, ``-.5``, ``-500,0``, ``-1e3,2``
_NEGATIVE_VALUE = re.compile(r"^-(\d|\.\d)[0-9eE.+\-]*(,[0-9eE.+\-]*)*$")


class HelpFormatter(argparse.RawDescriptionHelpFormatter):
    """Raw description and epilog (examples stay as written); ``(default: X)`` added where a default exists."""

    def _get_help_string(self, action: argparse.Action) -> str:
        text = action.help or ""
        default = action.default
        if (
            "%(default)" not in text
            and "(default" not in text
            and default not in (None, False, argparse.SUPPRESS, "")
            and not isinstance(action, argparse._HelpAction | argparse._VersionAction)
            and (action.option_strings or action.nargs in (argparse.OPTIONAL, argparse.ZERO_OR_MORE))
        ):
            text += " (default: %(default)s)"
        return text


class ArgumentParser(argparse.ArgumentParser):
    """argparse with negative comma lists read as values (see the module header) and our help formatter."""

    def __init__(self, *args: Any, **kwargs: Any) -> None:
        kwargs.setdefault("formatter_class", HelpFormatter)
        super().__init__(*args, **kwargs)
        # argparse decides "is this a negative number, hence a value?" with this pattern (CPython 3.10-3.13)
        self._negative_number_matcher = _NEGATIVE_VALUE


def add_verbosity(parser: argparse.ArgumentParser, *, default: str = "warning") -> None:
    """``-v/--verbose`` (info; twice: debug), ``-q/--quiet`` (errors only), ``--log-level LEVEL``."""
    group = parser.add_argument_group("logging")
    group.add_argument("-v", "--verbose", action="count", default=0, help="more log output (-vv: debug)")
    group.add_argument("-q", "--quiet", action="store_true", help="errors only")
    group.add_argument(
        "--log-level",
        choices=LOG_LEVELS,
        default=None,
        metavar="LEVEL",
        help=f"one of {', '.join(LOG_LEVELS)} (default: {default}; overrides -v/-q)",
    )
    parser.set_defaults(_default_log_level=default)


def log_level(args: argparse.Namespace) -> str:
    """The level asked for: ``--log-level`` if given, else ``-q`` (error), ``-vv`` (debug), ``-v`` (info), else the
    subcommand's default."""
    if getattr(args, "log_level", None):
        return str(args.log_level)
    if getattr(args, "quiet", False):
        return "error"
    verbose = int(getattr(args, "verbose", 0) or 0)
    if verbose >= 2:
        return "debug"
    if verbose == 1:
        return "info"
    return str(getattr(args, "_default_log_level", "warning"))


def configure_logging(
    args: argparse.Namespace, *, fmt: str = "%(asctime)s %(levelname)s %(name)s: %(message)s"
) -> None:
    """Root logger to stderr at :func:`log_level`; the resolved level is stored back as ``args.log_level``."""
    level = log_level(args)
    args.log_level = level
    logging.basicConfig(level=level.upper(), stream=sys.stderr, format=fmt)


def reject_extras(parsers: dict[str, argparse.ArgumentParser], command: str | None, extras: list[str]) -> None:
    """Unknown arguments are reported with the *subcommand's* usage (argparse reports them with the top level's)."""
    if extras:
        parser = parsers.get(command or "")
        if parser is None:
            return
        parser.error(f"unrecognized arguments: {' '.join(extras)}")


def require_module(module: str, *, extra: str, command: str) -> None:
    """A clear one-line error (exit 2) when an optional dependency of ``command`` is not installed."""
    import importlib.util

    from companion.errors import ConfigError

    try:
        found = importlib.util.find_spec(module) is not None
    except (ImportError, ValueError):  # a broken install counts as missing
        found = False
    if not found:
        raise ConfigError(
            command, f"needs {module}, which this installation lacks: pip install 'companion-guidance[{extra}]'"
        )
