"""Issue 20, the core side: only regular files read (manifests, specs), bounded reads, checked
manifest rows, spec entries counted before expansion, resumable spec builds, empty paths and
options that do not apply refused, umask-honouring outputs, the pruning bound the docs state."""
from __future__ import annotations

import contextlib
import json
import os
import re
import signal
import stat
from pathlib import Path

import numpy as np
import pytest

import wavetensor as wt
from wavetensor import _atomic, _cache, _database
from wavetensor._cache import CacheWarning
from wavetensor._database import (
    DATABASES_ENV,
    MAX_SPEC_BYTES,
    build_from_spec,
    count_spec,
    load_spec,
    manifest_rows,
    read_manifest,
)
from wavetensor._validation import read_regular_file
from wavetensor.cli import main

fifo_only = pytest.mark.skipif(not hasattr(os, "mkfifo"), reason="no FIFOs here")
dev_zero = pytest.mark.skipif(not os.path.exists("/dev/zero"), reason="no /dev/zero")

SPEC = """
[[group]]
families = [["haar", "haar"], ["haar", "db2"]]
shapes = [8]
"""


@contextlib.contextmanager
def deadline(seconds=30):
    """Fail instead of hanging (a FIFO opened blocking would never return)."""
    if not hasattr(signal, "SIGALRM"):
        yield
        return

    def boom(*_):
        raise TimeoutError(f"still running after {seconds} s: it hangs")
    old = signal.signal(signal.SIGALRM, boom)
    signal.alarm(seconds)
    try:
        yield
    finally:
        signal.alarm(0)
        signal.signal(signal.SIGALRM, old)


@pytest.fixture
def isolated(tmp_path, monkeypatch):
    monkeypatch.setenv("WAVETENSOR_CACHE", str(tmp_path / "user"))
    monkeypatch.delenv(DATABASES_ENV, raising=False)
    monkeypatch.setattr(_cache, "shipped_dir", lambda: None)
    return tmp_path / "user"


@pytest.fixture
def spec(tmp_path):
    path = tmp_path / "spec.toml"
    path.write_text(SPEC)
    return path


@pytest.fixture
def db(spec, tmp_path, isolated):
    """A built two-entry database."""
    folder = tmp_path / "db"
    build_from_spec(spec, folder, workers=0)
    return folder


def _replace_manifest(folder, how):
    m = folder / "manifest.json"
    m.unlink()
    if how == "fifo":
        os.mkfifo(m)
        return "is a named pipe (FIFO), not a regular file"
    if how == "zero":
        m.symlink_to("/dev/zero")
        return "is a character device, not a regular file"
    if how == "folder":
        m.mkdir()
        return "is a folder, not a regular file"
    m.write_text(how)
    return None


# --------------------------------------------------------------------- the shared reader
@fifo_only
@dev_zero
def test_read_regular_file_refuses_what_is_not_a_regular_file(tmp_path):
    fifo = tmp_path / "f"
    os.mkfifo(fifo)
    (tmp_path / "z").symlink_to("/dev/zero")
    with deadline():
        with pytest.raises(ValueError, match=r"spec '.*f' is a named pipe \(FIFO\), not a regular file"):
            read_regular_file(fifo, 100, "spec")
        with pytest.raises(ValueError, match="is a character device"):
            read_regular_file(tmp_path / "z", 100, "spec")
        with pytest.raises(ValueError, match="is a folder"):
            read_regular_file(tmp_path, 100, "spec")
    big = tmp_path / "big"
    big.write_bytes(b"x" * 101)
    with pytest.raises(ValueError, match="has 101 bytes, above the limit of 100 bytes"):
        read_regular_file(big, 100, "spec")
    assert read_regular_file(big, 101, "spec") == b"x" * 101
    with pytest.raises(FileNotFoundError):
        read_regular_file(tmp_path / "missing", 100, "spec")


# --------------------------------------------------------------------- manifests
@fifo_only
@dev_zero
@pytest.mark.parametrize("how", ["fifo", "zero", "folder"])
def test_lookup_skips_a_database_whose_manifest_is_not_a_regular_file(db, how, tmp_path):
    message = _replace_manifest(db, how)
    p = load_spec(db.parent / "spec.toml")[1]
    with deadline(), pytest.warns(CacheWarning, match=re.escape(message)) as rec:
        T = wt.binding_tensor(p["families"], tuple(p["shape"]), databases=[db])
        U = wt.binding_tensor(p["families"], tuple(p["shape"]), databases=[db],
                              cache_dir=tmp_path / "other")
    assert len([w for w in rec if "manifest" in str(w.message)]) == 1       # once
    assert T.cache_info["location"] == "user" and U.cache_info["location"] == "user"
    F = wt.binding_tensor(p["families"], tuple(p["shape"]), cache=False)
    np.testing.assert_array_equal(T.data, F.data)


@fifo_only
@dev_zero
@pytest.mark.parametrize("how", ["fifo", "zero"])
def test_cache_verify_and_build_refuse_a_manifest_that_is_not_a_regular_file(
        db, how, spec, capsys):
    message = _replace_manifest(db, how)
    with deadline():
        assert main(["cache", "verify", "--database", str(db)]) == 1
        out = capsys.readouterr().out
        assert message in out and "bad" in out
        assert main(["build", "--spec", str(spec), "--out", str(db), "--serial"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and message in err[0]
    assert os.path.islink(db / "manifest.json") or stat.S_ISFIFO(
        os.lstat(db / "manifest.json").st_mode)                         # left alone


@pytest.mark.parametrize("text, message", [
    ('{"entries": 5}', "'entries' is int, not a list of rows"),
    ("[1, 2]", "is not a JSON object"),
    ("{", "is not valid JSON"),
    ('{"schema": 1}', "'entries' is missing"),
])
def test_malformed_manifest_is_reported_once_not_a_type_error(db, text, message, capsys):
    _replace_manifest(db, text)
    rows, problem = manifest_rows(db)
    assert rows == {} and message in problem
    p = load_spec(db.parent / "spec.toml")[0]
    with pytest.warns(CacheWarning, match=re.escape(message)) as rec:
        T = wt.binding_tensor(p["families"], tuple(p["shape"]), databases=[db])
    assert len(rec) == 1 and T.cache_info["location"] == "user"
    assert main(["cache", "verify", "--database", str(db)]) == 1
    assert message in capsys.readouterr().out
    # a build rewrites it from the valid entries (they are checked by a full load)
    with pytest.warns(CacheWarning, match="rewritten from the valid entries"):
        res = build_from_spec(db.parent / "spec.toml", db, workers=0)
    assert res["built"] == 0 and len(read_manifest(db)["entries"]) == 2


def test_malformed_manifest_rows_are_skipped(db):
    good = read_manifest(db)
    rows = good["entries"]
    bad = [5, {"file": 7, "sha256": rows[0]["sha256"]},
           {**rows[0], "file": "../" + rows[0]["file"]}, {**rows[0], "sha256": "xyz"},
           {**rows[0], "bytes": "many"}]
    (db / "manifest.json").write_text(json.dumps({**good, "entries": [rows[1], *bad]}))
    listed, problem = manifest_rows(db)
    assert list(listed) == [rows[1]["file"]]
    assert "5 malformed rows skipped: row 2 is not an object (got int) (and 4 more)" in problem
    p1 = rows[1]["params"]
    with pytest.warns(CacheWarning, match="5 malformed rows skipped.*those rows are not used"):
        T = wt.binding_tensor(p1["families"], tuple(p1["shape"]), databases=[db])
    assert T.cache_info["location"] == "database"             # the good row is used
    p0 = rows[0]["params"]
    with pytest.warns(CacheWarning, match="not listed") as rec:    # the manifest: once
        U = wt.binding_tensor(p0["families"], tuple(p0["shape"]), databases=[db],
                              cache_dir=db.parent / "u2")
    assert len(rec) == 1 and U.cache_info["location"] == "user"


@pytest.fixture(autouse=True)
def _fresh_manifest_warnings(monkeypatch):
    monkeypatch.setattr(_cache, "_WARNED_MANIFESTS", set())


# --------------------------------------------------------------------- specs
@fifo_only
@dev_zero
def test_spec_that_is_not_a_regular_file_is_refused(tmp_path, capsys):
    fifo = tmp_path / "s.toml"
    os.mkfifo(fifo)
    with deadline():
        assert main(["build", "--spec", "/dev/zero", "--dry-run"]) == 2
        assert "spec '/dev/zero' is a character device, not a regular file" in \
            capsys.readouterr().err
        assert main(["build", "--spec", str(fifo), "--dry-run"]) == 2
        assert "is a named pipe (FIFO), not a regular file" in capsys.readouterr().err
    big = tmp_path / "big.toml"
    big.write_bytes(b"#" * (MAX_SPEC_BYTES + 1))
    with pytest.raises(ValueError, match=f"above the limit of {MAX_SPEC_BYTES} bytes"):
        load_spec(big)


def _mixes(tmp_path, names, orders, shapes):
    path = tmp_path / "big.toml"
    path.write_text(f"[[group]]\nmixes_of = {json.dumps(names)}\norders = {orders}\n"
                    f"shapes = {json.dumps(shapes)}\n")
    return path


def test_spec_entries_counted_before_expansion(tmp_path, isolated, capsys):
    names = ["haar", "db2", "db3", "db4", "db5", "db6", "db7", "db8", "coif1", "sym2"]
    shapes = [2 ** k for k in range(1, 16)] * 10          # 10^4 mixes x 150 shapes
    path = _mixes(tmp_path, names, "[4]", shapes)
    assert count_spec(path, None) == 1_500_000
    with pytest.raises(ValueError, match=r"names 1,500,000 entries \(group 1: 1,500,000\), "
                                         r"above the limit of 10,000"):
        load_spec(path)
    assert main(["build", "--spec", str(path), "--dry-run"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "--max-entries N" in err[0]
    small = _mixes(tmp_path, ["haar", "db2"], "[2, 3]", [8])       # 4 + 8 entries
    assert main(["build", "--spec", str(small), "--dry-run", "--max-entries", "11"]) == 2
    assert "names 12 entries" in capsys.readouterr().err
    assert main(["build", "--spec", str(small), "--dry-run", "--max-entries", "12"]) == 0
    captured = capsys.readouterr()
    assert captured.err.startswith("spec names 12 entries") and "12 entries: 12 to build" \
        in captured.out


@pytest.mark.parametrize("orders", ["[14]", "[1]", "[true]", '["3"]', "[3.0]"])
def test_spec_orders_checked(tmp_path, orders):
    path = _mixes(tmp_path, ["haar", "db2"], orders, [8])
    with pytest.raises(ValueError, match="each order must be 2, 3 or 4"):
        count_spec(path)


@pytest.mark.parametrize("extra, message", [
    ('tol = "abc"\n', "tol = 'abc' must be a finite number"),
    ("tol = [1]\n", "must be a finite number"),
    ('levels = ["3"]\n', "use \"full\" or integers"),
    ("orders = [3]\n", "'orders' applies to 'mixes_of' only"),
])
def test_spec_values_of_the_wrong_type(tmp_path, extra, message):
    path = tmp_path / "s.toml"
    path.write_text(SPEC + extra)
    with pytest.raises(ValueError, match=message):
        load_spec(path)


# --------------------------------------------------------------------- resumable builds
def test_spec_build_failing_midway_lists_what_it_built_and_resumes(spec, tmp_path, isolated,
                                                                  monkeypatch):
    folder = tmp_path / "db"
    real = _database.build_entry_bytes
    calls = []

    def flaky(params, compress=True):
        calls.append(params)
        if len(calls) == 2:
            raise ValueError("simulated failure")
        return real(params, compress)
    monkeypatch.setattr(_database, "build_entry_bytes", flaky)
    with pytest.raises(ValueError, match=r"simulated failure \(1 of 2 entries were built and "
                                         r"are listed in manifest.json: rerun to resume\)"):
        build_from_spec(spec, folder, workers=0)
    listed = read_manifest(folder)["entries"]
    assert [e["file"] for e in listed] == [p.name for p in folder.glob("*.npz")]
    assert len(listed) == 1
    again = build_from_spec(spec, folder, workers=0)
    assert again["built"] == 1 and again["skipped"] == 1
    assert len(read_manifest(folder)["entries"]) == 2
    assert not list(folder.glob("*.tmp"))


def test_entries_above_the_budget_are_refused_before_anything_is_built(spec, tmp_path,
                                                                       isolated):
    folder = tmp_path / "db"
    with _budget(1000):
        with pytest.raises(wt.MemoryBudgetError, match="2 spec entries would exceed the "
                                                       "memory budget.*nothing was built"):
            build_from_spec(spec, folder, workers=0)
    assert not folder.exists() or not list(folder.iterdir())


@contextlib.contextmanager
def _budget(nbytes):
    old = wt.get_memory_budget()
    wt.set_memory_budget(nbytes)
    try:
        yield
    finally:
        wt.set_memory_budget(old)


def test_leftovers_of_killed_builds_are_swept_and_the_folder_is_locked(db, spec):
    leftovers = [db / ".manifest.json.k1.tmp",
                 db / f".{read_manifest(db)['entries'][0]['file']}.k2.tmp"]
    for p in leftovers:
        p.write_bytes(b"partial")
    res = build_from_spec(spec, db, workers=0)
    assert sorted(res["swept"]) == sorted(map(str, leftovers))
    assert not any(p.exists() for p in leftovers)
    assert not (db / _database.BUILD_LOCK).exists()              # removed after the build
    with _database._build_lock(db):
        with pytest.raises(ValueError, match="another build is writing to"):
            build_from_spec(spec, db, workers=0)
        assert (db / _database.BUILD_LOCK).exists()
    assert not (db / _database.BUILD_LOCK).exists()
    (db / _database.BUILD_LOCK).touch()                  # left by a killed build: reused
    assert build_from_spec(spec, db, workers=0)["skipped"] == 2


def test_user_cache_keeps_fresh_temporaries_of_other_writers(spec, isolated):
    isolated.mkdir(parents=True)
    fresh = isolated / ".discrete-1d-x.npz.w1.tmp"
    fresh.write_bytes(b"being written by binding_tensor")
    res = build_from_spec(spec, workers=0)
    assert res["built"] == 2 and fresh.exists() and res["swept"] == []


# --------------------------------------------------------------------- empty paths, options
@pytest.mark.parametrize("argv", [
    ["build", "--spec", "S", "--out", ""],
    ["build", "--spec", ""],
    ["build", "--spec", "S", "--cache-dir", ""],
    ["build", "-f", "haar,haar", "-s", "8", "--cache-dir", ""],
    ["build", "-f", "haar,haar", "-s", "8", "--database", ""],
    ["cache", "list", "--cache-dir", ""],
    ["cache", "verify", "--cache-dir", ""],
    ["slice", "-f", "haar,haar,haar", "-s", "8", "-o", ""],
])
def test_empty_paths_are_refused(argv, spec, tmp_path, isolated, capsys, monkeypatch):
    monkeypatch.chdir(tmp_path)
    argv = [str(spec) if a == "S" else a for a in argv]
    before = sorted(os.listdir(tmp_path))
    assert main(argv) == 2
    err = [ln for ln in capsys.readouterr().err.splitlines() if not ln.startswith(("usage",
                                                                                 " "))]
    assert len(err) == 1 and "an empty path" in err[0]
    assert sorted(os.listdir(tmp_path)) == before


def test_empty_paths_refused_by_the_api(spec, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    with pytest.raises(ValueError, match="cache_dir = '' is an empty path"):
        wt.binding_tensor(("haar", "haar"), 8, cache_dir="")
    with pytest.raises(ValueError, match="databases entry = '' is an empty path"):
        wt.binding_tensor(("haar", "haar"), 8, databases=[""])
    with pytest.raises(ValueError, match="spec = '' is an empty path"):
        build_from_spec("", tmp_path / "db")
    with pytest.raises(ValueError, match="out = '' is an empty path"):
        build_from_spec(spec, "")
    assert not list(tmp_path.glob("*.npz"))


@pytest.mark.parametrize("extra, message", [
    (["--workers", "3"], "--workers applies only with --spec FILE.toml"),
    (["--scheduler", "tcp://x:1"], "--scheduler applies only with --spec"),
    (["--dry-run"], "--dry-run applies only with --spec"),
    (["--serial", "--out", "d"], "--out, --serial apply only with --spec"),
    (["--max-entries", "5"], "--max-entries applies only with --spec"),
])
def test_spec_options_without_spec_are_refused(extra, message, isolated, capsys):
    assert main(["build", "-f", "haar,haar", "-s", "8", *extra]) == 2
    assert message in capsys.readouterr().err
    assert not isolated.exists()


@pytest.mark.parametrize("extra, message", [
    (["-f", "haar,haar"], "--families applies only without --spec"),
    (["--levels", "2", "--tol", "1e-3"], "--levels, --tol apply only without --spec"),
    (["--no-cache"], "--no-cache applies only without --spec"),
    (["--serial", "--workers", "2"], "--workers and --scheduler do not apply"),
    (["--out", "d", "--cache-dir", "c"], "not both"),
])
def test_tensor_options_with_spec_are_refused(extra, message, spec, isolated, capsys):
    assert main(["build", "--spec", str(spec), *extra]) == 2
    assert message in capsys.readouterr().err
    assert not isolated.exists()


def test_cache_clear_refuses_read_only_options(tmp_path, capsys):
    assert main(["cache", "clear", "--cache-dir", str(tmp_path), "--database", "x"]) == 2
    assert "--database applies only with 'list' or 'verify'" in capsys.readouterr().err


def test_spec_build_into_cache_dir(spec, tmp_path, isolated):
    assert main(["build", "--spec", str(spec), "--cache-dir", str(tmp_path / "c"),
                 "--serial"]) == 0
    assert len(list((tmp_path / "c").glob("*.npz"))) == 2 and not isolated.exists()


# --------------------------------------------------------------------- umask
@contextlib.contextmanager
def _umask(mask):
    old = os.umask(mask)
    try:
        yield
    finally:
        os.umask(old)


@pytest.mark.skipif(os.name != "posix", reason="POSIX permissions")
@pytest.mark.parametrize("mask, fmode, dmode", [(0o022, 0o644, 0o755), (0o077, 0o600, 0o700),
                                                (0o002, 0o664, 0o775)])
def test_outputs_honour_the_umask(mask, fmode, dmode, spec, tmp_path, isolated):
    with _umask(mask):
        assert _atomic.current_umask() == mask
        _atomic.write_json(tmp_path / "a.json", {"x": 1})
        staging = Path(_atomic.make_temp_dir(tmp_path, ".out.", ".partial"))
        build_from_spec(spec, tmp_path / "db", workers=0)
    assert stat.S_IMODE((tmp_path / "a.json").stat().st_mode) == fmode
    assert stat.S_IMODE(staging.stat().st_mode) == dmode
    assert stat.S_IMODE((tmp_path / "db").stat().st_mode) == dmode
    for p in (tmp_path / "db").iterdir():
        assert stat.S_IMODE(p.stat().st_mode) == fmode, p.name


# --------------------------------------------------------------------- pruning bound
@pytest.mark.parametrize("families, shape", [(("db18",) * 3, (128,)),
                                             (("haar", "db3", "db3"), (16, 16))])
def test_no_entry_above_the_documented_pruning_bound_is_dropped(families, shape):
    """docs/engine.md: 1-D branch entries with |c| <= tol*S are dropped, S = scale_bound >=
    max|C| (Hölder); a 2-D entry is a product of two 1-D entries, so one is dropped only if
    |C| <= tol*S*S.  Checked against the un-pruned tensor (tol = 0) of the same engine."""
    from wavetensor._engine import DEFAULT_TOL, scale_bound

    T = wt.binding_tensor(families, shape, cache=False)
    F = wt.binding_tensor(families, shape, cache=False, tol=0.0)
    levels = T.levels
    S = scale_bound(families, shape[-1], levels, "discrete")
    assert T.stats["drop_threshold"] == pytest.approx(DEFAULT_TOL * S, rel=1e-15)
    assert np.abs(F.data).max() <= S * (1 + 1e-12) ** len(shape)
    bound = DEFAULT_TOL * S ** len(shape)
    dims = F.shape
    kept = np.isin(np.ravel_multi_index(tuple(F.coords), dims),
                   np.ravel_multi_index(tuple(T.coords), dims))
    assert np.all(np.abs(F.data[~kept]) <= bound)
    assert np.all(kept[np.abs(F.data) > bound])
    assert np.all(kept[np.abs(F.data) > 1e-10])        # docs/design.md §3: all present
    np.testing.assert_array_equal(T.data, F.data[kept])  # kept entries unchanged
