"""The vectorised rotation operations against scipy's, bit for bit."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from toothpbd.data.rotations import compose, from_euler


def _angles(rng: np.random.Generator, n: int, k: int) -> np.ndarray:
    a = rng.uniform(-np.pi, np.pi, size=(n, k))
    a[: n // 10] = rng.choice([0.0, -0.0, np.pi, -np.pi, np.pi / 2, 1e-12], size=(n // 10, k))
    return a


@pytest.mark.parametrize("seq", ["ZYX", "XYZ", "zyx", "x", "Z", "xy", "ZXZ"])
def test_from_euler_is_scipys_bit_for_bit(seq):
    rng = np.random.default_rng(len(seq) + ord(seq[0]))
    a = _angles(rng, 20_000, len(seq))
    mine = from_euler(seq, a).as_quat(canonical=False)
    theirs = Rotation.from_euler(seq, a).as_quat(canonical=False)
    assert mine.view(np.int64).tolist() == theirs.view(np.int64).tolist()
    one = from_euler(seq, a[3])
    assert one.single and np.array_equal(one.as_quat(), Rotation.from_euler(seq, a[3]).as_quat())


def test_compose_is_scipys_bit_for_bit():
    rng = np.random.default_rng(3)
    p = Rotation.from_euler("ZYX", _angles(rng, 20_000, 3))
    q = Rotation.from_rotvec(rng.normal(0.0, 1.0, size=(20_000, 3)))
    single = Rotation.from_matrix(Rotation.random(rng=rng).as_matrix())
    for a, b in [(p, q), (q, p), (single, p), (p, single), (single, single), (p[:1], q)]:
        mine, theirs = compose(a, b), a * b
        assert mine.single == theirs.single
        assert (mine.as_quat(canonical=False).view(np.int64).tolist()
                == theirs.as_quat(canonical=False).view(np.int64).tolist())


def test_a_bad_axis_sequence_is_refused():
    for seq in ("ZZX", "Zyx", "abc", "", "XYZX"):
        with pytest.raises(ValueError):
            from_euler(seq, np.zeros((2, max(1, len(seq)))))
