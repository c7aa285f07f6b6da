"""`companion install-service`: the systemd unit and example configuration for *this* installation.

The unit in ``deploy/companion.service`` assumes ``/opt/companion/.venv``; a wheel or pipx user has the
``companion`` executable elsewhere. This prints the unit with ``ExecStart`` pointing at the executable of the
installation it runs from (or writes it, with the example configuration, into a directory). The files come from
``<prefix>/share/companion/deploy`` (installed with the wheel) or ``deploy/`` of a source checkout.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

HELP = "print (or write) the systemd unit and example configuration for this installation"
EXAMPLES = """examples:
  companion install-service                                  # print the unit for this installation
  sudo companion install-service --write /etc/systemd/system --config-dir /etc/companion
  sudo systemctl daemon-reload && sudo systemctl enable --now companion"""

UNIT = "companion.service"
CONFIG = "companion.toml"
DEFAULT_CONFIG_DIR = "/etc/companion"


def configure(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "--write",
        metavar="DIR",
        help="write the unit into DIR (and the example configuration into "
        "--config-dir unless a configuration is already there) instead of printing it",
    )
    parser.add_argument(
        "--config-dir", metavar="DIR", default=DEFAULT_CONFIG_DIR, help="where the unit reads its configuration"
    )
    parser.add_argument("--force", action="store_true", help="overwrite an existing unit")


def deploy_dir() -> Path:
    """Where the packaged unit and example configuration are (ConfigError if this installation has none)."""
    from companion.errors import ConfigError

    candidates = [Path(sys.prefix) / "share" / "companion" / "deploy", Path(__file__).resolve().parents[2] / "deploy"]
    for d in candidates:
        if (d / UNIT).is_file() and (d / CONFIG).is_file():
            return d
    raise ConfigError("install-service", f"no {UNIT} found in {', '.join(map(str, candidates))}: reinstall the package")


def executable() -> Path:
    """The ``companion`` command of the installation this runs from."""
    exe = Path(sys.executable).parent / "companion"
    if exe.exists():
        return exe
    import shutil

    found = shutil.which("companion")
    return Path(found) if found else exe


def render_unit(template: str, *, exe: Path, config_dir: str) -> str:
    """The unit with ExecStart (and its documentation link) for ``exe`` and ``config_dir``."""
    lines = []
    for line in template.splitlines():
        if line.startswith("ExecStart="):
            line = f"ExecStart={exe} run --config {config_dir.rstrip('/')}/{CONFIG}"
        elif line.startswith("Documentation=file://"):
            line = "Documentation=https://pypi.org/project/companion-guidance/"
        lines.append(line)
    return "\n".join(lines) + "\n"


def run(args: argparse.Namespace) -> int:
    from companion.errors import ConfigError

    src = deploy_dir()
    unit = render_unit((src / UNIT).read_text(encoding="utf-8"), exe=executable(), config_dir=args.config_dir)
    if not args.write:
        sys.stdout.write(unit)
        return 0
    out = Path(args.write)
    if not out.is_dir():
        raise ConfigError("--write", f"{out} is not a directory")
    target = out / UNIT
    if target.exists() and not args.force:
        raise ConfigError("--write", f"{target} exists (use --force to overwrite)")
    target.write_text(unit, encoding="utf-8")
    print(f"wrote {target}")
    config_dir = Path(args.config_dir)
    config = config_dir / CONFIG
    if config.exists():
        print(f"kept {config} (already there)")
    else:
        config_dir.mkdir(parents=True, exist_ok=True)
        config.write_text((src / CONFIG).read_text(encoding="utf-8"), encoding="utf-8")
        print(f"wrote {config} (the example configuration: edit [link] and [limits] for your vehicle)")
    print(
        "next: useradd --system --home /var/lib/companion companion; systemctl daemon-reload; "
        "systemctl enable --now companion"
    )
    return 0
