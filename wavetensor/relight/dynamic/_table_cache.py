"""BRDF tables as cache entries (docs/design.md §6, docs/cache.md).

An entry is one ``.npz`` file named by its key's SHA-256: the key (BRDF parameters, the
transport basis with its :func:`~wavetensor._interval.basis_fingerprint`, n, the direction
grid, the budget, :data:`~._table.TABLE_VERSION`) stored inside as JSON, and the SHA-256 of the
arrays.  Loading checks both; a file that fails is not served (a ``CacheWarning`` says so and the
table is rebuilt and rewritten).  Files are written atomically (a temporary file renamed into
place).  Where they are looked up, in order: the user cache's ``brdf-tables/`` folder, the
``brdf-tables/`` folder of each database of ``$WAVETENSOR_DATABASES`` (what ``wavetensor build
--spec --out DIR`` writes), then the tables shipped with the package
(``wavetensor/relight/data/tables/``).
"""
from __future__ import annotations

import hashlib
import io
import json
import os
import warnings
from pathlib import Path

import numpy as np

from wavetensor._atomic import atomic_write
from wavetensor._cache import CacheWarning, cache_dir
from wavetensor.relight.dynamic._table import BRDFTable, build_table, table_params

__all__ = ["table_key", "table_name", "load_or_build_table", "save_table", "load_table",
           "shipped_tables_dir", "user_tables_dir"]

_MAX_TABLE_BYTES = 1 << 31


def user_tables_dir(cache=None) -> Path:
    return Path(cache if cache is not None else cache_dir()) / "brdf-tables"


def shipped_tables_dir() -> Path:
    return Path(__file__).resolve().parent.parent / "data" / "tables"


def table_key(brdf, family, n, resolution, budget, boundary, levels=None,
              layout="nonstandard"):
    """The key of a table, as :meth:`BRDFTable.key` would give it, without building it."""
    from wavetensor._families import canonical
    from wavetensor._interval import basis_fingerprint, check_boundary
    from wavetensor.relight.dynamic._table import TABLE_VERSION

    params = table_params(brdf)
    family = canonical(family)
    boundary = "periodic" if family == "haar" else check_boundary(boundary)
    resolution = 0 if params["model"] == "lambert" else int(resolution)
    budget = None if budget is None or budget >= 6 * n * n else int(budget)
    return {"kind": "brdf-table", "version": TABLE_VERSION, "brdf": params, "family": family,
            "boundary": boundary, "n": int(n), "resolution": resolution, "budget": budget,
            "levels": levels, "layout": layout,
            "basis": basis_fingerprint([family], boundary, int(n))}


def _key_json(key):
    return json.dumps(key, sort_keys=True, separators=(",", ":"))


def table_name(key):
    """``brdf-<model>-<family>-<boundary>-6x<n>x<n>-m<resolution>-b<budget>-<sha12>.npz``."""
    digest = hashlib.sha256(_key_json(key).encode()).hexdigest()[:12]
    b = "all" if key["budget"] is None else key["budget"]
    return (f"brdf-{key['brdf']['model']}-{key['family']}-{key['boundary']}-6x{key['n']}x"
            f"{key['n']}-m{key['resolution']}-b{b}-{digest}.npz")


def _digest(arrays):
    h = hashlib.sha256()
    for name in ("axes", "indices", "values"):
        a = np.ascontiguousarray(arrays[name])
        h.update(name.encode() + b"\0" + str(a.dtype).encode() + str(a.shape).encode())
        h.update(a.tobytes())
    return h.hexdigest()


def save_table(table, folder):
    """Write ``table`` into ``folder`` atomically; returns the path."""
    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    key = table.key()
    arrays = {"axes": table.axes, "indices": table.indices, "values": table.values}
    buf = io.BytesIO()
    np.savez_compressed(buf, key=np.array(_key_json(key)), sha256=np.array(_digest(arrays)),
                        build_s=np.array(table.build_s), **arrays)
    path = folder / table_name(key)
    with atomic_write(path) as fh:
        fh.write(buf.getvalue())
    return path


def load_table(path, key):
    """The table stored at ``path`` if it holds ``key`` and its arrays match their SHA-256;
    raises ValueError (naming what failed) otherwise."""
    path = Path(path)
    size = os.stat(path).st_size
    if size > _MAX_TABLE_BYTES:
        raise ValueError(f"{path}: {size} bytes, more than any table")
    try:
        with np.load(path, allow_pickle=False) as z:
            stored_key = json.loads(str(z["key"]))
            arrays = {k: z[k] for k in ("axes", "indices", "values")}
            digest = str(z["sha256"])
            build_s = float(z["build_s"])
    except (OSError, ValueError, KeyError, json.JSONDecodeError) as exc:
        raise ValueError(f"{path}: not a readable table ({exc})") from None
    if stored_key != json.loads(_key_json(key)):
        raise ValueError(f"{path}: holds another table (its key differs)")
    if _digest(arrays) != digest:
        raise ValueError(f"{path}: its arrays do not match their SHA-256 (damaged or edited)")
    Q, B = arrays["indices"].shape
    N = 6 * key["n"] ** 2
    if (arrays["values"].shape != (Q, B, 3) or arrays["axes"].shape != (Q, 3)
            or arrays["indices"].dtype != np.int32 or arrays["values"].dtype != np.float64
            or (Q and (arrays["indices"].min() < 0 or arrays["indices"].max() >= N))
            or not np.all(np.isfinite(arrays["values"]))):
        raise ValueError(f"{path}: inconsistent arrays")
    return BRDFTable(dict(key["brdf"]), key["family"], key["boundary"], key["n"],
                     key["resolution"], key["budget"], key["levels"], key["layout"],
                     arrays["axes"], arrays["indices"], arrays["values"], build_s)


def load_or_build_table(brdf, family, n, resolution, budget, boundary, levels=None,
                        layout="nonstandard", cache=True, cache_dir=None, progress=True,
                        first=None):
    """The table from the user cache or the shipped tables, else built (and cached).

    first : path-like, optional
        A folder searched before all others (a store's own ``brdf-tables/``).

    Returns
    -------
    (BRDFTable, str)
        The table and where it came from: ``"user cache"``, ``"database"`` (a folder of
        ``$WAVETENSOR_DATABASES``, e.g. one ``wavetensor build --spec --out`` wrote),
        ``"shipped"`` or ``"built"``.
    """
    key = table_key(brdf, family, n, resolution, budget, boundary, levels, layout)
    name = table_name(key)
    user = user_tables_dir(cache_dir)
    if cache:
        from wavetensor._database import database_dirs

        places = [] if first is None else [("store", Path(first))]
        places.append(("user cache", user))
        places += [("database", Path(d) / "brdf-tables") for d in database_dirs()]
        places.append(("shipped", shipped_tables_dir()))
        for where, folder in places:
            path = folder / name
            if path.is_file():
                try:
                    return load_table(path, key), where
                except ValueError as exc:
                    warnings.warn(f"BRDF table not used: {exc}; rebuilding it",
                                  CacheWarning, stacklevel=2)
    table = build_table(brdf, family, n, resolution, budget, key["boundary"], levels, layout,
                        progress=progress)
    if cache:
        save_table(table, user)
    return table, "built"
