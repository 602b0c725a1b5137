"""Wavelet triple-product relighting against the pixel-domain ground truth (wavetensor.relight._relighter)."""
from __future__ import annotations

import numpy as np
import pytest

import wavetensor as wt

if not hasattr(wt, "binding_tensor"):  # pragma: no cover - during development only
    pytest.skip("wt.binding_tensor is not available", allow_module_level=True)

trimesh = pytest.importorskip("trimesh")

from wavetensor.relight import _brdf as Bm  # noqa: E402
from wavetensor.relight import _envmap as E  # noqa: E402
from wavetensor.relight import _pixel as R  # noqa: E402
from wavetensor.relight import _relighter as W  # noqa: E402
from wavetensor.relight import _scene as S  # noqa: E402
from wavetensor.relight import _visibility as Vis  # noqa: E402

N_SIDE = 8


@pytest.fixture(scope="module")
def factors():
    scene = S.procedural_scene(4)
    V = Vis.visibility(scene, N_SIDE, progress=False)
    T = Bm.transport(Bm.Glossy(8.0, specular=0.5, diffuse=0.4), scene.normals,
                     scene.view_directions(), N_SIDE)
    return scene, V, T


def _per_vertex_rel(B, ref):
    err = np.abs(B - ref).max(axis=1)
    den = np.abs(ref).max(axis=1)
    assert np.all(err[den == 0] < 1e-15)          # fully shadowed vertices stay exactly dark
    return (err[den > 0] / den[den > 0]).max()


@pytest.mark.parametrize("families", [("haar", "db3", "db3"), ("haar", "coif5", "sym5"),
                                      ("D4", "haar", "sym4")])
def test_untruncated_equals_ground_truth(factors, families):
    _, V, T = factors
    L = E.sun_envmap(N_SIDE) + E.sky_envmap(N_SIDE)          # sharp and smooth features
    ref = R.ground_truth(V, T, L)
    rl = W.WaveletRelighter(V, T, families)
    B = rl.relight(L)
    assert B.shape == ref.shape == (len(V), 3)
    assert _per_vertex_rel(B, ref) < 1e-10
    assert {"contract_s", "bilinear_s", "total_s"} <= set(rl.last_timing)
    # the tensor-free comparator gives the same numbers, truncated or not
    assert np.allclose(rl.relight(L, method="basis"), ref, rtol=1e-10, atol=1e-14)
    assert np.allclose(rl.relight(L, 20, method="basis"), rl.relight(L, 20), rtol=1e-10,
                       atol=1e-14)
    # scalar lighting and a full budget are the same computation
    assert np.allclose(rl.relight(L[..., 0], l_budget=6 * N_SIDE ** 2), ref[:, 0],
                       rtol=1e-10, atol=1e-14)


def test_random_factors_standard_layout(rng):
    n, P = 4, 5
    V = (rng.random((P, 6, n, n)) > 0.4).astype(np.uint8)
    T = rng.random((P, 6, n, n))
    L = rng.random((6, n, n, 2))
    rl = W.WaveletRelighter(V, T, ("haar", "db2", "coif1"), layout="standard", levels=1)
    assert np.allclose(rl.relight(L), R.ground_truth(V, T, L), rtol=1e-11)


def test_contraction_splits_when_over_the_memory_budget(factors, monkeypatch):
    _, V, T = factors
    L = E.sky_envmap(N_SIDE)
    rl = W.WaveletRelighter(V, T)
    ref = rl.relight(L, 40)
    real = rl.tensor.contract
    calls = []

    def limited(vector, axis):           # a tensor that can only contract 5 coefficients at once
        calls.append(np.count_nonzero(vector))
        if calls[-1] > 5:
            raise wt.MemoryBudgetError("over budget")
        return real(vector, axis)

    monkeypatch.setattr(rl.tensor, "contract", limited)
    # The all-channels path refuses too (its accumulators "exceed" the budget), so the
    # relighter falls back to per-channel contractions, which then split.
    monkeypatch.setattr(rl.tensor, "contract_channels",
                        lambda v, axis: (_ for _ in ()).throw(wt.MemoryBudgetError("over")))
    got = rl.relight(L, 40)
    assert np.allclose(got, ref, rtol=1e-12, atol=1e-15)
    assert max(calls) == 40 and len(calls) > 3 * 8
    calls.clear()
    monkeypatch.setattr(rl.tensor, "contract",
                        lambda v, axis: (_ for _ in ()).throw(wt.MemoryBudgetError("never")))
    with pytest.raises(wt.MemoryBudgetError):
        rl.relight(L, 3)


def test_truncation_trades_accuracy_for_storage(factors):
    _, V, T = factors
    L = E.sky_envmap(N_SIDE)
    ref = R.ground_truth(V, T, L)
    full = W.WaveletRelighter(V, T)
    errs = [np.linalg.norm(full.relight(L, k) - ref) / np.linalg.norm(ref) for k in (4, 16, 64)]
    assert errs[0] > errs[1] > errs[2] > 0
    small = W.WaveletRelighter(V, T, v_budget=16, t_budget=8, tensor=full.tensor)
    assert small.stored_per_vertex <= 24 < full.stored_per_vertex
    assert np.all(np.diff(small.Vc.indptr) <= 16) and np.all(np.diff(small.Tc.indptr) <= 8)
    err = np.linalg.norm(small.relight(L) - ref) / np.linalg.norm(ref)
    assert 0 < err < 0.5


def test_truncation_helpers(rng):
    x = rng.normal(size=(4, 10))
    t = W.truncate_rows(x, 3)
    dense = t.toarray()
    for row, full in zip(dense, x):
        kept = np.flatnonzero(row)
        assert len(kept) == 3
        assert np.abs(full[kept]).min() >= np.sort(np.abs(full))[-3]
        assert np.array_equal(row[kept], full[kept])
    assert np.array_equal(W.truncate_rows(x, None).toarray(), x)
    c = rng.normal(size=(10, 3))
    g = W.truncate_global(c, 2)
    kept = np.flatnonzero(np.any(g != 0, axis=1))
    assert len(kept) == 2
    assert set(kept) == set(np.argsort(np.linalg.norm(c, axis=1))[-2:])


def test_truncation_ties_broken_by_index(rng):
    """Magnitude, then index: the same set as a stable sort by decreasing magnitude, for
    rows full of equal magnitudes (as Haar coefficients of binary visibility are)."""
    x = rng.choice([-1.0, -0.5, 0.0, 0.5, 1.0], size=(50, 64))
    for budget in (1, 5, 17, 40):
        got = W.truncate_rows(x, budget).toarray()
        order = np.argsort(-np.abs(x), axis=1, kind="stable")[:, :budget]
        want = np.zeros_like(x)
        np.put_along_axis(want, order, np.take_along_axis(x, order, axis=1), axis=1)
        assert np.array_equal(got, want)
        c = x[:, :3]
        g = W.truncate_global(c, budget)
        keep = np.argsort(-np.linalg.norm(c, axis=1), kind="stable")[:budget]
        want = np.zeros_like(c)
        want[keep] = c[keep]
        assert np.array_equal(g, want)
    # permuting equal-magnitude entries never changes which indices are kept
    row = np.ones((1, 16))
    assert np.array_equal(np.flatnonzero(W.truncate_rows(row, 4).toarray()), [0, 1, 2, 3])


def test_errors(factors):
    _, V, T = factors
    with pytest.raises(ValueError, match="at least one"):
        W.WaveletRelighter(V, T, v_budget=0)
    with pytest.raises(TypeError, match="integer"):
        W.truncate_global(np.ones(4), 2.5)
    with pytest.raises(ValueError, match="three"):
        W.WaveletRelighter(V, T, ("haar", "db3"))
    rl = W.WaveletRelighter(V[:2], T[:2])
    with pytest.raises(ValueError, match="families"):
        W.WaveletRelighter(V, T, ("haar", "haar", "haar"), tensor=rl.tensor)
    with pytest.raises(ValueError, match="lighting"):
        rl.relight(np.ones((6, 4, 4, 3)))
    with pytest.raises(ValueError, match="method"):
        rl.relight(E.sky_envmap(N_SIDE), method="dense")


@pytest.mark.parametrize("families", [("haar", "db3", "db3"), ("haar", "coif5", "sym5"),
                                      ("D4", "haar", "sym4")])
def test_interval_bases_untruncated_equal_ground_truth(factors, families):
    """Boundary-adapted faces (no wrap): the factored contraction with nothing truncated is
    the pixel-domain sum to round-off, for mixed bases."""
    _, V, T = factors
    L = E.sun_envmap(N_SIDE) + E.sky_envmap(N_SIDE)
    ref = R.ground_truth(V, T, L)
    rl = W.WaveletRelighter(V, T, families, boundary="interval")
    B = rl.relight(L, method="basis")
    assert _per_vertex_rel(B, ref) < 1e-10
    # the encoded rows are the interval transforms, not the periodized ones
    fam_t = wt.canonical(families[1])
    c = wt.forward(T[:1], fam_t, shape=(6, N_SIDE, N_SIDE), boundary="interval")
    assert np.allclose(rl.Tc[[0]].toarray(), c, atol=1e-14)
    # the interval binding tensor gives the same numbers (issue #11)
    assert _per_vertex_rel(rl.relight(L, method="tensor"), ref) < 1e-10
    assert rl.tensor.boundary == "interval"


@pytest.mark.parametrize("families", [("haar", "db3", "db3"), ("D4", "haar", "sym4")])
@pytest.mark.parametrize("budgets", [(None, None, 20), (12, 10, 7)], ids=str)
def test_interval_tensor_and_factored_routes_agree(factors, families, budgets):
    """Truncated V, T and L on interval faces: M through the interval binding tensor and
    through the factored contraction are the same matrix, so B agrees to round-off."""
    _, V, T = factors
    L = E.sun_envmap(N_SIDE) + E.sky_envmap(N_SIDE)
    bv, bt, bl = budgets
    rl = W.WaveletRelighter(V, T, families, bv, bt, boundary="interval")
    a = rl.relight(L, bl, method="tensor")
    b = rl.relight(L, bl, method="basis")
    scale = np.abs(b).max()
    assert np.abs(a - b).max() <= 1e-12 * scale


def test_interval_haar_is_the_haar_closed_form(factors):
    _, V, T = factors
    L = E.sky_envmap(N_SIDE)
    a = W.WaveletRelighter(V, T, ("haar",) * 3, 16, 16).relight(L, 16, method="haar")
    b = W.WaveletRelighter(V, T, ("haar",) * 3, 16, 16, boundary="interval").relight(
        L, 16, method="haar")
    assert np.array_equal(a, b)


def test_interval_refuses_a_periodized_tensor(factors):
    _, V, T = factors
    rl = W.WaveletRelighter(V[:2], T[:2])
    with pytest.raises(ValueError, match="tensor boundary 'periodic' differs"):
        W.WaveletRelighter(V, T, tensor=rl.tensor, boundary="interval")
    with pytest.raises(ValueError, match="boundary='edge'"):
        W.WaveletRelighter(V, T, boundary="edge")


def test_reference_error_of_the_ground_truth(factors):
    """The pixel truth at n against 2n (and 4n) on a sample: a small positive number, and an
    honest None for a map given as an array at one size."""
    from wavetensor.relight._reference import reference_error
    scene = factors[0]
    brdf = Bm.Glossy(8.0, specular=0.5, diffuse=0.4)
    r2 = reference_error(scene, 4, brdf, "sky", sample=32)
    r4 = reference_error(scene, 4, brdf, "sky", factor=4, sample=32)
    assert r2["against_n"] == 8 and r4["against_n"] == 16
    assert 0 < r2["vertex_relative_l2"] < 0.5 and 0 < r4["vertex_relative_l2"] < 0.5
    arr = reference_error(scene, 4, brdf, E.sky_envmap(4))
    assert arr["vertex_relative_l2"] is None and "array" in arr["note"]
    with pytest.raises(ValueError, match="factor"):
        reference_error(scene, 4, brdf, "sky", factor=3)
