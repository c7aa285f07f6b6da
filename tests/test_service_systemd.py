"""Deployment: the unit file verifies, sd_notify READY/WATCHDOG reach a fake NOTIFY_SOCKET, SIGTERM exits 0 fast."""

from __future__ import annotations

import os
import shutil
import signal
import socket
import subprocess
import sys
import time
from pathlib import Path

import pytest

from companion.service._sdnotify import SdNotifier

ROOT = Path(__file__).resolve().parents[1]
UNIT = ROOT / "deploy" / "companion.service"
COMPANION = Path(sys.executable).with_name("companion")
SYSTEMD_ANALYZE = shutil.which("systemd-analyze") or "/usr/bin/systemd-analyze"


def render_unit(dest_dir: Path) -> Path:
    """The unit with ExecStart pointing at this checkout's venv (what an install step does with its own path)."""
    text = UNIT.read_text()
    assert "ExecStart=/opt/companion/.venv/bin/companion " in text
    text = text.replace("ExecStart=/opt/companion/.venv/bin/companion ", f"ExecStart={COMPANION} ")
    out = dest_dir / "companion.service"
    out.write_text(text)
    return out


@pytest.mark.skipif(not Path(SYSTEMD_ANALYZE).exists(), reason="systemd-analyze not installed")
def test_unit_verifies_clean(tmp_path: Path) -> None:
    unit = render_unit(tmp_path)
    proc = subprocess.run([SYSTEMD_ANALYZE, "verify", str(unit)], capture_output=True, text=True, timeout=60)
    assert proc.returncode == 0, proc.stderr
    noise = [line for line in proc.stderr.splitlines() if "companion.service" in line]
    assert noise == [], noise


def test_unit_has_the_required_settings() -> None:
    text = UNIT.read_text()
    for line in (
        "Type=notify",
        "WatchdogSec=",
        "Restart=on-failure",
        "User=companion",
        "SupplementaryGroups=dialout",
        "StateDirectory=companion",
        "NoNewPrivileges=yes",
        "ProtectSystem=strict",
        "RestartPreventExitStatus=2",
    ):
        assert line in text, line


def _fake_notify_socket(tmp_path: Path) -> tuple[socket.socket, str]:
    path = str(tmp_path / "notify.sock")
    sock = socket.socket(socket.AF_UNIX, socket.SOCK_DGRAM)
    sock.bind(path)
    sock.settimeout(10.0)
    return sock, path


def test_sdnotifier_sends_datagrams_and_never_raises(tmp_path: Path) -> None:
    sock, path = _fake_notify_socket(tmp_path)
    with sock:
        n = SdNotifier(path, watchdog_usec=2_000_000)
        assert n.watchdog_s == 2.0
        n.ready("idle")
        assert sock.recv(4096) == b"READY=1\nSTATUS=idle"
        n.watchdog()
        assert sock.recv(4096) == b"WATCHDOG=1"
    os.unlink(path)
    n.watchdog()  # the socket is gone: counted, not raised
    assert n.errors == 1
    n.close()
    SdNotifier(None).ready("x")  # not under systemd: a no-op


def test_run_notifies_ready_and_watchdog_then_sigterm_exits_0_quickly(tmp_path: Path) -> None:
    sock, path = _fake_notify_socket(tmp_path)
    env = dict(os.environ, NOTIFY_SOCKET=path, WATCHDOG_USEC="400000")
    proc = subprocess.Popen(
        [
            str(COMPANION),
            "run",
            "--config",
            str(ROOT / "deploy" / "companion.toml"),
            "--endpoint",
            "udpin:127.0.0.1:0",
            "--recording",
            "",
        ],
        env=env,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    try:
        with sock:
            got: list[str] = []
            deadline = time.monotonic() + 20
            while time.monotonic() < deadline and not ("READY=1" in "".join(got) and got.count("WATCHDOG=1") >= 2):
                got.append(sock.recv(4096).decode())
            joined = "\n".join(got)
            assert "READY=1" in joined and "STATUS=" in joined
            assert got.count("WATCHDOG=1") >= 2
            t0 = time.monotonic()
            proc.send_signal(signal.SIGTERM)
            _, err = proc.communicate(timeout=10)
            elapsed = time.monotonic() - t0
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.communicate()
    assert proc.returncode == 0, err
    assert elapsed < 2.0
