"""Figures of the comparison (thesis Appendices B and C, Figure 3.19), as matplotlib ``Figure`` objects.

No pyplot and no files: each function returns a ``Figure``; the ``companion compare`` shell saves it. Plots use
the thesis' picture frame: x = east (m), y = north (m), from local NED ``(north, east)``.

One colour per planner in every figure (``STYLE``); legends sit outside the axes, so they never cover data;
the limits' labels sit inside the axes, in a margin kept free for them.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np
from matplotlib.figure import Figure
from matplotlib.layout_engine import ConstrainedLayoutEngine

from companion.baselines._compare import Case
from companion.baselines._receding_horizon import RecedingHorizonRun
from companion.dynamics import body_from_ned, curvature_per_m
from companion.planner import Plan, TargetCircle

STYLE = {
    "shooting": {"color": "tab:blue", "lw": 2.2, "ls": "-", "label": "shooting (ours)"},
    "dubins": {"color": "tab:green", "lw": 1.6, "ls": "--", "label": "true Dubins (lower bound)"},
    "dubins-thesis": {"color": "tab:red", "lw": 1.4, "ls": "-.", "label": "thesis-style Dubins"},
    "receding-horizon": {"color": "tab:orange", "lw": 1.4, "ls": ":", "label": "receding horizon (best T, dt)"},
}


def _circle(ax, c: TargetCircle, **kw) -> None:
    th = np.linspace(0.0, 2.0 * math.pi, 361)
    ax.plot(c.east_m + c.radius_m * np.sin(th), c.north_m + c.radius_m * np.cos(th), **kw)


def _label(plan: Plan, base: str) -> str:
    extra = "" if plan.ok else ", not flyable"
    return f"{base}: {plan.length_m:.1f} m{extra}" if plan.length_m is not None else f"{base}: none"


def paths_figure(case: Case, plans: dict[str, Plan]) -> Figure:
    """All paths for one case: initial and target circles, start pose, every planner's path (Appendix B)."""
    fig = Figure(figsize=(10.0, 6.5), layout="constrained")
    ax = fig.add_subplot()
    _circle(
        ax, case.initial_circle, color="0.6", ls="--", lw=1.0, label=f"initial circle ({case.initial_circle.direction})"
    )
    _circle(ax, case.scenario.circle, color="k", lw=1.0, label=f"target circle ({case.scenario.circle.direction})")
    for name in (
        "dubins-thesis",
        "receding-horizon",
        "shooting",
        "dubins",
    ):  # dashed bound drawn over the shooting path
        plan = plans.get(name)
        if plan is None or plan.samples is None:
            continue
        st = dict(STYLE[name])
        s = plan.samples
        ax.plot(s.east_m, s.north_m, color=st["color"], lw=st["lw"], ls=st["ls"], label=_label(plan, str(st["label"])))
        ax.plot(s.east_m[-1], s.north_m[-1], "o", color=st["color"], ms=4)
    st0 = case.scenario.start
    ax.plot(st0.east_m, st0.north_m, "k^", ms=8, label="start")
    scale = 150.0 / max(st0.speed_mps, 1e-9)
    ax.annotate(
        "",
        xy=(st0.east_m + scale * st0.v_east_mps, st0.north_m + scale * st0.v_north_mps),
        xytext=(st0.east_m, st0.north_m),
        arrowprops={"arrowstyle": "->", "color": "k"},
    )
    ax.set_aspect("equal", adjustable="datalim")
    ax.set_xlabel("east (m)")
    ax.set_ylabel("north (m)")
    title = case.id if case.exit_angle_deg is None else f"exit angle {case.exit_angle_deg:+d}°"
    ax.set_title(f"All paths, {title}")
    ax.grid(True, alpha=0.3)
    fig.legend(loc="outside right upper", fontsize=8)
    return fig


def histories_figure(case: Case, plans: dict[str, Plan]) -> Figure:
    """Speed, body-frame controls and curvature against time, with the vehicle's limits drawn (Appendix B)."""
    lim = case.scenario.limits
    fig = Figure(figsize=(10.5, 8.5), layout="constrained")
    ax_v, ax_a, ax_k = fig.subplots(3, 1, sharex=True)
    for name in ("shooting", "dubins", "receding-horizon"):
        plan = plans.get(name)
        if plan is None or not plan.ok or plan.samples is None:
            continue
        st = STYLE[name]
        s = plan.samples
        speed = np.hypot(s.v_north_mps, s.v_east_mps)
        ax_v.plot(s.t_s, speed, color=st["color"], ls=st["ls"], lw=1.5, label=str(st["label"]))
        # control k is held over [t_k, t_k+1): draw it as steps
        along, right = body_from_ned(s.velocity_ne[:-1], s.accel_ne[:-1])
        if name == "shooting":  # the planner's colour; a_x dash-dotted, a_y solid
            ax_a.step(
                s.t_s[:-1], along, where="post", color=st["color"], ls="-.", lw=1.2, label="shooting: along-track a_x"
            )
            ax_a.step(
                s.t_s[:-1], right, where="post", color=st["color"], lw=1.5, label="shooting: lateral a_y (right +)"
            )
        else:
            ax_a.step(
                s.t_s[:-1],
                right,
                where="post",
                color=st["color"],
                ls=st["ls"],
                lw=1.0,
                label=f"{st['label']}: lateral a_y",
            )
        kappa = curvature_per_m(s.velocity_ne[:-1], s.accel_ne[:-1]) * 1000.0
        ax_k.step(s.t_s[:-1], kappa, where="post", color=st["color"], ls=st["ls"], lw=1.5, label=str(st["label"]))
    _limit_lines(ax_v, [(lim.v_min_mps, "v_min"), (lim.v_max_mps, "v_max")])
    same = tuple(lim.accel_body_x_mps2) == tuple(lim.accel_body_y_mps2)
    a_lines = [(x, "a_x, a_y limit" if same else "a_x limit") for x in lim.accel_body_x_mps2]
    if not same:
        a_lines += [(x, "a_y limit") for x in lim.accel_body_y_mps2]
    _limit_lines(ax_a, a_lines)
    k_max = 1000.0 / lim.turn_radius_m
    _limit_lines(
        ax_k,
        [
            (-k_max, f"-1/turn radius ({lim.turn_radius_m:.0f} m)"),
            (k_max, f"1/turn radius ({lim.turn_radius_m:.0f} m)"),
        ],
    )
    ax_v.set_ylabel("speed (m/s)")
    ax_a.set_ylabel("body acceleration (m/s²)")
    ax_k.set_ylabel("curvature (1/km, right turns +)")
    ax_k.set_xlabel("time (s)")
    title = case.id if case.exit_angle_deg is None else f"exit angle {case.exit_angle_deg:+d}°"
    ax_v.set_title(f"Speed, control and curvature histories, {title}")
    for ax in (ax_v, ax_a, ax_k):
        ax.grid(True, alpha=0.3)
        ax.legend(loc="upper left", bbox_to_anchor=(1.01, 1.0), fontsize=7, borderaxespad=0.0)
    return fig


def _limit_lines(ax, lines: Sequence[tuple[float, str]]) -> None:
    """Red dashed lines at the limits, each labelled inside the axes: the upper ones just above the line, the
    lower ones just below it, in a margin the y range keeps free for them (so no label is clipped)."""
    if not lines:
        return
    values = [v for v, _ in lines]
    lo_data, hi_data = ax.dataLim.y0, ax.dataLim.y1
    if not (math.isfinite(lo_data) and math.isfinite(hi_data)) or ax.dataLim.height <= 0:
        lo_data, hi_data = min(values), max(values)
    lo, hi = min(lo_data, *values), max(hi_data, *values)
    margin = 0.12 * max(hi - lo, 1e-9)
    ax.set_ylim(lo - margin, hi + margin)
    mid = 0.5 * (min(values) + max(values))
    for v, lab in lines:
        ax.axhline(v, color="r", lw=0.8, ls="--")
        upper = v >= mid
        ax.annotate(
            lab,
            xy=(0.0, v),
            xycoords=("axes fraction", "data"),
            xytext=(4, 2 if upper else -2),
            textcoords="offset points",
            va="bottom" if upper else "top",
            ha="left",
            color="r",
            fontsize=8,
        )


def outer_search_figure(case: Case, shooting: Plan, lower_bound_m: float | None) -> Figure:
    """The outer search's cost curve J*(t_f) (thesis Figure 3.19): every inner solve, feasible or not."""
    # constrained layout above the bottom tenth of the figure, where the caption goes
    fig = Figure(figsize=(9.5, 5.0), layout=ConstrainedLayoutEngine(rect=(0.0, 0.1, 1.0, 0.9)))
    ax = fig.add_subplot()
    pts = sorted(shooting.outer_search, key=lambda p: p.t_f_s)
    ok = [p for p in pts if p.feasible and math.isfinite(p.cost)]
    bad = [p for p in pts if not p.feasible and math.isfinite(p.cost)]
    if ok:
        ax.plot(
            [p.t_f_s for p in ok],
            [p.cost for p in ok],
            "o-",
            color="tab:blue",
            ms=9,
            label="feasible inner optimum J*(t_f)",
        )
    if bad:
        ax.plot(
            [p.t_f_s for p in bad], [p.cost for p in bad], "x", color="tab:red", ms=8, label="infeasible inner solve"
        )
    if shooting.ok and shooting.duration_s is not None and shooting.cost is not None:
        ax.plot(
            [shooting.duration_s],
            [shooting.cost],
            "*",
            color="gold",
            mec="k",
            ms=14,
            label=f"returned plan: t_f {shooting.duration_s:.1f} s, J* {shooting.cost:.2f}",
        )
    if lower_bound_m is not None:
        ax.axhline(
            lower_bound_m, color="tab:green", ls="--", lw=1.0, label=f"continuous lower bound {lower_bound_m:.1f} m"
        )
    ax.ticklabel_format(useOffset=False)
    ax.set_xlabel("final time t_f (s)")
    ax.set_ylabel(f"cost J* ({shooting.cost_kind or 'distance'}; m for distance)")
    title = case.id if case.exit_angle_deg is None else f"exit angle {case.exit_angle_deg:+d}°"
    ax.set_title(f"Outer search over the final time, {title}")
    ax.grid(True, alpha=0.3)
    ax.margins(x=0.08, y=0.12)
    fig.legend(loc="outside right upper", fontsize=8)
    fig.text(
        0.01,
        0.01,
        "★ = the plan the planner returned (its t_f and cost). It need not be the lowest dot: a plan certified close\n"
        "to the lower bound ends the search, and ties go to the quicker t_f. Dots are every inner solve; limits are\n"
        "held at the samples (with a small allowance between them), so a dot can lie a hair below the bound.",
        fontsize=7.5,
        va="bottom",
        ha="left",
        color="0.25",
    )
    if not pts:
        ax.text(0.5, 0.5, "no outer-search record in this plan", transform=ax.transAxes, ha="center")
    return fig


def rh_contour_figure(
    case: Case, runs: Sequence[RecedingHorizonRun], thesis_best: tuple[float, float] | None
) -> Figure:
    """ln(cost) of the receding horizon over horizon length T and step dt (thesis Figure 4.4 / Appendix C)."""
    fig = Figure(figsize=(7.0, 5.0), layout="constrained")
    ax = fig.add_subplot()
    t = np.array([r.horizon_s for r in runs])
    dt = np.array([r.step_s for r in runs])
    cost = np.array([r.length_m for r in runs])
    ok = np.isfinite(cost)
    if ok.sum() >= 3 and len(np.unique(t[ok])) > 1 and len(np.unique(dt[ok])) > 1:
        cs = ax.tricontourf(t[ok], dt[ok], np.log(cost[ok]), levels=14, cmap="viridis")
        fig.colorbar(cs, ax=ax, label="ln(path length / m)")
    sc = ax.scatter(t[ok], dt[ok], c="w", edgecolors="k", s=14, zorder=3, label="runs that arrived")
    del sc
    if (~ok).any():
        ax.scatter(t[~ok], dt[~ok], marker="x", c="r", s=30, zorder=3, label="did not arrive")
    if ok.any():
        b = int(np.argmin(np.where(ok, cost, np.inf)))
        ax.scatter(
            [t[b]],
            [dt[b]],
            marker="D",
            c="tab:blue",
            edgecolors="w",
            s=150,
            zorder=4,
            label=f"minimum {cost[b]:.0f} m (T={t[b]:g} s, dt={dt[b]:g} s)",
        )
    if thesis_best is not None:
        ax.scatter(
            [thesis_best[0]],
            [thesis_best[1]],
            marker="*",
            c="gold",
            edgecolors="k",
            s=110,
            zorder=5,
            label=f"thesis' best (T={thesis_best[0]:g} s, dt={thesis_best[1]:g} s)",
        )
    ax.set_xlabel("horizon length T (s)")
    ax.set_ylabel("step dt (s)")
    title = case.id if case.exit_angle_deg is None else f"exit angle {case.exit_angle_deg:+d}°"
    ax.set_title(f"Receding-horizon cost contours, {title}")
    if len(t):  # a margin round the sweep, so the markers on its edges stay whole (contourf has sticky edges)
        for lim_set, v in ((ax.set_xlim, t), (ax.set_ylim, dt)):
            pad = 0.06 * max(float(v.max() - v.min()), 1e-9)
            lim_set(float(v.min()) - pad, float(v.max()) + pad)
    fig.legend(loc="outside lower center", ncols=2, fontsize=7)
    return fig


def summary_figure(rows: Sequence[dict[str, object]]) -> Figure:
    """Path length against exit angle for every planner, with the thesis' published values (thesis cases only)."""
    rows = [r for r in rows if r.get("exit_angle_deg") is not None]
    fig = Figure(figsize=(11.0, 5.5), layout="constrained")
    ax = fig.add_subplot()
    if not rows:
        ax.text(0.5, 0.5, "no thesis cases", transform=ax.transAxes, ha="center")
        return fig
    a = [float(r["exit_angle_deg"]) for r in rows]  # type: ignore[arg-type]

    def col(key: str) -> list[float]:
        return [float(r[key]) if r.get(key) is not None else math.nan for r in rows]  # type: ignore[arg-type]

    ax.plot(a, col("thesis_dubins_m"), "s", color="tab:red", mfc="none", ms=9, label="thesis: Dubins (Table 4.1)")
    ax.plot(a, col("dubins_thesis_m"), "-", color="tab:red", lw=1.0, label="ours: thesis-style Dubins")
    ax.plot(
        a,
        col("thesis_rh_min_m"),
        "^",
        color="tab:orange",
        mfc="none",
        ms=9,
        label="thesis: receding horizon (Table 4.3)",
    )
    ax.plot(a, col("rh_m"), "-", color="tab:orange", lw=1.0, label="ours: receding horizon (best T, dt)")
    ax.plot(a, col("thesis_shooting_m"), "o", color="tab:blue", mfc="none", ms=9, label="thesis: shooting (Table 4.1)")
    ax.plot(a, col("ours_m"), "-", color="tab:blue", lw=2.0, label="ours: shooting (plan_transfer)")
    ax.plot(a, col("lower_bound_m"), "--", color="tab:green", lw=1.2, label="continuous lower bound (true Dubins)")
    ax.set_xlabel("exit angle on the initial circle (deg, ccw from east)")
    ax.set_ylabel("transfer path length (m)")
    ax.set_title("Transfer length by planner: thesis Chapter 4 reproduced")
    ax.grid(True, alpha=0.3)
    fig.legend(loc="outside right upper", fontsize=8)
    return fig
