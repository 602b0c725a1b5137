"""Tensor databases (issue 15): spec files, builds (serial and on Dask), skipping, manifests,
the read-only search path and manifest mismatches."""
from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

import wavetensor as wt
from wavetensor import _cache
from wavetensor._cache import CacheWarning
from wavetensor._database import (
    DATABASES_ENV,
    build_from_spec,
    database_dirs,
    load_spec,
    read_manifest,
)
from wavetensor.cli import main

SMALL_SPEC = """
[[group]]
mixes_of = ["haar", "db2"]
orders = [3]
shapes = ["8x8"]

[[group]]
families = [["haar", "db3"]]
shapes = [16]
"""


@pytest.fixture
def spec(tmp_path):
    path = tmp_path / "spec.toml"
    path.write_text(SMALL_SPEC)
    return path


@pytest.fixture
def isolated(tmp_path, monkeypatch):
    """Empty user cache, no database on the path, no shipped database."""
    monkeypatch.setenv("WAVETENSOR_CACHE", str(tmp_path / "user"))
    monkeypatch.delenv(DATABASES_ENV, raising=False)
    monkeypatch.setattr(_cache, "shipped_dir", lambda: None)
    return tmp_path / "user"


def test_spec_all_ordered_mixes():
    path = Path(__file__).resolve().parent.parent / "benchmarks" / "database_125.toml"
    entries = load_spec(path)
    assert len(entries) == 250
    assert len({tuple(e["families"]) for e in entries}) == 125
    assert {tuple(e["shape"]) for e in entries} == {(16, 16), (6, 8, 8)}


@pytest.mark.parametrize("text, message", [
    ("[[group]]\nshapes = [8]\n", "exactly one of 'families' or 'mixes_of'"),
    ("[[group]]\nfamilies = [['haar','haar']]\n", "needs 'shapes'"),
    ("[[group]]\nfamilies = [['haar','haar']]\nshapes = ['12']\n", "not a power of two"),
    ("[[group]]\nfamilies = [['haar','nosuch']]\nshapes = [8]\n", "nosuch"),
    ("[[group]]\nfamilies = [['haar','haar']]\nshapes = [8]\ncolour = 1\n", "unknown keys"),
    ("[[group]]\nfamilies = [['haar','haar']]\nshapes = [8]\nlevels = [9]\n", "levels"),
    ("[[group]]\nfamilies = [['haar','haar']]\nshapes = [8]\nboundaries = ['wrap']\n",
     "use 'periodic' or 'interval'"),
    ("[[group]]\nfamilies = [['db2','db2']]\nshapes = [8]\nboundaries = ['interval']\n"
     "modes = ['continuous']\n", "no interval bases"),
    ("[[group]]\nfamilies = [['haar','haar']]\nshapes = [8]\ntol = nan\n", "tol"),
    ("[[group]\n", "not valid TOML"),
    ("x = 1\n", r"no \[\[group\]\]"),
])
def test_spec_errors(tmp_path, text, message):
    path = tmp_path / "bad.toml"
    path.write_text(text)
    with pytest.raises(ValueError, match=message):
        load_spec(path)


def test_serial_build_skip_and_manifest(spec, tmp_path, isolated):
    db = tmp_path / "db"
    plan = build_from_spec(spec, db, dry_run=True)
    assert plan["built"] == 0 and not db.exists()
    assert all(r["est_bytes"] > 0 and r["est_seconds"] > 0 for r in plan["plan"])
    res = build_from_spec(spec, db, workers=0)
    assert res["entries"] == res["built"] == 9 and res["skipped"] == 0
    manifest = read_manifest(db)
    assert len(manifest["entries"]) == 9
    for e in manifest["entries"]:
        assert (db / e["file"]).is_file() and e["sha256"] == _cache._sha256(db / e["file"])
    again = build_from_spec(spec, db, workers=0)
    assert again["built"] == 0 and again["skipped"] == 9
    # a damaged entry is no longer 'present': it is rebuilt, the rest skipped
    victim = db / manifest["entries"][0]["file"]
    victim.write_bytes(b"junk")
    third = build_from_spec(spec, db, workers=0)
    assert third["built"] == 1 and third["skipped"] == 8
    assert _cache._sha256(victim) == manifest["entries"][0]["sha256"]   # same bytes again


def test_cli_spec_dry_run_and_build(spec, tmp_path, isolated, capsys):
    db = tmp_path / "db"
    assert main(["build", "--spec", str(spec), "--out", str(db), "--dry-run"]) == 0
    out = capsys.readouterr().out
    assert "9 entries: 9 to build" in out and not db.exists()
    assert main(["build", "--spec", str(spec), "--out", str(db), "--serial"]) == 0
    captured = capsys.readouterr()
    assert "9 built, 0 skipped" in captured.out and "[9/9]" in captured.err
    assert main(["build", "--spec", str(tmp_path / "missing.toml")]) == 2
    assert "cannot be read" in capsys.readouterr().err
    assert main(["build"]) == 2
    assert "--families and --shape" in capsys.readouterr().err


def test_search_path_order(tmp_path, monkeypatch):
    a, b, c = (tmp_path / x for x in "abc")
    monkeypatch.setenv(DATABASES_ENV, os.pathsep.join([str(b), str(c), str(b)]))
    monkeypatch.setattr(_cache, "shipped_dir", lambda: tmp_path / "ship")
    assert database_dirs([a]) == [a, b, c, tmp_path / "ship"]


_READER = r"""
import json, sys, warnings
import numpy as np
import wavetensor as wt
warnings.simplefilter("error")
rows = []
for p in json.loads(sys.argv[1]):
    T = wt.binding_tensor(p["families"], tuple(p["shape"]), levels=p["levels"])
    F = wt.binding_tensor(p["families"], tuple(p["shape"]), levels=p["levels"], cache=False)
    rows.append([T.cache_info["status"], T.cache_info["location"], T.cache_info["path"],
                 bool(np.array_equal(T.coords, F.coords) and np.array_equal(T.data, F.data))])
print(json.dumps(rows))
"""


def _snapshot(folder):
    return sorted((p.name, p.stat().st_size, p.stat().st_mtime_ns) for p in folder.iterdir())


def test_read_only_database_used_by_a_fresh_process(spec, tmp_path, isolated):
    db = tmp_path / "db"
    build_from_spec(spec, db, workers=0)
    for p in [db, *db.iterdir()]:
        os.chmod(p, 0o555 if p.is_dir() else 0o444)
    before = _snapshot(db)
    user = tmp_path / "empty-user-cache"
    env = dict(os.environ, WAVETENSOR_CACHE=str(user), **{DATABASES_ENV: str(db)})
    try:
        proc = subprocess.run([sys.executable, "-c", _READER, json.dumps(load_spec(spec))],
                              capture_output=True, text=True, timeout=300, env=env,
                              cwd=user.parent)   # outside the checkout: the install runs
    finally:
        for p in [db, *db.iterdir()]:
            os.chmod(p, 0o755 if p.is_dir() else 0o644)
    assert proc.returncode == 0, proc.stderr
    rows = json.loads(proc.stdout.strip().splitlines()[-1])
    assert len(rows) == 9
    for status, location, path, same in rows:
        assert (status, location) == ("hit", "database") and Path(path).parent == db and same
    assert _snapshot(db) == before
    assert not user.exists()


def test_manifest_mismatch_reported_not_used(spec, tmp_path, isolated):
    db = tmp_path / "db"
    build_from_spec(spec, db, workers=0)
    entries = load_spec(spec)
    victim, donor = entries[0], entries[1]
    vname = _cache.entry_name(victim)
    shutil.copyfile(db / _cache.entry_name(donor), db / vname)     # another valid entry
    fams, shape = victim["families"], tuple(victim["shape"])
    with pytest.warns(CacheWarning, match="SHA-256 differs from manifest.json"):
        T = wt.binding_tensor(fams, shape, databases=[db])
    assert T.cache_info["status"] == "miss" and T.cache_info["location"] == "user"
    F = wt.binding_tensor(fams, shape, cache=False)
    np.testing.assert_array_equal(T.data, F.data)
    bad = [r for r in _cache.verify(databases=[db]) if r["status"] == "bad"]
    assert [r["name"] for r in bad] == [vname]


def test_unlisted_file_not_used(tmp_path, isolated):
    db = tmp_path / "db"
    db.mkdir()
    T = wt.binding_tensor(("haar", "db2"), (8,), cache_dir=tmp_path / "other")
    shutil.copy(T.cache_info["path"], db)
    (db / "manifest.json").write_text(json.dumps({"entries": []}))
    with pytest.warns(CacheWarning, match="not listed"):
        U = wt.binding_tensor(("haar", "db2"), (8,), databases=[db])
    assert U.cache_info["location"] == "user"


def test_cache_list_and_verify_report_every_database(spec, tmp_path, isolated, capsys,
                                                     monkeypatch):
    db1, db2 = tmp_path / "db1", tmp_path / "db2"
    build_from_spec(spec, db1, workers=0)
    shutil.copytree(db1, db2)
    (db2 / read_manifest(db2)["entries"][0]["file"]).write_bytes(b"junk")
    monkeypatch.setenv(DATABASES_ENV, str(db2))
    assert main(["cache", "list", "--database", str(db1)]) == 0
    out = capsys.readouterr().out
    assert f"database:    {db1}" in out and f"database:    {db2}" in out
    assert "18 entries" in out and "1 unreadable" in out
    assert main(["cache", "verify", "--database", str(db1), "--json"]) == 1
    doc = json.loads(capsys.readouterr().out)
    bad = [f for f in doc["files"] if f["status"] == "bad"]
    assert len(bad) == 1 and bad[0]["folder"] == str(db2)


@pytest.mark.slow
def test_dask_build_equals_serial(spec, tmp_path, isolated):
    pytest.importorskip("dask.distributed")
    dask_db, serial_db = tmp_path / "dask", tmp_path / "serial"
    res = build_from_spec(spec, dask_db, workers=2)
    assert res["built"] == 9
    build_from_spec(spec, serial_db, workers=0)
    for e in read_manifest(serial_db)["entries"]:
        assert (dask_db / e["file"]).read_bytes() == (serial_db / e["file"]).read_bytes()
    assert (dask_db / "manifest.json").read_bytes() == (serial_db / "manifest.json").read_bytes()


def test_spec_interval_entries_equal_direct_builds(tmp_path):
    """A spec's interval entries are the entries binding_tensor(boundary="interval") uses:
    the same names, and, built serially, the same tensor as a direct build."""
    from wavetensor import _database

    spec = tmp_path / "interval.toml"
    spec.write_text("[[group]]\nfamilies = [['haar','db2','db2'], ['haar','haar','haar']]\n"
                    "shapes = [16]\nboundaries = ['interval']\n")
    params = _database.load_spec(spec)
    # all-Haar on the interval is the periodic entry; the other one carries the boundary
    assert [p.get("boundary", "periodic") for p in params] == ["interval", "periodic"]
    out = tmp_path / "db"
    res = _database.build_from_spec(spec, out, workers=0)
    assert res["built"] == 2
    T = wt.binding_tensor(("haar", "db2", "db2"), (16,), boundary="interval", cache=False)
    W = [wt.basis_matrix(f, 16, boundary="interval") for f in ("haar", "db2", "db2")]
    dense = np.einsum("ix,jx,kx->ijk", *W)
    got = np.zeros(T.shape)
    got[tuple(T.coords)] = T.data
    assert np.abs(got - dense).max() <= 1e-12
    hit = wt.binding_tensor(("haar", "db2", "db2"), (16,), boundary="interval",
                            databases=[out], cache_dir=tmp_path / "user")
    assert hit.cache_info["status"] == "hit" and hit.cache_info["location"] == "database"
    assert np.array_equal(hit.coords, T.coords) and np.array_equal(hit.data, T.data)
