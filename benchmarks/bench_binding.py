"""Binding-tensor engine benchmark: speed and memory against the numpy + PyWavelets reference.

Targets (issue #3), all measured in this one process:

* 1-D n = 1024, db3³, full materialised tensor vs the reference;
* 2-D 32×32 nonstandard, db2³, full materialised vs the reference;
* 2-D 512×512 D4³ in factored form (branches + nnz count), with the
  project's operation count beside the paper's 9.5e14 / 6.5e10 / 3.1e8.

The reference (benchmarks/reference.py) is run in three forms: the literal
loop (one PyWavelets transform per overlapping pair (i, j)), a batched
form (all pairs of one i in one call), and the strong reference of issue 24
(i <-> j symmetry, products of many i per call), the one speed is stated
against.  The targets also record build and materialisation separately and
the write limit (np.empty + fill of arrays like T.coords and T.data).  Engine timings are medians; the
machine is shared, so every ratio compares runs from this same process.

Usage: python benchmarks/bench_binding.py [--quick] [--out DIR] [--figure PATH]
"""
from __future__ import annotations

import argparse
import json
import os
import platform
import statistics
import sys
import time
import tracemalloc

import numpy as np

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from reference import reference_triple_tensor, strong_reference_triple_tensor  # noqa: E402

import wavetensor as wt  # noqa: E402
from wavetensor._atomic import write_json

PAPER_COUNTS = {"naive": 9.5e14, "hierarchical": 6.5e10, "sliding": 3.1e8}
MIXES = [("haar", "haar", "haar"), ("db2", "db2", "db2"), ("db3", "db3", "db3"),
         ("haar", "db3", "db3"), ("coif5", "sym5", "haar")]


def timed(fn, repeat):
    times, out = [], None
    for _ in range(repeat):
        t0 = time.perf_counter()
        out = fn()
        times.append(time.perf_counter() - t0)
    return statistics.median(times), times, out


def engine_full(fams, shape):
    T = wt.binding_tensor(fams, shape, cache=False) if _has_cache_arg() else wt.binding_tensor(fams, shape)
    T.coords
    return T


def _has_cache_arg():
    import inspect
    return "cache" in inspect.signature(wt.binding_tensor).parameters


def engine_factored(fams, shape):
    T = wt.binding_tensor(fams, shape, cache=False) if _has_cache_arg() else wt.binding_tensor(fams, shape)
    T.nnz
    return T


def peak_memory(fn):
    tracemalloc.start()
    fn()
    _, peak = tracemalloc.get_traced_memory()
    tracemalloc.stop()
    return peak


def target(name, fams, shape, repeat, ref_repeat, quick):
    print(f"[{name}] engine ...", flush=True)
    t_eng, t_all, T = timed(lambda: engine_full(fams, shape), repeat)
    row = {"name": name, "families": fams, "shape": shape, "nnz": T.nnz,
           "engine_s_median": t_eng, "engine_s_all": t_all, "stats": T.stats}
    # Build and materialisation separately, and the write limit: np.empty + fill of arrays of
    # the same dtypes and shapes as T.coords and T.data (issue 24).
    split = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        Tb = wt.binding_tensor(fams, shape, cache=False)
        t1 = time.perf_counter()
        Tb.coords, Tb.data
        split.append((t1 - t0, time.perf_counter() - t1))
        del Tb

    def write_limit():
        c = np.empty((len(fams), T.nnz), dtype=T.coords.dtype)
        c.fill(1)
        v = np.empty(T.nnz, dtype=T.data.dtype)
        v.fill(1.0)

    t_w, tw_all, _ = timed(write_limit, repeat)
    row.update(build_s_median=statistics.median(b for b, _ in split),
               materialise_s_median=statistics.median(m for _, m in split),
               write_limit_s_median=t_w, write_limit_s_all=tw_all,
               bytes_written=int(T.coords.nbytes + T.data.nbytes),
               load_average=list(os.getloadavg()))
    row["materialise_over_write"] = row["materialise_s_median"] / t_w
    print(f"[{name}] strong reference (i<->j symmetry, batched over many i) ...", flush=True)
    t_s, ts_all, _ = timed(lambda: strong_reference_triple_tensor(fams, shape), ref_repeat)
    row.update(reference_strong_s=t_s, reference_strong_all=ts_all, ratio_vs_strong=t_s / t_eng)
    print(f"[{name}] reference (batched per i) ...", flush=True)
    t_b, tb_all, (c, v) = timed(lambda: reference_triple_tensor(fams, shape, batched=True), ref_repeat)
    row.update(reference_batched_s=t_b, reference_batched_all=tb_all, reference_nnz=int(v.size))
    # Same tensor: every reference entry above 1e-10 is in the engine's output with the same value.
    key_r = np.ravel_multi_index(tuple(c), T.shape)
    key_e = np.ravel_multi_index(tuple(T.coords), T.shape)
    pos = np.searchsorted(key_e, key_r)
    pos = np.minimum(pos, key_e.size - 1)
    found = key_e[pos] == key_r
    big = np.abs(v) > 1e-10
    row["missing_above_1e-10"] = int(np.count_nonzero(big & ~found))
    row["max_abs_diff"] = float(np.abs(T.data[pos[found]] - v[found]).max())
    if not quick:
        print(f"[{name}] reference (one transform per pair) ...", flush=True)
        t_p, tp_all, _ = timed(lambda: reference_triple_tensor(fams, shape, batched=False), ref_repeat)
        row.update(reference_per_pair_s=t_p, reference_per_pair_all=tp_all,
                   ratio_vs_per_pair=t_p / t_eng)
    row["ratio_vs_batched"] = t_b / t_eng
    print(json.dumps({k: row[k] for k in row if k.startswith(("ratio", "engine_s_median", "nnz",
                                                              "materialise", "write_limit_s_m"))}),
          flush=True)
    return row


def factored_512(repeat):
    fams = ("db2", "db2", "db2")
    t, t_all, T = timed(lambda: engine_factored(fams, (512, 512)), repeat)
    st = T.stats
    return {"name": "2-D 512x512 D4^3 factored", "families": fams, "shape": (512, 512),
            "seconds_median": t, "seconds_all": t_all, "nnz": T.nnz,
            "branches": st["branches"], "branch_entries": st["entries"],
            "candidates_evaluated": st["candidates"], "multiply_adds": st["ops"],
            "paper_counts": PAPER_COUNTS,
            "note": "multiply_adds counts every product in the 1-D branch sums; "
                    "materialising would add one multiply per nonzero (nnz)."}


def sweep(quick, repeat):
    rows = []
    sizes_1d = [64, 128, 256] if quick else [64, 128, 256, 512, 1024, 2048]
    sizes_2d = [8, 16] if quick else [8, 16, 32, 64]
    for fams in MIXES[:2] if quick else MIXES:
        for kind, sizes in (("1-D", sizes_1d), ("2-D", sizes_2d)):
            for n in sizes:
                shape = (n,) if kind == "1-D" else (n, n)
                T = engine_factored(fams, shape)
                materialise = T.nnz * (8 * 3 + 8) < 1.5 * 2**30
                row = {"families": fams, "kind": kind, "n": n, "nnz": T.nnz,
                       "factored_s": timed(lambda: engine_factored(fams, shape), repeat)[0],
                       "factored_peak_bytes": peak_memory(lambda: engine_factored(fams, shape))}
                if materialise:
                    row["materialised_s"] = timed(lambda: engine_full(fams, shape), repeat)[0]
                    row["materialised_peak_bytes"] = peak_memory(lambda: engine_full(fams, shape))
                rows.append(row)
                print(f"  {kind} n={n} {','.join(fams)} nnz={T.nnz} factored={row['factored_s']:.4f}s "
                      f"materialised={row.get('materialised_s', float('nan')):.4f}s", flush=True)
    return rows


def chart(result, path):
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    fig, axes = plt.subplots(1, 3, figsize=(15, 4.5))
    for kind, marker in (("1-D", "o"), ("2-D", "s")):
        for fams in {tuple(r["families"]) for r in result["sweep"]}:
            rows = [r for r in result["sweep"] if r["kind"] == kind and tuple(r["families"]) == fams]
            if not rows:
                continue
            label = f"{kind} {'/'.join(fams)}"
            xs = [r["n"] for r in rows]
            line, = axes[0].loglog(xs, [r["factored_s"] for r in rows], marker=marker, ls="--",
                                   label=label + " (factored)")
            axes[1].loglog(xs, [r["factored_peak_bytes"] / 2**20 for r in rows], marker=marker,
                           ls="--", color=line.get_color())
            mat = [r for r in rows if "materialised_s" in r]
            axes[0].loglog([r["n"] for r in mat], [r["materialised_s"] for r in mat], marker=marker,
                           color=line.get_color())
            axes[1].loglog([r["n"] for r in mat], [r["materialised_peak_bytes"] / 2**20 for r in mat],
                           marker=marker, color=line.get_color())
    axes[0].set(xlabel="n (per axis)", ylabel="seconds (median)",
               title="time: solid = materialised COO, dashed = factored")
    axes[1].set(xlabel="n (per axis)", ylabel="peak MiB (tracemalloc)",
               title="memory: solid = materialised, dashed = factored")
    axes[0].legend(fontsize=6)
    names, ratios, colours = [], [], []
    for row in result["targets"]:
        for key, colour in (("ratio_vs_per_pair", "tab:blue"), ("ratio_vs_batched", "tab:orange"),
                            ("ratio_vs_strong", "tab:green")):
            if key in row:
                names.append(f"{row['name']}\n{key.split('_vs_')[1]}")
                ratios.append(row[key])
                colours.append(colour)
    axes[2].bar(range(len(ratios)), ratios, color=colours)
    axes[2].set_xticks(range(len(ratios)), names, fontsize=6)
    axes[2].set_yscale("log")
    axes[2].set(ylabel="reference time / engine time", title="speed-up (same process)")
    for x, r in enumerate(ratios):
        axes[2].text(x, r, f"{r:.0f}x", ha="center", va="bottom", fontsize=7)
    fig.tight_layout()
    os.makedirs(os.path.dirname(path), exist_ok=True)
    fig.savefig(path, dpi=110)


def main(argv=None):
    here = os.path.dirname(os.path.abspath(__file__))
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="small sizes, batched reference only")
    ap.add_argument("--out", default=os.path.join(here, "results"))
    ap.add_argument("--figure", default=None)
    args = ap.parse_args(argv)
    repeat = 3 if args.quick else 7
    result = {"machine": {"python": platform.python_version(), "cpus": os.cpu_count(),
                          "omp_threads": os.environ.get("OMP_NUM_THREADS", "default")},
              "wavetensor": wt.__version__, "targets": []}
    if args.quick:
        result["targets"].append(target("1-D n=256 db3^3", ("db3",) * 3, (256,), repeat, 1, True))
        result["targets"].append(target("2-D 16x16 db2^3", ("db2",) * 3, (16, 16), repeat, 1, True))
    else:
        result["targets"].append(target("1-D n=1024 db3^3", ("db3",) * 3, (1024,), repeat, 1, False))
        result["targets"].append(target("2-D 32x32 db2^3", ("db2",) * 3, (32, 32), repeat, 1, False))
    result["factored_512"] = factored_512(repeat)
    print(json.dumps(result["factored_512"], indent=1), flush=True)
    result["sweep"] = sweep(args.quick, 3)
    os.makedirs(args.out, exist_ok=True)
    write_json(os.path.join(args.out, "binding.json"), result, indent=1)
    figure = args.figure or (os.path.join(args.out, "bench_binding.png") if args.quick
                             else os.path.join(here, "..", "docs", "figures", "bench_binding.png"))
    chart(result, figure)
    print(f"wrote {os.path.join(args.out, 'binding.json')} and {figure}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
