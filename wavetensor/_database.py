"""Tensor databases: many cache entries built from one spec file, and read-only search paths.

A *database* is a folder of cache entries (the same ``.npz`` files as the user cache) with a
``manifest.json`` that lists every file with its parameters and SHA-256.  Read-only databases
are consulted after the user cache and before building (:func:`database_dirs`); an entry is
used only if its SHA-256 matches the manifest and it passes every check of a cache load.

:func:`build_database` builds every entry a spec names (TOML, see :func:`load_spec`) on Dask
(``dask.distributed``: a local cluster by default, an existing one by scheduler address) or
serially, skips entries already present and valid, and writes or updates the manifest.  Each
worker builds an entry from scratch and returns the file's bytes, which the client writes
atomically, so the stored entries are byte-identical to serial builds.

A build is *resumable*, not all-or-nothing: the manifest is rewritten (atomically) as entries
land, at least every :data:`MANIFEST_EVERY_SECONDS` and whenever the build stops, failed or
interrupted included, so the folder is always a consistent database of the entries built so
far; a rerun builds only what is missing.  Temporary files a killed build left are swept by
the next build of the folder (which holds the folder's build lock meanwhile).

Only regular files are read (:func:`wavetensor._validation.read_regular_file`): a manifest
or spec that is a FIFO, a device or a folder is refused, and neither is read past its size
limit (:data:`MAX_MANIFEST_BYTES`, :data:`MAX_SPEC_BYTES`).  A spec's entries are counted
arithmetically before any is expanded, and a spec naming more than :data:`MAX_SPEC_ENTRIES`
is refused unless the limit is raised.
"""
from __future__ import annotations

import contextlib
import hashlib
import itertools
import json
import math
import os
import re
import tempfile
import time
import warnings
from pathlib import Path

from wavetensor._atomic import TMP_SUFFIX, atomic_write
from wavetensor._engine import DEFAULT_TOL, estimate_build
from wavetensor._families import canonical
from wavetensor._validation import (
    LAYOUTS,
    check_grid,
    check_levels,
    check_path_arg,
    read_regular_file,
)

__all__ = ["DATABASES_ENV", "MAX_MANIFEST_BYTES", "MAX_SPEC_BYTES", "MAX_SPEC_ENTRIES",
           "database_dirs", "load_spec", "count_spec", "plan_database", "build_database",
           "build_from_spec", "build_entry_bytes", "read_manifest", "manifest_rows",
           "write_manifest"]

#: Environment variable: read-only databases, separated by ``os.pathsep``.
DATABASES_ENV = "WAVETENSOR_DATABASES"
MANIFEST = "manifest.json"
#: Largest ``manifest.json`` read (bytes); a row is about 400 bytes, so this holds 10^5 rows.
MAX_MANIFEST_BYTES = 64 << 20
#: Largest spec file read (bytes).
MAX_SPEC_BYTES = 1 << 20
#: Most entries one spec may name (``load_spec(max_entries=...)``, ``--max-entries N``).
MAX_SPEC_ENTRIES = 10_000
#: Orders (number of factors) a spec may name.
SPEC_ORDERS = (2, 3, 4)
#: A running build rewrites its manifest at least this often (seconds) as entries land.
MANIFEST_EVERY_SECONDS = 2.0
#: The lock a build holds on its folder (concurrent builds of one folder wait for it).
BUILD_LOCK = ".build.lock"
_SHA256 = re.compile(r"[0-9a-f]{64}")
#: Rough cost model of the dry-run plan (seconds per candidate entry, per branch).
_SECONDS_PER_ENTRY, _SECONDS_PER_BRANCH = 2e-7, 2e-4
#: Bytes per stored branch entry in a file (int32 translations + float64 value, d = 3).
_FILE_BYTES_PER_ENTRY = 20


def database_dirs(extra=None) -> list[Path]:
    """The read-only databases, in search order: ``extra`` (e.g. ``--database``), then
    ``$WAVETENSOR_DATABASES``, then the database shipped with the package.

    Parameters
    ----------
    extra : sequence of path-like, optional
        Folders to search first.

    Returns
    -------
    list of pathlib.Path
        Without duplicates; the shipped database last.
    """
    from wavetensor import _cache

    if isinstance(extra, (str, bytes, os.PathLike)):
        extra = [extra]
    out = [Path(check_path_arg(p, "databases entry")).expanduser() for p in (extra or [])]
    env = os.environ.get(DATABASES_ENV, "")
    out += [Path(p).expanduser() for p in env.split(os.pathsep) if p]
    ship = _cache.shipped_dir()
    if ship is not None:
        out.append(ship)
    seen, unique = set(), []
    for p in out:
        key = os.path.normcase(os.path.abspath(p))
        if key not in seen:
            seen.add(key)
            unique.append(p)
    return unique


class ManifestError(ValueError):
    """A ``manifest.json`` that cannot be read at all (not a regular file, too large, not
    JSON, not an object)."""


class ManifestFileError(ManifestError):
    """A ``manifest.json`` that is not a regular file, or above :data:`MAX_MANIFEST_BYTES`."""


def _load_manifest(folder):
    """The manifest's JSON object; None when absent; ManifestError when unusable."""
    path = Path(folder) / MANIFEST
    try:
        raw = read_regular_file(path, MAX_MANIFEST_BYTES, "database manifest",
                                ManifestFileError)
    except (FileNotFoundError, NotADirectoryError):
        return None
    except OSError as exc:
        raise ManifestError(f"database manifest {str(path)!r} cannot be read ({exc})") \
            from None
    try:
        data = json.loads(raw.decode("utf-8"))
    except (UnicodeDecodeError, ValueError) as exc:
        raise ManifestError(f"database manifest {str(path)!r} is not valid JSON ({exc}); "
                            f"rebuild it with 'wavetensor build --spec'") from None
    if not isinstance(data, dict):
        raise ManifestError(f"database manifest {str(path)!r} is not a JSON object")
    return data


def _row_problem(e):
    """Why a manifest row is unusable, or None."""
    if not isinstance(e, dict):
        return f"is not an object (got {type(e).__name__})"
    f = e.get("file")
    if not (isinstance(f, str) and f.endswith(".npz") and os.path.basename(f) == f
            and "/" not in f and "\\" not in f and not f.startswith(".")):
        return f"'file' = {f!r} is not the name of an .npz file in the folder"
    if not (isinstance(e.get("sha256"), str) and _SHA256.fullmatch(e["sha256"])):
        return f"'sha256' of {f} is not 64 hexadecimal digits"
    if not isinstance(e.get("params"), dict):
        return f"'params' of {f} is not an object"
    for key in ("bytes", "branches", "nnz"):
        v = e.get(key, 0)
        if isinstance(v, bool) or not isinstance(v, int) or v < 0:
            return f"'{key}' of {f} is not an integer >= 0"
    return None


def manifest_rows(folder):
    """A database's manifest rows, checked: ``(rows, problem)``.

    ``rows`` maps file name to row for every well-formed row (``file`` an ``.npz`` name in
    the folder, ``sha256`` 64 hex digits, ``params`` an object, sizes integers); ``problem``
    is None for a sound manifest, else one line saying what is wrong (absent, not a regular
    file, too large, not JSON, ``entries`` not a list, or which rows were skipped).  Never
    raises for a bad manifest.
    """
    path = Path(folder) / MANIFEST
    try:
        data = _load_manifest(folder)
    except ManifestError as exc:
        return {}, str(exc)
    if data is None:
        return {}, f"database manifest {str(path)!r} is missing"
    entries = data.get("entries")
    if not isinstance(entries, list):
        return {}, (f"database manifest {str(path)!r}: 'entries' is "
                    f"{type(entries).__name__ if entries is not None else 'missing'}, "
                    f"not a list of rows")
    rows, bad = {}, []
    for i, e in enumerate(entries, 1):
        why = _row_problem(e)
        if why is None and e["file"] in rows:
            why = f"{e['file']} is listed twice"
        if why is None:
            rows[e["file"]] = e
        else:
            bad.append(f"row {i} {why}")
    if bad:
        more = f" (and {len(bad) - 1} more)" if len(bad) > 1 else ""
        return rows, (f"database manifest {str(path)!r}: {len(bad)} malformed "
                      f"row{'s' if len(bad) > 1 else ''} skipped: {bad[0]}{more}")
    return rows, None


def read_manifest(folder) -> dict | None:
    """A database's manifest as a dict, or None when absent or unreadable (not a regular
    file, above :data:`MAX_MANIFEST_BYTES`, not a JSON object)."""
    try:
        return _load_manifest(folder)
    except ManifestError:
        return None


def write_manifest(folder, entries, generator="wavetensor build --spec"):
    """Write ``manifest.json`` atomically (entries sorted by file name)."""
    from wavetensor import _cache
    from wavetensor._version import __version__

    manifest = {"schema": _cache.SCHEMA_VERSION, "package_version": __version__,
                "generator": generator, "entries": sorted(entries, key=lambda e: e["file"])}
    with atomic_write(Path(folder) / MANIFEST, "w", encoding="utf-8") as fh:
        json.dump(manifest, fh, indent=1, sort_keys=True, allow_nan=False)
        fh.write("\n")
    return manifest


# ---------------------------------------------------------------------------------------
# Spec files
# ---------------------------------------------------------------------------------------
def _as_list(value, what):
    if isinstance(value, list):
        if not value:
            raise ValueError(f"spec: {what} is an empty list")
        return value
    return [value]


def _shape(value, what):
    if isinstance(value, str):
        try:
            value = [int(p) for p in value.lower().split("x")]
        except ValueError:
            raise ValueError(f"spec: {what} = {value!r} is not a shape such as 64, "
                             f"16x16 or 6x8x8") from None
    elif isinstance(value, int):
        value = [value]
    grid, _, _ = check_grid(tuple(value), what)
    return grid


_GROUP_KEYS = frozenset({"families", "mixes_of", "orders", "shapes", "layouts", "levels",
                         "modes", "boundaries", "tol", "name"})


def _read_spec(path):
    try:
        import tomllib
    except ImportError:                     # Python 3.10
        import tomli as tomllib

    name = check_path_arg(path, "spec")
    try:
        raw = read_regular_file(name, MAX_SPEC_BYTES, "spec")
    except OSError as exc:
        raise ValueError(f"spec {name!r} cannot be read ({exc})") from None
    try:
        spec = tomllib.loads(raw.decode("utf-8"))
    except UnicodeDecodeError:
        raise ValueError(f"spec {name!r} is not UTF-8 text (a TOML file)") from None
    except tomllib.TOMLDecodeError as exc:
        raise ValueError(f"spec {name!r} is not valid TOML ({exc})") from None
    groups = spec.get("group")
    if groups is None and spec.get("brdf_table"):
        return name, []            # BRDF tables only (built by the relighting application)
    if not isinstance(groups, list) or not groups or not all(isinstance(g, dict)
                                                             for g in groups):
        raise ValueError(f"spec {name!r} has no [[group]] (or [[brdf_table]]) tables")
    return name, groups


def read_spec_document(path) -> dict:
    """The whole parsed TOML of a spec (checked as :func:`load_spec` checks it): the
    ``[[brdf_table]]`` groups are read from it by ``wavetensor.relight.dynamic``."""
    try:
        import tomllib
    except ImportError:                     # Python 3.10
        import tomli as tomllib

    _read_spec(path)
    return tomllib.loads(read_regular_file(check_path_arg(path, "spec"), MAX_SPEC_BYTES,
                                           "spec").decode("utf-8"))


def _orders(g, where):
    orders = _as_list(g.get("orders", 3), f"{where} orders")
    for d in orders:
        if isinstance(d, bool) or not isinstance(d, int) or d not in SPEC_ORDERS:
            raise ValueError(f"spec: {where} orders = {g.get('orders')!r}: each order must be "
                             f"2, 3 or 4 (the number of factors), got {d!r}")
    return orders


def _group_lists(g, where):
    """The checked lists of one group, with its family lists still unexpanded:
    ``(fam_source, shapes, layouts, modes, levels, boundaries, tol)``; ``fam_source`` is
    ``("families", lists)`` or ``("mixes_of", names, orders)``."""
    unknown = sorted(set(g) - _GROUP_KEYS)
    if unknown:
        raise ValueError(f"spec: {where} has unknown keys {unknown}; allowed: "
                         f"{sorted(_GROUP_KEYS)}")
    if ("families" in g) == ("mixes_of" in g):
        raise ValueError(f"spec: {where} needs exactly one of 'families' or 'mixes_of'")
    if "families" in g:
        fam_lists = [_as_list(fs, f"{where} families")
                     for fs in _as_list(g["families"], f"{where} families")]
        for fs in fam_lists:
            if not 2 <= len(fs) <= 4:
                raise ValueError(f"spec: {where}: {len(fs)} families in {fs!r}; orders 2..4 "
                                 f"are built")
        source = ("families", fam_lists)
    else:
        source = ("mixes_of", _as_list(g["mixes_of"], f"{where} mixes_of"), _orders(g, where))
    if "orders" in g and "families" in g:
        raise ValueError(f"spec: {where}: 'orders' applies to 'mixes_of' only (the "
                         f"'families' lists give their own orders)")
    shapes = [_shape(s, f"{where} shapes") for s in _as_list(g.get("shapes"), "shapes")
              if s is not None] if "shapes" in g else None
    if not shapes:
        raise ValueError(f"spec: {where} needs 'shapes', e.g. shapes = [\"16x16\"]")
    layouts = _as_list(g.get("layouts", "nonstandard"), f"{where} layouts")
    for lay in layouts:
        if not isinstance(lay, str) or lay not in LAYOUTS:
            raise ValueError(f"spec: {where} layout {lay!r}; use one of {LAYOUTS}")
    modes = _as_list(g.get("modes", "discrete"), f"{where} modes")
    for m in modes:
        if m not in ("discrete", "continuous"):
            raise ValueError(f"spec: {where} mode {m!r}; use 'discrete' or 'continuous'")
    boundaries = _as_list(g.get("boundaries", "periodic"), f"{where} boundaries")
    for b in boundaries:
        if b not in ("periodic", "interval"):
            raise ValueError(f"spec: {where} boundary {b!r}; use 'periodic' or 'interval'")
    tol = g.get("tol", DEFAULT_TOL)
    if isinstance(tol, bool) or not isinstance(tol, (int, float)) \
            or not (tol >= 0 and math.isfinite(tol)):
        raise ValueError(f"spec: {where} tol = {tol!r} must be a finite number >= 0")
    levels = _as_list(g.get("levels", "full"), f"{where} levels")
    for lev in levels:
        if lev != "full" and (isinstance(lev, bool) or not isinstance(lev, int)):
            raise ValueError(f"spec: {where} levels = {lev!r}; use \"full\" or integers")
    return source, shapes, layouts, modes, levels, boundaries, float(tol)


def _group_count(lists):
    """Entries a group names (an upper bound: duplicates are not yet removed), by arithmetic."""
    source, shapes, layouts, modes, levels, boundaries, _ = lists
    if source[0] == "families":
        nfam = len(source[1])
    else:
        nfam = sum(len(source[1]) ** d for d in source[2])
    per_shape = sum(1 if len(grid) == 1 else len(layouts) for grid in shapes)
    return nfam * per_shape * len(modes) * len(levels) * len(boundaries)


def _check_limit(name, counts, max_entries):
    total = sum(counts)
    if max_entries is not None and total > max_entries:
        worst = max(range(len(counts)), key=counts.__getitem__)
        raise ValueError(f"spec {name!r} names {total:,} entries (group {worst + 1}: "
                         f"{counts[worst]:,}), above the limit of {max_entries:,}; split it "
                         f"into smaller specs or raise the limit (--max-entries N, "
                         f"max_entries=N)")
    return total


def count_spec(path, max_entries=MAX_SPEC_ENTRIES) -> int:
    """How many entries a spec names, counted from the sizes of its lists (nothing expanded).

    An upper bound on ``len(load_spec(path))``: entries that two groups share, or levels
    given both as ``"full"`` and as the same integer, are counted twice.  Every list is
    checked as :func:`load_spec` checks it.

    Raises
    ------
    ValueError
        An unreadable or invalid spec, or one naming more than ``max_entries`` (None: no
        limit).
    """
    name, groups = _read_spec(path)
    counts = [_group_count(_group_lists(g, f"group {i + 1}")) for i, g in enumerate(groups)]
    return _check_limit(name, counts, max_entries)


def load_spec(path, max_entries=MAX_SPEC_ENTRIES) -> list[dict]:
    """The entries a TOML spec file names, as a list of parameter dicts.

    Each ``[[group]]`` table names families (``families = [["haar", "db3", "db3"], …]``,
    or ``mixes_of = [...]`` with ``orders = [3]`` for every ordered mix; orders are 2, 3
    or 4), ``shapes`` (``"16x16"``, ``"6x8x8"``, ``64``), and optionally ``layouts``
    (default nonstandard), ``levels`` (``"full"`` or integers), ``modes`` (default
    discrete), ``boundaries`` (``"periodic"``) and ``tol``.  Every combination of the lists
    is one entry.  The spec must be a regular file of at most :data:`MAX_SPEC_BYTES`; the
    entries are counted (:func:`count_spec`) before any is expanded.

    Parameters
    ----------
    path : path-like
        The spec file.
    max_entries : int or None
        Refuse a spec naming more entries (counted before duplicates are removed);
        default :data:`MAX_SPEC_ENTRIES`, None for no limit.

    Returns
    -------
    list of dict
        :func:`wavetensor._cache.entry_params` dicts, without duplicates, in file order.
    """
    from wavetensor import _cache

    name, groups = _read_spec(path)
    lists = [_group_lists(g, f"group {i + 1}") for i, g in enumerate(groups)]
    _check_limit(name, [_group_count(li) for li in lists], max_entries)
    out, seen = [], set()
    for gi, (source, shapes, layouts, modes, levels, boundaries, tol) in enumerate(lists):
        where = f"group {gi + 1}"
        if source[0] == "families":
            fam_lists = [tuple(canonical(f) for f in fs) for fs in source[1]]
        else:
            names = [canonical(f) for f in source[1]]
            fam_lists = [fs for d in source[2] for fs in itertools.product(names, repeat=d)]
        for fs, grid, lay, mode, lev, bnd in itertools.product(fam_lists, shapes, layouts,
                                                              modes, levels, boundaries):
            J = grid[-1].bit_length() - 1
            lv = J if lev == "full" else check_levels(lev, J, f"spec: {where} levels")
            if len(grid) == 1 and lay != layouts[0]:
                continue                       # the layout of a 1-D grid is irrelevant
            if bnd == "interval" and mode == "continuous":
                raise ValueError(f"spec: {where}: continuous mode has no interval bases")
            params = _cache.entry_params(fs, grid, lay, lv, mode, tol, boundary=bnd)
            key = _cache.entry_name(params)
            if key not in seen:
                seen.add(key)
                out.append(params)
    return out


# ---------------------------------------------------------------------------------------
# Planning and building
# ---------------------------------------------------------------------------------------
def _estimate(params):
    grid = params["shape"]
    est = estimate_build(tuple(params["families"]), len(grid) if len(grid) < 3 else 2,
                         grid[-1], params["levels"], params["layout"], params["mode"])
    return {"est_bytes": est["entries"] * _FILE_BYTES_PER_ENTRY + 4096,
            "est_seconds": est["entries"] * _SECONDS_PER_ENTRY
            + est["branches"] * _SECONDS_PER_BRANCH, "est_memory": est["bytes"]}


def _present(folder, params, listed):
    """Whether a valid copy of the entry is in ``folder``: its SHA-256 matches the manifest
    (every later load checks it fully anyway), or, if the manifest does not list it, it
    passes a full cache load."""
    from wavetensor import _cache

    name = _cache.entry_name(params)
    path = Path(folder) / name
    if not path.is_file():
        return False
    entry = listed.get(name)
    try:
        if entry is not None:
            return entry.get("sha256") == _cache._sha256(path) and entry.get("params") == params
        _cache.load_file(path, params)
    except Exception:  # noqa: BLE001 - anything unusable is rebuilt
        return False
    return True


def plan_database(entries, folder) -> list[dict]:
    """One row per entry: ``params``, ``file``, ``present`` (valid copy in ``folder``: it is
    skipped) and the estimates ``est_bytes`` (file), ``est_seconds`` and ``est_memory``.

    Parameters
    ----------
    entries : list of dict
        From :func:`load_spec`.
    folder : path-like
        The database folder.

    Returns
    -------
    list of dict
    """
    from wavetensor import _cache

    listed, _ = manifest_rows(folder)
    rows = []
    for params in entries:
        rows.append({"params": params, "file": _cache.entry_name(params),
                     "present": _present(folder, params, listed), **_estimate(params)})
    return rows


def build_entry_bytes(params, compress=True):
    """Build one entry from scratch; return ``(file bytes, manifest row)`` (runs on workers).

    Parameters
    ----------
    params : dict
        Entry parameters.
    compress : bool
        Deflate the members (databases) or store them (user cache layout).

    Returns
    -------
    bytes, dict
    """
    from wavetensor import _cache
    from wavetensor._engine import check_build_budget
    from wavetensor._ext import _binding_ext

    fams, grid = tuple(params["families"]), tuple(params["shape"])
    n, levels = grid[-1], params["levels"]
    check_build_budget(fams, len(grid) if len(grid) < 3 else 2, n, levels, params["layout"],
                       params["mode"])
    t0 = time.perf_counter()
    table, combos, starts, _ = _cache.build_table(fams, grid, n, levels, params["layout"],
                                                  params["mode"], params["tol"], cache=False,
                                                  boundary=_cache.entry_boundary(params))
    name = _cache.entry_name(params)
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / name
        _cache.write_file(path, table, params, n, levels, compress=compress, combos=combos,
                          starts=starts)
        data = path.read_bytes()
    nnz = (6 if len(grid) == 3 else 1) * _binding_ext.count_entries(
        len(fams), table.J, *table.store(), *combos.arrays())
    row = {"file": name, "params": params, "sha256": hashlib.sha256(data).hexdigest(),
           "bytes": len(data), "branches": len(table.items), "nnz": int(nnz)}
    return data, row, time.perf_counter() - t0


def _client(scheduler, workers):
    try:
        from dask.distributed import Client, LocalCluster
    except ImportError:
        raise ValueError("building on Dask needs dask.distributed: pip install "
                         "'wavetensor[dist]' (or build serially with workers=0 / --serial)") \
            from None
    if scheduler:
        return Client(scheduler, timeout="30s"), None
    cluster = LocalCluster(n_workers=workers, threads_per_worker=1, processes=True,
                           dashboard_address=":0")
    return Client(cluster), cluster


def _sweep_leftovers(folder, user_cache):
    """Delete the temporary files killed builds left in ``folder`` (under its build lock).

    Manifest temporaries are only written by builds, so all of them are stale.  Entry
    temporaries are too, except in the user cache, where ``binding_tensor`` writes entries
    under per-entry locks: there only those older than the cache's stale age go.
    Returns the deleted paths.
    """
    from wavetensor import _cache

    removed, now = [], time.time()
    for tmp in sorted(folder.glob(f".*{TMP_SUFFIX}")):
        if not (tmp.name.startswith(f".{MANIFEST}.") or ".npz." in tmp.name):
            continue
        try:
            if (user_cache and tmp.name.startswith(".") and ".npz." in tmp.name
                    and now - tmp.stat().st_mtime <= _cache.STALE_TMP_SECONDS):
                continue
            tmp.unlink()
            removed.append(str(tmp))
        except OSError:
            pass
    return removed


def _busy(folder):
    return ValueError(f"another build is writing to {str(folder)!r} (it holds {BUILD_LOCK}); "
                      f"wait for it to finish or build into another folder")


@contextlib.contextmanager
def _build_lock(folder):
    """Hold ``folder/.build.lock`` (refusing, not waiting, when another build holds it); the
    lock file is removed at the end, so a finished database holds no stray file."""
    path = folder / BUILD_LOCK
    try:
        import fcntl
    except ImportError:                                   # Windows: filelock, file kept
        import filelock

        lock = filelock.FileLock(str(path), timeout=0)
        try:
            lock.acquire()
        except filelock.Timeout:
            raise _busy(folder) from None
        try:
            yield
        finally:
            lock.release()
        return
    for _ in range(3):
        fd = os.open(path, os.O_RDWR | os.O_CREAT, 0o666)
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError:
            os.close(fd)
            raise _busy(folder) from None
        try:
            same = os.fstat(fd).st_ino == os.stat(path).st_ino
        except FileNotFoundError:
            same = False
        if same:                 # not a file a finishing build has just unlinked
            break
        os.close(fd)
    else:
        raise _busy(folder)
    try:
        yield
    finally:
        with contextlib.suppress(OSError):
            os.unlink(path)
        os.close(fd)


def _check_budgets(todo):
    """Refuse, before anything is built, a spec with an entry above the memory budget."""
    from wavetensor._config import MemoryBudgetError, get_memory_budget

    budget = get_memory_budget()
    over = [r for r in todo if r["est_memory"] > budget]
    if over:
        r = over[0]
        raise MemoryBudgetError(
            f"{len(over)} spec entr{'ies' if len(over) > 1 else 'y'} would exceed the memory "
            f"budget of {budget / 2**30:.2f} GiB (first: {r['file']}, about "
            f"{r['est_memory'] / 2**30:.1f} GiB); nothing was built: remove "
            f"{'them' if len(over) > 1 else 'it'} from the spec or raise the budget with "
            f"WAVETENSOR_MEMORY_BUDGET")


def build_database(entries, folder, *, scheduler=None, workers=2, dry_run=False,
                   compress=True, progress=None, generator="wavetensor build --spec",
                   user_cache=False):
    """Build every entry not already present and valid in ``folder``; update its manifest.

    The build is resumable: the manifest is rewritten atomically as entries land (at least
    every :data:`MANIFEST_EVERY_SECONDS`, and when the build ends, fails or is interrupted),
    so the folder always holds a consistent database of what is built, and a rerun builds
    only the rest.  The build holds the folder's lock (:data:`BUILD_LOCK`; a second build of
    the same folder is refused) and first deletes the temporary files killed builds left.
    Entries whose memory estimate exceeds the budget are refused before anything is built.

    Parameters
    ----------
    entries : list of dict
        From :func:`load_spec`.
    folder : path-like
        The database folder (created if needed).
    scheduler : str, optional
        Address of an existing Dask scheduler; default a local cluster of ``workers``.
    workers : int
        Local-cluster workers; ``0`` builds serially in this process.
    dry_run : bool
        Only plan: nothing is built or written.
    compress : bool
        Deflate the entries (default, as the shipped database).
    progress : callable, optional
        ``progress(done, total, row)`` after each entry is stored.
    generator : str
        Recorded in the manifest.
    user_cache : bool
        ``folder`` is the user cache (where other processes may be writing entries).

    Returns
    -------
    dict
        ``folder``, ``plan`` (rows of :func:`plan_database`), ``built``, ``skipped``,
        ``seconds``, ``bytes`` (of the whole database), ``manifest`` (its path) and
        ``swept`` (leftover temporary files deleted).
    """
    folder = Path(check_path_arg(folder, "out"))
    t0 = time.perf_counter()
    mpath = folder / MANIFEST
    if os.path.lexists(mpath):
        # refuse before anything is built: a build must not replace a FIFO or a device
        try:
            _load_manifest(folder)
        except ManifestFileError as exc:
            raise ValueError(f"{str(exc).removesuffix('; give a regular file')}; remove it "
                             f"(the build writes a new one) or build into another "
                             f"folder") from None
        except ManifestError:
            pass                       # malformed: rewritten below, with a warning
    plan = plan_database(entries, folder)
    todo = [r for r in plan if not r["present"]]
    result = {"folder": str(folder), "plan": plan, "built": 0,
              "skipped": len(plan) - len(todo), "dry_run": bool(dry_run), "swept": []}
    if dry_run:
        result.update(seconds=time.perf_counter() - t0, bytes=None, manifest=None)
        return result
    _check_budgets(todo)
    folder.mkdir(parents=True, exist_ok=True)
    with _build_lock(folder):
        result["swept"] = _sweep_leftovers(folder, user_cache)
        listed, problem = manifest_rows(folder)
        if problem is not None and os.path.lexists(mpath):
            from wavetensor._cache import CacheWarning

            warnings.warn(f"{problem}; it is rewritten from the valid entries in the folder",
                          CacheWarning, stacklevel=3)
        rows = {name: e for name, e in listed.items() if (folder / name).is_file()}
        for r in plan:                  # present entries absent from the manifest: list them
            if r["present"] and r["file"] not in rows:
                rows[r["file"]] = _row_of(folder / r["file"], r["params"])
        dirty = problem is not None or len(rows) != len(listed)
        last = time.monotonic()

        def store(data, row, done):
            nonlocal last, dirty
            with atomic_write(folder / row["file"], "wb") as fh:
                fh.write(data)
            rows[row["file"]] = row
            dirty = True
            if time.monotonic() - last >= MANIFEST_EVERY_SECONDS:
                write_manifest(folder, list(rows.values()), generator)
                last, dirty = time.monotonic(), False
            result["built"] = done
            if progress is not None:
                progress(done, len(todo), row)

        try:
            _run_builds(todo, compress, scheduler, workers, store)
        except BaseException as exc:
            if dirty:
                write_manifest(folder, list(rows.values()), generator)
            if isinstance(exc, Exception) and result["built"]:
                note = (f"{result['built']} of {len(todo)} entries were built and are listed "
                        f"in {MANIFEST}: rerun to resume")
                try:
                    wrapped = type(exc)(f"{exc} ({note})")
                except Exception:  # noqa: BLE001 - an exception type that takes other args
                    raise exc from None
                raise wrapped from exc
            raise
        if dirty or not mpath.is_file():
            write_manifest(folder, list(rows.values()), generator)
    result.update(seconds=time.perf_counter() - t0, manifest=str(mpath),
                  bytes=sum(int(e.get("bytes", 0)) for e in rows.values()))
    return result


def _run_builds(todo, compress, scheduler, workers, store):
    if todo and (workers == 0 and not scheduler):
        for i, r in enumerate(todo, 1):
            data, row, _ = build_entry_bytes(r["params"], compress)
            store(data, row, i)
    elif todo:
        from dask.distributed import as_completed

        client, cluster = _client(scheduler, workers)
        try:
            futures = [client.submit(build_entry_bytes, r["params"], compress, pure=False,
                                     key=f"wavetensor-{r['file']}") for r in todo]
            for i, fut in enumerate(as_completed(futures), 1):
                data, row, _ = fut.result()
                store(data, row, i)
        finally:
            client.close()
            if cluster is not None:
                cluster.close()


def _row_of(path, params):
    """Manifest row of an existing valid file."""
    from wavetensor import _cache
    from wavetensor._ext import _binding_ext

    table, combos, _, _ = _cache.load_file(path, params)
    grid = params["shape"]
    nnz = (6 if len(grid) == 3 else 1) * _binding_ext.count_entries(
        len(params["families"]), table.J, *table.store(), *combos.arrays())
    data = Path(path).read_bytes()
    return {"file": Path(path).name, "params": params,
            "sha256": hashlib.sha256(data).hexdigest(), "bytes": len(data),
            "branches": len(table.items), "nnz": int(nnz)}



def build_from_spec(spec, folder=None, *, scheduler=None, workers=2, dry_run=False,
                    progress=None, max_entries=MAX_SPEC_ENTRIES, cache_dir=None):
    """:func:`load_spec` then :func:`build_database` (the ``wavetensor build --spec`` job).

    Parameters
    ----------
    spec : path-like
        The TOML spec file.
    folder : path-like, optional
        The database folder; default the user cache (``cache_dir``, or
        ``$WAVETENSOR_CACHE`` / the platform cache; entries stored uncompressed there,
        deflated in any other folder).
    scheduler, workers, dry_run
        See :func:`build_database`.
    progress : callable, optional
        ``progress(done, total, row)``: called once with ``(0, count, None)`` as soon as
        the spec's entries are counted (before the plan), then after each stored entry.
    max_entries : int or None
        See :func:`load_spec`.
    cache_dir : path-like, optional
        The user cache folder when ``folder`` is None.

    Returns
    -------
    dict
        As :func:`build_database`, plus ``spec`` and ``entries`` (how many it names).
    """
    from wavetensor import _cache

    if folder is not None and cache_dir is not None:
        raise ValueError("give the database folder (out) or the user cache (cache_dir), "
                         "not both")
    if isinstance(workers, bool) or not isinstance(workers, int) or workers < 0:
        raise ValueError(f"workers = {workers!r} must be an integer >= 0 (0 builds serially)")
    if scheduler is not None and (not isinstance(scheduler, str) or not scheduler.strip()):
        raise ValueError(f"scheduler = {scheduler!r} is not a Dask scheduler address; give "
                         f"one such as tcp://host:8786, or None for a local cluster")
    if progress is not None:
        progress(0, count_spec(spec, max_entries), None)
    entries = load_spec(spec, max_entries)
    target = _cache._user_dir(cache_dir) if folder is None else Path(check_path_arg(folder,
                                                                                   "out"))
    if target.exists() and not target.is_dir():
        raise ValueError(f"out = {os.fspath(target)!r} is a file; give a folder")
    result = build_database(entries, target, scheduler=scheduler, workers=workers,
                            dry_run=dry_run, compress=folder is not None, progress=progress,
                            generator=f"wavetensor build --spec {Path(spec).name}",
                            user_cache=folder is None)
    result.update(spec=str(spec), entries=len(entries))
    return result
