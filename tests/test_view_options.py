"""Camera, map rotation, exposure and subdivision of ``relight``; the coarse-mesh warning.

References: the camera of ``(elevation, azimuth)`` is ``default_camera`` with those angles;
a map turned by 360 degrees is the map itself and by 90 degrees moves face content the way
``rotate_envmap`` does; exposure scales only the tone-mapped PNG (the EXR stays linear); a
subdivided mesh keeps its surface (every new vertex lies on an original triangle edge
midpoint, so the bounding box is unchanged) and multiplies the faces by 4 per level.
"""
from __future__ import annotations

import json
import warnings

import numpy as np
import pytest

pytestmark = pytest.mark.app
pytest.importorskip("trimesh")
pytest.importorskip("OpenImageIO")

from wavetensor.cli import main  # noqa: E402
from wavetensor.relight import CoarseMeshWarning, load_scene, subdivide_scene  # noqa: E402
from wavetensor.relight._scene import Scene, default_camera  # noqa: E402
from wavetensor.relight._view import check_mesh_detail, rotated_envmap, set_camera  # noqa: E402

TINY = ["--size", "4", "--n", "8", "--image-size", "64x48", "--no-progress"]


def _box():
    """An 8-vertex ground box: the coarse mesh of the issue (no contact shadow possible)."""
    import trimesh

    return Scene.from_trimesh(trimesh.creation.box(extents=(2.0, 0.2, 2.0)), name="box")


def test_coarse_mesh_warns_and_subdivision_fixes_it():
    box = _box()
    with pytest.warns(CoarseMeshWarning, match="subdivide"):
        info = check_mesh_detail(box, 8)
    assert info["coarse"] and info["max_edge"] > info["shadow_detail"]
    fine = subdivide_scene(box, 3)
    assert len(fine.faces) == 64 * len(box.faces)
    np.testing.assert_allclose(fine.vertices.min(0), box.vertices.min(0), atol=1e-12)
    np.testing.assert_allclose(fine.vertices.max(0), box.vertices.max(0), atol=1e-12)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        assert not check_mesh_detail(fine, 8)["coarse"]
    with pytest.raises(ValueError, match="subdivide"):
        subdivide_scene(box, -1)


def test_default_scene_does_not_warn():
    scene = load_scene("knot", size=64)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        assert not check_mesh_detail(scene, 32)["coarse"]


def test_camera_angles_and_map_rotation():
    from wavetensor.relight import sky_envmap
    from wavetensor.relight._precompute import rotate_envmap

    scene = load_scene("knot", size=8)
    moved = set_camera(scene, (10.0, 120.0))
    ref = default_camera(scene.vertices, elevation=10.0, azimuth=120.0,
                         image_size=scene.camera.image_size)
    np.testing.assert_allclose(moved.camera.position, ref.position)
    with pytest.raises(ValueError, match="elevation"):
        set_camera(scene, (95.0, 0.0))
    L = sky_envmap(8)
    assert rotated_envmap(L, 360.0) is L
    np.testing.assert_array_equal(rotated_envmap(L, 90.0), rotate_envmap(L, 90.0))


def test_relight_cli_view_options(tmp_path, capsys):
    from wavetensor.relight._envmap import read_image

    out_a, out_b = tmp_path / "a", tmp_path / "b"
    base = ["relight", *TINY, "--families", "haar,haar,haar", "--l-budget", "16", "--json"]
    assert main(base + ["--out", str(out_a)]) == 0
    a = json.loads(capsys.readouterr().out)
    assert main(base + ["--out", str(out_b), "--exposure", "1", "--camera", "30,200",
                        "--rotate-env", "45", "--subdivide", "1"]) == 0
    b = json.loads(capsys.readouterr().out)
    assert b["exposure"] == 1.0 and b["rotate_env"] == 45.0 and b["mesh"]["subdivide"] == 1
    assert b["vertices"] > a["vertices"] and b["camera"]["position"] != a["camera"]["position"]
    # exposure brightens the PNG only: same camera and map, exposure 0 vs 2
    out_c = tmp_path / "c"
    assert main(base + ["--out", str(out_c), "--exposure", "2"]) == 0
    capsys.readouterr()
    exr_a = read_image(out_a / "ground_truth.exr")
    exr_c = read_image(out_c / "ground_truth.exr")
    np.testing.assert_array_equal(exr_a, exr_c)
    png_a = read_image(out_a / "ground_truth.png", linear=False)
    png_c = read_image(out_c / "ground_truth.png", linear=False)
    assert png_c.mean() > png_a.mean()
    assert main(["relight", *TINY, "--camera", "x,y"]) == 2
    assert "ELEVATION,AZIMUTH" in capsys.readouterr().err
