"""``wavetensor relight --method double | sh`` on tiny settings, and the one-pass precompute of
the baselines (``precompute_products``) against ``precompute``'s ground truth.

References: the pixel-domain ground truth of the same job (exact identities to 1e-10) and
``wavetensor.relight.precompute`` (rays cast by the same code: equal to round-off)."""
from __future__ import annotations

import json

import numpy as np
import pytest

from wavetensor.cli import main

pytestmark = pytest.mark.app

pytest.importorskip("trimesh")
pytest.importorskip("OpenImageIO")
pytest.importorskip("skimage")

TINY = ["--size", "4", "--n", "8", "--image-size", "64x48", "--no-progress"]


def _run(argv, capsys):
    code = main(argv)
    captured = capsys.readouterr()
    assert code == 0, captured.err
    return captured


@pytest.mark.parametrize("families,boundary,basis", [("haar,haar,haar", "interval", "haar"),
                                                      ("haar,db3,db3", "interval",
                                                       "db3:interval"),
                                                      ("haar,db3,db3", "periodic", "db3")])
def test_relight_double(tmp_path, capsys, families, boundary, basis):
    cap = _run(["relight", *TINY, "--method", "double", "--families", families, "--boundary",
                boundary, "--t-budget", "all", "--l-budget", "8,all", "--frames", "1",
                "--out", str(tmp_path), "--json"], capsys)
    doc = json.loads(cap.out)
    assert doc["method"] == "double" and doc["basis"] == basis and doc["view"] == "fixed"
    assert any("v_budget" in note and "ignored" in note for note in doc["notes"])
    assert any("fixed view" in note for note in doc["notes"])
    exact = doc["results"][1]
    assert exact["vertex_relative_l2"] < 1e-10 and exact["relative_l2"] < 1e-10
    assert doc["results"][0]["vertex_relative_l2"] > 1e-4
    assert (tmp_path / "relit_l8.png").is_file() and (tmp_path / "metrics.json").is_file()


def test_relight_sh(tmp_path, capsys):
    cap = _run(["relight", *TINY, "--method", "sh", "--sh-degree", "1,3,6",
                "--out", str(tmp_path), "--json"], capsys)
    doc = json.loads(cap.out)
    assert doc["method"] == "sh" and doc["sh_degrees"] == [1, 3, 6]
    assert [r["l_budget"] for r in doc["results"]] == [4, 16, 49]
    assert [r["stored_per_vertex"] for r in doc["results"]] == [4, 16, 49]
    errs = [r["vertex_relative_l2"] for r in doc["results"]]
    assert errs[2] < errs[0]
    assert (tmp_path / "relit_sh3.exr").is_file()
    cap = _run(["relight", *TINY, "--method", "sh", "--l-budget", "16", "--out",
                str(tmp_path / "b")], capsys)
    assert "sh" in cap.out


def test_sh_degree_needs_method_sh(tmp_path, capsys):
    assert main(["relight", *TINY, "--sh-degree", "2", "--out", str(tmp_path)]) == 2
    assert "method='sh'" in capsys.readouterr().err


def test_precompute_products_matches_precompute():
    """One pass: the ground truth equals precompute's; the untruncated double product and the
    SH transport are the truth's identities (1e-10)."""
    from wavetensor.relight import load_envmap, load_scene, make_brdf, precompute
    from wavetensor.relight.baselines import (
        DoubleRelighter,
        StoredPixelRelighter,
        cube_sh_basis,
        precompute_products,
    )

    n = 8
    scene = load_scene("knot", size=4)
    brdf = make_brdf("glossy", exponent=16.0)
    L = load_envmap("sun", n)
    ref = precompute(scene, n, brdf, ("haar",), ("haar",), None, None, lights={"sun": L},
                     keep_pixels=(0,), progress=False)
    pre = precompute_products(scene, n, brdf, {"sun": L}, double_bases=("haar", "db3:interval"),
                              sh_degree=4, pixel_steps=(0, 1), factor_steps=(1,))
    truth = ref.truth["sun"]
    scale = np.abs(truth).max()
    assert np.abs(pre.truth["sun"] - truth).max() <= 1e-12 * scale
    assert (pre.Vc["haar"] != ref.Vc["haar"]).nnz == 0
    for basis in ("haar", "db3:interval"):
        B = DoubleRelighter.from_coefficients(pre.VTc[basis], n, basis).relight(L)
        assert np.abs(B - truth).max() <= 1e-10 * scale
    V, T = ref.pixels[0]
    VT = V * T
    assert np.allclose(pre.sh_transport, VT.reshape(len(VT), -1) @ cube_sh_basis(n, 4),
                       rtol=0, atol=1e-14 * np.abs(pre.sh_transport).max())
    assert np.abs(StoredPixelRelighter(pre.pixel_products[0]).relight(L) - truth).max() \
        <= 1e-12 * scale
    assert pre.pixel_products[1].shape == (scene.n_vertices, 6, 4, 4)
    assert pre.pixel_factors[1][0].shape == (scene.n_vertices, 6, 4, 4)


def test_baselines_refuse_a_store(tmp_path, capsys):
    assert main(["relight", "--store", str(tmp_path), "--method", "sh"]) == 2
    assert "does not apply to --store" in capsys.readouterr().err
