"""The "split" relighting route (coarse block for coarse x coarse pairs, per-vertex pixel
tables for the rest).

Reference: the pixel-domain sum sum_x V T L (independent of every wavelet route) and the
factored contraction; tolerances from float64 round-off (1e-10 relative, docs/design.md §6).
"""
import numpy as np
import pytest

from wavetensor import inverse
from wavetensor.relight._relighter import WaveletRelighter
from wavetensor.relight._split import _blocked, blocked_lighting, factor_sets, split_costs, split_plan


def _case(n, P=4, seed=3):
    rng = np.random.default_rng(seed)
    V = (rng.random((P, 6, n, n)) > 0.45).astype(np.float64)
    T = rng.random((P, 6, n, n))
    L = rng.random((6, n, n, 3))
    return V, T, L, np.einsum("pfyx,pfyx,fyxc->pc", V, T, L)


@pytest.mark.parametrize("boundary", ["interval", "periodic"])
@pytest.mark.parametrize("coarse", [16, 4, 2])
@pytest.mark.parametrize("level", [None, 1, 2, 3])
def test_split_equals_the_pixel_sum_with_nothing_truncated(boundary, coarse, level):
    V, T, L, truth = _case(8)
    rl = WaveletRelighter(V, T, ("haar", "db3", "db3"), boundary=boundary)
    rl.split_coarse = coarse                  # < n: fine transport entries are tabulated too
    rl.split_level = level                    # every split of V, and the chosen one
    B = rl.relight(L, None, method="split")
    assert np.abs(B - truth).max() <= 1e-10 * np.abs(truth).max()
    t = rl.last_timing
    assert t["split_level"] == (level or t["split_level"]) and 1 <= t["split_level"] <= 3
    if coarse < 8:
        assert t["fine_transport_entries"] > 0


def test_split_equals_the_factored_route_under_truncation():
    V, T, L, _ = _case(16, P=6, seed=5)
    rl = WaveletRelighter(V, T, ("haar", "db3", "db3"), v_budget=40, t_budget=30,
                          boundary="interval")
    a = rl.relight(L, 24, method="basis")
    for level in (1, 2, 3, 4):
        rl.split_level = level
        b = rl.relight(L, 24, method="split")
        assert np.abs(a - b).max() <= 1e-12 * np.abs(a).max()
    assert rl.last_timing["method"] == "split" and rl.last_timing["scanned_per_vertex"] > 0
    scalar = rl.relight(L[..., 0], 24, method="split")      # one channel
    ref = rl.relight(L[..., 0], 24, method="basis")
    assert scalar.shape == (6,) and np.allclose(scalar, ref, rtol=1e-12, atol=0)


def test_split_tables_hold_only_what_the_block_does_not():
    """Pairs counted by the kernel = sum over (vertex, face) of |V coarse| |T coarse|, and the
    tables hold exactly the pixels where V_fine T + V_coarse T_fine is non-zero."""
    n = 16
    V, T, L, _ = _case(n, P=3, seed=8)
    rl = WaveletRelighter(V, T, ("haar", "db3", "db3"), v_budget=60, t_budget=50,
                          boundary="interval")
    rl.split_level, rl.split_coarse = 2, 4
    plan = split_plan(rl)
    m, R, K2 = n * n, 16, 16
    Vd, Td = rl.Vc.toarray().reshape(3, 6, m), rl.Tc.toarray().reshape(3, 6, m)
    Vc_, Vf_ = Vd.copy(), Vd.copy()
    Vc_[..., R:] = 0
    Vf_[..., :R] = 0
    Tf_ = Td.copy()
    Tf_[..., :K2] = 0
    px = lambda X, fam: inverse(X.reshape(3, -1), fam, shape=(6, n, n),  # noqa: E731
                                boundary="interval").reshape(3, 6 * m)
    W = px(Vf_, "haar") * px(Td, "db3") + px(Vc_, "haar") * px(Tf_, "db3")
    got = np.zeros_like(W)                 # the tables, summed per pixel (a pixel may repeat)
    blocked = _blocked(np.arange(6 * m), n, 2)        # runs index the blocked layout
    for g, p in enumerate(plan["gvert"]):
        for r in range(*plan["gr"][g]):
            a, k = plan["g_rw"][r], plan["g_rl"][r]
            for q in range(k):
                got[p, np.flatnonzero(blocked == plan["g_rs"][r] + q)[0]] += plan["g_pw"][a + q]
    assert np.abs(got - W).max() <= 1e-12 * np.abs(W).max()
    assert np.count_nonzero(W) <= plan["stored_pixels"] <= 2 * np.count_nonzero(W)
    pairs = sum(np.count_nonzero(Vc_[p, f]) * np.count_nonzero(Td[p, f, :K2])
                for p in range(3) for f in range(6))
    assert split_costs(rl, 4)[2][0] == pairs
    rl.relight(L, None, method="split")
    assert rl.last_timing["scanned_per_vertex"] * 3 == pairs + plan["stored_pixels"]


def test_factor_sets_rebuild_the_coarse_functions():
    rng = np.random.default_rng(1)
    a, b = rng.standard_normal((3, 8)), rng.standard_normal((4, 8))
    uy = np.concatenate([a, -2 * a[:1], b[:1], a[1:2]])     # repeats up to sign and scale
    ux = np.concatenate([b[:3], 0.5 * b[1:2], a[2:3], -b[3:4]])
    Fy, Fx, iy, ix, scale = factor_sets(uy, ux)
    assert Fy.shape[0] == 4 and Fx.shape[0] == 5
    got = scale[:, None, None] * Fy[iy][:, :, None] * Fx[ix][:, None, :]
    assert np.allclose(got, uy[:, :, None] * ux[:, None, :], rtol=0, atol=1e-13)


def test_split_needs_haar_visibility():
    V, T, L, _ = _case(8, P=2)
    rl = WaveletRelighter(V, T, ("db3", "db3", "db3"), boundary="interval")
    with pytest.raises(ValueError, match="Haar visibility"):
        rl.relight(L, None, method="split")


def test_split_level_out_of_range_is_refused():
    V, T, L, _ = _case(8, P=2)
    rl = WaveletRelighter(V, T, ("haar", "db3", "db3"), boundary="interval")
    rl.split_level = 4                         # log2(8) = 3
    with pytest.raises(ValueError, match="split_level=4"):
        rl.relight(L, None, method="split")


def test_split_is_the_same_on_one_and_two_threads_and_under_a_thread_pool():
    """The kernels run with the GIL released: two OpenMP threads and four Python threads at
    once give the bits of one thread."""
    from concurrent.futures import ThreadPoolExecutor

    import wavetensor as wt

    V, T, L, _ = _case(16, P=40, seed=11)
    rl = WaveletRelighter(V, T, ("haar", "db3", "db3"), v_budget=50, t_budget=40,
                          boundary="interval")
    try:
        wt.set_threads(1)
        one = rl.relight(L, 30, method="split")
        wt.set_threads(2)
        two = rl.relight(L, 30, method="split")
        with ThreadPoolExecutor(4) as pool:
            many = list(pool.map(lambda _: rl.relight(L, 30, method="split"), range(8)))
    finally:
        wt.set_threads(None)
    assert np.array_equal(one, two)
    assert all(np.array_equal(one, b) for b in many)


def test_blocked_lighting_is_a_permutation_of_the_pixels():
    rng = np.random.default_rng(2)
    Lpix = rng.random((3, 6, 8, 8))
    for l0 in (1, 2, 3):
        L4 = blocked_lighting(Lpix, l0)
        idx = _blocked(np.arange(6 * 64), 8, l0)
        assert sorted(idx) == list(range(6 * 64))
        assert np.array_equal(L4[idx, :3], Lpix.reshape(3, -1).T) and not L4[:, 3].any()
