"""The command-line habits a drone engineer brings from MAVProxy, MAVSDK and PX4 tools (issue 16).

Each test runs the real entry point as a subprocess (what a user types), except where only the parse is in question.
"""

from __future__ import annotations

import os
import signal
import socket
import subprocess
import sys
import time

import pytest

from companion.cli import SUBCOMMANDS
from companion.cli import build_parser as companion_parser
from sitl_bridge.cli import build_parser as bridge_parser

PY = sys.executable


def _run(*argv: str, timeout: float = 60.0) -> subprocess.CompletedProcess[str]:
    return subprocess.run([PY, *argv], capture_output=True, text=True, timeout=timeout)


def test_version_on_both_commands() -> None:
    for module in ("companion", "sitl_bridge"):
        r = _run("-m", module, "--version")
        assert r.returncode == 0, r.stderr
        assert r.stdout.split()[1][0].isdigit(), r.stdout


def test_an_unknown_flag_prints_the_subcommands_usage() -> None:
    r = _run("-m", "companion", "plan", "--thesis", "--no-such-flag")
    assert r.returncode == 2
    assert r.stderr.startswith("usage: companion plan"), r.stderr
    assert "unrecognized arguments: --no-such-flag" in r.stderr


@pytest.mark.parametrize("name", SUBCOMMANDS)
def test_every_subcommand_has_examples_and_verbosity(name: str) -> None:
    _, parsers = companion_parser()
    text = parsers[name].format_help()
    assert "examples:" in text and f"companion {name}" in text.split("examples:")[1]
    for flag in ("-v, --verbose", "-q, --quiet", "--log-level LEVEL"):
        assert flag in text


@pytest.mark.parametrize("name", ["sim", "relay"])
def test_sitl_bridge_subcommands_have_examples_and_verbosity(name: str) -> None:
    _, parsers = bridge_parser()
    text = parsers[name].format_help()
    assert f"sitl-bridge {name}" in text.split("examples:")[1]
    assert "-v, --verbose" in text and "--log-level LEVEL" in text


def test_verbosity_resolves_to_one_level() -> None:
    parser, _ = companion_parser()
    from companion._cli._args import log_level

    assert log_level(parser.parse_args(["plan", "--thesis"])) == "warning"
    assert log_level(parser.parse_args(["plan", "--thesis", "-v"])) == "info"
    assert log_level(parser.parse_args(["plan", "--thesis", "-vv"])) == "debug"
    assert log_level(parser.parse_args(["plan", "--thesis", "-q"])) == "error"
    assert log_level(parser.parse_args(["plan", "--thesis", "-v", "--log-level", "error"])) == "error"
    assert log_level(parser.parse_args(["run"])) == "info"  # the service logs what it does by default


@pytest.mark.parametrize("value", ["-500,0", "-500,-20.5", "-1e3,2", "-.5,3"])
def test_negative_comma_lists_are_values(value: str) -> None:
    parser, _ = companion_parser()
    assert parser.parse_args(["orbit", "--local", value, "--radius", "200"]).local == value


def test_orbit_with_a_negative_centre_reaches_the_link() -> None:
    # nobody answers on this port: the command must get as far as waiting for the ACK (exit 1), not fail to parse (2)
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as sink:
        sink.bind(("127.0.0.1", 0))
        port = sink.getsockname()[1]
        r = _run(
            "-m",
            "companion",
            "orbit",
            "--local",
            "-500,0",
            "--radius",
            "200",
            "--timeout",
            "0.3",
            "--endpoint",
            f"udpout:127.0.0.1:{port}",
        )
        sink.settimeout(5.0)
        data, _ = sink.recvfrom(4096)
    assert r.returncode == 1, r.stderr
    assert "expected one argument" not in r.stderr
    assert data[:1] == b"\xfd"  # a MAVLink 2 frame went out


def test_sim_accepts_ardupilots_default_sitl_home() -> None:
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as sink:
        sink.bind(("127.0.0.1", 0))
        port = sink.getsockname()[1]
        proc = subprocess.Popen(
            [
                PY,
                "-m",
                "sitl_bridge",
                "sim",
                "--flavor",
                "ardupilot",
                "--vehicle",
                "copter",
                "--home",
                "-35.363261,149.165230,584",
                "--endpoint",
                f"udpout:127.0.0.1:{port}",
            ],
            stdout=subprocess.PIPE,
            stderr=subprocess.PIPE,
            text=True,
        )
        try:
            assert proc.stdout is not None
            deadline = time.monotonic() + 60.0
            line = ""
            while time.monotonic() < deadline and "ready" not in line:
                line = proc.stdout.readline()
                if not line and proc.poll() is not None:
                    break
            assert "ready" in line
        finally:
            proc.send_signal(signal.SIGTERM)
            proc.communicate(timeout=30)
    assert proc.returncode == 0


def test_logging_flags_reach_the_subcommand() -> None:
    env = dict(os.environ)
    r = subprocess.run(
        [PY, "-m", "companion", "plan", "--thesis", "--no-samples", "-q"],
        capture_output=True,
        text=True,
        timeout=300,
        env=env,
    )
    assert r.returncode == 0, r.stderr
    assert r.stdout.count("\n") == 11
