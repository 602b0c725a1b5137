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
    assert 0 < model.branches_computed <= model.branches_registered
    # The choice is the fastest of the timed candidates that met the target on the sample.
    timed = [c for c in result.candidates if math.isfinite(c.time_per_frame_s)
             and c.sample_error <= result.target_error]
    assert min(c.time_per_frame_s for c in timed) == pytest.approx(
        result.chosen.time_per_frame_s)
    assert reference.shape == (scene.n_vertices, 3)


def test_tighter_targets_cost_more_budget(scene):
    loose = choose_model(scene, "sky", 0.2, **SEARCH).chosen
    tight = choose_model(scene, "sky", 0.02, **SEARCH).chosen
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
