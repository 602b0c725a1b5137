"""The versioned tensor cache (docs/design.md §5).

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
                          (the basis fingerprint itself is in ``meta/params``)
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
import math
import os
import time
import warnings
import zipfile
from pathlib import Path

import numpy as np

from wavetensor._atomic import TMP_SUFFIX, atomic_write
from wavetensor._blocks import blocks_1d, item_family
from wavetensor._config import get_memory_budget
from wavetensor._database import database_dirs
from wavetensor._engine import (
    BranchTable,
    Combos,
    build_combos,
    check_build_budget,
    scale_bound,
)
from wavetensor._entry_check import check_entry
from wavetensor._families import filter_hash
from wavetensor._interval import BOUNDARIES, basis_fingerprint
from wavetensor._validation import check_path_arg, open_regular_file
from wavetensor._version import __version__

__all__ = ["SCHEMA_VERSION", "CacheWarning", "cache_dir", "shipped_dir", "entry_params",
           "entry_boundary",
           "entry_name", "list_entries", "verify", "clear", "load_file", "write_file",
           "build_table"]

#: Version of the file layout *and* of the engine's numerical output.  Bump it whenever
#: either changes: files of another version are reported and rebuilt.
SCHEMA_VERSION = 2   # 2: the basis fingerprint joined the parameters
ENV_VAR = "WAVETENSOR_CACHE"
MANIFEST = "manifest.json"
LOCK_TIMEOUT = 600.0          # seconds a builder waits for another builder of the same entry
_EPOCH = (1980, 1, 1, 0, 0, 0)  # fixed zip timestamps: identical inputs give identical files


#: SHA-256 checksums of entries that passed every check in this process: the same checksum
#: means the same arrays (the checksum was just verified), so they are not checked again.
_VERIFIED: set[str] = set()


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
    if override is None:
        return cache_dir()
    return Path(check_path_arg(override, "cache_dir")).expanduser()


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

    ``basis`` is :func:`wavetensor._interval.basis_fingerprint` of the families on that
    boundary: an entry built from other filters or another boundary construction has
    another key, so it is never a hit.  The layout of a 1-D grid is irrelevant and
    recorded as ``"1d"``.  ``boundary`` is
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
    out["basis"] = basis_fingerprint(out["families"], entry_boundary(out), grid[-1])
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


#: Largest cache file read (bytes): a bound against absurd files; real entries are far smaller.
MAX_FILE_BYTES = 1 << 34
_ALLOWED_KINDS = "biufU"


def _open_regular(path):
    """Open a cache file for reading if it is a regular file of at most
    :data:`MAX_FILE_BYTES` (:func:`wavetensor._validation.open_regular_file`: never a FIFO,
    device or folder; the open does not block).  FileNotFoundError if absent."""
    return open_regular_file(path, MAX_FILE_BYTES, "cache file", CacheFileError, label="it")


def _read_member(zf, info):
    """One ``.npy`` member, its header checked against the member's size before allocating."""
    fmt = np.lib.format
    with zf.open(info) as member:
        version = fmt.read_magic(member)
        if version == (1, 0):
            shape, fortran, dtype = fmt.read_array_header_1_0(member)
        elif version == (2, 0):
            shape, fortran, dtype = fmt.read_array_header_2_0(member)
        else:
            raise CacheFileError(f"{info.filename}: .npy version {version} is not written here")
        if dtype.hasobject or dtype.kind not in _ALLOWED_KINDS or dtype.fields is not None:
            raise CacheFileError(f"{info.filename}: dtype {dtype} is not a plain number or "
                                 f"string type")
        if any(not isinstance(s, int) or s < 0 for s in shape):
            raise CacheFileError(f"{info.filename}: bad shape {shape}")
        nbytes = math.prod(shape) * dtype.itemsize
        header = member.tell()
        if header + nbytes != info.file_size:
            raise CacheFileError(f"{info.filename}: header says {shape} x {dtype.itemsize} "
                                 f"bytes, the member holds {info.file_size - header}")
        data = bytearray(member.read(nbytes))
        if len(data) != nbytes or member.read(1):
            raise CacheFileError(f"{info.filename}: member size differs from its header")
    return np.frombuffer(data, dtype=dtype).reshape(shape, order="F" if fortran else "C")


def _read_arrays(path) -> dict:
    """All arrays of an .npz file; CacheFileError for anything that is not a sound archive.

    Only a regular file is opened; every member's ``.npy`` header (shape x itemsize) is
    checked against the member's stored size before anything is allocated, and the sum of
    the members' sizes against the memory budget.  Any exception while reading becomes a
    CacheFileError (FileNotFoundError and NotADirectoryError pass: the entry is absent).
    """
    try:
        with _open_regular(path) as fh, zipfile.ZipFile(fh) as zf:
            infos = zf.infolist()
            total = sum(i.file_size for i in infos)
            budget = get_memory_budget()
            if total > budget:
                raise CacheFileError(f"its members claim {total} bytes, above the memory "
                                     f"budget ({budget} bytes)")
            arrays = {}
            for info in infos:
                if not info.filename.endswith(".npy") or info.filename[:-4] in arrays:
                    raise CacheFileError(f"unexpected member {info.filename!r}")
                arrays[info.filename[:-4]] = _read_member(zf, info)
            return arrays
    except (CacheFileError, FileNotFoundError, NotADirectoryError):
        raise
    except Exception as exc:  # noqa: BLE001 - any failure to read means: do not use it
        raise CacheFileError(f"not a readable .npz archive ({type(exc).__name__}: {exc})") \
            from None


def _params_sane(p):
    try:
        fams, shape = p["families"], p["shape"]
        return (isinstance(fams, list) and 2 <= len(fams) <= 4
                and all(isinstance(f, str) for f in fams)
                and isinstance(shape, list) and 1 <= len(shape) <= 3
                and all(isinstance(v, int) and not isinstance(v, bool) and v >= 1 for v in shape)
                and isinstance(p["levels"], int) and 0 <= p["levels"] <= 30
                and shape[-1] & (shape[-1] - 1) == 0 and (1 << p["levels"]) <= shape[-1]
                and p["mode"] in ("discrete", "continuous")
                and isinstance(p["tol"], float) and math.isfinite(p["tol"]) and p["tol"] >= 0
                and p.get("boundary", "periodic") in BOUNDARIES
                and isinstance(p["basis"], str) and len(p["basis"]) == 64)
    except (KeyError, TypeError):
        return False


def _str(arrays, key):
    a = arrays[key]
    if a.dtype.kind != "U" or a.ndim != 0:
        raise CacheFileError(f"{key} is not a string")
    return str(a)


def load_file(path, params=None, check_values=True):
    """Read and check one cache file; return ``(table, combos, starts, params)``.

    ``combos`` and ``starts`` are None when the file stores no block combinations
    (they are then rebuilt, computing any branch the table lacks).

    Checks, in order: a regular file and a readable archive whose ``.npy`` headers match
    their sizes, a wavetensor cache file (``meta/schema`` present), the schema version,
    the checksum, the parameters (equal to ``params`` when given), the filter hash, and
    then every array against what the parameters imply
    (:func:`wavetensor._entry_check.check_entry`: dtypes, shapes, index ranges,
    permutations, finite values and, with ``check_values``, a randomised check of the
    values).  Raises :class:`CacheFileError` saying what is wrong; FileNotFoundError if
    absent.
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
    if not isinstance(stored, dict) or not _params_sane(stored):
        raise CacheFileError("meta/params does not describe an entry")
    if params is not None and stored != params:
        raise CacheFileError(f"it holds another entry ({_params_json(stored)}, expected "
                             f"{_params_json(params)})")
    try:
        fh = filter_hash(stored["families"])
    except (KeyError, TypeError, ValueError) as exc:
        raise CacheFileError(f"meta/params names unusable families ({exc})") from None
    if _str(arrays, "meta/filter_hash") != fh:
        raise CacheFileError("it was built with different filters (filter hash mismatch)")
    if stored["basis"] != basis_fingerprint(stored["families"], entry_boundary(stored),
                                            stored["shape"][-1]):
        raise CacheFileError("it was built from another basis (basis fingerprint mismatch: "
                             "other filters or another interval construction)")
    try:
        drop = float(stored["tol"]) * scale_bound(tuple(stored["families"]),
                                                  int(stored["shape"][-1]),
                                                  int(stored["levels"]), stored["mode"])
        digest = _str(arrays, "meta/checksum")
        if digest not in _VERIFIED:
            check_entry(arrays, stored, drop_expected=drop, values=check_values)
            if check_values:
                if len(_VERIFIED) >= 4096:
                    _VERIFIED.clear()
                _VERIFIED.add(digest)
    except (KeyError, TypeError, ValueError, IndexError) as exc:
        raise CacheFileError(f"{exc}") from None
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
    combos = starts = None
    if "combos/d" in arrays:
        sub = {k.partition("/")[2]: v for k, v in arrays.items() if k.startswith("combos/")}
        try:
            combos = Combos.from_arrays(sub, nbranches=len(table.items))
        except (KeyError, ValueError, TypeError) as exc:
            raise CacheFileError(f"inconsistent block combinations ({exc})") from None
        starts = np.asarray(arrays["levels/block_starts"], dtype=np.int64)
    return table, combos, starts, stored


# ---------------------------------------------------------------------------------------
# Building through the cache
# ---------------------------------------------------------------------------------------
def _warn(message):
    warnings.warn(message, CacheWarning, stacklevel=5)


def _try_load(path, params, info, manifest_sha=None):
    """``(table, combos, starts)`` from a valid file at ``path``, or None (absent, or
    reported with a CacheWarning).  Every exception while reading is caught and reported.

    ``manifest_sha``: for a database entry, the SHA-256 its manifest lists (the file is
    used only if it matches).
    """
    try:
        if manifest_sha is not None:
            if not manifest_sha:
                raise CacheFileError(f"not listed in its folder's {MANIFEST}")
            if _sha256(path) != manifest_sha:
                raise CacheFileError(f"SHA-256 differs from {MANIFEST}")
        loaded = load_file(path, params)
    except (FileNotFoundError, NotADirectoryError):
        return None
    except CacheFileError as exc:
        _warn(f"cache file {path} cannot be used: {exc}; it is ignored and replaced")
        info["problems"].append(f"{path}: {exc}")
        return None
    except Exception as exc:  # noqa: BLE001 - any failure to read: report it, rebuild
        _warn(f"cache file {path} cannot be read ({type(exc).__name__}: {exc}); it is "
              f"ignored and replaced")
        info["problems"].append(f"{path}: {type(exc).__name__}: {exc}")
        return None
    return loaded[:3]


#: Manifest problems already reported in this process: (path, inode, size, mtime) of each.
_WARNED_MANIFESTS: set = set()


def _manifest_listing(folder):
    """A database's checked manifest rows (file name -> row), or None when the database
    cannot be used at all.  A problem is reported once per manifest (and per version of
    it) with a CacheWarning."""
    from wavetensor._database import manifest_rows

    rows, problem = manifest_rows(folder)
    if problem is not None:
        path = Path(folder) / MANIFEST
        try:
            st = os.stat(path)
            key = (str(path), st.st_ino, st.st_size, st.st_mtime_ns)
        except OSError:
            key = (str(path),)
        if key not in _WARNED_MANIFESTS:
            _WARNED_MANIFESTS.add(key)
            what = "those rows are not used" if rows else "the database is not used"
            _warn(f"{problem}; {what}")
    return rows if rows or problem is None else None


def _manifest_sha(folder, name):
    """The SHA-256 the folder's manifest lists for ``name``; "" when it lists none, None
    when the manifest is unusable (reported once)."""
    rows = _manifest_listing(folder)
    if rows is None:
        return None
    row = rows.get(name)
    return row["sha256"] if row is not None else ""


#: A temporary file of another entry older than this (seconds) is an orphan of a crash.
STALE_TMP_SECONDS = 3600.0


def _tmp_files(folder):
    return sorted(Path(folder).glob(f".*.npz.*{TMP_SUFFIX}"))


def _sweep_tmp(path):
    """Under ``path``'s lock: delete its orphaned temporary files (a writer holds the lock
    while writing, so any that exist are left by a crash) and stale ones of other entries."""
    now = time.time()
    for tmp in _tmp_files(path.parent):
        try:
            mine = tmp.name.startswith(f".{path.name}.")
            if mine or now - tmp.stat().st_mtime > STALE_TMP_SECONDS:
                tmp.unlink()
        except OSError:
            pass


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
        _sweep_tmp(self.path)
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
                progress=None, boundary="periodic", databases=None):
    """The branch table and block combinations of a tensor, through the cache.

    Parameters are those of :func:`wavetensor.binding_tensor` (validated).  ``progress``,
    if given, is called as ``progress(done, total)`` while branches are computed.

    Lookup: the user directory, then the read-only databases in order
    (:func:`wavetensor._database.database_dirs`: ``databases``, ``$WAVETENSOR_DATABASES``,
    the shipped database), each file used only if its SHA-256 matches its folder's
    ``manifest.json``.  On a miss the entry is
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
        (``"user"``/``"database"``/``"shipped"``/None), ``computed`` (branches computed now) and
        ``problems`` (files reported as unusable).
    """
    grid_kind = len(grid) if len(grid) < 3 else 2
    info = {"status": "off", "path": None, "location": None, "computed": 0, "problems": []}
    # The engine's item families: "db3:interval" on the interval (Haar stays "haar").
    specs = tuple(item_family(f, boundary) for f in families)

    def fresh_table():
        return BranchTable(n, mode, tol * scale_bound(specs, n, levels, mode))

    if not cache:
        check_build_budget(families, grid_kind, n, levels, layout, mode)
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
        for db in database_dirs(databases):
            cand = db / name
            if not cand.is_file():
                continue
            sha = _manifest_sha(db, name)
            if sha is None:              # the manifest is unusable: reported once, skipped
                continue
            found = _try_load(cand, params, info, sha)
            if found is not None:
                where = "shipped" if ship is not None and db == ship else "database"
                info.update(status="hit", path=str(cand), location=where)
                break
    if found is None or found[1] is None:
        # something will be built: the memory estimate first (a complete hit needs none)
        check_build_budget(families, grid_kind, n, levels, layout, mode)
    lock = _Lock(path, info)
    if found is not None and found[1] is not None:          # complete hit
        if info["location"] in ("shipped", "database") and info["problems"]:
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
def _files(where, folder):
    if folder is None or not Path(folder).is_dir():
        return []
    return [(where, p) for p in sorted(Path(folder).glob("*.npz"))]


def _databases(shipped=True, databases=None):
    """``(location, folder)`` of every read-only database on the search path."""
    ship = shipped_dir()
    out = []
    for db in database_dirs(databases):
        is_ship = ship is not None and db == ship
        if is_ship and not shipped:
            continue
        out.append(("shipped" if is_ship else "database", db))
    return out


def _locations(cache_dir=None, shipped=True, databases=None):
    user = _user_dir(cache_dir)
    out = [(where, p, user) for where, p in _files("user", user)]
    for where, db in _databases(shipped, databases):
        out += [(where, p, db) for _, p in _files(where, db)]
    return out


def _read_meta(path):
    """Parameters and sizes from a file, without checking it (for listings).

    Returns ``(params, sizes, error)``; ``params`` is None and ``error`` says why when the
    file cannot be read.  Never raises.
    """
    sizes = {"branches": 0, "entries": 0}
    try:
        with _open_regular(path) as fh, zipfile.ZipFile(fh) as zf:
            members = {i.filename: i for i in zf.infolist()}
            got = {}
            for key in ("meta/params", "table/stats_values", "table/stats_names"):
                if key + ".npy" not in members:
                    raise CacheFileError(f"{key} is missing")
                got[key] = _read_member(zf, members[key + ".npy"])
        params = json.loads(_str(got, "meta/params"))
        if not isinstance(params, dict):
            raise CacheFileError("meta/params is not an object")
        names = [str(v) for v in np.atleast_1d(got["table/stats_names"])]
        st = dict(zip(names, np.atleast_1d(got["table/stats_values"]).tolist()))
        sizes = {"branches": int(st.get("branches", 0)), "entries": int(st.get("entries", 0))}
        return params, sizes, None
    except Exception as exc:   # noqa: BLE001 - a listing must not fail on one bad file
        return None, sizes, f"unreadable: {exc}"


def _size(path):
    try:
        return path.stat().st_size
    except OSError:
        return 0


def _orphans(cache_dir=None):
    user = _user_dir(cache_dir)
    try:
        return _tmp_files(user) if user.is_dir() else []
    except OSError:
        return []


def list_entries(cache_dir=None, shipped=True, databases=None) -> list[dict]:
    """All entries (user directory first, then every database on the search path), unchecked.

    Each dict has ``path``, ``name``, ``location`` (``"user"``/``"database"``/``"shipped"``),
    ``folder``, ``kind``
    (``"entry"``, or ``"orphan"`` for a temporary file a crashed writer left in the user
    directory), ``bytes``, ``params`` (None when unreadable), ``error`` (why it is
    unreadable, or None), ``branches`` and ``entries`` (branch entries).
    """
    out = []
    for where, path, folder in _locations(cache_dir, shipped, databases):
        params, sizes, error = _read_meta(path)
        out.append({"path": str(path), "name": path.name, "location": where, "kind": "entry",
                    "folder": str(folder), "bytes": _size(path), "params": params,
                    "error": error, **sizes})
    for path in _orphans(cache_dir):
        out.append({"path": str(path), "name": path.name, "location": "user",
                    "kind": "orphan", "folder": str(path.parent), "bytes": _size(path),
                    "params": None,
                    "error": "orphaned temporary file of a crashed writer ('cache clear' "
                             "removes it)", "branches": 0, "entries": 0})
    return out


def _sha256(path):
    digest = hashlib.sha256()
    with _open_regular(path) as fh:
        for chunk in iter(lambda: fh.read(1 << 20), b""):
            digest.update(chunk)
    return digest.hexdigest()


def verify(cache_dir=None, shipped=True, databases=None) -> list[dict]:
    """Check every entry; one dict per file: ``path``, ``location``, ``status``, ``message``.

    Covers the user directory and every database on the search path
    (:func:`wavetensor._database.database_dirs`).  ``status`` is ``"ok"``, ``"bad"`` or
    ``"orphan"`` (a temporary file a crashed writer left; not an entry, removed by
    :func:`clear`); ``message`` says what is wrong (corrupt, truncated, foreign, crafted,
    wrong schema version, misnamed, or for a database a SHA-256 that differs from its
    ``manifest.json`` or a file the manifest does not list).  Files listed in a manifest but
    absent are reported too.
    """
    out = []
    listed = {}
    from wavetensor._database import manifest_rows

    for where, db in _databases(shipped, databases):
        listed[db], problem = manifest_rows(db)
        if problem is not None and db.is_dir():
            out.append({"path": str(db / MANIFEST), "name": MANIFEST, "location": where,
                        "folder": str(db), "status": "bad", "message": problem,
                        "params": None})
    for where, path, folder in _locations(cache_dir, shipped, databases):
        status, message, params = "ok", "", None
        try:
            *_, params = load_file(path)
            if entry_name(params) != path.name:
                status, message = "bad", (f"file name does not match its parameters "
                                          f"(expected {entry_name(params)})")
        except CacheFileError as exc:
            status, message = "bad", str(exc)
        except Exception as exc:  # noqa: BLE001 - report every unreadable file
            status, message = "bad", f"unreadable ({type(exc).__name__}: {exc})"
        if status == "ok" and where != "user":
            entry = listed.get(folder, {}).get(path.name)
            if entry is None:
                status, message = "bad", f"not listed in {MANIFEST}"
            else:
                try:
                    if entry.get("sha256") != _sha256(path):
                        status, message = "bad", f"SHA-256 differs from {MANIFEST}"
                except Exception as exc:  # noqa: BLE001
                    status, message = "bad", f"unreadable ({type(exc).__name__}: {exc})"
        out.append({"path": str(path), "name": path.name, "location": where,
                    "folder": str(folder), "status": status, "message": message,
                    "params": params})
    for path in _orphans(cache_dir):
        out.append({"path": str(path), "name": path.name, "location": "user",
                    "folder": str(path.parent), "status": "orphan",
                    "message": "orphaned temporary file of a crashed writer ('cache clear' "
                               "removes it)", "params": None})
    for where, db in _databases(shipped, databases):
        for fname, entry in listed.get(db, {}).items():
            if not (db / fname).is_file():
                out.append({"path": str(db / fname), "name": fname, "location": where,
                            "folder": str(db), "status": "bad",
                            "message": f"listed in {MANIFEST} but missing",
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
    for pattern in ("*.npz", "*.npz.lock", f".*.npz.*{TMP_SUFFIX}"):
        for path in sorted(user.glob(pattern)):
            with contextlib.suppress(OSError):
                path.unlink()
                removed.append(str(path))
    return removed
