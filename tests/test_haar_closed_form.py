"""The engine's 2-D Haar tensor against the Ng et al. (2004) closed form (docs/design.md §2.4).

Everything here is independent of the wavetensor engine: the nonstandard Haar basis is
enumerated from its definition (in wavetensor's canonical order, docs/design.md §2.1) and the tripling
coefficients come from the three cases of the Haar tripling coefficient theorem, with
continuous normalisation on the unit square (a level-l node has side 2^-l):

1. all three are the scaling function: 1;
2. the three different wavelet types H, V, D at the same node: ±2^l (the sign is the product
   of the three sign patterns, +1 with the convention below);
3. two equal wavelets at the same node and the third the scaling function or a wavelet at a
   strictly coarser node containing it: the third function's constant value on that node
   (1 or ±2^l').

Discrete (pixel-sum) values are these times n^-1 on an n x n grid.  wavetensor is used only
for ``basis_matrix`` (to check the enumeration) and for the tensor under test.
"""
from __future__ import annotations

import itertools

import numpy as np
import pytest

import wavetensor as wt

H, V, D = 0, 1, 2           # cH: detail along axis 0 (rows), cV: along axis 1, cD: both


# ----------------------------------------------------------------------------- the basis
def enumerate_basis(n, levels=None):
    """Nonstandard Haar basis in canonical order.

    Returns a list of functions, each a tuple ``(kind, level, r, c)``: kind ``"phi"`` (scaling
    function at the coarsest node level l0 = J − levels) or H/V/D; ``level`` is the node level
    l (side 2^-l); ``(r, c)`` the node's row and column.  Order: [cA, (cH, cV, cD) at l0,
    …, (cH, cV, cD) at J − 1], each block in C order over (r, c).
    """
    J = n.bit_length() - 1
    levels = J if levels is None else levels
    l0 = J - levels
    funcs = [("phi", l0, r, c) for r in range(2**l0) for c in range(2**l0)]
    for lev in range(l0, J):
        for kind in (H, V, D):
            funcs.extend((kind, lev, r, c) for r in range(2**lev) for c in range(2**lev))
    return funcs


def half_sign(pos, node, lev, n):
    """+1 on the first half of the node along one axis (rows pos at grid size n), −1 on the
    second: Haar's ψ = (+1, −1) (PyWavelets' rec_hi = [1, −1]/√2)."""
    side = n >> lev                      # pixels per node side
    inside = (pos // side) == node
    first = (pos % side) < side // 2
    return np.where(inside, np.where(first, 1.0, -1.0), 0.0)


def continuous_values(func, n):
    """The function's value on each pixel of the n x n grid (continuous normalisation)."""
    kind, lev, r, c = func
    side = n >> lev
    pos = np.arange(n)
    in_r = (pos // side == r).astype(float)
    in_c = (pos // side == c).astype(float)
    if kind == "phi":
        rows, cols = in_r, in_c
    elif kind == H:
        rows, cols = half_sign(pos, r, lev, n), in_c
    elif kind == V:
        rows, cols = in_r, half_sign(pos, c, lev, n)
    else:
        rows, cols = half_sign(pos, r, lev, n), half_sign(pos, c, lev, n)
    return 2.0**lev * np.outer(rows, cols)


def my_basis_matrix(n, levels=None):
    """Row i: Ψ_i sampled as a unit vector (pixel value = continuous value × 1/n)."""
    return np.stack([continuous_values(f, n).ravel() / n for f in enumerate_basis(n, levels)])


# ----------------------------------------------------------------------------- closed form
def value_on(func, lev, r, c):
    """Constant value of a coarser (or equal-node scaling) function on the node (lev, r, c)."""
    kind, l2, r2, c2 = func
    shift = lev - l2
    if (r >> shift, c >> shift) != (r2, c2):
        return 0.0
    if kind == "phi":
        return 2.0**l2
    # Which half of the coarser node the finer node lies in (shift >= 1 here).
    sr = 1.0 if ((r >> (shift - 1)) & 1) == 0 else -1.0
    sc = 1.0 if ((c >> (shift - 1)) & 1) == 0 else -1.0
    return 2.0**l2 * {H: sr, V: sc, D: sr * sc}[kind]


def closed_form(n, levels=None):
    """Dense continuous tripling tensor C_ijk = ∫ Ψ_i Ψ_j Ψ_k from the three cases.

    For full depth (levels = J) the scaling function is the constant 1 on the unit square,
    exactly as Ng et al. state the theorem; for partial depth the scaling functions live on
    nodes of level l0 = J − levels (value 2^l0) and the same cases apply with case 1 reading
    "the same scaling function three times: 2^l0".
    """
    funcs = enumerate_basis(n, levels)
    N = len(funcs)
    index = {f: i for i, f in enumerate(funcs)}
    C = np.zeros((N, N, N))
    scaling = [f for f in funcs if f[0] == "phi"]
    wavelets = [f for f in funcs if f[0] != "phi"]

    # Case 1: three scaling functions (on the same node).
    for f in scaling:
        i = index[f]
        C[i, i, i] = 2.0 ** f[1]
    # Case 2: H, V, D at the same node, every ordering; H·V·D = s(r)² s(c)² = +1 pointwise.
    for lev in {f[1] for f in wavelets}:
        for r, c in itertools.product(range(2**lev), repeat=2):
            trio = [index[(k, lev, r, c)] for k in (H, V, D)]
            for p in itertools.permutations(trio):
                C[p] = 2.0**lev
    # Case 3: two equal wavelets at one node; the third is a scaling function or a wavelet at
    # a strictly coarser node containing it; value = the third's constant value there.
    for w in wavelets:
        kind, lev, r, c = w
        i = index[w]
        for other in funcs:
            if other[0] != "phi" and other[1] >= lev:
                continue
            val = value_on(other, lev, r, c)
            if val == 0.0:
                continue
            k = index[other]
            C[i, i, k] = C[i, k, i] = C[k, i, i] = val
    return C


# ----------------------------------------------------------------------------- tests
@pytest.mark.parametrize("levels", [None, 1, 2])
@pytest.mark.parametrize("n", [4, 8, 16])
def test_own_basis_matches_wavetensor(n, levels):
    mine = my_basis_matrix(n, levels)
    np.testing.assert_allclose(mine @ mine.T, np.eye(n * n), rtol=0, atol=1e-14)
    ref = wt.basis_matrix("haar", (n, n), levels=levels)
    np.testing.assert_allclose(mine, ref, rtol=0, atol=1e-14)


@pytest.mark.parametrize("n", [4, 8])
@pytest.mark.parametrize("levels", [None, 1])
def test_closed_form_matches_brute_force_of_own_basis(n, levels):
    """The three cases against Σ_x of the own basis (an independent check of the formula)."""
    B = my_basis_matrix(n, levels)
    brute = np.einsum("ix,jx,kx->ijk", B, B, B, optimize=True) * n      # continuous = n × discrete
    np.testing.assert_allclose(closed_form(n, levels), brute, rtol=0, atol=1e-13)


def test_closed_form_case_values_8x8():
    """Spot values stated by the theorem (n = 8, canonical indices)."""
    C = closed_form(8)
    funcs = enumerate_basis(8)
    idx = {f: i for i, f in enumerate(funcs)}
    assert C[0, 0, 0] == 1.0                                           # case 1
    h, v, d = (idx[(k, 1, 1, 0)] for k in (H, V, D))
    assert C[h, v, d] == C[d, h, v] == 2.0                             # case 2, level 1
    fine = idx[(V, 2, 1, 2)]                                            # node (1, 2) at level 2
    assert C[fine, fine, 0] == 1.0                                     # case 3 with φ
    coarse = idx[(D, 1, 0, 1)]                                          # contains it, quadrant (+row, −col)
    assert C[fine, coarse, fine] == -2.0
    assert C[fine, idx[(H, 0, 0, 0)], fine] == 1.0                     # row half +: level 0, +1
    assert C[fine, fine, fine] == 0.0 and C[h, h, v] == 0.0
    # Sparsity as the theorem predicts: 1 (case 1) + 6 per node (case 2) + 3 per (wavelet,
    # φ or coarser wavelet containing it) (case 3).
    N = 64
    wav = N - 1
    per_level_coarser = sum(3 * 4**lev * (1 + 3 * lev) for lev in range(3))
    expected = 1 + 6 * (wav // 3) + 3 * per_level_coarser
    assert np.count_nonzero(C) == expected


@pytest.mark.parametrize("n", [8, 16])
def test_engine_haar_equals_closed_form(n):
    C = closed_form(n) / n                                             # discrete values
    T = wt.binding_tensor(("haar", "haar", "haar"), (n, n))
    co = T.coords
    keys = np.ravel_multi_index(tuple(co), T.shape)
    assert np.all(np.diff(keys) > 0)
    # Stored values equal the closed form …
    np.testing.assert_allclose(T.data, C[tuple(co)], rtol=0, atol=1e-13)
    # … and every closed-form nonzero is stored (nothing else is: the counts agree).
    stored = np.zeros(C.shape, dtype=bool)
    stored[tuple(co)] = True
    assert not np.any((C != 0) & ~stored)
    assert np.count_nonzero(np.abs(T.data) > 1e-13) == np.count_nonzero(C)
    if n == 8:
        np.testing.assert_allclose(T.todense(), C, rtol=0, atol=1e-13)


@pytest.mark.parametrize("levels", [1, 2])
def test_engine_haar_partial_levels_equals_closed_form(levels):
    n = 8
    C = closed_form(n, levels) / n
    T = wt.binding_tensor(("H", "haar", "H"), (n, n), levels=levels)
    np.testing.assert_allclose(T.todense(), C, rtol=0, atol=1e-13)


def test_engine_haar_continuous_equals_closed_form():
    """Continuous mode needs no 1/n: it is the theorem's normalisation itself."""
    T = wt.binding_tensor(("haar", "haar", "haar"), (8, 8), mode="continuous")
    np.testing.assert_allclose(T.todense(), closed_form(8), rtol=0, atol=1e-12)
