"""Continuous binding coefficients (docs/design.md §2.3): connection coefficients, exact integrals, and
the sampled-quadrature comparator.

Independent references used here:

* the two-term connection coefficients Λ2(l) = ∫ φ_b(x) φ_c(x − l) dx (and small three-term
  ones) solved directly as the null vector of the two-scale system (A − I) Λ = 0, Σ Λ = 1 —
  a dense linear solve, not the engine's fixed-point iteration;
* the Haar identity continuous = n^{D(d/2 − 1)} × discrete (D = grid dimension, d = order);
* sampled quadrature (``wt.quadrature_tensor``, ``quadrature_connection``), which must converge
  to the exact values as the oversampling grows.
"""
from __future__ import annotations

import itertools

import numpy as np
import pytest

import wavetensor as wt
from wavetensor._connection import connection_coefficients
from wavetensor._quadrature import quadrature_connection


# ----------------------------------------------------------------------------- references
def h_of(family):
    """Two-scale coefficients: φ(x) = √2 Σ_k h_k φ(2x − k)."""
    return np.asarray(wt.get_family(family).dec_lo[::-1], dtype=np.float64)


def solve_connection(families):
    """Λ(l_1..l_{d−1}) from the two-scale system by a dense least-squares solve.

    Λ(l) = 2^{d/2−1} Σ_{k_0..k_{d−1}} Π_q h^q_{k_q} Λ(2l_1 + k_1 − k_0, …), Σ Λ = 1; the
    array layout matches ``connection_coefficients`` (l_q = lows[q−1] + index).
    """
    hs = [h_of(f) for f in families]
    d = len(hs)
    L0 = hs[0].size - 1
    lows = [-(h.size - 1) for h in hs[1:]]
    shape = tuple(L0 - lo + 1 for lo in lows)
    size = int(np.prod(shape))
    A = np.zeros((size, size))
    K = np.array(list(itertools.product(*[range(h.size) for h in hs])))     # (P, d)
    weights = 2.0 ** (d / 2 - 1) * np.prod([hs[q][K[:, q]] for q in range(d)], axis=0)
    for flat, idx in enumerate(np.ndindex(*shape)):
        pos = [2 * (lows[q - 1] + idx[q - 1]) + K[:, q] - K[:, 0] - lows[q - 1]
               for q in range(1, d)]
        ok = np.all([(p >= 0) & (p < s) for p, s in zip(pos, shape)], axis=0)
        cols = np.ravel_multi_index([p[ok] for p in pos], shape)
        np.add.at(A[flat], cols, weights[ok])
    M = np.vstack([A - np.eye(size), np.ones((1, size))])
    rhs = np.zeros(size + 1)
    rhs[-1] = 1.0
    lam = np.linalg.lstsq(M, rhs, rcond=None)[0]
    return lam.reshape(shape), tuple(lows)


def moment(family):
    """μ = ∫ x φ(x) dx = Σ_k k h_k / √2."""
    h = h_of(family)
    return float(np.dot(np.arange(h.size), h) / np.sqrt(2.0))


def periodic_gram(fb, fc, n):
    """G[p, p'] = ∫ φ^per_{J,p,b} φ^per_{J,p',c} = Σ_wraps Λ2^{bc}(p' − p + w n)."""
    lam, (low,) = solve_connection((fb, fc))
    G = np.zeros((n, n))
    for i, val in enumerate(lam):
        l = low + i
        for p in range(n):
            G[p, (p + l) % n] += val
    return G


def change_of_basis(fb, fc, grid, layout="nonstandard"):
    """∫ Ψ^b_j Ψ^c_k for the continuous periodized bases on the grid (1-D or 2-D)."""
    n = grid[-1]
    G = periodic_gram(fb, fc, n)
    if len(grid) == 2:
        G = np.kron(G, G)
    Wb = wt.basis_matrix(fb, grid, layout=layout)
    Wc = wt.basis_matrix(fc, grid, layout=layout)
    return Wb @ G @ Wc.T


# ----------------------------------------------------------------------------- Haar
HAAR_GRIDS = [((16,), "nonstandard"), ((8, 8), "nonstandard"), ((8, 8), "standard"),
              ((6, 4, 4), "nonstandard"), ((6, 4, 4), "standard")]


def _dim(grid):
    return 1 if len(grid) == 1 else 2


@pytest.mark.parametrize("grid,layout", HAAR_GRIDS, ids=lambda v: str(v))
def test_haar_continuous_is_scaled_discrete_order3(grid, layout):
    fam = ("haar",) * 3
    disc = wt.binding_tensor(fam, grid, layout=layout)
    cont = wt.binding_tensor(fam, grid, layout=layout, mode="continuous")
    n = grid[-1]
    scale = float(n) ** (_dim(grid) / 2)                # n^{D/2}
    np.testing.assert_array_equal(cont.coords, disc.coords)
    np.testing.assert_allclose(cont.data, scale * disc.data, rtol=1e-13, atol=1e-13)


@pytest.mark.parametrize("order", [
    2, 4,
])
@pytest.mark.parametrize("grid", [(16,), (4, 4)], ids=str)
def test_haar_continuous_is_scaled_discrete_orders_2_4(order, grid):
    """Pixel value = continuous value × n^{-D/2}, so an order-d product scales by
    n^{D(d/2 − 1)}: 1 for double products (both are the identity), n^D for quadruple ones."""
    fam = ("haar",) * order
    disc = wt.binding_tensor(fam, grid).todense()
    cont = wt.binding_tensor(fam, grid, mode="continuous").todense()
    scale = float(grid[-1]) ** (_dim(grid) * (order / 2 - 1))
    np.testing.assert_allclose(cont, scale * disc, rtol=0, atol=1e-12)


# ----------------------------------------------------------------------------- C[0]
@pytest.mark.parametrize("grid,layout", [((16,), "nonstandard"), ((8, 8), "nonstandard"),
                                         ((8, 8), "standard")], ids=lambda v: str(v))
@pytest.mark.parametrize("fam", [("db2", "db3", "db3"), ("coif1", "sym5", "sym5"),
                                 ("haar", "coif5", "coif5"), ("sym5", "haar", "haar")],
                         ids="-".join)
def test_constant_slice_is_identity_for_equal_families(fam, grid, layout):
    """Ψ_0 (full depth) is the constant 1 for every family, so C[0] = ∫ Ψ^b_j Ψ^c_k = δ_jk."""
    W = wt.basis_matrix(fam[0], grid, layout=layout)
    np.testing.assert_allclose(W[0], 1.0 / np.sqrt(W.shape[0]), rtol=0, atol=1e-14)
    T = wt.binding_tensor(fam, grid, layout=layout, mode="continuous")
    S = T.slice(0, 0).toarray()
    np.testing.assert_allclose(S, np.eye(W.shape[0]), rtol=0, atol=1e-12)


@pytest.mark.parametrize("grid,layout", [((16,), "nonstandard"), ((8, 8), "nonstandard"),
                                         ((8, 8), "standard")], ids=lambda v: str(v))
@pytest.mark.parametrize("fam", [("db2", "haar", "db3"), ("coif5", "sym5", "haar"),
                                 ("haar", "db2", "coif1")], ids="-".join)
def test_constant_slice_is_change_of_basis_for_mixed_families(fam, grid, layout):
    """C[0] = ∫ Ψ^b_j Ψ^c_k = W_b G W_c^T with G the periodized two-term connection
    coefficients.  The two bases span different spaces V_J^b ≠ V_J^c, so this matrix is a
    contraction (singular values = cosines of the principal angles, ≤ 1), not orthogonal."""
    T = wt.binding_tensor(fam, grid, layout=layout, mode="continuous")
    S = T.slice(0, 0).toarray()
    B = change_of_basis(fam[1], fam[2], grid, layout)
    np.testing.assert_allclose(S, B, rtol=0, atol=1e-12)
    sv = np.linalg.svd(B, compute_uv=False)
    assert sv.max() <= 1 + 1e-12
    assert sv.min() < 0.99                       # genuinely not orthogonal
    # Row 0 and column 0 are the constant function in both bases: ∫ 1·1 = 1, ∫ 1·ψ = 0.
    np.testing.assert_allclose(B[0], np.eye(B.shape[0])[0], atol=1e-12)
    np.testing.assert_allclose(B[:, 0], np.eye(B.shape[0])[0], atol=1e-12)


def test_continuous_double_product_is_change_of_basis():
    T = wt.binding_tensor(("db2", "db3"), (16,), mode="continuous")
    np.testing.assert_allclose(T.todense(), change_of_basis("db2", "db3", (16,)), atol=1e-12)


# ----------------------------------------------------------------------------- Λ
SMALL_TRIPLES = [("haar", "haar", "haar"), ("db2", "db2", "db2"), ("db3", "db2", "haar"),
                 ("coif1", "db3", "db2"), ("db2", "coif1", "sym5"), ("haar", "db3", "db3")]
ALL6 = ("haar", "db2", "db3", "coif1", "sym5", "coif5")


@pytest.mark.parametrize("fam", SMALL_TRIPLES, ids="-".join)
def test_three_term_lambda_against_direct_solve(fam):
    lam, lows, residual = connection_coefficients(fam)
    ref, ref_lows = solve_connection(fam)
    assert tuple(lows) == ref_lows
    np.testing.assert_allclose(lam, ref, rtol=0, atol=1e-13)
    assert residual <= 1e-13


@pytest.mark.parametrize("pair", list(itertools.product(ALL6, repeat=2)), ids="-".join)
def test_two_term_lambda(pair):
    lam, (low,), _ = connection_coefficients(pair)
    ref, (ref_low,) = solve_connection(pair)
    assert low == ref_low
    np.testing.assert_allclose(lam, ref, rtol=0, atol=1e-13)
    assert abs(lam.sum() - 1) < 1e-14
    if pair[0] == pair[1]:                       # orthonormal translates: Λ2 = δ
        delta = np.zeros_like(lam)
        delta[-low] = 1.0
        np.testing.assert_allclose(lam, delta, rtol=0, atol=1e-13)


@pytest.mark.parametrize("fam", [("db3", "db2", "coif1"), ("coif5", "sym5", "haar"),
                                 ("sym5", "db2", "db2"), ("haar", "coif1", "coif5")],
                         ids="-".join)
def test_lambda_moment_identities(fam):
    lam, (lo1, lo2), _ = connection_coefficients(fam)
    L1 = lo1 + np.arange(lam.shape[0])
    L2 = lo2 + np.arange(lam.shape[1])
    assert abs(lam.sum() - 1) < 1e-14                                   # Σ φ(x − l) = 1
    # Σ_l Λ(l, m) = ∫ φ_0 φ_2(x − m) and Σ_m Λ(l, m) = ∫ φ_0 φ_1(x − l).
    # Both sides live on the same offsets (lows −(L_q − 1), highs L_0 − 1).
    for axis, other, offsets in ((0, (fam[0], fam[2]), L2), (1, (fam[0], fam[1]), L1)):
        ref, (low,) = solve_connection(other)
        assert low == offsets[0] and ref.size == offsets.size
        np.testing.assert_allclose(lam.sum(axis=axis), ref, rtol=0, atol=1e-13)
    # First moment: Σ_l (l + μ_1) φ_1(x − l) = x when ψ_1 has >= 2 vanishing moments, so
    # Σ_{l,m} (l + μ_1) Λ(l, m) = ∫ x φ_0(x) dx = μ_0.
    if wt.get_family(fam[1]).vanishing_moments >= 2:
        first = float(np.sum((L1[:, None] + moment(fam[1])) * lam))
        assert abs(first - moment(fam[0])) < 1e-12


@pytest.mark.parametrize("fam", [("db3", "db2", "coif1"), ("haar", "sym5", "db2")],
                         ids="-".join)
def test_lambda_permutation_symmetry(fam):
    a, b, c = fam
    lam, (lb, lc), _ = connection_coefficients((a, b, c))

    def at(arr, lows, l, m):
        i, j = l - lows[0], m - lows[1]
        if 0 <= i < arr.shape[0] and 0 <= j < arr.shape[1]:
            return arr[i, j]
        return 0.0
    swap, sl, _ = connection_coefficients((a, c, b))
    first, fl, _ = connection_coefficients((b, a, c))
    for i, j in np.ndindex(*lam.shape):
        l, m = lb + i, lc + j
        assert abs(lam[i, j] - at(swap, sl, m, l)) < 1e-14              # Λ^acb(m, l)
        assert abs(lam[i, j] - at(first, fl, -l, m - l)) < 1e-13        # Λ^bac(−l, m − l)


@pytest.mark.parametrize("fam", [("db2", "db2", "db2"), ("db3", "db2", "haar"),
                                 ("coif5", "sym5", "haar"), ("db2", "coif1", "sym5"),
                                 ("db3", "db2")], ids="-".join)
def test_lambda_against_quadrature(fam):
    lam, lows, _ = connection_coefficients(fam)
    errs = []
    for q in (4, 16, 64, 256):
        approx, qlows = quadrature_connection(fam, q)
        assert qlows == tuple(lows) and approx.shape == lam.shape
        errs.append(float(np.abs(approx - lam).max()))
    assert all(b < a for a, b in zip(errs, errs[1:])), errs
    assert errs[-1] < errs[0] / 10
    assert errs[-1] < 0.05


@pytest.mark.parametrize("family", ["db3", "sym5"])
def test_quadrature_of_equal_pairs_is_exact(family):
    """Two factors of one family: the cascaded coefficients are in one orthonormal basis, so
    the sum is an exact inner product (Parseval) at every oversampling."""
    for q in (1, 8):
        lam, (low,) = quadrature_connection((family, family), q)
        delta = np.zeros_like(lam)
        delta[-low] = 1.0
        np.testing.assert_allclose(lam, delta, rtol=0, atol=1e-14)
    np.testing.assert_allclose(wt.quadrature_tensor((family, family), (8,), 4), np.eye(8),
                               rtol=0, atol=1e-13)


def test_quadrature_connection_haar_is_exact():
    lam, _, _ = connection_coefficients(("haar", "haar", "haar"))
    for q in (1, 2, 32):
        approx, _ = quadrature_connection(("haar", "haar", "haar"), q)
        np.testing.assert_allclose(approx, lam, rtol=0, atol=1e-15)


# ----------------------------------------------------------------------------- quadrature
def _slope(qs, errs):
    return -np.polyfit(np.log(qs), np.log(errs), 1)[0]


@pytest.mark.parametrize("fam", [("db2", "db2", "db2"), ("db3", "db3", "db3"),
                                 ("haar", "db3", "db2"), ("coif5", "sym5", "haar")],
                         ids="-".join)
def test_continuous_tensor_against_quadrature_1d(fam):
    exact = wt.binding_tensor(fam, (8,), mode="continuous").todense()
    qs = [8, 16, 32, 64, 128]
    errs = [float(np.abs(wt.quadrature_tensor(fam, (8,), q) - exact).max()) for q in qs]
    assert all(b < a for a, b in zip(errs, errs[1:])), errs
    order = _slope(qs[-3:], errs[-3:])
    if len(set(fam)) == 1:
        assert order > 1.8, (order, errs)          # equal families: second order or better
    else:
        assert 0.8 < order < 1.3, (order, errs)    # mixed families: first order


@pytest.mark.parametrize("layout", ["nonstandard", "standard"])
@pytest.mark.parametrize("fam", [("db2", "db2", "db2"), ("haar", "db3", "db2")], ids="-".join)
def test_continuous_tensor_against_quadrature_2d(fam, layout):
    exact = wt.binding_tensor(fam, (4, 4), layout=layout, mode="continuous").todense()
    errs = [float(np.abs(wt.quadrature_tensor(fam, (4, 4), q, layout=layout) - exact).max())
            for q in (4, 8, 16)]
    assert all(b < a for a, b in zip(errs, errs[1:])), errs


@pytest.mark.parametrize("grid,layout", [((8,), "nonstandard"), ((4, 4), "nonstandard"),
                                         ((4, 4), "standard")], ids=lambda v: str(v))
def test_quadrature_haar_is_exact_and_q1_is_scaled_discrete(grid, layout):
    fam = ("haar", "haar", "haar")
    exact = wt.binding_tensor(fam, grid, layout=layout, mode="continuous").todense()
    for q in (1, 4):
        np.testing.assert_allclose(wt.quadrature_tensor(fam, grid, q, layout=layout), exact,
                                   rtol=0, atol=1e-13)
    mix = ("db3", "coif1", "haar", "db2")
    for d in (2, 3, 4):
        disc = wt.binding_tensor(mix[:d], grid, layout=layout).todense()
        q1 = wt.quadrature_tensor(mix[:d], grid, 1, layout=layout)
        scale = float(grid[-1]) ** (_dim(grid) * (d / 2 - 1))
        np.testing.assert_allclose(q1, scale * disc, rtol=0, atol=1e-12)


def test_quadrature_levels_and_public_name():
    assert "quadrature_tensor" in wt.__all__ and wt.quadrature_tensor is not None
    fam = ("db2", "db3", "db3")
    exact = wt.binding_tensor(fam, (8,), levels=1, mode="continuous").todense()
    err16 = np.abs(wt.quadrature_tensor(fam, (8,), 16, levels=1) - exact).max()
    err64 = np.abs(wt.quadrature_tensor(fam, (8,), 64, levels=1) - exact).max()
    assert err64 < err16 < 0.1


@pytest.mark.parametrize("args,kwargs,exc,match", [
    ((("haar", "db2", "db2"), (256, 256), 2), {}, ValueError, "continuous"),
    ((("haar", "db2", "db2"), (8,), 2), {"max_entries": 100}, ValueError, "max_entries"),
    ((("haar", "db2", "db2"), (6, 4, 4), 2), {}, ValueError, "cube"),
    ((("haar", "db2", "db2"), (8,), 3), {}, ValueError, "power of two"),
    ((("haar", "db2", "db2"), (8,), 0), {}, ValueError, "power of two"),
    ((("haar", "db2", "db2"), (8,), 2.0), {}, TypeError, "integer"),
    ((("haar",), (8,), 2), {}, ValueError, "at least 2"),
    (("haar", (8,), 2), {}, TypeError, "sequence"),
    ((("haar", "nosuch", "db2"), (8,), 2), {}, ValueError, "unknown"),
    ((("haar", "db2", "db2"), (12,), 2), {}, ValueError, "power of two"),
    ((("haar", "db2", "db2"), (8,), 2), {"levels": 4}, ValueError, "levels"),
    ((("haar", "db2", "db2"), (4, 4), 2), {"layout": "x"}, ValueError, "layout"),
])
def test_quadrature_errors(args, kwargs, exc, match):
    with pytest.raises(exc, match=match):
        wt.quadrature_tensor(*args, **kwargs)


def test_quadrature_connection_errors():
    with pytest.raises(ValueError, match="power of two"):
        quadrature_connection(("db2", "db2"), 6)
    with pytest.raises(ValueError, match="at least 2"):
        quadrature_connection(("db2",), 4)
