"""``companion study tracking``: the thesis' Chapter 5 question, answered over many paired runs.

The shell around the pure mission model (:mod:`companion.study`): it submits one job per run to an
:class:`~concurrent.futures.Executor` (a local process pool, or a Dask cluster with ``--scheduler``; the same
code path, :mod:`companion.study._pool`), appends each run's row to ``DIR/runs.csv`` in run order as results
come back (at most a few rows per worker are ever held), and then writes the summary and figures.

An interrupted study keeps every row written: Ctrl-C or SIGTERM stops at once (the runs in flight are dropped), a lost
worker or cluster stops with exit code 1, a SIGKILL may leave half a line, which ``--resume`` cuts off before it
continues from the first missing run. ``--resume`` refuses a directory started with another seed or other
parameters (``DIR/study.json``). Exit codes: 0 done, 1 the study stopped (resumable), 2 bad arguments, 130 Ctrl-C.
"""

from __future__ import annotations

import argparse
import hashlib
import json
import math
import os
import signal
import sys
import time
from pathlib import Path
from typing import Any, TextIO

HELP = "mission studies: the thesis' Chapter 5 tracking study (switching vs distance-only transfers)"
EXAMPLES = """examples:
  companion study tracking --runs 1000 --seed 1 --out study/            # local pool, one worker per CPU
  companion study tracking --runs 1000 --seed 1 --out study/ --resume   # continue after Ctrl-C or a crash
  companion study tracking --runs 100000 --seed 1 --out big/ --scheduler tcp://10.0.0.5:8786   # a Dask cluster
  companion study tracking --runs 200 --out city/ --geojson buildings.geojson --units wgs84"""


def configure(parser: argparse.ArgumentParser) -> None:
    sub = parser.add_subparsers(dest="study", required=True, metavar="STUDY")
    p = sub.add_parser(
        "tracking",
        help="paired runs of the target-tracking mission, distance vs switching cost",
        description="paired runs of the target-tracking mission (thesis Section 5.3), distance vs switching cost",
    )
    p.add_argument("--runs", type=int, default=1000, help="paired runs (default 1000)")
    p.add_argument("--seed", type=int, default=1, help="study seed; run i is drawn from (seed, i) (default 1)")
    p.add_argument("--out", required=True, metavar="DIR", help="output directory (runs.csv, summary, figures)")
    g = p.add_mutually_exclusive_group()
    g.add_argument("--workers", type=int, metavar="N", help="local worker processes (default: one per CPU)")
    g.add_argument(
        "--scheduler",
        metavar="tcp://HOST:8786",
        help="run on this Dask distributed scheduler (needs companion-guidance[study])",
    )
    p.add_argument("--resume", action="store_true", help="continue the study already in DIR")
    p.add_argument(
        "--geojson",
        metavar="FILE",
        help="buildings from a GeoJSON FeatureCollection (height_m) instead of the generated city",
    )
    p.add_argument(
        "--units", choices=("local_m", "wgs84"), default="local_m", help="--geojson coordinates (default local_m)"
    )
    p.add_argument("--duration-s", type=float, default=100.0, help="length of a run (default 100)")
    p.add_argument("--update-s", type=float, default=10.0, help="new circle and replan every (default 10)")
    p.add_argument("--uav-alt-m", type=float, default=200.0, help="UAV height above the ground (default 200)")
    p.add_argument("--camera-half-angle-deg", type=float, default=75.0, help="camera cone half-angle (default 75)")
    p.add_argument(
        "--detection-range-m", type=float, default=600.0, help="range at which the target sees the UAV (default 600)"
    )
    p.add_argument(
        "--target-speed-mps",
        type=float,
        nargs=2,
        default=(2.0, 5.0),
        metavar=("LO", "HI"),
        help="target speed range (default 2 5)",
    )
    p.add_argument(
        "--start-distance-m",
        type=float,
        nargs=2,
        default=(800.0, 1500.0),
        metavar=("LO", "HI"),
        help="the UAV starts this far from the target (default 800 1500)",
    )
    p.add_argument(
        "--no-figures",
        action="store_true",
        help="write runs.csv and the summary only: no figures, no example run (needs no matplotlib)",
    )
    p.add_argument(
        "--example-run",
        type=int,
        default=-1,
        metavar="I",
        help="run drawn in example_run.png (default: the run where the methods' rho_vis^UAV differ most)",
    )


def _config(args: argparse.Namespace) -> Any:
    from dataclasses import replace

    from companion.errors import ConfigError
    from companion.study._mission import MissionConfig
    from companion.study._target import TargetWalk

    if args.runs < 1:
        raise ConfigError("--runs", f"must be >= 1, got {args.runs}")
    deg = args.camera_half_angle_deg
    if not (math.isfinite(deg) and 0 < deg < 90):
        raise ConfigError("--camera-half-angle-deg", f"must be in (0, 90), got {deg}")
    base = MissionConfig()
    cfg = replace(
        base,
        duration_s=args.duration_s,
        update_period_s=args.update_s,
        uav_alt_m=args.uav_alt_m,
        camera_half_angle_rad=math.radians(deg),
        target_detection_range_m=args.detection_range_m,
        walk=replace(TargetWalk(), speed_range_mps=tuple(args.target_speed_mps)),
        start_distance_m=tuple(args.start_distance_m),
    )
    cfg.check()
    return cfg


def _field(args: argparse.Namespace) -> tuple[Any, str | None]:
    from companion.errors import ConfigError
    from companion.study._field import field_from_geojson

    if not args.geojson:
        return None, None
    try:
        raw = Path(args.geojson).read_bytes()
        data = json.loads(raw.decode("utf-8"))
    except OSError as exc:
        raise ConfigError("--geojson", f"{args.geojson}: {exc.strerror}") from None
    except (UnicodeDecodeError, ValueError, RecursionError) as exc:
        raise ConfigError("--geojson", f"{args.geojson}: not JSON ({type(exc).__name__})") from None
    return field_from_geojson(data, units=args.units), hashlib.sha256(raw).hexdigest()


def _recover(runs_path: Path, times_path: Path) -> int:
    """Cut a half-written last line, check the rows are runs 0..n-1, drop solve times of later runs."""
    from companion.errors import ConfigError

    data = runs_path.read_bytes()
    if not data.endswith(b"\n"):
        data = data[: data.rfind(b"\n") + 1]
        runs_path.write_bytes(data)
    lines = data.decode().splitlines()[1:]
    for i, line in enumerate(lines):
        if not line.startswith(f"{i},"):
            raise ConfigError("--resume", f"{runs_path} row {i + 2} is not run {i}: not a study this command wrote")
    n = len(lines)
    if times_path.exists():
        tmp = times_path.with_suffix(".tmp")
        with times_path.open() as src, tmp.open("w") as dst:
            for k, line in enumerate(src):
                if not line.endswith("\n"):
                    break
                if k == 0 or int(line.split(",", 1)[0]) < n:
                    dst.write(line)
        tmp.replace(times_path)
    return n


def _terminate(signum: int, frame: object) -> None:
    raise KeyboardInterrupt


class _Progress:
    """A bar on a terminal (runs done, runs/s, ETA), plain lines otherwise (every 5 % or every minute)."""

    def __init__(self, total: int, done: int, stream: TextIO) -> None:
        self.total, self.start_done, self.done = total, done, done
        self.stream = stream
        self.tty = stream.isatty()
        self.t0 = time.monotonic()
        self.last_line = self.t0
        self.every = max(1, (total - done) // 20)

    def tick(self) -> None:
        self.done += 1
        fresh = self.done - self.start_done
        now = time.monotonic()
        if not self.tty and fresh % self.every and self.done != self.total and now - self.last_line < 60.0:
            return
        self.last_line = now
        dt = max(now - self.t0, 1e-9)
        rate = fresh / dt
        eta = (self.total - self.done) / rate if rate > 0 else math.inf
        eta_s = "?" if not math.isfinite(eta) else f"{int(eta // 60)}m{int(eta % 60):02d}s"
        text = f"{self.done}/{self.total} runs  {rate:.2f} runs/s  ETA {eta_s}"
        if self.tty:
            width = 30
            full = int(width * self.done / self.total)
            end = "\n" if self.done == self.total else ""
            self.stream.write(f"\r[{'#' * full}{'.' * (width - full)}] {text}   {end}")
        else:
            self.stream.write(f"companion study: {text}\n")
        self.stream.flush()


def run(args: argparse.Namespace) -> int:
    from concurrent.futures.process import BrokenProcessPool

    from companion._cli._args import require_module
    from companion.errors import ConfigError
    from companion.study._pool import open_executor, ordered_results
    from companion.study._runs import RUN_COLUMNS, TIMING_COLUMNS, config_fingerprint, run_job

    if not args.no_figures:
        require_module("matplotlib", extra="report", command="study")
    if args.scheduler:
        require_module("distributed", extra="study", command="study")
    cfg = _config(args)
    fld, geo_sha = _field(args)
    out = Path(args.out)
    runs_path, times_path, manifest = out / "runs.csv", out / "solve_times.csv", out / "study.json"
    fp = config_fingerprint(cfg, args.seed, geo_sha)
    if runs_path.exists():
        if not args.resume:
            raise ConfigError(
                "--out", f"{out} already holds a study (runs.csv): add --resume to continue it, or choose another DIR"
            )
        try:
            stored = json.loads(manifest.read_text())
        except (OSError, ValueError):
            raise ConfigError("--resume", f"{manifest} is missing or unreadable") from None
        for key in ("seed", "config_sha256", "geojson_sha256"):
            if stored.get(key) != fp[key]:
                raise ConfigError(
                    "--resume",
                    f"{out} was started with another {key.replace('_sha256', ' (parameters)')}: {stored.get(key)!r}",
                )
        done = _recover(runs_path, times_path)
    else:
        done = 0
    where = args.scheduler or f"{args.workers or os.cpu_count() or 1} local worker(s)"
    print(
        f"companion study: tracking, runs {done}..{args.runs - 1} of {args.runs}, seed {args.seed}, on {where}, to {out}",
        file=sys.stderr,
    )
    t0 = time.monotonic()
    written = solved = 0
    signal.signal(signal.SIGTERM, _terminate)  # `kill` stops like Ctrl-C: rows kept, workers ended
    # and Ctrl-C itself, even where the study was started with SIGINT ignored (a background job of a script, as
    # `companion run` takes it too): Python installs its KeyboardInterrupt handler only where SIGINT was default
    signal.signal(signal.SIGINT, _terminate)
    try:
        if done < args.runs:
            jobs = ((cfg, args.seed, i, fld) for i in range(done, args.runs))
            progress = _Progress(args.runs, done, sys.stderr)
            with open_executor(args.workers, args.scheduler) as (executor, n):
                if (
                    not runs_path.exists()
                ):  # a fresh study: its files once the executor is there (a bad --scheduler leaves none)
                    out.mkdir(parents=True, exist_ok=True)
                    manifest.write_text(json.dumps(fp, indent=2) + "\n")
                    times_path.write_text(",".join(TIMING_COLUMNS) + "\n")
                    runs_path.write_text(",".join(RUN_COLUMNS) + "\n")
                with runs_path.open("a") as fr, times_path.open("a") as ft:
                    for _idx, row, timing in ordered_results(
                        executor, run_job, jobs, window=4 * n, on_done=progress.tick
                    ):
                        ft.write(timing)
                        ft.flush()
                        fr.write(row)
                        fr.flush()
                        written += 1
                        solved += timing.count("\n")  # one row per plan solved (a reused plan has none)
    except KeyboardInterrupt:
        print(
            f"\ncompanion study: interrupted; {done + written} runs are in {runs_path}: continue with --resume",
            file=sys.stderr,
        )
        return 130
    except ConfigError:
        raise
    except (BrokenProcessPool, OSError, Exception) as exc:  # a lost worker or cluster: keep what was written
        print(
            f"companion study: stopped ({type(exc).__name__}: {str(exc)[:200]}); {done + written} runs are in {runs_path}: "
            "continue with --resume",
            file=sys.stderr,
        )
        return 1
    wall_s = time.monotonic() - t0
    return _finish(args, cfg, fld, out, done, written, solved, wall_s, where)


def _finish(
    args: argparse.Namespace,
    cfg: Any,
    fld: Any,
    out: Path,
    done: int,
    written: int,
    solved: int,
    wall_s: float,
    where: str,
) -> int:
    import numpy as np

    from companion.study._mission import run_pair
    from companion.study._report import write_outputs

    plans = written * 2 * math.ceil(cfg.duration_s / cfg.update_period_s - 1e-9)
    load = os.getloadavg()
    meta = {
        "seed": args.seed,
        "runs": args.runs,
        "executed_now": written,
        "resumed_from": done,
        "executor": where,
        "wall_s": round(wall_s, 1),
        "runs_per_s": round(written / wall_s, 3) if wall_s > 0 and written else None,
        "plans_per_s": round(plans / wall_s, 2) if wall_s > 0 and written else None,
        #: plans solved (the rest are switching plans equal to the distance mission's, taken from it: run_pair)
        "plans_solved": solved,
        "plans_solved_per_s": round(solved / wall_s, 2) if wall_s > 0 and written else None,
        "load_average": [round(x, 2) for x in load],
        "cpus": os.cpu_count(),
        "figures": not args.no_figures,
        "note": (
            f"this invocation ran {written} runs in {wall_s:.0f} s on {where} ({plans / wall_s:.1f} plans/s, "
            f"{solved} of the {plans} plans solved, the rest the other method's same plan; "
            f"load average {load[0]:.1f})"
            if written and wall_s > 0
            else "summary of runs already written"
        ),
    }
    example = None
    if not args.no_figures:
        example_index = args.example_run
        if example_index < 0:
            from companion.study._report import read_runs

            cols = read_runs(out / "runs.csv")
            diff = np.abs(cols["switching_rho_uav"] - cols["distance_rho_uav"])
            example_index = int(cols["run"][int(np.argmax(diff))])
        example = run_pair(cfg, args.seed, min(example_index, args.runs - 1), fld=fld, trace=True)
    s = write_outputs(out, meta, example, figures=not args.no_figures)
    d = s["paired"]["rho_uav"]
    print(
        f"companion study: {s['runs']} runs; rho_vis^UAV distance {100 * s['methods']['distance']['rho_uav']['mean']:.1f} %, "
        f"switching {100 * s['methods']['switching']['rho_uav']['mean']:.1f} % (difference {100 * d['difference']['mean']:+.2f} pp, "
        f"Wilcoxon p {d['wilcoxon_p']:.3g}, t-test p {d['t_p']:.3g}); {meta['note']}; summary in {out / 'summary.md'}",
        file=sys.stderr,
    )
    return 0
