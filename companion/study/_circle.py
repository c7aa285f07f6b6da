"""The tracking circle (thesis Section 2.5): where to orbit so that buildings block the camera least.

Scoring, as Section 2.5 sets it up (after Kim's target-tracking work, Figures 2.10-2.11):

1. **Where the target may be at the next update.** ``n_samples`` points drawn uniformly over the disc of
   radius ``v_target_max * horizon_s`` around the target's present position (the thesis' "smaller circle"),
   leaving out points inside a building (the target cannot be there).
2. **Candidate centres.** The target's present position and ``n_bearings`` points on each ring of
   ``ring_radii_m`` around it.
3. **Score of a centre** = the share of (circle point, target sample) pairs from which the UAV would see the
   target: the line of sight clears every building *and* the target is inside the camera's cone. The circle
   points are ``n_points`` evenly spaced on the candidate circle at the UAV's height. So the score is the
   probability of seeing the target from a uniformly random point of the orbit, averaged over where the
   target may be (the complement of the thesis' "probability of the UAV LOS being blocked").
4. The highest score wins; a tie goes to the candidate listed first (the target's position, then the inner
   rings), so the choice is deterministic and prefers orbiting over the target.

The radius is ``max(radius_m, limits.turn_radius_m)``: never tighter than the vehicle can hold either way.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from companion.dynamics import VehicleLimits
from companion.study._field import UrbanField
from companion.study._geometry import camera_sees, horizontal_distance_m, segments_blocked

__all__ = ["CircleChoice", "CircleConfig", "choose_circle", "circle_radius_m"]


@dataclass(frozen=True, slots=True, kw_only=True)
class CircleConfig:
    """How the tracking circle is chosen (see the module header)."""

    radius_m: float = 0.0  #: asked radius; the vehicle's turn radius if larger
    n_samples: int = 16
    ring_radii_m: tuple[float, ...] = (100.0, 200.0)
    n_bearings: int = 8
    n_points: int = 16


@dataclass(frozen=True, slots=True, eq=False)
class CircleChoice:
    """The chosen centre (north_m, east_m), radius, its score, and every candidate's centre and score."""

    centre_ne: NDArray[np.float64]
    radius_m: float
    score: float
    candidates_ne: NDArray[np.float64]
    scores: NDArray[np.float64]


def circle_radius_m(config: CircleConfig, limits: VehicleLimits) -> float:
    return max(config.radius_m, limits.turn_radius_m)


def choose_circle(
    rng: np.random.Generator,
    fld: UrbanField,
    target_ne: NDArray[np.float64],
    reach_m: float,
    *,
    config: CircleConfig,
    limits: VehicleLimits,
    uav_alt_m: float,
    target_alt_m: float,
    camera_half_angle_rad: float,
) -> CircleChoice:
    """Score the candidate centres around ``target_ne`` and return the best (see the module header).

    ``reach_m`` is how far the target can go before the next update (its top speed times the update period).
    """
    t0 = np.asarray(target_ne, dtype=float)
    rr = reach_m * np.sqrt(rng.random(config.n_samples))
    aa = rng.uniform(-math.pi, math.pi, config.n_samples)
    samples = t0 + np.stack([rr * np.cos(aa), rr * np.sin(aa)], axis=1)
    samples = samples[~fld.inside_building(samples)]
    if len(samples) == 0:
        samples = t0[None, :]
    bearings = 2.0 * math.pi * np.arange(config.n_bearings) / config.n_bearings
    cands = [t0] + [t0 + r * np.array([math.cos(b), math.sin(b)]) for r in config.ring_radii_m for b in bearings]
    centres = np.array(cands)
    radius = circle_radius_m(config, limits)
    ang = 2.0 * math.pi * np.arange(config.n_points) / config.n_points
    ring = radius * np.stack([np.cos(ang), np.sin(ang)], axis=1)
    points = (centres[:, None, :] + ring[None, :, :]).reshape(-1, 2)  # (C*P, 2)
    uav = np.repeat(points, len(samples), axis=0)
    tgt = np.tile(samples, (len(points), 1))
    clear = ~segments_blocked(uav, uav_alt_m, tgt, target_alt_m, fld.pieces)
    cone = camera_sees(horizontal_distance_m(uav, tgt), uav_alt_m - target_alt_m, camera_half_angle_rad)
    seen = (clear & cone).reshape(len(centres), -1)
    scores = seen.mean(axis=1)
    best = int(np.argmax(scores))
    return CircleChoice(centres[best], radius, float(scores[best]), centres, scores)
