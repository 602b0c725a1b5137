"""The "split" relighting routes (dense coarse block, one lookup per (V, T) pair).

Reference: the pixel-domain sum sum_x V T L (independent of every wavelet route); tolerances
from float64 round-off (1e-10 relative, SPEC §6) and, for the float32 block, float32 rounding.
"""
import numpy as np
import pytest

from wavetensor.relight._relighter import WaveletRelighter


def _case(n, P=4, seed=3):
    rng = np.random.default_rng(seed)
    V = (rng.random((P, 6, n, n)) > 0.45).astype(np.float64)
    T = rng.random((P, 6, n, n))
    L = rng.random((6, n, n, 3))
    return V, T, L, np.einsum("pfyx,pfyx,fyxc->pc", V, T, L)


@pytest.mark.parametrize("boundary", ["interval", "periodic"])
@pytest.mark.parametrize("coarse", [16, 4, 2])
def test_split_equals_the_pixel_sum_with_nothing_truncated(boundary, coarse):
    V, T, L, truth = _case(8)
    rl = WaveletRelighter(V, T, ("haar", "db3", "db3"), boundary=boundary)
    rl.split_coarse = coarse                  # < n: the sparse fine columns are used too
    B = rl.relight(L, None, method="split")
    assert np.abs(B - truth).max() <= 1e-10 * np.abs(truth).max()
    if coarse < 8:
        assert rl.last_timing["fine_columns"] > 0


def test_split32_error_is_float32_rounding():
    V, T, L, truth = _case(8)
    rl = WaveletRelighter(V, T, ("haar", "db3", "db3"), boundary="interval")
    err = np.abs(rl.relight(L, None, method="split32") - truth).max() / np.abs(truth).max()
    assert err <= 64 * np.finfo(np.float32).eps


def test_split_equals_the_factored_route_under_truncation():
    V, T, L, _ = _case(16, P=6, seed=5)
    rl = WaveletRelighter(V, T, ("haar", "db3", "db3"), v_budget=40, t_budget=30,
                          boundary="interval")
    a = rl.relight(L, 24, method="basis")
    b = rl.relight(L, 24, method="split")
    assert np.abs(a - b).max() <= 1e-12 * np.abs(a).max()
    assert rl.last_timing["method"] == "split" and rl.last_timing["scanned_per_vertex"] > 0
    scalar = rl.relight(L[..., 0], 24, method="split")      # one channel: C = 1 lane
    ref = rl.relight(L[..., 0], 24, method="basis")
    assert scalar.shape == (6,) and np.allclose(scalar, ref, rtol=1e-12, atol=0)


def test_split_needs_haar_visibility():
    V, T, L, _ = _case(8, P=2)
    rl = WaveletRelighter(V, T, ("db3", "db3", "db3"), boundary="interval")
    with pytest.raises(ValueError, match="Haar visibility"):
        rl.relight(L, None, method="split")
