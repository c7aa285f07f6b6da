"""The study's outputs in DIR (the I/O shell of the study): CSV reading, summary Markdown + JSON, figures.

Figures (matplotlib, PNG): ``fig5_5_indices.png`` (the thesis' Figure 5.5: both indices, both methods, with
95 % intervals), ``fig5_6_hist_distance.png`` and ``fig5_7_hist_switching.png`` (Figures 5.6-5.7: histograms of
rho_vis^UAV, the 60 % line marked), ``example_run.png`` (one run over the buildings: paths, circles, lines of
sight) and ``solve_times.png`` (solve-time percentiles per cost).
"""

from __future__ import annotations

import csv
import json
import math
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from companion.study._mission import METHODS, PairResult
from companion.study._runs import RUN_COLUMNS
from companion.study._stats import THRESHOLD, summarise

__all__ = ["read_runs", "read_solve_times", "solve_time_percentiles", "write_outputs"]

PERCENTILES = (50, 90, 95, 99)
LABEL = {"distance": "distance only (thesis: shooting, non-switching)", "switching": "switching (Section 5.2)"}


def read_runs(path: Path) -> dict[str, NDArray[np.float64]]:
    with path.open(newline="") as f:
        rows = list(csv.reader(f))
    header, body = rows[0], rows[1:]
    data = np.array(body, dtype=float).reshape(len(body), len(header))
    return {name: data[:, i] for i, name in enumerate(header)}


def read_solve_times(path: Path) -> dict[str, list[float]]:
    """Solve times (ms) per cost kind the plans were solved with."""
    out: dict[str, list[float]] = {}
    if not path.exists():
        return out
    with path.open(newline="") as f:
        for row in csv.DictReader(f):
            out.setdefault(row["cost_kind"], []).append(float(row["solve_ms"]))
    return out


def solve_time_percentiles(times: dict[str, list[float]]) -> dict[str, dict[str, float]]:
    return {
        kind: {
            "n": len(v),
            **{f"p{q}": float(np.percentile(v, q)) for q in PERCENTILES},
            "max": float(max(v)),
            "mean": float(np.mean(v)),
        }
        for kind, v in sorted(times.items())
        if v
    }


def _fmt(x: float, pct: bool = True) -> str:
    if x is None or (isinstance(x, float) and math.isnan(x)):
        return "n/a"
    return f"{100 * x:.1f} %" if pct else f"{x:.3g}"


def _p(x: float) -> str:
    return "n/a" if math.isnan(x) else f"{x:.3g}"


def _markdown(s: dict[str, Any], meta: dict[str, Any], pct: dict[str, dict[str, float]]) -> str:
    lines = [
        "# Tracking study: switching vs distance-only transfers (thesis Chapter 5)",
        "",
        f"{s['runs']} paired runs, seed {meta['seed']}; {meta.get('note', '')}".rstrip(),
        "",
        "| method | rho_vis^UAV mean [95 % CI] | rho_vis^target mean [95 % CI] | runs with rho_vis^UAV > 60 % [95 % CI] | plans | failed |",
        "|---|---|---|---|---:|---:|",
    ]
    for m in METHODS:
        r = s["methods"][m]
        u, t, a = r["rho_uav"], r["rho_target"], r["share_rho_uav_above_60pct"]
        lines.append(
            f"| {m} | {_fmt(u['mean'])} [{_fmt(u['ci95_lo'])}, {_fmt(u['ci95_hi'])}] "
            f"| {_fmt(t['mean'])} [{_fmt(t['ci95_lo'])}, {_fmt(t['ci95_hi'])}] "
            f"| {_fmt(a['share'])} ({a['runs']}) [{_fmt(a['ci95_lo'])}, {_fmt(a['ci95_hi'])}] | {r['plans']} | {r['failed_plans']} |"
        )
    lines += [
        "",
        "Paired difference, switching minus distance (per run, then averaged):",
        "",
        "| index | mean difference [95 % CI] | paired t-test p | Wilcoxon signed-rank p | runs that differ |",
        "|---|---|---|---|---:|",
    ]
    for idx, p in s["paired"].items():
        d = p["difference"]
        lines.append(
            f"| {idx} | {100 * d['mean']:+.2f} pp [{100 * d['ci95_lo']:+.2f}, {100 * d['ci95_hi']:+.2f}] | {_p(p['t_p'])} | {_p(p['wilcoxon_p'])} | {p['n_nonzero']} |"
        )
    lines += [
        "",
        "Switching branches (cost each of the switching method's plans was solved with, eq. 5.13):",
        "",
        "| branch | plans | share | runs where it fired |",
        "|---|---:|---:|---:|",
    ]
    for k, b in s["branches"].items():
        lines.append(f"| {k} | {b['plans']} | {_fmt(b['share'])} | {b['runs_with_it']} |")
    if pct:
        lines += [
            "",
            "Solve times per cost (ms, wall clock):",
            "",
            "| cost | n | p50 | p90 | p95 | p99 | max |",
            "|---|---:|---:|---:|---:|---:|---:|",
        ]
        for k, v in pct.items():
            lines.append(
                f"| {k} | {v['n']} | {v['p50']:.0f} | {v['p90']:.0f} | {v['p95']:.0f} | {v['p99']:.0f} | {v['max']:.0f} |"
            )
    figures = (
        "Figures: `fig5_5_indices.png`, `fig5_6_hist_distance.png`, `fig5_7_hist_switching.png`, `example_run.png`, `solve_times.png`."
        if meta.get("figures", True)
        else "Figures: not drawn (`--no-figures`)."
    )
    lines += ["", figures, ""]
    return "\n".join(lines)


def _figures(
    out: Path,
    cols: dict[str, NDArray[np.float64]],
    s: dict[str, Any],
    pct: dict[str, dict[str, float]],
    example: PairResult | None,
) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(6.4, 4.2))
    width = 0.38
    for j, m in enumerate(METHODS):
        means = [s["methods"][m][i]["mean"] for i in ("rho_uav", "rho_target")]
        err = [
            [means[k] - s["methods"][m][i]["ci95_lo"] for k, i in enumerate(("rho_uav", "rho_target"))],
            [s["methods"][m][i]["ci95_hi"] - means[k] for k, i in enumerate(("rho_uav", "rho_target"))],
        ]
        ax.bar(np.arange(2) + (j - 0.5) * width, means, width, yerr=err, capsize=4, label=LABEL[m])
    ax.set_xticks(range(2), ["$\\rho_{vis}^{UAV}$ (UAV sees target)", "$\\rho_{vis}^{target}$ (target sees UAV)"])
    ax.set_ylabel("mean over runs (95 % CI)")
    ax.set_ylim(0, 1)
    ax.set_title(f"Fig. 5.5 equivalent: visibility indices, {s['runs']} paired runs")
    ax.legend(loc="upper right", fontsize=8)
    fig.tight_layout()
    fig.savefig(out / "fig5_5_indices.png", dpi=110)
    plt.close(fig)

    for m, name, num in (
        ("distance", "fig5_6_hist_distance.png", "5.6"),
        ("switching", "fig5_7_hist_switching.png", "5.7"),
    ):
        fig, ax = plt.subplots(figsize=(6.0, 3.8))
        ax.hist(
            cols[f"{m}_rho_uav"],
            bins=[k / 20 for k in range(21)],
            color="C0" if m == "distance" else "C1",
            edgecolor="k",
        )
        ax.axvline(THRESHOLD, color="k", ls="--")
        a = s["methods"][m]["share_rho_uav_above_60pct"]
        ax.set_title(f"Fig. {num} equivalent: $\\rho_{{vis}}^{{UAV}}$, {m} ({a['runs']} of {s['runs']} runs > 60 %)")
        ax.set_xlabel("$\\rho_{vis}^{UAV}$")
        ax.set_ylabel("runs")
        fig.tight_layout()
        fig.savefig(out / name, dpi=110)
        plt.close(fig)

    if pct:
        fig, ax = plt.subplots(figsize=(6.0, 3.8))
        keys = [*(f"p{q}" for q in PERCENTILES), "max"]
        for j, (kind, v) in enumerate(pct.items()):
            ax.bar(
                np.arange(len(keys)) + (j - (len(pct) - 1) / 2) * 0.25,
                [v[k] for k in keys],
                0.25,
                label=f"{kind} (n={v['n']})",
            )
        ax.set_xticks(range(len(keys)), keys)
        ax.set_yscale("log")
        ax.set_ylabel("solve time (ms)")
        ax.set_title("Solve-time percentiles per cost")
        ax.legend(fontsize=8)
        fig.tight_layout()
        fig.savefig(out / "solve_times.png", dpi=110)
        plt.close(fig)

    if example is not None and example.draws is not None:
        _example_figure(out / "example_run.png", example, plt)


def _example_figure(path: Path, ex: PairResult, plt: Any) -> None:
    from matplotlib.collections import LineCollection, PolyCollection
    from matplotlib.patches import Circle

    draws = ex.draws
    assert draws is not None
    fig, axes = plt.subplots(1, 2, figsize=(12, 6), sharex=True, sharey=True)
    heights = np.array([b.height_m for b in draws.city.buildings] or [1.0])
    shade = plt.cm.Greys(0.25 + 0.6 * heights / heights.max())
    footprints = [b.footprint_ne[:, ::-1] for b in draws.city.buildings]  # plot x = east, y = north (a map)
    tp = draws.target.pos_ne
    for ax, m in zip(axes, METHODS, strict=True):
        r = ex.results[m]
        # one collection each for the buildings and the lines of sight: a patch or a line per item is slow
        ax.add_collection(PolyCollection(footprints, facecolors=shade[: len(footprints)], linewidths=0))
        for c in draws.circles:
            ax.add_patch(Circle((c.centre_ne[1], c.centre_ne[0]), c.radius_m, fill=False, ls=":", color="C2", lw=0.8))
        ax.plot(tp[:, 1], tp[:, 0], "r-", lw=2, label="target")
        if r.path_ne is not None:
            ax.plot(r.path_ne[:, 1], r.path_ne[:, 0], "C0-", lw=1.2, label="UAV")
            if r.uav_sees is not None:
                steps = max(1, (len(r.path_ne) - 1) // len(r.uav_sees))
                k = np.arange(1, len(r.uav_sees) + 1)
                uav = r.path_ne[k * steps][:, ::-1]
                tgt = tp[np.minimum(k, len(tp) - 1)][:, ::-1]
                colours = np.where(r.uav_sees[:, None], [[0.0, 0.5, 0.0, 0.5]], [[0.75, 0.0, 0.75, 0.5]])
                sight = list(np.stack([uav, tgt], axis=1))  # one (2, 2) line per second
                ax.add_collection(LineCollection(sight, colors=colours, linewidths=0.4))
        costs = ", ".join(f"{r.cost_kinds.count(k)} {k}" for k in ("distance", "time", "speed") if k in r.cost_kinds)
        ax.set_title(
            f"{m}: rho_UAV {100 * r.rho_uav:.0f} %, rho_target {100 * r.rho_target:.0f} %\nplans: {costs}", fontsize=9
        )
        ax.set_aspect("equal")
        ax.set_xlabel("east (m)")
        ax.legend(loc="lower left", fontsize=7)
    axes[0].set_ylabel("north (m)")
    fig.suptitle(
        f"Run {ex.run_index}: buildings (darker = taller), circles (dotted), lines of sight each second (green seen, magenta not)",
        fontsize=9,
    )
    fig.tight_layout(rect=(0, 0, 1, 0.97))
    fig.savefig(path, dpi=110)
    plt.close(fig)


def write_outputs(
    out: Path, meta: dict[str, Any], example: PairResult | None, *, figures: bool = True
) -> dict[str, Any]:
    """Read ``runs.csv`` / ``solve_times.csv`` in ``out`` and write the summary (and the figures) beside them."""
    cols = read_runs(out / "runs.csv")
    assert tuple(cols) == RUN_COLUMNS, "runs.csv header"
    s = summarise(cols)
    pct = solve_time_percentiles(read_solve_times(out / "solve_times.csv"))
    s["solve_ms_percentiles"] = pct
    s["meta"] = meta
    (out / "summary.json").write_text(json.dumps(s, indent=2, allow_nan=True) + "\n")
    (out / "summary.md").write_text(_markdown(s, meta, pct))
    if figures:
        _figures(out, cols, s, pct, example)
    return s
