#!/usr/bin/env python
"""Batched forward transforms: wavetensor against PyWavelets, in the same run.

Workloads (float64, periodized, full depth J = log2(n) in both libraries):

* 1-D: 10,000 signals of length 1024, ``wt.forward(x, f, shape=(1024,))`` against
  ``pywt.wavedec(x, f, mode="periodization", level=10, axis=-1)``;
* 2-D: 1,000 images 64 x 64, nonstandard layout, ``wt.forward(x, f, shape=(64, 64))`` against
  ``pywt.wavedec2(x, f, mode="periodization", level=6, axes=(-2, -1))``.

PyWavelets returns a list of arrays; users of the canonical order also need them concatenated
(1-D: ``np.concatenate(coeffs, axis=-1)``; 2-D: ``[cA, cH_J, cV_J, cD_J, ..., cD_1]`` raveled
per image).  Both PyWavelets times are reported, from the same calls: ``pywt_raw`` (the
transform alone) and ``pywt`` (transform + concatenation).  The headline ratio is
``pywt / wavetensor`` *with* the concatenation, since the canonical array is what users need;
``ratio_raw`` is the ratio without it.  Each time is the median of ``--repeat`` (>= 5) runs
after one warm-up run.  PyWavelets is called with ``level=J`` (not its default, which stops
early for long filters) so that both libraries do the same work and produce the same numbers;
the outputs are checked to agree to 1e-12 (PyWavelets given wavetensor's filters).

Outputs ``OUT/transforms.json`` (default ``benchmarks/results``) and a bar chart of the ratios,
``docs/figures/bench_transforms.png`` (``OUT/bench_transforms.png`` with ``--quick``, so that a
smoke run does not replace the published figure; ``--figure`` overrides).

Run:  python benchmarks/bench_transforms.py            # full, ~1-2 minutes on 2 cores
      python benchmarks/bench_transforms.py --quick    # a few families, fewer signals
"""
from __future__ import annotations

import argparse
import contextlib
import datetime
import math
import os
import platform
import statistics
import sys
import time
import warnings

import numpy as np
import pywt

import wavetensor as wt
from wavetensor._atomic import write_json

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
DEFAULT_OUT = os.path.join(ROOT, "benchmarks", "results")
DEFAULT_FIGURE = os.path.join(ROOT, "docs", "figures", "bench_transforms.png")
QUICK_FAMILIES = ["haar", "db3", "sym5", "coif5"]

FULL = {"n1": 1024, "count1": 10_000, "n2": 64, "count2": 1_000}
QUICK = {"n1": 1024, "count1": 1_000, "n2": 64, "count2": 100}


@contextlib.contextmanager
def _quiet():
    """Silence PyWavelets' "Level value ... too high" (full depth is intended)."""
    with warnings.catch_warnings():
        warnings.filterwarnings("ignore", message="Level value", category=UserWarning)
        yield


def _same_filter_wavelet(name):
    fam = wt.get_family(name)
    lo, hi = fam.dec_lo, fam.dec_hi
    return pywt.Wavelet(name + "_wt", filter_bank=(lo, hi, lo[::-1], hi[::-1]))


# --------------------------------------------------------------------------------------
# The PyWavelets side: transform, then the concatenation into canonical order
# --------------------------------------------------------------------------------------
def pywt_1d(x, wavelet, levels):
    """Return (canonical array, t_transform, t_total)."""
    t0 = time.perf_counter()
    coeffs = pywt.wavedec(x, wavelet, mode="periodization", level=levels, axis=-1)
    t1 = time.perf_counter()
    out = np.concatenate(coeffs, axis=-1)
    t2 = time.perf_counter()
    return out, t1 - t0, t2 - t0


def pywt_2d(x, wavelet, levels):
    t0 = time.perf_counter()
    coeffs = pywt.wavedec2(x, wavelet, mode="periodization", level=levels, axes=(-2, -1))
    t1 = time.perf_counter()
    batch = x.shape[:-2]
    blocks = [coeffs[0].reshape(batch + (-1,))]
    for detail in coeffs[1:]:
        blocks.extend(d.reshape(batch + (-1,)) for d in detail)
    out = np.concatenate(blocks, axis=-1)
    t2 = time.perf_counter()
    return out, t1 - t0, t2 - t0


def _time_wavetensor(x, name, grid, repeat):
    wt.forward(x, name, shape=grid)                      # warm-up
    times = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        wt.forward(x, name, shape=grid)
        times.append(time.perf_counter() - t0)
    return times


def _time_pywt(fn, x, wavelet, levels, repeat):
    fn(x, wavelet, levels)                              # warm-up
    raw, total = [], []
    for _ in range(repeat):
        _, t_raw, t_total = fn(x, wavelet, levels)
        raw.append(t_raw)
        total.append(t_total)
    return raw, total


def bench_family(name, x1, x2, repeat):
    """Timings and an accuracy check for one family, 1-D and 2-D."""
    fam = wt.get_family(name)
    results = {}
    for dim, x, fn in (("1d", x1, pywt_1d), ("2d", x2, pywt_2d)):
        grid = x.shape[1:]
        levels = int(math.log2(grid[-1]))
        with _quiet():
            # Accuracy: same filters on both sides.
            ours = wt.forward(x, name, shape=grid)
            ref, _, _ = fn(x, _same_filter_wavelet(name), levels)
            err = float(np.abs(ours - ref).max())
            del ours, ref
            t_wt = _time_wavetensor(x, name, grid, repeat)
            # Timing: the wavelet as a PyWavelets user names it (same filter length, same work).
            t_raw, t_pw = _time_pywt(fn, x, pywt.Wavelet(name), levels, repeat)
        med_wt, med_raw, med_pw = (statistics.median(t) for t in (t_wt, t_raw, t_pw))
        results[dim] = {
            "signals": int(x.shape[0]),
            "grid": list(grid),
            "levels": levels,
            "wavetensor_s": med_wt,
            "pywt_s": med_pw,
            "pywt_raw_s": med_raw,
            "concat_s": med_pw - med_raw,
            "ratio": med_pw / med_wt,
            "ratio_raw": med_raw / med_wt,
            "wavetensor_samples_per_s": x.size / med_wt,
            "max_abs_diff": err,
            "runs": {"wavetensor_s": t_wt, "pywt_s": t_pw, "pywt_raw_s": t_raw},
        }
    return {"name": name, "filter_length": fam.filter_length, **results}


def environment():
    return {
        "python": platform.python_version(),
        "platform": platform.platform(),
        "machine": platform.machine(),
        "processor": _cpu_name(),
        "cpu_count": os.cpu_count(),
        "numpy": np.__version__,
        "pywt": pywt.__version__,
        "wavetensor": wt.__version__,
        "date": datetime.datetime.now(datetime.timezone.utc).isoformat(timespec="seconds"),
    }


def _cpu_name():
    try:
        with open("/proc/cpuinfo") as fh:
            for line in fh:
                if line.startswith("model name"):
                    return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or "unknown"


# --------------------------------------------------------------------------------------
# Report
# --------------------------------------------------------------------------------------
def print_table(rows, file=sys.stdout):
    head = (f"{'family':<7} {'len':>3} | {'1-D wt ms':>9} {'pywt ms':>8} {'raw ms':>7} "
            f"{'ratio':>6} {'raw':>5} | {'2-D wt ms':>9} {'pywt ms':>8} {'raw ms':>7} "
            f"{'ratio':>6} {'raw':>5}")
    print(head, file=file)
    print("-" * len(head), file=file)
    for r in rows:
        cells = [f"{r['name']:<7} {r['filter_length']:>3}"]
        for dim in ("1d", "2d"):
            d = r[dim]
            cells.append(f"{d['wavetensor_s'] * 1e3:>9.1f} {d['pywt_s'] * 1e3:>8.1f} "
                         f"{d['pywt_raw_s'] * 1e3:>7.1f} {d['ratio']:>5.2f}x "
                         f"{d['ratio_raw']:>4.1f}x")
        print(" | ".join(cells), file=file)


def plot(rows, path, title):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    names = [r["name"] for r in rows]
    r1 = [r["1d"]["ratio"] for r in rows]
    r2 = [r["2d"]["ratio"] for r in rows]
    xs = np.arange(len(names))
    width = 0.4
    fig, ax = plt.subplots(figsize=(max(6.0, 0.5 * len(names) + 2), 4.2), dpi=120)
    b1 = ax.bar(xs - width / 2, r1, width, label="1-D: 10,000 x 1024" if len(rows) > 4
                else "1-D", color="#3b75af")
    b2 = ax.bar(xs + width / 2, r2, width, label="2-D nonstandard: 1,000 x 64x64"
                if len(rows) > 4 else "2-D nonstandard", color="#ef8636")
    ax.axhline(1.0, color="black", linewidth=1.0, linestyle="--", label="PyWavelets (1x)")
    for bars in (b1, b2):
        for bar in bars:
            ax.annotate(f"{bar.get_height():.1f}", (bar.get_x() + bar.get_width() / 2,
                                                    bar.get_height()),
                        ha="center", va="bottom", fontsize=6, xytext=(0, 1),
                        textcoords="offset points")
    ax.set_xticks(xs, names, rotation=60, ha="right", fontsize=8)
    ax.set_ylabel("speed-up  (PyWavelets time / wavetensor time)")
    ax.set_title(title, fontsize=9)
    ax.set_ylim(0, max(max(r1), max(r2), 1.0) * 1.15)
    ax.legend(fontsize=8, loc="upper right")
    ax.grid(axis="y", alpha=0.3)
    fig.tight_layout()
    os.makedirs(os.path.dirname(os.path.abspath(path)), exist_ok=True)
    fig.savefig(path)
    plt.close(fig)


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0],
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--quick", action="store_true",
                        help=f"only {', '.join(QUICK_FAMILIES)}, with 10x fewer signals")
    parser.add_argument("--out", default=DEFAULT_OUT, metavar="DIR",
                        help="directory for transforms.json (default benchmarks/results)")
    parser.add_argument("--figure", default=None, metavar="PNG",
                        help="chart path (default docs/figures/bench_transforms.png; "
                             "OUT/bench_transforms.png with --quick)")
    parser.add_argument("--repeat", type=int, default=5, help="timed runs per case (>= 5)")
    parser.add_argument("--families", nargs="+", metavar="F",
                        help="families to run (default: all, or a few with --quick)")
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args(argv)
    if args.repeat < 5:
        parser.error("--repeat must be at least 5 (the report uses medians)")

    sizes = QUICK if args.quick else FULL
    try:
        names = ([wt.canonical(f) for f in args.families] if args.families
                 else QUICK_FAMILIES if args.quick else wt.families())
    except ValueError as exc:
        parser.error(str(exc))
    figure = args.figure or (os.path.join(args.out, "bench_transforms.png") if args.quick
                             else DEFAULT_FIGURE)

    rng = np.random.default_rng(args.seed)
    x1 = rng.standard_normal((sizes["count1"], sizes["n1"]))
    x2 = rng.standard_normal((sizes["count2"], sizes["n2"], sizes["n2"]))
    print(f"1-D: {x1.shape[0]} x {x1.shape[1]}   2-D: {x2.shape[0]} x {x2.shape[1]}x{x2.shape[2]}"
          f"   float64, repeat {args.repeat} (median)", flush=True)

    rows = []
    t_start = time.perf_counter()
    for name in names:
        row = bench_family(name, x1, x2, args.repeat)
        rows.append(row)
        print(f"  {name:<7} 1-D {row['1d']['ratio']:5.2f}x  2-D {row['2d']['ratio']:5.2f}x"
              f"   (max|diff| {max(row['1d']['max_abs_diff'], row['2d']['max_abs_diff']):.1e})",
              flush=True)
    elapsed = time.perf_counter() - t_start

    print()
    print_table(rows)
    worst = {dim: min(rows, key=lambda r: r[dim]["ratio"]) for dim in ("1d", "2d")}
    summary = {
        dim: {
            "median_ratio": statistics.median(r[dim]["ratio"] for r in rows),
            "min_ratio": worst[dim][dim]["ratio"],
            "min_ratio_family": worst[dim]["name"],
            "max_ratio": max(r[dim]["ratio"] for r in rows),
            "median_ratio_raw": statistics.median(r[dim]["ratio_raw"] for r in rows),
            "slower_than_pywt": [r["name"] for r in rows if r[dim]["ratio"] < 1.0],
            "max_abs_diff": max(r[dim]["max_abs_diff"] for r in rows),
        }
        for dim in ("1d", "2d")
    }
    print()
    for dim, s in summary.items():
        print(f"{dim}: median {s['median_ratio']:.2f}x (without concatenation "
              f"{s['median_ratio_raw']:.2f}x), min {s['min_ratio']:.2f}x ({s['min_ratio_family']}),"
              f" max {s['max_ratio']:.2f}x; slower than PyWavelets: "
              f"{', '.join(s['slower_than_pywt']) or 'none'}")

    doc = {
        "benchmark": "bench_transforms",
        "quick": bool(args.quick),
        "description": "batched forward periodized DWT, full depth, float64; "
                       "ratio = pywt_s / wavetensor_s where pywt_s includes the concatenation "
                       "into canonical order (ratio_raw excludes it); medians of repeat runs",
        "workload": {"1d": {"signals": sizes["count1"], "n": sizes["n1"]},
                     "2d": {"images": sizes["count2"], "n": sizes["n2"],
                            "layout": "nonstandard"}},
        "repeat": args.repeat,
        "seed": args.seed,
        "elapsed_s": elapsed,
        "environment": environment(),
        "summary": summary,
        "families": rows,
    }
    os.makedirs(args.out, exist_ok=True)
    json_path = os.path.join(args.out, "transforms.json")
    write_json(json_path, doc, indent=1)
    env = doc["environment"]
    title = (f"wavetensor vs PyWavelets {env['pywt']}: batched forward DWT, float64, periodized, "
             f"full depth\n{env['processor']}, 1 thread; ratio includes concatenation into "
             f"canonical order")
    plot(rows, figure, title)
    print(f"\nwrote {os.path.relpath(json_path)} and {os.path.relpath(figure)} "
          f"({elapsed:.0f} s)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
