"""Ray-cast visibility (wavetensor.relight._visibility)."""
from __future__ import annotations

import numpy as np
import pytest

trimesh = pytest.importorskip("trimesh")

from wavetensor.relight import _envmap as E  # noqa: E402
from wavetensor.relight import _scene as S  # noqa: E402
from wavetensor.relight import _visibility as Vis  # noqa: E402

N = 8


def _fraction(V, n=N):
    return (V * E.cube_solid_angles(n)).sum(axis=(-3, -2, -1)) / (4 * np.pi)


def test_lone_sphere_sees_its_upper_hemisphere():
    scene = S.Scene.from_trimesh(trimesh.creation.icosphere(3))
    V = Vis.visibility(scene, N, progress=False)
    assert V.dtype == np.uint8 and V.shape == (scene.n_vertices, 6, N, N)
    dirs = E.cube_directions(N)
    up = np.einsum("pk,frck->pfrc", scene.normals, dirs) > 0
    assert np.array_equal(V.astype(bool), up)                     # convex: nothing else blocks
    assert np.allclose(_fraction(V), 0.5, atol=1.5 / N)          # pixel tolerance
    # casting every ray: the sphere blocks the lower hemisphere itself, except for a band
    # just below the tangent plane that passes over the neighbouring facets
    full = Vis.visibility(scene, N, cull_below=False, progress=False)
    assert np.all(full >= V)
    assert np.all(np.abs(_fraction(full) - 0.5) < 0.1)


def test_shadowed_ground_sees_less():
    scene = S.procedural_scene(8)
    ground = np.flatnonzero(np.isclose(scene.normals[:, 1], 1.0)
                            & np.isclose(scene.vertices[:, 1], scene.bounds[0][1]))
    V = Vis.visibility(scene, N, vertices=ground, progress=False)
    f = _fraction(V)
    xz = scene.vertices[ground][:, [0, 2]]
    corners = np.isclose(np.abs(xz), 0.5).all(axis=1)
    assert corners.sum() == 4
    assert np.all(f[corners] > 0.4) and np.all(f <= 0.5 + 1e-12)
    # ground vertices with the knot overhead see the zenith blocked and see less in total
    zenith = V[:, 2, N // 2, N // 2]
    assert np.all(zenith[corners] == 1)
    shadowed = zenith == 0
    assert shadowed.sum() >= 2
    assert f[shadowed].max() < f[corners].min() - 0.05
    # ... and only where a part of the knot is above them
    knot = scene.vertices[~np.isclose(scene.normals[:, 1], 1.0) | (scene.vertices[:, 1] > -0.1)]
    for g in np.flatnonzero(shadowed):
        dist = np.linalg.norm(knot[:, [0, 2]] - xz[g], axis=1)
        assert dist.min() < 0.1


def test_chunking_and_subsets_agree():
    scene = S.procedural_scene(4)
    a = Vis.visibility(scene, 4, progress=False)
    b = Vis.visibility(scene, 4, progress=False, chunk_rays=97)
    assert np.array_equal(a, b)
    c = Vis.visibility(scene, 4, progress=False, vertices=[5, 3])
    assert np.array_equal(c, a[[5, 3]])


def test_fallback_without_embree(monkeypatch):
    scene = S.Scene.from_trimesh(trimesh.creation.icosphere(0))
    ref = Vis.visibility(scene, 2, progress=False, cull_below=False)
    with pytest.raises(ValueError, match="backend"):
        Vis.make_intersector(scene.to_trimesh(), "optix")
    monkeypatch.setattr(Vis, "_embree_available", lambda: False)
    with pytest.raises(ImportError, match="embreex"):
        Vis.visibility(scene, 2, progress=False, backend="embree")
    try:
        import rtree  # noqa: F401
    except ImportError:
        with pytest.warns(Vis.SlowRayCastingWarning), pytest.raises(ImportError, match="rtree"):
            Vis.visibility(scene, 2, progress=False)
        return
    with pytest.warns(Vis.SlowRayCastingWarning, match="embreex"):
        slow = Vis.visibility(scene, 2, progress=False, cull_below=False)
    assert np.mean(slow == ref) > 0.95
