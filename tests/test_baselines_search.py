"""The model search (``--target-error``) with the fixed-view baselines as candidates.

References: the pixel-domain ground truth at the reference resolution on the sample (a
stored product at the reference resolution is that sum itself: error exactly 0) and on the
whole scene (the verified error)."""
import math

import pytest

pytest.importorskip("trimesh")
pytest.importorskip("embreex")

from wavetensor.relight._adaptive import adapt, choose_model  # noqa: E402
from wavetensor.relight._scene import load_scene  # noqa: E402
from wavetensor.relight.baselines._search import BASELINE_KINDS  # noqa: E402

SEARCH = dict(reference_n=16, resolutions=(8, 16), family_sets=(("haar",) * 3,),
              level_options=(0,), sample=96, progress=False)


@pytest.fixture(scope="module")
def scene():
    return load_scene("knot", size=8)


def test_search_considers_the_baselines(scene):
    res = choose_model(scene, "sky", 0.05, **SEARCH)
    kinds = res.to_json()["candidates_by_kind"]
    assert all(kinds[k] > 0 for k in BASELINE_KINDS), kinds
    stored = {c.n: c for c in res.candidates if c.kind == "pixel_stored"}
    assert stored[16].sample_error == 0.0
    for c in res.candidates:
        if c.kind in BASELINE_KINDS:
            assert c.sample_error <= 0.05
            assert math.isfinite(c.search_time_per_frame_s) and c.memory_bytes > 0
            assert "fixed view" in c.describe() and c.route == c.kind
    doubles = {(c.n, c.families[0], c.boundary) for c in res.candidates if c.kind == "double"}
    assert (16, "haar", "periodic") in doubles and (16, "db3", "interval") in doubles
    assert choose_model(scene, "sky", 0.05, **SEARCH, baselines=()).to_json()[
        "candidates_by_kind"]["double"] == 0
    with pytest.raises(ValueError, match="baseline kind"):
        choose_model(scene, "sky", 0.05, **SEARCH, baselines=("gaunt",))


@pytest.mark.parametrize("kind", BASELINE_KINDS)
def test_adapt_verifies_a_baseline_on_the_whole_scene(scene, kind):
    steps = (0, 1) if kind == "pixel_stored" else ()
    model, result, reference, _ = adapt(scene, "sky", 0.05, **{
        **SEARCH, "boundaries": (), "pixel_steps": steps, "baselines": (kind,)})
    assert model is not None
    assert model.kind in (kind, "pixel")
    assert model.error <= 0.05 and model.time_per_frame_s > 0
    assert reference.shape == (scene.n_vertices, 3)
    assert result.to_json()["chosen"]["route"] == model.kind
