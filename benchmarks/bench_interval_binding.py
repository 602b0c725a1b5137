"""Interval binding tensors against periodic ones at the same size (issue #11).

For each mix and grid, back to back in this one process (the machine is shared: compare the
ratios, not the absolute numbers), medians of ``--repeat`` runs:

* build: the factored tensor (branches + block combinations), no cache, with the per-item
  caches of sampled rows / prototypes cleared before every run (the interval construction
  itself, ``interval_steps``, is a one-off per process and is warmed first);
* size: branch entries stored, nonzeros of the full tensor (counted, not materialised);
* materialise: ``T.coords`` for the small grids;
* contract: ``T.contract_channels`` of a 3-channel lighting with 16 and 128 nonzeros (what a
  relit frame does), cube maps only.

Periodic branches slide (one translation per branch is computed); interval branches holding a
boundary-adapted function are tabulated with every translation (explicit), and their coarse
levels are whole-face polynomial modes, so the interval tensors are denser.  The explicit
branches come from the C branch kernel (interior functions slide, boundary ones are held:
``wavetensor/_interval_slide.py``); ``build_sum_s`` times the same build with every explicit
entry summed in numpy over the sampled rows instead (``explicit_branch(..., slide=False)``,
the route before, kept as the tests' reference), in the same process.

Writes ``results/interval_binding.json`` and the generated block ``interval-build`` of
docs/interval.md (the ratio table), unless ``--no-docs`` or ``--quick``.

Usage: python benchmarks/bench_interval_binding.py [--quick] [--repeat R] [--out DIR] [--no-docs]
"""
from __future__ import annotations

import argparse
import os
import platform
import statistics
import sys
import time

import numpy as np

import wavetensor as wt
from wavetensor import _blocks, _engine, _interval_slide
from wavetensor._atomic import write_json
from wavetensor._interval import interval_steps

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from _docblocks import load_line, replace_block  # noqa: E402

MIXES = [("haar", "db3", "db3"), ("db3", "db3", "db3"), ("haar", "coif5", "sym5")]
SHAPES = [(64,), (256,), (1024,), (16, 16), (32, 32), (6, 32, 32), (64, 64)]
QUICK_SHAPES = [(64,), (256,), (16, 16), (6, 32, 32)]
MATERIALISE_MAX = 30_000_000


def _clear():
    for fn in (_blocks.item_rows, _blocks.prototype, _blocks.support_arc,
               _interval_slide.interior_translates, _interval_slide.boundary_functions):
        fn.cache_clear()


_KERNEL_ROUTE = _engine.BranchTable._compute_explicit_many


def _sum_route(table, keys):
    """The explicit branches summed in numpy, entry by entry (the route before)."""
    return [(*_engine.explicit_branch(k, table.n, table.drop, slide=False),
             np.array([lev for _, _, lev in k], dtype=np.intc), -1) for k in keys]


def _build(fams, shape, boundary, route=_KERNEL_ROUTE):
    _clear()
    _engine.BranchTable._compute_explicit_many = route
    try:
        t0 = time.perf_counter()
        T = wt.binding_tensor(fams, shape, cache=False, boundary=boundary)
        return time.perf_counter() - t0, T
    finally:
        _engine.BranchTable._compute_explicit_many = _KERNEL_ROUTE


def _median(fn, repeat):
    times, out = [], None
    for _ in range(repeat):
        t0 = time.perf_counter()
        out = fn()
        times.append(time.perf_counter() - t0)
    return statistics.median(times), out


def measure(fams, shape, boundary, repeat, rng):
    n = shape[-1]
    for f in set(fams):                               # one-off per process: warm it
        interval_steps(f, n, n.bit_length() - 1)
    builds, sums = [], []
    T = None
    for _ in range(repeat):
        t, T = _build(fams, shape, boundary)
        builds.append(t)
        if boundary == "interval":                 # the route before, interleaved
            sums.append(_build(fams, shape, boundary, _sum_route)[0])
    st = T.stats
    row = {"families": list(fams), "shape": list(shape), "boundary": boundary,
           "build_s_median": statistics.median(builds), "build_s": builds,
           "branches": st["branches"], "branch_entries": st["entries"], "nnz": T.nnz,
           "ops": st["ops"]}
    if sums:
        row.update(build_sum_s_median=statistics.median(sums), build_sum_s=sums)
    if T.nnz <= MATERIALISE_MAX:
        row["materialise_s"] = _median(lambda: wt.binding_tensor(
            fams, shape, cache=False, boundary=boundary).coords, 1)[0]
    if len(shape) == 3:
        N = T.shape[0]
        for k in (16, 128):
            L = np.zeros((N, 3))
            L[rng.choice(N, size=k, replace=False)] = rng.standard_normal((k, 3))
            T.contract_channels(L, axis=2)            # warm
            row[f"contract_{k}_s"] = _median(lambda L=L: T.contract_channels(L, axis=2),
                                             repeat)[0]
    return row


def render(doc):
    """The ratio table of docs/interval.md: per grid, the range over the mixes."""
    by_shape = {}
    for row in doc["rows"]:
        if "ratio" in row:
            by_shape.setdefault(tuple(row["ratio"]["shape"]), []).append(row["ratio"])
    periodic = {}
    for row in doc["rows"]:
        if row.get("boundary") == "periodic":
            periodic.setdefault(tuple(row["shape"]), []).append(row["build_s_median"])

    def span(vals, fmt="{:.1f}"):
        lo, hi = min(vals), max(vals)
        return fmt.format(lo) + ("" if fmt.format(lo) == fmt.format(hi) else "–" + fmt.format(hi))
    lines = ["| grid | build, interval ÷ periodic | numpy sum ÷ kernel route (interval build) "
             "| branch entries stored | nonzeros |",
             "|---|---|---|---|---|"]
    for shape, rs in by_shape.items():
        name = ("1-D " if len(shape) == 1 else "2-D " if len(shape) == 2 else "cube ") + \
            "×".join(map(str, shape))
        lines.append(f"| {name} | {span([r['build_interval_over_periodic'] for r in rs])}× | "
                     f"{span([r['build_sum_over_kernel'] for r in rs])}× | "
                     f"{span([r['entries_interval_over_periodic'] for r in rs])}× | "
                     f"{span([r['nnz_interval_over_periodic'] for r in rs], '{:.2f}')}× |")
    mixes = ", ".join("/".join(m) for m in MIXES)
    contract = [r for rs in by_shape.values() for r in rs if "contract_16_interval_over_periodic" in r]
    if contract:
        lines.append("")
        lines.append("Contracting a 3-channel lighting of 16 / 128 coefficients on cube maps "
                     "(`contract_channels`), interval ÷ periodic: "
                     f"{span([r['contract_16_interval_over_periodic'] for r in contract])}× / "
                     f"{span([r['contract_128_interval_over_periodic'] for r in contract])}×.")
    return "\n".join(lines) + (
        f"\n\n(mixes {mixes}; `benchmarks/results/interval_binding.json`, medians of "
        f"{doc['repeat']}, back to back in one process, {load_line(doc)}.)")


def main(argv=None):
    here = os.path.dirname(os.path.abspath(__file__))
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="fewer, smaller grids")
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--out", default=os.path.join(here, "results"))
    ap.add_argument("--no-docs", action="store_true", help="write the JSON only")
    args = ap.parse_args(argv)
    load_start = list(os.getloadavg())
    rng = np.random.default_rng(0)
    rows = []
    for shape in QUICK_SHAPES if args.quick else SHAPES:
        for fams in MIXES:
            pair = {}
            for boundary in ("periodic", "interval"):
                pair[boundary] = measure(fams, shape, boundary, args.repeat, rng)
                rows.append(pair[boundary])
            p, q = pair["periodic"], pair["interval"]
            ratio = {"families": list(fams), "shape": list(shape),
                     "build_interval_over_periodic": q["build_s_median"] / p["build_s_median"],
                     "nnz_interval_over_periodic": q["nnz"] / p["nnz"],
                     "entries_interval_over_periodic": q["branch_entries"] / p["branch_entries"],
                     "build_sum_over_kernel": q["build_sum_s_median"] / q["build_s_median"]}
            for k in (16, 128):
                if f"contract_{k}_s" in p:
                    ratio[f"contract_{k}_interval_over_periodic"] = \
                        q[f"contract_{k}_s"] / p[f"contract_{k}_s"]
            rows.append({"ratio": ratio})
            print(f"{'x'.join(map(str, shape)):>9} {'/'.join(fams):<16} build "
                  f"{p['build_s_median'] * 1e3:8.1f} -> {q['build_s_median'] * 1e3:8.1f} ms "
                  f"({ratio['build_interval_over_periodic']:.1f}x; numpy sum "
                  f"{q['build_sum_s_median'] * 1e3:.1f} ms)  nnz {p['nnz']:.3g} -> "
                  f"{q['nnz']:.3g}  entries {p['branch_entries']} -> {q['branch_entries']}",
                  flush=True)
    doc = {"machine": {"platform": platform.platform(), "cpus": os.cpu_count(),
                       "python": sys.version.split()[0], "loadavg_start": load_start,
                       "loadavg_end": list(os.getloadavg())},
           "repeat": args.repeat, "quick": args.quick,
           "note": "medians, back to back in one process on a shared machine: compare ratios",
           "rows": rows}
    path = os.path.join(args.out, "interval_binding.json")
    write_json(path, doc, indent=1)
    print(f"wrote {path}")
    if not (args.no_docs or args.quick):
        replace_block(os.path.join(os.path.dirname(here), "docs", "interval.md"),
                      "interval-build", render(doc))


if __name__ == "__main__":
    main()
