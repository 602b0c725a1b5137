"""Issue 12: memory guards before building, the shipped database checked at load, CLI input
checks through the API, orphaned temporary files."""
from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
import time
import zipfile
from pathlib import Path

import numpy as np
import pytest

import wavetensor as wt
from wavetensor import _cache
from wavetensor._cache import CacheWarning
from wavetensor._engine import DEFAULT_TOL, estimate_build
from wavetensor.cli import main

_RSS_CHILD = r"""
import json, resource, sys, time
import wavetensor as wt
from wavetensor.cli import main
base = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
t0 = time.perf_counter()
if sys.argv[1] == "build":
    code = main(["build", "-f", "haar,haar,haar", "-s", "67108864"])
    err = None
else:
    code = None
    try:
        wt.basis_matrix("db3", 2 ** 15)
        err = None
    except wt.MemoryBudgetError as exc:
        err = str(exc)
seconds = time.perf_counter() - t0
peak = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
print(json.dumps({"code": code, "err": err, "seconds": seconds, "grew_kib": peak - base}))
"""


@pytest.mark.skipif(sys.platform == "win32", reason="resource module")
@pytest.mark.parametrize("what", ["build", "basis_matrix"])
def test_huge_requests_refused_fast_without_allocating(what, tmp_path):
    env = dict(os.environ, WAVETENSOR_CACHE=str(tmp_path / "c"))
    env.pop("WAVETENSOR_MEMORY_BUDGET", None)
    proc = subprocess.run([sys.executable, "-c", _RSS_CHILD, what], capture_output=True,
                          text=True, timeout=300, env=env,
                          cwd=tmp_path)          # outside the checkout: the install runs
    assert proc.returncode == 0, proc.stderr
    out = json.loads(proc.stdout.strip().splitlines()[-1])
    if what == "build":
        assert out["code"] == 2
        assert "memory budget" in proc.stderr and "GiB" in proc.stderr
        assert len(proc.stderr.strip().splitlines()) == 1
        assert not (tmp_path / "c").exists()          # nothing written, not even a lock
    else:
        assert out["err"] and "memory budget" in out["err"]
    assert out["seconds"] < 1.0
    assert out["grew_kib"] < 200 * 1024          # peak RSS grew by less than 200 MiB


@pytest.mark.parametrize("fams, shape, layout, mode", [
    (("haar", "db3", "db3"), (64,), "nonstandard", "discrete"),
    (("coif5", "sym5", "haar"), (32,), "nonstandard", "discrete"),
    (("haar", "db2", "db3"), (16, 16), "nonstandard", "discrete"),
    (("haar", "db2", "db3"), (8, 8), "standard", "discrete"),
    (("db2", "db3"), (32,), "nonstandard", "continuous"),
])
def test_estimate_bounds_the_build(fams, shape, layout, mode):
    T = wt.binding_tensor(fams, shape, layout=layout, mode=mode, cache=False)
    est = estimate_build(fams, len(shape), shape[-1], T.levels, T.layout, mode)
    assert est["branches"] == T.stats["branches"]
    assert T.stats["entries"] <= est["entries"] <= 4 * max(T.stats["candidates"], 1)


def test_small_budget_refuses_a_build(monkeypatch):
    monkeypatch.setenv("WAVETENSOR_MEMORY_BUDGET", "64K")
    with pytest.raises(wt.MemoryBudgetError, match="building this tensor needs"):
        wt.binding_tensor(("haar", "db3", "db3"), (64,), cache=False)
    with pytest.raises(wt.MemoryBudgetError, match="basis_matrix"):
        wt.basis_matrix("db3", 256)


def _shipped():
    folder = _cache.shipped_dir()
    if folder is None:
        pytest.skip("no shipped database in this installation")
    return folder


def test_shipped_entry_with_rescaled_values_is_not_used(tmp_path, monkeypatch):
    """A shipped file whose values are x1.001 (checksum recomputed) differs from the manifest."""
    folder = _shipped()
    copy = tmp_path / "tensors"
    shutil.copytree(folder, copy)
    fams, shape = ("db2", "db2", "db2"), (8, 8)
    params = _cache.entry_params(fams, shape, "nonstandard", 3, "discrete", DEFAULT_TOL)
    path = copy / _cache.entry_name(params)
    arrays = {k: np.array(v) for k, v in _cache._read_arrays(path).items()}
    arrays["branch/vals"] = arrays["branch/vals"] * 1.001
    arrays["meta/checksum"] = np.array(_cache.checksum(arrays))
    with zipfile.ZipFile(path, "w") as zf:
        for key, value in sorted(arrays.items()):
            with zf.open(key + ".npy", "w") as fh:
                np.lib.format.write_array(fh, value)
    monkeypatch.setattr(_cache, "shipped_dir", lambda: copy)
    monkeypatch.setenv("WAVETENSOR_CACHE", str(tmp_path / "user"))
    with pytest.warns(CacheWarning, match="SHA-256 differs from manifest.json"):
        T = wt.binding_tensor(fams, shape)
    assert T.cache_info["status"] == "miss" and T.cache_info["location"] == "user"
    fresh = wt.binding_tensor(fams, shape, cache=False)
    np.testing.assert_array_equal(T.data, fresh.data)
    bad = [r for r in _cache.verify() if r["status"] == "bad"]
    assert [r["name"] for r in bad] == [path.name]


def test_orphans_listed_cleared_and_swept(tmp_path, monkeypatch):
    cache = tmp_path / "c"
    monkeypatch.setenv("WAVETENSOR_CACHE", str(cache))
    monkeypatch.setattr(_cache, "shipped_dir", lambda: None)
    T = wt.binding_tensor(("haar", "db2"), (8,))
    name = os.path.basename(T.cache_info["path"])
    mine = cache / f".{name}.abc123.tmp"
    other = cache / ".discrete-1d-other.npz.xyz.tmp"
    old = cache / ".discrete-1d-old.npz.zzz.tmp"
    for p in (mine, other, old):
        p.write_bytes(b"partial")
    os.utime(old, (time.time() - 2 * _cache.STALE_TMP_SECONDS,) * 2)
    rows = _cache.list_entries()
    assert sorted(r["name"] for r in rows if r["kind"] == "orphan") == sorted(
        p.name for p in (mine, other, old))
    assert sum(r["status"] == "orphan" for r in _cache.verify()) == 3
    os.unlink(T.cache_info["path"])          # a rebuild takes the entry's lock and sweeps
    wt.binding_tensor(("haar", "db2"), (8,))
    assert not mine.exists() and not old.exists() and other.exists()
    removed = _cache.clear()
    assert str(other) in removed and not other.exists()


def test_list_and_verify_survive_unreadable_files(tmp_path, monkeypatch, capsys):
    cache = tmp_path / "c"
    cache.mkdir()
    monkeypatch.setattr(_cache, "shipped_dir", lambda: None)
    (cache / "empty.npz").write_bytes(b"")
    (cache / "folder.npz").mkdir()
    if hasattr(os, "mkfifo"):
        os.mkfifo(cache / "fifo.npz")
    assert main(["cache", "list", "--cache-dir", str(cache)]) == 0
    out = capsys.readouterr().out
    assert "unreadable" in out and "empty.npz" in out
    assert main(["cache", "verify", "--cache-dir", str(cache)]) == 1
    out = capsys.readouterr().out
    assert "not a regular file" in out


@pytest.mark.parametrize("argv, message", [
    (["build", "-f", "haar,,db3", "-s", "8"], "empty family name"),
    (["build", "-f", "haar,haar,haar", "-s", "8", "--tol", "nan"], "tol = nan"),
    (["build", "-f", "haar,haar,haar", "-s", "8", "--tol", "inf"], "tol = inf"),
    (["build", "-f", "haar,haar,haar", "-s", "8", "--tol", "-1"], "tol = -1"),
])
def test_cli_bad_inputs_exit_2(argv, message, tmp_path, monkeypatch, capsys):
    monkeypatch.setenv("WAVETENSOR_CACHE", str(tmp_path / "c"))
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert message in err
    assert not (tmp_path / "c").exists() or not list((tmp_path / "c").glob("*.npz"))


@pytest.mark.app
@pytest.mark.parametrize("extra, message", [
    (["--index", "-1", "-o", "{tmp}/x.png"], "--index"),
    (["-o", "{tmp}"], "is a folder"),
    (["-o", "{tmp}/missing/x.png"], "does not exist"),
])
def test_slice_bad_inputs_exit_2(extra, message, tmp_path, monkeypatch, capsys):
    pytest.importorskip("pyvista")
    monkeypatch.setenv("WAVETENSOR_CACHE", str(tmp_path / "c"))
    extra = [e.replace("{tmp}", str(tmp_path)) for e in extra]
    assert main(["slice", "-f", "haar,haar,haar", "-s", "8"] + extra) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and message in err[0]


# ---------------------------------------------------------------------------------------
# Relight inputs: checked before any work, nothing half-written
# ---------------------------------------------------------------------------------------
def _tri(vertices, faces=((0, 1, 2),)):
    from wavetensor.relight import Scene

    v = np.asarray(vertices, dtype=np.float64)
    return Scene(v, np.asarray(faces, dtype=np.int64).reshape(-1, 3), np.tile([0, 0, 1.0],
                                                                             (len(v), 1)))


@pytest.mark.parametrize("vertices, faces, message", [
    ([[0, 0, 0], [1, 0, 0], [np.nan, 1, 0]], [[0, 1, 2]], "NaN or infinite"),
    ([[0, 0, 0], [1, 0, 0], [np.inf, 1, 0]], [[0, 1, 2]], "NaN or infinite"),
    ([[0, 0, 0], [1, 0, 0], [2, 0, 0]], [[0, 1, 2]], "zero total area"),
    ([[0, 0, 0], [1, 0, 0], [0, 1, 0]], np.zeros((0, 3)), "no faces"),
])
def test_bad_meshes_refused(vertices, faces, message):
    with pytest.raises(ValueError, match=message):
        _tri(vertices, faces)


@pytest.mark.parametrize("value, message", [(np.inf, "NaN or infinite"),
                                            (np.nan, "NaN or infinite"),
                                            (-1.0, "negative")])
def test_bad_images_refused_before_resampling(value, message):
    from wavetensor.relight._envmap import resample_envmap
    from wavetensor.relight._inputs import check_envmap

    img = np.ones((16, 32, 3))
    img[3, 5, 1] = value
    with pytest.raises(ValueError, match=message):
        resample_envmap(img, 8)                      # one pixel of 512, at n = 8
    cube = np.ones((6, 8, 8, 3))
    cube[0, 1, 2, 0] = value
    with pytest.raises(ValueError, match=message):
        check_envmap(cube, 8)


@pytest.mark.app
def test_failed_relight_writes_nothing(tmp_path):
    from wavetensor.relight import relight

    cube = np.ones((6, 8, 8, 3))
    cube[0, 0, 0, 0] = -1
    out = tmp_path / "out"
    with pytest.raises(ValueError, match="negative"):
        relight("knot", cube, n=8, size=8, out=str(out), progress=False)
    assert not out.exists() and not list(tmp_path.iterdir())


def test_staged_folder(tmp_path):
    from wavetensor.relight._outputs import staged_folder

    out = tmp_path / "out"
    with pytest.raises(RuntimeError), staged_folder(out) as tmp:
        (Path(tmp) / "a.txt").write_text("partial")
        raise RuntimeError("failed")
    assert not out.exists() and not list(tmp_path.iterdir())
    with staged_folder(out) as tmp:
        (Path(tmp) / "a.txt").write_text("one")
    with staged_folder(out) as tmp:
        os.makedirs(Path(tmp) / "images")
        (Path(tmp) / "images" / "b.txt").write_text("two")
    assert (out / "a.txt").read_text() == "one" and (out / "images" / "b.txt").exists()
    assert sorted(p.name for p in tmp_path.iterdir()) == ["out"]
