"""The fast word-length kernels give the very bits of the formulas they replace.

The lower bound is a certificate that the bench compares run to run, so a faster kernel must not move a single
bit. The references below are the kernels as first written: each word's formula spelled out, every segment kept
in a ``(6, 3, k)`` array and summed by numpy.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from companion.planner._bound_side import _arc, side_word_lengths
from companion.planner.dubins import _word_totals, least_word_lengths, word_lengths

TWO_PI = 2.0 * math.pi


def _mod2pi(a: np.ndarray) -> np.ndarray:
    return np.mod(a, TWO_PI)


def _reference_word_lengths(alpha: np.ndarray, beta: np.ndarray, d: np.ndarray) -> np.ndarray:
    """The six words' segments, one formula per word (the kernel before it shared subexpressions)."""
    sa, ca, sb, cb = np.sin(alpha), np.cos(alpha), np.sin(beta), np.cos(beta)
    cab = np.cos(alpha - beta)
    out = np.full((6, 3, *np.shape(d)), np.nan)
    with np.errstate(invalid="ignore"):
        p2 = 2.0 + d * d - 2.0 * cab + 2.0 * d * (sa - sb)
        tmp = np.arctan2(cb - ca, d + sa - sb)
        ok = p2 >= 0
        out[0, 0] = np.where(ok, _mod2pi(-alpha + tmp), np.nan)
        out[0, 1] = np.where(ok, np.sqrt(np.maximum(p2, 0.0)), np.nan)
        out[0, 2] = np.where(ok, _mod2pi(beta - tmp), np.nan)
        p2 = 2.0 + d * d - 2.0 * cab + 2.0 * d * (sb - sa)
        tmp = np.arctan2(ca - cb, d - sa + sb)
        ok = p2 >= 0
        out[1, 0] = np.where(ok, _mod2pi(alpha - tmp), np.nan)
        out[1, 1] = np.where(ok, np.sqrt(np.maximum(p2, 0.0)), np.nan)
        out[1, 2] = np.where(ok, _mod2pi(-beta + tmp), np.nan)
        p2 = -2.0 + d * d + 2.0 * cab + 2.0 * d * (sa + sb)
        ok = p2 >= 0
        p = np.sqrt(np.maximum(p2, 0.0))
        tmp = np.arctan2(-ca - cb, d + sa + sb) - np.arctan2(-2.0, p)
        out[2, 0] = np.where(ok, _mod2pi(-alpha + tmp), np.nan)
        out[2, 1] = np.where(ok, p, np.nan)
        out[2, 2] = np.where(ok, _mod2pi(-_mod2pi(beta) + tmp), np.nan)
        p2 = d * d - 2.0 + 2.0 * cab - 2.0 * d * (sa + sb)
        ok = p2 >= 0
        p = np.sqrt(np.maximum(p2, 0.0))
        tmp = np.arctan2(ca + cb, d - sa - sb) - np.arctan2(2.0, p)
        out[3, 0] = np.where(ok, _mod2pi(alpha - tmp), np.nan)
        out[3, 1] = np.where(ok, p, np.nan)
        out[3, 2] = np.where(ok, _mod2pi(beta - tmp), np.nan)
        c = (6.0 - d * d + 2.0 * cab + 2.0 * d * (sa - sb)) / 8.0
        ok = np.abs(c) <= 1.0
        p = _mod2pi(TWO_PI - np.arccos(np.clip(c, -1.0, 1.0)))
        t = _mod2pi(alpha - np.arctan2(ca - cb, d - sa + sb) + p / 2.0)
        out[4, 0] = np.where(ok, t, np.nan)
        out[4, 1] = np.where(ok, p, np.nan)
        out[4, 2] = np.where(ok, _mod2pi(alpha - beta - t + p), np.nan)
        c = (6.0 - d * d + 2.0 * cab + 2.0 * d * (sb - sa)) / 8.0
        ok = np.abs(c) <= 1.0
        p = _mod2pi(TWO_PI - np.arccos(np.clip(c, -1.0, 1.0)))
        t = _mod2pi(-alpha - np.arctan2(ca - cb, d + sa - sb) + p / 2.0)
        out[5, 0] = np.where(ok, t, np.nan)
        out[5, 1] = np.where(ok, p, np.nan)
        out[5, 2] = np.where(ok, _mod2pi(beta - alpha - t + p), np.nan)
    return out


def _same_bits(a: np.ndarray, b: np.ndarray) -> bool:
    return a.shape == b.shape and a.dtype == b.dtype and a.tobytes() == b.tobytes()


def _poses(seed: int, shape: tuple[int, ...]) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Normalised poses: angles in [0, 2 pi) (and a few just outside), distances near and far (some zero)."""
    rng = np.random.default_rng(seed)
    alpha = np.mod(rng.uniform(-1.0, 8.0, shape), TWO_PI)
    beta = rng.uniform(-0.5, 7.0, shape)
    d = np.abs(rng.normal(0.0, 3.0, shape)) if seed % 2 else rng.uniform(0.0, 30.0, shape)
    d.flat[::5] = 0.0
    return alpha, beta, d


SHAPES = [(1,), (2,), (7,), (84,), (720,), (1, 1), (3, 5), (15, 841)]


@pytest.mark.parametrize("seed", range(6))
@pytest.mark.parametrize("shape", SHAPES)
def test_word_lengths_are_bit_identical_to_the_spelled_out_formulas(seed: int, shape: tuple[int, ...]) -> None:
    alpha, beta, d = _poses(seed, shape)
    assert _same_bits(word_lengths(alpha, beta, d), _reference_word_lengths(alpha, beta, d))


@pytest.mark.parametrize("seed", range(6))
@pytest.mark.parametrize("shape", SHAPES)
def test_word_totals_and_least_are_bit_identical_to_the_summed_segments(seed: int, shape: tuple[int, ...]) -> None:
    alpha, beta, d = _poses(seed, shape)
    totals = _reference_word_lengths(alpha, beta, d).sum(axis=1)
    assert _same_bits(_word_totals(alpha, beta, d), totals)
    assert _same_bits(_word_totals(alpha, beta, d, math.inf), np.nan_to_num(totals, nan=np.inf))
    assert _same_bits(least_word_lengths(alpha, beta, d), np.nan_to_num(totals, nan=np.inf).min(axis=0))


def _reference_side_word_lengths(
    x0: np.ndarray,
    y0: np.ndarray,
    th0: float | np.ndarray,
    x1: np.ndarray,
    y1: np.ndarray,
    th1: np.ndarray,
    r_l: float,
    r_r: float,
) -> np.ndarray:
    """The per-side words' least length, every word over every goal (the kernel before it skipped any)."""
    c0, s0 = np.cos(th0), np.sin(th0)
    c1, s1 = np.cos(th1), np.sin(th1)
    # left (ccw) centres lie to the left of the heading, right (cw) ones to its right
    lx0, ly0 = x0 - r_l * s0, y0 + r_l * c0
    rx0, ry0 = x0 + r_r * s0, y0 - r_r * c0
    lx1, ly1 = x1 - r_l * s1, y1 + r_l * c1
    rx1, ry1 = x1 + r_r * s1, y1 - r_r * c1
    out = np.full(np.broadcast(x0, th0, x1, th1).shape, np.inf)
    with np.errstate(invalid="ignore", divide="ignore"):
        # LSL and RSR: the outer tangent of two equal circles, parallel to the line of centres
        for ax, ay, bx, by, r, sense in ((lx0, ly0, lx1, ly1, r_l, 1.0), (rx0, ry0, rx1, ry1, r_r, -1.0)):
            dx, dy = bx - ax, by - ay
            psi = np.arctan2(dy, dx)
            arcs = _arc(sense * (psi - th0)) + _arc(sense * (th1 - psi))
            out = np.minimum(out, r * arcs + np.hypot(dx, dy))
            # one circle: the single arc (the tangent's direction above is then rounding)
            same = np.hypot(dx, dy) <= 1e-9 * r
            out = np.minimum(out, np.where(same, r * _arc(sense * (th1 - th0)), np.inf))
        # LSR and RSL: the inner tangent; D = l e(psi) -/+ (r_L + r_R) e(psi + pi/2)
        rr = r_l + r_r
        for ax, ay, bx, by, r_a, r_b, sense in (
            (lx0, ly0, rx1, ry1, r_l, r_r, 1.0),
            (rx0, ry0, lx1, ly1, r_r, r_l, -1.0),
        ):
            dx, dy = bx - ax, by - ay
            d2 = dx * dx + dy * dy
            straight = np.sqrt(d2 - rr * rr)
            psi = np.arctan2(dy, dx) + sense * np.arctan2(rr, straight)
            length = r_a * _arc(sense * (psi - th0)) + straight + r_b * _arc(sense * (psi - th1))
            out = np.minimum(out, np.where(d2 >= rr * rr, length, np.inf))
        # LRL and RLR: a middle circle of the other side tangent to both end circles (two solutions)
        for ax, ay, bx, by, r_o, r_m, sense in (
            (lx0, ly0, lx1, ly1, r_l, r_r, 1.0),
            (rx0, ry0, rx1, ry1, r_r, r_l, -1.0),
        ):
            dx, dy = bx - ax, by - ay
            d = np.hypot(dx, dy)
            h = np.sqrt((r_o + r_m) ** 2 - 0.25 * d * d)
            ok = d <= 2.0 * (r_o + r_m)
            if not np.any(ok):  # the end circles too far apart for a middle circle: no CCC word anywhere
                continue
            ux, uy = dx / np.maximum(d, 1e-300), dy / np.maximum(d, 1e-300)
            for side in (1.0, -1.0):
                mx = ax + 0.5 * dx - side * h * uy
                my = ay + 0.5 * dy + side * h * ux
                a12 = np.arctan2(my - ay, mx - ax)  # first centre to the middle one
                a23 = np.arctan2(by - my, bx - mx)  # middle centre to the last one
                psi1 = a12 + sense * math.pi / 2.0  # heading at the first tangency
                psi2 = a23 - sense * math.pi / 2.0  # heading at the second tangency
                length = (
                    r_o * _arc(sense * (psi1 - th0))
                    + r_m * _arc(sense * (psi1 - psi2))
                    + r_o * _arc(sense * (th1 - psi2))
                )
                out = np.minimum(out, np.where(ok, length, np.inf))
    return np.asarray(np.nan_to_num(out, nan=np.inf), dtype=np.float64)


@pytest.mark.parametrize("seed", range(12))
def test_side_word_lengths_are_bit_identical_to_every_word_folded_in(seed: int) -> None:
    rng = np.random.default_rng(seed)
    k, m = int(rng.integers(1, 20)), int(rng.integers(1, 60))
    x0, y0 = rng.normal(0.0, 400.0, (k, 1)), rng.normal(0.0, 400.0, (k, 1))
    th0: float | np.ndarray = rng.uniform(-4.0, 4.0, (k, 1)) if seed % 2 else float(rng.uniform(-4.0, 4.0))
    phi = rng.uniform(0.0, TWO_PI, (k, m))
    radius = float(rng.uniform(50.0, 900.0))
    x1, y1 = rng.normal(0.0, 300.0) + radius * np.cos(phi), rng.normal(0.0, 300.0) + radius * np.sin(phi)
    th1 = phi + (math.pi / 2.0 if seed % 3 else -math.pi / 2.0)
    if seed % 4 == 0:  # starts on the goals: the single-arc case
        x1, y1, th1 = x0 + 0.0 * phi, y0 + 0.0 * phi, np.broadcast_to(th0, phi.shape) + 0.0 * phi
    r_l, r_r = float(rng.uniform(50.0, 500.0)), float(rng.uniform(50.0, 500.0))
    new = side_word_lengths(x0, y0, th0, x1, y1, th1, r_l, r_r)
    assert _same_bits(new, _reference_side_word_lengths(x0, y0, th0, x1, y1, th1, r_l, r_r))
