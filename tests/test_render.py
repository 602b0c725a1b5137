"""Rendering per-vertex radiance and comparison figures (wavetensor.relight._render)."""
from __future__ import annotations

import numpy as np
import pytest

pytest.importorskip("trimesh")

from wavetensor.relight import _render as Rd  # noqa: E402
from wavetensor.relight import _scene as S  # noqa: E402


@pytest.fixture(scope="module")
def scene():
    s = S.procedural_scene(8)
    s.camera.image_size = (64, 48)
    return s


def _colors(scene):
    # a smooth function of position: interpolation is the only difference between renderers
    v = scene.vertices
    return np.stack([0.5 + v[:, 0], 0.5 + v[:, 2], 0.2 + 2 * (v[:, 1] - v[:, 1].min())], -1)


def test_raycast_interpolates_vertex_colours(scene):
    c = _colors(scene)
    img, mask = Rd.render(scene, c, "raycast")
    assert img.shape == (48, 64, 3) and mask.shape == (48, 64)
    assert 0.2 < mask.mean() < 0.9
    assert np.all(img[~mask] == 0)
    assert img[mask].min() >= c.min(axis=0).min() - 1e-12 and img[mask].max() <= c.max() + 1e-12
    # a constant colour renders exactly
    const, m2 = Rd.render(scene, np.full((scene.n_vertices, 3), 0.25), "raycast")
    assert np.array_equal(m2, mask) and np.allclose(const[mask], 0.25)


def test_pyvista_matches_raycast(scene):
    pytest.importorskip("pyvista")
    c = _colors(scene)
    a, ma = Rd.render(scene, c, "pyvista")
    b, mb = Rd.render(scene, c, "raycast")
    assert a.shape == b.shape and a.dtype == np.float64
    assert np.mean(ma != mb) < 0.01                      # same camera, same silhouette
    both = ma & mb
    assert np.median(np.abs(a - b)[both]) < 0.01 * c.max()


def test_comparison_figure(scene, tmp_path):
    pytest.importorskip("matplotlib")
    c = _colors(scene)
    gt, mask = Rd.render(scene, c, "raycast")
    rows = {"Haar": [gt * 0.8, gt * 0.9, gt], "D6": [gt * 0.95, gt, gt]}
    fig = Rd.comparison_figure(gt, rows, [16, 64, 128], path=tmp_path / "fig.png", mask=mask)
    assert (tmp_path / "fig.png").stat().st_size > 1000
    texts = [t.get_text() for ax in fig.axes for t in (ax.title, ax.xaxis.label)]
    assert "16 coefficients" in texts and "L2 = 0.2" in texts and "ground truth" in texts
    with pytest.raises(ValueError, match="columns"):
        Rd.comparison_figure(gt, {"Haar": [gt]}, [16, 64])


def test_errors(scene):
    with pytest.raises(ValueError, match="colors"):
        Rd.render(scene, np.ones((3, 3)), "raycast")
    with pytest.raises(ValueError, match="method"):
        Rd.render(scene, _colors(scene), "opengl")
