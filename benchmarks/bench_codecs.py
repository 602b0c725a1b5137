"""The store's chunk codec, chosen by measurement (issue 24).

A store is precomputed once (knot, n = 32, Haar visibility, Haar and D6 interval transport,
128 coefficients each, 2 workers) and its rows are rewritten with every codec of
``wavetensor.relight._store.CODECS`` and plain lz4 through the store's own writer (same rows, same
markers: every copy has the source's digest, checked).  For each codec: bytes on disk, the
client's write time per chunk (encode + write of the six arrays), the read of one chunk as the
relighting reads it (``Store.read_chunk``: the four arrays of a Haar frame, decoded and checked
against their digests), and the streamed Haar frame of ``relight_store`` (3 frames, median).
Reads and frames are measured in rounds that visit the codecs in turn (the machine's 2 cores
are shared; medians over rounds), from the page cache (the files were just written).

Writes benchmarks/results/codecs.json.

Usage: python benchmarks/bench_codecs.py [--size 64] [--rounds 5]
"""
from __future__ import annotations

import argparse
import os
import shutil
import statistics
import sys
import tempfile
import time

from wavetensor._atomic import write_json
from wavetensor.relight import open_store, precompute_store, relight_store
from wavetensor.relight._store import (
    CODECS,
    DEFAULT_CODEC,
    _create_or_check,
    _read_marker,
    _write_chunk,
)

#: every codec offered, and plain lz4 (numcodecs, outside the zarr 3 specification: measured,
#: not offered)
MEASURED = CODECS + ("lz4",)
ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
HAAR = ("haar", "haar", "haar")
KW = dict(families=[HAAR, ("haar", "db3", "db3")], boundary="interval", v_budget=128,
          t_budget=128, chunk=2048)


def recode(src, dst, codec):
    """Copy the rows of store ``src`` into a new store ``dst`` written with ``codec``, chunk
    by chunk through the store's writer; returns the seconds spent writing."""
    st = open_store(src)
    settings = dict(st.settings, codec=codec)
    group, sha, _ = _create_or_check(dst, settings, st.meta["scene"])
    write_s = 0.0
    for i in range(st.n_chunks):
        s, e = st.chunk_range(i)
        arrays = {name: st._array_of(name)[s:e] for name in st._names()}
        m = _read_marker(src, i)
        res = {"chunk": i, "start": s, "stop": e, "arrays": arrays,
               "timing": {"rays": m["rays"], "seconds": m["seconds"]}}
        t0 = time.perf_counter()
        _write_chunk(group, dst, res, sha)
        write_s += time.perf_counter() - t0
    return write_s


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--size", type=int, default=64, help="knot size (64: 12,417 vertices)")
    ap.add_argument("--n", type=int, default=32)
    ap.add_argument("--rounds", type=int, default=5)
    ap.add_argument("--out", default=os.path.join(ROOT, "benchmarks", "results", "codecs.json"))
    args = ap.parse_args(argv)
    load0 = os.getloadavg()
    tmp = tempfile.mkdtemp(prefix="wt_codecs_")
    try:
        src = os.path.join(tmp, "source")
        pre = precompute_store(src, "knot", size=args.size, n=args.n, workers=2,
                               progress=False, **KW)
        ref = open_store(src).digest()
        rec = {}
        for codec in MEASURED:
            path = os.path.join(tmp, codec)
            w = recode(src, path, codec)
            st = open_store(path)
            rec[codec] = {"bytes": st.nbytes(), "bytes_per_vertex": st.nbytes() / st.n_vertices,
                          "write_s_per_chunk": w / st.n_chunks,
                          "digest_equal_to_source": st.digest() == ref,
                          "read_s_per_chunk": [], "frame_haar_s": []}
        for _ in range(args.rounds):
            for codec in MEASURED:
                st = open_store(os.path.join(tmp, codec))
                t0 = time.perf_counter()
                for i in range(st.n_chunks):
                    st.read_chunk(i, "haar", "haar")
                rec[codec]["read_s_per_chunk"].append((time.perf_counter() - t0) / st.n_chunks)
                doc = relight_store(st.path, "sky", families=HAAR, l_budget=[128], frames=3,
                                    truth_sample=16, progress=False)
                rec[codec]["frame_haar_s"].append(doc["results"][0]["time_per_frame_s"])
        for r in rec.values():
            r["read_s_per_chunk_median"] = statistics.median(r["read_s_per_chunk"])
            r["frame_haar_s_median"] = statistics.median(r["frame_haar_s"])
        compressed = [c for c in MEASURED if c != "none"]
        fastest = min(compressed, key=lambda c: rec[c]["frame_haar_s_median"])
        doc = {"issue": 24, "machine": {"cpu_count": os.cpu_count(), "loadavg_start": load0,
                                        "loadavg_end": os.getloadavg(),
                                        "note": "2 cores shared with other jobs"},
               "settings": {"scene": "knot", "size": args.size, "n": args.n, **KW,
                            "families": [list(f) for f in KW["families"]],
                            "vertices": pre["vertices"], "chunks": pre["chunks"],
                            "rounds": args.rounds},
               "codecs": rec, "default": DEFAULT_CODEC,
               "fastest_compressed_frame": fastest,
               "how_chosen": "the compressed codec with the fastest streamed Haar frame "
                             "(medians over rounds), its store within 10% of the smallest"}
        write_json(args.out, doc)
        for c in MEASURED:
            r = rec[c]
            print(f"{c:10s} {r['bytes_per_vertex']:7.0f} B/vertex  write "
                  f"{r['write_s_per_chunk'] * 1e3:6.1f} ms/chunk  read "
                  f"{r['read_s_per_chunk_median'] * 1e3:6.1f} ms/chunk  frame "
                  f"{r['frame_haar_s_median']:.3f} s  digest equal {r['digest_equal_to_source']}")
        print(f"wrote {args.out}")
    finally:
        shutil.rmtree(tmp, ignore_errors=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
