"""The tensor cache (docs/design.md §5): format, hits, failure modes, concurrency, shipped database."""
from __future__ import annotations

import hashlib
import io
import json
import multiprocessing as mp
import os
import threading
import zipfile
from pathlib import Path

import numpy as np
import pytest

import wavetensor as wt
from wavetensor import _atomic, _cache
from wavetensor._cache import CacheWarning
from wavetensor._engine import DEFAULT_TOL, BranchTable, Combos

SMALL = (("haar", "db2", "db3"), (16,))


@pytest.fixture
def cache(tmp_path, monkeypatch):
    """An empty user cache in tmp_path, and no shipped database."""
    folder = tmp_path / "cache"
    monkeypatch.setenv("WAVETENSOR_CACHE", str(folder))
    monkeypatch.setattr(_cache, "shipped_dir", lambda: None)
    return folder


def _same(a, b):
    np.testing.assert_array_equal(a.coords, b.coords)
    np.testing.assert_array_equal(a.data, b.data)
    assert a.coords.dtype == b.coords.dtype and a.data.dtype == b.data.dtype


def _entry(fams=SMALL[0], shape=SMALL[1], **kw):
    T = wt.binding_tensor(fams, shape, **kw)
    assert T.cache_info["status"] == "miss"
    return T, Path(T.cache_info["path"])


def _rewrite(path, change):
    """Rewrite an entry after ``change(arrays)``, with a valid checksum (a forged file)."""
    arrays = _cache._read_arrays(path)
    change(arrays)
    arrays["meta/checksum"] = np.array(_cache.checksum(arrays))
    with zipfile.ZipFile(path, "w") as zf:
        for key, value in arrays.items():
            buf = io.BytesIO()
            np.lib.format.write_array(buf, np.asarray(value))
            zf.writestr(key + ".npy", buf.getvalue())


# ---------------------------------------------------------------------------------------
# Hits reproduce fresh builds exactly
# ---------------------------------------------------------------------------------------
CASES = [
    (("haar", "db3", "db3"), (8, 8), {}),
    (("db3", "db3", "db3"), (64,), {}),
    (("db2", "db2", "db2"), (6, 4, 4), {}),
    (("haar", "db2"), (32,), {}),
    (("haar", "db2", "db2", "haar"), (8,), {}),
    (("db2", "haar", "db2"), (8, 8), {"layout": "standard"}),
    (("haar", "db2", "db3"), (16,), {"mode": "continuous"}),
    (("db2", "db2", "sym3"), (8, 8), {"levels": 2, "tol": 1e-9}),
]


@pytest.mark.parametrize("fams, shape, kw", CASES)
def test_hit_equals_fresh_build(cache, fams, shape, kw):
    fresh = wt.binding_tensor(fams, shape, cache=False, **kw)
    assert fresh.cache_info["status"] == "off" and not cache.exists()
    built, path = _entry(fams, shape, **kw)
    assert path.parent == cache and path.is_file()
    hit = wt.binding_tensor(fams, shape, **kw)
    assert hit.cache_info == {"status": "hit", "path": str(path), "location": "user",
                              "computed": 0, "problems": []}
    for T in (built, hit):
        _same(T, fresh)
        assert T.stats == fresh.stats
    N = fresh.shape[0]
    if fresh.order == 3:
        a, b = fresh.slice(1, N // 3), hit.slice(1, N // 3)
        assert (a != b).nnz == 0
        v = np.random.default_rng(0).standard_normal(N)
        assert (fresh.contract(v, 0) != hit.contract(v, 0)).nnz == 0


def test_cache_false_and_cache_dir(cache, tmp_path):
    wt.binding_tensor(*SMALL, cache=False)
    assert not cache.exists()
    other = tmp_path / "elsewhere"
    T = wt.binding_tensor(*SMALL, cache_dir=other)
    assert Path(T.cache_info["path"]).parent == other and not cache.exists()
    assert wt.binding_tensor(*SMALL, cache_dir=other).cache_info["status"] == "hit"
    assert wt.binding_tensor(*SMALL).cache_info["status"] == "miss"


def test_default_cache_dir(monkeypatch, tmp_path):
    monkeypatch.setenv("WAVETENSOR_CACHE", str(tmp_path / "x"))
    assert _cache.cache_dir() == tmp_path / "x"
    monkeypatch.delenv("WAVETENSOR_CACHE")
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path / "xdg"))
    if os.name == "posix" and os.uname().sysname == "Linux":
        assert _cache.cache_dir() == tmp_path / "xdg" / "wavetensor"
    assert _cache.cache_dir().name in ("wavetensor", "Cache")


# ---------------------------------------------------------------------------------------
# File format
# ---------------------------------------------------------------------------------------
def test_file_format(cache):
    T, path = _entry()
    with np.load(path, allow_pickle=False) as npz:
        keys = set(npz.files)
        assert {"meta/schema", "meta/package_version", "meta/filter_hash", "meta/params",
                "meta/checksum", "branch/trans", "branch/vals", "branch/keys",
                "levels/blocks_1d", "combos/rbranch"} <= keys
        assert int(npz["meta/schema"]) == _cache.SCHEMA_VERSION
        assert str(npz["meta/package_version"]) == wt.__version__
        assert str(npz["meta/filter_hash"]) == wt._families.filter_hash(T.families)
        params = json.loads(str(npz["meta/params"]))
        arrays = {k: npz[k] for k in npz.files}
    basis = wt._interval.basis_fingerprint(T.families, "periodic", 16)
    assert params == {"mode": "discrete", "layout": "1d", "families": list(T.families),
                      "shape": [16], "levels": 4, "dtype": "float64", "tol": DEFAULT_TOL,
                      "basis": basis}
    assert str(arrays["meta/checksum"]) == _cache.checksum(arrays)
    assert path.name == _cache.entry_name(params)
    assert path.name.startswith("discrete-1d-haar_db2_db3-16-L4-")
    # deterministic: an identical rebuild gives an identical file
    digest = hashlib.sha256(path.read_bytes()).hexdigest()
    path.unlink()
    _entry()
    assert hashlib.sha256(path.read_bytes()).hexdigest() == digest


def test_names_separate_entries():
    base = _cache.entry_params(("haar", "db2", "db2"), (8, 8), "nonstandard", 3, "discrete",
                               DEFAULT_TOL)
    names = {_cache.entry_name(base)}
    for key, value in [("tol", 1e-9), ("levels", 2), ("layout", "standard"),
                       ("mode", "continuous"), ("shape", [6, 8, 8]),
                       ("families", ["db2", "haar", "db2"])]:
        names.add(_cache.entry_name({**base, key: value}))
    assert len(names) == 7
    one_d = [_cache.entry_params(("haar", "haar"), (8,), lay, 3, "discrete", 0.0)
             for lay in ("nonstandard", "standard")]
    assert one_d[0] == one_d[1]      # the layout of a 1-D grid is irrelevant


def test_branch_table_round_trip():
    T = wt.binding_tensor(("haar", "db3", "db3"), (16, 16), cache=False)
    t = T._table
    back = BranchTable.from_arrays(t.to_arrays())
    assert back.ids == t.ids and back.items == t.items and back.stats == t.stats
    assert (back.n, back.mode, back.drop, back.factor) == (t.n, t.mode, t.drop, t.factor)
    for a, b in zip(t.store(), back.store()):
        np.testing.assert_array_equal(a, b)
        assert a.dtype == b.dtype
    c = Combos.from_arrays(T._combos.to_arrays(), len(t.items))
    for a, b in zip(T._combos.arrays(), c.arrays()):
        np.testing.assert_array_equal(a, b)
    empty = BranchTable.from_arrays(BranchTable(8, "discrete", 0.0).to_arrays())
    assert empty.items == [] and empty.n == 8
    bad = t.to_arrays()
    bad["offsets"] = bad["offsets"][:-1]
    with pytest.raises(ValueError, match="inconsistent"):
        BranchTable.from_arrays(bad)
    with pytest.raises(ValueError, match="missing branches"):
        Combos.from_arrays(T._combos.to_arrays(), 3)


# ---------------------------------------------------------------------------------------
# Failure modes: reported by name, rebuilt, never used
# ---------------------------------------------------------------------------------------
def _reload_expect(path, match, fresh):
    with pytest.warns(CacheWarning, match=match) as rec:
        T = wt.binding_tensor(*SMALL)
    assert any(str(path) in str(w.message) for w in rec)
    assert T.cache_info["status"] == "miss" and T.cache_info["problems"]
    _same(T, fresh)
    # rebuilt in place: the next call is a clean hit
    again = wt.binding_tensor(*SMALL)
    assert again.cache_info["status"] == "hit"
    _same(again, fresh)


def _member_data_offset(path, member):
    with zipfile.ZipFile(path) as zf:
        info = zf.getinfo(member)
    raw = path.read_bytes()
    name_len = int.from_bytes(raw[info.header_offset + 26:info.header_offset + 28], "little")
    extra_len = int.from_bytes(raw[info.header_offset + 28:info.header_offset + 30], "little")
    return info.header_offset + 30 + name_len + extra_len, info.file_size


def test_one_corrupt_byte_in_the_values(cache):
    fresh = wt.binding_tensor(*SMALL, cache=False)
    _, path = _entry()
    start, size = _member_data_offset(path, "branch/vals.npy")
    raw = bytearray(path.read_bytes())
    raw[start + size - 5] ^= 0x01          # one bit of one stored coefficient
    path.write_bytes(bytes(raw))
    _reload_expect(path, "cannot be used", fresh)


def test_every_single_byte_corruption_is_caught_or_harmless(cache):
    """Flip bytes all over the file: each is reported, or the data are unaffected."""
    fresh = wt.binding_tensor(*SMALL, cache=False)
    _, path = _entry()
    good = path.read_bytes()
    caught = 0
    positions = range(0, len(good), max(1, len(good) // 40))
    for pos in positions:
        raw = bytearray(good)
        raw[pos] ^= 0xFF
        path.write_bytes(bytes(raw))
        import warnings

        with warnings.catch_warnings(record=True) as rec:
            warnings.simplefilter("always")
            T = wt.binding_tensor(*SMALL)
        msgs = [str(w.message) for w in rec if issubclass(w.category, CacheWarning)]
        assert all(str(path) in m for m in msgs)
        caught += bool(msgs)
        _same(T, fresh)
        assert T.stats == fresh.stats
    assert caught >= 0.8 * len(positions)


def test_truncated_file(cache):
    fresh = wt.binding_tensor(*SMALL, cache=False)
    _, path = _entry()
    raw = path.read_bytes()
    path.write_bytes(raw[: len(raw) // 2])
    _reload_expect(path, "not a readable .npz", fresh)
    path.write_bytes(b"")
    _reload_expect(path, "not a readable .npz", fresh)


def test_wrong_schema_version(cache):
    fresh = wt.binding_tensor(*SMALL, cache=False)
    _, path = _entry()
    _rewrite(path, lambda a: a.__setitem__("meta/schema", np.array(999)))
    _reload_expect(path, "schema version 999", fresh)


def test_foreign_npz(cache):
    fresh = wt.binding_tensor(*SMALL, cache=False)
    _, path = _entry()
    np.savez(path, a=np.arange(3), b=np.ones(2))
    _reload_expect(path, "not a wavetensor cache file", fresh)


def test_pickled_content_is_never_loaded(cache):
    fresh = wt.binding_tensor(*SMALL, cache=False)
    _, path = _entry()
    np.savez(path, **{"meta/schema": np.array([{"evil": 1}], dtype=object)})
    _reload_expect(path, "dtype object is not a plain", fresh)


def test_other_entry_under_this_name(cache):
    fresh = wt.binding_tensor(*SMALL, cache=False)
    _, path = _entry()
    _, other = _entry(("haar", "db2", "db2"), (16,))
    other.replace(path)
    _reload_expect(path, "holds another entry", fresh)


def test_other_filters(cache):
    fresh = wt.binding_tensor(*SMALL, cache=False)
    _, path = _entry()
    _rewrite(path, lambda a: a.__setitem__("meta/filter_hash", np.array("0" * 64)))
    _reload_expect(path, "different filters", fresh)


def test_tampered_without_checksum_update(cache):
    fresh = wt.binding_tensor(*SMALL, cache=False)
    _, path = _entry()
    arrays = _cache._read_arrays(path)
    arrays["branch/vals"] = arrays["branch/vals"] * 2
    with zipfile.ZipFile(path, "w") as zf:
        for key, value in arrays.items():
            buf = io.BytesIO()
            np.lib.format.write_array(buf, value)
            zf.writestr(key + ".npy", buf.getvalue())
    _reload_expect(path, "checksum mismatch", fresh)


# ---------------------------------------------------------------------------------------
# Lazy completion
# ---------------------------------------------------------------------------------------
def test_missing_branches_are_computed_and_the_entry_rewritten(cache):
    fams, shape = ("haar", "db3", "db3"), (16, 16)
    fresh = wt.binding_tensor(fams, shape, cache=False)
    T, path = _entry(fams, shape)
    full = T._table
    partial = BranchTable(full.n, full.mode, full.drop)
    half = full.items[: len(full.items) // 2]
    for key in half:
        partial.branch_id(key)
    params = _cache.entry_params(T.families, T.grid, T.layout, T.levels, T.mode, T.tol)
    _cache.write_file(path, partial, params, full.n, T.levels)       # no combinations
    lazy = wt.binding_tensor(fams, shape)
    assert lazy.cache_info["status"] == "updated"
    assert lazy.cache_info["computed"] == len(full.items) - len(half)
    _same(lazy, fresh)
    table, combos, _, _ = _cache.load_file(path, params)
    assert len(table.items) == len(full.items) and combos is not None
    assert wt.binding_tensor(fams, shape).cache_info["status"] == "hit"


# ---------------------------------------------------------------------------------------
# Unwritable cache: computed in memory, with a warning
# ---------------------------------------------------------------------------------------
def test_read_only_directory(cache):
    fresh = wt.binding_tensor(*SMALL, cache=False)
    cache.mkdir()
    cache.chmod(0o555)
    try:
        probe = cache / "probe"
        try:
            probe.write_bytes(b"")
            probe.unlink()
            pytest.skip("this user can write into a read-only folder (root)")
        except OSError:
            pass
        with pytest.warns(CacheWarning, match="not writable"):
            T = wt.binding_tensor(*SMALL)
        assert T.cache_info["status"] == "memory"
        _same(T, fresh)
    finally:
        cache.chmod(0o755)


def test_cache_path_below_a_file(tmp_path, monkeypatch):
    monkeypatch.setattr(_cache, "shipped_dir", lambda: None)
    blocker = tmp_path / "file"
    blocker.write_text("x")
    monkeypatch.setenv("WAVETENSOR_CACHE", str(blocker / "cache"))
    fresh = wt.binding_tensor(*SMALL, cache=False)
    with pytest.warns(CacheWarning, match=f"{blocker / 'cache'}.*not writable"):
        T = wt.binding_tensor(*SMALL)
    assert T.cache_info["status"] == "memory" and T.cache_info["path"] is None
    _same(T, fresh)


def test_writes_refused(cache, monkeypatch):
    """A folder whose files cannot be created (as on a read-only mount): warning, in memory;
    an entry already there is still read."""
    fresh = wt.binding_tensor(*SMALL, cache=False)
    _entry(("haar", "db2", "db2"), (16,))

    def refuse(*args, **kwargs):
        raise PermissionError(13, "Permission denied (read-only file system)")

    monkeypatch.setattr(_atomic.tempfile, "mkstemp", refuse)
    with pytest.warns(CacheWarning, match="cannot write cache file"):
        T = wt.binding_tensor(*SMALL)
    assert T.cache_info["status"] == "memory"
    _same(T, fresh)
    assert wt.binding_tensor(("haar", "db2", "db2"), (16,)).cache_info["status"] == "hit"
    assert not list(cache.glob("*.tmp"))


# ---------------------------------------------------------------------------------------
# Concurrent builders
# ---------------------------------------------------------------------------------------
CONCURRENT = (("haar", "db3", "db3"), (32, 32))


def _digest(T):
    """SHA-256 of the factored tensor (branch table and block combinations)."""
    h = hashlib.sha256()
    for part in (T._table.to_arrays(), T._combos.to_arrays()):
        for key in sorted(part):
            h.update(key.encode() + np.ascontiguousarray(part[key]).tobytes())
    return h.hexdigest()


def _builder(folder, barrier, queue):
    os.environ["WAVETENSOR_CACHE"] = folder
    _cache.shipped_dir = lambda: None
    barrier.wait()
    T = wt.binding_tensor(*CONCURRENT)
    queue.put((T.cache_info["status"], T.nnz, _digest(T)))


def _check_one_valid_file(cache, statuses):
    files = sorted(p.name for p in cache.iterdir() if not p.name.endswith(".lock"))
    assert len(files) == 1 and files[0].endswith(".npz"), files
    assert statuses.count("miss") == 1 and statuses.count("hit") == len(statuses) - 1
    report = _cache.verify(cache, shipped=False)
    assert [r["status"] for r in report] == ["ok"]


def test_four_concurrent_processes(cache):
    ctx = mp.get_context("spawn")
    barrier, queue = ctx.Barrier(4), ctx.Queue()
    procs = [ctx.Process(target=_builder, args=(str(cache), barrier, queue)) for _ in range(4)]
    for p in procs:
        p.start()
    results = [queue.get(timeout=120) for _ in procs]
    for p in procs:
        p.join(timeout=60)
        assert p.exitcode == 0
    _check_one_valid_file(cache, [r[0] for r in results])
    fresh = wt.binding_tensor(*CONCURRENT, cache=False)
    assert {r[1:] for r in results} == {(fresh.nnz, _digest(fresh))}


def test_four_concurrent_threads(cache):
    fams, shape = ("db2", "db2", "db3"), (16, 16)
    barrier = threading.Barrier(4)
    out = []

    def work():
        barrier.wait()
        T = wt.binding_tensor(fams, shape)
        out.append((T.cache_info["status"], T.nnz, _digest(T)))

    threads = [threading.Thread(target=work) for _ in range(4)]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    _check_one_valid_file(cache, [o[0] for o in out])
    fresh = wt.binding_tensor(fams, shape, cache=False)
    assert {o[1:] for o in out} == {(fresh.nnz, _digest(fresh))}


# ---------------------------------------------------------------------------------------
# Maintenance helpers
# ---------------------------------------------------------------------------------------
def test_list_verify_clear(cache):
    assert _cache.list_entries() == [] and _cache.verify() == [] and _cache.clear() == []
    _, a = _entry()
    _, b = _entry(("db2", "db2"), (8, 8))
    rows = _cache.list_entries()
    assert [r["name"] for r in rows] == sorted([a.name, b.name])
    assert all(r["location"] == "user" and r["params"] and r["bytes"] > 0 for r in rows)
    a.write_bytes(a.read_bytes()[:100])
    report = {r["name"]: r for r in _cache.verify()}
    assert report[a.name]["status"] == "bad" and "readable" in report[a.name]["message"]
    assert report[b.name]["status"] == "ok"
    b2 = b.with_name("discrete-renamed.npz")
    b.rename(b2)
    report = {r["name"]: r for r in _cache.verify()}
    assert report[b2.name]["status"] == "bad" and "file name" in report[b2.name]["message"]
    removed = _cache.clear()
    assert len(removed) >= 2 and not list(cache.glob("*.npz"))


# ---------------------------------------------------------------------------------------
# The shipped database
# ---------------------------------------------------------------------------------------
def _shipped():
    folder = _cache.shipped_dir()
    if folder is None:
        pytest.skip("no shipped tensor database")
    return folder


def test_shipped_database_verifies():
    folder = _shipped()
    manifest = json.loads((folder / "manifest.json").read_text())
    assert manifest["schema"] == _cache.SCHEMA_VERSION
    listed = {e["file"] for e in manifest["entries"]}
    assert listed == {p.name for p in folder.glob("*.npz")} and len(listed) >= 20
    total = sum((folder / name).stat().st_size for name in listed)
    assert total < 20 * 2**20
    report = [r for r in _cache.verify(shipped=True) if r["location"] == "shipped"]
    assert len(report) == len(listed)
    assert all(r["status"] == "ok" for r in report), [r for r in report if r["status"] != "ok"]


def _fresh(p):
    return wt.binding_tensor(p["families"], tuple(p["shape"]), cache=False,
                             layout=p["layout"] if p["layout"] != "1d" else "nonstandard",
                             levels=p["levels"], mode=p["mode"], tol=p["tol"],
                             boundary=p.get("boundary", "periodic"))


def test_shipped_entries_equal_fresh_builds():
    """Every shipped periodic entry holds exactly what the engine computes now (not stale):
    periodic branches come from the C kernels and the shipped filters alone, so they are
    equal bit for bit on every machine."""
    folder = _shipped()
    manifest = json.loads((folder / "manifest.json").read_text())
    periodic = [e for e in manifest["entries"] if "boundary" not in e["params"]]
    assert len(periodic) >= 20
    for e in periodic:
        p = e["params"]
        table, combos, starts, _ = _cache.load_file(folder / e["file"], p)
        fresh = _fresh(p)
        a, b = table.to_arrays(), fresh._table.to_arrays()
        assert a.keys() == b.keys()
        for key in a:
            np.testing.assert_array_equal(a[key], b[key], err_msg=f"{e['file']}: {key}")
        ca, cb = combos.to_arrays(), fresh._combos.to_arrays()
        for key in ca:
            np.testing.assert_array_equal(ca[key], cb[key], err_msg=f"{e['file']}: {key}")
        np.testing.assert_array_equal(starts, fresh._block_starts)


def test_shipped_interval_entries_equal_fresh_builds(tmp_path, monkeypatch):
    """Every shipped interval entry (all of them, not a sample) against a fresh build on
    this machine.  The interval basis is the same everywhere only to round-off (its
    construction is deterministic, docs/interval.md), so entries built on another machine
    may differ in the last bits, and a value at the pruning threshold may fall on the other
    side of it.  Compared therefore: the trilinear form C(u, v, w) for one random w and four
    random (u, v) pairs, the shipped tensor (a cache hit from the shipped database) against the fresh
    one.  For Gaussian u, v the form's root mean square is ||C w||_F, and round-off in
    either is about eps sqrt(nnz) max|C w| <= eps ||C w||_F sqrt(nnz): the bound is 1e-10
    of the RMS over the four pairs (the 1.5e9-entry cube tensors are never materialised)."""
    folder = _shipped()
    monkeypatch.setenv("WAVETENSOR_CACHE", str(tmp_path / "empty"))
    manifest = json.loads((folder / "manifest.json").read_text())
    interval = [e for e in manifest["entries"] if e["params"].get("boundary") == "interval"]
    assert len(interval) >= 10
    rng = np.random.default_rng(20)
    for e in interval:
        p = e["params"]
        kw = dict(layout=p["layout"] if p["layout"] != "1d" else "nonstandard",
                  levels=p["levels"], mode=p["mode"], tol=p["tol"], boundary="interval")
        shipped = wt.binding_tensor(p["families"], tuple(p["shape"]), **kw)
        assert shipped.cache_info["status"] == "hit", e["file"]
        assert shipped.cache_info["location"] == "shipped", e["file"]
        fresh = _fresh(p)
        N = shipped.shape[0]
        w = rng.standard_normal(N)
        U, V = rng.standard_normal((2, 4, N))
        got = np.einsum("ti,ti->t", U, (shipped.contract(w, axis=2) @ V.T).T)
        want = np.einsum("ti,ti->t", U, (fresh.contract(w, axis=2) @ V.T).T)
        rms = float(np.sqrt(np.mean(want ** 2)))
        assert rms > 0 and np.abs(got - want).max() <= 1e-10 * rms, (e["file"], got, want)


def test_shipped_entry_is_used(tmp_path, monkeypatch):
    _shipped()
    monkeypatch.setenv("WAVETENSOR_CACHE", str(tmp_path / "empty"))
    T = wt.binding_tensor(("haar", "db3", "db3"), (8, 8))
    assert T.cache_info["status"] == "hit" and T.cache_info["location"] == "shipped"
    _same(T, wt.binding_tensor(("haar", "db3", "db3"), (8, 8), cache=False))
    assert not (tmp_path / "empty").exists()


# ---------------------------------------------------------------------------------------
# BindingTensor.block
# ---------------------------------------------------------------------------------------
@pytest.mark.parametrize("fams, shape, layout", [
    (("haar", "db2", "db3"), (16,), "nonstandard"),
    (("haar", "db2", "db2"), (8, 8), "nonstandard"),
    (("db2", "haar", "db2"), (4, 4), "standard"),
    (("haar", "db2", "db2"), (6, 4, 4), "nonstandard"),
    (("db2", "db3"), (16,), "nonstandard"),
])
def test_block_matches_the_full_tensor(fams, shape, layout, rng):
    T = wt.binding_tensor(fams, shape, layout=layout, cache=False)
    full = wt.binding_tensor(fams, shape, layout=layout, cache=False)
    N = T.shape[0]
    for _ in range(5):
        ranges = []
        for _axis in range(T.order):
            lo, hi = sorted(rng.integers(0, N + 1, size=2))
            ranges.append((int(lo), int(hi)))
        ranges[0] = None
        coords, data = T.block(tuple(ranges))
        mask = np.ones(full.nnz, dtype=bool)
        for axis, r in enumerate(ranges):
            if r is not None:
                mask &= (full.coords[axis] >= r[0]) & (full.coords[axis] < r[1])
        np.testing.assert_array_equal(coords, full.coords[:, mask])
        np.testing.assert_array_equal(data, full.data[mask])
    assert T._coo is None           # nothing materialised for partial boxes
    c, d = T.block((slice(0, 3), range(1, 5)) + (None,) * (T.order - 2))
    m = (full.coords[0] < 3) & (full.coords[1] >= 1) & (full.coords[1] < 5)
    np.testing.assert_array_equal(c, full.coords[:, m])
    np.testing.assert_array_equal(d, full.data[m])
    empty = T.block(((2, 2),) + (None,) * (T.order - 1))
    assert empty[0].shape == (T.order, 0) and empty[1].shape == (0,)


def test_block_errors():
    T = wt.binding_tensor(*SMALL, cache=False)
    with pytest.raises(ValueError, match="entries"):
        T.block((None, None))
    with pytest.raises(ValueError, match="within"):
        T.block(((0, 99), None, None))
    with pytest.raises(ValueError, match="step"):
        T.block((slice(0, 8, 2), None, None))


def test_bad_user_copy_does_not_shadow_the_shipped_entry(tmp_path, monkeypatch):
    _shipped()
    user = tmp_path / "user"
    monkeypatch.setenv("WAVETENSOR_CACHE", str(user))
    fams, shape = ("haar", "db3", "db3"), (8, 8)
    params = _cache.entry_params(fams, shape, "nonstandard", 3, "discrete", DEFAULT_TOL)
    user.mkdir()
    bad = user / _cache.entry_name(params)
    bad.write_bytes(b"garbage")
    with pytest.warns(CacheWarning, match=str(bad)):
        T = wt.binding_tensor(fams, shape)
    assert T.cache_info["status"] == "hit" and T.cache_info["location"] == "shipped"
    assert not bad.exists()
    assert wt.binding_tensor(fams, shape).cache_info["location"] == "shipped"   # no warning


def test_corrupt_shipped_entry_is_reported_and_rebuilt(tmp_path, monkeypatch):
    folder = _shipped()
    copy = tmp_path / "tensors"
    copy.mkdir()
    fams, shape = ("db2", "db2", "db2"), (8, 8)
    params = _cache.entry_params(fams, shape, "nonstandard", 3, "discrete", DEFAULT_TOL)
    name = _cache.entry_name(params)
    raw = bytearray((folder / name).read_bytes())
    raw[len(raw) // 2] ^= 0x10
    (copy / name).write_bytes(bytes(raw))
    (copy / "manifest.json").write_text((folder / "manifest.json").read_text())
    monkeypatch.setattr(_cache, "shipped_dir", lambda: copy)
    monkeypatch.setenv("WAVETENSOR_CACHE", str(tmp_path / "user"))
    with pytest.warns(CacheWarning, match=str(copy / name)):
        T = wt.binding_tensor(fams, shape)
    assert T.cache_info["status"] == "miss" and T.cache_info["location"] == "user"
    _same(T, wt.binding_tensor(fams, shape, cache=False))
    assert wt.binding_tensor(fams, shape).cache_info["location"] == "user"   # no warning
    bad = [r for r in _cache.verify() if r["status"] == "bad"]
    assert {r["location"] for r in bad} == {"shipped"}      # the user copy is sound
    assert any(r["name"] == name and r["message"] for r in bad)
    assert any("listed in manifest.json but missing" in r["message"] for r in bad)
