"""The path-indexed executor for PX4 fixed-wing offboard: the setpoint is chosen from where the aircraft is.

What PX4 does with an offboard ``SET_POSITION_TARGET_LOCAL_NED`` on a fixed-wing (PX4-Autopilot main,
``src/modules/fw_mode_manager/FixedWingModeManager.cpp`` @000f5fd, the offboard branch of ``Run()`` that fills
``_pos_sp_triplet.current`` from ``trajectory_setpoint`` (:2110), and ``control_auto_path`` (:1060); the model of
it, with every line cited, is :mod:`sitl_bridge._fw_px4`):

- with a finite velocity the setpoint is flown in *path mode*: ``navigatePathTangent(curr_pos, curr_wp,
  velocity_2d.normalized(), ...)`` (:1073) takes the position as the closest point of a path and the velocity's
  *direction* as its tangent; the acceleration component normal to the velocity becomes a turn radius
  (``loiter_radius = direction * |v|^2 / |a_normal|``, :2154), i.e. the path's curvature, fed forward to NPFG.
  Where the point is along the path is ignored, and so is the commanded speed (``cruising_speed = NAN; //
  ignored``, :2118: TECS flies the trim airspeed, FW_AIRSPD_TRIM) and the along-track acceleration;
- with position only it flies straight at the point (*waypoint mode*, ``navigateWaypoint`` in
  ``control_auto_position``, :848: the offboard block clears the triplet, :2115, so there is no previous waypoint
  and not ``navigateWaypoints``).

So a setpoint that moves with the clock drifts along the path whenever the aircraft's real speed differs from the
plan's, and NPFG sees the along-track error as nothing at all while the tangent it is given belongs to another
part of the path. This executor gives PX4 what path mode rewards: the projection of the aircraft's own position
onto the plan (then onto the circle), the tangent there, and ``kappa v^2`` normal to it so that PX4 recovers the
path's own radius of curvature (strategy ``"project"``, the default). Strategy ``"lookahead"`` sends a point
``lookahead_m`` further along, position only (waypoint mode): the simple carrot, kept to measure against.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace
from typing import Any

from companion.service._events import OutCommand, SendCommand, SendCommandInt
from companion.service._executors._base import ExecInput, ExecStep
from companion.service._executors._follow import ahead_point, follow, predicted_start, reference_setpoint
from companion.service._executors._time import TYPE_MASK_POS_VEL_ACC, TYPE_MASK_POSITION, setpoint_message
from companion.service._schedule import Setpoint

__all__ = ["STRATEGIES", "Px4FixedWingExecutor"]

STRATEGIES = ("project", "lookahead")


@dataclass(frozen=True, slots=True)
class Px4FixedWingExecutor:
    strategy: str = "project"
    lookahead_m: float = 60.0
    #: the curvature fed forward is the path's this far ahead, s of flight: PX4's roll follows its setpoint with
    #: a first-order lag of FW_R_TC (0.4 s, src/modules/fw_att_control/fw_att_control_params.yaml @5ba4d99:12), so
    #: a curvature change is asked that early; and a new plan is taken up that early too (its first turn's bank),
    #: see :func:`._follow.follow`
    curvature_lead_s: float = 0.4
    path_indexed: bool = True

    @property
    def name(self) -> str:
        return f"px4-fw-{self.strategy}"

    def __post_init__(self) -> None:
        if self.strategy not in STRATEGIES:
            raise ValueError(f"strategy must be one of {STRATEGIES}, got {self.strategy!r}")
        if not self.lookahead_m > 0:
            raise ValueError(f"lookahead_m must be > 0, got {self.lookahead_m}")

    def step(self, inp: ExecInput, state: Any) -> ExecStep:
        f = follow(inp, state, lead_s=self.curvature_lead_s if self.strategy == "project" else 0.0)
        if f.point is None:
            assert f.fallback is not None
            return ExecStep((setpoint_message(f.fallback, inp.link),), f.fallback, f.progress, f.state)
        pt = f.point
        mask = TYPE_MASK_POS_VEL_ACC
        if self.curvature_lead_s > 0 and self.strategy == "project":
            vn, ve, _ = inp.vehicle.velocity_ned_mps
            ahead = ahead_point(f, pt, self.curvature_lead_s * math.hypot(vn, ve))
            pt = replace(pt, kappa_inv_m=ahead.kappa_inv_m)
        if self.strategy == "lookahead":
            pt = ahead_point(f, pt, self.lookahead_m)
            mask = TYPE_MASK_POSITION
        ref = reference_setpoint(pt, f.down_m, inp.now_s)
        cmds: tuple[OutCommand, ...] = (setpoint_message(ref, inp.link, mask),)
        return ExecStep(cmds, ref, f.progress, f.state)

    def mode_command(self, inp: ExecInput, *, offboard: bool) -> SendCommand | SendCommandInt | None:
        return None  # PX4: the core's OFFBOARD / AUTO.LOITER

    def replan_start(self, inp: ExecInput, state: Any, t_s: float) -> Setpoint | None:
        """A replan starts where the aircraft will be on the plan at ``t_s``, not where the clock is."""
        return predicted_start(inp, state, t_s)

    def release(self, inp: ExecInput) -> tuple[OutCommand, ...]:
        return ()
