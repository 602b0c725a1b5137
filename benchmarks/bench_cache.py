#!/usr/bin/env python
"""Tensor cache: time to load a tensor from the cache against building it fresh.

For each tensor (discrete mode, full depth, default tolerance):

* ``build_cold_s``: ``binding_tensor(..., cache=False)`` with the engine's in-process
  caches (basis-function prototypes, supports, connection stencils) cleared first, i.e.
  what a new process pays;
* ``build_warm_s``: the same with those caches warm (a second build in one process);
* ``hit_s``: ``binding_tensor(...)`` served from the user cache (a temporary folder):
  read, verify (schema, filter hash, parameters, SHA-256) and restore the branch table
  and block combinations;
* ``store_s``: the first cached call (build + atomic write);
* ``materialise_s``: the sorted COO arrays from the factored form (the same work for a
  hit and a fresh build; reported once, from the hit).

Each time is the median of ``--repeat`` runs.  The hit is checked to give exactly the
same coords and data as a fresh build (``np.array_equal``; the run fails otherwise).

Outputs ``OUT/cache.json`` (default ``benchmarks/results``).

Run:  python benchmarks/bench_cache.py            # ~1 minute on 2 cores
      python benchmarks/bench_cache.py --quick    # two small tensors, fewer repeats
"""
from __future__ import annotations

import argparse
import datetime
import os
import platform
import shutil
import statistics
import sys
import tempfile
import time

import numpy as np

import wavetensor as wt
from wavetensor import _blocks, _cache, _connection, _tensor
from wavetensor._atomic import write_json

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
DEFAULT_OUT = os.path.join(ROOT, "benchmarks", "results")

CASES = [
    (("db3", "db3", "db3"), (1024,)),
    (("db2", "db2", "db2"), (32, 32)),
    (("haar", "db3", "db3"), (32, 32)),
    (("haar", "coif5", "sym5"), (32, 32)),
    (("db3", "db3", "db3"), (6, 8, 8)),
    (("haar", "db3", "db3"), (4096,)),
]
#: Above this many nonzeros the COO arrays are not materialised (300 M for haar,coif5,sym5
#: 32x32 would need ~10 GB twice); the hit is then checked on the factored form (branch
#: table and block combinations, bit for bit) and on three slices.
MATERIALISE_LIMIT = 30_000_000
QUICK = CASES[:2]


def clear_engine_caches():
    """Forget the per-process prototype / support / stencil caches (a fresh process)."""
    _blocks.prototype.cache_clear()
    _blocks.support_arc.cache_clear()
    _tensor._MEMO.clear()                 # the in-process LRU of looked-up tensors
    for name in dir(_connection):
        fn = getattr(_connection, name)
        if callable(getattr(fn, "cache_clear", None)):
            fn.cache_clear()


def median_time(fn, repeat, before=None):
    runs = []
    for _ in range(repeat):
        if before is not None:
            before()
        t0 = time.perf_counter()
        fn()
        runs.append(time.perf_counter() - t0)
    return statistics.median(runs), runs


def bench_case(fams, shape, folder, repeat):
    kw = {"cache_dir": folder}
    cold, cold_runs = median_time(lambda: wt.binding_tensor(fams, shape, cache=False), repeat,
                                  before=clear_engine_caches)
    warm, warm_runs = median_time(lambda: wt.binding_tensor(fams, shape, cache=False), repeat)

    def store():
        _cache.clear(folder)
        T = wt.binding_tensor(fams, shape, **kw)
        assert T.cache_info["status"] == "miss", T.cache_info
    stored, _ = median_time(store, max(1, repeat // 2))
    hits = []

    def hit():
        T = wt.binding_tensor(fams, shape, **kw)
        assert T.cache_info["status"] == "hit", T.cache_info
        hits.append(T)
    hit_s, hit_runs = median_time(hit, repeat, before=clear_engine_caches)
    T = hits[-1]
    fresh = wt.binding_tensor(fams, shape, cache=False)
    same = all(np.array_equal(a, b) for a, b in zip(T._table.store(), fresh._table.store()))
    same &= all(np.array_equal(a, b) for a, b in zip(T._combos.arrays(), fresh._combos.arrays()))
    if T.nnz <= MATERIALISE_LIMIT:
        t0 = time.perf_counter()
        coords, data = T.coords, T.data
        materialise = time.perf_counter() - t0
        same &= bool(np.array_equal(coords, fresh.coords) and np.array_equal(data, fresh.data))
        checked = "coo"
        del coords, data
        T._coo = fresh._coo = None
    else:
        materialise = None
        N = T.shape[0]
        for k in (0, N // 3, N - 1):
            a, b = T.slice(0, k), fresh.slice(0, k)
            same &= bool(np.array_equal(a.indptr, b.indptr) and np.array_equal(a.indices, b.indices)
                         and np.array_equal(a.data, b.data))
        checked = "factored+slices"
    if not same:
        raise AssertionError(f"cache hit differs from a fresh build for {fams} {shape}")
    path = T.cache_info["path"]
    return {
        "families": list(fams), "shape": list(shape), "nnz": int(T.nnz),
        "branches": int(T.stats["branches"]), "entries": int(T.stats["entries"]),
        "combinations": int(T.stats["combinations"]),
        "file_bytes": os.path.getsize(path),
        "build_cold_s": cold, "build_warm_s": warm, "store_s": stored, "hit_s": hit_s,
        "speedup_cold": cold / hit_s, "speedup_warm": warm / hit_s,
        "materialise_s": materialise, "identical": same, "checked": checked,
        "runs": {"build_cold_s": cold_runs, "build_warm_s": warm_runs, "hit_s": hit_runs},
    }


def environment():
    return {"python": platform.python_version(), "platform": platform.platform(),
            "machine": platform.machine(), "cpu_count": os.cpu_count(),
            "numpy": np.__version__, "wavetensor": wt.__version__,
            "date": datetime.datetime.now(datetime.timezone.utc).isoformat(timespec="seconds")}


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="two small tensors, 3 repeats")
    ap.add_argument("--repeat", type=int, default=None, help="runs per median (default 7)")
    ap.add_argument("--out", default=DEFAULT_OUT, help="output folder")
    args = ap.parse_args(argv)
    repeat = args.repeat or (3 if args.quick else 7)
    cases = QUICK if args.quick else CASES
    folder = tempfile.mkdtemp(prefix="wavetensor-bench-cache-")
    _cache.shipped_dir = lambda: None      # time the user cache only, never the shipped db
    t0 = time.perf_counter()
    rows = []
    try:
        print(f"{'tensor':34s} {'nnz':>10s} {'cold':>9s} {'warm':>9s} {'hit':>9s} "
              f"{'x cold':>7s} {'x warm':>7s} {'emit':>8s} {'file':>9s}")
        for fams, shape in cases:
            r = bench_case(fams, shape, folder, repeat)
            rows.append(r)
            name = f"{','.join(fams)} {'x'.join(map(str, shape))}"
            print(f"{name:34s} {r['nnz']:10d} {r['build_cold_s'] * 1e3:7.1f}ms "
                  f"{r['build_warm_s'] * 1e3:7.1f}ms {r['hit_s'] * 1e3:7.1f}ms "
                  f"{r['speedup_cold']:7.1f} {r['speedup_warm']:7.1f} "
                  + (f"{r['materialise_s'] * 1e3:6.0f}ms " if r["materialise_s"] else "       - ")
                  + f"{r['file_bytes'] / 1024:7.0f}KiB",
                  flush=True)
    finally:
        shutil.rmtree(folder, ignore_errors=True)
    doc = {
        "benchmark": "bench_cache", "quick": args.quick, "repeat": repeat,
        "description": "binding_tensor served from the user cache (hit: read + verify + "
                       "restore branch table and block combinations) against a fresh build "
                       "(cold: engine caches cleared, as in a new process; warm: second "
                       "build in the process); medians; materialise_s = sorted COO "
                       "emission, identical for both; hits checked bit-identical",
        "elapsed_s": time.perf_counter() - t0, "environment": environment(), "cases": rows,
    }
    os.makedirs(args.out, exist_ok=True)
    path = os.path.join(args.out, "cache.json")
    write_json(path, doc, indent=1)
    print(f"wrote {path}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
