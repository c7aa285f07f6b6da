"""A lean install (issue 16): what each extra brings, the service without mavsdk or matplotlib, the unit shipped."""

from __future__ import annotations

import importlib.metadata
import subprocess
import sys
import textwrap
from pathlib import Path

from packaging.requirements import Requirement

from companion._cli.install_service import render_unit

ROOT = Path(__file__).resolve().parents[1]
DIST = "companion-guidance"

#: imports made impossible in the child interpreter, as if the package were not installed
BLOCK = textwrap.dedent(
    """
    import sys
    class _Block:
        def find_spec(self, name, path=None, target=None):
            if name.split(".")[0] in {blocked!r}:
                raise ModuleNotFoundError(f"No module named {{name!r}} (blocked by the test)")
            return None
    sys.meta_path.insert(0, _Block())
    """
)


def _requirements() -> list[Requirement]:
    return [Requirement(r) for r in importlib.metadata.requires(DIST) or []]


def test_mavsdk_and_matplotlib_are_extras_not_runtime_dependencies() -> None:
    runtime = {r.name for r in _requirements() if r.marker is None or "extra" not in str(r.marker)}
    assert "mavsdk" not in runtime and "matplotlib" not in runtime
    assert {"numpy", "scipy", "pymavlink"} <= runtime
    by_extra = {r.name: str(r.marker) for r in _requirements() if r.marker is not None and "extra" in str(r.marker)}
    assert 'extra == "test"' in by_extra["mavsdk"]
    assert 'extra == "report"' in by_extra["matplotlib"]


def _run_blocked(code: str, blocked: set[str]) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        [sys.executable, "-c", BLOCK.format(blocked=blocked) + code],
        capture_output=True,
        text=True,
        timeout=300,
        cwd=ROOT,
    )


def test_the_service_and_planner_run_without_mavsdk_or_matplotlib() -> None:
    code = textwrap.dedent(
        """
        import asyncio
        from companion.cli import main
        from companion.service import CompanionCore, CompanionService, ServiceConfig
        CompanionCore(ServiceConfig())
        sys.exit(main(["plan", "--thesis", "--no-samples", "-q"]))
        """
    )
    r = _run_blocked(code, {"mavsdk", "matplotlib"})
    assert r.returncode == 0, r.stderr
    assert r.stdout.count("\\n") == 11 or r.stdout.count("\n") == 11


def test_report_without_matplotlib_says_which_extra_to_install(tmp_path: Path) -> None:
    code = f'from companion.cli import main; sys.exit(main(["report", "x.rrd", "--out", {str(tmp_path)!r}]))'
    r = _run_blocked(code, {"matplotlib"})
    assert r.returncode == 2
    assert "pip install 'companion-guidance[report]'" in r.stderr
    assert "Traceback" not in r.stderr


def test_install_service_points_the_unit_at_this_installation() -> None:
    r = subprocess.run(
        [sys.executable, "-m", "companion", "install-service", "--config-dir", "/etc/x"],
        capture_output=True,
        text=True,
        timeout=60,
    )
    assert r.returncode == 0, r.stderr
    exec_start = next(line for line in r.stdout.splitlines() if line.startswith("ExecStart="))
    assert exec_start == f"ExecStart={Path(sys.executable).parent / 'companion'} run --config /etc/x/companion.toml"
    # everything else is the unit in deploy/
    shipped = (ROOT / "deploy" / "companion.service").read_text(encoding="utf-8").splitlines()
    assert [x for x in r.stdout.splitlines() if not x.startswith(("ExecStart=", "Documentation="))] == [
        x for x in shipped if not x.startswith(("ExecStart=", "Documentation="))
    ]


def test_render_unit_replaces_only_the_command_line() -> None:
    out = render_unit(
        "[Service]\nExecStart=/opt/x run\nUser=companion\n", exe=Path("/usr/bin/companion"), config_dir="/etc/c/"
    )
    assert out == "[Service]\nExecStart=/usr/bin/companion run --config /etc/c/companion.toml\nUser=companion\n"


def test_the_wheel_ships_the_unit_and_the_example_configuration() -> None:
    text = (ROOT / "pyproject.toml").read_text(encoding="utf-8")
    assert '"share/companion/deploy" = ["deploy/companion.service", "deploy/companion.toml"]' in text
