"""Pixel-domain ground truth and reduced-resolution relighting (wavetensor.relight._pixel)."""
from __future__ import annotations

import numpy as np
import pytest

from wavetensor.relight import _brdf as Bm
from wavetensor.relight import _envmap as E
from wavetensor.relight import _pixel as R


def _unit(rng, P):
    v = rng.normal(size=(P, 3))
    return v / np.linalg.norm(v, axis=1, keepdims=True)


def test_ground_truth_matches_a_direct_sum(rng):
    P, n = 7, 4
    V = (rng.random((P, 6, n, n)) > 0.3).astype(np.uint8)
    T = rng.random((P, 6, n, n))
    L = rng.random((6, n, n, 3))
    B = R.ground_truth(V, T, L)
    ref = np.einsum("pfrc,pfrc,frcl->pl", V.astype(float), T, L)
    assert B.shape == (P, 3)
    assert np.allclose(B, ref, rtol=1e-13)
    assert np.allclose(R.ground_truth(V, T, L[..., 1]), ref[:, 1], rtol=1e-13)


def test_lambert_under_constant_light_gives_albedo(rng):
    normals = _unit(rng, 5)
    T = Bm.transport(Bm.Lambert(0.5), normals, normals, 16)
    V = np.ones(T.shape, np.uint8)
    B = R.ground_truth(V, T, E.constant_envmap(16, [1.0, 2.0, 3.0]))
    assert np.allclose(B, 0.5 * np.array([1.0, 2.0, 3.0]), rtol=1e-3)


def test_downsample_preserves_integrals():
    n = 16
    w = E.cube_solid_angles(n)
    rng = np.random.default_rng(3)
    x = rng.random((2, 6, n, n))
    for k in (1, 2, 3):
        d = R.downsample(x, k)
        wk = E.cube_solid_angles(n >> k)
        assert d.shape == (2, 6, n >> k, n >> k)
        assert np.allclose((d * wk).sum(axis=(1, 2, 3)), (x * w).sum(axis=(1, 2, 3)))
        m = R.downsample(x, k, "measure")
        assert np.allclose(m.sum(axis=(1, 2, 3)), x.sum(axis=(1, 2, 3)))
    L = rng.random((6, n, n, 3))
    dL = R.downsample(L, 1, channels_last=True)
    assert dL.shape == (6, n // 2, n // 2, 3)
    assert np.allclose(dL[..., 2], R.downsample(L[..., 2], 1))
    with pytest.raises(ValueError, match="halved"):
        R.downsample(x, 4)
    with pytest.raises(ValueError, match="kind"):
        R.downsample(x, 1, "sum")


def test_reduced_resolution_converges(rng):
    n = 16
    normals = _unit(rng, 30)
    T = Bm.transport(Bm.Glossy(8.0), normals, normals, n)
    d = E.cube_directions(n)
    V = (np.einsum("pk,frck->pfrc", normals[::-1], d) > -0.2).astype(np.uint8)  # some shadow
    L = E.sky_envmap(n)
    B = R.ground_truth(V, T, L)
    assert np.array_equal(R.reduced_resolution(V, T, L, 0), B)
    errs = [np.linalg.norm(R.reduced_resolution(V, T, L, k) - B) / np.linalg.norm(B)
            for k in (1, 2, 3)]
    assert errs[0] < errs[1] < errs[2] < 0.5
    # constant visibility and light: the coarse sum is exact (solid-angle weighting)
    one = np.ones_like(V)
    c = E.constant_envmap(n)
    assert np.allclose(R.reduced_resolution(one, T, c, 2), R.ground_truth(one, T, c), rtol=1e-12)


def test_errors(rng):
    V = np.ones((2, 6, 4, 4))
    with pytest.raises(ValueError, match="same shape"):
        R.ground_truth(V, np.ones((2, 6, 8, 8)), np.ones((6, 4, 4)))
    with pytest.raises(ValueError, match="does not match"):
        R.ground_truth(V, V, np.ones((6, 8, 8, 3)))
    with pytest.raises(ValueError, match="cube-map"):
        R.ground_truth(np.ones((2, 5, 4, 4)), np.ones((2, 5, 4, 4)), np.ones((6, 4, 4)))
