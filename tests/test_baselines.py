"""The baselines beside the triple products (issue 22): double product, SH, stored pixel sum.

References, all independent of the code under test:

* the pixel sum ``sum_x V T L`` by ``numpy.einsum`` (the ground truth of docs/design.md §6);
* the basis matrices of ``wavetensor.basis_matrix`` (dense rows, not the fast transforms) and
  a stable argsort for the truncation;
* closed-form real harmonics of degree <= 2 (Cartesian polynomials), and each SH library
  against the others; ``sympy.physics.wigner.real_gaunt`` for the Gaunt coefficients;
* the dω-weighted least-squares projection by ``numpy.linalg.lstsq``;
* block sums by explicit reshapes and the solid angles of ``cube_solid_angles``.

Tolerances: identities that hold exactly in arithmetic are checked to 1e-10 relative (the
float64 round-off of sums over <= 6 * 16^2 terms is below 1e-13); the SH quadrature defect is a
midpoint rule of second order in the pixel size, checked by its ratio between n and 2n.
"""
from __future__ import annotations

import math

import numpy as np
import pytest

import wavetensor as wt
from wavetensor.relight import _envmap as E
from wavetensor.relight.baselines import (
    DoubleRelighter,
    SHRelighter,
    StoredPixelRelighter,
    cube_sh_basis,
    real_sh,
    sh_count,
    sh_degree_for,
    sh_gaunt,
    sh_gram,
    sh_index,
)

BASES = ("haar", "db3", "db3:interval", "db2:interval")


def _random(rng, P=5, n=8):
    V = (rng.random((P, 6, n, n)) > 0.4).astype(np.float64)
    T = rng.random((P, 6, n, n)) * E.cube_solid_angles(n)
    L = rng.random((6, n, n, 3))
    return V, T, L


def _truth(VT, L):
    return np.einsum("pfyx,fyxc->pc", VT, L)


def _rel(a, b):
    return float(np.abs(a - b).max() / np.abs(b).max())


# --------------------------------------------------------------------------------------------
# double product
# --------------------------------------------------------------------------------------------
@pytest.mark.parametrize("basis", BASES)
def test_double_with_nothing_truncated_is_the_pixel_truth(rng, basis):
    """Orthonormal basis: sum_k (W VT)_k (W L)_k = sum_x VT L, to round-off (1e-10)."""
    V, T, L = _random(rng)
    VT = V * T
    rl = DoubleRelighter(VT, basis, t_budget=None)
    B = rl.relight(L, None)
    assert B.shape == (5, 3)
    assert _rel(B, _truth(VT, L)) < 1e-10
    assert _rel(rl.relight(L[..., 1]), _truth(VT, L)[:, 1]) < 1e-10


@pytest.mark.parametrize("basis", ("haar", "db3:interval"))
def test_double_truncated_matches_dense_basis_matrices(rng, basis):
    """Truncated V·T rows (per vertex) and lighting (global, by channel norm): against the
    dense basis matrix of wt.basis_matrix and a stable argsort."""
    n, tb, lb = 8, 20, 30
    V, T, L = _random(rng, P=4, n=n)
    VT = V * T
    fam, _, bd = basis.partition(":")
    W = wt.basis_matrix(fam, (6, n, n), boundary=bd or "periodic")
    c = VT.reshape(4, -1) @ W.T
    ct = np.zeros_like(c)
    for p in range(4):
        keep = np.argsort(-np.abs(c[p]), kind="stable")[:tb]
        ct[p, keep] = c[p, keep]
    lc = W @ L.reshape(-1, 3)
    keep = np.argsort(-np.linalg.norm(lc, axis=1), kind="stable")[:lb]
    lt = np.zeros_like(lc)
    lt[keep] = lc[keep]
    rl = DoubleRelighter(VT, basis, t_budget=tb)
    assert rl.stored_per_vertex == tb
    assert _rel(rl.relight(L, lb), ct @ lt) < 1e-10
    assert set(rl.last_timing) >= {"transform_s", "bilinear_s", "total_s"}


def test_double_refuses_bad_input(rng):
    V, T, L = _random(rng, P=2, n=4)
    with pytest.raises(ValueError, match="VT must be"):
        DoubleRelighter(V[0], "haar")
    with pytest.raises(ValueError, match="lighting must have shape"):
        DoubleRelighter(V * T, "haar").relight(L[:3])
    with pytest.raises(ValueError, match="at least one"):
        DoubleRelighter(V * T, "haar", t_budget=0)


# --------------------------------------------------------------------------------------------
# spherical harmonics
# --------------------------------------------------------------------------------------------
def test_real_sh_closed_forms_up_to_degree_two(rng):
    """Z_lm against the Cartesian polynomials of the graphics convention (no
    Condon-Shortley phase), to 1e-14."""
    d = rng.normal(size=(40, 3))
    x, y, z = (d / np.linalg.norm(d, axis=1, keepdims=True)).T
    c1, c2 = math.sqrt(3 / (4 * math.pi)), 0.5 * math.sqrt(15 / math.pi)
    ref = {(0, 0): np.full_like(x, 0.5 / math.sqrt(math.pi)), (1, -1): c1 * y, (1, 0): c1 * z,
           (1, 1): c1 * x, (2, -2): c2 * x * y, (2, -1): c2 * y * z,
           (2, 0): 0.25 * math.sqrt(5 / math.pi) * (3 * z * z - 1), (2, 1): c2 * x * z,
           (2, 2): 0.5 * c2 * (x * x - y * y)}
    Z = real_sh(2, d)
    assert Z.shape == (40, 9)
    for (l, m), val in ref.items():
        assert np.abs(Z[:, sh_index(l, m)] - val).max() < 1e-14, (l, m)


@pytest.mark.parametrize("backend", ("ducc0", "pyshtools"))
def test_sh_backends_agree(rng, backend):
    """Each library gives scipy's matrix to round-off (degree 12)."""
    pytest.importorskip(backend)
    d = rng.normal(size=(60, 3))
    assert np.abs(real_sh(12, d, backend) - real_sh(12, d, "scipy")).max() < 1e-12


def test_sh_orthonormal_on_the_cube_quadrature():
    """G = Y^T diag(dω) Y is I up to a midpoint-rule error: O(h^2), so it shrinks about 4x
    when n doubles, and is below 1e-3 at n = 32 for degree 8."""
    d16 = np.abs(sh_gram(16, 8) - np.eye(81)).max()
    d32 = np.abs(sh_gram(32, 8) - np.eye(81)).max()
    assert d32 < 1e-3
    assert 3.5 < d16 / d32 < 4.5
    assert abs(sh_gram(32, 8)[0, 0] - 1.0) < 1e-14     # Z_00^2 sums the exact solid angles


def test_sh_degree_for_and_counts():
    assert [sh_count(d) for d in (0, 7, 10, 15)] == [1, 64, 121, 256]
    assert [sh_degree_for(b) for b in (1, 16, 64, 128, 256)] == [0, 3, 7, 10, 15]
    assert sh_degree_for(6) == 1                          # 4 and 9 are 2 and 3 away


def test_sh_exact_for_band_limited_lighting(rng):
    """Least squares: a lighting in the span of the sampled harmonics of degree <= 3 is
    reproduced, so SH relighting at D >= 3 is the pixel truth to round-off (1e-10)."""
    n = 8
    V, T, _ = _random(rng, n=n)
    VT = V * T
    Y = cube_sh_basis(n, 3)
    L = (Y @ rng.normal(size=(16, 3))).reshape(6, n, n, 3)
    for D in (3, 5):
        B = SHRelighter.from_pixels(VT, n, D).relight(L)
        assert _rel(B, _truth(VT, L)) < 1e-10


def test_sh_converges_to_the_truths_projection(rng):
    """B_SH(D) = sum_x VT (P_D L)(x), P_D the dω-weighted least-squares projection (lstsq);
    the lighting's projection error is non-increasing in D (nested spans) and the relit error
    against the truth falls as D grows (sky map)."""
    n = 16
    V, T, _ = _random(rng, n=n)
    VT = V * T
    L = E.sky_envmap(n)
    w = np.sqrt(E.cube_solid_angles(n).reshape(-1, 1))
    truth = _truth(VT, L)
    lerr, berr = [], []
    for D in (1, 2, 4, 8, 12):
        Y = cube_sh_basis(n, D)
        coef = np.linalg.lstsq(w * Y, w * L.reshape(-1, 3), rcond=None)[0]
        PL = (Y @ coef).reshape(L.shape)
        B = SHRelighter.from_pixels(VT, n, D).relight(L)
        assert _rel(B, _truth(VT, PL)) < 1e-10
        lerr.append(np.linalg.norm(w * (PL - L).reshape(-1, 3)))
        berr.append(np.linalg.norm(B - truth) / np.linalg.norm(truth))
    assert all(b <= a * (1 + 1e-12) for a, b in zip(lerr, lerr[1:]))
    assert berr[-1] < 0.5 * berr[0]


def test_sh_quadrature_projection_is_the_plain_sum(rng):
    n, D = 8, 4
    V, T, L = _random(rng, n=n)
    sh = SHRelighter.from_pixels(V * T, n, D, projection="quadrature")
    Y = cube_sh_basis(n, D)
    w = E.cube_solid_angles(n).reshape(-1, 1)
    ref = ((V * T).reshape(len(V), -1) @ Y) @ (Y.T @ (w * L.reshape(-1, 3)))
    assert _rel(sh.relight(L), ref) < 1e-12
    assert 0 < sh.gram_defect < 0.05
    with pytest.raises(ValueError, match="projection"):
        SHRelighter(sh.transport, n, D, projection="exact")
    with pytest.raises(ValueError, match="transport must be"):
        SHRelighter(sh.transport[:, :3], n, D)


# --------------------------------------------------------------------------------------------
# the pixel domain with V·T stored
# --------------------------------------------------------------------------------------------
def test_stored_pixel_product(rng):
    """k = 0: the truth (1e-12); k = 1, 2: block sums of V·T against the solid-angle-weighted
    block means of L, written out with reshapes."""
    n = 8
    V, T, L = _random(rng, n=n)
    VT = V * T
    assert _rel(StoredPixelRelighter(VT, 0).relight(L), _truth(VT, L)) < 1e-12
    w = E.cube_solid_angles(n)
    for k in (1, 2):
        b, m = 1 << k, n >> k
        VTb = VT.reshape(5, 6, m, b, m, b).sum(axis=(3, 5))
        wb = w.reshape(6, m, b, m, b)
        Lb = (L.reshape(6, m, b, m, b, 3) * wb[..., None]).sum(axis=(2, 4)) / \
            wb.sum(axis=(2, 4))[..., None]
        rl = StoredPixelRelighter(VT, k)
        assert rl.stored_per_vertex == 6 * m * m
        assert _rel(rl.relight(L), _truth(VTb, Lb)) < 1e-12


# --------------------------------------------------------------------------------------------
# the SH triple product (real Gaunt coefficients)
# --------------------------------------------------------------------------------------------
GAUNT_ENTRIES = [(0, 0, 0, 0, 0, 0), (1, 1, 2, 1, 1, 0), (1, 1, 2, -1, 1, -2),
                 (1, 1, 2, 1, 1, 2), (2, 2, 2, 1, -1, -2), (2, 3, 3, 0, 1, 1),
                 (1, 2, 3, -1, 2, -3), (2, 2, 4, -2, 2, -4), (3, 3, 4, 2, -1, -3),
                 (1, 1, 1, 0, 0, 0), (1, 2, 2, 1, -1, 0)]


def test_gaunt_matches_sympy_real_gaunt():
    """Γ against sympy.physics.wigner.real_gaunt (exact, evaluated to 30 digits); our real
    harmonics are sympy's times (-1)^m for m != 0 (no Condon-Shortley phase), hence the sign.
    Tolerance 1e-14: Γ comes from an exact Gauss rule in float64."""
    wigner = pytest.importorskip("sympy.physics.wigner")
    G = sh_gaunt(4)
    for l1, l2, l3, m1, m2, m3 in GAUNT_ENTRIES:
        ref = float(wigner.real_gaunt(l1, l2, l3, m1, m2, m3, prec=30))
        got = G[sh_index(l1, m1), sh_index(l2, m2), sh_index(l3, m3)]
        assert abs(got - (-1) ** (m1 + m2 + m3) * ref) < 1e-14, (l1, l2, l3, m1, m2, m3)
    assert abs(G[0, 0, 0] - 0.5 / math.sqrt(math.pi)) < 1e-15
    assert np.allclose(G, np.transpose(G, (1, 0, 2)), atol=1e-16)          # symmetric


def test_sh_triple_is_the_integral_of_the_three_expansions(rng):
    """B_p = ∫ (P V)(P T)(P L) dω: against the three expansions multiplied on an independent
    (finer) Gauss-Legendre x uniform grid, to 1e-12."""
    from wavetensor.relight.baselines import SHTripleRelighter

    n, D = 8, 3
    V, T, L = _random(rng, P=4, n=n)
    rl = SHTripleRelighter(V, T, D)
    B = rl.relight(L)
    x, wx = np.polynomial.legendre.leggauss(12)
    phi = 2 * np.pi * np.arange(16) / 16
    st = np.sqrt(1 - x * x)
    d = np.stack([np.outer(st, np.cos(phi)), np.outer(st, np.sin(phi)),
                  np.outer(x, np.ones(16))], axis=-1).reshape(-1, 3)
    w = np.outer(wx, np.full(16, 2 * np.pi / 16)).reshape(-1)
    Z = real_sh(D, d)
    lc = SHRelighter(np.zeros((0, 16)), n, D).lighting_coefficients(L)
    ref = np.einsum("q,pq,pq,qc->pc", w, rl.Vs @ Z.T, rl.Ts @ Z.T, Z @ lc)
    assert _rel(B, ref) < 1e-12
    assert rl.stored_per_vertex == 32
