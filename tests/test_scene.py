"""Scenes: loading, normalisation, procedural built-in, camera (wavetensor.relight._scene)."""
from __future__ import annotations

import numpy as np
import pytest

trimesh = pytest.importorskip("trimesh")

from wavetensor.relight import _scene as S  # noqa: E402


def _check_unit_box(scene):
    lo, hi = scene.bounds
    assert np.isclose((hi - lo).max(), 1.0)
    assert np.allclose((lo + hi) / 2, 0.0, atol=1e-12)
    assert np.allclose(np.linalg.norm(scene.normals, axis=1), 1.0)


@pytest.mark.parametrize("ext", ["obj", "ply", "stl", "off", "glb"])
def test_from_file(tmp_path, ext):
    box = trimesh.creation.box(extents=(2.0, 4.0, 1.0))
    path = tmp_path / f"box.{ext}"
    box.export(path)
    scene = S.Scene.from_file(path)
    assert scene.n_vertices == 8 and scene.n_faces == 12
    _check_unit_box(scene)
    # outward normals on a closed box: each normal points away from the centre
    assert np.all(np.sum(scene.normals * scene.vertices, axis=1) > 0)


def test_up_axis(tmp_path):
    box = trimesh.creation.box(extents=(1.0, 1.0, 3.0))
    box.export(tmp_path / "tall.ply")
    lo, hi = S.Scene.from_file(tmp_path / "tall.ply", up="z").bounds
    assert np.isclose(hi[1] - lo[1], 1.0) and np.isclose(hi[2] - lo[2], 1 / 3)
    with pytest.raises(ValueError, match="up="):
        S.Scene.from_file(tmp_path / "tall.ply", up="w")


def test_file_errors(tmp_path):
    with pytest.raises(FileNotFoundError, match="does not exist"):
        S.Scene.from_file(tmp_path / "none.obj")
    with pytest.raises(ValueError, match="unsupported mesh type"):
        S.Scene.from_file(tmp_path / "x.fbx")


@pytest.mark.parametrize("name", ["sphere", "ant"])
def test_pyvista_bundled(name):
    pytest.importorskip("pyvista")
    scene = S.load_scene(name)
    assert scene.n_vertices > 100
    _check_unit_box(scene)
    if name == "sphere":          # closed: normals point outwards
        assert np.mean(np.sum(scene.normals * scene.vertices, axis=1) > 0) > 0.99


def test_pyvista_unbundled_is_refused():
    with pytest.raises(ValueError, match="not bundled"):
        S.Scene.from_pyvista("bunny")


def test_procedural_sizes():
    small = S.procedural_scene(8)
    assert small.n_vertices == 32 * 6 + 81
    _check_unit_box(small)
    # the ground is the lowest part of the scene, facing up
    ground = np.isclose(small.normals[:, 1], 1.0) & np.isclose(small.vertices[:, 1], small.bounds[0][1])
    assert ground.sum() == 81
    assert S.procedural_scene(64).n_vertices >= 10_000
    with pytest.raises(ValueError, match="size"):
        S.procedural_scene(1)


def test_procedural_knot_is_closed_and_outward():
    scene = S.procedural_scene(8)
    nk = 32 * 6                                  # the knot's vertices come first
    knot_faces = np.flatnonzero(np.all(scene.faces < nk, axis=1))
    assert len(knot_faces) == 2 * nk
    knot = scene.to_trimesh().submesh([knot_faces], append=True)
    assert knot.is_watertight and knot.volume > 0


def test_camera():
    scene = S.procedural_scene(8)
    cam = scene.camera
    right, up, fwd = cam.frame()
    assert np.allclose([right @ up, right @ fwd, up @ fwd], 0, atol=1e-12)
    assert up[1] > 0
    o, d = cam.rays()
    W, H = cam.image_size
    assert o.shape == d.shape == (W * H, 3)
    centre = d.reshape(H, W, 3)[H // 2 - 1:H // 2 + 1, W // 2 - 1:W // 2 + 1].mean(axis=(0, 1))
    assert np.allclose(centre / np.linalg.norm(centre), fwd, atol=1e-3)
    # every vertex projects inside the view
    rel = scene.vertices - cam.position
    z = rel @ fwd
    half = np.tan(np.radians(cam.view_angle) / 2)
    assert np.all(np.abs(rel @ up / z) < half) and np.all(np.abs(rel @ right / z) < half * W / H)
    wo = scene.view_directions()
    assert np.allclose(np.linalg.norm(wo, axis=1), 1)
    with pytest.raises(ValueError, match="coincide"):
        S.Camera([0, 0, 0], [0, 0, 0])
