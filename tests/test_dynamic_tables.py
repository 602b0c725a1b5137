"""BRDF tables as cache entries, the shipped tables, build --spec, and the orbit command."""
from __future__ import annotations

import hashlib
import json
import os
import warnings

import numpy as np
import pytest

pytest.importorskip("trimesh")
pytest.importorskip("embreex")

from wavetensor._cache import CacheWarning  # noqa: E402
from wavetensor.relight import make_brdf  # noqa: E402
from wavetensor.relight.dynamic import build_table  # noqa: E402
from wavetensor.relight.dynamic._table_cache import (  # noqa: E402
    load_or_build_table,
    load_table,
    save_table,
    shipped_tables_dir,
    table_key,
    table_name,
)

pytestmark = pytest.mark.app


def test_roundtrip_and_damaged_files_are_not_served(tmp_path):
    brdf = make_brdf("glossy", exponent=16.0)
    t1, src = load_or_build_table(brdf, "db3", 8, 4, 16, "interval", cache_dir=tmp_path,
                                  progress=False)
    assert src == "built"
    t2, src = load_or_build_table(brdf, "db3", 8, 4, 16, "interval", cache_dir=tmp_path,
                                  progress=False)
    assert src == "user cache"
    assert np.array_equal(t1.indices, t2.indices) and np.array_equal(t1.values, t2.values)
    assert t1.key() == t2.key()
    path = tmp_path / "brdf-tables" / table_name(t1.key())
    # a forged value: the arrays no longer match their SHA-256
    with np.load(path) as z:
        arrays = {k: z[k] for k in z.files}
    arrays["values"] = arrays["values"].copy()
    arrays["values"][0, 0, 0] += 1e-9
    with open(path, "wb") as fh:
        np.savez(fh, **arrays)
    with pytest.raises(ValueError, match="SHA-256"):
        load_table(path, t1.key())
    with pytest.warns(CacheWarning, match="SHA-256"):
        t3, src = load_or_build_table(brdf, "db3", 8, 4, 16, "interval", cache_dir=tmp_path,
                                      progress=False)
    assert src == "built" and np.array_equal(t3.values, t1.values)
    # another table's file under this name: its key differs
    other = build_table(make_brdf("glossy", exponent=8.0), "db3", n=8, resolution=4,
                        budget=16, boundary="interval", progress=False)
    p2 = save_table(other, tmp_path / "x")
    with pytest.raises(ValueError, match="key differs"):
        load_table(p2, t1.key())
    path.write_bytes(b"not a table")
    with pytest.raises(ValueError, match="not a readable table"):
        load_table(path, t1.key())


def test_the_basis_is_in_the_key():
    brdf = make_brdf("glossy", exponent=32.0)
    a = table_key(brdf, "db3", 32, 16, 128, "interval")
    b = table_key(brdf, "db3", 32, 16, 128, "periodic")
    assert a["basis"] != b["basis"] and table_name(a) != table_name(b)


def test_shipped_tables_match_a_fresh_build():
    """The shipped files are those of the manifest, and each equals the table built now."""
    import importlib.util
    import sys

    folder = shipped_tables_dir()
    manifest = json.loads((folder / "manifest.json").read_text())
    assert sorted(manifest["files"]) == sorted(p.name for p in folder.glob("brdf-*.npz"))
    for name, sha in manifest["files"].items():
        assert hashlib.sha256((folder / name).read_bytes()).hexdigest() == sha
    root = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
    spec = importlib.util.spec_from_file_location(
        "build_brdf_tables", os.path.join(root, "tools", "build_brdf_tables.py"))
    if spec is None or not os.path.exists(spec.origin):
        pytest.skip("tools/ is not in this checkout")
    mod = importlib.util.module_from_spec(spec)
    sys.modules["build_brdf_tables"] = mod
    spec.loader.exec_module(mod)
    for fresh in mod.tables():
        stored = load_table(folder / table_name(fresh.key()), fresh.key())
        assert np.array_equal(stored.indices, fresh.indices)
        scale = np.abs(fresh.values).max()
        assert np.abs(stored.values - fresh.values).max() <= 1e-12 * scale


def test_build_spec_builds_tables(tmp_path, capsys):
    from wavetensor.cli import main

    spec = tmp_path / "t.toml"
    spec.write_text('[[brdf_table]]\nbrdfs = ["glossy", "lambert"]\nexponents = [8, 32]\n'
                    'families = ["haar", "db3"]\nboundaries = ["interval"]\nn = [4]\n'
                    'resolutions = [2]\nbudgets = [8]\n')
    out = tmp_path / "db"
    assert main(["build", "--spec", str(spec), "--out", str(out), "--json"]) == 0
    rows = json.loads(capsys.readouterr().out)["brdf_tables"]
    assert len(rows) == 6 and {r["status"] for r in rows} == {"built"}
    assert main(["build", "--spec", str(spec), "--out", str(out), "--json"]) == 0
    rows = json.loads(capsys.readouterr().out)["brdf_tables"]
    assert {r["status"] for r in rows} == {"present"}
    bad = tmp_path / "bad.toml"
    bad.write_text('[[brdf_table]]\nbrdfs = ["blinn"]\n')
    capsys.readouterr()
    assert main(["build", "--spec", str(bad), "--out", str(out)]) != 0
    assert "'blinn'" in capsys.readouterr().err


def test_relight_orbit_command(tmp_path, capsys):
    from wavetensor.cli import main

    out = tmp_path / "o"
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", category=DeprecationWarning)
        rc = main(["relight", "--size", "8", "--n", "4", "--orbit", "30", "--rotate-env", "10",
                   "--frames", "2", "--exponent", "8,32", "--l-budget", "16", "--v-budget",
                   "16", "--t-budget", "16", "--table-resolution", "2", "--image-size",
                   "64x48", "--out", str(out), "--json", "--no-progress"])
    assert rc == 0
    doc = json.loads(capsys.readouterr().out)
    assert doc["rays"]["cast_once"] and doc["rays"]["materials"] == 2
    assert [r["exponent"] for r in doc["results"]] == [8.0, 32.0]
    for r in doc["results"]:
        assert [f["camera"] for f in r["frames"]] == [[25.0, 35.0], [25.0, 65.0]]
        for f in r["frames"]:
            assert 0 <= f["relative_l2"] < 1 and 0 <= f["table_vertex_relative_l2"] < 1
    assert (out / "frame000.png").is_file() and (out / "metrics.json").is_file()


@pytest.mark.parametrize("argv,match", [
    (["--method", "double", "--orbit", "30"], "fixed-view baseline"),
    (["--method", "split", "--orbit", "30"], "split"),
    (["--lookup", "nearest"], "without --orbit"),
    (["--table-resolution", "3", "--orbit", "30"], "power of two"),
    (["--exponent", "8,-1"], "positive"),
])
def test_relight_orbit_refusals(tmp_path, capsys, argv, match):
    from wavetensor.cli import main

    rc = None
    try:
        rc = main(["relight", "--size", "8", "--n", "4", "--out", str(tmp_path / "o"),
                   "--no-progress", *argv])
    except (ValueError, SystemExit) as exc:
        text = str(exc) + capsys.readouterr().err
        assert match in text
        return
    assert rc != 0
    assert match in capsys.readouterr().err


def test_store_orbit(tmp_path, capsys):
    """A store's visibility rows relit at a changing view, exact when nothing is truncated."""
    from wavetensor.cli import main

    store = str(tmp_path / "s")
    assert main(["precompute", "--scene", "knot", "--size", "4", "--n", "4", "--families",
                 "haar,db3,db3", "--boundary", "interval", "--v-budget", "all", "--t-budget",
                 "all", "--chunk", "40", "--workers", "0", "--store", store, "--no-progress",
                 "--json"]) == 0
    capsys.readouterr()
    rc = main(["relight", "--store", store, "--orbit", "45", "--rotate-env", "20", "--frames",
               "2", "--keep-rows", "--l-budget", "all", "--lookup", "exact", "--no-progress",
               "--json"])
    assert rc == 0
    doc = json.loads(capsys.readouterr().out)
    assert doc["method"] == "entry" and doc["view"].startswith("changing")
    assert doc["table_source"] == "built" and os.listdir(os.path.join(store, "brdf-tables"))
    frames = doc["results"][0]["frames"]
    assert [f["camera"] for f in frames] == [[25.0, 35.0], [25.0, 80.0]]
    for f in frames:
        assert f["vertex_relative_l2"] < 1e-10        # nothing truncated, exact lookup
    assert main(["relight", "--store", store, "--orbit", "45", "--keep-rows", "--frames", "1",
                 "--l-budget", "8", "--no-progress", "--json"]) == 0
    assert json.loads(capsys.readouterr().out)["table_source"] == "store"
    assert main(["store", "verify", store, "--json"]) == 0      # the tables beside the rows
    capsys.readouterr()
    assert main(["relight", "--store", store, "--orbit", "45", "--no-progress"]) == 2
    assert "--keep-rows" in capsys.readouterr().err
    assert main(["relight", "--store", store, "--lookup", "nearest", "--no-progress"]) == 2
    assert "without --orbit" in capsys.readouterr().err
    assert main(["relight", "--store", store, "--method", "entry", "--no-progress"]) == 2
    assert "changing view" in capsys.readouterr().err
