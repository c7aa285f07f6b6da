"""The per-call savings of the bound's kernels (fewer numpy calls) keep every bit.

A certificate the bench compares run to run must not move when a kernel gets faster, so each shortcut is checked
against the form it replaces: precomputed start centres against computing them in the call, one buffer for a
word's arcs against one ``_arc`` per arc (on both sides of the size where the buffer stops paying), and the circle
sweep's spelled-out normalisation against the two functions it inlines.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from companion.planner import dubins
from companion.planner._bound_side import _FUSE_MAX_ELEMENTS, _arc, _arcs, side_start_centres, side_word_lengths
from companion.planner._bound_start import _lengths

TWO_PI_F = 2.0 * math.pi


def _poses(rng: np.random.Generator, k: int, m: int) -> tuple[np.ndarray, ...]:
    x0, y0 = rng.normal(0, 300, (k, 1)), rng.normal(0, 300, (k, 1))
    th0 = rng.uniform(-4, 4, (k, 1))
    x1, y1 = rng.normal(0, 300, (k, m)), rng.normal(0, 300, (k, m))
    th1 = rng.uniform(-4, 4, (k, m))
    return x0, y0, th0, x1, y1, th1


@pytest.mark.parametrize(("k", "m"), [(1, 84), (20, 84), (60, 84), (1, 841)])
def test_precomputed_start_centres_give_the_same_bits(k: int, m: int) -> None:
    rng = np.random.default_rng(k * 1000 + m)
    x0, y0, th0, x1, y1, th1 = _poses(rng, k, m)
    x1[:, :3], y1[:, :3] = x0, y0  # a goal at the start: the single-arc case
    for r_l, r_r in ((150.0, 200.0), (120.0, 120.0)):
        plain = side_word_lengths(x0, y0, th0, x1, y1, th1, r_l, r_r)
        centres = side_start_centres(x0, y0, th0, r_l, r_r)
        given = side_word_lengths(x0, y0, th0, x1, y1, th1, r_l, r_r, centres)
        assert plain.tobytes() == given.tobytes()


@pytest.mark.parametrize("n", [1, 84, _FUSE_MAX_ELEMENTS // 2, _FUSE_MAX_ELEMENTS])
@pytest.mark.parametrize("sense", [1.0, -1.0])
def test_arcs_in_one_buffer_or_apart_are_one_arc_each(n: int, sense: float) -> None:
    rng = np.random.default_rng(n)
    a, b, c = (rng.uniform(-20, 20, n) for _ in range(3))
    a[0], b[0] = 1.0, 1.0  # an empty arc
    want = [_arc(sense * (x - y)) for x, y in ((a, b), (b, c), (c, a))]
    got = _arcs(sense, a.shape, (a, b), (b, c), (c, a))  # above the threshold for n = _FUSE_MAX_ELEMENTS
    assert [g.tobytes() for g in got] == [w.tobytes() for w in want]


def test_arc_of_a_scalar_is_the_expression() -> None:
    for a in (0.0, -1e-10, 7.0, -TWO_PI_F):
        c = a + 1e-9
        assert _arc(a) == max(c - 2.0 * math.pi * math.floor(c * (1.0 / (2.0 * math.pi))) - 1e-9, 0.0)


@pytest.mark.parametrize("direction", ["cw", "ccw"])
def test_circle_sweep_agrees_with_the_start_bound_kernel(direction: str) -> None:
    """The sweep's inlined goals and normalisation are the arithmetic of ``_bound_start._lengths`` for one start:
    the shortest path's length is one of that kernel's values on the same arrival angle."""
    rng = np.random.default_rng(3)
    for _ in range(20):
        start = rng.normal(0, 400, 2)
        heading = float(rng.uniform(-math.pi, math.pi))
        centre, radius, r = rng.normal(0, 400, 2), float(rng.uniform(30, 200)), float(rng.uniform(40, 250))
        dubins.clear_path_cache()
        p = dubins.shortest_path_to_circle(start, heading, centre, radius, direction, r)  # type: ignore[arg-type]
        phi = np.array([math.pi / 2.0 - p.arrival_angle_rad])  # back to the internal frame
        kernel = _lengths(start[None, ::-1], math.pi / 2.0 - heading, centre[::-1], radius, direction, r, phi)
        assert math.isclose(float(kernel[0, 0]), p.length_m, rel_tol=1e-9, abs_tol=1e-6)
