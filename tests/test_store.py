"""The resumable zarr store (``precompute_store``, ``relight_store``, ``wavetensor precompute``):
the same rows as the in-memory path, serial and Dask stores identical, a run killed with
SIGKILL resumed to the identical store, other settings refused, relighting from the store equal
to relighting in memory."""
from __future__ import annotations

import json
import os
import signal
import subprocess
import sys

import numpy as np
import pytest

from wavetensor.cli import main

pytestmark = pytest.mark.app

pytest.importorskip("trimesh")
pytest.importorskip("zarr")

from wavetensor.relight import open_store, precompute, precompute_store, relight_store  # noqa: E402
from wavetensor.relight._precompute import (  # noqa: E402
    BATCH_ELEMENTS,
    batch_vertices,
    fixed_to_csr,
    truncate_fixed,
)
from wavetensor.relight._relighter import WaveletRelighter, truncate_rows  # noqa: E402

#: 273 vertices in 5 chunks at n = 8.
KW = dict(scene="knot", size=8, n=8, families=[["haar", "haar", "haar"], ["haar", "db3", "db3"]],
          boundary="interval", v_budget=24, t_budget=40, chunk=64, progress=False)


@pytest.fixture(scope="module")
def serial(tmp_path_factory):
    path = str(tmp_path_factory.mktemp("store") / "serial")
    doc = precompute_store(path, workers=0, **KW)
    return path, doc


def test_fixed_width_rows_are_the_truncated_rows():
    rng = np.random.default_rng(3)
    c = rng.standard_normal((7, 50))
    c[2, 10:] = 0.0                                 # a row with fewer nonzeros than the budget
    for budget in (1, 12, 49, 50, None):
        ind, val = truncate_fixed(c, budget)
        assert ind.dtype == np.int32 and ind.shape == val.shape
        assert np.all(np.diff(ind, axis=1) > 0)
        ref = truncate_rows(c, budget)
        got = fixed_to_csr(ind, val, 50)
        assert (got != ref).nnz == 0
    with pytest.raises(TypeError, match="budget"):
        truncate_fixed(c, 2.5)


def test_batches_bound_the_working_arrays():
    for n in (8, 32, 64, 128):
        assert batch_vertices(n) * 6 * n * n <= max(BATCH_ELEMENTS, 6 * n * n)


def test_store_holds_the_in_memory_rows(serial):
    from wavetensor.relight._inputs import resolve_brdf
    from wavetensor.relight._scene import load_scene

    path, doc = serial
    assert doc["complete"] and doc["chunks"] == 5 and doc["computed_chunks"] == 5
    assert doc["vertices"] == 273 and doc["rays"] > 0
    st = open_store(path)
    assert st.verify() == 5
    assert st.meta["settings"]["wavetensor_version"]
    scene = load_scene("knot", size=8)
    pre = precompute(scene, 8, resolve_brdf("glossy"), ("haar",), ("haar", "db3:interval"),
                     24, 40, progress=False)
    for factor, key, ref in (("V", "haar", pre.Vc["haar"]), ("T", "haar", pre.Tc["haar"]),
                             ("T", "db3:interval", pre.Tc["db3:interval"])):
        ind = st.array(factor, key, "indices")[:]
        val = st.array(factor, key, "values")[:]
        got = fixed_to_csr(ind, val, st.N)
        assert got.shape == ref.shape
        # float32 values: exactly the rounded in-memory values, same indices
        assert np.array_equal(got.indices, ref.indices) and np.array_equal(got.indptr,
                                                                             ref.indptr)
        assert np.array_equal(got.data, ref.data.astype(np.float32).astype(np.float64))


def test_relight_store_equals_relighting_in_memory(tmp_path):
    from wavetensor.relight._envmap import load_envmap
    from wavetensor.relight._inputs import resolve_brdf
    from wavetensor.relight._scene import load_scene

    path = str(tmp_path / "f64")
    precompute_store(path, workers=0, dtype="float64", **KW)
    scene = load_scene("knot", size=8)
    L = load_envmap("sky", 8)
    pre = precompute(scene, 8, resolve_brdf("glossy"), ("haar",), ("haar", "db3:interval"),
                     24, 40, lights={"env": L}, progress=False)
    for triple, tkey, route, keep in ((("haar",) * 3, "haar", "haar", False),
                                      (("haar", "db3", "db3"), "db3:interval", "basis", False),
                                      (("haar", "db3", "db3"), "db3:interval", "split", True)):
        # streamed: the factored route; rows kept in memory: the split route's tables
        doc = relight_store(path, L, families=triple, l_budget=[16, None], out=str(tmp_path),
                            progress=False, frames=2, keep_rows=keep)
        assert doc["method"] == route and doc["truth"]["vertices"] == "full"
        rl = WaveletRelighter.from_coefficients(pre.Vc["haar"], pre.Tc[tkey], (6, 8, 8), triple,
                                                24, 40, boundary="interval")
        for rec, lb in zip(doc["results"], [16, None]):
            ref = rl.relight(L, lb, method=route)
            got = np.load(tmp_path / rec["radiance"])
            scale = np.abs(ref).max()
            assert np.abs(got - ref).max() <= 1e3 * np.finfo(float).eps * scale
            truth_err = np.linalg.norm(ref - pre.truth["env"]) / np.linalg.norm(pre.truth["env"])
            assert rec["vertex_relative_l2"] == pytest.approx(truth_err, rel=1e-9)
            assert rec["vertex_truth"] == "full" and "relative_l2" not in rec


def test_relight_store_samples_the_truth(serial):
    path, _ = serial
    doc = relight_store(path, "sky", l_budget=[32], truth_sample=50, progress=False)
    t = doc["truth"]
    assert t["vertices"] == "sampled" and t["count"] == 50 and "50 random vertices" in t["note"]
    assert 0 < doc["results"][0]["vertex_relative_l2"] < 1
    assert doc["results"][0]["vertex_truth"] == "sampled"
    full = relight_store(path, "sky", l_budget=[32], progress=False)
    assert full["truth"]["vertices"] == "full"


def test_other_settings_are_refused(serial, tmp_path):
    path, doc = serial
    again = precompute_store(path, workers=0, **KW)          # same settings: nothing to do
    assert again["computed_chunks"] == 0 and again["digest"] == doc["digest"]
    with pytest.raises(ValueError, match=r"other settings \(.*t_budget: 41 here, 40 in the st"):
        precompute_store(path, workers=0, **dict(KW, t_budget=41))
    with pytest.raises(ValueError, match="scene: 'knot-9'"):
        precompute_store(path, workers=0, **dict(KW, size=9))
    other = tmp_path / "notastore"
    other.mkdir()
    (other / "file.txt").write_text("x")
    with pytest.raises(ValueError, match="not a wavetensor store"):
        precompute_store(str(other), workers=0, **KW)
    with pytest.raises(ValueError, match=r"no T rows in 'db2:interval' \(it holds haar, db3"):
        relight_store(path, "sky", families=("haar", "db2", "db2"), progress=False)
    with pytest.raises(ValueError, match="does not exist"):
        open_store(str(tmp_path / "missing"))


_KILLER = """
import json, os, signal, sys
from wavetensor.relight._store import precompute_store

def hook(event, chunk):
    if event == sys.argv[2] and chunk == int(sys.argv[3]):
        os.kill(os.getpid(), signal.SIGKILL)

if __name__ == "__main__":
    precompute_store(sys.argv[1], workers=0, _hook=hook, **json.loads(sys.argv[4]))
"""


@pytest.mark.parametrize("event,chunk", [("written", 1), ("marked", 2)])
def test_killed_run_resumes_to_the_identical_store(serial, tmp_path, event, chunk):
    path = str(tmp_path / "killed")
    proc = subprocess.run([sys.executable, "-c", _KILLER, path, event, str(chunk),
                           json.dumps(KW)], capture_output=True, text=True, timeout=120,
                          cwd=tmp_path)          # outside the checkout: the install runs
    assert proc.returncode == -signal.SIGKILL, proc.stderr
    st = open_store(path, complete=False)
    done = st.done()
    assert done == set(range(chunk + (event == "marked")))      # chunk k's rows, no marker
    with pytest.raises(ValueError, match="incomplete"):
        relight_store(path, "sky", progress=False)
    doc = precompute_store(path, workers=0, **KW)
    assert doc["resumed_chunks"] == len(done) and doc["computed_chunks"] == 5 - len(done)
    assert doc["digest"] == serial[1]["digest"]
    assert open_store(path).verify() == 5


@pytest.mark.slow
def test_local_cluster_store_is_identical_to_serial(serial, tmp_path):
    pytest.importorskip("distributed")
    path = str(tmp_path / "dask")
    doc = precompute_store(path, workers=2, **KW)
    assert doc["scheduler"] == "local" and doc["workers"] == 2
    assert doc["digest"] == serial[1]["digest"]
    a, b = open_store(path), open_store(serial[0])
    assert a.verify() == 5
    for name in a._names():
        assert np.array_equal(a._group[name][:], b._group[name][:])


def test_workers_rebuild_a_built_in_scene_and_check_its_digest():
    # Dask workers get a built-in scene as its spec and digest, not as scattered arrays
    from wavetensor.relight import load_scene
    from wavetensor.relight._store import _SceneSpec, _worker_scene, scene_digest

    digest = scene_digest(load_scene("knot", size=8))
    got = _worker_scene(_SceneSpec(("knot", 8, "y"), digest))
    assert scene_digest(got) == digest
    assert _worker_scene(_SceneSpec(("knot", 8, "y"), digest)) is got     # built once
    with pytest.raises(ValueError, match="differs from the client"):
        _worker_scene(_SceneSpec(("knot", 9, "y"), digest))


@pytest.mark.slow
def test_existing_cluster_by_address(serial, tmp_path):
    distributed = pytest.importorskip("distributed")
    with distributed.LocalCluster(n_workers=1, threads_per_worker=1, processes=False,
                                  dashboard_address=":0") as cluster:
        doc = precompute_store(str(tmp_path / "addr"), scheduler=cluster.scheduler_address,
                               **KW)
    assert doc["scheduler"] == cluster.scheduler_address and doc["workers"] == 1
    assert doc["digest"] == serial[1]["digest"]
    with pytest.raises(ValueError, match="either scheduler"):
        precompute_store(str(tmp_path / "x"), scheduler="tcp://127.0.0.1:1", workers=2, **KW)


def test_cli_precompute_and_relight_store(tmp_path, capsys):
    store = str(tmp_path / "cli")
    argv = ["precompute", "--scene", "knot", "--size", "4", "--n", "8", "--families",
            "haar,haar,haar", "--v-budget", "16", "--t-budget", "16", "--chunk", "40",
            "--workers", "0", "--store", store, "--no-progress", "--json"]
    assert main(argv) == 0
    doc = json.loads(capsys.readouterr().out)
    assert doc["complete"] and doc["chunks"] == -(-doc["vertices"] // 40)
    assert main(["relight", "--store", store, "--l-budget", "8,all", "--out",
                 str(tmp_path / "out"), "--no-progress", "--json"]) == 0
    rel = json.loads(capsys.readouterr().out)
    assert rel["families"] == ["haar", "haar", "haar"] and rel["method"] == "haar"
    assert os.path.isfile(tmp_path / "out" / "metrics.json")
    assert main(["relight", "--store", store, "--l-budget", "8,all", "--keep-rows",
                 "--no-progress", "--json"]) == 0                 # rows kept: same numbers
    kept = json.loads(capsys.readouterr().out)
    assert [r["vertex_relative_l2"] for r in kept["results"]] == pytest.approx(
        [r["vertex_relative_l2"] for r in rel["results"]], rel=1e-12)
    assert main(argv[:-4] + ["--n", "16", "--store", store, "--no-progress"]) == 2
    err = capsys.readouterr().err
    assert "other settings" in err and "n: 16 here, 8 in the store" in err
    assert "Traceback" not in err
