"""Boundary-adapted ("interval") wavelets: wavetensor/_interval.py and boundary="interval".

References used here, all independent of the C step kernels:
* orthogonality of every step matrix (its dense form), and of the assembled basis;
* Haar on the interval *is* periodized Haar (the periodized C kernel, itself checked against
  PyWavelets in test_transforms.py): pins the coefficient order of every layout;
* interior rows are the family's own filters, bit for bit;
* vanishing moments: the detail coefficients of sampled polynomials of degree < p vanish at
  every level long enough to hold interior rows (the point of the construction);
* a dense numpy re-implementation of the multilevel transform from the step matrices.
Tolerances: the steps are built in float64 and are orthogonal to a few ulps; a multilevel
transform of n values then carries ~ log2(n) · sqrt(n) · eps, bounded here by 1e-13 (float64)
and 1e-6 (float32, eps = 6e-8).
"""
import concurrent.futures as cf

import numpy as np
import pytest

import wavetensor as wt
from wavetensor._interval import interval_steps

FAMILIES = ["haar", "db2", "db3", "db4", "sym5", "coif1", "coif2", "db10", "coif5"]


def _dense_steps(family, n, levels):
    return [s.dense() for s in interval_steps(family, n, levels)]


@pytest.mark.parametrize("family", FAMILIES)
@pytest.mark.parametrize("n", [2, 4, 8, 16, 64, 256])
def test_every_step_is_orthogonal(family, n):
    J = n.bit_length() - 1
    for S in _dense_steps(family, n, J):
        assert np.abs(S @ S.T - np.eye(S.shape[0])).max() < 1e-13


@pytest.mark.parametrize("family", ["db2", "db3", "sym5", "coif5"])
def test_large_grids_stay_local(family):
    # every row is local: the nonzeros per row stay a small multiple of the filter length
    F = wt.get_family(family).filter_length
    for step in interval_steps(family, 1024, 10):
        assert len(step.vals) <= 3 * F * step.m


@pytest.mark.parametrize("shape", [(32,), (16, 16), (6, 8, 8)])
@pytest.mark.parametrize("layout", ["nonstandard", "standard"])
@pytest.mark.parametrize("levels", [None, 0, 1, 2])
def test_haar_on_the_interval_is_periodized_haar(shape, layout, levels):
    if len(shape) == 1 and layout == "standard":
        pytest.skip("1-D has one layout")
    x = np.random.default_rng(3).standard_normal((2,) + shape)
    a = wt.forward(x, "haar", shape=shape, layout=layout, levels=levels)
    b = wt.forward(x, "haar", shape=shape, layout=layout, levels=levels, boundary="interval")
    assert np.array_equal(a, b)


@pytest.mark.parametrize("family", ["db2", "db3", "sym5", "db10"])
def test_interior_rows_are_the_family_filters(family):
    fam = wt.get_family(family)
    lo_r, hi_r = fam.dec_lo[::-1], fam.dec_hi[::-1]
    F = fam.filter_length
    step = interval_steps(family, 256, 1)[0]
    S = step.dense()
    half = step.m // 2
    nl, nr = step.n_boundary
    interior = S[nl:half - nr]
    assert nl == nr == fam.vanishing_moments            # one per polynomial and end
    assert len(interior) == half - 2 * fam.vanishing_moments
    for row in interior:
        nz = np.flatnonzero(row)
        assert nz.size == F and nz[0] % 2 == 0
        assert np.array_equal(row[nz[0]:nz[0] + F], lo_r)
    # and the interior wavelets are the high-pass filter at the same positions
    wav = S[half:]
    hits = sum(np.array_equal(r[np.flatnonzero(r)[0]:np.flatnonzero(r)[0] + F], hi_r)
               for r in wav if np.count_nonzero(r) == F)
    assert hits >= half - 4 * F


@pytest.mark.parametrize("family", ["db2", "db3", "db4", "sym5", "sym10", "coif1", "coif2", "coif5", "db10"])
def test_vanishing_moments_at_the_boundaries(family):
    """Sampled polynomials of degree < p have no detail coefficients on levels where the
    interval holds interior rows (m >= 4p + F); periodized wavelets do (the wrap jump)."""
    fam = wt.get_family(family)
    p, F = fam.vanishing_moments, fam.filter_length
    n = 256
    x = (np.arange(n) + 0.5) / n
    polys = np.stack([x ** d for d in range(p)])
    J = n.bit_length() - 1
    c = wt.forward(polys, family, shape=(n,), boundary="interval")
    per = wt.forward(polys, family, shape=(n,))
    scale = np.abs(c).max()
    m = n
    for _level in range(J):
        if m < 4 * p + F:
            break
        detail = slice(m // 2, m)
        assert np.abs(c[:, detail]).max() < 1e-10 * scale, m
        m //= 2
    if p > 1:   # x itself is not periodic: the periodized transform sees a jump
        assert np.abs(per[1, n // 2:]).max() > 1e-3


def _reference_interval(x, family, shape, levels, layout):
    """Dense numpy multilevel transform from the step matrices (no C kernel)."""
    n = shape[-1]
    steps = _dense_steps(family, n, levels)
    W1 = np.eye(n)
    m = n
    for S in steps:                       # 1-D analysis matrix in Mallat order
        E = np.eye(n)
        E[:m, :m] = S
        W1 = E @ W1
        m //= 2
    if len(shape) == 1:
        return x @ W1.T
    faces = x.reshape(-1, n, n)
    if layout == "standard":
        out = np.einsum("ai,fij,bj->fab", W1, faces, W1)
        return out.reshape(x.shape[: x.ndim - len(shape)] + (-1,))
    A = faces.copy()
    m = n
    for S in steps:
        A[:, :m, :m] = np.einsum("ai,fij,bj->fab", S, A[:, :m, :m], S)
        m //= 2
    from wavetensor._transforms import _mallat_order
    return A.reshape(len(A), -1)[:, _mallat_order(n, levels)].reshape(
        x.shape[: x.ndim - len(shape)] + (-1,))


@pytest.mark.parametrize("family", ["db3", "sym5", "coif2"])
@pytest.mark.parametrize("shape, layout", [((64,), "nonstandard"), ((16, 16), "nonstandard"),
                                           ((16, 16), "standard"), ((6, 8, 8), "nonstandard")])
@pytest.mark.parametrize("levels", [None, 1, 3])
def test_forward_inverse_match_the_dense_reference(family, shape, layout, levels):
    J = shape[-1].bit_length() - 1
    lev = J if levels is None else min(levels, J)
    x = np.random.default_rng(5).standard_normal((3,) + shape)
    c = wt.forward(x, family, shape=shape, levels=lev, layout=layout, boundary="interval")
    ref = _reference_interval(x, family, shape, lev, layout)
    assert np.abs(c - ref).max() < 1e-13 * np.abs(x).max() * 10
    back = wt.inverse(c, family, shape=shape, levels=lev, layout=layout, boundary="interval")
    assert np.abs(back - x).max() < 1e-13 * 10
    c32 = wt.forward(x.astype(np.float32), family, shape=shape, levels=lev, layout=layout,
                     boundary="interval")
    assert c32.dtype == np.float32 and np.abs(c32 - c).max() < 1e-6 * np.abs(c).max()


@pytest.mark.parametrize("shape", [(32,), (8, 8), (6, 4, 4)])
def test_basis_matrix_is_orthogonal(shape):
    W = wt.basis_matrix("db3", shape, boundary="interval")
    assert np.abs(W @ W.T - np.eye(W.shape[0])).max() < 1e-13
    x = np.random.default_rng(0).standard_normal(shape)
    assert np.allclose(W @ x.ravel(), wt.forward(x, "db3", boundary="interval"), atol=1e-13)


def test_smooth_non_periodic_signals_compress_better_on_the_interval():
    """What the boundary adaptation is for: a smooth signal that is not periodic keeps its
    fast coefficient decay (periodized D6 pays for the wrap jump)."""
    n = 256
    x = np.exp(np.linspace(0.0, 2.0, n)) + np.sin(np.linspace(0.0, 3.0, n))
    errs = {}
    for boundary in ("periodic", "interval"):
        c = wt.forward(x, "db3", boundary=boundary)
        keep = np.argsort(-np.abs(c))[:12]
        ck = np.zeros_like(c)
        ck[keep] = c[keep]
        errs[boundary] = np.linalg.norm(wt.inverse(ck, "db3", shape=(n,), boundary=boundary)
                                        - x) / np.linalg.norm(x)
    assert errs["interval"] < 1e-3 < errs["periodic"]
    assert errs["interval"] * 30 < errs["periodic"]


def test_threads_give_the_same_result():
    rng = np.random.default_rng(9)
    xs = [rng.standard_normal((6, 32, 32)) for _ in range(8)]
    want = [wt.forward(x, "sym5", boundary="interval") for x in xs]
    with cf.ThreadPoolExecutor(4) as pool:
        got = list(pool.map(lambda x: wt.forward(x, "sym5", boundary="interval"), xs))
    for a, b in zip(want, got):
        assert np.array_equal(a, b)


@pytest.mark.parametrize("kwargs, message", [
    ({"boundary": "symmetric"}, "boundary='symmetric'"),
    ({"boundary": None}, "use 'periodic'"),
])
def test_bad_boundary(kwargs, message):
    with pytest.raises(ValueError, match=message):
        wt.forward(np.zeros(8), "db3", **kwargs)
    with pytest.raises(ValueError, match=message):
        wt.inverse(np.zeros(8), "db3", shape=(8,), **kwargs)


def test_interval_inputs_are_validated_like_periodic_ones():
    with pytest.raises(ValueError, match="power of two"):
        wt.forward(np.zeros(12), "db3", boundary="interval")
    with pytest.raises(ValueError, match="NaN or Inf"):
        wt.forward(np.full(8, np.nan), "db3", boundary="interval")
    with pytest.raises(ValueError, match="levels"):
        wt.forward(np.zeros(8), "db3", levels=4, boundary="interval")
