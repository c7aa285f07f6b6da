"""The report's figures, as matplotlib ``Figure`` objects (no pyplot): the map, the limits, the planner.

One colour per quantity in every figure, the same as the viewer's (``_style.COLOURS``): the vehicle orange,
the setpoints blue, the active plan green, the limits grey dashed. Legends sit outside the axes (above the
plots, right of the map), so they never cover data. The transfer (from the first plan's start on the vehicle
clock to the end of the last plan) is shaded in the time plots and its start and arrival marked on the map.

A take-off spike (the vehicle's acceleration from the ground, 50-100 m/s²) squashed the limit plots to a flat
line. The y axis of each limit plot now covers the limits and every sample from the transfer's start on
(``value_range``); earlier samples outside it are clipped, and the panel says by how much and when. A spike
during or after the transfer is never clipped.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Any

import numpy as np
from matplotlib.figure import Figure

from companion.recording._reader import Recording
from companion.recording._style import COLOURS

__all__ = [
    "limits_figure",
    "map_figure",
    "planner_figure",
    "transfer_window_s",
    "value_range",
]


def mpl(name: str) -> Any:
    """A ``_style.COLOURS`` entry as a matplotlib colour (an RGB or RGBA tuple of 0..1)."""
    return tuple(c / 255.0 for c in COLOURS[name])


VEHICLE, SETPOINT, PLAN, LIMIT = mpl("vehicle"), mpl("setpoint"), mpl("plan_active"), (0.35, 0.35, 0.35)
TRANSFER_SHADE = (*mpl("plan_active")[:3], 0.10)


def transfer_window_s(plans: Sequence[Any]) -> tuple[float, float] | None:
    """(start, arrival) of the transfer on the vehicle clock: the first plan's start to the last plan's end."""
    spans = [
        (p.t_start_vehicle_s, p.t_start_vehicle_s + p.duration_s)
        for p in plans
        if math.isfinite(p.t_start_vehicle_s) and math.isfinite(p.duration_s)
    ]
    if not spans:
        return None
    return spans[0][0], spans[-1][1]


def value_range(
    t_s: np.ndarray, values: np.ndarray, limits: Sequence[float], from_s: float | None, *, pad: float = 0.08
) -> tuple[float, float]:
    """The y range of a limit plot, padded by ``pad`` of its span either side.

    It covers the ``limits``, every finite value at ``t_s >= from_s`` (the transfer and after; every value if
    ``from_s`` is None), and the earlier values that lie within one limit span of the limits. Only earlier
    values farther out (a take-off spike: 100 m/s² against a ±3 m/s² box) fall off the axis.
    """
    values = np.asarray(values, dtype=float)
    if values.ndim == 1:
        values = values[:, None]
    lims = [float(x) for x in limits if math.isfinite(x)]
    keep = np.isfinite(values)
    late = np.ones(len(t_s), dtype=bool) if from_s is None else np.asarray(t_s) >= from_s
    if lims and from_s is not None:
        l_lo, l_hi = min(lims), max(lims)
        reach = max(l_hi - l_lo, 1e-12)
        near = (values >= l_lo - reach) & (values <= l_hi + reach)
        keep &= late[:, None] | near
    elif from_s is not None:
        keep &= late[:, None]
    pool = lims + [float(x) for x in values[keep]]
    if not pool:
        return (-1.0, 1.0)
    lo, hi = min(pool), max(pool)
    span = hi - lo if hi > lo else max(abs(hi), 1e-9)
    return lo - pad * span, hi + pad * span


def _series(rec: Recording, entity: str) -> tuple[np.ndarray, np.ndarray]:
    if entity not in rec:
        return np.empty(0), np.empty((0, 0))
    e = rec[entity].temporal().rows_with("Scalars:scalars")
    values = e.array("Scalars:scalars")
    if values.ndim == 1:
        values = values[:, None]
    return e.t_vehicle_s, values


def map_figure(rec: Recording, a: Any) -> Figure:
    """Planned vs flown, top-down (east right, north up, m): circles, plans, flown path, the markers."""
    fig = Figure(figsize=(10, 8), layout="constrained")
    ax = fig.add_subplot()
    for name in ("initial", "target"):
        entity = f"world/circles/{name}"
        if entity in rec:
            c = rec[entity]
            cn, ce, r = (float(c.last(k)) for k in ("centre_north_m", "centre_east_m", "radius_m"))
            th = np.linspace(0, 2 * math.pi, 361)
            ax.plot(
                ce + r * np.sin(th),
                cn + r * np.cos(th),
                color=mpl(name),
                lw=3.0,
                ls="--",
                alpha=0.8,
                zorder=1,
                label=f"{name} circle ({c.last('direction')}, r {r:g} m)",
            )
    plans = [p for p in a.plans if len(p.north_m)]
    for p in plans:
        active = p is plans[-1]
        # the plan wide and beneath, the flown path thin on top: both stay visible where they coincide
        ax.plot(
            p.east_m,
            p.north_m,
            color=PLAN if active else (0.6, 0.6, 0.6),
            lw=6 if active else 2,
            alpha=0.55 if active else 0.8,
            solid_capstyle="round",
            zorder=2,
            label=f"plan {p.index} ({p.reason})" + (", active" if active else ", superseded"),
        )
    pos = a.vehicle_pos_ned_m
    if len(pos):
        ax.plot(pos[:, 1], pos[:, 0], color=VEHICLE, lw=1.0, zorder=3, label="flown")
        ax.plot(pos[0, 1], pos[0, 0], "s", color=VEHICLE, mec="k", ms=7, zorder=4, label="take-off")
    if plans:
        p = plans[-1]
        ax.plot(
            p.east_m[0], p.north_m[0], "^", color="w", mec="k", ms=10, zorder=5,
            label=f"transfer start (t {p.t_start_vehicle_s:.1f} s)",
        )  # fmt: skip
        ax.plot(
            p.east_m[-1], p.north_m[-1], "*", color=mpl("arrival"), mec="k", ms=15, zorder=5,
            label=f"arrival (t {p.t_start_vehicle_s + p.duration_s:.1f} s)",
        )  # fmt: skip
    if "world/target" in rec:
        t = rec["world/target"].rows_with("north_m")
        if len(t):
            ax.plot(t.array("east_m"), t.array("north_m"), "x", color=mpl("target_obj"), zorder=4, label="target")
    ax.set_xlabel("east (m)")
    ax.set_ylabel("north (m)")
    ax.set_aspect("equal", adjustable="datalim")
    ax.grid(True, alpha=0.3)
    if ax.get_legend_handles_labels()[0]:
        fig.legend(loc="outside right upper", fontsize=9)
    ax.set_title("planned vs flown (local NED, north up)")
    return fig


#: (entity, y label, value columns as (column, name, colour), limit columns)
_LIMIT_PANELS = (
    ("metrics/speed", "horizontal speed (m/s)", ((0, "vehicle", VEHICLE), (1, "setpoint", SETPOINT)), (2, 3)),
    ("metrics/accel_body_x", "body x accel (m/s²)", ((1, "vehicle", VEHICLE), (0, "setpoint", SETPOINT)), (2, 3)),
    ("metrics/accel_body_y", "body y accel (m/s², right +)", ((1, "vehicle", VEHICLE), (0, "setpoint", SETPOINT)), (2, 3)),
    ("metrics/curvature", "curvature (1/m, right +)", ((1, "vehicle", VEHICLE), (0, "setpoint", SETPOINT)), (2, 3)),
)  # fmt: skip


def limits_figure(rec: Recording, a: Any) -> Figure:
    """Speed, body-frame accelerations and curvature against their limits, over the whole flight."""
    fig = Figure(figsize=(11, 10), layout="constrained")
    axes = fig.subplots(len(_LIMIT_PANELS), 1, sharex=True)
    window = transfer_window_s(a.plans)
    for ax, (entity, label, columns, limit_cols) in zip(axes, _LIMIT_PANELS, strict=True):
        t, v = _series(rec, entity)
        if window is not None:
            ax.axvspan(*window, color=TRANSFER_SHADE, lw=0, zorder=0)
            for x in window:
                ax.axvline(x, color=PLAN, lw=1.0, ls=":", zorder=1)
        if len(t):
            for col, name, colour in reversed(columns):  # the setpoint wide beneath, the vehicle thin on top
                ok = np.isfinite(v[:, col])
                wide = name == "setpoint"
                ax.plot(
                    t[ok], v[ok, col], lw=2.2 if wide else 1.0, color=colour, alpha=0.8 if wide else 1.0, zorder=3,
                    label=name,
                )  # fmt: skip
            limits: list[float] = []
            for col in limit_cols:
                ok = np.isfinite(v[:, col])
                if np.any(ok):
                    ax.plot(t[ok], v[ok, col], color=LIMIT, lw=1.2, ls="--", zorder=2, label="limit")
                    limits += [float(np.nanmin(v[ok, col])), float(np.nanmax(v[ok, col]))]
            values = v[:, [c for c, _, _ in columns]]
            lo, hi = value_range(t, values, limits, window[0] if window else None)
            ax.set_ylim(lo, hi)
            _note_clipped(ax, t, values, lo, hi)
        ax.set_ylabel(label)
        ax.grid(True, alpha=0.3)
    axes[-1].set_xlabel("vehicle time (s)")
    handles = [
        axes[0].plot([], [], color=VEHICLE, lw=1.5, label="vehicle")[0],
        axes[0].plot([], [], color=SETPOINT, lw=2.2, alpha=0.8, label="setpoint")[0],
        axes[0].plot([], [], color=LIMIT, lw=1.2, ls="--", label="limit")[0],
    ]
    if window is not None:
        from matplotlib.patches import Patch

        handles.append(
            Patch(
                facecolor=TRANSFER_SHADE,
                edgecolor=PLAN,
                ls=":",
                label=f"transfer: start {window[0]:.1f} s to arrival {window[1]:.1f} s",
            )
        )
    fig.legend(handles=handles, loc="outside lower center", ncols=len(handles), fontsize=9)
    fig.suptitle("values against their limits (a spike before the transfer, e.g. the take-off, is clipped)")
    return fig


def _note_clipped(ax: Any, t: np.ndarray, values: np.ndarray, lo: float, hi: float) -> None:
    """Say, in the panel's corner, which samples lie off the axis (only ever before the transfer)."""
    ok = np.isfinite(values)
    row_max = np.where(ok, values, -np.inf).max(axis=1)
    row_min = np.where(ok, values, np.inf).min(axis=1)
    notes = []
    if np.any(row_max > hi):
        i = int(np.argmax(row_max))
        notes.append(f"up to {row_max[i]:.3g} at t {t[i]:.1f} s")
    if np.any(row_min < lo):
        i = int(np.argmin(row_min))
        notes.append(f"down to {row_min[i]:.3g} at t {t[i]:.1f} s")
    if notes:  # above the panel, not on it
        ax.set_title("clipped before the transfer: " + ", ".join(notes), loc="right", fontsize=8, color="0.3")


def planner_figure(rec: Recording, a: Any) -> Figure:
    """The planner per plan: solve time (ms) and gap to the lower bound (%); one plan is a card of its numbers."""
    plans = list(a.plans)
    if len(plans) <= 1:
        return _plan_card(rec, plans[0] if plans else None)
    fig = Figure(figsize=(11, 4.5), layout="constrained")
    ax1, ax2 = fig.subplots(1, 2)
    idx = np.arange(len(plans))
    ticks = [f"{p.index}\n{p.reason}" for p in plans]
    solve = [p.solve_time_ms if math.isfinite(p.solve_time_ms) else 0.0 for p in plans]
    gap_pct = [100.0 * p.gap if math.isfinite(p.gap) else 0.0 for p in plans]
    ax1.bar(idx, solve, color=PLAN)
    ax1.set_ylabel("solve time (ms)")
    ax2.bar(idx, gap_pct, color=PLAN)
    ax2.set_ylabel("gap to the lower bound (%)")
    for ax, vals, fmt in ((ax1, solve, "{:.0f} ms"), (ax2, gap_pct, "{:.3f} %")):
        ax.set_xticks(idx, ticks)
        ax.set_xlabel("plan (reason)")
        ax.grid(True, axis="y", alpha=0.3)
        ax.margins(y=0.15)
        for x, y in zip(idx, vals, strict=True):
            ax.annotate(
                fmt.format(y), (x, y), ha="center", va="bottom", fontsize=8, xytext=(0, 2), textcoords="offset points"
            )
    fig.suptitle("planner: solve time and gap per plan (gap = length / certified lower bound - 1)")
    return fig


def _plan_card(rec: Recording, p: Any) -> Figure:
    """One plan: its numbers as text (a one-bar chart says nothing)."""
    fig = Figure(figsize=(8, 1.7), layout="constrained")
    ax = fig.add_subplot()
    ax.set_axis_off()
    if p is None:
        lines = ["no plan in this recording"]
    else:
        entity = f"world/plans/{p.index}"
        bound = rec[entity].last("lower_bound_m") if entity in rec else None
        bound_text = f"{float(bound):.1f} m" if bound is not None and math.isfinite(float(bound)) else "n/a"
        gap = f"{100.0 * p.gap:.3f} %" if math.isfinite(p.gap) else "n/a"
        lines = [
            f"plan {p.index} ({p.reason}): {p.status}",
            f"solve time  {p.solve_time_ms:.0f} ms",
            f"length  {p.length_m:.1f} m  (certified lower bound {bound_text}, gap {gap})",
            f"duration  {p.duration_s:.1f} s, from t {p.t_start_vehicle_s:.1f} s on the vehicle clock",
        ]
    ax.text(0.0, 1.0, "\n".join(lines), va="top", ha="left", fontsize=12, family="monospace", linespacing=1.5)
    fig.suptitle("planner: the one plan of this flight")
    return fig
