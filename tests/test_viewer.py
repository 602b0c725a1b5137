"""The viewer without a browser: frames of every method, parameter errors, the newest-wins
worker, the command line and the missing-extra message."""
import threading
import time

import numpy as np
import pytest

pytestmark = pytest.mark.app
pytest.importorskip("trimesh")

from wavetensor.relight.viewer import (  # noqa: E402
    METHODS,
    ExpandedSource,
    FrameParams,
    LatestWorker,
    ViewerModel,
    display_colours,
)


@pytest.fixture(scope="module")
def model():
    return ViewerModel.from_scene("knot", "sky", n=8, size=8)


_FAMS = {"haar": ("haar",) * 3, "split": ("haar", "db3", "db3"), "basis": ("haar", "db3", "db3"),
         "pixel": ("haar",) * 3, "double": ("haar", "db3", "db3"), "sh": ("haar",) * 3}


@pytest.mark.parametrize("method", list(METHODS))
def test_every_method_relights_a_frame_with_its_error_and_coefficients(model, method):
    f = model.frame(FrameParams(method=method, families=_FAMS[method], rotate_env=40.0))
    assert f.radiance.shape == (model.P, 3) and f.colours.dtype == np.uint8
    assert f.view == "precomputed" and f.truth_kind == "full" and f.truth_count == model.P
    assert f.relight_s > 0 and f.coefficients["lighting"] >= 1
    assert 0 <= f.error < 0.25
    if method == "pixel":                     # V·T stored at full resolution is the truth
        assert f.error < 1e-12


@pytest.mark.parametrize("method", ["haar", "split", "basis"])
def test_the_camera_turns_the_shading(model, method):
    """Away from the precomputed camera the triple-product methods take the transport from
    the BRDF's view-dependent table, measured against the exact per-view sum there."""
    p = FrameParams(method=method, families=_FAMS[method], orbit=90.0)
    f = model.frame(p)
    assert model.view_dependent and f.view == "camera"
    assert 0 <= f.error < 0.25
    fixed = model.frame(FrameParams(**{**p.__dict__, "orbit": 0.0}))
    assert fixed.view == "precomputed"
    assert np.abs(f.radiance - fixed.radiance).max() > 1e-3 * np.abs(fixed.radiance).max()
    cam = model.camera_for(90.0)
    truth = model.view_truth(model.envmap(0.0), cam)
    assert np.isclose(np.linalg.norm(f.radiance[model.source.sample] - truth)
                      / np.linalg.norm(truth), f.error)
    other = model.frame(FrameParams(method="pixel", families=_FAMS["pixel"], orbit=90.0))
    assert other.view == "precomputed"          # no table for V·T stored at one view


def test_untruncated_triple_product_equals_the_truth(model):
    N = model.N
    f = model.frame(FrameParams(method="basis", families=("haar", "db3", "db3"),
                                v_budget=N, t_budget=N, l_budget=N, rotate_env=10.0))
    assert f.error < 1e-9


def test_split_and_basis_routes_agree(model):
    p = FrameParams(method="split", families=("haar", "db3", "db3"), rotate_env=25.0)
    a = model.frame(p).radiance
    b = model.frame(FrameParams(**{**p.__dict__, "method": "basis"})).radiance
    np.testing.assert_allclose(a, b, rtol=1e-9, atol=1e-12)


@pytest.mark.parametrize("params,words", [
    (FrameParams(method="haar", families=("haar", "db3", "db3")), "haar,haar,haar"),
    (FrameParams(method="split", families=("db3", "db3", "db3")), "Haar visibility"),
    (FrameParams(v_budget=0), "v_budget = 0"),
    (FrameParams(l_budget=10_000), "l_budget = 10000"),
    (FrameParams(method="fast"), "method 'fast'"),
    (FrameParams(families=("nope", "db3", "db3"), method="basis"), "unknown wavelet family"),
    (FrameParams(exposure=float("nan")), "exposure"),
    (FrameParams(boundary="wrap"), "boundary 'wrap'"),
])
def test_bad_parameters_name_the_control(model, params, words):
    with pytest.raises(ValueError, match=words.replace("(", r"\(")):
        model.frame(params)


def test_rotation_changes_the_frame_and_matches_the_rotated_truth(model):
    a = model.frame(FrameParams(rotate_env=0.0))
    b = model.frame(FrameParams(rotate_env=90.0))
    assert np.abs(a.radiance - b.radiance).max() > 1e-3
    truth = model.source.truth(model.envmap(90.0))
    assert np.linalg.norm(b.radiance - truth) / np.linalg.norm(truth) == pytest.approx(b.error)


def test_expanded_source_repeats_rows_and_samples_the_truth(model):
    parent = np.repeat(np.arange(model.P), 3)
    src = ExpandedSource(model.source, parent, truth_sample=100)
    big = ViewerModel(src, model.L, np.repeat(model.vertices, 3, axis=0), model.faces)
    f = big.frame(FrameParams(rotate_env=30.0))
    small = model.frame(FrameParams(rotate_env=30.0))
    np.testing.assert_allclose(f.radiance, small.radiance[parent], rtol=1e-12, atol=1e-14)
    assert f.truth_kind == "sampled" and f.truth_count == 100


def test_display_colours_match_the_png_tone_map():
    from wavetensor.relight._envmap import tonemap

    x = np.array([[0.0, 0.5, 4.0], [np.nan, 1.0, -1.0]])
    c = display_colours(x, exposure=1.0)
    expect = np.clip(np.round(tonemap(np.nan_to_num(x), "reinhard", 1.0) * 255), 0, 255)
    np.testing.assert_array_equal(c, expect.astype(np.uint8))


def test_worker_computes_the_newest_request_and_supersedes_the_rest():
    gate = threading.Event()
    done = []

    def compute(r):
        gate.wait(5)
        return r

    w = LatestWorker(compute, lambda r, res, s: done.append(res), lambda r, e: None)
    try:
        w.submit(0)
        time.sleep(0.1)                 # 0 is computing (held by the gate)
        for k in range(1, 50):
            w.submit(k)                 # each replaces the one waiting
        gate.set()
        assert w.wait_idle(10)
        assert done == [0, 49] and w.superseded == 48 and w.computed == 2
    finally:
        w.stop()


def test_worker_reports_failures_and_goes_on():
    errors, done = [], []

    def compute(r):
        if r == "bad":
            raise ValueError("bad parameter")
        return r

    w = LatestWorker(compute, lambda r, res, s: done.append(res), lambda r, e: errors.append(e))
    try:
        w.submit("bad")
        assert w.wait_idle(10)
        w.submit("good")
        assert w.wait_idle(10)
        assert [str(e) for e in errors] == ["bad parameter"] and done == ["good"]
    finally:
        w.stop()


def test_families_for_a_method_switch():
    pytest.importorskip("trame")
    from wavetensor.relight.viewer._server import families_for

    assert families_for("split", ("haar",) * 3) == ("haar", "db3", "db3")
    assert families_for("haar", ("haar", "db3", "db3")) == ("haar",) * 3
    assert families_for("basis", ("haar", "sym5", "coif5")) == ("haar", "sym5", "coif5")
    assert families_for("pixel", ("haar", "db3", "db3")) == ("haar", "db3", "db3")


def test_cli_registers_view_and_refuses_bad_options(capsys):
    from wavetensor.cli import main

    assert main(["view", "--help"]) == 0
    out = capsys.readouterr().out
    assert "--no-browser" in out and "--port" in out and "127.0.0.1" in out
    assert main(["view", "--port", "70000"]) == 2
    assert "port 70000" in capsys.readouterr().err
    assert main(["view", "--image-size", "64x64", "--no-browser"]) == 2
    assert "--image-size" in capsys.readouterr().err
    assert main(["view", "--store", "somewhere", "--size", "8", "--no-browser"]) == 2
    assert "with --store" in capsys.readouterr().err


def test_missing_extra_names_the_install_command(monkeypatch):
    from wavetensor.relight import viewer

    monkeypatch.setattr(viewer, "VIEW_MODULES", (("wavetensor_no_such_module", "trame-vtk"),))
    with pytest.raises(ImportError, match=r'trame-vtk .*pip install "\.\[view\]"'):
        viewer.require_view_deps()


def test_lazy_view_entry_point():
    import wavetensor.relight as R
    from wavetensor.relight.viewer import view

    assert R.view is view and "view" in R.__all__


def test_store_rows_are_viewed_with_their_bases_and_lower_budgets(tmp_path, model):
    pytest.importorskip("zarr")
    from wavetensor.relight import precompute_store

    path = str(tmp_path / "store")
    precompute_store(path, scene="knot", size=8, n=8, families=[["haar", "db3", "db3"]],
                     boundary="interval", v_budget=48, t_budget=48, chunk=100, workers=0,
                     dtype="float64", progress=False)
    sm = ViewerModel.from_store(path, "sky")
    assert sm.P == model.P and sm.source.truth_kind == "full"
    p = sm.first_params(FrameParams())            # haar,haar,haar is not in the store
    assert p.families == ("haar", "db3", "db3") and p.method == "split" and p.v_budget == 48
    f = sm.frame(FrameParams(method="split", families=("haar", "db3", "db3"), v_budget=32,
                             t_budget=48, rotate_env=20.0))
    g = model.frame(FrameParams(method="split", families=("haar", "db3", "db3"), v_budget=32,
                                t_budget=48, rotate_env=20.0))
    np.testing.assert_allclose(f.radiance, g.radiance, rtol=1e-6, atol=1e-9)
    assert f.error == pytest.approx(g.error, rel=1e-5)
    for bad, words in ((FrameParams(method="pixel"), "method 'pixel'"),
                       (FrameParams(method="split", families=("haar", "db2", "db2")),
                        "the store holds haar,db3,db3"),
                       (FrameParams(method="split", families=("haar", "db3", "db3"),
                                    v_budget=64), "keeps 48")):
        with pytest.raises(ValueError, match=words):
            sm.frame(bad)


def test_retruncate_rows_keeps_the_largest_per_row():
    import scipy.sparse as sp

    from wavetensor.relight.viewer._model import retruncate_rows

    A = sp.csr_array(np.array([[0.0, 3.0, -5.0, 1.0], [2.0, 0.0, 0.0, 0.0], [1.0, -1.0, 4.0, 0.5]]))
    B = retruncate_rows(A, 2).toarray()
    np.testing.assert_array_equal(B, [[0, 3, -5, 0], [2, 0, 0, 0], [1, 0, 4, 0]])


@pytest.mark.parametrize("inherited", ["default", "ignored", "blocked"])
def test_ctrl_c_stops_the_command_cleanly(tmp_path, inherited):
    """``wavetensor view`` serves until SIGINT, then stops the server and the worker: exit 0,
    no traceback — also when it starts with SIGINT ignored (as a background job's is; Python
    would keep the ignore) or blocked (the signal mask is inherited: the full suite's pytest
    process once passed a blocked SIGINT on and the command hung)."""
    import os
    import signal
    import subprocess
    import sys
    import urllib.request

    pytest.importorskip("trame")
    pytest.importorskip("trame_vtk")
    env = dict(os.environ, WAVETENSOR_DEBUG="0")
    # a child inherits an ignored or blocked SIGINT: set it so here just while starting one
    old = signal.signal(signal.SIGINT, signal.SIG_IGN) if inherited == "ignored" else None
    mask = (signal.pthread_sigmask(signal.SIG_BLOCK, {signal.SIGINT})
            if inherited == "blocked" else None)
    try:
        proc = subprocess.Popen(
            [sys.executable, "-m", "wavetensor.cli", "view", "--size", "4", "--n", "4",
             "--v-budget", "16", "--t-budget", "16", "--l-budget", "16", "--port", "0",
             "--no-browser", "--no-progress"],
            # outside the checkout: its wavetensor/ has no compiled extensions (a regular
            # install)
            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=env,
            cwd=str(tmp_path))
    finally:
        if old is not None:
            signal.signal(signal.SIGINT, old)
        if mask is not None:
            signal.pthread_sigmask(signal.SIG_SETMASK, mask)
    try:
        line = proc.stdout.readline()
        assert "serving http://127.0.0.1:" in line, (line, proc.stderr.read())
        url = line.split("serving ")[1].split()[0]
        with urllib.request.urlopen(url, timeout=30) as resp:
            assert resp.status == 200
        proc.send_signal(signal.SIGINT)
        out, err = proc.communicate(timeout=60)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.communicate()
    assert proc.returncode == 0, err
    assert "stopped" in err and "Traceback" not in err
