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
    from wavetensor._ext._select_ext import keep_largest_rows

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
