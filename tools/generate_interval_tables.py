#!/usr/bin/env python
"""Fix the interval (boundary-adapted) bases once, as the filters are: write the table
``wavetensor/_interval_tables.npz`` and its digests ``wavetensor/_interval_tables.json``.

The construction of ``wavetensor/_interval.py`` leaves no choice to LAPACK (canonical bases,
signs fixed), but its float64 round-off is amplified by the conditioning of the boundary
spaces, which grows with the vanishing moments: run on two BLAS kernels it agrees to ~1e-15
for D4/D6 and only to 1e-7 or worse for the long filters (docs/interval.md).  So the steps
for every family at n = 2, 4, ..., TABLE_MAX_N are computed here once and shipped; the
package reads them (checked against the SHA-256 recorded per entry and for the whole file)
instead of constructing them, and every machine gets the same bits.

The file is written with fixed zip timestamps, so a rerun of the same construction on the
same machine gives identical bytes.  Bump ``CONSTRUCTION_VERSION`` in
``wavetensor/_interval.py`` when the construction changes, then rerun this script and
``tools/build_tensor_db.py``.

Run:  python tools/generate_interval_tables.py           # rewrite the table
      python tools/generate_interval_tables.py --check   # exit 1 if a rebuild differs
"""
from __future__ import annotations

import argparse
import hashlib
import io
import json
import os
import platform
import sys
import time
import zipfile

import numpy as np

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
OUT = os.path.join(ROOT, "wavetensor", "_interval_tables.npz")
META = os.path.join(ROOT, "wavetensor", "_interval_tables.json")


def build():
    import wavetensor as wt
    from wavetensor import _interval

    sizes = [2 ** k for k in range(1, _interval.TABLE_MAX_N.bit_length())]
    arrays, digests = {}, {}
    t0 = time.perf_counter()
    for family in wt.families():
        for n in sizes:
            steps = _interval.construct_steps(family, n)
            a = _interval.table_arrays(steps)
            key = _interval.table_key(family, n)
            digests[key] = _interval.arrays_digest(a)
            for name, value in a.items():
                arrays[f"{key}/{name}"] = value
        print(f"{family}: n = {sizes[0]} .. {sizes[-1]}", file=sys.stderr)
    buf = io.BytesIO()
    with zipfile.ZipFile(buf, "w", compression=zipfile.ZIP_DEFLATED) as zf:
        for name in sorted(arrays):
            info = zipfile.ZipInfo(name + ".npy", date_time=(1980, 1, 1, 0, 0, 0))
            info.compress_type = zipfile.ZIP_DEFLATED
            member = io.BytesIO()
            np.lib.format.write_array(member, np.ascontiguousarray(arrays[name]),
                                      allow_pickle=False)
            zf.writestr(info, member.getvalue())
    data = buf.getvalue()
    meta = {"construction_version": _interval.CONSTRUCTION_VERSION,
            "table_max_n": _interval.TABLE_MAX_N,
            "sha256": hashlib.sha256(data).hexdigest(),
            "keys": digests,
            "generated_by": "tools/generate_interval_tables.py",
            "machine": {"numpy": np.__version__, "python": platform.python_version(),
                        "processor": platform.machine(),
                        "OPENBLAS_CORETYPE": os.environ.get("OPENBLAS_CORETYPE")},
            "seconds": round(time.perf_counter() - t0, 1)}
    return data, meta


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--check", action="store_true",
                    help="rebuild in memory and compare the per-entry values with the shipped "
                         "table (1e-13 where the construction is well conditioned)")
    args = ap.parse_args(argv)
    data, meta = build()
    if args.check:
        with open(META, encoding="utf-8") as fh:
            shipped = json.load(fh)
        same = {k for k, d in meta["keys"].items() if shipped["keys"].get(k) == d}
        print(f"{len(same)} of {len(meta['keys'])} entries bit-identical to the shipped table")
        return 0 if len(same) == len(meta["keys"]) else 1
    tmp = OUT + ".tmp"
    with open(tmp, "wb") as fh:
        fh.write(data)
    os.replace(tmp, OUT)
    with open(META + ".tmp", "w", encoding="utf-8") as fh:
        json.dump(meta, fh, indent=1, sort_keys=True)
        fh.write("\n")
    os.replace(META + ".tmp", META)
    print(f"wrote {OUT} ({len(data) / 2**20:.2f} MiB, {len(meta['keys'])} entries) in "
          f"{meta['seconds']} s")
    return 0


if __name__ == "__main__":
    sys.exit(main())
