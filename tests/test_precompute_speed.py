"""The precomputation's fast paths (issue 24) against independent references: the C
truncation kernel against a sort-based selection, the Embree occlusion query against
trimesh's first-hit query, bit for bit."""
import numpy as np
import pytest

from wavetensor import forward
from wavetensor.relight._precompute import _truncate_fixed_numpy, truncate_fixed
from wavetensor.relight._relighter import TIE_PRECISION


def _sorted_reference(c, budget):
    """Keep by (rounded magnitude descending, index ascending) with a stable sort: the rule
    of keep_largest spelled out row by row."""
    ind = np.empty((c.shape[0], budget), np.int32)
    val = np.empty((c.shape[0], budget))
    for p, row in enumerate(np.abs(c)):
        peak = row.max()
        key = np.rint(row * (1.0 / TIE_PRECISION / peak)) if peak > 0 else np.zeros_like(row)
        keep = np.sort(np.argsort(-key, kind="stable")[:budget])
        ind[p], val[p] = keep, c[p, keep]
    return ind, val


def _cases():
    rng = np.random.default_rng(7)
    n = 8
    V = (rng.random((40, 6, n, n)) < 0.5).astype(float)
    V[::5] = 0.0                                     # all-zero rows
    V[3] = 1.0                                       # one nonzero coefficient
    return {"haar visibility (ties)": forward(V, "haar", shape=(6, n, n)),
            "db3 of visibility": forward(V, "db3", shape=(6, n, n)),
            "gaussian": rng.standard_normal((30, 384)),
            "small integers (ties)": rng.integers(-3, 4, (30, 97)).astype(float),
            "tiny": rng.standard_normal((9, 64)) * 1e-200}


@pytest.mark.parametrize("name", list(_cases()))
def test_c_truncation_is_the_sorted_selection(name):
    c = _cases()[name]
    N = c.shape[1]
    for budget in (1, 2, 17, N // 3, N - 1):
        ind, val = truncate_fixed(c, budget)
        rind, rval = _sorted_reference(c, budget)
        assert ind.dtype == np.int32 and val.dtype == np.float64
        assert np.array_equal(ind, rind), (name, budget)
        assert np.array_equal(val, rval), (name, budget)
        nind, nval = _truncate_fixed_numpy(c, budget)
        assert np.array_equal(ind, nind) and np.array_equal(val, nval)


def test_c_truncation_refuses_bad_input():
    from wavetensor._ext._fixed_ext import keep_largest_rows

    c = np.random.default_rng(0).standard_normal((4, 16))
    c[2, 5] = np.nan
    with pytest.raises(ValueError, match="NaN"):
        truncate_fixed(c, 3)
    c[2, 5] = np.inf
    with pytest.raises(ValueError, match="NaN or infinite"):
        truncate_fixed(c, 3)
    ok = np.ones((4, 16))
    with pytest.raises(ValueError, match="between 1 and the row length"):
        keep_largest_rows(ok, np.empty((4, 17), np.int32), np.empty((4, 17)))
    with pytest.raises(ValueError, match="must both be"):
        keep_largest_rows(ok, np.empty((4, 3), np.int32), np.empty((3, 3)))


def test_occlusion_query_is_trimesh_first_hit():
    pytest.importorskip("embreex")
    from wavetensor.relight import _visibility
    from wavetensor.relight._scene import load_scene

    scene = load_scene("knot", size=12)
    isect = _visibility.make_intersector(scene.to_trimesh())
    assert _visibility._occluded(isect) is not None
    idx = np.arange(0, scene.n_vertices, 3)
    fast = _visibility.visibility(scene, 8, vertices=idx, progress=False, intersector=isect,
                                  chunk_rays=5000)
    keep = _visibility._occluded
    try:
        _visibility._occluded = lambda isect: None      # trimesh's intersects_any
        slow = _visibility.visibility(scene, 8, vertices=idx, progress=False,
                                      intersector=isect, chunk_rays=5000)
    finally:
        _visibility._occluded = keep
    assert fast.dtype == np.uint8 and 0 < fast.mean() < 1
    assert np.array_equal(fast, slow)


def test_fixed_width_bilinear_is_the_csr_kernel_and_the_dense_sum():
    """The store's rows relit as read (int32 / float32, zero padding) give the CSR kernel's
    result bit for bit, and the dense sum sum_ij V_i M_c[i, j] T_j to round-off."""
    import scipy.sparse as sp

    from wavetensor.relight._relighter import ChannelMatrix, bilinear_channels
    from wavetensor.relight._run_store import _chunk_rows, _fixed_bilinear

    rng = np.random.default_rng(11)
    P, N, K, C = 37, 60, 9, 3
    ind = np.sort(np.stack([rng.choice(N, K, replace=False) for _ in range(2 * P)]), axis=1)
    val = rng.standard_normal((2 * P, K)).astype(np.float32)
    val[rng.random(val.shape) < 0.2] = 0.0           # padding / zeros anywhere in a row
    ind[val == 0] = 0                                # padding as index 0, value 0
    ind = ind.astype(np.int32)
    vi, ti = ind[:P].copy(), ind[P:].copy()
    vv, tv = val[:P].copy(), val[P:].copy()
    Md = sp.random(N, N, density=0.3, random_state=3, format="csr")
    data = rng.standard_normal((Md.nnz, C))
    M = ChannelMatrix(Md.indptr, Md.indices, data, N)
    got = _fixed_bilinear((vi, vv), (ti, tv), M)
    ref = bilinear_channels(_chunk_rows(vi, vv), _chunk_rows(ti, tv), M, orientation="V")
    assert np.array_equal(got, ref)
    dense_V = np.zeros((P, N))
    dense_T = np.zeros((P, N))
    np.add.at(dense_V, (np.arange(P)[:, None].repeat(K, 1), vi), vv.astype(float))
    np.add.at(dense_T, (np.arange(P)[:, None].repeat(K, 1), ti), tv.astype(float))
    for c in range(C):
        Mc = sp.csr_array((data[:, c], Md.indices, Md.indptr), shape=(N, N)).toarray()
        np.testing.assert_allclose(got[:, c], np.einsum("pi,ij,pj->p", dense_V, Mc, dense_T),
                                   rtol=1e-12, atol=1e-12)
    bad = vi.copy()
    bad[4, -1] = N                                   # an index outside the basis
    vv2 = vv.copy()
    vv2[4, -1] = 1.0
    with pytest.raises(ValueError, match="inconsistent block"):
        _fixed_bilinear((bad, vv2), (ti, tv), M)


@pytest.mark.parametrize("codec", ["zstd", "none"])
def test_codecs_store_the_same_rows(tmp_path, codec):
    """Every codec stores the same rows (same markers, same store digest) as the default,
    records itself in the settings, and a rerun with another codec is refused."""
    pytest.importorskip("zarr")
    pytest.importorskip("trimesh")
    import json
    import os

    from wavetensor.relight import open_store, precompute_store
    from wavetensor.relight._store import DEFAULT_CODEC

    kw = dict(scene="knot", size=6, n=4, families=[["haar", "haar", "haar"]], v_budget=8,
              t_budget=8, chunk=40, workers=0, progress=False)
    a = precompute_store(str(tmp_path / "default"), **kw)
    b = precompute_store(str(tmp_path / codec), codec=codec, **kw)
    assert a["codec"] == DEFAULT_CODEC and b["codec"] == codec
    assert a["digest"] == b["digest"]
    sa, sb = open_store(a["store"]), open_store(b["store"])
    assert sb.settings["codec"] == codec and sb.verify() == sa.n_chunks
    assert sa.n_vertices % sa.chunk                   # a partial last chunk too
    for i in range(sa.n_chunks):
        ra, rb = sa.read_chunk(i, "haar", "haar"), sb.read_chunk(i, "haar", "haar")
        for x, y in zip(ra[2] + ra[3], rb[2] + rb[3]):
            assert np.array_equal(x, y)
        s, e = sa.chunk_range(i)
        for st in (sa, sb):                           # the direct read is zarr's read
            for name in st._names():
                direct = st._read_rows(name, i, s, e)
                assert st._direct[name] is not None
                assert np.array_equal(direct, st._array_of(name)[s:e])
                assert direct.dtype == st._array_of(name).dtype
    with open(os.path.join(b["store"], "V", "haar", "values", "zarr.json")) as fh:
        meta = json.load(fh)
    names = [c["name"] for c in meta["codecs"]]
    assert names == {"zstd": ["bytes", "zstd"], "none": ["bytes"]}.get(codec, names)
    with pytest.raises(ValueError, match=f"codec: '{DEFAULT_CODEC}' here, '{codec}' in the"):
        precompute_store(b["store"], **kw)
    with pytest.raises(ValueError, match="codec 'gzip': use one of"):
        precompute_store(str(tmp_path / "x"), codec="gzip", **kw)
