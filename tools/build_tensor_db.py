#!/usr/bin/env python
"""Regenerate the shipped tensor database ``tensors/`` and its ``manifest.json``.

The database holds common factor triples at small sizes (SPEC §5), each entry built from
scratch (no cache involved) and written deflated with fixed zip timestamps, so that the
same engine always produces byte-identical files:

* families: haar³, db2³, db3³, (haar, db3, db3), (haar, coif5, sym5);
* grids: 1-D 64 and 256; 2-D nonstandard 8×8, 16×16, 32×32; cube map 6×8×8;
* discrete mode, full depth, the default tolerance;
* on the interval (``boundary="interval"``, SPEC §2.1): the relighting's and the demo's
  triples (haar, db3, x) for x in db3, haar, coif5, sym5 on the 6×32×32 cube map (the
  default ``wavetensor relight`` / demo size), db3³ and (haar, db3, db3) on 6×8×8, 16×16
  and 6×16×16.  Interval branches are tabulated explicitly (no sliding), so these files
  are 2-4× their periodic counterparts.

Files that are no longer listed are deleted.  Bump ``wavetensor._cache.SCHEMA_VERSION``
when the engine's output or the file layout changes, then rerun this script.

Run:  python tools/build_tensor_db.py            # rewrite tensors/
      python tools/build_tensor_db.py --check    # exit 1 if tensors/ differs from a rebuild
"""
from __future__ import annotations

import argparse
import hashlib
import json
import os
import sys
import tempfile
import time

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
sys.path.insert(0, ROOT)

import wavetensor as wt  # noqa: E402
from wavetensor import _cache  # noqa: E402
from wavetensor._engine import DEFAULT_TOL  # noqa: E402
from wavetensor._ext import _binding_ext  # noqa: E402
from wavetensor._validation import check_grid  # noqa: E402

DB = os.path.join(ROOT, "tensors")
FAMILIES = [("haar", "haar", "haar"), ("db2", "db2", "db2"), ("db3", "db3", "db3"),
            ("haar", "db3", "db3"), ("haar", "coif5", "sym5")]
SHAPES = [(64,), (256,), (8, 8), (16, 16), (32, 32), (6, 8, 8)]
INTERVAL = ([(("haar", "db3", x), (6, 32, 32)) for x in ("db3", "haar", "coif5", "sym5")]
            + [(f, s) for s in ((6, 8, 8), (16, 16), (6, 16, 16))
               for f in (("haar", "db3", "db3"), ("db3", "db3", "db3"))])
LIMIT_BYTES = 20 * 2**20


def entries():
    for shape in SHAPES:
        for fams in FAMILIES:
            yield fams, shape, "nonstandard", None, "discrete", DEFAULT_TOL, "periodic"
    for fams, shape in INTERVAL:
        yield fams, shape, "nonstandard", None, "discrete", DEFAULT_TOL, "interval"


def build_entry(folder, fams, shape, layout, levels, mode, tol, boundary="periodic"):
    grid, n, J = check_grid(shape)
    levels = J if levels is None else levels
    table, combos, starts, _ = _cache.build_table(fams, grid, n, levels, layout, mode, tol,
                                                  cache=False, boundary=boundary)
    params = _cache.entry_params(fams, grid, layout, levels, mode, tol, boundary=boundary)
    name = _cache.entry_name(params)
    path = os.path.join(folder, name)
    _cache.write_file(path, table, params, n, levels, compress=True, combos=combos,
                      starts=starts)
    nnz = (6 if len(grid) == 3 else 1) * _binding_ext.count_entries(
        len(fams), table.J, *table.store(), *combos.arrays())
    with open(path, "rb") as fh:
        sha = hashlib.sha256(fh.read()).hexdigest()
    return {"file": name, "params": params, "sha256": sha, "bytes": os.path.getsize(path),
            "branches": len(table.items), "nnz": int(nnz)}


def build(folder):
    os.makedirs(folder, exist_ok=True)
    rows = []
    t0 = time.perf_counter()
    for spec in entries():
        rows.append(build_entry(folder, *spec))
        r = rows[-1]
        print(f"{r['bytes'] / 1024:8.1f} KiB  {r['branches']:5d} branches  {r['file']}")
    keep = {r["file"] for r in rows}
    for name in sorted(os.listdir(folder)):
        if name.endswith(".npz") and name not in keep:
            os.unlink(os.path.join(folder, name))
            print(f"removed stale {name}")
    manifest = {"schema": _cache.SCHEMA_VERSION, "package_version": wt.__version__,
                "generator": "tools/build_tensor_db.py", "entries": rows}
    with open(os.path.join(folder, _cache.MANIFEST), "w", encoding="utf-8") as fh:
        json.dump(manifest, fh, indent=1, sort_keys=True)
        fh.write("\n")
    total = sum(r["bytes"] for r in rows)
    print(f"{len(rows)} entries, {total / 2**20:.2f} MiB, {time.perf_counter() - t0:.1f} s")
    if total > LIMIT_BYTES:
        raise SystemExit(f"database is {total / 2**20:.1f} MiB, above the "
                         f"{LIMIT_BYTES / 2**20:.0f} MiB limit")
    return manifest


def check():
    """Rebuild into a temporary folder and compare with tensors/ byte for byte."""
    with open(os.path.join(DB, _cache.MANIFEST), encoding="utf-8") as fh:
        shipped = {e["file"]: e["sha256"] for e in json.load(fh)["entries"]}
    with tempfile.TemporaryDirectory() as tmp:
        fresh = {e["file"]: e["sha256"] for e in build(tmp)["entries"]}
    if fresh != shipped:
        diff = sorted(set(fresh.items()) ^ set(shipped.items()))
        print(f"tensors/ is stale: {len(diff)} differing entries; rerun "
              f"tools/build_tensor_db.py", file=sys.stderr)
        return 1
    print("tensors/ matches a fresh build")
    return 0


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--check", action="store_true", help="compare tensors/ with a rebuild")
    args = ap.parse_args(argv)
    if args.check:
        return check()
    build(DB)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
