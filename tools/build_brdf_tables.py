"""Generate the BRDF tables shipped with the package (wavetensor/relight/data/tables/).

The default materials of ``wavetensor relight`` / ``demo`` (docs/dynamic.md): glossy
(normalised Phong, s = 32, specular 0.6, diffuse 0.2) and Lambert (albedo 0.8), for the
default bases — Haar, and D6 (db3) on interval faces — at n = 32, the default table
resolution and t_budget = 128.  Each file carries its key and the SHA-256 of its arrays
(checked on load); ``manifest.json`` lists the files' SHA-256.  tests/test_dynamic_tables.py
rebuilds them and compares.

Usage: python tools/build_brdf_tables.py [--check]
"""
from __future__ import annotations

import argparse
import hashlib
import json
import os
import sys

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))

#: (brdf name, parameters, family, boundary, n, budget)
SHIPPED = [("glossy", {"exponent": 32.0, "specular": 0.6, "diffuse": 0.2}, "haar", "periodic"),
           ("glossy", {"exponent": 32.0, "specular": 0.6, "diffuse": 0.2}, "db3", "interval"),
           ("lambert", {"albedo": 0.8}, "haar", "periodic"),
           ("lambert", {"albedo": 0.8}, "db3", "interval")]
N_SIDE, BUDGET = 32, 128


def tables():
    from wavetensor.relight import make_brdf
    from wavetensor.relight.dynamic import DEFAULT_RESOLUTION, build_table

    for name, params, fam, bnd in SHIPPED:
        yield build_table(make_brdf(name, **params), fam, n=N_SIDE,
                          resolution=DEFAULT_RESOLUTION, budget=BUDGET, boundary=bnd,
                          progress=False)


def main(argv=None):
    from wavetensor.relight.dynamic._table_cache import save_table, shipped_tables_dir

    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.parse_args(argv)
    folder = shipped_tables_dir()
    for old in folder.glob("brdf-*.npz"):
        old.unlink()
    files = {}
    for t in tables():
        path = save_table(t, folder)
        files[path.name] = hashlib.sha256(path.read_bytes()).hexdigest()
        print(f"{path.name}: {path.stat().st_size / 2**20:.2f} MiB", file=sys.stderr)
    manifest = {"generator": "tools/build_brdf_tables.py", "files": files}
    with open(folder / "manifest.json", "w") as fh:
        json.dump(manifest, fh, indent=2, sort_keys=True)
        fh.write("\n")


if __name__ == "__main__":
    main()
