"""Every mix of {haar, db2, db3, coif1, sym5, coif5}: engine vs brute force (dense Σ_x of
basis-matrix rows), for every ordered triple on 2-D 8×8 grids in both layouts, on a 6×4×4 cube
map (face by face), with partial levels, and for every ordered pair and quadruple in 1-D.
Tolerances: max error ≤ 1e-12 (entries are O(1) sums of ≤ 64 products of O(1) numbers, so
round-off is ~1e-15); every brute-force entry above 1e-10 must be present."""
import itertools

import numpy as np
import pytest

import wavetensor as wt

# About 35 s in all on two cores: slow (CI runs them; `pytest -m 'not slow'` skips them).
pytestmark = pytest.mark.slow

FAMS = ("haar", "db2", "db3", "coif1", "sym5", "coif5")
TRIPLES = list(itertools.product(FAMS, repeat=3))


def _basis(fam, shape, layout="nonstandard", levels=None, cache={}):  # noqa: B006 - memo
    key = (fam, shape, layout, levels)
    if key not in cache:
        cache[key] = wt.basis_matrix(fam, shape, levels=levels, layout=layout)
    return cache[key]


def _check(T, dense):
    got = np.zeros(T.shape)
    got[tuple(T.coords)] = T.data
    assert np.abs(got - dense).max() <= 1e-12
    missing = (np.abs(dense) > 1e-10) & (got == 0)
    assert not missing.any()


@pytest.mark.parametrize("layout", ["nonstandard", "standard"])
@pytest.mark.parametrize("levels", [None, 1])
def test_every_triple_2d_8x8(layout, levels):
    for fams in TRIPLES:
        W = [_basis(f, (8, 8), layout, levels) for f in fams]
        T = wt.binding_tensor(fams, (8, 8), layout=layout, levels=levels, cache=False)
        _check(T, np.einsum("ix,jx,kx->ijk", *W))


def test_every_triple_cube_6x4x4():
    for fams in TRIPLES:
        T = wt.binding_tensor(fams, (6, 4, 4), cache=False)
        W = [_basis(f, (4, 4)) for f in fams]
        face = np.einsum("ix,jx,kx->ijk", *W)
        dense = np.zeros(T.shape)
        for f in range(6):
            s = slice(16 * f, 16 * (f + 1))
            dense[s, s, s] = face
        _check(T, dense)


def test_every_pair_and_quadruple_1d():
    for fams in itertools.product(FAMS, repeat=2):
        W = [_basis(f, (16,)) for f in fams]
        _check(wt.binding_tensor(fams, (16,), cache=False), W[0] @ W[1].T)
    for fams in itertools.product(FAMS, repeat=4):
        W = [_basis(f, (8,)) for f in fams]
        _check(wt.binding_tensor(fams, (8,), cache=False), np.einsum("ix,jx,kx,lx->ijkl", *W))
