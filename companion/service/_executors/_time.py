"""The time-indexed executor (multicopters): the plan's setpoint at the vehicle's clock, every tick.

Today's behaviour, moved behind the executor interface: ``SET_POSITION_TARGET_LOCAL_NED`` in
``MAV_FRAME_LOCAL_NED`` with type_mask ``0x0C00`` (position, velocity and acceleration used; yaw and yaw rate
ignored), which PX4's multicopter offboard and ArduCopter GUIDED both track (ArduCopter SITL: about 0.2 m on a
50 m circle with the acceleration fed forward, see ENVIRONMENT notes in ``docs/service.md``). A multicopter
flies the speed it is told, so the clock is the right index; progress is reported by the plan's clock too.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from companion.service._events import OutCommand, SendCommand, SendCommandInt, SendSetpoint
from companion.service._executors._base import NO_PROGRESS, ExecInput, ExecStep, LinkTarget, Progress, plan_parts
from companion.service._executors._path import SampledPath, project, sample_segment
from companion.service._schedule import PlanSegment, Setpoint

__all__ = ["TYPE_MASK_POSITION", "TYPE_MASK_POS_VEL_ACC", "TimeExecutor", "setpoint_message"]

#: type_mask: position + velocity + acceleration used, yaw and yaw rate ignored (bits 10, 11), bit 9 clear.
TYPE_MASK_POS_VEL_ACC = 0x0C00
#: type_mask: position only (velocity bits 3-5, acceleration bits 6-8, yaw 10, yaw rate 11 ignored).
TYPE_MASK_POSITION = 0x0DF8


def setpoint_message(sp: Setpoint, link: LinkTarget, type_mask: int = TYPE_MASK_POS_VEL_ACC) -> SendSetpoint:
    return SendSetpoint(
        link.time_boot_ms,
        link.system_id,
        link.component_id,
        type_mask,
        sp.position_ned_m,
        sp.velocity_ned_mps,
        sp.accel_ned_mps2,
    )


@dataclass(frozen=True, slots=True)
class _TimeState:
    seg: PlanSegment | None
    path: SampledPath | None


@dataclass(frozen=True, slots=True)
class TimeExecutor:
    """Stream ``schedule.setpoint_at(now)``; progress by the plan's clock."""

    name: str = "time"
    #: progress and cross-track come from the clock's setpoint (False) or the aircraft's projection (True)
    path_indexed: bool = False

    def step(self, inp: ExecInput, state: Any) -> ExecStep:
        sp = inp.schedule.setpoint_at(inp.now_s)
        cmds: tuple[OutCommand, ...] = (setpoint_message(sp, inp.link),)
        seg, _ = plan_parts(inp.schedule, inp.now_s)
        if seg is None:
            return ExecStep(cmds, sp, NO_PROGRESS, state)
        st = state if isinstance(state, _TimeState) and state.seg is seg else _TimeState(seg, sample_segment(seg))
        assert st.path is not None
        path = st.path
        s_clock = float(_interp_time(path, inp.now_s))
        cross = math.nan
        pos = inp.vehicle.position_ned_m
        if pos is not None:
            cross = project(path, (pos[0], pos[1]), s_hint_m=s_clock, back_m=200.0, ahead_m=200.0).cross_track_m
        arrived = inp.now_s >= seg.t_end_s
        return ExecStep(cmds, sp, Progress(s_clock, path.length_m, cross, arrived, arrived), st)

    def mode_command(self, inp: ExecInput, *, offboard: bool) -> SendCommand | SendCommandInt | None:
        return None

    def release(self, inp: ExecInput) -> tuple[OutCommand, ...]:
        return ()


def _interp_time(path: SampledPath, t_s: float) -> float:
    return float(np.interp(t_s, path.t_s, path.s_m))
