"""product_integral, contract and block without materialising C (issue 14, item 1).

References are independent: the pixel sum Σ_x f g h (discrete identity, docs/design.md §2.2), the
dense tensor from T.todense() on small grids, and the engine's own listed entries.
"""
import math
import os

import numpy as np
import pytest
import scipy.sparse as sp

import wavetensor as wt
from wavetensor import _tensor

EPS = np.finfo(float).eps


def _signals(rng, fams, shape):
    xs = rng.standard_normal((len(fams),) + tuple(shape))
    return xs, [wt.forward(x, f) for x, f in zip(xs, fams)]


def test_discrete_sym8_coif2_haar_32x32_is_the_pixel_sum(rng):
    fams = ("sym8", "coif2", "haar")
    xs, F = _signals(rng, fams, (32, 32))
    exact = float(np.sum(xs[0] * xs[1] * xs[2]))
    scale = float(np.sum(np.abs(xs[0] * xs[1] * xs[2])))
    got = wt.product_integral(F, fams, (32, 32))          # default memory budget
    assert abs(got - exact) <= 1e-14 * scale


@pytest.mark.parametrize("shape,layout,levels", [((16,), "nonstandard", None),
                                                 ((8, 8), "standard", 2),
                                                 ((6, 4, 4), "nonstandard", None)])
@pytest.mark.parametrize("fams", [("haar", "db3"), ("db2", "sym4", "haar"),
                                  ("db2", "coif1", "haar", "db3")])
def test_discrete_equals_dense_tensor(rng, shape, layout, levels, fams):
    _, F = _signals(rng, fams, shape)
    C = wt.binding_tensor(fams, shape, layout=layout, levels=levels, cache=False).todense()
    F = [wt.forward(wt.inverse(v, f, shape), f, levels=levels, layout=layout)
         for v, f in zip(F, fams)]
    ref = np.einsum(C, list(range(len(fams))), *sum(([v, [a]] for a, v in enumerate(F)), []))
    got = wt.product_integral(F, fams, shape, layout=layout, levels=levels)
    assert abs(got - ref) <= 64 * EPS * np.abs(C).sum() * max(np.abs(v).max() for v in F) ** len(F)


@pytest.mark.parametrize("shape", [(16,), (8, 8), (6, 4, 4)])
@pytest.mark.parametrize("fams", [("db3", "db2", "haar"), ("haar", "haar", "haar"),
                                  ("db2", "db3"), ("db2", "haar", "db2", "coif1")])
def test_continuous_equals_dense_tensor(rng, shape, fams):
    _, F = _signals(rng, fams, shape)
    F[-1][3:] = 0                                   # a sparse factor picks the axis
    T = wt.binding_tensor(fams, shape, mode="continuous", cache=False)
    C = T.todense()
    ref = np.einsum(C, list(range(len(fams))), *sum(([v, [a]] for a, v in enumerate(F)), []))
    bound = np.abs(C).sum() * math.prod(np.abs(v).max() for v in F)
    got = wt.product_integral(F, fams, shape, mode="continuous")
    assert abs(got - ref) <= 256 * EPS * bound
    F[0] = sp.csr_array(F[0][None, :])               # scipy sparse factors
    assert abs(wt.product_integral(F, fams, shape, mode="continuous") - ref) <= 256 * EPS * bound


def test_sparse_and_zero_factors(rng):
    fams = ("haar", "db3", "db3")
    xs, F = _signals(rng, fams, (16, 16))
    exact = float(np.sum(xs[0] * xs[1] * xs[2]))
    for kind in (sp.csr_array, sp.coo_matrix, sp.csc_array):
        S = [kind(F[0][None, :]), F[1], sp.csr_array(F[2][:, None])]
        assert wt.product_integral(S, fams, (16, 16)) == pytest.approx(exact, rel=1e-13)
    assert wt.product_integral([F[0], F[1], np.zeros(256)], fams, (16, 16)) == 0.0
    with pytest.raises(ValueError, match="factor 1 has 255 coefficients"):
        wt.product_integral([F[0], F[1][:-1], F[2]], fams, (16, 16))


def test_interval_discrete_is_the_pixel_sum(rng):
    fams = ("db3", "haar", "sym4")
    xs = rng.standard_normal((3, 16, 16))
    F = [wt.forward(x, f, boundary="interval") for x, f in zip(xs, fams)]
    got = wt.product_integral(F, fams, (16, 16), boundary="interval")
    assert got == pytest.approx(float(np.sum(xs[0] * xs[1] * xs[2])), rel=1e-13)
    with pytest.raises(ValueError, match="continuous"):
        wt.product_integral(F, fams, (16, 16), boundary="interval", mode="continuous")


@pytest.mark.parametrize("shape,levels,mode", [((16, 16), None, "discrete"),
                                               ((16, 16), 2, "continuous"),
                                               ((6, 8, 8), None, "discrete")])
def test_haar_contract_closed_form_equals_engine(rng, shape, levels, mode):
    T = wt.binding_tensor(("haar",) * 3, shape, levels=levels, mode=mode, cache=False)
    assert T._haar_closed_form() is not None
    v = rng.standard_normal(T.shape[0])
    v[rng.random(v.size) < 0.7] = 0
    support = np.flatnonzero(v)
    for axis in range(3):
        got = T.contract(v, axis).toarray()
        coords, data = T._fixed(axis, support, v[support])      # the engine's entries
        rest = [a for a in range(3) if a != axis]
        ref = sp.coo_array((data, tuple(coords[rest])), shape=(T.shape[0],) * 2).toarray()
        np.testing.assert_allclose(got, ref, rtol=0, atol=16 * EPS * np.abs(ref).max())


def test_dense_contract_accumulates(rng):
    T = wt.binding_tensor(("db2", "db3", "haar"), (16, 16), cache=False)
    v = rng.standard_normal(T.shape[0])
    assert T._dense_pays(v.size)
    support = np.arange(v.size)
    for axis in range(3):
        got = T.contract(v, axis).toarray()
        coords, data = T._fixed(axis, support, v)
        rest = [a for a in range(3) if a != axis]
        ref = sp.coo_array((data, tuple(coords[rest])), shape=(T.shape[0],) * 2).toarray()
        np.testing.assert_allclose(got, ref, rtol=0, atol=64 * EPS * np.abs(ref).max())


def test_one_row_block_is_the_slice(rng):
    T = wt.binding_tensor(("db2", "db3", "haar"), (8, 8), cache=False)
    i = 37
    coords, data = T.block([(i, i + 1), None, None])
    S = T.slice(0, i).tocoo()
    ref = sp.coo_array((data, (coords[1], coords[2])), shape=S.shape).toarray()
    np.testing.assert_array_equal(ref, S.toarray())
    assert np.all(coords[0] == i)
    assert np.all(np.diff(coords[1] * T.shape[0] + coords[2]) > 0)   # sorted, unique
    # a general box: the masked full list
    box = [(3, 40), (10, 20), slice(5, 64)]
    c, d = T.block(box)
    C, D = T.coords, T.data
    m = np.ones(D.size, bool)
    for a, (lo, hi) in enumerate([(3, 40), (10, 20), (5, 64)]):
        m &= (C[a] >= lo) & (C[a] < hi)
    np.testing.assert_array_equal(c, C[:, m])
    np.testing.assert_array_equal(d, D[m])


def test_block_refusal_names_the_block():
    T = wt.binding_tensor(("db3", "db3", "haar"), (16, 16), cache=False)
    with _budget(2**22):
        with pytest.raises(wt.MemoryBudgetError, match=r"the block \[0:200, :, :\]"):
            T.block([(0, 200), None, None])
        c, _ = T.block([(5, 6), (0, 3), None])                    # small: fine
        assert np.all(c[0] == 5)


class _budget:
    def __init__(self, nbytes):
        self.nbytes = nbytes

    def __enter__(self):
        wt.set_memory_budget(self.nbytes)

    def __exit__(self, *exc):
        wt.set_memory_budget(None)


def test_repeated_lookup_reused_from_memory(tmp_path):
    fams = ("haar", "db2", "db2")
    T1 = wt.binding_tensor(fams, (16,), cache_dir=tmp_path)
    assert T1.cache_info["status"] == "miss"
    T2 = wt.binding_tensor(fams, (16,), cache_dir=tmp_path)
    assert T2.cache_info["status"] == "hit" and T2.from_memory
    assert T2._table is T1._table
    np.testing.assert_array_equal(T2.data, T1.data)
    # a rewritten file is looked up again, with the cache's usual checks
    path = T1.cache_info["path"]
    with open(path, "r+b") as fh:
        fh.seek(40)
        fh.write(b"\x00garbage\x00")
    st = os.stat(path)
    os.utime(path, ns=(st.st_atime_ns, st.st_mtime_ns + 1000))
    with pytest.warns(wt.CacheWarning):
        T3 = wt.binding_tensor(fams, (16,), cache_dir=tmp_path)
    assert not T3.from_memory
    np.testing.assert_array_equal(T3.data, T1.data)
    # cache=False and lazy tensors are never served from memory
    assert wt.binding_tensor(fams, (16,), cache=False).cache_info["status"] == "off"
    _tensor._MEMO.clear()
