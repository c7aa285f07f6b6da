"""The ground target: a seeded random walk along the streets of a grid city, or through the free space.

Frame: local NED, horizontal (north_m, east_m), m and m/s; samples every ``dt_s`` from t = 0.

* Streets (a generated grid city, ``pitch_m`` set): the target starts at the crossing at the origin heading
  north, east, south or west. At every crossing it goes straight on (probability 1/2), turns left or right
  (1/4 each), never back; its speed is drawn anew, uniform in ``speed_range_mps``, at every crossing.
* Free space (a GeoJSON field): every step the heading changes by a normal draw of ``heading_sigma_rad``;
  a step that would end within ``clearance_m`` of a building's bounding box is retried with a new uniform
  heading (up to 16 times; after that the target waits for that step). The speed is redrawn with
  probability ``dt_s / 10 s`` per step.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from companion.study._field import UrbanField

__all__ = ["TargetPath", "TargetWalk", "walk_target"]

_DIRECTIONS = np.array([[1.0, 0.0], [0.0, 1.0], [-1.0, 0.0], [0.0, -1.0]])  # N, E, S, W (counter-clockwise = left)


@dataclass(frozen=True, slots=True, kw_only=True)
class TargetWalk:
    """How the target moves (see the module header)."""

    speed_range_mps: tuple[float, float] = (2.0, 5.0)
    heading_sigma_rad: float = 0.3
    clearance_m: float = 2.0


@dataclass(frozen=True, slots=True, eq=False)
class TargetPath:
    """Samples ``k`` at ``t_s[k] = k dt_s``: positions (K, 2) and velocities (K, 2), NED."""

    t_s: NDArray[np.float64]
    pos_ne: NDArray[np.float64]
    vel_ne: NDArray[np.float64]


def _street_walk(rng: np.random.Generator, walk: TargetWalk, pitch_m: float, n: int, dt_s: float) -> TargetPath:
    lo, hi = walk.speed_range_mps
    pos = np.zeros(2)
    d = int(rng.integers(4))
    speed = float(rng.uniform(lo, hi))
    to_cross = pitch_m
    ps = np.zeros((n + 1, 2))
    vs = np.zeros((n + 1, 2))
    vs[0] = speed * _DIRECTIONS[d]
    for k in range(1, n + 1):
        left = dt_s
        while left > 0.0:
            step_s = min(left, to_cross / speed)
            pos = pos + speed * step_s * _DIRECTIONS[d]
            to_cross -= speed * step_s
            left -= step_s
            if to_cross <= 1e-9:
                u = rng.random()
                d = d if u < 0.5 else (d + 1) % 4 if u < 0.75 else (d + 3) % 4
                speed = float(rng.uniform(lo, hi))
                to_cross = pitch_m
                pos = np.round(pos / pitch_m) * pitch_m  # exactly on the crossing: no drift off the street
        ps[k] = pos
        vs[k] = speed * _DIRECTIONS[d]
    return TargetPath(np.arange(n + 1, dtype=float) * dt_s, ps, vs)


def _free_walk(
    rng: np.random.Generator, walk: TargetWalk, fld: UrbanField, start_ne: NDArray[np.float64], n: int, dt_s: float
) -> TargetPath:
    lo, hi = walk.speed_range_mps
    pos = np.asarray(start_ne, dtype=float).copy()
    heading = float(rng.uniform(-math.pi, math.pi))
    speed = float(rng.uniform(lo, hi))
    ps = np.zeros((n + 1, 2))
    vs = np.zeros((n + 1, 2))
    ps[0] = pos
    vs[0] = speed * np.array([math.cos(heading), math.sin(heading)])
    for k in range(1, n + 1):
        if rng.random() < dt_s / 10.0:
            speed = float(rng.uniform(lo, hi))
        heading += float(rng.normal(0.0, walk.heading_sigma_rad))
        moved = False
        for _ in range(16):
            step = speed * dt_s * np.array([math.cos(heading), math.sin(heading)])
            if not fld.inside_building(pos + step, walk.clearance_m)[0]:
                pos = pos + step
                moved = True
                break
            heading = float(rng.uniform(-math.pi, math.pi))
        ps[k] = pos
        vs[k] = step / dt_s if moved else 0.0
    return TargetPath(np.arange(n + 1, dtype=float) * dt_s, ps, vs)


def walk_target(
    rng: np.random.Generator,
    fld: UrbanField,
    walk: TargetWalk,
    duration_s: float,
    dt_s: float = 1.0,
    start_ne: NDArray[np.float64] | None = None,
) -> TargetPath:
    """The target's path over ``[0, duration_s]`` (see the module header)."""
    n = round(duration_s / dt_s)
    if fld.street_pitch_m is not None and start_ne is None:
        return _street_walk(rng, walk, fld.street_pitch_m, n, dt_s)
    return _free_walk(rng, walk, fld, np.zeros(2) if start_ne is None else start_ne, n, dt_s)
