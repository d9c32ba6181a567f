"""The vectorised rotation operations against scipy's, bit for bit."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from toothpbd.data.rotations import as_rotvec, compose, cross, from_euler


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


def test_as_rotvec_is_scipys_bit_for_bit():
    import toothpbd.data._rotvec  # noqa: F401  (Numba loaded: the compiled loop runs)

    rng = np.random.default_rng(5)
    n = 60_000
    quat = rng.normal(size=(n, 4))
    # angles near the Taylor series' bound (1e-3 rad) and below, on both sides of w = 0
    quat[: n // 4, :3] *= rng.uniform(0.0, 1.2e-3, size=(n // 4, 1)) / 2
    quat[: n // 4, 3] = rng.choice([1.0, -1.0], size=n // 4)
    # half-turns: w = 0, with the first non-zero of x, y, z of either sign
    w0 = slice(n // 4, n // 4 + 400)
    quat[w0, 3] = 0.0
    quat[n // 4: n // 4 + 200, 0] = 0.0
    quat[n // 4: n // 4 + 100, 1] = 0.0
    quat[n // 4 + 400: n // 4 + 404] = [[0, 0, 0, 1], [0, 0, 0, -1], [-1, 0, 0, 0], [0, 0, -1, 0]]
    r = Rotation.from_quat(quat)
    mine, theirs = as_rotvec(r), r.as_rotvec()
    assert mine.shape == theirs.shape == (n, 3)
    assert mine.view(np.int64).tolist() == theirs.view(np.int64).tolist()
    assert np.array_equal(as_rotvec(r[7]), r[7].as_rotvec()) and as_rotvec(r[7]).shape == (3,)
    assert as_rotvec(r[:0]).shape == (0, 3)


def test_cross_is_numpys_bit_for_bit():
    """Rows against rows, one vector against rows (either side), and the values that
    test a sign: zeros of both signs, infinities, NaN, subnormals."""
    rng = np.random.default_rng(3)
    a = rng.normal(size=(5000, 3)) * 10.0 ** rng.integers(-300, 300, size=(5000, 1))
    b = rng.normal(size=(5000, 3))
    special = np.array([0.0, -0.0, np.inf, -np.inf, np.nan, 5e-324, -5e-324, 1.0])
    a[:512] = special[rng.integers(0, len(special), size=(512, 3))]
    b[:512] = special[rng.integers(0, len(special), size=(512, 3))]
    v = np.array([0.01, -0.02, 0.03])
    with np.errstate(all="ignore"):
        for x, y in ((a, b), (v, b), (a, v), (v, v)):
            assert cross(x, y).tobytes() == np.cross(x, y).tobytes()
            assert cross(x, y).shape == np.cross(x, y).shape


def test_a_bad_axis_sequence_is_refused():
    for seq in ("ZZX", "Zyx", "abc", "", "XYZX"):
        with pytest.raises(ValueError):
            from_euler(seq, np.zeros((2, max(1, len(seq)))))
