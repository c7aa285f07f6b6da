"""Path-indexed progress (pure), shared by the fixed-wing executors: where along the plan the aircraft is.

The aircraft is followed by its own position, never by the clock: each tick its position is projected onto the
transfer (:func:`companion.service._executors._path.project`, in a window around the last progress so the
progress never jumps to a part of the path that passes close by), and once the projection reaches the
transfer's end it is projected onto the target circle from then on (sticky: a plane that overshoots the end
stays on the circle). "Arrived" is on the circle and within the arrival tolerance of it. A new plan (a replan
splices a new segment in) starts the progress again from its own start.

Before the first plan takes effect there is no transfer yet: the reference is the predicted arc the vehicle is
flying by itself (time-indexed, as for every executor). ``lead_s`` takes a plan up that long *before* it takes
effect: the aircraft is then a lead's flight short of the plan's start, on the arc that meets it there, and is
given the plan's start (its tangent and first curvature) early. An autopilot whose bank follows its setpoint with
a first-order lag of time constant ``tau`` (PX4 FW_R_TC, ArduPlane RLL2SRV_TCONST) reaches a curvature stepped at
``t0 - tau`` with no heading lost: the heading lag of a step, ``V tau dkappa``, is what the early step cancels.
Without it the plan's first turn (often the other way round from the loiter the plane was on: a bank reversal)
starts ``V tau |dkappa|`` of heading late, which an aircraft turning at its airframe's limit cannot win back
until the turn ends.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace
from typing import Any

from companion.service._executors._base import ExecInput, Progress, arc_reference, plan_parts
from companion.service._executors._path import PathPoint, SampledPath, project, project_circle, sample_segment
from companion.service._schedule import CircleHold, PlanSegment, Setpoint

__all__ = ["FollowState", "Following", "ahead_point", "follow", "predicted_start", "reference_setpoint"]

#: the projection is "at the end" this close to it (m)
_END_MARGIN_M = 0.5


@dataclass(frozen=True, slots=True)
class FollowState:
    seg: PlanSegment
    path: SampledPath
    s_m: float = 0.0
    on_circle: bool = False


@dataclass(frozen=True, slots=True)
class Following:
    """What :func:`follow` found: the path point, its altitude, the state, the progress; ``point`` is None
    while the vehicle still flies itself (``fallback`` is then the time-indexed predicted arc)."""

    point: PathPoint | None
    down_m: float
    circle: CircleHold | None
    state: FollowState | None
    progress: Progress
    fallback: Setpoint | None


def follow(inp: ExecInput, state: Any, *, lead_s: float = 0.0) -> Following:
    """Where the vehicle is along the plan in effect at ``now_s + lead_s`` (see the module header)."""
    seg, hold = plan_parts(inp.schedule, inp.now_s + max(lead_s, 0.0))
    pos = inp.vehicle.position_ned_m
    if seg is None or pos is None:
        sp, _ = arc_reference(inp.schedule, inp.now_s)
        return Following(None, sp.position_ned_m[2], hold, None, Progress(0.0, math.nan, math.nan, False, False), sp)
    st = state if isinstance(state, FollowState) and state.seg is seg else FollowState(seg, sample_segment(seg))
    q = (pos[0], pos[1])
    length = st.path.length_m
    down = seg.down_m
    if not st.on_circle:
        pt = project(st.path, q, s_hint_m=st.s_m)
        at_end = pt.s_m >= length - _END_MARGIN_M
        st = replace(st, s_m=max(st.s_m, pt.s_m) if not at_end else length, on_circle=at_end and hold is not None)
        if not st.on_circle:
            prog = Progress(pt.s_m, length, pt.cross_track_m, False, False)
            return Following(pt, down, hold, st, prog, None)
    assert hold is not None
    pt = project_circle(hold.centre_ne_m, hold.radius_m, hold.direction, q, speed_mps=hold.speed_mps)
    arrived = abs(pt.cross_track_m) <= inp.arrival_tolerance_m
    return Following(pt, hold.down_m, hold, st, Progress(length, length, pt.cross_track_m, True, arrived), None)


def reference_setpoint(pt: PathPoint, down_m: float, t_s: float, *, speed_mps: float | None = None) -> Setpoint:
    """The path point as a full setpoint: tangent velocity at ``speed_mps`` (default: the plan's speed there)
    and the acceleration normal to it that turns on the path's curvature (``kappa v^2``, to the right for
    ``kappa`` > 0), local NED."""
    v = pt.speed_mps if speed_mps is None else speed_mps
    tn, te = pt.tangent_ne
    a_n = pt.kappa_inv_m * v * v
    return Setpoint(
        t_s, (pt.position_ne_m[0], pt.position_ne_m[1], down_m), (v * tn, v * te, 0.0), (-a_n * te, a_n * tn, 0.0)
    )


def ahead_point(f: Following, pt: PathPoint, dist_m: float) -> PathPoint:
    """The plan's point ``dist_m`` further along from ``pt`` (past the transfer's end: on the circle)."""
    if not f.progress.on_circle and f.state is not None:
        end = f.state.path.length_m
        if pt.s_m + dist_m <= end or f.circle is None:
            return f.state.path.point_at(pt.s_m + dist_m)
        return _along_circle(f.circle, f.state.path.point_at(end).position_ne_m, pt.s_m + dist_m - end)
    assert f.circle is not None
    return _along_circle(f.circle, pt.position_ne_m, dist_m)


def _along_circle(hold: CircleHold, from_ne_m: tuple[float, float], dist_m: float) -> PathPoint:
    c = hold.centre_ne_m
    phi = math.atan2(from_ne_m[1] - c[1], from_ne_m[0] - c[0])
    phi += (1.0 if hold.direction == "cw" else -1.0) * dist_m / hold.radius_m
    p = (c[0] + hold.radius_m * math.cos(phi), c[1] + hold.radius_m * math.sin(phi))
    return project_circle(c, hold.radius_m, hold.direction, p, speed_mps=hold.speed_mps)


def predicted_start(inp: ExecInput, state: Any, t_s: float) -> Setpoint | None:
    """Where a replan taking effect at ``t_s`` should start: the plan's point the aircraft reaches by then at its
    own ground speed from its projection now (not the clock's point), at that speed; None before a plan."""
    f = follow(inp, state)
    if f.point is None:
        return None
    vn, ve, _ = inp.vehicle.velocity_ned_mps
    speed = max(math.hypot(vn, ve), 1.0)
    pt = ahead_point(f, f.point, speed * max(t_s - inp.now_s, 0.0))
    return reference_setpoint(pt, f.down_m, t_s, speed_mps=speed)
