"""The fixed-wing models flown over real loopback UDP: ``sitl-bridge sim`` as a subprocess, a pymavlink client.

ArduPlane: a course-hold on a 250 m circle with MAV_CMD_GUIDED_CHANGE_HEADING at 5 Hz holds the circle within
the real ArduPlane SITL figures of issue 12 (cross-track 10.7 m max / 8.4 m mean on the circle); when the
commands stop the heading persists (ArduPlane has no heading timeout); a DO_REPOSITION ends heading mode and the
plane loiters round the point. PX4: a nearest-point + tangent + centripetal stream holds a circle at trim.
Timing is on the simulator's clock (time_boot_ms), generous in wall time. Both fly in **lockstep**
(``sitl-bridge sim --lockstep``): the client is a lockstep follower that answers each of the simulator's ticks
after it has seen that step's frames and sent its commands (as PX4 answers HIL_SENSOR with
HIL_ACTUATOR_CONTROLS), so its 5 or 10 Hz law acts at the same simulated times however busy the machine is, and
the flight runs as fast as the two processes can step it rather than at a wall-clock pace.
"""

from __future__ import annotations

import math
import socket
import time

import pytest
from pymavlink.dialects.v20 import common as mavlink
from sim_helpers import running_sim

from companion.dynamics import VehicleLimits
from sitl_bridge._lockstep import MAX_AHEAD_S, TICK_MSG_ID, encode_ack

# like ArduPlane SITL's default plane (and PX4's SIH plane): agile, bank limited by the autopilot's roll limit
AGILE = VehicleLimits(
    v_min_mps=12.0, v_max_mps=30.0, accel_body_x_mps2=(-3.0, 3.0), accel_body_y_mps2=(-15.0, 15.0), r_min_m=0.0
)
G = 9.80665


class Client:
    def __init__(self, port: int) -> None:
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.sock.settimeout(0.2)
        self.addr = ("127.0.0.1", port)
        self.mav = mavlink.MAVLink(None, srcSystem=255, srcComponent=190)
        self.parser = mavlink.MAVLink(None)
        self.t_s = 0.0
        self.pos = (0.0, 0.0, 0.0)
        self.vel = (0.0, 0.0, 0.0)
        self.mode = -1
        self.acks: list[tuple[int, int]] = []
        self._each_t_s = -1.0
        self.send(mavlink.MAVLink_heartbeat_message(6, 8, 0, 0, 0, 3))
        self._ack(0)  # the hello: the simulator's time moves once its follower has said it is there

    def close(self) -> None:
        self.sock.close()

    def send(self, msg: mavlink.MAVLink_message) -> None:
        self.sock.sendto(msg.pack(self.mav), self.addr)

    def command(self, cmd: int, *p: float, as_int: bool = False, frame: int = 0, x: int = 0, y: int = 0) -> None:
        params = list(p) + [0.0] * (7 - len(p))
        if as_int:
            self.send(mavlink.MAVLink_command_int_message(1, 1, frame, cmd, 0, 0, *params[:4], x, y, params[6]))
        else:
            self.send(mavlink.MAVLink_command_long_message(1, 1, cmd, 0, *params))

    def _ack(self, t_us: int) -> None:
        # no timer of its own: the simulator steps to its own next deadline, and waits for this ack at each one
        self.sock.sendto(encode_ack(self.mav, t_us, next_in_s=MAX_AHEAD_S, hold_in_s=None), self.addr)

    def pump(self, each=None) -> None:
        """Read one datagram; at a lockstep tick (the end of a simulator step) run ``each`` if the step moved the
        vehicle's clock, then acknowledge the tick (the simulator steps on only then)."""
        try:
            data = self.sock.recv(65536)
        except TimeoutError:
            return
        for m in self.parser.parse_buffer(data) or []:
            if m.get_msgId() == TICK_MSG_ID:
                if each is not None and self.t_s != self._each_t_s:
                    self._each_t_s = self.t_s
                    each(self)
                self._ack(int(m.time_usec))
                continue
            kind = m.get_type()
            if kind == "LOCAL_POSITION_NED":
                self.t_s = m.time_boot_ms / 1000.0
                self.pos, self.vel = (m.x, m.y, m.z), (m.vx, m.vy, m.vz)
            elif kind == "HEARTBEAT" and m.get_srcComponent() == 1:
                self.mode = m.custom_mode
            elif kind == "COMMAND_ACK":
                self.acks.append((m.command, m.result))

    def run_until(self, t_s: float, each=None, wall_s: float = 150.0) -> None:
        end = time.monotonic() + wall_s
        while self.t_s < t_s:
            assert time.monotonic() < end, f"sim time stuck at {self.t_s}"
            self.pump(each)

    def ack_of(self, cmd: int) -> int:
        end = time.monotonic() + 10.0
        while time.monotonic() < end:
            for c, r in self.acks:
                if c == cmd:
                    self.acks.remove((c, r))
                    return r
            self.pump()
        raise AssertionError(f"no ACK for {cmd}")


def _global(home_lat: float, home_lon: float, north_m: float, east_m: float) -> tuple[int, int]:
    lat = home_lat + math.degrees(north_m / 6378137.0)
    lon = home_lon + math.degrees(east_m / (6378137.0 * math.cos(math.radians(home_lat))))
    return round(lat * 1e7), round(lon * 1e7)


def test_arduplane_course_hold_heading_persistence_and_reposition_over_udp(request):
    from sitl_bridge.protocol import Home

    home = Home()
    with running_sim(flavor="ardupilot", vehicle="plane", limits=AGILE, lockstep=True) as sim:
        c = Client(sim.port)
        request.addfinalizer(c.close)
        c.run_until(1.0)
        c.command(mavlink.MAV_CMD_COMPONENT_ARM_DISARM, 1)
        assert c.ack_of(mavlink.MAV_CMD_COMPONENT_ARM_DISARM) == mavlink.MAV_RESULT_ACCEPTED
        c.command(mavlink.MAV_CMD_DO_SET_MODE, 1, 13)  # TAKEOFF to TKOFF_ALT 50 m, then LOITER
        c.run_until(40.0)
        # the safe point: 1200 m east, loiter 300 m; GUIDED
        n0, e0 = c.pos[0], c.pos[1]
        sx, sy = _global(home.lat_deg, home.lon_deg, n0, e0 + 1200.0)
        c.command(
            mavlink.MAV_CMD_DO_REPOSITION,
            -1,
            1,
            300.0,
            0,
            0,
            0,
            60.0,
            as_int=True,
            frame=mavlink.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT,
            x=sx,
            y=sy,
        )
        assert c.ack_of(mavlink.MAV_CMD_DO_REPOSITION) == mavlink.MAV_RESULT_ACCEPTED
        # course-hold on a 250 m clockwise circle whose centre is 400 m north of here
        cn, ce, radius = n0 + 400.0, e0, 250.0
        t_start = c.t_s
        xte: list[float] = []
        last_sent = {"t": -1.0, "course": 0.0}

        def course_hold(cl: Client) -> None:
            rn, re = cl.pos[0] - cn, cl.pos[1] - ce
            r = math.hypot(rn, re)
            if cl.t_s - t_start > 90.0:
                xte.append(r - radius)
            if cl.t_s - last_sent["t"] < 0.2:
                return
            speed = max(math.hypot(cl.vel[0], cl.vel[1]), 1.0)
            tangent = math.atan2(re, rn) + math.pi / 2.0
            bank = math.atan(speed * speed / (radius * G))
            lead = math.degrees(bank) / 50.0  # GUIDED_P 5000 cd/rad: 50 deg of bank per rad of course error
            course = tangent + math.atan((r - radius) / 60.0) + lead
            last_sent.update(t=cl.t_s, course=course)
            cl.command(
                mavlink.MAV_CMD_GUIDED_CHANGE_HEADING,
                0,
                math.degrees(course) % 360.0,
                9.0,
                as_int=True,
                frame=mavlink.MAV_FRAME_GLOBAL,
            )

        c.run_until(t_start + 180.0, each=course_hold)
        print(
            f"ArduPlane CHANGE_HEADING course-hold, 250 m circle: cross-track max {max(abs(e) for e in xte):.1f} m, "
            f"mean {sum(abs(e) for e in xte) / len(xte):.1f} m"
        )
        assert max(abs(e) for e in xte) < 10.7  # real ArduPlane SITL, circle: 10.7 m max, 8.4 m mean
        assert sum(abs(e) for e in xte) / len(xte) < 8.4
        assert c.mode == 15  # GUIDED throughout

        # the stream stops: ArduPlane keeps the last heading (no timeout), it does not loiter
        course_cmd = last_sent["course"]
        c.run_until(c.t_s + 40.0)
        course_flown = math.atan2(c.vel[1], c.vel[0])
        assert abs(math.remainder(course_flown - course_cmd, 2 * math.pi)) < math.radians(3.0)
        assert math.hypot(c.pos[0] - cn, c.pos[1] - ce) > radius + 400.0

        # DO_REPOSITION ends heading mode: it loiters round the safe point
        c.command(
            mavlink.MAV_CMD_DO_REPOSITION,
            -1,
            1,
            300.0,
            0,
            0,
            0,
            60.0,
            as_int=True,
            frame=mavlink.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT,
            x=sx,
            y=sy,
        )
        assert c.ack_of(mavlink.MAV_CMD_DO_REPOSITION) == mavlink.MAV_RESULT_ACCEPTED
        t_rep = c.t_s
        radii: list[float] = []
        c.run_until(
            t_rep + 200.0,
            each=lambda cl: (
                radii.append(math.hypot(cl.pos[0] - n0, cl.pos[1] - e0 - 1200.0)) if cl.t_s > t_rep + 140.0 else None
            ),
        )
        # L1 loiters radius * EAS2TAS^2 (ISA at 60 m above the sim's home, 488 m AMSL): 300 / 0.9484 = 316.3 m
        expected = 300.0 / (1.0 - 2.25577e-5 * (home.alt_m + 60.0)) ** 4.2559
        print(f"ArduPlane DO_REPOSITION 300 m: loiter radius {min(radii):.1f}..{max(radii):.1f} m (L1: {expected:.1f})")
        assert radii and max(abs(r - expected) for r in radii) < 5.0
        assert c.pos[2] == pytest.approx(-60.0, abs=2.0)


def test_px4_plane_nearest_point_stream_holds_a_circle_at_trim_over_udp(request):
    with running_sim(flavor="px4", vehicle="plane", limits=AGILE, lockstep=True) as sim:
        c = Client(sim.port)
        request.addfinalizer(c.close)
        c.run_until(1.0)
        # (PX4's default COM_OF_LOSS_T 1 s: in lockstep a busy machine cannot stall this client's 10 Hz stream)
        c.command(mavlink.MAV_CMD_COMPONENT_ARM_DISARM, 1)
        assert c.ack_of(mavlink.MAV_CMD_COMPONENT_ARM_DISARM) == mavlink.MAV_RESULT_ACCEPTED
        c.command(mavlink.MAV_CMD_NAV_TAKEOFF, 0, 0, 0, 0, 0, 0, float("nan"))
        c.run_until(30.0)
        n0, e0, d0 = c.pos
        cn, ce, radius = n0 + 300.0, e0, 200.0
        speeds: list[float] = []
        errs: list[float] = []
        last = {"t": -1.0}

        def probe(cl: Client) -> None:  # nearest point on the circle + tangent velocity + centripetal acceleration
            rn, re = cl.pos[0] - cn, cl.pos[1] - ce
            r = max(math.hypot(rn, re), 1.0)
            un, ue = rn / r, re / r
            if cl.t_s > t0 + 120.0:
                errs.append(r - radius)
                speeds.append(math.hypot(cl.vel[0], cl.vel[1]))
            if cl.t_s - last["t"] < 0.1:
                return
            last["t"] = cl.t_s
            v = 20.0  # the stream's speed: PX4 ignores it and flies FW_AIRSPD_TRIM
            cl.send(
                mavlink.MAVLink_set_position_target_local_ned_message(
                    int(cl.t_s * 1000),
                    1,
                    1,
                    mavlink.MAV_FRAME_LOCAL_NED,
                    0b110000000000,
                    cn + radius * un,
                    ce + radius * ue,
                    d0,
                    -v * ue,
                    v * un,
                    0.0,
                    -v * v / radius * un,
                    -v * v / radius * ue,
                    0.0,
                    0.0,
                    0.0,
                )
            )

        t0 = c.t_s
        c.run_until(t0 + 2.0, each=probe)
        c.command(mavlink.MAV_CMD_DO_SET_MODE, 1, 6, 0)
        c.run_until(t0 + 3.0, each=probe)
        assert c.ack_of(mavlink.MAV_CMD_DO_SET_MODE) == mavlink.MAV_RESULT_ACCEPTED
        c.run_until(t0 + 200.0, each=probe)
        assert c.mode == 6 << 16  # OFFBOARD
        print(
            f"PX4 nearest-point probe, 200 m circle: radius error mean {sum(errs) / len(errs):+.1f} m, "
            f"max {max(abs(e) for e in errs):.1f} m, speed {sum(speeds) / len(speeds):.1f} m/s"
        )
        assert max(abs(e) for e in errs) < 8.0  # issue 12, real PX4: 8.0 m max
        assert sum(speeds) / len(speeds) == pytest.approx(15.0, abs=0.3)  # FW_AIRSPD_TRIM, not the 20 streamed
