"""Where one precompute chunk's time goes (issue 24), before and after.

One chunk of the store precomputation (2,048 vertices of the 12 k knot, n = 32, Haar
visibility, Haar and D6 interval transport, 128 coefficients each), split into its parts:
the ray casting (the below-horizon cull, the gather of the rays, Embree, the scatter of the
hits), the transport, the forward transforms, the truncation and the zarr write of the six
arrays.  "before" is the path of the previous release (trimesh's ``intersects_any``: a
first-hit query on arrays converted and normalised per call; the numpy truncation), "after"
the current one (Embree's occlusion query on float32 arrays prepared once; the C truncation,
csrc/wt_fixed.c); both give the same rows (checked).  Run in one process, one thread
(OMP/BLAS threads 1, as a Dask worker runs), the two paths alternating, medians over rounds;
CPU seconds (``time.process_time``) are reported beside wall seconds because the machine's
2 cores are shared: the load changes the CPU time least.

Writes benchmarks/results/precompute_chunk.json and the chunk table of docs/scale.md
(``--docs`` rewrites the table from the JSON).

Usage: OMP_NUM_THREADS=1 OPENBLAS_NUM_THREADS=1 python benchmarks/bench_precompute_chunk.py
       [ROUNDS | --docs]
"""
from __future__ import annotations

import os
import statistics
import sys
import tempfile
import time

import numpy as np

from wavetensor._atomic import write_json

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))


def _parts(scene, isect, brdf, view, idx, n, path, zarr_group):
    """One chunk by ``path`` ("before" / "after"): {part: (cpu s, wall s)}, rows, rays."""
    from wavetensor import forward
    from wavetensor.relight._brdf import transport
    from wavetensor.relight._envmap import cube_directions
    from wavetensor.relight._precompute import (
        _truncate_fixed_numpy,
        basis_spec,
        batch_vertices,
        truncate_fixed,
    )
    from wavetensor.relight._visibility import DEFAULT_EPSILON, _embree_directions, _occluded

    dirs = cube_directions(n).reshape(-1, 3)
    N = len(dirs)
    grid = (6, n, n)
    acc = {}
    rows = {k: ([], []) for k in ("V/haar", "T/haar", "T/db3-interval")}
    rays = 0
    fast = _occluded(isect) if path == "after" else None
    dirs32 = _embree_directions(n)

    def tick(name, c0, t0):
        c, w = acc.get(name, (0.0, 0.0))
        acc[name] = (c + time.process_time() - c0, w + time.perf_counter() - t0)
        return time.process_time(), time.perf_counter()

    B = batch_vertices(n)
    per_call = max(1, (1 << 20) // N)
    for s in range(0, len(idx), B):
        ii = idx[s:s + B]
        c0, t0 = time.process_time(), time.perf_counter()
        origins = scene.vertices[ii] + DEFAULT_EPSILON * scene.scale * scene.normals[ii]
        o32 = np.ascontiguousarray(origins, np.float32)
        V = np.zeros((len(ii), N), np.uint8)
        for a in range(0, len(ii), per_call):
            b = min(len(ii), a + per_call)
            c0, t0 = time.process_time(), time.perf_counter()
            up = scene.normals[ii[a:b]] @ dirs.T > 0
            c0, t0 = tick("visibility: cull below the horizon", c0, t0)
            pi, di = np.nonzero(up)
            if fast is not None:
                o, d = o32[a:b][pi], dirs32[di]
            else:
                o, d = origins[a:b][pi], dirs[di]
            c0, t0 = tick("visibility: gather the rays", c0, t0)
            hit = fast(o, d) if fast is not None else isect.intersects_any(o, d)
            c0, t0 = tick("visibility: Embree", c0, t0)
            V[a + pi, di] = ~hit
            c0, t0 = tick("visibility: scatter the hits", c0, t0)
            rays += len(pi)
        T = transport(brdf, scene.normals, view, n, vertices=ii)
        c0, t0 = tick("transport", c0, t0)
        trunc = truncate_fixed if path == "after" else _truncate_fixed_numpy
        for key, X, spec in (("V/haar", V.reshape(len(ii), *grid).astype(np.float64), "haar"),
                             ("T/haar", T, "haar"), ("T/db3-interval", T, "db3:interval")):
            fam, bd = basis_spec(spec)
            c = forward(X, fam, shape=grid, boundary=bd)
            c0, t0 = tick(f"forward transform: {key}", c0, t0)
            ind, val = trunc(c, 128)
            rows[key][0].append(ind)
            rows[key][1].append(val.astype(np.float32))
            c0, t0 = tick(f"truncation: {key}", c0, t0)
    c0, t0 = time.process_time(), time.perf_counter()
    for key, (ind, val) in rows.items():
        zarr_group[f"{key}/indices"][:] = np.concatenate(ind)
        zarr_group[f"{key}/values"][:] = np.concatenate(val)
    tick("zarr write (6 arrays, the store's codec)", c0, t0)
    return acc, {k: (np.concatenate(a), np.concatenate(b)) for k, (a, b) in rows.items()}, rays


def render_docs(doc, root=ROOT):
    """The generated block ``chunk-split`` of docs/scale.md from precompute_chunk.json."""
    sys.path.insert(0, os.path.join(root, "benchmarks"))
    from _docblocks import replace_block

    m = doc["machine"]
    b, a = doc["before"], doc["after"]
    rows = [f"Generated by `benchmarks/bench_precompute_chunk.py` from "
            f"`benchmarks/results/precompute_chunk.json` (one chunk of {doc['vertices']:,} "
            f"vertices at n = {doc['n']}, {doc['rays']:,} rays; one thread; medians over "
            f"{doc['rounds']} rounds; load average {m['loadavg_start'][0]:.1f} at the start, "
            f"{m['loadavg_end'][0]:.1f} at the end, 2 shared cores, so the wall seconds are "
            f"several times the CPU seconds). Same rows before and after: "
            f"{doc['same_rows_before_and_after']}.", "",
            "| part | before: CPU s | after: CPU s |", "|---|---|---|"]
    for k in b["parts"]:
        rows.append(f"| {k} | {b['parts'][k]['cpu_s']:.3f} | {a['parts'][k]['cpu_s']:.3f} |")
    rows.append(f"| **chunk** | **{b['chunk_cpu_s']:.2f}** | **{a['chunk_cpu_s']:.2f}** |")
    rows.append(f"| rays per CPU second (Embree alone) | {b['rays_per_cpu_s'] / 1e6:.2f} M "
                f"({b['embree_rays_per_cpu_s'] / 1e6:.2f} M) | {a['rays_per_cpu_s'] / 1e6:.2f} "
                f"M ({a['embree_rays_per_cpu_s'] / 1e6:.2f} M) |")
    replace_block(os.path.join(root, "docs", "scale.md"), "chunk-split", "\n".join(rows))


def main(argv=None):
    import zarr

    from wavetensor import set_threads
    from wavetensor.relight import load_scene
    from wavetensor.relight._inputs import resolve_brdf
    from wavetensor.relight._store import DEFAULT_CODEC, _codec_kwargs
    from wavetensor.relight._visibility import make_intersector

    set_threads(1)
    if argv and argv[0] == "--docs":
        import json
        with open(os.path.join(ROOT, "benchmarks", "results", "precompute_chunk.json"),
                  encoding="utf-8") as fh:
            render_docs(json.load(fh))
        return 0
    rounds = int(argv[0]) if argv else 3
    n = 32
    scene = load_scene("knot", size=64)
    isect = make_intersector(scene.to_trimesh())
    brdf = resolve_brdf("glossy", 32.0)
    view = scene.view_directions()
    idx = np.arange(2048, 4096)
    load0 = os.getloadavg()
    with tempfile.TemporaryDirectory() as tmp:
        g = zarr.open_group(os.path.join(tmp, "x.zarr"), mode="w")
        for key in ("V/haar", "T/haar", "T/db3-interval"):
            for what, dt in (("indices", "int32"), ("values", "float32")):
                g.create_array(f"{key}/{what}", shape=(len(idx), 128), dtype=dt,
                               chunks=(len(idx), 128), fill_value=0,
                               **_codec_kwargs(DEFAULT_CODEC))
        runs = {"before": [], "after": []}
        rows = {}
        for _ in range(rounds):
            for path in ("before", "after"):
                acc, rows[path], rays = _parts(scene, isect, brdf, view, idx, n, path, g)
                runs[path].append(acc)
    same = all(np.array_equal(rows["before"][k][i], rows["after"][k][i])
               for k in rows["before"] for i in (0, 1))
    out = {"issue": 24, "what": __doc__.split("\n\n")[1].replace("\n", " "),
           "vertices": len(idx), "n": n, "rays": rays, "rounds": rounds,
           "same_rows_before_and_after": same,
           "machine": {"cpu_count": os.cpu_count(), "loadavg_start": load0,
                       "loadavg_end": os.getloadavg()}}
    for path, accs in runs.items():
        parts = {k: {"cpu_s": statistics.median(a[k][0] for a in accs),
                     "wall_s": statistics.median(a[k][1] for a in accs)} for k in accs[0]}
        cpu = sum(p["cpu_s"] for p in parts.values())
        wall = sum(p["wall_s"] for p in parts.values())
        out[path] = {"parts": parts, "chunk_cpu_s": cpu, "chunk_wall_s": wall,
                     "rays_per_cpu_s": rays / cpu, "rays_per_wall_s": rays / wall,
                     "embree_rays_per_cpu_s": rays / parts["visibility: Embree"]["cpu_s"]}
    out["speedup_cpu"] = out["before"]["chunk_cpu_s"] / out["after"]["chunk_cpu_s"]
    path = os.path.join(ROOT, "benchmarks", "results", "precompute_chunk.json")
    write_json(path, out)
    render_docs(out)
    for p in ("before", "after"):
        print(f"{p}: {out[p]['chunk_cpu_s']:.2f} CPU-s per chunk, "
              f"{out[p]['rays_per_cpu_s'] / 1e6:.2f} M rays per CPU-s (Embree alone "
              f"{out[p]['embree_rays_per_cpu_s'] / 1e6:.2f} M)")
    print(f"same rows: {same}; wrote {path}")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
