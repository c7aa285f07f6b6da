"""Recording retention (issue 16): old recordings go, the operator's other files and the new recording stay."""

from __future__ import annotations

import os
from pathlib import Path

import pytest
from hypothesis import given
from hypothesis import strategies as st

from companion.service._retention import RecordingFile, pattern_of, prune, select_expired

DAY = 86_400.0


def test_keep_count_keeps_the_newest() -> None:
    files = [RecordingFile(f"f{i}.rrd", mtime_s=100.0 + i) for i in range(5)]
    assert sorted(select_expired(files, keep_count=2, keep_days=0, now_s=200.0)) == ["f0.rrd", "f1.rrd", "f2.rrd"]


def test_keep_days_removes_only_the_old_ones() -> None:
    now = 10 * DAY
    files = [RecordingFile("old.rrd", now - 8 * DAY), RecordingFile("new.rrd", now - 1 * DAY)]
    assert select_expired(files, keep_count=None, keep_days=7, now_s=now) == ["old.rrd"]


def test_either_limit_deletes() -> None:
    now = 10 * DAY
    files = [RecordingFile("a.rrd", now - 9 * DAY), RecordingFile("b.rrd", now - 2), RecordingFile("c.rrd", now - 1)]
    assert sorted(select_expired(files, keep_count=1, keep_days=7, now_s=now)) == ["a.rrd", "b.rrd"]


@given(
    st.lists(st.tuples(st.integers(0, 50), st.floats(0, 1e6)), max_size=30, unique_by=lambda t: t[0]),
    st.integers(0, 10),
)
def test_never_more_than_keep_count_survive_and_the_newest_survive(entries, keep) -> None:  # type: ignore[no-untyped-def]
    files = [RecordingFile(f"r{n}.rrd", t) for n, t in entries]
    doomed = set(select_expired(files, keep_count=keep, keep_days=0, now_s=2e6))
    survivors = [f for f in files if f.name not in doomed]
    assert len(survivors) == min(keep, len(files))
    if survivors and doomed:
        assert min(f.mtime_s for f in survivors) >= max(f.mtime_s for f in files if f.name in doomed)


def test_pattern_of_templates() -> None:
    assert pattern_of("/var/lib/companion/flight-{time}.rrd") == "flight-*.rrd"
    assert pattern_of("flight.rrd") == "flight.rrd"


def test_prune_touches_only_matching_files_and_never_the_new_one(tmp_path: Path) -> None:
    for i in range(4):
        p = tmp_path / f"flight-2026120{i}.rrd"
        p.write_bytes(b"x" * (i + 1))
        os.utime(p, (1000.0 + i, 1000.0 + i))
    (tmp_path / "notes.txt").write_text("mine")
    (tmp_path / "other.rrd").write_bytes(b"y")
    new = tmp_path / "flight-20261216.rrd"
    new.write_bytes(b"")
    os.utime(new, (10.0, 10.0))  # oldest by time: still never deleted
    res = prune(str(tmp_path / "flight-{time}.rrd"), keep_count=2, keep_days=0, now_s=2000.0, exclude=str(new))
    assert sorted(res.deleted) == ["flight-20261200.rrd", "flight-20261201.rrd", "flight-20261202.rrd"]
    assert res.freed_bytes == 1 + 2 + 3 and res.errors == ()
    assert sorted(p.name for p in tmp_path.iterdir()) == [
        "flight-20261203.rrd",
        "flight-20261216.rrd",
        "notes.txt",
        "other.rrd",
    ]


def test_prune_off_by_default_and_for_fixed_names(tmp_path: Path) -> None:
    (tmp_path / "a.rrd").write_bytes(b"")
    assert prune(str(tmp_path / "flight-{time}.rrd"), keep_count=0, keep_days=0, now_s=0.0).deleted == ()
    assert prune(str(tmp_path / "a.rrd"), keep_count=1, keep_days=1, now_s=1e9).deleted == ()


def test_prune_reports_an_unreadable_directory(tmp_path: Path) -> None:
    res = prune(str(tmp_path / "missing" / "f-{time}.rrd"), keep_count=1, keep_days=0, now_s=0.0)
    assert res.deleted == () and len(res.errors) == 1


def test_negative_limits_are_refused() -> None:
    with pytest.raises(ValueError):
        select_expired([], keep_count=-1, keep_days=0, now_s=0.0)


def test_companion_run_prunes_old_recordings_and_says_where_it_records(tmp_path: Path) -> None:
    import signal
    import subprocess
    import sys
    import time

    for i in range(4):
        p = tmp_path / f"flight-2026010{i}T000000Z.rrd"
        p.write_bytes(b"x")
        os.utime(p, (1000.0 + i, 1000.0 + i))
    cfg = tmp_path / "c.toml"
    cfg.write_text(
        f'[link]\nendpoint = "udpin:127.0.0.1:0"\n[recording]\npath = "{tmp_path}/flight-{{time}}.rrd"\n'
        "keep_count = 2\n"
    )
    proc = subprocess.Popen(
        [sys.executable, "-m", "companion", "run", "--config", str(cfg)],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    try:
        deadline = time.monotonic() + 60
        while time.monotonic() < deadline and len(list(tmp_path.glob("flight-2026010*.rrd"))) > 1:
            time.sleep(0.1)
        time.sleep(0.5)
    finally:
        proc.send_signal(signal.SIGINT)
        _, err = proc.communicate(timeout=30)
    assert proc.returncode == 0, err
    old = sorted(p.name for p in tmp_path.glob("flight-2026010*.rrd"))
    assert old == ["flight-20260103T000000Z.rrd"]  # the newest old one, plus the new recording = keep_count 2
    assert f"recording to {tmp_path}/flight-" in err
    assert "deleted 3 old recording(s)" in err
    assert "waiting for the autopilot's HEARTBEAT on udpin:127.0.0.1:0" in err
    assert "Ctrl-C" in err
