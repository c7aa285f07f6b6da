"""``companion plan`` as a subprocess: the JSON interface, batch mode and one-line errors."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest
from planner_helpers import scenario_dict

COMPANION = [sys.executable, "-m", "companion"]


def run(args: list[str], stdin: str | None = None) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        COMPANION + args,
        input=stdin,
        capture_output=True,
        text=True,
        timeout=600,
        env={**os.environ, "OPENBLAS_NUM_THREADS": "1"},
    )


def test_single_scenario(tmp_path: Path) -> None:
    f = tmp_path / "s.json"
    f.write_text(json.dumps(scenario_dict()))
    proc = run(["plan", "--scenario", str(f)])
    assert proc.returncode == 0, proc.stderr
    lines = proc.stdout.strip().splitlines()
    assert len(lines) == 1
    plan = json.loads(lines[0])
    assert plan["id"] == "t" and plan["status"] == "optimal" and plan["cost_kind"] == "distance"
    assert abs(plan["gap"]) < 0.005
    s = plan["samples"]
    assert len(s["t_s"]) == len(s["north_m"]) >= 2
    assert max(b - a for a, b in zip(s["t_s"], s["t_s"][1:], strict=False)) <= 2.0 + 1e-9


BAD = [
    ({"limits.v_min_mps": -1}, "limits.v_min_mps"),
    # v_min 0 declares a vehicle that can hover (issue 10 row 2); it must then be able to fly above the hover speed
    (
        {"limits.v_min_mps": 0, "limits.v_max_mps": 0.8, "start.v_north_mps": 0.5, "start.v_east_mps": 0.0},
        "limits.v_max_mps",
    ),
    ({"limits.v_min_mps": 40}, "limits.v_min_mps"),
    ({"limits.accel_body_x_mps2": [0.5, 3.0]}, "limits.accel_body_x_mps2"),
    ({"limits.accel_body_y_mps2": [-3.0, -1.0]}, "limits.accel_body_y_mps2"),
    ({"start.v_north_mps": 40.0}, "start"),
    ({"circle.radius_m": 200.0}, "circle.radius_m"),
    ({"circle.direction": "sideways"}, "circle.direction"),
    ({"cost": "fuel"}, "cost"),
    ({"start.north_m": "x"}, "start.north_m"),
]


def test_batch_mode_reports_each_bad_line_and_goes_on(tmp_path: Path) -> None:
    lines = [json.dumps(scenario_dict(id="good1"))]
    for i, (override, _) in enumerate(BAD):
        lines.append(json.dumps(scenario_dict(id=f"bad{i}", **override)))
    lines.append("{not json")
    lines.append('{"id": "nan", "start": {"north_m": NaN}}')
    lines.append(json.dumps(scenario_dict(id="good2")))
    f = tmp_path / "b.jsonl"
    f.write_text("\n".join(lines) + "\n")
    proc = run(["plan", "--batch", str(f), "--no-samples"])
    assert proc.returncode == 2
    out = [json.loads(x) for x in proc.stdout.strip().splitlines()]
    assert len(out) == len(lines)
    assert out[0]["status"] == "optimal" and out[-1]["status"] == "optimal"
    errors = proc.stderr.strip().splitlines()
    assert len(errors) == len(BAD) + 2
    for i, (_, field) in enumerate(BAD):
        assert out[i + 1]["status"] == "error" and out[i + 1]["id"] == f"bad{i}"
        assert field in out[i + 1]["message"], out[i + 1]["message"]
        assert field in errors[i]
    assert "malformed JSON" in errors[-2] and "NaN" in errors[-1]
    assert "Traceback" not in proc.stderr


@pytest.mark.parametrize(
    ("override", "field", "limit"),
    [
        ({"limits.v_min_mps": -1}, "limits.v_min_mps", ">= 0"),
        ({"circle.radius_m": 100.0}, "circle.radius_m", "turn radius 500"),
        ({"start.v_east_mps": 1e300}, "start", "v_max_mps=30"),
    ],
)
def test_single_bad_scenario_is_one_line_and_exit_2(
    tmp_path: Path, override: dict[str, object], field: str, limit: str
) -> None:
    f = tmp_path / "s.json"
    f.write_text(json.dumps(scenario_dict(**override)))
    proc = run(["plan", "--scenario", str(f)])
    assert proc.returncode == 2
    err = proc.stderr.strip().splitlines()
    assert len(err) == 1 and field in err[0] and limit in err[0], err
    assert json.loads(proc.stdout)["status"] == "error"


def test_thesis_set() -> None:
    proc = run(["plan", "--thesis", "--no-samples"])
    assert proc.returncode == 0, proc.stderr
    plans = [json.loads(x) for x in proc.stdout.strip().splitlines()]
    assert [p["id"] for p in plans] == [f"thesis{a:+d}" for a in (-90, -75, -60, -45, -30, -15, 0, 15, 30, 45, 60)]
    assert all(p["status"] == "optimal" and abs(p["gap"]) < 0.005 for p in plans)
