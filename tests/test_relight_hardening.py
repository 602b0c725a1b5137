"""Issue 20, the relighting side: real (lossy EXR) maps accepted and shipped by name, only
regular files opened, bounded counts, stale staging folders swept, empty paths and options
that do not apply refused, and truncation ties that do not depend on round-off."""
from __future__ import annotations

import json
import os
import re
import socket
import subprocess
import sys
import time

import numpy as np
import pytest

from wavetensor.cli import main

pytestmark = pytest.mark.app

pytest.importorskip("OpenImageIO")
pytest.importorskip("trimesh")

from wavetensor.relight import _envmap as E  # noqa: E402
from wavetensor.relight import _inputs as I  # noqa: E402
from wavetensor.relight import _outputs as O  # noqa: E402
from wavetensor.relight import _relighter as W  # noqa: E402

ROOT = os.path.normpath(os.path.join(os.path.dirname(os.path.abspath(__file__)), ".."))
HDRI = os.path.join(ROOT, "wavetensor", "relight", "data", "hdri")
TINY = ["--size", "4", "--n", "8", "--image-size", "64x48", "--no-progress"]


# ---------------------------------------------------------------------------------------------
# real maps: shipped, loaded by name, codec noise clamped with one warning
# ---------------------------------------------------------------------------------------------
def test_shipped_names_agree():
    assert E.SHIPPED_MAPS == I.SHIPPED_MAPS
    assert set(I.MAP_NAMES) == set(I.BUILTIN_MAPS) | set(E.SHIPPED_MAPS)


@pytest.mark.parametrize("name", E.SHIPPED_MAPS)
def test_shipped_map_loads_by_name(name):
    """Each map loads by name, finite and non-negative after the clamp, with exactly one
    CodecNoiseWarning that counts the source's negative values (every one of the five DWAB
    maps has some)."""
    raw = E.read_image(E.shipped_map_path(name))
    assert raw.shape == (512, 1024, 3)
    negatives = int((raw < 0).sum())
    assert negatives > 0 and -raw.min() <= E.CODEC_NOISE_BOUND * raw.max()
    with pytest.warns(E.CodecNoiseWarning) as rec:
        L = E.load_envmap(name, 8)
    assert len(rec) == 1
    msg = str(rec[0].message)
    assert f"clamped {negatives} negative values" in msg and f"'{name}'" in msg
    assert L.shape == (6, 8, 8, 3) and np.isfinite(L).all() and L.min() >= 0 and L.max() > 0
    if name == "studio":                   # a path works too, the same numbers
        with pytest.warns(E.CodecNoiseWarning):
            by_path = E.load_envmap(E.shipped_map_path(name), 8)
        assert np.array_equal(by_path, L)


def test_licence_ships_and_meson_installs_the_maps():
    with open(os.path.join(HDRI, "LICENSE.txt"), encoding="utf-8") as fh:
        text = fh.read()
    assert "CC0" in text and all(f"{m}.exr" in text for m in E.SHIPPED_MAPS)
    with open(os.path.join(ROOT, "wavetensor", "meson.build"), encoding="utf-8") as fh:
        meson = fh.read()
    for name in sorted(os.listdir(HDRI)):
        assert f"'relight/data/hdri/{name}'" in meson, f"{name} is not installed by meson.build"
    assert sorted(os.listdir(HDRI)) == sorted([f"{m}.exr" for m in E.SHIPPED_MAPS]
                                              + ["LICENSE.txt"])


def _exr(tmp_path, img, name="map.exr"):
    path = str(tmp_path / name)
    E.write_image(path, img)
    return path


def _latlong(value, peak=100.0):
    img = np.full((16, 32, 3), 0.5)
    img[2, 3] = peak
    img[5, 7, 1] = value
    img[6, 8, 2] = value / 2
    return img


def test_codec_noise_clamped_with_one_warning(tmp_path):
    path = _exr(tmp_path, _latlong(-5e-3))          # 5e-5 of the peak: codec noise
    with pytest.warns(E.CodecNoiseWarning, match=r"clamped 2 negative values \(codec noise\) "
                                                 r"to 0; the most negative was -0\.005, "
                                                 r"5e-05 of the peak 100") as rec:
        L = E.read_envmap(path, 4)
    assert len(rec) == 1 and L.min() >= 0
    # the job loader reads once: one warning for the map at n and at 2n
    with pytest.warns(E.CodecNoiseWarning) as rec:
        at = I.envmap_loader(path)
        at(4), at(8)
    assert len(rec) == 1


@pytest.mark.parametrize("value, message", [
    (-2e-2, "2 values are negative (min -0.02), 1 of them beyond the codec-noise bound of "
            "0.0001 x the peak (100); radiance must be >= 0"),
    (np.nan, "2 values are NaN or infinite"),
    (np.inf, "2 values are NaN or infinite"),
])
def test_real_negative_radiance_and_nonfinite_refused(tmp_path, value, message):
    path = _exr(tmp_path, _latlong(value))
    with pytest.raises(ValueError, match=re.escape(message)):
        E.read_envmap(path, 4)


def test_a_map_without_positive_radiance_is_refused():
    with pytest.raises(ValueError, match="beyond the codec-noise bound"):
        E.clamp_codec_noise(-1e-9 * np.ones((4, 8, 3)), "'dark'")


def test_arrays_stay_strict():
    """Only files are clamped (codec noise is a file's); an array with negatives is refused."""
    with pytest.raises(ValueError, match="values are negative"):
        I.check_envmap(-1e-12 * np.ones((6, 4, 4, 3)), 4)


def test_unknown_map_names_the_choices():
    with pytest.raises(ValueError, match=r"no such map \(use a built-in \(sky, sun, constant\), "
                                         r"a shipped map \(courtyard, forest, interior, studio, "
                                         r"sunset\)"):
        I.resolve_envmap("moon", 8)
    with pytest.raises(ValueError, match=r"envmap 'moon': no such map; use a built-in \(sky, sun, "
                                         r"constant\), a shipped map \(courtyard, forest"):
        E.load_envmap("moon", 8)
    with pytest.raises(ValueError, match="is not a shipped map"):
        E.shipped_map_path("moon")


def test_help_lists_the_map_names(capsys):
    assert main(["relight", "--help"]) == 0
    out = " ".join(capsys.readouterr().out.split())
    assert all(m in out for m in E.SHIPPED_MAPS)
    assert main(["bench", "--help"]) == 0
    out = " ".join(capsys.readouterr().out.split())
    assert all(m in out for m in E.SHIPPED_MAPS)


def test_relight_by_name_warns_once(tmp_path, capsys):
    with pytest.warns(E.CodecNoiseWarning) as rec:
        code = main(["relight", *TINY, "--envmap", "courtyard", "--families", "haar,haar,haar",
                     "--l-budget", "8", "--frames", "1", "--out", str(tmp_path / "o"), "--json"])
    assert code == 0, capsys.readouterr().err
    assert len(rec) == 1
    doc = json.loads(capsys.readouterr().out)
    assert doc["envmap"] == "courtyard" and doc["reference"]["vertex_relative_l2"] is not None


# ---------------------------------------------------------------------------------------------
# only regular files
# ---------------------------------------------------------------------------------------------
@pytest.fixture
def special(tmp_path):
    if not hasattr(os, "mkfifo"):
        pytest.skip("no FIFOs here")
    paths = {"fifo_exr": tmp_path / "pipe.exr", "fifo_obj": tmp_path / "pipe.obj",
             "dir_exr": tmp_path / "folder.exr", "dev_exr": tmp_path / "null.exr"}
    os.mkfifo(paths["fifo_exr"])
    os.mkfifo(paths["fifo_obj"])
    paths["dir_exr"].mkdir()
    os.symlink(os.devnull, paths["dev_exr"])
    return {k: str(v) for k, v in paths.items()}


def test_fifo_device_and_folder_refused_before_opening(special, tmp_path):
    from wavetensor.relight._scene import load_scene

    with pytest.raises(ValueError, match=r"is a named pipe \(FIFO\), not a regular file; "
                                         r"refused before opening it \(give an image file\)"):
        E.load_envmap(special["fifo_exr"], 4)
    with pytest.raises(ValueError, match="is a character device, not a regular file"):
        E.load_envmap(special["dev_exr"], 4)
    with pytest.raises(ValueError, match="is a folder, not a regular file"):
        I.resolve_envmap(special["dir_exr"], 4)
    with pytest.raises(ValueError, match=r"mesh file .* is a named pipe \(FIFO\)"):
        load_scene(special["fifo_obj"])
    # six face files: every face is checked
    for tag in E.FACE_FILE_TAGS:
        os.mkfifo(tmp_path / f"sky_{tag}.exr")
    with pytest.raises(ValueError, match="named pipe"):
        E.read_cube_faces(str(tmp_path / "sky_{face}.exr"), 4)


def test_fifo_refused_on_the_command_line(special, capsys):
    assert main(["relight", *TINY, "--envmap", special["fifo_exr"]]) == 2
    assert "is a named pipe (FIFO), not a regular file" in capsys.readouterr().err
    assert main(["relight", *TINY[2:], "--scene", special["fifo_obj"]]) == 2
    assert "is a named pipe (FIFO), not a regular file" in capsys.readouterr().err


# ---------------------------------------------------------------------------------------------
# bounded counts, empty paths, options that do not apply (exit 2, before any work)
# ---------------------------------------------------------------------------------------------
@pytest.mark.parametrize("argv, message", [
    (["relight", "--frames", "99999999999999999999"],
     "argument --frames: frames 99999999999999999999: give 1 to 1000"),
    (["relight", "--frames", "0"], "argument --frames: frames 0: give 1 to 1000"),
    (["demo", "--frames", "1001"], "argument --frames: frames 1001: give 1 to 1000"),
    (["bench", "--frames", "5000"], "argument --frames: frames 5000: give 1 to 1000"),
    (["bench", "--tensor-frames", "99999999999"], "argument --tensor-frames: frames"),
    (["relight", "--size", "100000"], "argument --size: knot size 100000: give 2 to 2048"),
    (["relight", "--subdivide", "99999999999"],
     "argument --subdivide: subdivide levels 99999999999: give 0 to 12"),
    (["precompute", "--store", "s", "--size", "1"], "argument --size: knot size 1: give 2 to"),
    (["relight", "--rotate-env", "nan"], "argument --rotate-env: 'nan': give a finite number"),
    (["relight", "--exposure", "inf"], "argument --exposure: 'inf': give a finite number"),
    (["relight", "--exponent", "inf"], "argument --exponent: 'inf': give a finite number"),
    (["relight", "--out", ""], "argument --out/-o: empty output folder; give a name"),
    (["demo", "--out", ""], "argument --out/-o: empty output folder; give a name"),
    (["bench", "--out", ""], "argument --out/-o: empty output folder; give a name"),
    (["bench", "--json-path", ""], "argument --json-path: empty JSON path; give a name"),
    (["bench", "--figure", " "], "argument --figure: empty figure path; give a name"),
    (["bench", "--maps", ""], "argument --maps: empty map list; give a name"),
    (["relight", "--envmap", ""], "argument --envmap: empty map name; give a name"),
    (["relight", "--scene", ""], "argument --scene: empty scene; give a name"),
    (["demo", "--scene", ""], "argument --scene: empty scene; give a name"),
    (["bench", "--scene", ""], "argument --scene: empty scene; give a name"),
    (["precompute", "--store", "s", "--scene", ""], "argument --scene: empty scene; give a name"),
    (["precompute", "--store", ""], "argument --store: empty store folder; give a name"),
    (["relight", "--store", ""], "argument --store: empty store folder; give a name"),
    (["relight", "--keep-rows"], "--keep-rows does not apply without --store; drop it"),
    (["relight", "--truth-sample", "8"], "--truth-sample does not apply without --store; drop it"),
    (["relight", "--store", "s", "--n", "16", "--v-budget", "8"],
     "--n, --v-budget do not apply to --store (the store holds the scene, n, BRDF and V/T "
     "budgets, and no views are rendered); drop them"),
    (["relight", "--store", "s", "--camera", "20,30"], "--camera does not apply to --store"),
    (["relight", "--store", "s", "--target-error", "0.1"], "it does not apply to --store"),
    (["relight", "--target-error", "0.1", "--frames", "4", "--method", "basis"],
     "--method, --frames do not apply to --target-error (the model search times vertex "
     "radiance and renders no views); drop them"),
    (["relight", "--scene", "ant", "--size", "8"],
     "--size does not apply to scene 'ant' (it sets the resolution of the built-in 'knot' "
     "only); drop it"),
    (["demo", "--up", "z"], "--up does not apply to the built-in 'knot'"),
    (["precompute", "--store", "s", "--brdf", "lambert", "--exponent", "8"],
     "--exponent does not apply to --brdf lambert (it has no lobe); drop it"),
    (["bench", "--out", "o", "--json-path", "a.json", "--figure", "b.png"],
     "--out does not apply with both --json-path and --figure (nothing is written to it)"),
    (["bench", *TINY, "--maps", "sky,moon"], "choose from sky, sun, constant, courtyard"),
])
def test_refused_with_exit_2(argv, message, capsys, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    assert main(argv) == 2
    captured = capsys.readouterr()
    assert message in captured.err, captured.err
    assert "Traceback" not in captured.err and captured.out == ""
    assert os.listdir(tmp_path) == []                    # refused before writing anything


def test_library_bounds(tmp_path):
    from wavetensor.relight import bench, demo, relight

    with pytest.raises(ValueError, match="frames = 100000000000000000000: time between 1 and 1000"):
        relight(frames=10 ** 20, out=str(tmp_path / "r"))
    with pytest.raises(ValueError, match="give an output folder name"):
        relight(out="")
    with pytest.raises(ValueError, match="frames = 0"):
        demo(frames=0, out=str(tmp_path / "d"))
    with pytest.raises(ValueError, match="give an output folder name"):
        demo(out="")
    with pytest.raises(ValueError, match="tensor_frames = 2000"):
        bench(tensor_frames=2000)
    with pytest.raises(ValueError, match="json_path = ''"):
        bench(json_path="")
    with pytest.raises(TypeError, match="whole number"):
        relight(frames=2.5)
    with pytest.raises(ValueError, match="between 2 and 2048"):
        I.resolve_scene("knot", size=4096)
    from wavetensor.relight._view import subdivide_scene
    t0 = time.perf_counter()
    with pytest.raises(ValueError, match=r"subdivide = 99999999999: \d+ faces would become "
                                         r"\d+ x 4\^99999999999, over 50,000,000"):
        subdivide_scene(I.resolve_scene("knot", size=4), 99999999999)
    assert time.perf_counter() - t0 < 30           # no 4**levels computed
    assert os.listdir(tmp_path) == []


# ---------------------------------------------------------------------------------------------
# stale staging folders
# ---------------------------------------------------------------------------------------------
def _dead_pid():
    proc = subprocess.Popen([sys.executable, "-c", "pass"])
    proc.wait()
    return proc.pid


def _partial(parent, out, record=None, tag="abcdefgh"):
    folder = parent / f".{out}.{tag}.partial"
    folder.mkdir()
    (folder / "half.exr").write_bytes(b"x")
    if record is not None:
        (folder / O.OWNER_FILE).write_text(json.dumps(record))
    return folder


def test_stale_partials_swept_live_ones_kept(tmp_path):
    me = O._owner_record()
    dead = dict(me, pid=_dead_pid())
    reused = dict(me, start_ticks=(me["start_ticks"] or 0) + 1)  # this pid, another process
    elsewhere = dict(dead, host=socket.gethostname() + "-other")
    stale = [_partial(tmp_path, "out", dead, "dead0000"),
             _partial(tmp_path, "out", reused, "reused00"),
             _partial(tmp_path, "out", None, "old00000")]
    old = time.time() - 2 * O.UNRECORDED_AGE_S
    for root, dirs, files in os.walk(stale[2]):
        for x in dirs + files:
            os.utime(os.path.join(root, x), (old, old))
    os.utime(stale[2], (old, old))
    kept = [_partial(tmp_path, "out", me, "live0000"),
            _partial(tmp_path, "out", elsewhere, "remote00"),
            _partial(tmp_path, "out", None, "fresh000"),
            _partial(tmp_path, "out.x", dead, "other000"),       # another output's
            _partial(tmp_path, "outx", dead, "other111")]
    if me["start_ticks"] is None:                                  # no /proc: no pid-reuse test
        stale[1].rename(tmp_path / "skip")
        stale.pop(1)
    with O.staged_folder(tmp_path / "out") as tmp:
        assert not os.path.exists(os.path.join(tmp, "..", "x"))
        with open(os.path.join(tmp, "metrics.json"), "w") as fh:
            fh.write("{}")
    assert not any(f.exists() for f in stale)
    assert all(f.exists() for f in kept)
    assert sorted(os.listdir(tmp_path / "out")) == ["metrics.json"]   # no owner record moved


def test_a_killed_run_is_swept_by_the_rerun(tmp_path):
    out = tmp_path / "relit"
    code = ("import os, sys\nfrom wavetensor.relight._outputs import staged_folder\n"
            "with staged_folder(sys.argv[1]) as tmp:\n"
            "    open(os.path.join(tmp, 'a.exr'), 'w').close()\n"
            "    os.kill(os.getpid(), 9)\n")
    # outside the checkout, so that the installed package is imported (the source tree has
    # no compiled extensions under a regular install)
    proc = subprocess.run([sys.executable, "-c", code, str(out)], cwd=tmp_path)
    assert proc.returncode == -9
    left = [n for n in os.listdir(tmp_path) if n.endswith(".partial")]
    assert len(left) == 1 and os.path.isfile(tmp_path / left[0] / O.OWNER_FILE)
    with O.staged_folder(out):
        assert not (tmp_path / left[0]).exists()
    assert [n for n in os.listdir(tmp_path) if n.endswith(".partial")] == []


# ---------------------------------------------------------------------------------------------
# truncation ties
# ---------------------------------------------------------------------------------------------
def _last_bit_twins(rng):
    """Haar coefficients of binary visibility rows, and the same with every coefficient one
    ulp up or down at random: two transforms of one signal that differ in the last bit."""
    import wavetensor as wt

    n = 8
    V = (rng.random((40, 6, n, n)) < 0.5).astype(np.float64)
    a = wt.forward(V, "haar", shape=(6, n, n)).reshape(40, -1)
    direction = np.where(rng.random(a.shape) < 0.5, -np.inf, np.inf)
    b = np.nextafter(a, direction)
    assert np.count_nonzero(a != b) > a.size // 2
    return a, b


def test_ties_kept_alike_for_transforms_that_differ_in_the_last_bit(rng):
    from wavetensor.relight._precompute import truncate_fixed

    a, b = _last_bit_twins(rng)
    budgets = (5, 17, 40, 100)
    # the round-off alone would have broken ties differently (what issue 20 reported)
    raw = [np.argsort(-np.abs(x), axis=1, kind="stable")[:, :40] for x in (a, b)]
    assert not all(np.array_equal(np.sort(p), np.sort(q)) for p, q in zip(*raw))
    for budget in budgets:
        ka = W.keep_largest(np.abs(a), budget)
        assert np.array_equal(ka, W.keep_largest(np.abs(b), budget))
        assert np.array_equal(W.truncate_rows(a, budget).indices,
                              W.truncate_rows(b, budget).indices)
        assert np.array_equal(truncate_fixed(a, budget)[0], truncate_fixed(b, budget)[0])
        # global truncation (norm over channels); zeros came out as +-5e-324 in b: compare sets
        na, nb = (np.linalg.norm(x[:3].T, axis=1) for x in (a, b))
        assert np.array_equal(W.keep_largest(na, budget), W.keep_largest(nb, budget))
        ga, gb = W.truncate_global(a[:3].T, budget), W.truncate_global(b[:3].T, budget)
        assert np.allclose(ga, gb, rtol=1e-15, atol=1e-300)
        # the rule: (magnitude rounded to 2^-40 of the row's max) descending, index ascending
        key = W.tie_key(np.abs(a))
        order = np.lexsort((np.broadcast_to(np.arange(a.shape[1]), a.shape), -key), axis=1)
        want = np.zeros_like(ka)
        np.put_along_axis(want, order[:, :budget], True, axis=1)
        assert np.array_equal(ka, want)


def test_weighted_lighting_ties_kept_alike(rng):
    """lighting_pixels' transport-weighted ranking uses the same rounded rule."""
    from wavetensor.relight._precompute import lighting_pixels

    n = 4
    L = np.ones((6, n, n, 3))
    L[:3] = 2.0                      # many equal Haar coefficients
    w = np.ones(6 * n * n)
    w2 = np.nextafter(w, np.where(rng.random(w.shape) < 0.5, 0.0, 2.0))
    a = lighting_pixels(L, "haar", 7, n, weights=w)
    b = lighting_pixels(L, "haar", 7, n, weights=w2)
    assert np.allclose(a, b, rtol=0, atol=1e-12)


def test_tie_key_is_relative_to_the_row_max():
    mag = np.array([[4.0, 4.0 * (1 + 2e-16), 1e-14, 0.0], [0.0, 0.0, 0.0, 0.0]])
    key = W.tie_key(mag)
    assert key[0, 0] == key[0, 1] == 2.0 ** 40 and key[0, 2] == 0 and not key[1].any()
    assert np.array_equal(W.keep_largest(mag, 1), [[True, False, False, False],
                                                    [True, False, False, False]])
