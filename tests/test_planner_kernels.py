"""The fast word-length kernels give the very bits of the formulas they replace.

The lower bound is a certificate that the bench compares run to run, so a faster kernel must not move a single
bit. The references below are the kernels as first written: each word's formula spelled out, every segment kept
in a ``(6, 3, k)`` array and summed by numpy.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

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
