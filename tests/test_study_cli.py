"""``companion study tracking`` as a subprocess: a 20-run study, byte-identical CSVs whatever runs it (1 and 2
local workers, a real Dask ``LocalCluster`` on 127.0.0.1 with 2 worker processes), and ``--resume`` after the
study is killed midway (SIGINT and SIGKILL).

Runs are independent per (seed, run index), so the first k rows of the 20-run study are what a k-run study
must write, byte for byte, however it was executed or interrupted.
"""

from __future__ import annotations

import csv
import json
import os
import signal
import socket
import subprocess
import sys
import time
from collections.abc import Iterator
from pathlib import Path

import numpy as np
import pytest

COMPANION = [sys.executable, "-m", "companion"]
ENV = {**os.environ, "OPENBLAS_NUM_THREADS": "1", "OMP_NUM_THREADS": "1"}
# short runs (20 s, a plan every 10 s) from 700-900 m: the switching rule's slow time branch (closer than
# r_min to the circle's centre) seldom fires, which keeps the 20-run study to seconds
SHORT = ["--duration-s", "20", "--start-distance-m", "700", "900", "--seed", "5"]


def study(out: Path, runs: int, *extra: str, timeout: float = 600) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        [*COMPANION, "study", "tracking", "--runs", str(runs), "--out", str(out), *SHORT, *extra],
        capture_output=True,
        text=True,
        timeout=timeout,
        env=ENV,
    )


@pytest.fixture(scope="module")
def reference(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """The 20-run study, 2 local workers."""
    out = tmp_path_factory.mktemp("study20")
    proc = study(out, 20, "--workers", "2")
    assert proc.returncode == 0, proc.stderr
    return out


def rows(path: Path) -> list[str]:
    return path.read_text().splitlines(keepends=True)


def test_twenty_run_study_writes_every_output(reference: Path) -> None:
    lines = rows(reference / "runs.csv")
    assert len(lines) == 21 and [int(x.split(",")[0]) for x in lines[1:]] == list(range(20))
    with (reference / "runs.csv").open() as f:
        table = list(csv.DictReader(f))
    summary = json.loads((reference / "summary.json").read_text())
    assert summary["runs"] == 20
    for m in ("distance", "switching"):
        rho = np.array([float(r[f"{m}_rho_uav"]) for r in table])
        assert summary["methods"][m]["rho_uav"]["mean"] == pytest.approx(rho.mean(), abs=1e-12)
        assert summary["methods"][m]["share_rho_uav_above_60pct"]["runs"] == int((rho > 0.6).sum())
        assert all(r[f"{m}_plans"] == "2" for r in table)  # 20 s, a plan every 10 s
    assert all(r["distance_n_time"] == r["distance_n_speed"] == "0" for r in table)
    for k in ("time", "distance", "speed"):
        assert summary["branches"][k]["plans"] == sum(int(r[f"switching_n_{k}"]) for r in table)
    assert sum(summary["branches"][k]["plans"] for k in ("time", "distance", "speed")) == 40
    paired = summary["paired"]["rho_uav"]
    assert 0.0 <= paired["wilcoxon_p"] <= 1.0 and 0.0 <= paired["t_p"] <= 1.0
    md = (reference / "summary.md").read_text()
    assert "Wilcoxon" in md and "95 % CI" in md
    for png in ("fig5_5_indices", "fig5_6_hist_distance", "fig5_7_hist_switching", "example_run", "solve_times"):
        assert (reference / f"{png}.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    with (reference / "solve_times.csv").open() as f:
        times = list(csv.DictReader(f))
    assert all(float(t["solve_ms"]) > 0 for t in times)
    # one row per plan solved: every distance plan; a switching plan only once the rule has picked another cost
    # than distance (until then both missions fly the same states and the switching one takes the distance
    # mission's plan of the same scenario)
    keys = [(t["run"], t["method"], t["update"]) for t in times]
    assert len(set(keys)) == len(keys)
    assert sum(t["method"] == "distance" for t in times) == 20 * 2
    for r in table:
        sw = sorted(
            (t for t in times if t["run"] == r["run"] and t["method"] == "switching"), key=lambda t: t["update"]
        )
        n_distance = int(r["switching_n_distance"])
        assert len(sw) in {0: (2,), 1: (1, 2), 2: (0,)}[n_distance]
        # the first switching plan solved is the first one the rule did not solve with the distance cost
        assert not sw or sw[0]["cost_kind"] != "distance"
    assert summary["meta"]["plans_solved"] == len(times) < 20 * 2 * 2


def test_one_worker_gives_the_same_bytes(reference: Path, tmp_path: Path) -> None:
    proc = study(tmp_path, 6, "--workers", "1", "--no-figures")
    assert proc.returncode == 0, proc.stderr
    assert rows(tmp_path / "runs.csv") == rows(reference / "runs.csv")[:7]
    # --no-figures: the summary, no figure and no example run
    assert json.loads((tmp_path / "summary.json").read_text())["runs"] == 6
    assert not list(tmp_path.glob("*.png")) and "not drawn" in (tmp_path / "summary.md").read_text()


@pytest.fixture(scope="module")
def dask_scheduler() -> Iterator[str]:
    distributed = pytest.importorskip("distributed")  # the 'study' extra, which the 'test' extra installs
    cluster = distributed.LocalCluster(
        n_workers=2,
        threads_per_worker=1,
        processes=True,
        host="127.0.0.1",
        dashboard_address="127.0.0.1:0",  # None would still bind its HTTP routes to :8787, which may be taken
        worker_dashboard_address=None,
    )
    try:
        yield cluster.scheduler_address
    finally:
        cluster.close()


def test_dask_local_cluster_gives_the_same_bytes(reference: Path, tmp_path: Path, dask_scheduler: str) -> None:
    assert dask_scheduler.startswith("tcp://127.0.0.1:")
    proc = study(tmp_path, 6, "--scheduler", dask_scheduler, "--no-figures")
    assert proc.returncode == 0, proc.stderr
    assert rows(tmp_path / "runs.csv") == rows(reference / "runs.csv")[:7]


def test_plan_batch_on_the_dask_cluster_matches_in_process(tmp_path: Path, dask_scheduler: str) -> None:
    from planner_helpers import scenario_dict

    lines = [json.dumps(scenario_dict(id=f"s{i}", **{"circle.east_m": 1500.0 + 100 * i})) for i in range(4)]
    lines.insert(2, '{"cots": 1}')
    f = tmp_path / "b.jsonl"
    f.write_text("\n".join(lines) + "\n")
    outs = []
    for extra in ([], ["--scheduler", dask_scheduler], ["--workers", "2"]):
        proc = subprocess.run(
            [*COMPANION, "plan", "--batch", str(f), "--no-samples", *extra],
            capture_output=True,
            text=True,
            timeout=600,
            env=ENV,
        )
        assert proc.returncode == 2, proc.stderr  # the bad line
        plans = [json.loads(x) for x in proc.stdout.splitlines()]
        for p in plans:
            p.pop("solve_time_ms")  # wall clock
        outs.append(plans)
        assert proc.stderr.count("error:") == 1 and "line 3: cots: unknown key" in proc.stderr
    assert outs[0] == outs[1] == outs[2]
    assert [p["id"] for p in outs[0]] == ["s0", "s1", "", "s2", "s3"]


def _wait_rows(path: Path, n: int, proc: subprocess.Popen[bytes], timeout_s: float = 600) -> None:
    t0 = time.monotonic()
    while time.monotonic() - t0 < timeout_s:
        if path.exists() and len(path.read_bytes().splitlines()) >= n + 1:
            return
        assert proc.poll() is None, "study ended before it could be interrupted"
        time.sleep(0.2)
    raise AssertionError(f"{path} never reached {n} rows")


@pytest.mark.parametrize(
    ("sig", "workers"),
    [(signal.SIGINT, "1"), (signal.SIGTERM, "2"), (signal.SIGKILL, "2")],
    ids=["SIGINT", "SIGTERM", "SIGKILL"],
)
def test_killed_midway_then_resumed(reference: Path, tmp_path: Path, sig: signal.Signals, workers: str) -> None:
    runs = 8
    cmd = [*COMPANION, "study", "tracking", "--runs", str(runs), "--out", str(tmp_path), *SHORT, "--workers", workers]
    # SIGINT and SIGTERM: the study waits after its 2nd row for the signal (tests/_study_hold.py), so the signal lands
    # mid-study however busy the machine (under a load of 13-20 the 8-run study once finished, exit 0, before
    # the signal sent on seeing 2 rows arrived); SIGKILL: no wait, it may land mid-write or after the end
    if sig != signal.SIGKILL:
        cmd = [sys.executable, str(Path(__file__).with_name("_study_hold.py")), "2", *cmd[3:]]
    proc = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, env=ENV, start_new_session=True)
    try:
        _wait_rows(tmp_path / "runs.csv", 2, proc)
        if sig == signal.SIGKILL:
            os.killpg(proc.pid, signal.SIGKILL)  # the parent and its pool workers, mid-write or not
        else:
            proc.send_signal(sig)  # Ctrl-C or kill, to the parent only
        proc.wait(timeout=120)
    finally:
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGKILL)
            proc.wait()
        if proc.stderr is not None:
            proc.stderr.close()
    kept = rows(tmp_path / "runs.csv")
    if sig != signal.SIGKILL:
        assert proc.returncode == 130
        assert len(kept) == 1 + 2  # the header and the two rows written before the signal, no more
    else:
        assert 3 <= len(kept) <= runs + 1
    if sig == signal.SIGINT:  # once is enough: without --resume the directory is refused, nothing touched
        before = (tmp_path / "runs.csv").read_bytes()
        again = study(tmp_path, runs)
        assert again.returncode == 2 and "--resume" in again.stderr
        assert (tmp_path / "runs.csv").read_bytes() == before
    resumed = study(tmp_path, runs, "--resume", "--workers", "2", "--no-figures")
    assert resumed.returncode == 0, resumed.stderr
    assert rows(tmp_path / "runs.csv") == rows(reference / "runs.csv")[: runs + 1]

    # every plan solved has its one row, as in the study that was not interrupted (solve ms aside)
    def plans_solved(path: Path, n_runs: int) -> list[tuple[str, ...]]:
        with path.open() as f:
            keys = [tuple(t[c] for c in ("run", "method", "update", "cost_kind", "status")) for t in csv.DictReader(f)]
        return sorted(k for k in keys if int(k[0]) < n_runs)

    times = plans_solved(tmp_path / "solve_times.csv", runs + 1)
    assert sorted({int(t[0]) for t in times}) == list(range(runs))
    assert times == plans_solved(reference / "solve_times.csv", runs)


def test_resume_refuses_another_seed(reference: Path, tmp_path: Path) -> None:
    for name in ("runs.csv", "solve_times.csv", "study.json"):
        (tmp_path / name).write_bytes((reference / name).read_bytes())
    proc = subprocess.run(
        [
            *COMPANION,
            "study",
            "tracking",
            "--runs",
            "20",
            "--out",
            str(tmp_path),
            "--duration-s",
            "20",
            "--start-distance-m",
            "700",
            "900",
            "--seed",
            "6",
            "--resume",
        ],
        capture_output=True,
        text=True,
        timeout=600,
        env=ENV,
    )
    assert proc.returncode == 2 and "another seed" in proc.stderr
    assert len(proc.stderr.strip().splitlines()) == 1


def test_unreachable_scheduler_is_one_line_and_leaves_no_study(tmp_path: Path) -> None:
    pytest.importorskip("distributed")
    with socket.socket() as s:  # a port nobody listens on
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    out = tmp_path / "never"
    proc = study(out, 2, "--scheduler", f"tcp://127.0.0.1:{port}", timeout=120)
    assert proc.returncode == 2
    errors = [line for line in proc.stderr.splitlines() if "error" in line]
    assert len(errors) == 1 and "--scheduler: cannot connect" in errors[0]
    assert not (out / "runs.csv").exists()


@pytest.mark.parametrize(
    ("args", "field"),
    [
        (["--workers", "0"], "--workers"),
        (["--runs", "0"], "--runs"),
        (["--camera-half-angle-deg", "90"], "--camera-half-angle-deg"),
    ],
)
def test_bad_arguments_are_one_line(tmp_path: Path, args: list[str], field: str) -> None:
    cmd = [*COMPANION, "study", "tracking", "--out", str(tmp_path / "x"), "--runs", "2", *args]
    proc = subprocess.run(cmd, capture_output=True, text=True, timeout=120, env=ENV)
    assert proc.returncode == 2 and field in proc.stderr.strip().splitlines()[-1]
    assert "Traceback" not in proc.stderr
