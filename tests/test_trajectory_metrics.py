"""Trajectory distances against closed-form cases and a brute-force DTW."""

from __future__ import annotations

import numpy as np
import pytest

from toothpbd.learning.trajectory_metrics import dtw, rmse, swept_error_area


def test_rmse_and_area_of_parallel_lines():
    x = np.linspace(0, 10, 101)
    a = np.column_stack([x, np.zeros_like(x)])
    b = np.column_stack([x, np.full_like(x, 2.0)])
    assert rmse(a, b) == pytest.approx(2.0)
    assert swept_error_area(a, b) == pytest.approx(20.0)


def test_dtw_of_a_time_warped_copy_is_zero():
    t = np.linspace(0, 1, 50)
    a = np.column_stack([np.sin(3 * t), t])
    b = np.repeat(a, 2, axis=0)
    assert dtw(a, b) == pytest.approx(0.0, abs=1e-12)


def _dtw_brute(a, b):
    """All monotone alignments of short sequences, enumerated."""
    n, m = len(a), len(b)
    best = np.inf
    moves = [(1, 0), (0, 1), (1, 1)]

    def walk(i, j, acc):
        nonlocal best
        acc += np.linalg.norm(a[i] - b[j])
        if acc >= best:
            return
        if (i, j) == (n - 1, m - 1):
            best = acc
            return
        for di, dj in moves:
            if i + di < n and j + dj < m:
                walk(i + di, j + dj, acc)

    walk(0, 0, 0.0)
    return best


@pytest.mark.parametrize("seed", range(5))
def test_dtw_equals_brute_force(seed):
    rng = np.random.default_rng(seed)
    a = rng.normal(size=(5, 2))
    b = rng.normal(size=(6, 2))
    assert dtw(a, b) == pytest.approx(_dtw_brute(a, b), rel=1e-12)
