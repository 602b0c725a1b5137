"""Discrete binding tensors against brute force (docs/design.md §2.2, §3; issue #3).

The reference is the definition itself: C_ijk = Σ_x W_a[i,x] W_b[j,x] W_c[k,x] with W the
basis matrices, evaluated densely.  Every engine result must match it to 1e-12, hold every
reference entry above 1e-10, and store unique, lexicographically sorted coordinates.
"""
from __future__ import annotations

import itertools
import math

import numpy as np
import pytest
import scipy.sparse as sp

import wavetensor as wt

FAMILIES = ("haar", "db2", "db3", "coif1", "sym5", "coif5")
ALL_TRIPLES = list(itertools.product(FAMILIES, repeat=3))          # 216 ordered mixes

# A deterministic subset: every family homogeneous, plus heterogeneous mixes in which every
# family appears in every position at least once.
MIXES = [
    ("haar", "haar", "haar"), ("db2", "db2", "db2"), ("db3", "db3", "db3"),
    ("coif1", "coif1", "coif1"), ("sym5", "sym5", "sym5"), ("coif5", "coif5", "coif5"),
    ("haar", "db3", "db3"), ("haar", "db3", "db2"), ("coif5", "sym5", "haar"),
    ("db2", "coif1", "sym5"), ("sym5", "haar", "coif1"), ("db3", "coif5", "db2"),
]
FOURTH = {m: FAMILIES[i % len(FAMILIES)] for i, m in enumerate(MIXES)}

ATOL = 1e-12        # max |engine - brute force|
PRESENT = 1e-10     # every brute-force entry above this must be stored


def _ids(mix):
    return "-".join(mix)


# ----------------------------------------------------------------------------- references
def basis(family, shape, levels=None, layout="nonstandard"):
    return wt.basis_matrix(family, shape, levels=levels, layout=layout)


def brute_dense(Ws):
    """Dense Σ_x Π_f W_f[i_f, x] for a list of (N, P) basis matrices (Khatri-Rao + matmul)."""
    N, P = Ws[0].shape
    acc = Ws[0]
    for W in Ws[1:-1]:
        acc = (acc[:, None, :] * W[None, :, :]).reshape(-1, P)
    return (acc @ Ws[-1].T).reshape((N,) * len(Ws))


def brute_slice(Ws, i):
    """C[i, :, :] of an order-3 tensor by brute force."""
    return (Ws[0][i] * Ws[1]) @ Ws[2].T


def check_coords(T):
    co = T.coords
    assert co.dtype == np.int64 and co.shape == (T.order, T.nnz)
    assert T.data.dtype == np.float64 and T.data.shape == (T.nnz,)
    if T.nnz:
        assert co.min() >= 0 and co.max() < T.shape[0]
        keys = np.ravel_multi_index(tuple(co), T.shape)
        assert np.all(np.diff(keys) > 0), "coords are not unique and lexicographically sorted"


def check_against(T, ref):
    """Engine tensor T against a dense reference: values, completeness, coordinates."""
    check_coords(T)
    assert T.shape == ref.shape
    dense = np.zeros(ref.shape)
    dense[tuple(T.coords)] = T.data
    err = float(np.abs(dense - ref).max())
    assert err <= ATOL, f"max |engine - brute force| = {err:.3e}"
    stored = np.zeros(ref.shape, dtype=bool)
    stored[tuple(T.coords)] = True
    missing = np.count_nonzero((np.abs(ref) > PRESENT) & ~stored)
    assert missing == 0, f"{missing} brute-force entries above {PRESENT} are missing"


def check_slices_against(T, Ws, indices):
    """Order-3 tensors too large to densify: full first-axis slices against brute force."""
    check_coords(T)
    co, da = T.coords, T.data
    for i in indices:
        ref = brute_slice(Ws, i)
        a, b = np.searchsorted(co[0], [i, i + 1])
        got = np.zeros_like(ref)
        got[co[1, a:b], co[2, a:b]] = da[a:b]
        assert float(np.abs(got - ref).max()) <= ATOL, f"slice {i}"
        stored = np.zeros(ref.shape, dtype=bool)
        stored[co[1, a:b], co[2, a:b]] = True
        assert not np.any((np.abs(ref) > PRESENT) & ~stored), f"slice {i} misses entries"


def sample_indices(N, count=10):
    """Deterministic first-axis indices: the ends, block boundaries and a spread."""
    picks = {0, 1, N - 1, N // 2, N // 4, N // 2 - 1, N // 4 + 1}
    picks.update(np.linspace(0, N - 1, count).astype(int).tolist())
    return sorted(picks)


# ----------------------------------------------------------------------------- exactness
@pytest.mark.parametrize("mix", ALL_TRIPLES, ids=_ids)
def test_all_216_mixes_1d_n16(mix):
    T = wt.binding_tensor(mix, (16,))
    assert T.order == 3 and T.shape == (16, 16, 16) and T.families == mix
    check_against(T, brute_dense([basis(f, 16) for f in mix]))


@pytest.mark.parametrize("n", [32, 128])
@pytest.mark.parametrize("mix", MIXES, ids=_ids)
def test_1d(mix, n):
    check_against(wt.binding_tensor(mix, (n,)), brute_dense([basis(f, n) for f in mix]))


@pytest.mark.parametrize("layout", ["nonstandard", "standard"])
@pytest.mark.parametrize("mix", MIXES, ids=_ids)
def test_2d_8x8(mix, layout):
    T = wt.binding_tensor(mix, (8, 8), layout=layout)
    assert T.shape == (64,) * 3
    check_against(T, brute_dense([basis(f, (8, 8), layout=layout) for f in mix]))


@pytest.mark.parametrize("layout", ["nonstandard", "standard"])
@pytest.mark.parametrize("mix", MIXES, ids=_ids)
def test_2d_16x16_slices(mix, layout):
    """16x16 (N = 256): exact first-axis slices at block boundaries and spread indices,
    reconstructed lazily (nothing else materialised)."""
    T = wt.binding_tensor(mix, (16, 16), layout=layout)
    Ws = [basis(f, (16, 16), layout=layout) for f in mix]
    for i in sample_indices(256, 6):
        ref = brute_slice(Ws, i)
        S = T.slice(0, i)
        assert float(np.abs(S.toarray() - ref).max()) <= ATOL, f"slice {i}"
        stored = np.zeros(ref.shape, dtype=bool)
        S = S.tocoo()
        stored[S.row, S.col] = True
        assert not np.any((np.abs(ref) > PRESENT) & ~stored), f"slice {i} misses entries"


def _full_chunked(T, Ws, chunk=32):
    co, da = T.coords, T.data
    N = Ws[0].shape[0]
    bounds = np.searchsorted(co[0], np.arange(0, N + chunk, chunk))
    for c, lo in enumerate(range(0, N, chunk)):
        ref = np.einsum("ix,jx,kx->ijk", Ws[0][lo:lo + chunk], Ws[1], Ws[2], optimize=True)
        a, b = bounds[c], bounds[c + 1]
        got = np.zeros_like(ref)
        got[co[0, a:b] - lo, co[1, a:b], co[2, a:b]] = da[a:b]
        assert float(np.abs(got - ref).max()) <= ATOL
        stored = np.zeros(ref.shape, dtype=bool)
        stored[co[0, a:b] - lo, co[1, a:b], co[2, a:b]] = True
        assert not np.any((np.abs(ref) > PRESENT) & ~stored)


@pytest.mark.parametrize("layout", ["nonstandard", "standard"])
@pytest.mark.parametrize("mix", [("haar", "db3", "db2"), ("coif5", "sym5", "haar")], ids=_ids)
def test_2d_16x16_full(mix, layout):
    """16x16, every entry of the tensor (chunked over the first index)."""
    T = wt.binding_tensor(mix, (16, 16), layout=layout)
    check_coords(T)
    _full_chunked(T, [basis(f, (16, 16), layout=layout) for f in mix])


@pytest.mark.slow
@pytest.mark.parametrize("layout", ["nonstandard", "standard"])
@pytest.mark.parametrize("mix", MIXES, ids=_ids)
def test_2d_16x16_full_all_mixes(mix, layout):
    T = wt.binding_tensor(mix, (16, 16), layout=layout)
    check_coords(T)
    _full_chunked(T, [basis(f, (16, 16), layout=layout) for f in mix])


@pytest.mark.parametrize("mix", MIXES, ids=_ids)
def test_cube_6x8x8(mix):
    """Cube map: exact slices against the block-diagonal cube basis, and six copies of the
    8x8 face tensor (no cross-face entries)."""
    T = wt.binding_tensor(mix, (6, 8, 8))
    assert T.shape == (384,) * 3
    Ws = [basis(f, (6, 8, 8)) for f in mix]
    check_slices_against(T, Ws, [0, 5, 63, 64, 130, 200, 255, 256, 321, 383])
    face = wt.binding_tensor(mix, (8, 8))
    assert T.nnz == 6 * face.nnz
    co = T.coords
    faces = co // 64
    assert np.all(faces == faces[0]), "entries couple different cube faces"
    for f in range(6):
        sel = faces[0] == f
        assert np.array_equal(co[:, sel] - 64 * f, face.coords)
        np.testing.assert_allclose(T.data[sel], face.data, rtol=0, atol=1e-15)


@pytest.mark.parametrize("mix", MIXES, ids=_ids)
@pytest.mark.parametrize("which", ["0", "1", "J-1"])
def test_partial_levels_1d(mix, which):
    n, J = 32, 5
    levels = {"0": 0, "1": 1, "J-1": J - 1}[which]
    T = wt.binding_tensor(mix, (n,), levels=levels)
    assert T.levels == levels
    check_against(T, brute_dense([basis(f, n, levels=levels) for f in mix]))


@pytest.mark.parametrize("layout", ["nonstandard", "standard"])
@pytest.mark.parametrize("mix", MIXES[::2], ids=_ids)
@pytest.mark.parametrize("which", ["0", "1", "J-1"])
def test_partial_levels_2d(mix, which, layout):
    J = 3
    levels = {"0": 0, "1": 1, "J-1": J - 1}[which]
    T = wt.binding_tensor(mix, (8, 8), layout=layout, levels=levels)
    check_against(T, brute_dense([basis(f, (8, 8), levels=levels, layout=layout) for f in mix]))


def test_levels_zero_is_the_pixel_basis():
    """No decomposition: W = I for every family, so C_ijk = δ_ij δ_jk."""
    T = wt.binding_tensor(("haar", "coif5", "sym5"), (16,), levels=0)
    assert T.nnz == 16
    np.testing.assert_array_equal(T.coords, np.tile(np.arange(16), (3, 1)))
    np.testing.assert_allclose(T.data, 1.0, rtol=0, atol=1e-15)


# ----------------------------------------------------------------------------- orders 2, 4
GRIDS_2 = [((32,), "nonstandard"), ((8, 8), "nonstandard"), ((8, 8), "standard"),
           ((6, 4, 4), "nonstandard")]


@pytest.mark.parametrize("grid,layout", GRIDS_2, ids=lambda v: str(v))
@pytest.mark.parametrize("mix", MIXES, ids=_ids)
def test_order2(mix, grid, layout):
    pair = mix[:2]
    T = wt.binding_tensor(pair, grid, layout=layout)
    assert T.order == 2
    check_against(T, brute_dense([basis(f, grid, layout=layout) for f in pair]))


@pytest.mark.parametrize("grid,layout", GRIDS_2, ids=lambda v: str(v))
@pytest.mark.parametrize("family", FAMILIES)
def test_double_product_of_equal_families_is_identity(family, grid, layout):
    for levels in (None, 1):
        T = wt.binding_tensor((family, family), grid, layout=layout, levels=levels)
        N = T.shape[0]
        check_coords(T)
        assert T.nnz == N
        np.testing.assert_array_equal(T.coords, np.tile(np.arange(N), (2, 1)))
        np.testing.assert_allclose(T.data, 1.0, rtol=0, atol=1e-12)


GRIDS_4 = [((16,), "nonstandard"), ((4, 4), "nonstandard"), ((4, 4), "standard")]


@pytest.mark.parametrize("grid,layout", GRIDS_4, ids=lambda v: str(v))
@pytest.mark.parametrize("mix", MIXES, ids=_ids)
def test_order4(mix, grid, layout):
    quad = mix + (FOURTH[mix],)
    T = wt.binding_tensor(quad, grid, layout=layout)
    assert T.order == 4
    check_against(T, brute_dense([basis(f, grid, layout=layout) for f in quad]))


# ----------------------------------------------------------------------------- views
VIEW_GRIDS = [((16,), "nonstandard"), ((8, 8), "nonstandard"), ((8, 8), "standard"),
              ((6, 4, 4), "nonstandard")]
VIEW_MIXES = [("haar", "db3", "db2"), ("coif1", "sym5", "sym5"), ("db2", "db2", "db2")]


@pytest.mark.parametrize("grid,layout", VIEW_GRIDS, ids=lambda v: str(v))
@pytest.mark.parametrize("mix", VIEW_MIXES, ids=_ids)
def test_slice_and_contract_order3(mix, grid, layout, rng):
    dense = brute_dense([basis(f, grid, layout=layout) for f in mix])
    N = dense.shape[0]
    # A fresh tensor per check exercises the lazy (block-selective) path; the last one is
    # materialised first and exercises the COO path.
    lazy = wt.binding_tensor(mix, grid, layout=layout)
    full = wt.binding_tensor(mix, grid, layout=layout)
    full.coords  # noqa: B018 - materialise
    for T in (lazy, full):
        for axis in (0, 1, 2, -1):
            for index in (0, 1, N // 3, N - 1):
                S = T.slice(axis, index)
                assert isinstance(S, sp.csr_array) and S.shape == (N, N)
                ref = np.take(dense, index, axis=axis)
                np.testing.assert_allclose(S.toarray(), ref, rtol=0, atol=ATOL)
        v = rng.standard_normal(N)
        sparse_v = np.zeros(N)
        sparse_v[[0, N // 2, N - 1]] = [1.5, -2.0, 0.25]
        for axis in (0, 1, 2):
            ref = np.tensordot(dense, v, axes=([axis], [0]))
            M = T.contract(v, axis)
            assert isinstance(M, sp.csr_array)
            np.testing.assert_allclose(M.toarray(), ref, rtol=0, atol=1e-11)
            ref = np.tensordot(dense, sparse_v, axes=([axis], [0]))
            for vec in (sparse_v, sp.csr_array(sparse_v[None, :]), sp.coo_array(sparse_v)):
                np.testing.assert_allclose(T.contract(vec, axis).toarray(), ref, rtol=0,
                                           atol=1e-12)
        assert T.contract(np.zeros(N), 1).nnz == 0


def test_slice_and_contract_orders_2_and_4(rng):
    mix = ("db3", "haar", "coif1", "db2")
    for d in (2, 4):
        fam = mix[:d]
        dense = brute_dense([basis(f, 8) for f in fam])
        T = wt.binding_tensor(fam, (8,))
        v = rng.standard_normal(8)
        for axis in range(d):
            for index in (0, 5):
                S = T.slice(axis, index)
                got = S if d == 2 else S.toarray()
                np.testing.assert_allclose(got, np.take(dense, index, axis=axis), atol=ATOL,
                                           rtol=0)
            M = T.contract(v, axis)
            got = M if d == 2 else M.toarray()
            np.testing.assert_allclose(got, np.tensordot(dense, v, axes=([axis], [0])),
                                       atol=1e-11, rtol=0)


def test_view_argument_errors():
    T = wt.binding_tensor(("haar", "db2", "db2"), (8,))
    with pytest.raises(ValueError, match="axis"):
        T.slice(3, 0)
    with pytest.raises(TypeError, match="axis"):
        T.slice(1.0, 0)
    with pytest.raises(IndexError, match="index"):
        T.slice(0, 8)
    with pytest.raises(ValueError, match="entries"):
        T.contract(np.ones(7), 0)
    with pytest.raises(ValueError, match="NaN"):
        T.contract(np.full(8, np.nan), 0)


# ----------------------------------------------------------------------------- product_integral
PI_GRIDS = [((32,), "nonstandard"), ((16, 16), "nonstandard"), ((16, 16), "standard"),
            ((6, 8, 8), "nonstandard"), ((6, 8, 8), "standard")]


@pytest.mark.parametrize("grid,layout", PI_GRIDS, ids=lambda v: str(v))
@pytest.mark.parametrize("fam", [("haar", "db3", "db3"), ("coif5", "sym5", "haar"),
                                 ("db2", "coif1"), ("db2", "haar", "db3", "sym5")], ids=_ids)
def test_product_integral_matches_pixel_sum(fam, grid, layout, rng):
    if len(fam) == 4 and len(grid) > 1:
        grid = grid[:-2] + (4, 4)           # order 4: small faces (the tensor is materialised)
    signals = rng.standard_normal((len(fam),) + grid)
    coeffs = [wt.forward(x, f, shape=grid, layout=layout) for x, f in zip(signals, fam)]
    got = wt.product_integral(coeffs, fam, shape=grid, layout=layout)
    ref = float(np.sum(np.prod(signals, axis=0)))
    scale = float(np.sum(np.abs(np.prod(signals, axis=0))))
    assert abs(got - ref) <= 1e-12 * scale, (got, ref)


def test_product_integral_levels_and_errors(rng):
    fam = ("db3", "haar", "sym5")
    f, g, h = rng.standard_normal((3, 32))
    F, G, H = (wt.forward(x, a, levels=2) for x, a in zip((f, g, h), fam))
    got = wt.product_integral([F, G, H], fam, shape=(32,), levels=2)
    assert abs(got - np.sum(f * g * h)) <= 1e-12 * np.sum(np.abs(f * g * h))
    with pytest.raises(ValueError, match="factors"):
        wt.product_integral([F, G], fam, shape=(32,))
    with pytest.raises(ValueError, match="coefficients"):
        wt.product_integral([F, G, H[:16]], fam, shape=(32,))
    with pytest.raises(ValueError, match="NaN"):
        wt.product_integral([F, G, np.full(32, np.nan)], fam, shape=(32,))


# ----------------------------------------------------------------------------- memory budget
@pytest.fixture
def restore_budget(monkeypatch):
    """Whatever a test does to the budget, put the previous setting back afterwards."""
    from wavetensor import _config
    monkeypatch.setattr(_config, "_budget", _config._budget)
    yield
    # monkeypatch restores _config._budget on teardown


def test_memory_budget_refusal(restore_budget):
    T = wt.binding_tensor(("db3", "db3", "db3"), (16,))
    wt.set_memory_budget("1K")
    assert wt.get_memory_budget() == 1024
    with pytest.raises(wt.MemoryBudgetError, match="slice") as info:
        T.todense()
    assert "contract" in str(info.value)
    assert isinstance(info.value, MemoryError)
    with pytest.raises(wt.MemoryBudgetError, match="contract") as info:
        T.coords  # noqa: B018
    assert "slice" in str(info.value)
    wt.set_memory_budget(None)
    assert wt.get_memory_budget() >= 2**20
    dense = T.todense()
    assert dense.shape == (16, 16, 16) and T.nnz == np.count_nonzero(dense)


# ----------------------------------------------------------------------------- bad input
@pytest.mark.parametrize("kwargs,exc,match", [
    (dict(families=("haar", "nosuch", "db2")), ValueError, "unknown wavelet family"),
    (dict(families=("haar", "bior2.2", "db2")), ValueError, "orthogonal"),
    (dict(families=("haar",)), ValueError, "order"),
    (dict(families=("haar",) * 5), ValueError, "order"),
    (dict(families="haar"), TypeError, "sequence"),
    (dict(mode="exact"), ValueError, "mode"),
    (dict(tol=float("nan")), ValueError, "tol"),
    (dict(tol=-1.0), ValueError, "tol"),
    (dict(tol=float("inf")), ValueError, "tol"),
    (dict(shape=(12,)), ValueError, "power of two"),
    (dict(shape=(8, 12)), ValueError, "square"),
    (dict(shape=(12, 12)), ValueError, "power of two"),
    (dict(shape=(5, 8, 8)), ValueError, "cube"),
    (dict(shape=(1,)), ValueError, "power of two"),
    (dict(shape=(8.0,)), TypeError, "integer"),
    (dict(levels=-1), ValueError, "levels"),
    (dict(levels=4), ValueError, "levels"),
    (dict(levels=1.5), TypeError, "levels"),
    (dict(layout="pyramid"), ValueError, "layout"),
], ids=lambda v: v if isinstance(v, str) else None)
def test_bad_input_is_refused_clearly(kwargs, exc, match):
    args = dict(families=("haar", "db2", "db2"), shape=(8,))
    args.update(kwargs)
    with pytest.raises(exc, match=match):
        wt.binding_tensor(args.pop("families"), args.pop("shape"), **args)


def test_aliases_and_repr():
    T = wt.binding_tensor(("H", "D6", "Sym5"), (8,))
    assert T.families == ("haar", "db3", "sym5")
    assert "haar" in repr(T) and "nnz" in repr(T)
    ref = wt.binding_tensor(("haar", "db3", "sym5"), (8,))
    np.testing.assert_array_equal(T.coords, ref.coords)
    np.testing.assert_array_equal(T.data, ref.data)
    st = T.stats
    for key in ("branches", "entries", "candidates", "ops", "pruned_max",
                "pruned_frobenius_1d", "combinations", "nnz", "drop_threshold"):
        assert key in st
    assert st["nnz"] == T.nnz and st["pruned_max"] <= st["drop_threshold"]
    assert math.isfinite(st["pruned_frobenius_1d"])
