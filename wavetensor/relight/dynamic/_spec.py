"""``[[brdf_table]]`` groups of a build spec (``wavetensor build --spec``; docs/cache.md).

Each group names lists whose every combination is one table::

    [[brdf_table]]
    brdfs = ["glossy", "lambert"]      # glossy: Phong lobe + diffuse
    exponents = [8, 32, 128]           # glossy only (default [32])
    specular = 0.6                     # glossy (default 0.6); diffuse 0.2; albedo 0.8 (lambert)
    families = ["haar", "db3"]         # the transport basis
    boundaries = ["interval"]          # default ["periodic"]; Haar is the same either way
    n = [32]
    resolutions = [16]                 # side of the grid of mirror directions
    budgets = [128]                    # coefficients per entry; "all" keeps every one
"""
from __future__ import annotations

import itertools
import time

__all__ = ["spec_tables", "build_spec_tables", "MAX_SPEC_TABLES"]

#: A spec naming more tables is refused before any is built.
MAX_SPEC_TABLES = 512

_KEYS = {"brdfs", "exponents", "specular", "diffuse", "albedo", "families", "boundaries", "n",
         "resolutions", "budgets"}


def _list(g, key, default, where):
    v = g.get(key, default)
    v = v if isinstance(v, list) else [v]
    if not v:
        raise ValueError(f"spec: {where} {key} is empty")
    return v


def spec_tables(spec):
    """The tables a parsed spec's ``brdf_table`` groups name: a list of keyword dicts for
    :func:`~._table_cache.load_or_build_table` (without duplicates)."""
    from wavetensor.relight._brdf import make_brdf

    groups = spec.get("brdf_table", [])
    if not isinstance(groups, list) or not all(isinstance(g, dict) for g in groups):
        raise ValueError("spec: brdf_table must be [[brdf_table]] tables")
    out, seen = [], set()
    for gi, g in enumerate(groups):
        where = f"brdf_table {gi + 1}"
        unknown = sorted(set(g) - _KEYS)
        if unknown:
            raise ValueError(f"spec: {where} has unknown keys {unknown}; allowed: "
                             f"{sorted(_KEYS)}")
        brdfs = _list(g, "brdfs", ["glossy"], where)
        exps = _list(g, "exponents", [32.0], where)
        lists = [_list(g, "families", ["haar"], where), _list(g, "boundaries", ["periodic"], where),
                 _list(g, "n", [32], where), _list(g, "resolutions", [16], where),
                 _list(g, "budgets", [128], where)]
        count = len(brdfs) * len(exps) * len(lists[0]) * len(lists[1]) * len(lists[2]) * \
            len(lists[3]) * len(lists[4])
        if count > MAX_SPEC_TABLES:
            raise ValueError(f"spec: {where} names {count} tables, more than "
                             f"{MAX_SPEC_TABLES}; split the spec")
        for name in brdfs:
            if name not in ("glossy", "phong", "lambert"):
                raise ValueError(f"spec: {where} brdf {name!r}: tables are made for "
                                 f"'glossy' (Phong) and 'lambert'")
            for s in (exps if name != "lambert" else [None]):
                if name == "lambert":
                    brdf = make_brdf("lambert", albedo=g.get("albedo", 0.8))
                else:
                    brdf = make_brdf("glossy", exponent=float(s),
                                     specular=g.get("specular", 0.6),
                                     diffuse=g.get("diffuse", 0.2))
                for fam, bnd, n, m, b in itertools.product(*lists):
                    if isinstance(n, bool) or not isinstance(n, int):
                        raise ValueError(f"spec: {where} n = {n!r}: give integers")
                    if b == "all":
                        b = None
                    elif isinstance(b, bool) or not isinstance(b, int) or b < 1:
                        raise ValueError(f"spec: {where} budget {b!r}: a positive integer "
                                         f"or \"all\"")
                    kw = {"brdf": brdf, "family": fam, "n": n,
                          "resolution": m if name != "lambert" else 0, "budget": b,
                          "boundary": bnd}
                    ident = (repr(brdf), fam, bnd if fam != "haar" else "periodic", n,
                             kw["resolution"], b)
                    if ident not in seen:
                        seen.add(ident)
                        out.append(kw)
    return out


def build_spec_tables(spec, folder=None, cache_dir=None, progress=None):
    """Build (or find valid) every table of ``spec``'s groups into ``folder/brdf-tables`` (or
    the user cache).  ``progress(done, total, row)`` after each table.  Returns the rows."""
    from pathlib import Path

    from wavetensor.relight.dynamic._table import build_table
    from wavetensor.relight.dynamic._table_cache import (
        load_table,
        save_table,
        table_key,
        table_name,
        user_tables_dir,
    )

    todo = spec_tables(spec)
    target = user_tables_dir(cache_dir) if folder is None else Path(folder) / "brdf-tables"
    rows = []
    for i, kw in enumerate(todo):
        key = table_key(kw["brdf"], kw["family"], kw["n"], kw["resolution"], kw["budget"],
                        kw["boundary"])
        path = target / table_name(key)
        t0 = time.perf_counter()
        status = "built"
        if path.is_file():
            try:
                load_table(path, key)
                status = "present"
            except ValueError:
                status = "rebuilt"
        if status != "present":
            table = build_table(kw["brdf"], kw["family"], kw["n"], kw["resolution"] or 2,
                                kw["budget"], key["boundary"], progress=False)
            save_table(table, target)
        row = {"file": str(path), "status": status, "bytes": path.stat().st_size,
               "seconds": time.perf_counter() - t0}
        rows.append(row)
        if progress is not None:
            progress(i + 1, len(todo), row)
    return rows
