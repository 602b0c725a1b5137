"""The versioned tensor cache (SPEC §5).

One ``.npz`` file per tensor entry, i.e. per (mode, layout, boundary, families,
shape, levels, dtype, tol).  ``boundary`` enters the parameters only when it is
``"interval"``: an entry without it is periodic, so entries written before the
interval bases existed keep their names and stay valid.  A file holds the
serialized 1-D branch table the tensor is built from (see
:meth:`wavetensor._engine.BranchTable.to_arrays`); the
tensor itself is rebuilt from it by the ordinary block-combination step, which
then computes nothing (or only the branches a stored entry lacks: *lazy*).

Keys are HDF-like group paths:

``meta/schema``           int, :data:`SCHEMA_VERSION`
``meta/package_version``  str, the wavetensor version that wrote the file
``meta/filter_hash``      str, :func:`wavetensor._families.filter_hash` of the families
``meta/params``           str, JSON of the entry parameters (see :func:`entry_params`)
``meta/checksum``         str, SHA-256 over every other array (see :func:`checksum`)
``table/…``               grid size, mode, drop threshold, factor, work counters
``branch/…``              the branches: keys, translations, values, scales, anchors
``levels/…``              the canonical 1-D blocks (kind, level, start, count)

Two places are searched, in this order: the user cache directory
(:func:`cache_dir`: ``$WAVETENSOR_CACHE`` or the platform's cache folder) and the
read-only database shipped with the package (:func:`shipped_dir`, with
``manifest.json``).  New and updated entries are written to the user directory
only, atomically (temporary file in the same directory, fsync, ``os.replace``)
and under a file lock, so that concurrent builders of one entry produce one
valid file.  A file that is corrupt, truncated, foreign or of another schema
version is reported with a :class:`CacheWarning` naming it and the problem, and
rebuilt; it is never used.  An unwritable cache directory degrades to computing
in memory, with a warning.
"""
from __future__ import annotations

import contextlib
import hashlib
import io
import json
import os
import warnings
import zipfile
import zlib
from pathlib import Path

import numpy as np

from wavetensor._atomic import atomic_write
from wavetensor._blocks import blocks_1d, item_family
from wavetensor._engine import BranchTable, Combos, build_combos, scale_bound
from wavetensor._families import filter_hash
from wavetensor._version import __version__

__all__ = ["SCHEMA_VERSION", "CacheWarning", "cache_dir", "shipped_dir", "entry_params",
           "entry_boundary",
           "entry_name", "list_entries", "verify", "clear", "load_file", "write_file",
           "build_table"]

#: Version of the file layout *and* of the engine's numerical output.  Bump it whenever
#: either changes: files of another version are reported and rebuilt.
SCHEMA_VERSION = 1
ENV_VAR = "WAVETENSOR_CACHE"
MANIFEST = "manifest.json"
LOCK_TIMEOUT = 600.0          # seconds a builder waits for another builder of the same entry
_EPOCH = (1980, 1, 1, 0, 0, 0)  # fixed zip timestamps: identical inputs give identical files


class CacheWarning(UserWarning):
    """A cache file could not be used (it is named in the message) or not be written."""


class CacheFileError(ValueError):
    """Raised by :func:`load_file` for a file that must not be used."""


# ---------------------------------------------------------------------------------------
# Locations
# ---------------------------------------------------------------------------------------
def cache_dir() -> Path:
    """The user cache directory: ``$WAVETENSOR_CACHE``, else the platform's cache folder.

    The platform folder is ``platformdirs.user_cache_dir("wavetensor")``: on Linux
    ``$XDG_CACHE_HOME/wavetensor`` (default ``~/.cache/wavetensor``), on macOS
    ``~/Library/Caches/wavetensor``, on Windows ``%LOCALAPPDATA%\\wavetensor\\Cache``.
    The directory is created on the first write, not here.
    """
    env = os.environ.get(ENV_VAR)
    if env:
        return Path(env).expanduser()
    import platformdirs

    return Path(platformdirs.user_cache_dir("wavetensor", appauthor=False))


def _user_dir(override=None) -> Path:
    return Path(override).expanduser() if override is not None else cache_dir()


def shipped_dir() -> Path | None:
    """The read-only database installed with the package (``tensors/``), or None."""
    here = Path(__file__).resolve().parent
    for cand in (here / "tensors", here.parent / "tensors"):   # installed; source checkout
        if (cand / MANIFEST).is_file():
            return cand
    return None


# ---------------------------------------------------------------------------------------
# Entry parameters and names
# ---------------------------------------------------------------------------------------
def entry_params(families, grid, layout, levels, mode, tol, dtype="float64",
                 boundary="periodic") -> dict:
    """The parameters that identify an entry (JSON-serialisable, canonical).

    The layout of a 1-D grid is irrelevant and recorded as ``"1d"``.  ``boundary`` is
    recorded only when it is ``"interval"`` (a missing key means periodic), so periodic
    entries keep the parameters, names and hashes they had before interval bases.  Haar
    on the interval is the periodic Haar basis: an all-Haar interval entry is the
    periodic entry.
    """
    grid = tuple(int(s) for s in grid)
    out = {"mode": str(mode), "layout": "1d" if len(grid) == 1 else str(layout),
           "families": [str(f) for f in families], "shape": list(grid),
           "levels": int(levels), "dtype": str(dtype), "tol": float(tol)}
    if boundary != "periodic" and any(item_family(str(f), boundary) != str(f)
                                      for f in families):
        out["boundary"] = str(boundary)
    return out


def entry_boundary(params) -> str:
    """The boundary of an entry's parameters (``"periodic"`` when the key is absent)."""
    return str(params.get("boundary", "periodic"))


def _params_json(params) -> str:
    return json.dumps(params, sort_keys=True, separators=(",", ":"))


def entry_name(params) -> str:
    """Deterministic file name: readable parameters plus a hash of all of them."""
    digest = hashlib.sha256(_params_json(params).encode()).hexdigest()[:16]
    layout = params["layout"]
    if entry_boundary(params) != "periodic":
        layout = f"{layout}-{entry_boundary(params)}"
    return (f"{params['mode']}-{layout}-{'_'.join(params['families'])}-"
            f"{'x'.join(map(str, params['shape']))}-L{params['levels']}-{digest}.npz")


# ---------------------------------------------------------------------------------------
# File format
# ---------------------------------------------------------------------------------------
def checksum(arrays) -> str:
    """SHA-256 over every array except ``meta/checksum``, in sorted key order.

    For each array: its key (UTF-8), NUL, dtype string, NUL, shape, NUL, raw C-order bytes.
    """
    digest = hashlib.sha256()
    for key in sorted(arrays):
        if key == "meta/checksum":
            continue
        a = np.ascontiguousarray(arrays[key])
        digest.update(key.encode() + b"\0" + a.dtype.str.encode() + b"\0"
                      + repr(a.shape).encode() + b"\0")
        digest.update(memoryview(a).cast("B") if a.size else b"")
    return digest.hexdigest()


def _entry_arrays(table, params, n, levels, combos=None, starts=None) -> dict:
    arrays = {}
    if combos is not None:
        for key, value in combos.to_arrays().items():
            arrays[f"combos/{key}"] = value
        arrays["levels/block_starts"] = np.asarray(starts, dtype=np.int64)
    for key, value in table.to_arrays().items():
        group = "table" if key in ("n", "mode", "drop", "factor", "stats_names",
                                   "stats_values") else "branch"
        arrays[f"{group}/{key}"] = value
    arrays["levels/blocks_1d"] = np.array(blocks_1d(levels, n), dtype=np.int64).reshape(-1, 4)
    arrays["meta/schema"] = np.array(SCHEMA_VERSION, dtype=np.int64)
    arrays["meta/package_version"] = np.array(__version__)
    arrays["meta/filter_hash"] = np.array(filter_hash(params["families"]))
    arrays["meta/params"] = np.array(_params_json(params))
    arrays["meta/checksum"] = np.array(checksum(arrays))
    return arrays


def write_file(path, table, params, n, levels, compress=False, combos=None,
               starts=None) -> Path:
    """Write one entry atomically: temporary file in the same folder, fsync, rename.

    ``compress=False`` (the user cache) stores the arrays uncompressed, which loads
    fastest; the shipped database is deflated to keep the package small.  With
    ``combos`` and ``starts`` (from :func:`wavetensor._engine.build_combos` on this
    table) the block combinations are stored too, so that a hit skips rebuilding them.
    """
    path = Path(path)
    method = zipfile.ZIP_DEFLATED if compress else zipfile.ZIP_STORED
    arrays = _entry_arrays(table, params, n, levels, combos, starts)
    with atomic_write(path, "wb") as fh:
        with zipfile.ZipFile(fh, "w", compression=method) as zf:
            for key in sorted(arrays):
                info = zipfile.ZipInfo(key + ".npy", date_time=_EPOCH)
                info.compress_type = method
                info.external_attr = 0o644 << 16
                buf = io.BytesIO()
                np.lib.format.write_array(buf, np.asarray(arrays[key]), allow_pickle=False)
                zf.writestr(info, buf.getvalue(), compresslevel=9 if compress else None)
    return path


def _read_arrays(path) -> dict:
    """All arrays of an .npz file; CacheFileError for anything that is not a sound archive."""
    try:
        with zipfile.ZipFile(path) as zf:
            arrays = {}
            for info in zf.infolist():
                if not info.filename.endswith(".npy"):
                    raise CacheFileError(f"unexpected member {info.filename!r}")
                with zf.open(info) as member:
                    arrays[info.filename[:-4]] = np.lib.format.read_array(
                        member, allow_pickle=False)
            return arrays
    except (CacheFileError, FileNotFoundError, NotADirectoryError):
        raise
    except (zipfile.BadZipFile, zlib.error, EOFError, ValueError, KeyError, OSError,
            NotImplementedError, UnicodeDecodeError) as exc:
        raise CacheFileError(f"not a readable .npz archive ({type(exc).__name__}: {exc})") \
            from None


def _str(arrays, key):
    a = arrays[key]
    if a.dtype.kind != "U" or a.ndim != 0:
        raise CacheFileError(f"{key} is not a string")
    return str(a)


def load_file(path, params=None):
    """Read and check one cache file; return ``(table, combos, starts, params)``.

    ``combos`` and ``starts`` are None when the file stores no block combinations
    or when they reference branches the file lacks (they are then rebuilt lazily).

    Checks, in order: a readable archive, a wavetensor cache file (``meta/schema``
    present), the schema version, the checksum, the filter hash, the parameters
    (equal to ``params`` when given) and the consistency of the branch arrays.
    Raises :class:`CacheFileError` saying what is wrong; FileNotFoundError if absent.
    """
    arrays = _read_arrays(path)
    if "meta/schema" not in arrays:
        keys = ", ".join(sorted(arrays)[:4]) or "none"
        raise CacheFileError(f"not a wavetensor cache file (no meta/schema; keys: {keys})")
    try:
        schema = int(arrays["meta/schema"])
    except (TypeError, ValueError):
        raise CacheFileError("meta/schema is not an integer") from None
    if schema != SCHEMA_VERSION:
        raise CacheFileError(f"schema version {schema}, this wavetensor reads version "
                             f"{SCHEMA_VERSION}")
    for key in ("meta/checksum", "meta/params", "meta/filter_hash", "meta/package_version"):
        if key not in arrays:
            raise CacheFileError(f"{key} is missing")
    if _str(arrays, "meta/checksum") != checksum(arrays):
        raise CacheFileError("checksum mismatch: the file is corrupt")
    try:
        stored = json.loads(_str(arrays, "meta/params"))
    except json.JSONDecodeError:
        raise CacheFileError("meta/params is not valid JSON") from None
    if params is not None and stored != params:
        raise CacheFileError(f"it holds another entry ({_params_json(stored)}, expected "
                             f"{_params_json(params)})")
    try:
        fh = filter_hash(stored["families"])
    except (KeyError, TypeError, ValueError) as exc:
        raise CacheFileError(f"meta/params names unusable families ({exc})") from None
    if _str(arrays, "meta/filter_hash") != fh:
        raise CacheFileError("it was built with different filters (filter hash mismatch)")
    table_arrays = {}
    for key, value in arrays.items():
        group, _, name = key.partition("/")
        if group in ("table", "branch"):
            table_arrays[name] = value
    try:
        table = BranchTable.from_arrays(table_arrays)
    except (KeyError, ValueError, TypeError, IndexError) as exc:
        raise CacheFileError(f"inconsistent branch table ({type(exc).__name__}: {exc})") \
            from None
    n = stored["shape"][-1]
    if table.n != n or table.mode != stored["mode"]:
        raise CacheFileError("the branch table does not match the entry parameters")
    combos = starts = None
    if "combos/d" in arrays and "levels/block_starts" in arrays:
        sub = {k.partition("/")[2]: v for k, v in arrays.items() if k.startswith("combos/")}
        try:
            combos = Combos.from_arrays(sub)
        except (KeyError, ValueError, TypeError) as exc:
            raise CacheFileError(f"inconsistent block combinations ({exc})") from None
        starts = np.asarray(arrays["levels/block_starts"], dtype=np.int64)
        if combos.d != len(stored["families"]):
            raise CacheFileError("the block combinations do not match the entry parameters")
        nb = len(table.items)
        if len(combos.rbranch) and (combos.rbranch.max() >= nb or combos.cbranch.max() >= nb):
            combos = starts = None     # the table lacks branches: rebuild lazily
    return table, combos, starts, stored


# ---------------------------------------------------------------------------------------
# Building through the cache
# ---------------------------------------------------------------------------------------
def _warn(message):
    warnings.warn(message, CacheWarning, stacklevel=5)


def _try_load(path, params, info):
    """``(table, combos, starts)`` from a valid file at ``path``, or None (absent, or
    reported with a CacheWarning)."""
    try:
        loaded = load_file(path, params)
    except (FileNotFoundError, NotADirectoryError):
        return None
    except CacheFileError as exc:
        _warn(f"cache file {path} cannot be used: {exc}; it is ignored and replaced")
        info["problems"].append(f"{path}: {exc}")
        return None
    except OSError as exc:
        _warn(f"cache file {path} cannot be read ({exc}); it is ignored and replaced")
        info["problems"].append(f"{path}: {exc}")
        return None
    return loaded[:3]


class _Lock:
    """A filelock.FileLock on ``<entry>.lock``, or nothing if the folder is unwritable."""

    def __init__(self, path, info):
        self.path, self.info, self.lock = path, info, None

    def acquire(self):
        import filelock

        try:
            self.path.parent.mkdir(parents=True, exist_ok=True)
            lock = filelock.FileLock(str(self.path) + ".lock", timeout=LOCK_TIMEOUT)
            lock.acquire()
        except filelock.Timeout:
            _warn(f"cache entry {self.path} is locked by another builder for more than "
                  f"{LOCK_TIMEOUT:.0f} s; computing in memory")
            return False
        except OSError as exc:
            _warn(f"cache directory {self.path.parent} is not writable ({exc}); computing "
                  f"in memory")
            return False
        self.lock = lock
        return True

    def release(self):
        if self.lock is not None:
            self.lock.release()
            self.lock = None


def _store(path, table, params, n, levels, combos, starts, info):
    try:
        write_file(path, table, params, n, levels, combos=combos, starts=starts)
    except OSError as exc:
        _warn(f"cannot write cache file {path} ({exc}); the tensor is kept in memory only")
        return False
    info["path"] = str(path)
    return True


def _discard_bad(path, params, lock):
    """Delete an unusable user file (under the entry's lock) so that it stops warning."""
    if not lock.acquire():
        return
    try:
        try:
            load_file(path, params)
        except (CacheFileError, OSError):
            with contextlib.suppress(OSError):
                path.unlink()
    finally:
        lock.release()


def build_table(families, grid, n, levels, layout, mode, tol, *, cache=True, cache_dir=None,
                progress=None, boundary="periodic"):
    """The branch table and block combinations of a tensor, through the cache.

    Parameters are those of :func:`wavetensor.binding_tensor` (validated).  ``progress``,
    if given, is called as ``progress(done, total)`` while branches are computed.

    Lookup: the user directory, then the shipped database.  On a miss the entry is
    built under the entry's file lock (after checking again whether another builder
    has written it meanwhile) and stored atomically in the user directory.  An entry
    that lacks branches is completed lazily and rewritten.

    Returns
    -------
    table, combos, block_starts, info
        ``info`` is a dict: ``status`` (``"off"``: cache not used, ``"hit"``,
        ``"miss"``: built and stored, ``"updated"``: a stored entry completed lazily
        and rewritten, ``"memory"``: built but not stored, see the warning),
        ``path`` (the file read or written, or None), ``location``
        (``"user"``/``"shipped"``/None), ``computed`` (branches computed now) and
        ``problems`` (files reported as unusable).
    """
    grid_kind = len(grid) if len(grid) < 3 else 2
    info = {"status": "off", "path": None, "location": None, "computed": 0, "problems": []}
    # The engine's item families: "db3:interval" on the interval (Haar stays "haar").
    specs = tuple(item_family(f, boundary) for f in families)

    def fresh_table():
        return BranchTable(n, mode, tol * scale_bound(specs, n, levels, mode))

    if not cache:
        table = fresh_table()
        combos, starts = _combos(table, specs, grid_kind, n, levels, layout, progress)
        info["computed"] = len(table.items)
        return table, combos, starts, info

    params = entry_params(families, grid, layout, levels, mode, tol, boundary=boundary)
    name = entry_name(params)
    path = _user_dir(cache_dir) / name
    found = _try_load(path, params, info)
    if found is not None:
        info.update(status="hit", path=str(path), location="user")
    else:
        ship = shipped_dir()
        if ship is not None and (ship / name).is_file():
            found = _try_load(ship / name, params, info)
            if found is not None:
                info.update(status="hit", path=str(ship / name), location="shipped")
    lock = _Lock(path, info)
    if found is not None and found[1] is not None:          # complete hit
        if info["location"] == "shipped" and info["problems"]:
            _discard_bad(path, params, lock)                 # a bad user copy shadows it
        return (*found, info)
    try:
        writable = lock.acquire()
        if found is None and writable:   # another builder may have finished meanwhile
            found = _try_load(path, params, info)
            if found is not None:
                info.update(status="hit", path=str(path), location="user")
                if found[1] is not None:
                    return (*found, info)
        table = found[0] if found is not None else fresh_table()
        loaded = len(table.items)
        combos, starts = _combos(table, specs, grid_kind, n, levels, layout, progress)
        info["computed"] = len(table.items) - loaded
        stored = writable and _store(path, table, params, n, levels, combos, starts, info)
        if info["status"] == "hit":
            if stored:
                info.update(status="updated", location="user")
        else:
            info.update(status="miss" if stored else "memory",
                        location="user" if stored else None)
    finally:
        lock.release()
    return table, combos, starts, info


class _RecordingTable:
    """Stands in for a BranchTable to list the branch keys a tensor needs."""

    def __init__(self):
        self.ids = {}

    def branch_id(self, key):
        return self.ids.setdefault(key, len(self.ids))


def needed_keys(families, grid_kind, n, levels, layout):
    """The branch keys (in first-use order) that the tensor's combinations use."""
    rec = _RecordingTable()
    build_combos(rec, families, grid_kind, n, levels, layout)
    return list(rec.ids)


def _combos(table, families, grid_kind, n, levels, layout, progress):
    if progress is not None:
        missing = [k for k in needed_keys(families, grid_kind, n, levels, layout)
                   if k not in table.ids]
        progress(0, len(missing))
        for i, key in enumerate(missing, 1):
            table.branch_id(key)
            progress(i, len(missing))
    return build_combos(table, families, grid_kind, n, levels, layout)


# ---------------------------------------------------------------------------------------
# Maintenance: list, verify, clear
# ---------------------------------------------------------------------------------------
def _manifest(folder):
    try:
        with open(Path(folder) / MANIFEST, encoding="utf-8") as fh:
            return json.load(fh)
    except (OSError, ValueError):
        return None


def _files(where, folder):
    if folder is None or not Path(folder).is_dir():
        return []
    return [(where, p) for p in sorted(Path(folder).glob("*.npz"))]


def _locations(cache_dir=None, shipped=True):
    user = _user_dir(cache_dir)
    out = _files("user", user)
    if shipped:
        out += _files("shipped", shipped_dir())
    return out


def _read_meta(path):
    """Parameters and sizes from a file, without checking it (for listings)."""
    try:
        with zipfile.ZipFile(path) as zf:
            with zf.open("meta/params.npy") as member:
                params = json.loads(str(np.lib.format.read_array(member, allow_pickle=False)))
            with zf.open("table/stats_values.npy") as member:
                stats = np.lib.format.read_array(member, allow_pickle=False)
            with zf.open("table/stats_names.npy") as member:
                names = [str(s) for s in np.lib.format.read_array(member, allow_pickle=False)]
        st = dict(zip(names, stats.tolist()))
        return params, {"branches": int(st.get("branches", 0)),
                        "entries": int(st.get("entries", 0))}
    except Exception:   # noqa: BLE001 - a listing must not fail on one bad file
        return None, {}


def list_entries(cache_dir=None, shipped=True) -> list[dict]:
    """All entries (user directory first, then the shipped database), unchecked.

    Each dict has ``path``, ``name``, ``location`` (``"user"``/``"shipped"``), ``bytes``,
    ``params`` (None when unreadable), ``branches`` and ``entries`` (branch entries).
    """
    out = []
    for where, path in _locations(cache_dir, shipped):
        params, sizes = _read_meta(path)
        out.append({"path": str(path), "name": path.name, "location": where,
                    "bytes": path.stat().st_size, "params": params, **sizes})
    return out


def _sha256(path):
    digest = hashlib.sha256()
    with open(path, "rb") as fh:
        for chunk in iter(lambda: fh.read(1 << 20), b""):
            digest.update(chunk)
    return digest.hexdigest()


def verify(cache_dir=None, shipped=True) -> list[dict]:
    """Check every entry; one dict per file: ``path``, ``location``, ``status``, ``message``.

    ``status`` is ``"ok"`` or ``"bad"``; ``message`` says what is wrong (corrupt,
    truncated, foreign, wrong schema version, misnamed, or for the shipped database a
    SHA-256 that differs from ``manifest.json`` or a file the manifest does not list).
    Files listed in the manifest but absent are reported too.
    """
    out = []
    ship = shipped_dir() if shipped else None
    manifest = _manifest(ship) if ship is not None else None
    listed = {e["file"]: e for e in (manifest or {}).get("entries", [])}
    for where, path in _locations(cache_dir, shipped):
        status, message, params = "ok", "", None
        try:
            *_, params = load_file(path)
            if entry_name(params) != path.name:
                status, message = "bad", (f"file name does not match its parameters "
                                          f"(expected {entry_name(params)})")
        except (CacheFileError, OSError) as exc:
            status, message = "bad", str(exc)
        if status == "ok" and where == "shipped":
            entry = listed.get(path.name)
            if entry is None:
                status, message = "bad", f"not listed in {MANIFEST}"
            elif entry.get("sha256") != _sha256(path):
                status, message = "bad", f"SHA-256 differs from {MANIFEST}"
        out.append({"path": str(path), "name": path.name, "location": where,
                    "status": status, "message": message, "params": params})
    if ship is not None:
        if manifest is None:
            out.append({"path": str(ship / MANIFEST), "name": MANIFEST, "location": "shipped",
                        "status": "bad", "message": "manifest is unreadable", "params": None})
        for fname, entry in listed.items():
            if not (ship / fname).is_file():
                out.append({"path": str(ship / fname), "name": fname, "location": "shipped",
                            "status": "bad", "message": f"listed in {MANIFEST} but missing",
                            "params": entry.get("params")})
    return out


def clear(cache_dir=None) -> list[str]:
    """Delete the user cache's entries, locks and leftover temporary files.

    The shipped database is never touched.  Returns the deleted paths.
    """
    user = _user_dir(cache_dir)
    removed = []
    if not user.is_dir():
        return removed
    for pattern in ("*.npz", "*.npz.lock", ".*.npz.*.tmp"):
        for path in sorted(user.glob(pattern)):
            with contextlib.suppress(FileNotFoundError):
                path.unlink()
                removed.append(str(path))
    return removed
