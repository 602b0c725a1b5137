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
"""
from __future__ import annotations

import hashlib
import itertools
import json
import math
import os
import tempfile
import time
from pathlib import Path

from wavetensor._atomic import atomic_write
from wavetensor._engine import DEFAULT_TOL, estimate_build
from wavetensor._families import canonical
from wavetensor._validation import LAYOUTS, check_grid, check_levels

__all__ = ["DATABASES_ENV", "database_dirs", "load_spec", "plan_database", "build_database",
           "build_from_spec", "build_entry_bytes", "read_manifest", "write_manifest"]

#: Environment variable: read-only databases, separated by ``os.pathsep``.
DATABASES_ENV = "WAVETENSOR_DATABASES"
MANIFEST = "manifest.json"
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

    out = [Path(p).expanduser() for p in (extra or [])]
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


def read_manifest(folder) -> dict | None:
    """A database's manifest as a dict, or None when absent or unreadable."""
    try:
        with open(Path(folder) / MANIFEST, encoding="utf-8") as fh:
            data = json.load(fh)
    except (OSError, ValueError):
        return None
    return data if isinstance(data, dict) else None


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


def load_spec(path) -> list[dict]:
    """The entries a TOML spec file names, as a list of parameter dicts.

    Each ``[[group]]`` table names families (``families = [["haar", "db3", "db3"], …]``,
    or ``mixes_of = [...]`` with ``orders = [3]`` for every ordered mix), ``shapes``
    (``"16x16"``, ``"6x8x8"``, ``64``), and optionally ``layouts`` (default nonstandard),
    ``levels`` (``"full"`` or integers), ``modes`` (default discrete), ``boundaries``
    (``"periodic"``) and ``tol``.  Every combination of the lists is one entry.

    Parameters
    ----------
    path : path-like
        The spec file.

    Returns
    -------
    list of dict
        :func:`wavetensor._cache.entry_params` dicts, without duplicates, in file order.
    """
    try:
        import tomllib
    except ImportError:                     # Python 3.10
        import tomli as tomllib

    from wavetensor import _cache

    try:
        with open(path, "rb") as fh:
            spec = tomllib.load(fh)
    except OSError as exc:
        raise ValueError(f"spec {os.fspath(path)!r} cannot be read ({exc})") from None
    except tomllib.TOMLDecodeError as exc:
        raise ValueError(f"spec {os.fspath(path)!r} is not valid TOML ({exc})") from None
    groups = spec.get("group")
    if not isinstance(groups, list) or not groups:
        raise ValueError(f"spec {os.fspath(path)!r} has no [[group]] tables")
    known = {"families", "mixes_of", "orders", "shapes", "layouts", "levels", "modes",
             "boundaries", "tol", "name"}
    out, seen = [], set()
    for gi, g in enumerate(groups):
        where = f"group {gi + 1}"
        unknown = sorted(set(g) - known)
        if unknown:
            raise ValueError(f"spec: {where} has unknown keys {unknown}; allowed: "
                             f"{sorted(known)}")
        if ("families" in g) == ("mixes_of" in g):
            raise ValueError(f"spec: {where} needs exactly one of 'families' or 'mixes_of'")
        if "families" in g:
            fam_lists = [tuple(canonical(f) for f in _as_list(fs, f"{where} families"))
                         for fs in _as_list(g["families"], f"{where} families")]
        else:
            names = [canonical(f) for f in _as_list(g["mixes_of"], f"{where} mixes_of")]
            orders = _as_list(g.get("orders", 3), f"{where} orders")
            fam_lists = [fs for d in orders for fs in itertools.product(names, repeat=int(d))]
        for fs in fam_lists:
            if not 2 <= len(fs) <= 4:
                raise ValueError(f"spec: {where}: {len(fs)} families; orders 2..4 are built")
        shapes = [_shape(s, f"{where} shapes") for s in _as_list(g.get("shapes"), "shapes")
                  if s is not None] if "shapes" in g else None
        if not shapes:
            raise ValueError(f"spec: {where} needs 'shapes', e.g. shapes = [\"16x16\"]")
        layouts = _as_list(g.get("layouts", "nonstandard"), f"{where} layouts")
        for lay in layouts:
            if lay not in LAYOUTS:
                raise ValueError(f"spec: {where} layout {lay!r}; use one of {LAYOUTS}")
        modes = _as_list(g.get("modes", "discrete"), f"{where} modes")
        for m in modes:
            if m not in ("discrete", "continuous"):
                raise ValueError(f"spec: {where} mode {m!r}; use 'discrete' or 'continuous'")
        boundaries = _as_list(g.get("boundaries", "periodic"), f"{where} boundaries")
        for b in boundaries:
            if b not in ("periodic", "interval"):
                raise ValueError(f"spec: {where} boundary {b!r}; use 'periodic' or 'interval'")
        tol = float(g.get("tol", DEFAULT_TOL))
        if not (tol >= 0 and math.isfinite(tol)):
            raise ValueError(f"spec: {where} tol = {tol} must be a finite number >= 0")
        levels = _as_list(g.get("levels", "full"), f"{where} levels")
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

    manifest = read_manifest(folder) or {}
    listed = {e.get("file"): e for e in manifest.get("entries", []) if isinstance(e, dict)}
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


def build_database(entries, folder, *, scheduler=None, workers=2, dry_run=False,
                   compress=True, progress=None, generator="wavetensor build --spec"):
    """Build every entry not already present and valid in ``folder``; update its manifest.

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

    Returns
    -------
    dict
        ``folder``, ``plan`` (rows of :func:`plan_database`), ``built``, ``skipped``,
        ``seconds``, ``bytes`` (of the whole database) and ``manifest`` (its path).
    """
    folder = Path(folder)
    t0 = time.perf_counter()
    plan = plan_database(entries, folder)
    todo = [r for r in plan if not r["present"]]
    result = {"folder": str(folder), "plan": plan, "built": 0,
              "skipped": len(plan) - len(todo), "dry_run": bool(dry_run)}
    if dry_run:
        result.update(seconds=time.perf_counter() - t0, bytes=None, manifest=None)
        return result
    folder.mkdir(parents=True, exist_ok=True)
    manifest = read_manifest(folder) or {}
    rows = {e["file"]: e for e in manifest.get("entries", [])
            if isinstance(e, dict) and "file" in e and (folder / e["file"]).is_file()}
    for r in plan:                      # present entries absent from the manifest: list them
        if r["present"] and r["file"] not in rows:
            rows[r["file"]] = _row_of(folder / r["file"], r["params"])

    def store(data, row, done):
        with atomic_write(folder / row["file"], "wb") as fh:
            fh.write(data)
        rows[row["file"]] = row
        if progress is not None:
            progress(done, len(todo), row)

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
    result["built"] = len(todo)
    if todo or not (folder / MANIFEST).is_file() or len(rows) != len(manifest.get("entries", [])):
        write_manifest(folder, list(rows.values()), generator)
    result.update(seconds=time.perf_counter() - t0, manifest=str(folder / MANIFEST),
                  bytes=sum(int(e.get("bytes", 0)) for e in rows.values()))
    return result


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
                    progress=None):
    """:func:`load_spec` then :func:`build_database` (the ``wavetensor build --spec`` job).

    Parameters
    ----------
    spec : path-like
        The TOML spec file.
    folder : path-like, optional
        The database folder; default the user cache (entries stored uncompressed there,
        deflated in any other folder).
    scheduler, workers, dry_run, progress
        See :func:`build_database`.

    Returns
    -------
    dict
        As :func:`build_database`, plus ``spec`` and ``entries`` (how many it names).
    """
    from wavetensor import _cache

    entries = load_spec(spec)
    if workers < 0:
        raise ValueError(f"workers = {workers} must be >= 0 (0 builds serially)")
    target = _cache._user_dir(None) if folder is None else Path(folder)
    if target.exists() and not target.is_dir():
        raise ValueError(f"out = {os.fspath(target)!r} is a file; give a folder")
    result = build_database(entries, target, scheduler=scheduler, workers=workers,
                            dry_run=dry_run, compress=folder is not None, progress=progress,
                            generator=f"wavetensor build --spec {Path(spec).name}")
    result.update(spec=str(spec), entries=len(entries))
    return result
