"""Light and camera changing every frame (wavetensor.relight.dynamic, issue 21).

References: the exact per-view pixel sum sum_x V T(omega_o) L with the clamped transport of
wavetensor.relight.transport (independent of the table's n-linear form), numpy versions of the
C kernels, and wt.forward for the fused Haar products.  Tolerances: 1e-10 relative for sums of
a few thousand float64 products (round-off ~1e-15; the margin covers the transforms)."""
from __future__ import annotations

import concurrent.futures

import numpy as np
import pytest

pytest.importorskip("trimesh")
pytest.importorskip("embreex")

from wavetensor import forward  # noqa: E402
from wavetensor.relight import Camera, load_envmap, load_scene, make_brdf, visibility  # noqa: E402
from wavetensor.relight.dynamic import (  # noqa: E402
    ViewRelighter,
    build_table,
    encode_visibility,
    reflect,
    table_truth,
    view_directions,
    view_truth,
)

pytestmark = pytest.mark.app
N_SIDE = 4


@pytest.fixture(scope="module")
def scene_data():
    scene = load_scene("knot", size=8)
    V = visibility(scene, N_SIDE, progress=False)
    L = load_envmap("sky", N_SIDE)
    return scene, V, L


def _rel(a, b):
    return float(np.abs(a - b).max() / np.abs(b).max())


CASES = [(("haar",) * 3, "periodic", ("haar", "entry", "basis", "tensor")),
         (("haar", "db3", "db3"), "interval", ("entry", "basis")),
         (("haar", "db2", "db3"), "periodic", ("entry", "basis", "tensor")),
         (("db2", "db2", "haar"), "periodic", ("entry", "basis"))]


@pytest.mark.parametrize("brdf", ["lambert", "glossy"])
@pytest.mark.parametrize("fams,boundary,methods", CASES)
def test_every_route_is_the_exact_per_view_sum(scene_data, brdf, fams, boundary, methods):
    scene, V, L = scene_data
    brdf = make_brdf(brdf, **({"exponent": 8.0} if brdf == "glossy" else {}))
    table = build_table(brdf, fams[1], n=N_SIDE, resolution=4, budget=None,
                        boundary=boundary, progress=False)
    Vc = encode_visibility(V, fams[0], None, boundary)
    rl = ViewRelighter(Vc, table, scene.normals, scene.vertices, fams, boundary=boundary,
                       lookup="exact")
    for azimuth in (35.0, 95.0):
        cam = _camera(scene, azimuth)
        truth = view_truth(V, scene.normals, view_directions(scene.vertices, cam), brdf, L)
        for m in methods:
            B = rl.relight(L, None, camera=cam, method=m)
            assert _rel(B, truth) < 1e-10, (m, azimuth)


def _camera(scene, azimuth, elevation=25.0):
    from wavetensor.relight._view import set_camera

    return set_camera(scene, (elevation, azimuth)).camera


def test_nodes_of_the_table_are_looked_up_exactly(scene_data):
    """Views whose mirror directions are table nodes: nearest and smooth lookups give the
    exact-lookup numbers (the smooth weights are (1, 0, 0, 0) at a pixel centre)."""
    scene, V, L = scene_data
    brdf = make_brdf("glossy", exponent=16.0)
    table = build_table(brdf, "haar", n=N_SIDE, resolution=4, budget=20, progress=False)
    rng = np.random.default_rng(3)
    q = rng.integers(0, table.shared, scene.n_vertices)      # the specular entries
    r = table.axes[q]
    views = reflect(scene.normals, r)        # reflection is an involution: reflect(v) = r
    Vc = encode_visibility(V, "haar", 24)
    out = {}
    for lookup in ("exact", "nearest", "smooth"):
        rl = ViewRelighter(Vc, table, scene.normals, scene.vertices, ("haar",) * 3,
                           lookup=lookup)
        out[lookup] = rl.relight(L, 32, views=views)
        if lookup != "exact":
            _, e, w, _ = table.lookup(scene.normals, views, lookup)
            assert np.all(e[:, -1] == table.shared) and np.all(w[:, -1] == 1.0)
            e, w = e[:, :-1], w[:, :-1]                         # the lobes around r
            assert np.array_equal(e[np.arange(len(e)), np.argmax(w, axis=1)], q)
    assert _rel(out["nearest"], out["exact"]) < 1e-12
    assert _rel(out["smooth"], out["exact"]) < 1e-12


def test_table_error_falls_with_resolution(scene_data):
    """The untruncated table's error against the exact per-view sum shrinks as the grid of
    mirror directions is refined (smooth lookup), and nearest is worse than smooth."""
    scene, V, L = scene_data
    brdf = make_brdf("glossy", exponent=8.0)
    cam = _camera(scene, 60.0)
    views = view_directions(scene.vertices, cam)
    truth = view_truth(V, scene.normals, views, brdf, L)
    errs = {}
    for m in (2, 4, 8, 16):
        table = build_table(brdf, "haar", n=N_SIDE, resolution=m, budget=None, progress=False)
        for lookup in ("nearest", "smooth"):
            _, e, w, a = table.lookup(scene.normals, views, lookup)
            B = table_truth(V, table, e, w, a, L)
            errs[m, lookup] = np.linalg.norm(B - truth) / np.linalg.norm(truth)
    assert errs[16, "smooth"] < errs[4, "smooth"] < errs[2, "smooth"]
    assert errs[16, "smooth"] < 0.25 * errs[2, "smooth"]
    assert errs[16, "smooth"] < errs[16, "nearest"]


def test_c_kernels_match_numpy():
    from wavetensor._ext import _relight_ext

    rng = np.random.default_rng(7)
    P, K, Q, B, C, n, H = 37, 3, 11, 5, 3, 4, 2
    N = 6 * n * n
    e = rng.integers(0, Q, (P, K)).astype(np.int64)
    w = rng.random((P, K))
    a = rng.standard_normal((P, C))
    tidx = np.sort(rng.choice(N, (Q, B)), axis=1).astype(np.int32)
    tval = rng.standard_normal((Q, B, C))
    oi, ov = np.empty(P * K * B, np.int64), np.empty(P * K * B)
    _relight_ext.table_rows(e, w, a, tidx, tval, oi, ov, 2)
    ref_v = (w[:, :, None] * np.einsum("pkbc,pc->pkb", tval[e], a)).ravel()
    assert np.array_equal(oi, tidx[e].ravel())
    assert np.allclose(ov, ref_v, rtol=1e-14, atol=1e-14)
    # the gather, with some slots skipped
    vp = np.arange(0, P * 4 + 1, 4, dtype=np.int64)
    vi = rng.integers(0, N, P * 4).astype(np.int64)
    vd = rng.standard_normal(P * 4)
    U = 6
    slot = np.where(rng.random((P, K)) < 0.2, -1, rng.integers(0, U, (P, K))).astype(np.int64)
    G = rng.standard_normal((U, N, C, H))
    out = np.zeros((P, H))
    _relight_ext.entry_gather(vp, vi, vd, slot, w, a, G, out, 2)
    ref = np.zeros((P, H))
    for p in range(P):
        for k in range(K):
            if slot[p, k] < 0:
                continue
            for c in range(C):
                g = G[slot[p, k]][vi[vp[p]:vp[p + 1]], c]          # (4, H)
                ref[p] += w[p, k] * a[p, c] * (vd[vp[p]:vp[p + 1]] @ g)
    assert np.allclose(out, ref, rtol=1e-13, atol=1e-13)
    # the fused Haar products against wt.forward of the pixel products
    E = rng.standard_normal((U, C, N))
    Lp = rng.standard_normal((H, N))
    G2 = np.empty((U, N, C, H))
    _relight_ext.entry_products_haar(E, Lp, n, G2, 2)
    Y = (E[:, :, None, :] * Lp[None, None]).reshape(-1, 6, n, n)
    ref = forward(Y, "haar", shape=(6, n, n)).reshape(U, C, H, N).transpose(0, 3, 1, 2)
    assert np.allclose(G2, ref, rtol=1e-13, atol=1e-13)
    with pytest.raises(ValueError, match="outside the table"):
        bad = e.copy()
        bad[0, 0] = Q
        _relight_ext.table_rows(bad, w, a, tidx, tval, oi, ov, 1)


def test_threads_give_the_same_frames(scene_data):
    """The kernels run without the GIL: frames from two threads at once are the frames of
    one thread."""
    scene, V, L = scene_data
    table = build_table("glossy", "db3", n=N_SIDE, resolution=4, budget=24,
                        boundary="interval", progress=False)
    rl = ViewRelighter(encode_visibility(V, "haar", 24), table, scene.normals,
                       scene.vertices, ("haar", "db3", "db3"), boundary="interval")
    cams = [_camera(scene, a) for a in (0.0, 30.0, 60.0, 90.0)]
    serial = [rl.relight(L, 32, camera=c, method="entry") for c in cams]
    with concurrent.futures.ThreadPoolExecutor(2) as pool:
        par = list(pool.map(lambda c: rl.relight(L, 32, camera=c, method="entry"), cams))
    for a, b in zip(serial, par):
        assert np.array_equal(a, b)


def test_bad_input_is_refused(scene_data):
    scene, V, L = scene_data
    with pytest.raises(ValueError, match="Blinn"):
        build_table("blinn", "haar", n=N_SIDE, resolution=2)
    with pytest.raises(ValueError, match="array"):
        build_table(make_brdf("glossy", specular=np.ones(3)), "haar", n=N_SIDE)
    with pytest.raises(ValueError, match="power of two"):
        build_table("glossy", "haar", n=N_SIDE, resolution=3)
    with pytest.raises(ValueError, match="budget"):
        build_table("glossy", "haar", n=N_SIDE, resolution=2, budget=0)
    table = build_table("glossy", "haar", n=N_SIDE, resolution=2, budget=8, progress=False)
    Vc = encode_visibility(V, "haar", 8)
    with pytest.raises(ValueError, match="families\\[1\\]"):
        ViewRelighter(Vc, table, scene.normals, scene.vertices, ("haar", "db3", "db3"))
    with pytest.raises(ValueError, match="one per visibility row"):
        ViewRelighter(Vc, table, scene.normals[:-1], scene.vertices, ("haar",) * 3)
    rl = ViewRelighter(Vc, table, scene.normals, scene.vertices, ("haar",) * 3)
    with pytest.raises(ValueError, match="split"):
        rl.relight(L, 8, camera=scene.camera, method="split")
    with pytest.raises(ValueError, match="one of the two"):
        rl.relight(L, 8)
    with pytest.raises(ValueError, match="finite"):
        rl.relight(L, 8, camera=Camera(position=np.array([np.nan, 0, 1]),
                                       focal_point=np.zeros(3)))


def test_thread_count_does_not_change_the_numbers(scene_data):
    """Same inputs, same numbers whatever the thread count (the grouped route sums each
    vertex's slots in a fixed order)."""
    import wavetensor as wt

    scene, V, L = scene_data
    table = build_table("glossy", "db3", n=N_SIDE, resolution=4, budget=24,
                        boundary="interval", progress=False)
    rl = ViewRelighter(encode_visibility(V, "haar", 24), table, scene.normals,
                       scene.vertices, ("haar", "db3", "db3"), boundary="interval")
    before = wt.get_threads()
    try:
        out = []
        for t in (1, 2, 3):
            wt.set_threads(t)
            out.append(rl.relight(L, 32, camera=scene.camera, method="entry"))
    finally:
        wt.set_threads(before)
    assert np.array_equal(out[0], out[1]) and np.array_equal(out[0], out[2])
