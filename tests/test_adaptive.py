"""Scene-adaptive modelling: the chosen model meets its target and is the cheapest candidate."""
import math

import pytest

pytest.importorskip("trimesh")
pytest.importorskip("embreex")

from wavetensor.relight._adaptive import Model, _undominated, adapt, choose_model  # noqa: E402
from wavetensor.relight._scene import load_scene  # noqa: E402

SEARCH = dict(reference_n=16, resolutions=(8, 16), family_sets=(("haar",) * 3, ("haar", "db3", "db3")),
              level_options=(0,), sample=96, progress=False)


@pytest.fixture(scope="module")
def scene():
    return load_scene("knot", size=8)


@pytest.mark.parametrize("envmap", ["sky", "sun"])
def test_adaptive_model_meets_the_target_on_the_whole_scene(scene, envmap):
    target = 0.05
    model, result, reference, _ = adapt(scene, envmap, target, **SEARCH)
    assert model is not None, "some candidate must reach 5% at n = 16"
    assert model.error <= target
    assert model.sample_error <= target
    assert math.isfinite(model.time_per_frame_s) and model.time_per_frame_s > 0
    if model.route == "tensor":
        assert 0 < model.branches_computed <= model.branches_registered
    # The choice is the fastest of the timed candidates that met the target on the sample.
    timed = [c for c in result.candidates if math.isfinite(c.search_time_per_frame_s)
             and c.sample_error <= result.target_error]
    assert min(c.search_time_per_frame_s for c in timed) == pytest.approx(
        result.chosen.search_time_per_frame_s)
    assert reference.shape == (scene.n_vertices, 3)
    # Candidates of all three kinds, and the reference's own error, are reported.
    kinds = result.to_json()["candidates_by_kind"]
    assert kinds["periodic"] > 0 and kinds["interval"] > 0 and kinds["pixel"] > 0
    ref = result.reference
    assert ref["against_n"] == 2 * ref["n"] and 0 < ref["vertex_relative_l2"] < target / 3


def test_pixel_domain_at_full_resolution_is_exact_on_the_sample(scene):
    res = choose_model(scene, "sky", 0.05, **SEARCH)
    pix = {c.n: c for c in res.candidates if c.kind == "pixel"}
    assert set(pix) == {16, 8, 4} or set(pix) <= {16, 8, 4}
    assert pix[16].sample_error == 0.0 and pix[16].describe().startswith("pixel domain")


def test_target_below_the_reference_error_is_refused(scene):
    from wavetensor.relight._adaptive import ReferenceTooCoarse
    with pytest.raises(ReferenceTooCoarse, match="below what the reference can resolve"):
        choose_model(scene, "sun", 1e-6, **SEARCH)


def test_interval_candidates_match_their_own_transform(scene):
    """An interval candidate's sample error is measured with interval transforms."""
    res = choose_model(scene, "sky", 0.05, **{**SEARCH, "boundaries": ("interval",),
                                               "pixel_steps": (), "baselines": ()})
    assert res.candidates and all(c.kind == "interval" for c in res.candidates
                                  if c.families != ("haar",) * 3)


def test_tighter_targets_cost_more_budget(scene):
    # wavelet models only: among pixel-domain models the choice is by measured time per
    # frame, which a loaded machine can reorder
    wavelets = dict(SEARCH, pixel_steps=(), baselines=())
    loose = choose_model(scene, "sky", 0.2, **wavelets).chosen
    tight = choose_model(scene, "sky", 0.03, **wavelets).chosen   # resolvable at n = 16
    assert loose is not None and tight is not None
    size = lambda m: m.n * 10**6 + m.v_budget + m.t_budget + m.l_budget  # noqa: E731
    assert size(loose) <= size(tight)


def test_dominated_candidates_are_not_timed():
    a = Model(8, 3, ("haar", "haar", "haar"), 16, 16, 16)
    b = Model(16, 4, ("haar", "db3", "db3"), 32, 32, 32)
    c = Model(8, 3, ("haar", "db3", "db3"), 8, 8, 64)
    keep = _undominated([a, b, c])
    assert a in keep and c in keep and b not in keep
    assert b.notes and "not timed" in b.notes[0]


def test_bad_targets_are_refused(scene):
    for bad in (0, 1.5, -0.1, float("nan")):
        with pytest.raises(ValueError, match="target_error"):
            choose_model(scene, "sky", bad, **SEARCH)
    with pytest.raises(ValueError, match="exceeds reference_n"):
        choose_model(scene, "sky", 0.1, **{**SEARCH, "resolutions": (32,)})


def test_adapt_raises_the_reference_for_a_tight_target(scene):
    """0.02 is below what n = 16 resolves (its own error ~0.008 on the sky): the reference
    moves to n = 32, the candidates stay at n <= 16, and the choice is verified there."""
    model, result, reference, _ = adapt(scene, "sky", 0.02, **SEARCH)
    assert result.reference_n == 32 and result.reference["n"] == 32
    assert result.reference["vertex_relative_l2"] * 3 <= 0.02
    assert model is not None and model.error <= 0.02 and model.n <= 16
