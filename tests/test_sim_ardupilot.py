"""Issue 3 item 2: the ArduPilot-flavoured simulator flown over raw pymavlink (a real subprocess, real UDP).

All timing is read off the vehicle's own clock (``time_boot_ms``), so the GUID_TIMEOUT checks do not depend on
how fast this machine is.
"""

from __future__ import annotations

import math
import time

from pymavlink import mavutil
from sim_helpers import running_sim

mavlink = mavutil.mavlink
SPEEDUP = 20.0


class Client:
    def __init__(self, url: str) -> None:
        self.conn = mavutil.mavlink_connection(url, source_system=255, source_component=190, dialect="ardupilotmega")
        self.conn.mav.heartbeat_send(mavlink.MAV_TYPE_GCS, mavlink.MAV_AUTOPILOT_INVALID, 0, 0, 0)
        self.t_s = 0.0  # vehicle time of the newest GLOBAL_POSITION_INT
        self.pos = None
        self.texts: list[str] = []

    def close(self) -> None:
        self.conn.close()

    def recv(self, types, timeout_s: float = 3.0):
        deadline = time.monotonic() + timeout_s
        while time.monotonic() < deadline:
            msg = self.conn.recv_match(blocking=True, timeout=0.2)
            if msg is None:
                continue
            kind = msg.get_type()
            if kind == "GLOBAL_POSITION_INT":
                self.t_s, self.pos = msg.time_boot_ms / 1000.0, msg
            elif kind == "STATUSTEXT":
                self.texts.append(msg.text)
            if kind in types:
                return msg
        raise AssertionError(f"no {types} within {timeout_s} s")

    def command(self, command: int, *params: float) -> int:
        p = list(params) + [0.0] * (7 - len(params))
        self.conn.mav.command_long_send(1, 1, command, 0, *p)
        while True:
            ack = self.recv(["COMMAND_ACK"])
            if ack.command == command:
                return int(ack.result)

    def heartbeat(self):
        while True:
            hb = self.recv(["HEARTBEAT"])
            if hb.get_srcComponent() == 1:
                return hb

    def until(self, t_s: float) -> None:
        """Read messages until the vehicle's clock passes ``t_s``."""
        while self.t_s < t_s:
            self.recv(["GLOBAL_POSITION_INT"], timeout_s=5.0)

    @property
    def speed_mps(self) -> float:
        return math.hypot(self.pos.vx, self.pos.vy) / 100.0

    @property
    def ne_m(self) -> tuple[float, float]:
        lat0, lon0 = 47.397742, 8.545594
        n = math.radians(self.pos.lat * 1e-7 - lat0) * 6378137.0
        e = math.radians(self.pos.lon * 1e-7 - lon0) * 6378137.0 * math.cos(math.radians(lat0))
        return n, e

    def setpoint(self, mask: int, pos=(0.0, 0.0, 0.0), vel=(0.0, 0.0, 0.0)) -> None:
        self.conn.mav.set_position_target_local_ned_send(
            int(self.t_s * 1000), 1, 1, mavlink.MAV_FRAME_LOCAL_NED, mask, *pos, *vel, 0, 0, 0, 0, 0
        )


POS_ONLY = 0b110111111000
VEL_ONLY = 0b110111000111


def test_arducopter_guided_takeoff_guid_timeout_and_persistent_position_target():
    with running_sim(flavor="ardupilot", vehicle="copter", speedup=SPEEDUP) as sim:
        c = Client(sim.udpout_url)
        try:
            hb = c.heartbeat()
            assert (hb.autopilot, hb.type, hb.custom_mode) == (
                mavlink.MAV_AUTOPILOT_ARDUPILOTMEGA,
                mavlink.MAV_TYPE_QUADROTOR,
                0,
            )  # STABILIZE
            c.conn.mav.param_request_read_send(1, 1, b"GUID_TIMEOUT", -1)
            assert c.recv(["PARAM_VALUE"]).param_value == 3.0
            assert c.command(mavlink.MAV_CMD_DO_SET_MODE, 1, 4) == mavlink.MAV_RESULT_ACCEPTED
            assert c.command(mavlink.MAV_CMD_COMPONENT_ARM_DISARM, 1) == mavlink.MAV_RESULT_ACCEPTED
            c.heartbeat()
            hb = c.heartbeat()  # the one after the change
            assert hb.custom_mode == 4 and hb.base_mode & mavlink.MAV_MODE_FLAG_SAFETY_ARMED
            assert c.command(mavlink.MAV_CMD_NAV_TAKEOFF, 0, 0, 0, 0, 0, 0, 12.0) == mavlink.MAV_RESULT_ACCEPTED
            c.recv(["GLOBAL_POSITION_INT"])
            c.until(c.t_s + 12.0)
            assert abs(c.pos.relative_alt / 1000.0 - 12.0) < 0.5

            # one velocity target: flown until GUID_TIMEOUT (3 s), then the copter stops (still GUIDED)
            c.setpoint(VEL_ONLY, vel=(4.0, 0.0, 0.0))
            t_sent = c.t_s
            c.until(t_sent + 2.5)
            assert c.speed_mps > 3.0
            c.until(t_sent + 8.0)
            assert c.speed_mps < 0.2
            stopped = c.ne_m
            assert 10.0 < stopped[0] < 4.0 * 3.5 + 4.0  # flew ~3 s at 4 m/s, then braked; no run-away
            c.until(c.t_s + 4.0)
            assert math.dist(c.ne_m, stopped) < 1.0
            assert c.heartbeat().custom_mode == 4

            # one position target: it persists far beyond GUID_TIMEOUT
            c.setpoint(POS_ONLY, pos=(80.0, -40.0, -12.0))
            c.until(c.t_s + 30.0)
            assert math.dist(c.ne_m, (80.0, -40.0)) < 1.0
            assert c.heartbeat().custom_mode == 4

            # LOITER via the legacy SET_MODE message, then LAND: lands and disarms
            c.conn.mav.set_mode_send(1, mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, 5)
            c.until(c.t_s + 1.5)
            assert c.heartbeat().custom_mode == 5
            assert c.command(mavlink.MAV_CMD_NAV_LAND) == mavlink.MAV_RESULT_ACCEPTED
            c.until(c.t_s + 20.0)
            hb = c.heartbeat()
            assert hb.custom_mode == 9 and not hb.base_mode & mavlink.MAV_MODE_FLAG_SAFETY_ARMED
            assert c.pos.relative_alt == 0
        finally:
            c.close()


def test_arduplane_ignores_local_setpoints_and_loiters_in_guided():
    with running_sim(flavor="ardupilot", vehicle="plane", speedup=SPEEDUP) as sim:
        c = Client(sim.udpout_url)
        try:
            hb = c.heartbeat()
            assert (hb.type, hb.custom_mode) == (mavlink.MAV_TYPE_FIXED_WING, 0)  # MANUAL
            assert c.command(mavlink.MAV_CMD_NAV_TAKEOFF, 0, 0, 0, 0, 0, 0, 50.0) == mavlink.MAV_RESULT_DENIED
            assert c.command(mavlink.MAV_CMD_COMPONENT_ARM_DISARM, 1) == mavlink.MAV_RESULT_ACCEPTED
            assert c.command(mavlink.MAV_CMD_DO_SET_MODE, 1, 13) == mavlink.MAV_RESULT_ACCEPTED  # TAKEOFF
            c.recv(["GLOBAL_POSITION_INT"])
            c.until(c.t_s + 40.0)
            assert c.heartbeat().custom_mode == 12  # LOITER once at TKOFF_ALT
            assert abs(c.pos.relative_alt / 1000.0 - 50.0) < 1.0
            assert c.command(mavlink.MAV_CMD_DO_SET_MODE, 1, 15) == mavlink.MAV_RESULT_ACCEPTED  # GUIDED
            here = c.ne_m
            n_texts = len(c.texts)
            for _ in range(20):  # a stream of local setpoints far away: ignored, and said so once
                c.setpoint(POS_ONLY, pos=(5000.0, 5000.0, -50.0))
                c.until(c.t_s + 0.5)
            said = [t for t in c.texts[n_texts:] if "LOCAL_NED" in t]
            assert len(said) == 1, c.texts
            assert math.dist(c.ne_m, here) < 2 * 600.0 + 20.0  # still loitering about where GUIDED began
            assert c.speed_mps >= 20.0 - 0.1
        finally:
            c.close()
