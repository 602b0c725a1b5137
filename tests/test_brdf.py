"""Transport T_p[x] = rho max(0, n.w) dw (wavetensor.relight._brdf)."""
from __future__ import annotations

import numpy as np
import pytest

from wavetensor.relight import _brdf as Bm
from wavetensor.relight import _envmap as E


def _unit(rng, P):
    v = rng.normal(size=(P, 3))
    return v / np.linalg.norm(v, axis=1, keepdims=True)


@pytest.mark.parametrize("n, tol", [(8, 2.5e-3), (16, 5e-4)])
def test_lambert_reflects_its_albedo_under_unit_light(rng, n, tol):
    normals = _unit(rng, 40)
    T = Bm.transport(Bm.Lambert(0.7), normals, _unit(rng, 40), n)
    assert T.shape == (40, 6, n, n) and T.dtype == np.float64
    # V = 1, L = 1: sum_x T = albedo/pi * int max(0, cos) dw = albedo, up to discretisation
    assert np.abs(T.sum(axis=(1, 2, 3)) - 0.7).max() < tol


def test_transport_vanishes_below_the_horizon(rng):
    normals = _unit(rng, 10)
    T = Bm.transport("glossy", normals, _unit(rng, 10), 8)
    below = np.einsum("pk,frck->pfrc", normals, E.cube_directions(8)) <= 0
    assert np.all(T[below] == 0) and np.all(T >= 0)


def test_phong_lobe_is_normalised_and_centred_on_the_mirror_direction(rng):
    normals = _unit(rng, 20)
    T = Bm.transport(Bm.Glossy(8, specular=1.0, diffuse=0.0), normals, normals, 16)
    assert np.abs(T.sum(axis=(1, 2, 3)) - 1.0).max() < 3e-3
    # view at 60 degrees: the peak of rho (T / (cos dw)) is the pixel nearest the mirror direction
    n = np.array([[0.0, 1.0, 0.0]])
    wo = np.array([[np.sin(np.pi / 3), np.cos(np.pi / 3), 0.0]])
    mirror = np.array([-wo[0, 0], wo[0, 1], 0.0])
    brdf = Bm.Glossy(64, specular=1.0, diffuse=0.0)
    dirs = E.cube_directions(16).reshape(-1, 3)
    rho = brdf.evaluate(n, wo, dirs)[0]
    assert np.argmax(rho) == np.argmax(dirs @ mirror)
    blinn = Bm.Glossy(64, specular=1.0, diffuse=0.0, model="blinn")
    assert np.argmax(blinn.evaluate(n, wo, dirs)[0]) == np.argmax(dirs @ mirror)


def test_per_vertex_parameters_and_subsets(rng):
    normals, view = _unit(rng, 6), _unit(rng, 6)
    alb = np.linspace(0.1, 0.9, 6)
    T = Bm.transport(Bm.Lambert(alb), normals, view, 4)
    T1 = Bm.transport(Bm.Lambert(1.0), normals, view, 4)
    assert np.allclose(T, alb[:, None, None, None] * T1)
    sub = Bm.transport(Bm.Lambert(alb), normals, view, 4, vertices=[4, 1])
    assert np.array_equal(sub, T[[4, 1]])
    g = Bm.Glossy(16, specular=alb, diffuse=0.1)
    assert np.allclose(Bm.transport(g, normals, view, 4, vertices=[2]),
                       Bm.transport(g, normals, view, 4)[[2]])


def test_errors():
    with pytest.raises(ValueError, match="exponent"):
        Bm.Glossy(-1)
    with pytest.raises(ValueError, match="model"):
        Bm.Glossy(model="ggx")
    with pytest.raises(ValueError, match="unknown"):
        Bm.make_brdf("velvet")
    with pytest.raises(ValueError, match="albedo"):
        Bm.transport(Bm.Lambert([0.1, 0.2]), np.eye(3), np.eye(3), 4)
    with pytest.raises(ValueError, match="power of two"):
        Bm.transport("lambert", np.eye(3), np.eye(3), 6)


# ----------------------------------------------------------------------------- furnace
def _views(angles_deg):
    t = np.radians(np.asarray(angles_deg, dtype=float))
    return np.stack([np.sin(t), np.zeros_like(t), np.cos(t)], axis=1)


@pytest.mark.parametrize("brdf, weight", [
    (Bm.Lambert(albedo=1.0), 1.0),
    (Bm.Glossy(8, specular=1.0, diffuse=0.0, model="phong"), 1.0),
    (Bm.Glossy(32, specular=0.7, diffuse=0.3, model="phong"), 1.0),
    (Bm.Glossy(8, specular=1.0, diffuse=0.0, model="blinn"), 1.0),
    (Bm.Glossy(32, specular=1.0, diffuse=0.0, model="blinn"), 1.0),
    (Bm.Glossy(32, specular=0.6, diffuse=0.2, model="blinn"), 0.8),
])
def test_furnace_at_most_the_weights(brdf, weight):
    """Σ_x T_p[x] under a uniform white environment (the furnace) on a fine cube map: at
    most the BRDF's weights to 1e-3, for views from normal incidence to grazing."""
    angles = [0, 15, 30, 45, 60, 75, 89]
    view = _views(angles)
    normals = np.tile([0.0, 0.0, 1.0], (len(angles), 1))
    T = Bm.transport(brdf, normals, view, 128)
    albedo = T.reshape(len(angles), -1).sum(axis=1)
    assert np.all(albedo <= weight * (1 + 1e-3)), albedo
    assert albedo[0] >= weight * (1 - 1e-3)             # tight at normal incidence


@pytest.mark.parametrize("s", [0.5, 1, 8, 32, 200, 1000])
def test_blinn_normalisation_is_the_worst_view(s):
    """The closed-form c(s) against quadrature of the lobe over view angles: the albedo is
    largest at normal incidence, where c(s) makes it exactly 1."""
    a = Bm.blinn_albedo(s, np.radians([0, 10, 30, 50, 70, 89]), nodes=(192, 128))
    c = Bm.blinn_normalisation(s)
    assert abs(c * a[0] - 1) < 1e-4
    assert np.all(np.diff(a) <= 1e-6) and np.all(c * a <= 1 + 1e-4)
    if s in (8, 32):                                   # what (s + 8) / (8 pi) overshot
        assert (s + 8) / (8 * np.pi) / c > 1.04
