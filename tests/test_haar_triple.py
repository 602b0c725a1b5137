"""Ng et al.'s closed-form Haar triple products (wavetensor._haar_triple) against the binding
tensor engine, a brute-force tensor from the basis matrix, and the pixel-domain ground truth."""
from __future__ import annotations

import numpy as np
import pytest
import scipy.sparse as sp

import wavetensor as wt
from wavetensor._haar_triple import HaarTriple
from wavetensor.relight import _relighter as W
from wavetensor.relight._relighter import haar_triple_product

N_SIDE = 8


@pytest.mark.parametrize("shape, levels", [((8, 8), None), ((6, 8, 8), None),
                                           ((6, 8, 8), 2), ((8, 8), 0), ((4, 4), 1)])
def test_closed_form_is_the_engine_tensor(shape, levels):
    ht = HaarTriple(shape, levels)
    coords, data = ht.coo()
    T = wt.binding_tensor(("haar",) * 3, shape=shape, levels=levels)
    assert np.array_equal(T.coords, coords)
    assert np.abs(T.data - data).max() < 1e-15


def test_closed_form_is_the_brute_force_tensor():
    """Independent of the engine: C_ijk = sum_x W_i W_j W_k from the basis matrix."""
    Wm = wt.basis_matrix("haar", (4, 4))
    dense = np.einsum("ix,jx,kx->ijk", Wm, Wm, Wm)
    coords, data = HaarTriple((4, 4)).coo()
    ref = np.zeros_like(dense)
    ref[tuple(coords)] = data
    assert np.abs(ref - dense).max() < 1e-15
    # the three cases only: every other entry of the brute force vanishes
    assert np.count_nonzero(np.abs(dense) > 1e-14) == data.size


def test_three_cases_values():
    """docs/design.md §2.4: discrete values are the continuous ones (1, +-2^l, +-2^l') times 1/n."""
    n = 8
    ht = HaarTriple((n, n))
    coords, data = ht.coo()
    i, j, k = coords
    assert data[(i == 0) & (j == 0) & (k == 0)] == pytest.approx([1.0 / n])   # case 1
    # case 2: the three wavelets of the finest level-1 node (side 2 pixels): 1/2
    h, v, d = 16, 32, 48
    sel = (i == h) & (j == v) & (k == d)
    assert data[sel] == pytest.approx([0.5])
    # case 3: a fine wavelet squared against its coarsest ancestors, magnitude 1/8
    sel = (i == h) & (j == h) & (k < 4)
    assert np.allclose(np.abs(data[sel]), 1.0 / n)
    assert set(np.unique(np.abs(data)).round(12)) <= {0.125, 0.25, 0.5}


def test_contract_equals_tensor_contract(rng):
    shape = (6, N_SIDE, N_SIDE)
    N = 6 * N_SIDE ** 2
    ht = HaarTriple(shape)
    T = wt.binding_tensor(("haar",) * 3, shape=shape)
    L = rng.normal(size=(N, 2))
    L[rng.random(N) < 0.6] = 0.0
    mats = ht.contract(L)
    for c in range(2):
        assert abs(mats[c] - T.contract(L[:, c], axis=2)).max() < 1e-14
    assert abs(ht.contract(L[:, 0]) - mats[0]).max() == 0


@pytest.fixture(scope="module")
def factors():
    pytest.importorskip("trimesh")
    from wavetensor.relight import _brdf as Bm
    from wavetensor.relight import _scene as S
    from wavetensor.relight import _visibility as Vis
    scene = S.procedural_scene(4)
    V = Vis.visibility(scene, N_SIDE, progress=False)
    T = Bm.transport(Bm.Glossy(8.0, specular=0.5, diffuse=0.4), scene.normals,
                     scene.view_directions(), N_SIDE)
    return V, T


def test_haar_algorithm_equals_ground_truth(factors):
    from wavetensor.relight import _envmap as E
    from wavetensor.relight import _pixel as R
    V, T = factors
    L = E.sun_envmap(N_SIDE) + E.sky_envmap(N_SIDE)
    ref = R.ground_truth(V, T, L)
    rl = W.WaveletRelighter(V, T, ("haar", "haar", "haar"))
    B = rl.relight(L, method="haar")
    den = np.abs(ref).max(axis=1)
    err = np.abs(B - ref).max(axis=1)
    assert np.all(err[den == 0] < 1e-15)
    assert (err[den > 0] / den[den > 0]).max() < 1e-10
    assert rl._tensor is None                    # the closed form never builds the tensor
    assert rl.last_timing["method"] == "haar"
    # truncated: the closed form and the tensor route agree to round-off
    small = W.WaveletRelighter(V, T, ("haar", "haar", "haar"), v_budget=30, t_budget=20)
    a = small.relight(L, 25, method="haar")
    b = small.relight(L, 25, method="tensor")
    c = small.relight(L, 25, method="basis")
    assert np.allclose(a, b, rtol=1e-12, atol=1e-15)
    assert np.allclose(a, c, rtol=1e-10, atol=1e-14)
    assert small.last_timing["nnz_M"] > 0


def test_haar_triple_product_function(factors):
    from wavetensor.relight import _envmap as E
    V, T = factors
    shape = (6, N_SIDE, N_SIDE)
    Vc = W.truncate_rows(wt.forward(V.astype(float), "haar", shape=shape), 40)
    Tc = W.truncate_rows(wt.forward(T, "haar", shape=shape), 40)
    Lc = W.truncate_global(wt.forward(np.moveaxis(E.sky_envmap(N_SIDE), -1, 0), "haar",
                                      shape=shape).T, 30)
    B = haar_triple_product(Vc, Tc, Lc, shape)
    ref = np.array([[Vc[[p]].toarray()[0] @ (wt.binding_tensor(("haar",) * 3, shape=shape)
                                             .contract(Lc[:, c], axis=2) @ Tc[[p]].toarray()[0])
                     for c in range(3)] for p in range(0, len(V), 17)])
    assert np.allclose(B[::17], ref, rtol=1e-12, atol=1e-15)
    assert haar_triple_product(Vc, Tc, Lc[:, 0], shape).shape == (len(V),)


def test_bilinear_kernel_orientations_and_transpose(rng):
    P, N = 7, 24
    Vc = sp.random_array((P, N), density=0.3, random_state=1, format="csr")
    Tc = sp.random_array((P, N), density=0.3, random_state=2, format="csr")
    Ms = [sp.random_array((N, N), density=0.2, random_state=3 + c, format="csr")
          for c in range(3)]
    M = W.stack_csr(Ms)
    ref = np.stack([np.einsum("pi,ij,pj->p", Vc.toarray(), m.toarray(), Tc.toarray())
                    for m in Ms], axis=1)
    for orient in ("V", "T", "auto"):
        info = {}
        got = W.bilinear_channels(Vc, Tc, M, orientation=orient, info=info)
        assert np.allclose(got, ref, rtol=1e-12, atol=1e-14)
        assert info["orientation"] in ("V", "T")
    Mt = M.transpose()
    for c in range(3):
        assert abs(Mt.channel(c) - Ms[c].T).max() < 1e-15
    with pytest.raises(ValueError, match="orientation"):
        W.bilinear_channels(Vc, Tc, M, orientation="X")
    with pytest.raises(ValueError, match="rows"):
        W.bilinear_channels(Vc[:3], Tc, M)


def test_stack_channels_sums_duplicates_and_drops_roundoff():
    M = W.stack_channels([0, 0, 1, 2], [1, 1, 0, 2], np.array([[1.0, 2], [3, 4], [5, 6],
                                                               [1e-300, 0]]), 3)
    assert M.nnz == 2
    assert np.array_equal(M.channel(0).toarray(), [[0, 4, 0], [5, 0, 0], [0, 0, 0]])
    assert np.array_equal(M.channel(1).toarray(), [[0, 6, 0], [6, 0, 0], [0, 0, 0]])


def test_errors(factors):
    with pytest.raises(ValueError, match="nonstandard"):
        HaarTriple((8, 8), layout="standard")
    with pytest.raises(ValueError, match="2-D"):
        HaarTriple(8)
    with pytest.raises(ValueError, match="power of two"):
        HaarTriple((6, 12, 12))
    ht = HaarTriple((4, 4))
    with pytest.raises(ValueError, match="lighting coefficients"):
        ht.contract(np.ones(15))
    with pytest.raises(ValueError, match="finite"):
        ht.contract(np.full(16, np.nan))
    V, T = factors
    rl = W.WaveletRelighter(V[:3], T[:3])
    with pytest.raises(ValueError, match="all three factors in Haar"):
        rl.relight(np.ones((6, N_SIDE, N_SIDE, 3)), method="haar")
