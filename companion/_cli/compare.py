"""`companion compare`: the thesis' Chapter 4 comparison, reproduced: shooting vs the Dubins and receding-horizon baselines.

Writes into ``--out DIR``: ``compare.md`` and ``compare.csv`` (one row per case), ``compare.json`` (the same plus
run times and every receding-horizon run), ``runtimes.csv`` (p50/p95 per planner), and ``figures/``: per case
``paths_<id>.png``, ``histories_<id>.png``, ``outer_search_<id>.png``, ``rh_contours_<id>.png``, and
``summary.png``. Progress goes to stderr. The shooting planner runs in worker processes (``--workers``) while
the baselines run here; every planner is timed around its call (wall clock, so the numbers include whatever
else the machine is doing).
"""

from __future__ import annotations

import argparse
import csv
import json
import math
import sys
import time
from pathlib import Path
from typing import Any

from companion.errors import ConfigError

HELP = (
    "compare the shooting planner with the thesis' Dubins and receding-horizon baselines (tables, figures, run times)"
)

THESIS_ANGLES = (-90, -75, -60, -45, -30, -15, 0, 15, 30, 45, 60)


def configure(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "--thesis", action="store_true", help="the thesis' 11 exit angles (the default when --random is not given)"
    )
    parser.add_argument(
        "--random", type=int, default=0, metavar="N", help="also N random transfers for the thesis' vehicle"
    )
    parser.add_argument("--seed", type=int, default=1, help="seed of the random transfers (default 1)")
    parser.add_argument("--out", required=True, metavar="DIR", help="output directory (created)")
    parser.add_argument(
        "--angles",
        default=None,
        metavar="LIST",
        help="only these thesis exit angles, comma separated (write --angles=-90,-45)",
    )
    parser.add_argument(
        "--quick", action="store_true", help="a 6-run receding-horizon sweep instead of the full 64-run one"
    )
    parser.add_argument("--no-shooting", action="store_true", help="skip the shooting planner (baselines only)")
    parser.add_argument("--workers", type=int, default=1, help="worker processes for the shooting planner (default 1)")
    parser.add_argument(
        "--rh-cost-to-go",
        choices=("completion", "dubins", "euclidean"),
        default="completion",
        help="receding-horizon cost-to-go (default completion)",
    )


def _parse_angles(text: str | None) -> tuple[int, ...]:
    if text is None:
        return THESIS_ANGLES
    try:
        angles = tuple(int(x) for x in text.split(",") if x.strip())
    except ValueError:
        raise ConfigError(
            "--angles", f"must be comma-separated integers from {list(THESIS_ANGLES)}, got {text!r}"
        ) from None
    bad = [a for a in angles if a not in THESIS_ANGLES]
    if bad or not angles:
        raise ConfigError("--angles", f"must be thesis exit angles from {list(THESIS_ANGLES)}, got {text!r}")
    return angles


def _shoot(scenario: Any) -> tuple[Any, float, str]:
    """Worker: run the shooting planner; (plan or None, wall ms, error text)."""
    from companion.planner import plan_transfer

    t0 = time.perf_counter()
    try:
        plan = plan_transfer(scenario)
    except Exception as exc:  # any failure of the planner becomes a row note, not a crash of the report
        return None, (time.perf_counter() - t0) * 1e3, f"{type(exc).__name__}: {exc}"
    return plan, (time.perf_counter() - t0) * 1e3, ""


def _timed(fn: Any, *args: Any, **kwargs: Any) -> tuple[Any, float]:
    t0 = time.perf_counter()
    out = fn(*args, **kwargs)
    return out, (time.perf_counter() - t0) * 1e3


def _fmt(x: object, nd: int = 1) -> str:
    if x is None or (isinstance(x, float) and not math.isfinite(x)):
        return "–"
    if isinstance(x, bool):
        return "yes" if x else "no"
    if isinstance(x, float):
        return f"{x:,.{nd}f}"
    return str(x)


def _progress(msg: str) -> None:
    print(f"compare: {msg}", file=sys.stderr, flush=True)


def run(args: argparse.Namespace) -> int:
    if args.random < 0:
        raise ConfigError("--random", f"must be >= 0, got {args.random}")
    if args.workers < 1:
        raise ConfigError("--workers", f"must be >= 1, got {args.workers}")
    angles = _parse_angles(args.angles)
    use_thesis = args.thesis or args.random == 0 or args.angles is not None

    from companion._cli._args import require_module

    require_module("matplotlib", extra="report", command="compare")
    import matplotlib

    matplotlib.use("Agg")
    from concurrent.futures import ProcessPoolExecutor

    from companion.baselines import plan_dubins, plan_dubins_thesis
    from companion.baselines import thesis as th
    from companion.baselines._compare import percentiles_ms, random_cases, rh_grid, table_row, thesis_cases
    from companion.baselines._figures import (
        histories_figure,
        outer_search_figure,
        paths_figure,
        rh_contour_figure,
        summary_figure,
    )
    from companion.baselines._receding_horizon import run_receding_horizon

    out = Path(args.out)
    fig_dir = out / "figures"
    try:
        fig_dir.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise ConfigError("--out", f"cannot create {out}: {exc.strerror}") from None

    cases = (thesis_cases(angles) if use_thesis else []) + random_cases(args.random, args.seed)
    grid = rh_grid(quick=args.quick)
    _progress(
        f"{len(cases)} cases, receding-horizon sweep of {len(grid)} (T, dt) pairs, shooting {'off' if args.no_shooting else f'on ({args.workers} worker(s))'}"
    )

    times: dict[str, list[float]] = {
        "shooting": [],
        "dubins-thesis": [],
        "dubins": [],
        "receding-horizon (one run)": [],
        "receding-horizon (sweep)": [],
    }
    pool = None if args.no_shooting else ProcessPoolExecutor(max_workers=args.workers)
    futures = {} if pool is None else {c.id: pool.submit(_shoot, c.scenario) for c in cases}
    rows: list[dict[str, object]] = []
    rh_records: list[dict[str, object]] = []
    notes: list[str] = []
    failed = False
    try:
        for i, case in enumerate(cases, 1):
            tag = f"[{i}/{len(cases)}] {case.id}"
            d_thesis, ms = _timed(plan_dubins_thesis, case.scenario, initial_circle=case.initial_circle)
            times["dubins-thesis"].append(ms)
            d_forward = plan_dubins_thesis(case.scenario, initial_circle=case.initial_circle, accounting="forward")
            dub, ms = _timed(plan_dubins, case.scenario)
            times["dubins"].append(ms)
            runs = []
            t_sweep = time.perf_counter()
            for j, (t_s, dt_s) in enumerate(grid, 1):
                r, ms = _timed(
                    run_receding_horizon, case.scenario, horizon_s=t_s, step_s=dt_s, cost_to_go=args.rh_cost_to_go
                )
                times["receding-horizon (one run)"].append(ms)
                runs.append(r)
                rh_records.append(
                    {
                        "case": case.id,
                        "T_s": t_s,
                        "dt_s": dt_s,
                        "n_steps": r.n_steps,
                        "length_m": r.length_m if math.isfinite(r.length_m) else None,
                        "status": r.plan.status,
                        "n_horizons": r.n_horizons,
                        "n_nodes_costed": r.n_nodes_costed,
                        "time_ms": ms,
                    }
                )
                if j % 8 == 0 or j == len(grid):
                    _progress(f"{tag}: receding horizon {j}/{len(grid)}")
            times["receding-horizon (sweep)"].append((time.perf_counter() - t_sweep) * 1e3)
            arrived = [r for r in runs if r.plan.ok]
            rh_best = min(arrived, key=lambda r: r.length_m) if arrived else None
            rh_at_thesis = None
            if case.exit_angle_deg is not None:
                t_dt = th.TABLE_4_3_RH_BEST_T_DT_S[case.exit_angle_deg]
                rh_at_thesis = run_receding_horizon(
                    case.scenario, horizon_s=t_dt[0], step_s=t_dt[1], cost_to_go=args.rh_cost_to_go
                )
            shooting = None
            if pool is not None:
                shooting, ms, err = futures[case.id].result()
                times["shooting"].append(ms)
                if shooting is None:
                    notes.append(f"{case.id}: the shooting planner failed: {err}")
                    failed = True
                elif not shooting.ok:
                    notes.append(f"{case.id}: the shooting planner returned {shooting.status}: {shooting.message}")
                _progress(f"{tag}: shooting {'failed' if shooting is None else shooting.status} in {ms / 1e3:.1f} s")
            row = table_row(
                case,
                shooting=shooting,
                dubins_thesis=d_thesis,
                dubins_forward=d_forward,
                dubins=dub,
                rh_best=rh_best,
                rh_at_thesis=rh_at_thesis,
                rh_runs=runs,
            )
            rows.append(row)
            if row["rh_not_better_than_ours"] is False:
                notes.append(
                    f"{case.id}: the receding horizon ({row['rh_m']:.1f} m) beat the shooting planner ({row['ours_m']:.1f} m)"
                )
            plans = {"dubins-thesis": d_thesis, "dubins": dub}
            if rh_best is not None:
                plans["receding-horizon"] = rh_best.plan
            if shooting is not None:
                plans["shooting"] = shooting
            _save(paths_figure(case, plans), fig_dir / f"paths_{case.id}.png")
            _save(histories_figure(case, plans), fig_dir / f"histories_{case.id}.png")
            if shooting is not None:
                _save(outer_search_figure(case, shooting, dub.length_m), fig_dir / f"outer_search_{case.id}.png")
            t_best = th.TABLE_4_3_RH_BEST_T_DT_S.get(case.exit_angle_deg) if case.exit_angle_deg is not None else None
            _save(rh_contour_figure(case, runs, t_best), fig_dir / f"rh_contours_{case.id}.png")
            _progress(
                f"{tag}: done (dubins-thesis {_fmt(row['dubins_thesis_m'])} m, dubins {_fmt(row['true_dubins_m'])} m, rh {_fmt(row['rh_m'])} m, ours {_fmt(row['ours_m'])} m)"
            )
    finally:
        if pool is not None:
            pool.shutdown(wait=True, cancel_futures=True)

    _save(summary_figure(rows), fig_dir / "summary.png")
    runtime = {name: percentiles_ms(t) for name, t in times.items() if t}
    _write_csv(out / "compare.csv", rows)
    _write_runtimes(out / "runtimes.csv", runtime)
    (out / "compare.json").write_text(
        json.dumps(
            {
                "rows": rows,
                "runtimes_ms": runtime,
                "rh_runs": rh_records,
                "notes": notes,
                "rh_cost_to_go": args.rh_cost_to_go,
                "quick": args.quick,
            },
            indent=1,
        )
    )
    (out / "compare.md").write_text(_markdown(rows, runtime, notes, grid_size=len(grid), cost_to_go=args.rh_cost_to_go))
    _progress(
        f"wrote {out / 'compare.md'}, {out / 'compare.csv'}, {out / 'compare.json'} and {len(list(fig_dir.glob('*.png')))} figures in {fig_dir}"
    )
    return 1 if failed else 0


def _save(fig: Any, path: Path) -> None:
    fig.savefig(path, dpi=110)


def _write_csv(path: Path, rows: list[dict[str, object]]) -> None:
    with path.open("w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=list(rows[0].keys()) if rows else ["case"])
        w.writeheader()
        for r in rows:
            w.writerow({k: ("" if v is None else (f"{v:.4f}" if isinstance(v, float) else v)) for k, v in r.items()})


def _write_runtimes(path: Path, runtime: dict[str, dict[str, float]]) -> None:
    with path.open("w", newline="") as f:
        w = csv.writer(f)
        w.writerow(["planner", "n", "p50_ms", "p95_ms", "max_ms"])
        for name, p in runtime.items():
            w.writerow([name, p["n"], f"{p['p50']:.2f}", f"{p['p95']:.2f}", f"{p['max']:.2f}"])


def _markdown(
    rows: list[dict[str, object]],
    runtime: dict[str, dict[str, float]],
    notes: list[str],
    *,
    grid_size: int,
    cost_to_go: str,
) -> str:
    f = _fmt
    lines = [
        "# Chapter 4 reproduced: shooting vs Dubins vs receding horizon",
        "",
        "Lengths in metres. *Thesis* columns are the published Tables 4.1 and 4.3; *ours* are computed here.",
        "Efficiency as the thesis defines it: (X - shooting) / X x 100, thesis' shooting vs thesis' X, ours vs ours.",
        f"Receding horizon: best of a {grid_size}-run sweep over (T, dt), cost-to-go `{cost_to_go}`.",
        "",
        "| exit angle | thesis shooting | ours | lower bound | our gap | thesis Dubins (T4.1) | thesis-style Dubins (ours) | true Dubins | RH ours (T, dt) | RH thesis (T4.3) (T, dt) | eff. vs Dubins thesis / ours | eff. vs RH thesis / ours |",
        "|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|",
    ]
    for r in rows:
        angle = f"{r['exit_angle_deg']:+d}°" if r["exit_angle_deg"] is not None else str(r["case"])
        dub = f(r["dubins_thesis_m"], 2) + ("" if r["dubins_thesis_flyable"] else "\\*")
        rh = f"{f(r['rh_m'])} ({f(r['rh_T_s'])}, {f(r['rh_dt_s'])})" if r["rh_m"] is not None else "–"
        trh = (
            f"{f(r['thesis_rh_min_m'], 0)} ({f(r['thesis_rh_T_s'])}, {f(r['thesis_rh_dt_s'])})"
            if r["thesis_rh_min_m"] is not None
            else "–"
        )
        gap = f"{f(r['our_gap_pct'], 2)}%" if r["our_gap_pct"] is not None else "–"
        lines.append(
            f"| {angle} | {f(r['thesis_shooting_m'], 2)} | {f(r['ours_m'], 2)} | {f(r['lower_bound_m'], 1)} | {gap} | {f(r['thesis_dubins_m'], 2)} | {dub} | {f(r['true_dubins_m'], 1)} | {rh} | {trh} | "
            f"{f(r['thesis_eff_vs_dubins_pct'], 2)} / {f(r['eff_vs_dubins_thesis_pct'], 2)} | {f(r['thesis_eff_vs_rh_pct'], 2)} / {f(r['eff_vs_rh_pct'], 2)} |"
        )
    lines += [
        "",
        "## Shooting: ours against the thesis' and against the continuous lower bound",
        "",
        "| exit angle | thesis shooting | ours | ours vs thesis | lower bound | thesis vs bound | ours vs bound |",
        "|---:|---:|---:|---:|---:|---:|---:|",
    ]
    for r in rows:
        angle = f"{r['exit_angle_deg']:+d}°" if r["exit_angle_deg"] is not None else str(r["case"])
        t_vs_lb = None
        if r["thesis_shooting_m"] is not None and r["lower_bound_m"] is not None:
            t_vs_lb = (float(r["thesis_shooting_m"]) - float(r["lower_bound_m"])) / float(r["lower_bound_m"]) * 100.0  # type: ignore[arg-type]
        pct = [f"{f(x, 2)}%" if x is not None else "–" for x in (r["ours_vs_thesis_pct"], t_vs_lb, r["our_gap_pct"])]
        lines.append(
            f"| {angle} | {f(r['thesis_shooting_m'], 2)} | {f(r['ours_m'], 2)} | {pct[0]} | {f(r['lower_bound_m'], 1)} | {pct[1]} | {pct[2]} |"
        )
    lines += [
        "",
        "## Receding horizon: best, at the thesis' (T, dt), and the sweep average (Tables 4.2 and 4.3)",
        "",
        "| exit angle | ours best (T, dt) | ours at thesis' (T, dt) | ours sweep average (runs not arrived) | thesis min (T4.3) | thesis average (T4.2) |",
        "|---:|---:|---:|---:|---:|---:|",
    ]
    for r in rows:
        angle = f"{r['exit_angle_deg']:+d}°" if r["exit_angle_deg"] is not None else str(r["case"])
        rh = f"{f(r['rh_m'])} ({f(r['rh_T_s'])}, {f(r['rh_dt_s'])})" if r["rh_m"] is not None else "–"
        lines.append(
            f"| {angle} | {rh} | {f(r['rh_at_thesis_T_dt_m'])} | {f(r['rh_average_m'])} ({r['rh_not_arrived']}) | {f(r['thesis_rh_min_m'], 0)} | {f(r['thesis_rh_average_m'], 2)} |"
        )
    lines += [
        "",
        "\\* the thesis' accounting for this angle flies the arc back to the -90° departure point against the initial",
        "circle's direction: not flyable (the flyable version, going on round, is `dubins_forward_m` in compare.csv).",
        "",
        "## Run times (wall clock, ms)",
        "",
        "| planner | n | p50 | p95 | max |",
        "|---|---:|---:|---:|---:|",
    ]
    for name, p in runtime.items():
        lines.append(f"| {name} | {p['n']} | {p['p50']:.1f} | {p['p95']:.1f} | {p['max']:.1f} |")
    if notes:
        lines += ["", "## Notes", ""] + [f"- {n}" for n in notes]
    lines += [
        "",
        "Figures: `figures/summary.png`, and per case `paths_`, `histories_`, `outer_search_`, `rh_contours_<case>.png`.",
        "",
    ]
    return "\n".join(lines)
