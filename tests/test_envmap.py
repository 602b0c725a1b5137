"""Cube-map convention, solid angles, resampling and image I/O (wavetensor.relight._envmap)."""
from __future__ import annotations

import numpy as np
import pytest

from wavetensor.relight import _envmap as E


def _smooth(d):
    return np.stack([1 + 0.5 * d[..., 0], 1 + 0.3 * d[..., 1] ** 2 + 0.2 * d[..., 2],
                     2 + np.exp(2 * (d[..., 1] - 1))], axis=-1)


@pytest.mark.parametrize("n", [2, 8, 64])
def test_solid_angles_sum_to_4pi(n):
    w = E.cube_solid_angles(n)
    assert w.shape == (6, n, n)
    assert abs(w.sum() - 4 * np.pi) < 1e-12
    assert np.all(w > 0)
    # the centre pixels of a face are the largest, the corners the smallest
    assert w[0].argmax() in {(n // 2 - 1) * n + n // 2 - 1, (n // 2) * n + n // 2}
    assert w[0, 0, 0] == w[0].min()


def test_solid_angles_match_jacobian():
    n = 256
    w = E.cube_solid_angles(n)
    t = E._pixel_coords(n)
    v, u = np.meshgrid(t, t, indexing="ij")
    approx = (2.0 / n) ** 2 * (1 + u * u + v * v) ** -1.5
    assert np.allclose(w[3], approx, rtol=1e-4)


def test_directions_convention():
    n = 4
    d = E.cube_directions(n)
    assert d.shape == (6, n, n, 3)
    assert np.allclose(np.linalg.norm(d, axis=-1), 1.0)
    centres = d[:, 1:3, 1:3].mean(axis=(1, 2))
    centres /= np.linalg.norm(centres, axis=-1, keepdims=True)
    assert np.allclose(centres, [[1, 0, 0], [-1, 0, 0], [0, 1, 0], [0, -1, 0], [0, 0, 1], [0, 0, -1]])
    # +Z face, seen from inside: top row is up (+Y), right column is -X (right-handed, Y up)
    assert d[4, 0, :, 1].min() > 0 and d[4, :, -1, 0].max() < 0
    # round trip direction -> (face, u, v)
    face, u, v = E.direction_to_cube(d)
    t = E._pixel_coords(n)
    assert np.all(face == np.arange(6)[:, None, None])
    assert np.allclose(u, t[None, None, :]) and np.allclose(v, t[None, :, None])


def test_sample_cube_is_exact_at_pixel_centres_and_seamless():
    rng = np.random.default_rng(0)
    cube = rng.random((6, 8, 8, 2))
    assert np.allclose(E.sample_cube(cube, E.cube_directions(8)), cube)
    # a smooth function is interpolated accurately everywhere, including across face edges
    n = 32
    cube = _smooth(E.cube_directions(n))
    d = rng.normal(size=(2000, 3))
    d /= np.linalg.norm(d, axis=1, keepdims=True)
    assert np.abs(E.sample_cube(cube, d) - _smooth(d)).max() < 5e-3


def test_latlong_cube_latlong_round_trip():
    H = 64
    img = _smooth(E.latlong_directions(H))
    cube = E.resample_envmap(img, 32)
    assert cube.shape == (6, 32, 32, 3)
    back = E.cube_to_latlong(cube, H)
    assert back.shape == img.shape
    assert np.abs(back - img).max() < 5e-3
    assert np.abs(back - img).mean() < 5e-4


def test_cross_and_latlong_agree():
    cube = E.sky_envmap(16)
    cross = E.cube_to_cross(cube)
    assert cross.shape == (48, 64, 3)
    assert np.allclose(E.resample_envmap(cross, 16, supersample=1), cube, atol=1e-12)
    # the same environment given as lat-long or as a cross gives the same cube map
    a = E.resample_envmap(E.cube_to_latlong(cube, 64), 16)
    b = E.resample_envmap(E.cube_to_cross(E.sky_envmap(64)), 16)
    assert np.abs(a - b).max() < 0.03 * cube.max()


def test_procedural_maps():
    sky, sun = E.sky_envmap(8), E.sun_envmap(16)
    assert sky.shape == (6, 8, 8, 3) and sun.shape == (6, 16, 16, 3)
    assert np.all(sky > 0) and np.all(sun > 0)
    # sky is smooth: small relative jumps between neighbours; sun is sharp: huge dynamic range
    assert np.abs(np.diff(sky, axis=2)).max() < 0.5 * sky.max()
    assert sun.max() / np.median(sun) > 100
    up = E.cube_directions(8)[..., 1] > 0
    assert sky[up].mean() > sky[~up].mean()


def test_load_envmap_builtins():
    assert np.array_equal(E.load_envmap("sky", 4), E.sky_envmap(4))
    assert np.all(E.load_envmap("constant", 2) == 1.0)
    pytest.importorskip("skimage")
    coffee = E.load_envmap("skimage:coffee", 4)
    assert coffee.shape == (6, 4, 4, 3) and 0 <= coffee.min() and coffee.max() <= 1
    with pytest.raises(ValueError, match="no bundled image"):
        E.skimage_envmap("nonexistent_picture", 4)


def test_tonemap_and_srgb():
    x = np.linspace(0, 1, 101)
    assert np.allclose(E.srgb_to_linear(E.linear_to_srgb(x)), x, atol=1e-12)
    t = E.tonemap(np.array([0.0, 1.0, 1e6]))
    assert t[0] == 0 and 0 < t[1] < 1 and t[2] <= 1
    with pytest.raises(ValueError, match="tonemap"):
        E.tonemap(x, "filmic")


def test_write_read_exr_png(tmp_path):
    pytest.importorskip("OpenImageIO")
    rng = np.random.default_rng(1)
    img = rng.random((16, 32, 3)) * 4
    p = E.write_image(tmp_path / "a.exr", img)
    back = E.read_image(p)
    assert np.allclose(back, img, rtol=1e-6)                       # float32 storage
    hdr = E.read_image(E.write_image(tmp_path / "a.hdr", img))
    # RGBE: 8-bit mantissas under a shared exponent
    assert np.all(np.abs(hdr - img) <= img.max(axis=-1, keepdims=True) / 64)
    ldr = rng.random((16, 32, 3))
    png = E.read_image(E.write_image(tmp_path / "a.png", ldr, tonemap_method="exposure"))
    assert np.abs(png - ldr).max() < 0.02                          # sRGB 8-bit round trip
    # a whole environment map through a file: lat-long EXR, cross PNG
    ll = _smooth(E.latlong_directions(32))
    E.write_image(tmp_path / "smooth.exr", ll)
    got = E.read_envmap(tmp_path / "smooth.exr", 8)
    assert got.shape == (6, 8, 8, 3)
    assert np.allclose(got, E.resample_envmap(ll, 8), rtol=1e-6)
    cube = E.sky_envmap(8)
    E.write_latlong(tmp_path / "sky.exr", cube, height=32)
    got = E.read_envmap(tmp_path / "sky.exr", 8)
    assert np.abs(got - cube).max() < 0.06 * cube.max()       # two resamplings at n = 8
    E.write_image(tmp_path / "cross.png", E.cube_to_cross(cube / cube.max()),
                  tonemap_method="exposure")
    got = E.read_envmap(tmp_path / "cross.png", 8)
    assert np.abs(got - cube / cube.max()).max() < 0.05


def test_errors(tmp_path):
    with pytest.raises(FileNotFoundError, match="does not exist"):
        E.read_envmap(tmp_path / "missing.exr", 8)
    with pytest.raises(ValueError, match="unsupported image type"):
        E.read_envmap(tmp_path / "x.tiff", 8)
    with pytest.raises(ValueError, match="power of two"):
        E.cube_solid_angles(12)
    with pytest.raises(ValueError, match="power of two"):
        E.resample_envmap(np.ones((8, 16, 3)), 6)
    with pytest.raises(ValueError, match="aspect"):
        E.resample_envmap(np.ones((10, 16, 3)), 8)
    with pytest.raises(ValueError, match="unsupported output"):
        E.write_image(tmp_path / "x.bmp", np.ones((2, 2, 3)))
    pytest.importorskip("OpenImageIO")
    E.write_image(tmp_path / "square.exr", np.ones((8, 8, 3)))
    with pytest.raises(ValueError, match="aspect"):
        E.read_envmap(tmp_path / "square.exr", 8)


def test_latlong_solid_angles():
    om = E.latlong_solid_angles(16)
    assert om.shape == (16, 32)
    assert abs(om.sum() - 4 * np.pi) < 1e-13
    # against a fine midpoint rule in elevation, per row
    t = np.linspace(0, 1, 20001)
    for r in (0, 5, 15):
        th = np.pi * (0.5 - (r + t) / 16)
        assert abs(om[r, 0] - np.trapezoid(np.cos(th), t) * np.pi / 16 * 2 * np.pi / 32) < 1e-9


def test_small_sun_keeps_its_energy_anywhere():
    """A 0.5 deg sun at 1e5 x the sky, at 10 positions (poles, face centres, edges, corners,
    random): its energy in the cube map (Σ_x ΔL_x dω_x) equals the source's (Σ_t ΔL_t ω_t)
    to 1 %, and it stays local (99 % within 3 pixels of the sun).  The former bilinear
    gather misses texels and fails this."""
    H, n = 256, 16                 # texels below a quarter of a pixel: the energy-exact path
    dirs = E.latlong_directions(H)
    om = E.latlong_solid_angles(H)
    dw = E.cube_solid_angles(n)
    cd = E.cube_directions(n)
    sky = np.ones((H, 2 * H))
    base = E.resample_envmap(sky, n)
    rng = np.random.default_rng(7)
    suns = [[0, 1, 0], [0, -1, 0], [1, 0, 0], [0, 0, -1], [1, 1, 0], [1, 1, 1], [-1, 0.3, 1]]
    suns += list(rng.standard_normal((3, 3)))
    worst_bilinear = 0.0
    for s in suns:
        s = np.asarray(s, float) / np.linalg.norm(s)
        sun = dirs @ s > np.cos(np.radians(0.5))
        img = sky.copy()
        img[sun] += 1e5
        want = 1e5 * om[sun].sum()
        extra = (E.resample_envmap(img, n) - base) * dw
        assert abs(extra.sum() / want - 1) < 1e-2
        near = cd @ s > np.cos(3 * 2.0 / n)
        assert extra[near].sum() / want > 0.99
        bil = (E.resample_envmap(img, n, method="bilinear")
               - E.resample_envmap(sky, n, method="bilinear")) * dw     # the former way
        worst_bilinear = max(worst_bilinear, abs(bil.sum() / want - 1))
    assert worst_bilinear > 1e-2


def test_constant_map_and_round_trips():
    """Constant maps stay constant; cube <-> cross is exact; lat-long -> cube -> lat-long and
    cross -> cube at another size keep energy."""
    c = E.resample_envmap(np.full((512, 1024), 2.0), 32)
    dw = E.cube_solid_angles(32)
    assert abs((c * dw).sum() / (8 * np.pi) - 1) < 1e-12            # energy exact
    assert np.abs(c[:, 1:-1, 1:-1] - 2).max() < 2 * 2e-3             # interior
    assert np.abs(c - 2).max() < 2 * 3e-2                            # along face edges
    cube = E.sky_envmap(16)
    assert np.array_equal(E.resample_envmap(E.cube_to_cross(cube), 16), cube)
    coarse = E.resample_envmap(E.cube_to_cross(cube), 8)             # exact area weights
    w16, w8 = E.cube_solid_angles(16), E.cube_solid_angles(8)
    assert abs((coarse * w8[..., None]).sum() / (cube * w16[..., None]).sum() - 1) < 1e-13
    ones = E.resample_envmap(np.ones((24, 32)), 16)                  # a cross of side 8
    assert np.allclose(ones, 1, atol=1e-14, rtol=0)


def test_vertical_cross_and_face_files_round_trip(tmp_path):
    """cube <-> horizontal cross <-> vertical cross <-> six face files, exactly; the vertical
    cross is seamless (-Y's bottom row meets -Z's top row in the image)."""
    cube = E.sky_envmap(16)
    v = E.cube_to_cross(cube, vertical=True)
    assert v.shape == (64, 48, 3)
    assert np.array_equal(E.resample_envmap(v, 16), cube)
    assert np.array_equal(E.resample_envmap(v, 16, layout="vcross"),
                          E.resample_envmap(E.cube_to_cross(cube), 16))
    d = E.cube_to_cross(E.cube_directions(16), vertical=True)
    step = 2 * np.pi / 4 / 16                                   # about one pixel's angle
    seam = np.einsum("ck,ck->c", d[47, 16:32], d[48, 16:32])    # -Y bottom row, -Z top row
    assert np.all(np.arccos(np.clip(seam, -1, 1)) < 1.5 * step)
    down = np.einsum("ck,ck->c", d[31, 16:32], d[32, 16:32])    # +Z bottom, -Y top
    assert np.all(np.arccos(np.clip(down, -1, 1)) < 1.5 * step)
    pytest.importorskip("OpenImageIO")
    paths = E.write_cube_faces(tmp_path / "sky_{face}.exr", cube)
    assert [p.rsplit("_", 1)[1] for p in map(str, paths)] == [
        "px.exr", "nx.exr", "py.exr", "ny.exr", "pz.exr", "nz.exr"]
    back = E.read_cube_faces(tmp_path / "sky_{face}.exr", 16)
    assert np.allclose(back, cube, rtol=1e-6)                   # float32 EXR storage
    half = E.read_cube_faces(tmp_path / "sky_{face}.exr", 8)
    w16, w8 = E.cube_solid_angles(16)[..., None], E.cube_solid_angles(8)[..., None]
    assert abs((half * w8).sum() / (cube * w16).sum() - 1) < 1e-6
    with pytest.raises(ValueError, match=r"\{face\}"):
        E.read_cube_faces(tmp_path / "sky.exr", 8)
