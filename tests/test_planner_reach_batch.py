"""The reachable-set bound's cheaper evaluations (:mod:`companion.planner._bound_reach`) give the same bits as
the direct formulas they replaced: the support points' picked cosines and fmod-based wrap, and the heading
intervals' turn sums taken once per problem."""

from __future__ import annotations

import numpy as np

from companion.planner import _bound_reach as reach
from companion.planner._bound_reach import heading_intervals, support_points
from companion.planner.dubins import TWO_PI


def _support_points_direct(ds: np.ndarray, lo: np.ndarray, hi: np.ndarray, direction_rad: np.ndarray) -> np.ndarray:
    """The support points as first written: every bin's heading chosen, then its cosine and sine computed."""
    phi = np.asarray(direction_rad, dtype=float)[:, :, None]
    lo3, hi3 = lo[:, None, :], hi[:, None, :]
    inside = np.mod(phi - lo3, TWO_PI) <= hi3 - lo3
    nearer_lo = np.cos(lo3 - phi) >= np.cos(hi3 - phi)
    best = np.where(inside, phi, np.where(nearer_lo, lo3, hi3))
    return np.stack([np.cos(best).sum(axis=2), np.sin(best).sum(axis=2)], axis=2) * ds[:, None, None]


def test_support_points_match_the_direct_formula_bit_for_bit() -> None:
    rng = np.random.default_rng(11)
    for trial in range(200):
        k, q, bins = int(rng.integers(1, 40)), int(rng.integers(1, 17)), 64
        scale = (0.1, 3.0, 30.0, 1e3)[trial % 4]  # headings far outside one turn too
        lo = rng.uniform(-scale, scale, (k, bins))
        hi = lo + rng.uniform(0.0, 2.0, (k, bins)) * (rng.random((k, bins)) < 0.8)  # some empty (a point)
        direction = rng.uniform(-scale, scale, (k, q))
        if trial % 5 == 0:
            direction[:, 0] = lo[:, 0]  # on an interval's end exactly
        ds = rng.uniform(1.0, 10.0, k)
        got = support_points(ds, lo, hi, direction)
        assert np.array_equal(got.view(np.int64), _support_points_direct(ds, lo, hi, direction).view(np.int64))


def test_fmod_wrap_is_numpys_mod() -> None:
    # the wrap support_points uses for np.mod(x, 2 pi): equal values (signed zeros aside) on edge cases
    rng = np.random.default_rng(3)
    turns = np.arange(-50, 51) * TWO_PI
    x = np.concatenate(
        [
            rng.uniform(-1e3, 1e3, 20000),
            rng.uniform(-7.0, 7.0, 20000),
            rng.normal(0.0, 1e-12, 2000),
            turns,
            np.nextafter(turns, np.inf),
            np.nextafter(turns, -np.inf),
            [0.0, -0.0, 1e300, -1e300, 5e-324, -5e-324],
        ]
    )
    wrapped = np.fmod(x, TWO_PI)
    np.add(wrapped, TWO_PI, out=wrapped, where=wrapped < 0.0)
    assert np.array_equal(wrapped, np.mod(x, TWO_PI))


def test_turn_bounds_once_per_problem_match_heading_intervals() -> None:
    rng = np.random.default_rng(4)
    turn_l, turn_r = rng.uniform(0.0, 0.05, (3, 64)), rng.uniform(0.0, 0.08, (3, 64))
    rows = rng.integers(0, 3, 25)
    theta_f = rng.uniform(-2.0, 2.0, 25)
    bounds = reach._turn_bounds(0.7, turn_l, turn_r)
    lo, hi = reach._intervals(tuple(b[rows] for b in bounds), theta_f)  # type: ignore[arg-type]
    lo_direct, hi_direct = heading_intervals(0.7, turn_l[rows], turn_r[rows], theta_f)
    assert np.array_equal(lo, lo_direct) and np.array_equal(hi, hi_direct)
