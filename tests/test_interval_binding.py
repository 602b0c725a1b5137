"""Binding tensors of interval bases against brute force (docs/design.md §2.1, §2.2; issue #11).

The reference is the definition: C_ijk = Σ_x W_a[i,x] W_b[j,x] W_c[k,x] with the W of
``basis_matrix(..., boundary="interval")``.  Small grids are compared densely, entry by entry.
Larger ones (1-D 256, 2-D 16×16 and 32×32, cube maps) are compared through exact identities
that touch every entry: the contraction Σ_k C_ijk h_k = (W_a diag(W_cᵀh) W_bᵀ)_ij for unit and
random h (every (i, j) of those slices), the stored entries recomputed from the rows, and the
Frobenius norm ‖C‖² = Σ_x 1 = (grid size) that orthogonality implies.

Tolerance: entries are sums of at most n products of values ≤ 1, each rounded to float64,
so |error| ≲ n·eps·max|W| per entry; ATOL = 1e-12 is far above that (n ≤ 1024: 2e-13) and
the pruning threshold (64 eps · S ≈ 1.4e-14 · S) is below it.
"""
from __future__ import annotations

import math

import numpy as np
import pytest

import wavetensor as wt
from wavetensor import _cache

ATOL = 1e-12
PRESENT = 1e-10

# Order 2, 3 and 4 mixes: homogeneous, Haar with smooth, several smooth families at once.
ORDER3 = [("haar", "db3", "db3"), ("db2", "db2", "db2"), ("db3", "coif1", "sym4"),
          ("haar", "haar", "db2"), ("db4", "db2", "haar"), ("sym5", "db3", "coif2")]
ORDER2 = [("db3", "db3"), ("db2", "coif1"), ("haar", "db3")]
ORDER4 = [("haar", "db2", "db3", "db3"), ("db2", "db2", "db2", "db2")]
MIXES = ORDER2 + ORDER3 + ORDER4


def _ids(x):
    return "-".join(map(str, x)) if isinstance(x, tuple) else str(x)


def basis(family, shape, levels=None, layout="nonstandard"):
    return wt.basis_matrix(family, shape, levels=levels, layout=layout, boundary="interval")


def brute_dense(families, shape, levels=None, layout="nonstandard"):
    W = [basis(f, shape, levels, layout) for f in families]
    letters = "ijkl"[: len(W)]
    return np.einsum(",".join(f"{c}x" for c in letters) + "->" + letters, *W)


def interval_tensor(families, shape, levels=None, layout="nonstandard", **kw):
    kw.setdefault("cache", False)
    return wt.binding_tensor(families, shape, levels=levels, layout=layout,
                             boundary="interval", **kw)


def check_dense(T, ref):
    got = T.todense()
    assert np.abs(got - ref).max() <= ATOL
    big = np.abs(ref) > PRESENT
    stored = np.zeros(ref.shape, dtype=bool)
    stored[tuple(T.coords)] = True
    assert not np.any(big & ~stored), "an entry above 1e-10 is missing"
    keys = np.ravel_multi_index(tuple(T.coords), T.shape)
    assert np.all(np.diff(keys) > 0), "coordinates are not unique and sorted"


# ----------------------------------------------------------------------------- dense, small
@pytest.mark.parametrize("levels", [None, 1, 2], ids=_ids)
@pytest.mark.parametrize("n", [8, 32], ids=_ids)
@pytest.mark.parametrize("families", MIXES, ids=_ids)
def test_1d_dense(families, n, levels):
    """11 mixes × 2 sizes × 3 depths (full and partial) = 66 1-D cases, entry by entry."""
    check_dense(interval_tensor(families, (n,), levels), brute_dense(families, (n,), levels))


@pytest.mark.parametrize("layout", ["nonstandard", "standard"])
@pytest.mark.parametrize("shape,levels", [((4, 4), None), ((8, 8), None), ((8, 8), 1)],
                         ids=_ids)
@pytest.mark.parametrize("families", [("haar", "db3", "db3"), ("db2", "db3", "coif1"),
                                      ("db2", "db2")], ids=_ids)
def test_2d_dense(families, shape, levels, layout):
    check_dense(interval_tensor(families, shape, levels, layout),
                brute_dense(families, shape, levels, layout))


@pytest.mark.parametrize("families", [("haar", "db3", "db3"), ("db2", "sym4", "haar")],
                         ids=_ids)
def test_cube_dense(families):
    shape = (6, 4, 4)
    check_dense(interval_tensor(families, shape), brute_dense(families, shape))


# ----------------------------------------------------------------------------- large, exact identities
def check_by_identities(T, families, shape, levels, layout, seed=0, columns=3, entries=True):
    """Exact identities over every (i, j) of several slices (and all stored entries).

    A random dense h weights every k: an entry above 1e-10 missing anywhere would show.
    """
    W = [basis(f, shape, levels, layout) for f in families]
    N = W[0].shape[0]
    rng = np.random.default_rng(seed)
    ks = list(rng.choice(N, size=columns, replace=False)) + [0]
    for k in ks:                                   # whole slices, through T.slice
        ref = (W[0] * W[2][k]) @ W[1].T
        assert np.abs(T.slice(2, int(k)).toarray() - ref).max() <= ATOL
    H = rng.standard_normal((N, 2))                # two random lightings at once
    for c, got in enumerate(T.contract_channels(H, axis=2)):
        ref = (W[0] * (W[2].T @ H[:, c])) @ W[1].T
        assert np.abs(got.toarray() - ref).max() <= ATOL * np.sqrt(N)
    if not entries:
        return
    # Every stored entry recomputed from the rows (in chunks).
    coords, data = T.coords, T.data
    for s in range(0, data.size, 200_000):
        c = coords[:, s:s + 200_000]
        ref = np.einsum("ex,ex,ex->e", W[0][c[0]], W[1][c[1]], W[2][c[2]])
        assert np.abs(data[s:s + 200_000] - ref).max() <= ATOL
    # Nothing missing: ‖C‖_F² = Σ_x (Σ_i W_ix²)(Σ_j …)(Σ_k …) = number of samples, minus
    # only what pruning dropped (reported).
    total = math.prod(shape)
    assert abs(float(data @ data) - total) <= 1e-10 * total + T.stats["pruned_frobenius"] ** 2


@pytest.mark.parametrize("families", [("haar", "db3", "db3"), ("db2", "coif1", "db3")],
                         ids=_ids)
@pytest.mark.parametrize("levels", [None, 4])
def test_1d_256(families, levels):
    shape = (256,)
    T = interval_tensor(families, shape, levels)
    check_by_identities(T, families, shape, levels, "nonstandard")


@pytest.mark.parametrize("layout", ["nonstandard", "standard"])
@pytest.mark.parametrize("families", [("haar", "db3", "db3"), ("db2", "sym4", "coif1")],
                         ids=_ids)
def test_2d_16(families, layout):
    shape = (16, 16)
    T = interval_tensor(families, shape, None, layout)
    check_by_identities(T, families, shape, None, layout, columns=2, entries=False)


@pytest.mark.slow
@pytest.mark.parametrize("layout", ["nonstandard", "standard"])
def test_2d_32(layout):
    families, shape = ("haar", "db3", "db3"), (32, 32)
    T = interval_tensor(families, shape, None, layout)
    check_by_identities(T, families, shape, None, layout, columns=2, entries=False)


def test_2d_32_nonstandard_partial_levels():
    families, shape = ("db2", "db3", "db3"), (32, 32)
    T = interval_tensor(families, shape, 3)
    check_by_identities(T, families, shape, 3, "nonstandard", columns=1, entries=False)


def test_cube_8():
    families, shape = ("haar", "db3", "db3"), (6, 8, 8)
    T = interval_tensor(families, shape)
    check_by_identities(T, families, shape, None, "nonstandard", columns=2, entries=False)


# ----------------------------------------------------------------------------- properties
@pytest.mark.parametrize("shape,layout", [((16,), "nonstandard"), ((8, 8), "nonstandard"),
                                          ((8, 8), "standard"), ((6, 4, 4), "nonstandard")],
                         ids=_ids)
def test_haar_interval_is_periodic_bit_for_bit(shape, layout):
    fam = ("haar", "haar", "haar")
    a = wt.binding_tensor(fam, shape, layout=layout, cache=False)
    b = wt.binding_tensor(fam, shape, layout=layout, cache=False, boundary="interval")
    assert np.array_equal(a.coords, b.coords)
    assert np.array_equal(a.data, b.data)


def test_interval_differs_from_periodic_and_explicit_branches_are_tabulated():
    fam = ("haar", "db3", "db3")
    p = wt.binding_tensor(fam, (16,), cache=False)
    q = wt.binding_tensor(fam, (16,), cache=False, boundary="interval")
    assert q.boundary == "interval" and "interval" in repr(q)
    assert not (p.nnz == q.nnz and np.allclose(p.todense(), q.todense()))
    anchors = np.asarray(q._table.anchors)
    keys = q._table.items
    explicit = np.array([any(f.endswith(":interval") for f, _, _ in k) for k in keys])
    assert explicit.any() and np.all(anchors[explicit] == -1)
    assert np.all(anchors[~explicit] >= 0)       # Haar-only branches still slide


def test_product_integral_interval():
    rng = np.random.default_rng(3)
    fam = ("haar", "db3", "db2")
    shape = (8, 8)
    f, g, h = rng.standard_normal((3, 8, 8))
    F, G, H = (wt.forward(x, a, boundary="interval") for x, a in zip((f, g, h), fam))
    got = wt.product_integral([F, G, H], fam, shape=shape, boundary="interval")
    assert abs(got - np.sum(f * g * h)) <= 1e-12 * np.sum(np.abs(f * g * h))


@pytest.mark.parametrize("shape", [(32,), (8, 8), (6, 4, 4)], ids=_ids)
def test_lazy_matches_eager(shape):
    fam = ("haar", "db3", "db3")
    eager = interval_tensor(fam, shape)
    lazy = interval_tensor(fam, shape, lazy=True, cache=True)
    N = eager.shape[0]
    for k in (0, N // 3, N - 1):
        assert np.abs((lazy.slice(2, k) - eager.slice(2, k)).toarray()).max() == 0.0
    st = lazy.stats
    assert st["branches"] <= st["branches_registered"]
    assert np.array_equal(lazy.coords, eager.coords)
    assert np.array_equal(lazy.data, eager.data)


def test_continuous_refused():
    with pytest.raises(ValueError, match="continuous.*interval"):
        wt.binding_tensor(("haar", "db3", "db3"), (8,), mode="continuous", boundary="interval")
    # Haar is the same basis either way: continuous is fine.
    wt.binding_tensor(("haar", "haar", "haar"), (8,), mode="continuous", boundary="interval",
                      cache=False)


def test_bad_boundary():
    with pytest.raises(ValueError, match="boundary"):
        wt.binding_tensor(("haar", "db3", "db3"), (8,), boundary="mirror")


# ----------------------------------------------------------------------------- cache
def test_cache_key_and_round_trip(tmp_path):
    fam = ("haar", "db3", "db3")
    params = _cache.entry_params(fam, (8, 8), "nonstandard", 3, "discrete", 1e-3,
                                 boundary="interval")
    assert params["boundary"] == "interval"
    assert "interval" in _cache.entry_name(params)
    # Periodic entries: no boundary key, names as before (old files stay valid).
    old = _cache.entry_params(fam, (8, 8), "nonstandard", 3, "discrete", 1e-3)
    assert "boundary" not in old and _cache.entry_boundary(old) == "periodic"
    # All-Haar on the interval is the periodic entry.
    hh = _cache.entry_params(("haar",) * 3, (8, 8), "nonstandard", 3, "discrete", 1e-3,
                             boundary="interval")
    assert "boundary" not in hh
    a = wt.binding_tensor(fam, (8, 8), boundary="interval", cache_dir=tmp_path)
    assert a.cache_info["status"] == "miss" and "interval" in a.cache_info["path"]
    b = wt.binding_tensor(fam, (8, 8), boundary="interval", cache_dir=tmp_path)
    assert b.cache_info["status"] in ("hit",)
    assert np.array_equal(a.coords, b.coords) and np.array_equal(a.data, b.data)
    c = wt.binding_tensor(fam, (8, 8), cache_dir=tmp_path)      # periodic: another entry
    assert c.cache_info["path"] != a.cache_info["path"]
    assert not np.array_equal(c.todense(), a.todense())
    assert all(r["status"] == "ok" for r in _cache.verify(tmp_path, shipped=False))


def test_shipped_periodic_entries_still_hit(tmp_path):
    T = wt.binding_tensor(("haar", "db3", "db3"), (8, 8), cache_dir=tmp_path)
    assert T.cache_info["location"] == "shipped"


def test_shipped_interval_entry_hits(tmp_path):
    T = wt.binding_tensor(("haar", "db3", "db3"), (6, 8, 8), boundary="interval",
                          cache_dir=tmp_path)
    assert T.cache_info["location"] == "shipped"
    ref = interval_tensor(("haar", "db3", "db3"), (6, 8, 8))
    # Built on another machine, the shipped entry may differ from a fresh build in the last
    # bits (the interval basis is deterministic to round-off, not bit for bit across BLAS
    # kernels): the same entries to 1e-14 of the largest (tests/test_cache.py checks every
    # shipped interval entry through random contractions).
    assert np.array_equal(T.coords, ref.coords)
    np.testing.assert_allclose(T.data, ref.data, rtol=0, atol=1e-14 * np.abs(ref.data).max())
