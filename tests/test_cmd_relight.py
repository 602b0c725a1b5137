"""``wavetensor relight``, ``demo`` and ``bench`` on tiny settings: the files they write, their
JSON, and clear errors for bad arguments."""
from __future__ import annotations

import json
import os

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


def _image_ok(path):
    from wavetensor.relight._envmap import read_image
    img = read_image(path)
    assert img.shape == (48, 64, 3) and np.all(np.isfinite(img)) and img.max() > 0
    return img


def test_relight_writes_views_and_metrics(tmp_path, capsys):
    out = tmp_path / "relit"
    cap = _run(["relight", *TINY, "--envmap", "sun", "--families", "haar,D6,coif1",
                "--boundary", "periodic", "--v-budget", "all", "--t-budget", "all", "--l-budget", "8,all",
                "--out", str(out), "--json"], capsys)
    doc = json.loads(cap.out)
    assert doc["families"] == ["haar", "db3", "coif1"] and doc["method"] == "tensor"
    assert [r["l_budget"] for r in doc["results"]] == [8, None]
    exact = doc["results"][1]
    assert exact["relative_l2"] < 1e-10 and exact["vertex_relative_l2"] < 1e-10
    assert exact["vertex_truth"] == "full"        # relative_l2: the image; vertex_*: vertices
    assert doc["results"][0]["relative_l2"] > 1e-3
    for stem in ("ground_truth", "relit_l8", "relit_lall"):
        assert (out / f"{stem}.exr").is_file() and (out / f"{stem}.png").is_file()
    truth = _image_ok(str(out / "ground_truth.exr"))
    assert np.allclose(_image_ok(str(out / "relit_lall.exr")), truth, rtol=1e-5, atol=1e-6)
    _image_ok(str(out / "relit_l8.png"))
    on_disk = json.loads((out / "metrics.json").read_text())
    assert on_disk["results"][0]["ssim"] == doc["results"][0]["ssim"]
    assert "Traceback" not in cap.err


def test_relight_interval_uses_the_factored_route(tmp_path, capsys):
    cap = _run(["relight", *TINY, "--boundary", "interval", "--families", "haar,db3,db3",
                "--v-budget", "all", "--t-budget", "all", "--l-budget", "all",
                "--frames", "2", "--out", str(tmp_path), "--json"], capsys)
    doc = json.loads(cap.out)
    assert doc["method"] == "split" and doc["boundary"] == "interval"
    assert doc["results"][0]["relative_l2"] < 1e-10     # nothing truncated: exact
    # timed like the demo: one untimed warm-up, then the median of the frames
    assert doc["frames"] == 2 and len(doc["results"][0]["times_s"]) == 2


def test_relight_defaults_to_interval_faces_and_reports_the_reference(tmp_path, capsys):
    cap = _run(["relight", *TINY, "--l-budget", "16", "--out", str(tmp_path), "--json"], capsys)
    doc = json.loads(cap.out)
    assert doc["boundary"] == "interval" and doc["method"] == "split"
    ref = doc["reference"]
    assert ref["n"] == 8 and ref["against_n"] == 16 and ref["vertex_relative_l2"] > 0
    assert ref["vertex_truth"] == "sampled" and "relative_l2" not in ref


def test_relight_interval_tensor_route_matches_the_factored_route(tmp_path, capsys):
    docs = {}
    for m in ("tensor", "basis"):
        cap = _run(["relight", *TINY, "--method", m, "--l-budget", "16,all",
                    "--out", str(tmp_path / m), "--json"], capsys)
        docs[m] = json.loads(cap.out)
    assert docs["tensor"]["method"] == "tensor"
    for a, b in zip(docs["tensor"]["results"], docs["basis"]["results"]):
        assert a["vertex_relative_l2"] == pytest.approx(b["vertex_relative_l2"], rel=1e-9,
                                                        abs=1e-13)


def test_relight_haar_uses_the_closed_form(tmp_path, capsys):
    cap = _run(["relight", *TINY, "--families", "H,H,H", "--brdf", "lambert",
                "--l-budget", "16", "--out", str(tmp_path)], capsys)
    assert "(haar, interval)" in cap.out and "rel. L2" in cap.out   # Haar: the same basis
    doc = json.loads((tmp_path / "metrics.json").read_text())
    assert doc["method"] == "haar" and doc["brdf"].startswith("Lambert")


def test_demo_tiny(tmp_path, capsys):
    out = tmp_path / "demo"
    cap = _run(["demo", *TINY, "--budgets", "4,8,16", "--v-budget", "24", "--t-budget", "24",
                "--mixed-budget", "8", "--frames", "1", "--out", str(out), "--json"], capsys)
    doc = json.loads(cap.out)
    for name in ("fig8_sky.png", "fig9_sun.png", "fig10_mixed.png", "speed_accuracy.png",
                 "metrics.json"):
        assert (out / name).stat().st_size > 1000, name
    for mp in ("sky", "sun"):
        methods = doc["maps"][mp]["methods"]
        for m in ("haar", "d6", "d6_interval"):
            assert set(methods[m]) == {"4", "8", "16"}
            for rec in methods[m].values():
                assert {"relative_l2", "psnr", "ssim", "time_per_frame_s"} <= set(rec)
                assert os.path.isfile(out / rec["files"]["exr"])
        assert doc["maps"][mp]["ground_truth"]["relative_l2"] == 0.0
    assert set(doc["maps"]["sky"]["methods"]) >= {"mixed_haar", "mixed_coif5", "mixed_sym5"}
    claim = doc["claim"]
    assert isinstance(claim["holds"], bool) and claim["budgets"] == [8, 16]
    assert set(claim["sky"]) >= {"haar_relative_l2", "d6_relative_l2", "d6_lower",
                                 "d6_periodized_relative_l2", "d6_periodized_lower",
                                 "lighting_only_magnitude", "lighting_only_transport_weighted"}
    assert isinstance(claim["holds_periodized"], bool)
    # the claim is tested with D6 on the interval; the periodized numbers are the tensor route
    sky = doc["maps"]["sky"]["methods"]
    assert claim["sky"]["d6_relative_l2"]["8"] == sky["d6_interval"]["8"]["relative_l2"]
    assert claim["sky"]["d6_periodized_relative_l2"]["8"] == sky["d6"]["8"]["relative_l2"]
    assert sky["d6_interval"]["8"]["boundary"] == "interval"
    # the orbit sequence: camera and light turn every frame, errors against the exact view
    orbit = doc["orbit"]
    assert [f["camera"] for f in orbit["frames"]][:2] == [[25.0, 35.0], [25.0, 65.0]]
    assert all(0 <= f["vertex_relative_l2"] < 1 for f in orbit["frames"])
    assert (out / orbit["contact_sheet"]).stat().st_size > 1000
    assert set(doc["maps"]["sky"]["lighting_only"]["magnitude"]) == {"Haar", "D6",
                                                                     "D6 interval"}
    assert "synthetic_controls" in claim["diagnosis"]
    assert doc["speed"]["sky"]["16"]["ratio_d6_over_haar"] > 0
    assert doc["pareto"] and json.loads((out / "metrics.json").read_text())["claim"] == claim


def test_bench_tiny(tmp_path, capsys):
    cap = _run(["bench", *TINY, "--budgets", "8,16", "--maps", "sky", "--frames", "1",
                "--tensor-frames", "1", "--out", str(tmp_path),
                "--figure", str(tmp_path / "chart.png")], capsys)
    assert "within 3x" in cap.out
    doc = json.loads((tmp_path / "relight.json").read_text())
    assert (tmp_path / "chart.png").stat().st_size > 1000
    methods = {r["method"] for r in doc["records"]}
    assert methods == {"pixel", "pixel_n2", "pixel_n4", "haar", "d6_tensor", "d6_basis",
                       "d6_interval", "mixed", "double_haar", "double_d6i", "sh",
                       "pixel_stored", "pixel_stored_n2", "pixel_stored_n4"}
    by = {(r["method"], r["budget"]): r for r in doc["records"]}
    # the tensor route and the factored contraction give the same numbers
    assert by[("d6_tensor", 16)]["relative_l2"] == pytest.approx(
        by[("d6_basis", 16)]["relative_l2"], rel=1e-9)
    assert by[("pixel", None)]["relative_l2"] == 0.0
    assert by[("pixel_stored", None)]["relative_l2"] < 1e-12     # V·T stored: the same sum
    assert by[("sh", 16)]["stored_per_vertex"] == 16 and by[("double_haar", 8)]["view"] == "fixed"
    assert isinstance(doc["d6_vs_haar"]["within_3x_basis"], bool)


@pytest.mark.parametrize("argv, message", [
    (["relight", "--n", "48"], "argument --n: 48 is not a power of two"),
    (["relight", "--families", "haar,db3"], "give three families"),
    (["relight", "--families", "haar,bior1.3,db3"], "not an orthogonal wavelet"),
    (["relight", "--l-budget", "16,0"], "keep at least one coefficient"),
    (["relight", "--v-budget", "x"], "'x' is not a budget"),
    (["relight", "--image-size", "10x10"], "must be between 16 and 4096"),
    (["relight", "--brdf", "velvet"], "invalid choice: 'velvet'"),
    (["relight", *TINY, "--envmap", "no-such-map.exr"], "does not exist"),
    (["relight", *TINY, "--envmap", "nosuchmap"], "no such map (use a built-in (sky, sun, "
                                                  "constant), a shipped map (courtyard"),
    (["relight", *TINY[2:], "--scene", "missing.obj"], "does not exist"),
    (["relight", *TINY[2:], "--scene", "teapot"], "unsupported mesh type"),
    (["relight", *TINY, "--method", "haar"], "needs families haar,haar,haar"),
    (["relight", *TINY, "--boundary", "wrap"], "invalid choice: 'wrap'"),
    (["relight", *TINY[:4], "--no-progress", "--target-error", "0.0001"],
     "below what the reference can resolve"),
    (["relight", *TINY, "--exponent", "-1"], "exponent must be positive"),
    (["relight", "--size", "64", "--n", "32", "--v-budget", "all", "--t-budget", "all"],
     "over the memory budget"),
    (["demo", *TINY, "--budgets", "all"], "give numbers"),
    (["demo", "--size", "4", "--n", "4"], "needs n >= 8"),
    (["demo", *TINY, "--v-budget", "1000"], "exceeds the 384 coefficients"),
    (["bench", *TINY, "--maps", "moon"], "choose from sky, sun"),
])
def test_bad_arguments(argv, message, capsys, monkeypatch):
    monkeypatch.setenv("WAVETENSOR_MEMORY_BUDGET", "256M")
    assert main(argv) == 2
    captured = capsys.readouterr()
    assert message in captured.err
    assert "Traceback" not in captured.err and captured.out == ""
