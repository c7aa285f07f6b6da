"""The simulated vehicle: a pure point-mass core (no I/O, no clock; time is passed in).

Frames: local NED with the origin at home; 3-vectors are ``(north, east, down)``, 2-vectors ``(north, east)``.
The horizontal motion is the planner's own dynamics: the commanded acceleration goes through
:func:`companion.dynamics.saturate_accel` (body-frame box, speed bounds, minimum turn radius) and is integrated
with :func:`companion.dynamics.zoh_step`. The limits apply to the *air-relative* velocity; the ground velocity is
that plus the wind. The vertical axis has a simple altitude loop (climb/sink rate and vertical acceleration
bounds), not part of :class:`~companion.dynamics.VehicleLimits`.

What the vehicle is asked to do is a :data:`Guidance` value chosen by the autopilot for its mode:

- :class:`Track` a :class:`Setpoint` (any combination of position, velocity and acceleration feed-forward);
- :class:`Circle` (loiter / orbit) about a centre;
- :class:`Launch`: a plane's take-off, straight ahead and climbing (a plane on the ground is hand-launched at
  ``v_min``: this model has no runway);
- :class:`Idle`: on the ground.

The controller is a cascaded P (position) / P (velocity) loop with acceleration feed-forward:
``a = a_ff + kv * (v_sp + kp * (p_sp - p) - v)``. A ``plane`` never flies slower than ``v_min`` (the saturation
keeps its airspeed in bounds); a ``copter`` can hover.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace
from typing import Literal

import numpy as np

from companion.dynamics import DEFAULT_THESIS_LIMITS, VehicleLimits, saturate_accel, zoh_step
from companion.errors import ConfigError
from companion.modes import VehicleKind

__all__ = [
    "COPTER_GAINS",
    "DEFAULT_COPTER_LIMITS",
    "GRAVITY_MPS2",
    "PLANE_GAINS",
    "SITL_COPTER_DRAG",
    "Circle",
    "ControllerGains",
    "Guidance",
    "Idle",
    "Launch",
    "Measurement",
    "Setpoint",
    "Track",
    "VehicleConfig",
    "VehicleState",
    "WindModel",
    "circle_setpoint",
    "command_accel",
    "default_limits",
    "hold_circle",
    "measure",
    "step",
]

GRAVITY_MPS2 = 9.80665
Vec3 = tuple[float, float, float]
Vec2 = tuple[float, float]

#: A multicopter airframe that can hover: 0..20 m/s, ±10 m/s^2 (about g tan 45 deg), no turn-radius limit. These
#: are the airframe's physical bounds; the autopilot's own caps (PX4 ``MPC_XY_VEL_MAX`` 12 m/s and
#: ``MPC_TILTMAX_AIR`` 45 deg, ArduCopter ``WPNAV_SPEED`` 10 m/s, ``ANGLE_MAX`` 30 deg) lie inside them.
DEFAULT_COPTER_LIMITS = VehicleLimits(
    v_min_mps=0.0, v_max_mps=20.0, accel_body_x_mps2=(-10.0, 10.0), accel_body_y_mps2=(-10.0, 10.0), r_min_m=0.0
)


def default_limits(kind: VehicleKind) -> VehicleLimits:
    """The thesis' plane for ``plane``, :data:`DEFAULT_COPTER_LIMITS` for ``copter``."""
    return DEFAULT_THESIS_LIMITS if kind == "plane" else DEFAULT_COPTER_LIMITS


@dataclass(frozen=True, slots=True, kw_only=True)
class ControllerGains:
    """Setpoint tracking gains: ``kp_per_s`` position->velocity, ``kv_per_s`` velocity->acceleration."""

    kp_per_s: float = 0.3
    kv_per_s: float = 1.0
    kp_down_per_s: float = 0.6
    kv_down_per_s: float = 2.0
    #: Largest velocity the position error alone may ask for (on top of the velocity setpoint), m/s.
    correction_max_mps: float = 8.0


#: Translational drag of the reference multicopters the real flights used (issue 10), as (linear 1/s,
#: quadratic 1/m): ``a_drag = -(k v + c |v| v)`` on the air-relative velocity.
#:
#: - PX4 SIH quadcopter (``src/modules/simulation/simulator_sih/sih_params.yaml:151`` @0148665, "Drag force
#:   function of velocity: D=-KDV*V."): ``D = -SIH_KDV * V`` with ``SIH_KDV`` 1.0 N/(m/s) (``:144-154``) and
#:   ``SIH_MASS`` 1.0 kg (``:5-10``), so k = 1.0 /s; at PX4's 45 deg tilt limit
#:   (9.8 m/s^2) it flies no faster than 9.8 m/s.
#: - ArduPilot SITL quad (``libraries/SITL/SIM_Frame.h:91`` @07b1fa1, ``struct Model`` at ``:83``: "the ref values
#:   are for a test at fixed angle, used to estimate drag", ``refSpd`` 15.08 m/s at ``refAngle`` 45 deg, ``:93-94``):
#:   c = g tan 45 / 15.08^2 = 0.0431 /m; at ArduCopter's ANGLE_MAX 30 deg (5.66 m/s^2) that is a top speed of 11.5 m/s.
SITL_COPTER_DRAG: dict[str, tuple[float, float]] = {
    "px4": (1.0 / 1.0, 0.0),
    "ardupilot": (0.0, 9.80665 * math.tan(math.radians(45.0)) / 15.08**2),
}

#: A plane's lateral authority is small (|a_right| <= v^2 / r_min), so gentle gains that do not saturate.
PLANE_GAINS = ControllerGains(kp_per_s=0.3, kv_per_s=1.0)
#: A copter's, near PX4's defaults (MPC_XY_P 0.95, MPC_XY_VEL_P 1.8): damping ratio about 0.7.
COPTER_GAINS = ControllerGains(kp_per_s=0.9, kv_per_s=1.8, correction_max_mps=5.0)


@dataclass(frozen=True, slots=True, kw_only=True)
class WindModel:
    """Constant wind plus seeded gusts (a first-order Gauss-Markov process per horizontal axis), NED m/s."""

    north_mps: float = 0.0
    east_mps: float = 0.0
    gust_std_mps: float = 0.0
    gust_tau_s: float = 5.0


@dataclass(frozen=True, slots=True, kw_only=True)
class VehicleConfig:
    kind: VehicleKind
    limits: VehicleLimits
    physics_dt_s: float = 0.02
    climb_rate_mps: float = 3.0
    sink_rate_mps: float = 2.0
    accel_down_max_mps2: float = 3.0
    #: ``None``: :data:`PLANE_GAINS` or :data:`COPTER_GAINS` by ``kind``.
    gains: ControllerGains = None  # type: ignore[assignment]
    wind: WindModel = field(default_factory=WindModel)
    position_noise_std_m: float = 0.0
    velocity_noise_std_mps: float = 0.0
    #: Translational drag of the airframe, ``a = -(k v + c |v| v)`` (air-relative): ``k`` 1/s, ``c`` 1/m. ``None``:
    #: none, unless the autopilot gives its reference SITL airframe's (:data:`SITL_COPTER_DRAG`).
    drag_linear_per_s: float | None = None
    drag_quadratic_per_m: float | None = None
    #: A plane's cruise (trim) airspeed, m/s, as the autopilot's parameter sets it (``None``: mid-range).
    cruise_speed_set_mps: float | None = None
    #: A plane's hold/loiter radius, m, as the autopilot's parameter sets it (``None``: 1.2 x the tightest turn).
    loiter_radius_set_m: float | None = None

    def __post_init__(self) -> None:
        if self.kind not in ("plane", "copter"):
            raise ConfigError("vehicle", f"must be 'plane' or 'copter', got {self.kind!r}")
        if self.gains is None:
            object.__setattr__(self, "gains", PLANE_GAINS if self.kind == "plane" else COPTER_GAINS)
        if self.kind == "plane":
            self.limits.check(prefix="limits", allow_hover=False)
        for name in ("physics_dt_s", "climb_rate_mps", "sink_rate_mps", "accel_down_max_mps2"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value > 0.0):
                raise ConfigError(name, f"must be a finite number > 0, got {value!r}")
        for name in ("position_noise_std_m", "velocity_noise_std_mps", "drag_linear_per_s", "drag_quadratic_per_m"):
            value = getattr(self, name)
            if value is None and name.startswith("drag"):
                continue
            if not (math.isfinite(value) and value >= 0.0):
                raise ConfigError(name, f"must be a finite number >= 0, got {value!r}")
        cruise = self.cruise_speed_set_mps
        if cruise is not None and not (
            math.isfinite(cruise) and self.limits.v_min_mps <= cruise <= self.limits.v_max_mps
        ):
            raise ConfigError(
                "cruise_speed_set_mps",
                f"must be within [{self.limits.v_min_mps:g}, {self.limits.v_max_mps:g}] m/s, got {cruise!r}",
            )
        radius = self.loiter_radius_set_m
        if radius is not None and not (math.isfinite(radius) and radius >= self.limits.turn_radius_m):
            raise ConfigError(
                "loiter_radius_set_m", f"must be >= the tightest turn {self.limits.turn_radius_m:.0f} m, got {radius!r}"
            )
        for name in ("north_mps", "east_mps", "gust_std_mps", "gust_tau_s"):
            value = getattr(self.wind, name)
            if not math.isfinite(value) or (name.startswith("gust") and value < 0.0):
                raise ConfigError(f"wind.{name}", f"must be a finite number (>= 0 for gusts), got {value!r}")

    @property
    def cruise_speed_mps(self) -> float:
        """Speed for loiter, orbit and take-off when none is asked: mid-range for a plane, 5 m/s for a copter."""
        lim = self.limits
        if self.kind == "copter":
            return min(5.0, lim.v_max_mps)
        if self.cruise_speed_set_mps is not None:
            return self.cruise_speed_set_mps
        return 0.5 * (lim.v_min_mps + lim.v_max_mps)

    @property
    def loiter_radius_m(self) -> float:
        """Radius of a plane's hold circle: as set, else 20 % wider than its tightest turn (margin to control)."""
        if self.loiter_radius_set_m is not None:
            return self.loiter_radius_set_m
        return max(1.2 * self.limits.turn_radius_m, 50.0)

    def circle_speed_mps(self, radius_m: float, speed_mps: float | None = None) -> float:
        """A feasible speed on a circle of ``radius_m``: the asked (or cruise) speed within the limits."""
        lim = self.limits
        speed = self.cruise_speed_mps if speed_mps is None or not speed_mps > 0.0 else speed_mps
        speed = min(speed, lim.max_turn_speed_mps(radius_m) * 0.95)
        return max(lim.v_min_mps, min(lim.v_max_mps, speed))


@dataclass(frozen=True, slots=True, kw_only=True)
class VehicleState:
    """Truth state. ``velocity_air_ned_mps`` is air-relative; :attr:`velocity_ned_mps` is over the ground."""

    t_s: float = 0.0
    position_ned_m: Vec3 = (0.0, 0.0, 0.0)
    velocity_air_ned_mps: Vec3 = (0.0, 0.0, 0.0)
    wind_ned_mps: Vec3 = (0.0, 0.0, 0.0)
    accel_ned_mps2: Vec3 = (0.0, 0.0, 0.0)
    yaw_rad: float = 0.0
    landed: bool = True
    gust_ne_mps: Vec2 = (0.0, 0.0)

    @property
    def velocity_ned_mps(self) -> Vec3:
        va, w = self.velocity_air_ned_mps, self.wind_ned_mps
        return (va[0] + w[0], va[1] + w[1], va[2] + w[2])

    @property
    def airspeed_mps(self) -> float:
        return math.hypot(self.velocity_air_ned_mps[0], self.velocity_air_ned_mps[1])

    @property
    def altitude_m(self) -> float:
        """Height above home, m."""
        return -self.position_ned_m[2]


@dataclass(frozen=True, slots=True, kw_only=True)
class Setpoint:
    """A target in local NED; ``None`` components are not controlled (the type_mask's ignore bits)."""

    position_ne_m: Vec2 | None = None
    down_m: float | None = None
    velocity_ne_mps: Vec2 | None = None
    v_down_mps: float | None = None
    accel_ne_mps2: Vec2 | None = None
    a_down_mps2: float | None = None
    yaw_rad: float | None = None

    @property
    def has_velocity_or_accel(self) -> bool:
        return any(x is not None for x in (self.velocity_ne_mps, self.v_down_mps, self.accel_ne_mps2, self.a_down_mps2))


@dataclass(frozen=True, slots=True)
class Idle:
    """On the ground: nothing moves."""


@dataclass(frozen=True, slots=True, kw_only=True)
class Track:
    setpoint: Setpoint
    #: Descending onto the ground: touching it sets ``landed``.
    landing: bool = False


@dataclass(frozen=True, slots=True, kw_only=True)
class Circle:
    """Fly a circle (NED centre) at ``speed_mps``; ``direction`` as seen from above."""

    centre_ne_m: Vec2
    radius_m: float
    direction: Literal["cw", "ccw"]
    speed_mps: float
    down_m: float
    landing: bool = False


@dataclass(frozen=True, slots=True, kw_only=True)
class Launch:
    """A plane's take-off: straight along ``heading_rad`` at ``speed_mps``, climbing to ``down_m``."""

    heading_rad: float
    speed_mps: float
    down_m: float


Guidance = Idle | Track | Circle | Launch


def circle_setpoint(position_ned_m: Vec3, circle: Circle) -> Setpoint:
    """The point of ``circle`` nearest the vehicle, with the tangent velocity and centripetal acceleration."""
    rn = position_ned_m[0] - circle.centre_ne_m[0]
    re = position_ned_m[1] - circle.centre_ne_m[1]
    dist = math.hypot(rn, re)
    if dist < 1e-6:
        rn, re, dist = 1.0, 0.0, 1.0
    un, ue = rn / dist, re / dist
    tn, te = (-ue, un) if circle.direction == "cw" else (ue, -un)
    s, r = circle.speed_mps, circle.radius_m
    return Setpoint(
        position_ne_m=(circle.centre_ne_m[0] + r * un, circle.centre_ne_m[1] + r * ue),
        down_m=circle.down_m,
        velocity_ne_mps=(s * tn, s * te),
        accel_ne_mps2=(-s * s / r * un, -s * s / r * ue),
    )


def hold_circle(state: VehicleState, cfg: VehicleConfig, *, direction: Literal["cw", "ccw"] = "cw") -> Circle:
    """A plane's hold: a circle of :attr:`VehicleConfig.loiter_radius_m` through the current position.

    Its centre lies abeam (right of the velocity for ``cw``), so the plane is on the circle at once.
    """
    vn, ve, _ = state.velocity_ned_mps
    speed = math.hypot(vn, ve)
    hn, he = (vn / speed, ve / speed) if speed > 0.1 else (math.cos(state.yaw_rad), math.sin(state.yaw_rad))
    side = 1.0 if direction == "cw" else -1.0
    radius = cfg.loiter_radius_m
    n, e, d = state.position_ned_m
    return Circle(
        centre_ne_m=(n - side * he * radius, e + side * hn * radius),
        radius_m=radius,
        direction=direction,
        speed_mps=cfg.circle_speed_mps(radius),
        down_m=d,
    )


def _clip_norm(x: float, y: float, limit: float) -> tuple[float, float]:
    norm = math.hypot(x, y)
    if norm <= limit or norm == 0.0:
        return x, y
    return x * limit / norm, y * limit / norm


def command_accel(state: VehicleState, guidance: Guidance, cfg: VehicleConfig) -> Vec3:
    """The acceleration (NED, m/s^2, before saturation) the controller asks for to follow ``guidance``."""
    g = cfg.gains
    if isinstance(guidance, Idle):
        return (0.0, 0.0, 0.0)
    n, e, d = state.position_ned_m
    vn, ve, vd = state.velocity_ned_mps
    if isinstance(guidance, Launch):
        sp = Setpoint(
            velocity_ne_mps=(
                guidance.speed_mps * math.cos(guidance.heading_rad),
                guidance.speed_mps * math.sin(guidance.heading_rad),
            ),
            down_m=guidance.down_m,
        )
    elif isinstance(guidance, Circle):
        sp = circle_setpoint(state.position_ned_m, guidance)
    else:
        sp = guidance.setpoint

    # horizontal: cascaded P/P with feed-forward
    an = ae = 0.0
    if sp.position_ne_m is not None or sp.velocity_ne_mps is not None:
        vcn, vce = sp.velocity_ne_mps if sp.velocity_ne_mps is not None else (0.0, 0.0)
        if sp.position_ne_m is not None:
            en, ee = sp.position_ne_m[0] - n, sp.position_ne_m[1] - e
            limit = g.correction_max_mps
            if sp.velocity_ne_mps is None:
                # a pure position target: approach at up to v_max, slowing so as to stop at it
                a_brake = 0.5 * min(-cfg.limits.accel_body_x_mps2[0], cfg.limits.accel_lat_max_mps2)
                limit = min(cfg.limits.v_max_mps, math.sqrt(2.0 * a_brake * math.hypot(en, ee)))
            cn, ce = _clip_norm(g.kp_per_s * en, g.kp_per_s * ee, limit)
            vcn, vce = vcn + cn, vce + ce
        an, ae = g.kv_per_s * (vcn - vn), g.kv_per_s * (vce - ve)
    if sp.accel_ne_mps2 is not None:
        an, ae = an + sp.accel_ne_mps2[0], ae + sp.accel_ne_mps2[1]
    if cfg.kind == "plane":
        an, ae = _plane_turn_assist(state, an, ae, cfg)

    # vertical: altitude loop
    ad = 0.0
    if sp.down_m is not None or sp.v_down_mps is not None:
        vdc = sp.v_down_mps or 0.0
        if sp.down_m is not None:
            vdc += g.kp_down_per_s * (sp.down_m - d)
        vdc = min(max(vdc, -cfg.climb_rate_mps), cfg.sink_rate_mps)
        ad = g.kv_down_per_s * (vdc - vd)
    else:
        ad = -g.kv_down_per_s * vd  # hold the altitude it has
    if sp.a_down_mps2 is not None:
        ad += sp.a_down_mps2
    return (an, ae, ad)


def _plane_turn_assist(state: VehicleState, an: float, ae: float, cfg: VehicleConfig) -> tuple[float, float]:
    """A plane asked to go (nearly) backwards turns at full rate instead of only braking to v_min."""
    vn, ve, _ = state.velocity_air_ned_mps
    speed = math.hypot(vn, ve)
    if speed < 1.0:
        return an, ae
    along = (vn * an + ve * ae) / speed
    right = (vn * ae - ve * an) / speed
    if along < 0.0 and abs(right) < abs(along):
        lat = cfg.limits.accel_lat_max_mps2
        if cfg.limits.r_min_m > 0.0:
            lat = min(lat, speed * speed / cfg.limits.r_min_m)
        right = math.copysign(lat, right if right != 0.0 else 1.0)
        tn, te = vn / speed, ve / speed
        return along * tn - right * te, along * te + right * tn
    return an, ae


def _wind_step(state: VehicleState, cfg: VehicleConfig, rng: np.random.Generator | None) -> tuple[Vec3, Vec2]:
    w = cfg.wind
    gn, ge = state.gust_ne_mps
    if w.gust_std_mps > 0.0 and rng is not None:
        dt, tau = cfg.physics_dt_s, max(w.gust_tau_s, cfg.physics_dt_s)
        k = math.exp(-dt / tau)
        q = w.gust_std_mps * math.sqrt(1.0 - k * k)
        z = rng.standard_normal(2)
        gn, ge = k * gn + q * float(z[0]), k * ge + q * float(z[1])
    return (w.north_mps + gn, w.east_mps + ge, 0.0), (gn, ge)


def step(
    state: VehicleState,
    guidance: Guidance,
    cfg: VehicleConfig,
    rng: np.random.Generator | None = None,
    *,
    accel_cmd_ned_mps2: Vec3 | None = None,
) -> VehicleState:
    """Advance the truth state by ``cfg.physics_dt_s`` following ``guidance`` (``rng`` drives the gusts).

    ``accel_cmd_ned_mps2`` is the acceleration an autopilot's response commands (local NED, m/s^2; see
    :mod:`sitl_bridge._response`); ``None`` asks :func:`command_accel`, the ideal tracker. Either way the airframe's
    limits (:func:`~companion.dynamics.saturate_accel`, vertical bounds) apply to it.
    """
    dt = cfg.physics_dt_s
    t_s = state.t_s + dt
    wind, gust = _wind_step(state, cfg, rng)
    if isinstance(guidance, Idle) and state.landed:
        return replace(
            state,
            t_s=t_s,
            velocity_air_ned_mps=(0.0, 0.0, 0.0),
            accel_ned_mps2=(0.0, 0.0, 0.0),
            wind_ned_mps=wind,
            gust_ne_mps=gust,
        )
    if state.landed and cfg.kind == "plane" and state.airspeed_mps < cfg.limits.v_min_mps:
        # hand launch: a plane leaves the ground at v_min along its heading
        heading = guidance.heading_rad if isinstance(guidance, Launch) else state.yaw_rad
        v0 = cfg.limits.v_min_mps
        state = replace(state, velocity_air_ned_mps=(v0 * math.cos(heading), v0 * math.sin(heading), 0.0))
    state = replace(state, wind_ned_mps=wind)

    a_cmd = command_accel(state, guidance, cfg) if accel_cmd_ned_mps2 is None else accel_cmd_ned_mps2
    va = state.velocity_air_ned_mps
    a_ne = saturate_accel(np.array(va[:2]), np.array(a_cmd[:2]), cfg.limits, dt)
    k_lin, c_quad = cfg.drag_linear_per_s or 0.0, cfg.drag_quadratic_per_m or 0.0
    if k_lin > 0.0 or c_quad > 0.0:
        # the airframe's thrust gives a_ne; drag on the air-relative velocity takes some of it back
        v_ne = np.array(va[:2])
        a_ne = a_ne - (k_lin + c_quad * float(np.hypot(*v_ne))) * v_ne
    a_d = min(max(a_cmd[2], -cfg.accel_down_max_mps2), cfg.accel_down_max_mps2)
    p_ne, v_ne = zoh_step(np.array(state.position_ned_m[:2]), np.array(va[:2]), a_ne, dt)
    (d,), (vd,) = zoh_step(np.array([state.position_ned_m[2]]), np.array([va[2]]), np.array([a_d]), dt)
    pn, pe = float(p_ne[0]) + wind[0] * dt, float(p_ne[1]) + wind[1] * dt
    vn, ve, d, vd = float(v_ne[0]), float(v_ne[1]), float(d), float(vd)
    # a held lateral acceleration adds (a dt)^2 / 2v of speed per step, which saturate_accel does not see:
    # project the airspeed back into [v_min, v_max] (a correction of order 1e-5 m/s per step)
    speed = math.hypot(vn, ve)
    if speed > cfg.limits.v_max_mps or (
        cfg.limits.v_min_mps > 0.0 and 0.0 < speed < cfg.limits.v_min_mps and state.airspeed_mps >= cfg.limits.v_min_mps
    ):
        k = min(max(speed, cfg.limits.v_min_mps), cfg.limits.v_max_mps) / speed
        vn, ve = vn * k, ve * k

    landed = state.landed
    landing = isinstance(guidance, Track | Circle) and guidance.landing
    if d >= 0.0:
        d, vd = 0.0, min(vd, 0.0)
        if landing:
            landed, vn, ve, vd = True, 0.0, 0.0, 0.0
    elif d < -0.3:
        landed = False
    if landed and not isinstance(guidance, Launch) and d >= 0.0 and landing:
        vn = ve = 0.0

    yaw = state.yaw_rad
    sp = guidance.setpoint if isinstance(guidance, Track) else None
    if cfg.kind == "copter" and sp is not None and sp.yaw_rad is not None:
        yaw = sp.yaw_rad
    elif (cfg.kind == "plane" or math.hypot(vn, ve) > 1.0) and math.hypot(vn, ve) > 0.1:
        yaw = math.atan2(ve, vn)
    return VehicleState(
        t_s=t_s,
        position_ned_m=(pn, pe, d),
        velocity_air_ned_mps=(vn, ve, vd),
        wind_ned_mps=wind,
        accel_ned_mps2=(float(a_ne[0]), float(a_ne[1]), a_d),
        yaw_rad=yaw,
        landed=landed,
        gust_ne_mps=gust,
    )


@dataclass(frozen=True, slots=True, kw_only=True)
class Measurement:
    """What the vehicle reports: truth plus seeded sensor noise (NED)."""

    position_ned_m: Vec3
    velocity_ned_mps: Vec3
    roll_rad: float
    pitch_rad: float
    yaw_rad: float


def measure(state: VehicleState, cfg: VehicleConfig, rng: np.random.Generator | None = None) -> Measurement:
    p, v = state.position_ned_m, state.velocity_ned_mps
    if rng is not None and (cfg.position_noise_std_m > 0.0 or cfg.velocity_noise_std_mps > 0.0):
        z = rng.standard_normal(6)
        p = tuple(p[i] + cfg.position_noise_std_m * float(z[i]) for i in range(3))  # type: ignore[assignment]
        v = tuple(v[i] + cfg.velocity_noise_std_mps * float(z[3 + i]) for i in range(3))  # type: ignore[assignment]
    an, ae, _ = state.accel_ned_mps2
    c, s = math.cos(state.yaw_rad), math.sin(state.yaw_rad)
    a_fwd, a_right = an * c + ae * s, -an * s + ae * c
    roll = math.atan2(a_right, GRAVITY_MPS2)
    if cfg.kind == "plane":
        speed = math.hypot(v[0], v[1])
        pitch = math.atan2(-v[2], max(speed, 1.0))
    else:
        pitch = -math.atan2(a_fwd, GRAVITY_MPS2)
    return Measurement(position_ned_m=p, velocity_ned_mps=v, roll_rad=roll, pitch_rad=pitch, yaw_rad=state.yaw_rad)
