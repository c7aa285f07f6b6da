"""Issue 13's hostile planner input, row by row, through ``companion plan`` as a subprocess (with a timeout).

Each row must give one line on stderr naming the field and the limit and exit code 2; in ``--batch`` the good
lines before and after it are still planned. The expected fields and limits are the documented bounds
(``MAX_*`` in ``companion/planner/_validate.py`` and ``_io.py``), written out here by hand, not read from the code.
"""

from __future__ import annotations

import json
import math
import os
import subprocess
import sys
from pathlib import Path

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from planner_helpers import scenario_dict

from companion.errors import ScenarioError
from companion.planner._io import plan_line
from companion.planner._validate import scenario_from_dict

COMPANION = [sys.executable, "-m", "companion"]
TIMEOUT_S = 120  # generous: a refused scenario answers in well under a second, but the machine is shared


def run(args: list[str], stdin: bytes | None = None) -> subprocess.CompletedProcess[bytes]:
    return subprocess.run(
        COMPANION + args,
        input=stdin,
        capture_output=True,
        timeout=TIMEOUT_S,
        env={**os.environ, "OPENBLAS_NUM_THREADS": "1"},
    )


def good_line(ident: str) -> bytes:
    return json.dumps(scenario_dict(id=ident)).encode()


DEEP = b"[" * 100000 + b"]" * 100000
# (row name, raw scenario bytes, text the one-line error must contain: field and limit)
ROWS: list[tuple[str, bytes, tuple[str, ...]]] = [
    ("deep nesting (issue row)", DEEP, ("scenario", "65536 bytes")),
    ("deep nesting under the size limit", b"[" * 5000 + b"]" * 5000, ("scenario", "nested 5000 deep", "8")),
    ("not UTF-8", b'{"id": "caf\xe9"}', ("scenario", "not UTF-8", "0xe9", "offset 11")),
    (
        "circle.east_m = 1e300",
        json.dumps(scenario_dict(**{"circle.east_m": 1e300})).encode(),
        ("circle.east_m", "1e+07 m"),
    ),
    (
        "accel_body_y_mps2 = [-1e9, 1e9]",
        json.dumps(scenario_dict(**{"limits.accel_body_y_mps2": [-1e9, 1e9]})).encode(),
        ("limits.accel_body_y_mps2", "100 m/s^2"),
    ),
    # 1e6 m east of a start at (-250, 433): 998567 m to the circle, needing 998567/30 + 2 pi 500/20 s > 432 s
    ("circle.east_m = 1e6", json.dumps(scenario_dict(**{"circle.east_m": 1e6})).encode(), ("circle", "432 s")),
    (
        "radius_m = 1e12",
        json.dumps(scenario_dict(**{"circle.radius_m": 1e12})).encode(),
        ("circle.radius_m", "1e+07 m"),
    ),
    ("unknown key cots", json.dumps(scenario_dict(cots="time")).encode(), ("cots", "unknown key")),
    (
        "unknown nested key",
        json.dumps(scenario_dict(**{"limits.r_min": 500})).encode(),
        ("limits.r_min", "unknown key"),
    ),
    (
        "integer too large for a float",
        json.dumps(scenario_dict(**{"start.north_m": 10**400})).encode(),
        ("start.north_m", "finite"),
    ),
]


@pytest.mark.parametrize(("name", "raw", "expected"), ROWS, ids=[r[0] for r in ROWS])
def test_each_row_is_one_line_and_exit_2(tmp_path: Path, name: str, raw: bytes, expected: tuple[str, ...]) -> None:
    f = tmp_path / "s.json"
    f.write_bytes(raw)
    proc = run(["plan", "--scenario", str(f), "--no-samples"])
    err = proc.stderr.decode().strip().splitlines()
    assert proc.returncode == 2, (name, proc.stderr)
    assert len(err) == 1, err
    for text in expected:
        assert text in err[0], (text, err[0])
    assert json.loads(proc.stdout)["status"] == "error"


def test_batch_goes_on_past_every_row(tmp_path: Path) -> None:
    """Good lines before, between and after every hostile row are planned; each bad row gets its error line."""
    lines = [good_line("first")]
    for _, raw, _ in ROWS:
        lines.append(raw)
    lines.append(good_line("last"))
    f = tmp_path / "b.jsonl"
    f.write_bytes(b"\n".join(lines) + b"\n")
    proc = run(["plan", "--batch", str(f), "--no-samples"])
    assert proc.returncode == 2
    out = [json.loads(x) for x in proc.stdout.decode().strip().splitlines()]
    assert len(out) == len(lines)
    assert out[0]["id"] == "first" and out[0]["status"] == "optimal"
    assert out[-1]["id"] == "last" and out[-1]["status"] == "optimal"
    assert all(p["status"] == "error" for p in out[1:-1])
    err = proc.stderr.decode().strip().splitlines()
    assert len(err) == len(ROWS)
    for i, (line, (_, _, expected)) in enumerate(zip(err, ROWS, strict=True)):
        assert line.startswith(f"companion plan: error: line {i + 2}: "), line
        for text in expected:
            assert text in line, (text, line)
    assert b"Traceback" not in proc.stderr


def test_batch_from_stdin_with_a_bad_byte_between_good_lines() -> None:
    stdin = good_line("a") + b"\n\xff\xfe\xfd\n" + good_line("b") + b"\n"
    proc = run(["plan", "--batch", "-", "--no-samples"], stdin=stdin)
    assert proc.returncode == 2
    out = [json.loads(x) for x in proc.stdout.decode().splitlines()]
    assert [p["status"] for p in out] == ["optimal", "error", "optimal"]
    assert "line 2: scenario: not UTF-8 (byte 0xff at offset 0)" in proc.stderr.decode()


def test_transfer_bound_is_what_the_header_derives() -> None:
    """432 s = 0.9 x 240 steps x 2 s; for the thesis' vehicle the gap may be (432 - 2 pi 500 / 20) x 30 m."""
    gap_max_m = (432.0 - 2 * math.pi * 500.0 / 20.0) * 30.0  # 8247.6 m
    start = {"north_m": 0.0, "east_m": 0.0, "v_north_mps": 20.0, "v_east_mps": 0.0}
    ok = scenario_dict(start=start, **{"circle.east_m": 500.0 + gap_max_m - 1.0})
    scenario_from_dict(ok)
    far = scenario_dict(start=start, **{"circle.east_m": 500.0 + gap_max_m + 1.0})
    with pytest.raises(ScenarioError, match=r"^circle: .*432 s .*at most 8247\.6 m"):
        scenario_from_dict(far)
    inside = scenario_dict(start=start, **{"circle.east_m": 0.0, "circle.radius_m": 500.0 + gap_max_m + 1.0})
    with pytest.raises(ScenarioError, match=r"^circle: "):
        scenario_from_dict(inside)


# -- property-based: hostile scenarios never traceback, never hang ---------------------------------------

HOSTILE_NUMBERS = st.one_of(
    st.floats(allow_nan=False, allow_infinity=False),
    st.sampled_from([0, -0.0, 1e-320, 1e300, -1e300, 1.7e308, 10**400, -(10**30), 2**63]),
    st.integers(min_value=-(10**20), max_value=10**20),
)
HOSTILE_VALUES = st.recursive(
    st.one_of(HOSTILE_NUMBERS, st.text(max_size=5), st.booleans(), st.none()),
    lambda inner: st.one_of(st.lists(inner, max_size=3), st.dictionaries(st.text(max_size=3), inner, max_size=3)),
    max_leaves=6,
)
FIELDS = [
    "start.north_m",
    "start.east_m",
    "start.v_north_mps",
    "start.v_east_mps",
    "circle.north_m",
    "circle.east_m",
    "circle.radius_m",
    "circle.direction",
    "limits.v_min_mps",
    "limits.v_max_mps",
    "limits.accel_body_x_mps2",
    "limits.accel_body_y_mps2",
    "limits.r_min_m",
    "cost",
    "id",
    "target",
    "start",
    "limits",
]


@st.composite
def hostile_scenarios(draw: st.DrawFn) -> dict[str, object]:
    overrides = draw(st.dictionaries(st.sampled_from(FIELDS), HOSTILE_VALUES, min_size=1, max_size=3))
    d = scenario_dict()
    for key, value in overrides.items():
        parts = key.split(".")
        node = d
        for p in parts[:-1]:
            if not isinstance(node.get(p), dict):  # an earlier override replaced the section
                break
            node = node[p]  # type: ignore[assignment]
        else:
            node[parts[-1]] = value
    return d


@settings(max_examples=300, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(hostile_scenarios())
def test_decoding_hostile_scenarios_raises_only_scenario_errors(d: dict[str, object]) -> None:
    """In process: decoding either refuses with a ScenarioError naming a field, or accepts a scenario inside
    the documented bounds (planning it is left to the subprocess test below)."""
    try:
        sc = scenario_from_dict(d)
    except ScenarioError as exc:
        assert exc.field and "\n" not in str(exc)
        return
    for x in (sc.start.north_m, sc.start.east_m, sc.circle.north_m, sc.circle.east_m, sc.circle.radius_m):
        assert math.isfinite(x) and abs(x) <= 1e7
    assert sc.limits.v_max_mps <= 400.0
    assert max(abs(a) for a in sc.limits.accel_body_x_mps2 + sc.limits.accel_body_y_mps2) <= 100.0


@settings(max_examples=200, deadline=None)
@given(st.binary(max_size=200))
def test_random_bytes_never_raise(raw: bytes) -> None:
    r = plan_line(raw)
    assert r.error is None or (r.bad_input and "\n" not in r.error)


@settings(
    max_examples=4, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture, HealthCheck.too_slow]
)
@given(st.lists(hostile_scenarios(), min_size=6, max_size=6))
def test_cli_batch_of_hostile_scenarios_answers_every_line(tmp_path: Path, batch: list[dict[str, object]]) -> None:
    """As a subprocess under a timeout: every line gets a plan line, every error is one line, no traceback."""
    lines = [json.dumps(d).encode() for d in batch] + [good_line("last")]
    f = tmp_path / "h.jsonl"
    f.write_bytes(b"\n".join(lines) + b"\n")
    proc = run(["plan", "--batch", str(f), "--no-samples"])
    assert proc.returncode in (0, 2), proc.stderr
    assert b"Traceback" not in proc.stderr
    out = [json.loads(x) for x in proc.stdout.decode().splitlines()]
    assert len(out) == len(lines) and out[-1]["status"] == "optimal"
    errors = proc.stderr.decode().splitlines()
    assert len(errors) == sum(p["status"] == "error" for p in out)
    assert all(e.startswith("companion plan: error: line ") for e in errors)
