#!/usr/bin/env python
"""Tensor databases (issue 15): a 250-entry spec built on a 2-worker Dask local cluster,
rerun, compared with serial builds, used read-only through ``WAVETENSOR_DATABASES`` by a
process with an empty user cache, and a manifest mismatch.

Steps (all in a temporary folder):

1. ``build_from_spec(benchmarks/database_125.toml, DB, workers=2)``: time and size;
2. the same again: every entry skipped (time);
3. a serial build (``workers=0``) of ``--serial-sample`` entries into another folder: the
   files must be byte-identical to the Dask ones;
4. ``DB`` made read-only; a fresh process (multiprocessing, spawn) with an empty user cache
   and ``WAVETENSOR_DATABASES=DB`` asks for every entry: each must be a hit from ``DB``,
   nothing may be written (user cache absent, ``DB`` listing/sizes/mtimes unchanged), and
   ``--fresh-sample`` of them must equal fresh builds exactly (identical branch tables and
   block combinations; for ``--coo-sample`` of them also the full sorted COO arrays);
5. a copy of ``DB`` in which one entry's file is replaced by another valid entry's file:
   the lookup reports it (CacheWarning: SHA-256 differs from manifest.json), does not use
   it, and ``verify`` flags it.

Outputs ``OUT/database.json`` (default ``benchmarks/results``).

Run:  python benchmarks/bench_database.py            # a few minutes on 2 cores
      python benchmarks/bench_database.py --quick    # 8 mixes of {haar, db2}
"""
from __future__ import annotations

import argparse
import datetime
import json
import multiprocessing as mp
import os
import platform
import shutil
import stat
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from wavetensor import _cache
from wavetensor._atomic import write_json
from wavetensor._database import build_from_spec, load_spec

ROOT = Path(__file__).resolve().parent.parent
SPEC = ROOT / "benchmarks" / "database_125.toml"
DEFAULT_OUT = ROOT / "benchmarks" / "results"
QUICK_SPEC = '[[group]]\nmixes_of = ["haar", "db2"]\norders = [3]\nshapes = ["16x16", "6x8x8"]\n'


def _snapshot(folder):
    return sorted((p.name, p.stat().st_size, p.stat().st_mtime_ns) for p in folder.iterdir())


def _same_factored(T, F):
    """Identical factored forms (branch table and block combinations): identical tensors."""
    a, b = T._table.to_arrays(), F._table.to_arrays()
    ca, cb = T._combos.to_arrays(), F._combos.to_arrays()
    return (a.keys() == b.keys() and all(np.array_equal(a[k], b[k]) for k in a)
            and ca.keys() == cb.keys() and all(np.array_equal(ca[k], cb[k]) for k in ca))


def _reader(db, user, entries, fresh_sample, coo_sample, queue):
    """Child process: empty user cache, DB on the search path; look every entry up."""
    import warnings

    os.environ["WAVETENSOR_CACHE"] = str(user)
    os.environ["WAVETENSOR_DATABASES"] = str(db)
    import wavetensor as wt

    def get(p, **kw):
        return wt.binding_tensor(p["families"], tuple(p["shape"]), layout=p["layout"],
                                 levels=p["levels"], mode=p["mode"], tol=p["tol"], **kw)

    out = {"hits": 0, "lookups": 0, "not_hit": [], "warnings": [], "identical": 0,
           "compared": 0, "coo_identical": 0, "coo_compared": 0, "mismatch": []}
    t0 = time.perf_counter()
    with warnings.catch_warnings(record=True) as rec:
        warnings.simplefilter("always")
        for p in entries:
            info = get(p).cache_info
            out["lookups"] += 1
            if info["status"] == "hit" and info["location"] == "database" and \
                    Path(info["path"]).parent == Path(db):
                out["hits"] += 1
            else:
                out["not_hit"].append([_cache.entry_name(p), info["status"], info["problems"]])
        out["lookup_s"] = time.perf_counter() - t0
        out["warnings"] = [str(w.message) for w in rec]
    step = max(1, len(entries) // max(1, fresh_sample))
    for i, p in enumerate(entries[::step][:fresh_sample]):
        T, F = get(p), get(p, cache=False)
        out["compared"] += 1
        same = _same_factored(T, F)
        if i < coo_sample:
            out["coo_compared"] += 1
            coo = np.array_equal(T.coords, F.coords) and np.array_equal(T.data, F.data)
            out["coo_identical"] += int(coo)
            same = same and coo
        out["identical"] += int(same)
        if not same:
            out["mismatch"].append(_cache.entry_name(p))
        del T, F
    queue.put(out)


def _in_child(*args):
    import queue as _queue

    ctx = mp.get_context("spawn")
    q = ctx.Queue()
    proc = ctx.Process(target=_reader, args=(*args, q))
    proc.start()
    while True:
        try:
            out = q.get(timeout=5)
            break
        except _queue.Empty:
            if not proc.is_alive():
                raise RuntimeError(f"the reader process died (exit code {proc.exitcode})") \
                    from None
    proc.join()
    out["exitcode"] = proc.exitcode
    return out


def _make_read_only(folder):
    for p in [folder, *folder.iterdir()]:
        mode = p.stat().st_mode
        os.chmod(p, mode & ~(stat.S_IWUSR | stat.S_IWGRP | stat.S_IWOTH))


def _make_writable(folder):
    for p in [folder, *folder.iterdir()]:
        os.chmod(p, p.stat().st_mode | stat.S_IWUSR)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="8 mixes of {haar, db2}")
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--serial-sample", type=int, default=25)
    ap.add_argument("--fresh-sample", type=int, default=50,
                    help="entries compared with fresh builds (factored form, exactly)")
    ap.add_argument("--coo-sample", type=int, default=5,
                    help="of those, entries whose full COO arrays are compared too")
    ap.add_argument("--out", default=str(DEFAULT_OUT))
    args = ap.parse_args(argv)
    work = Path(tempfile.mkdtemp(prefix="wt-bench-db-"))
    spec = SPEC
    if args.quick:
        spec = work / "quick.toml"
        spec.write_text(QUICK_SPEC)
    entries = load_spec(spec)
    db = work / "db"
    doc = {"benchmark": "database", "spec": str(spec.relative_to(ROOT)) if not args.quick
           else "quick", "entries": len(entries), "workers": args.workers,
           "date": datetime.datetime.now(datetime.timezone.utc).isoformat(timespec="seconds"),
           "machine": {"python": sys.version.split()[0], "platform": platform.platform(),
                       "cpus": os.cpu_count()}}
    try:
        res = build_from_spec(spec, db, workers=args.workers)
        doc["build"] = {"seconds": res["seconds"], "built": res["built"],
                        "bytes": res["bytes"], "MiB": res["bytes"] / 2**20}
        print(f"built {res['built']} entries on {args.workers} workers in "
              f"{res['seconds']:.1f} s, {res['bytes'] / 2**20:.2f} MiB", flush=True)
        again = build_from_spec(spec, db, workers=args.workers)
        doc["rerun"] = {"seconds": again["seconds"], "built": again["built"],
                        "skipped": again["skipped"]}
        print(f"rerun: {again['skipped']} skipped, {again['built']} built, "
              f"{again['seconds']:.1f} s", flush=True)

        # serial builds of a sample: byte-identical files
        sample = entries[:: max(1, len(entries) // args.serial_sample)][: args.serial_sample]
        sdir = work / "serial"
        sspec = work / "serial.toml"
        sspec.write_text("".join(
            f"[[group]]\nfamilies = [{json.dumps(list(p['families']))}]\n"
            f"shapes = [{json.dumps('x'.join(map(str, p['shape'])))}]\n" for p in sample))
        t0 = time.perf_counter()
        build_from_spec(sspec, sdir, workers=0)
        same = sum((sdir / _cache.entry_name(p)).read_bytes()
                   == (db / _cache.entry_name(p)).read_bytes() for p in sample)
        doc["serial_identical"] = {"compared": len(sample), "identical": int(same),
                                   "serial_seconds": time.perf_counter() - t0}
        print(f"serial vs Dask: {same}/{len(sample)} files byte-identical", flush=True)

        # read-only use by a fresh process with an empty user cache
        mismatch_db = work / "db-mismatch"
        shutil.copytree(db, mismatch_db)
        _make_read_only(db)
        before = _snapshot(db)
        user = work / "user-cache"
        reader = _in_child(str(db), str(user), entries, args.fresh_sample, args.coo_sample)
        after = _snapshot(db)
        doc["read_only"] = {**{k: reader[k] for k in ("lookups", "hits", "identical",
                                                      "compared", "coo_identical",
                                                      "coo_compared", "lookup_s",
                                                      "exitcode")},
                            "not_hit": reader["not_hit"][:5], "warnings": reader["warnings"][:5],
                            "mismatch": reader["mismatch"][:5],
                            "database_unchanged": before == after,
                            "user_cache_created": user.exists(),
                            "all_hits": reader["hits"] == reader["lookups"]}
        print(f"read-only: {reader['hits']}/{reader['lookups']} hits in "
              f"{reader['lookup_s']:.1f} s, {reader['identical']}/{reader['compared']} equal "
              f"to fresh builds, database unchanged: {before == after}, user cache created: "
              f"{user.exists()}", flush=True)

        # a manifest mismatch: one entry replaced by another valid entry
        victim, donor = entries[0], entries[1]
        vname, dname = _cache.entry_name(victim), _cache.entry_name(donor)
        shutil.copyfile(mismatch_db / dname, mismatch_db / vname)
        user2 = work / "user-cache-2"
        rep = _in_child(str(mismatch_db), str(user2), [victim], 1, 1)
        flagged = [r for r in _cache.verify(cache_dir=user2, shipped=False,
                                            databases=[mismatch_db]) if r["status"] == "bad"]
        doc["manifest_mismatch"] = {
            "replaced": vname, "by": dname, "used": rep["hits"] == 1,
            "warning": rep["warnings"][:1], "result_correct": rep["identical"] == 1,
            "verify_flags": [(r["name"], r["message"]) for r in flagged]}
        print(f"mismatch: used={rep['hits'] == 1}, warning={rep['warnings'][:1]}, "
              f"verify flags {len(flagged)} file(s)", flush=True)
    finally:
        if db.exists():
            _make_writable(db)
        shutil.rmtree(work, ignore_errors=True)
    os.makedirs(args.out, exist_ok=True)
    path = os.path.join(args.out, "database_quick.json" if args.quick else "database.json")
    write_json(path, doc, indent=1)
    print(f"wrote {path}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
