"""`companion demo --flavor px4|ardupilot --vehicle plane` as a real subprocess over loopback UDP: the thesis
transfer flown by the fixed-wing executors on the simulator's PX4 fixed-wing and ArduPlane GUIDED models.

In lockstep (the demo's default; it was ``--speedup 10``, wall-clock, and failed under load: a stale position
after a 0.65 s host stall, a 130 m cross-track excursion), so the verdict cannot depend on the machine's load.

The PX4 plane is the demo's default (``companion demo`` with no flavour or vehicle): it is flown and judged,
with this file's bars too, by ``test_recording_demo.py::test_demo_flies_the_thesis_transfer`` (the same
simulated flight, with a recording); the ArduPlane is flown here, without one."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest

pytestmark = pytest.mark.slow
COMPANION = Path(sys.executable).parent / "companion"


@pytest.mark.parametrize("flavor", ["ardupilot"])
def test_plane_demo_flies_the_thesis_transfer(flavor: str, tmp_path: Path) -> None:
    summary = tmp_path / "summary.json"
    proc = subprocess.run(
        [
            str(COMPANION),
            "demo",
            "--flavor",
            flavor,
            "--vehicle",
            "plane",
            "--record",
            "",
            "--summary-json",
            str(summary),
        ],
        capture_output=True,
        text=True,
        timeout=600,
        check=False,
    )
    assert proc.returncode == 0, proc.stdout + proc.stderr
    assert f"companion demo: {flavor} plane" in proc.stdout and "transfer OK" in proc.stdout
    s = json.loads(summary.read_text())
    assert s["arrival_radius_error_m"] < 10.0
    assert abs(s["flown_length_m"] / s["planned_length_m"] - 1.0) < 0.03
    assert s["cross_track_m"]["p95"] < 10.0  # against the path the executor aimed at
