#!/usr/bin/env python
"""Sampled quadrature (the paper's method) against the exact continuous binding tensor.

For each family mix, on a 1-D grid of n = 16 samples (full depth), the continuous tensor
C_ijk = ∫ Ψ_i Ψ_j Ψ_k is computed exactly from connection coefficients
(``wt.binding_tensor(..., mode="continuous")``) and by sampled quadrature
(``wt.quadrature_tensor``: every basis function cascaded to a grid q times finer, products
summed) for q = 2, 4, …, 256.  Reported per mix and q: the max abs error, the error relative
to max|C|, and the time; per mix: the convergence order, the slope of log(error) against
log(q) fitted on the asymptotic range q >= 16 (also on all q, and on the last octave
alone, for comparison).  A mix whose
error stays at round-off (Haar: piecewise-constant functions are sampled exactly) is reported
as exact, with no order.

Outputs ``OUT/quadrature.json`` (default ``benchmarks/results``) and the log-log chart
``docs/figures/quadrature_convergence.png`` (``OUT/quadrature_convergence.png`` with
``--quick``, so that a smoke run does not replace the published figure; ``--figure``
overrides).

Run:  python benchmarks/bench_quadrature.py            # full, a few seconds
      python benchmarks/bench_quadrature.py --quick    # q up to 64
"""
from __future__ import annotations

import argparse
import datetime
import math
import os
import platform
import sys
import time

import numpy as np

import wavetensor as wt
from wavetensor._atomic import write_json

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
DEFAULT_OUT = os.path.join(ROOT, "benchmarks", "results")
DEFAULT_FIGURE = os.path.join(ROOT, "docs", "figures", "quadrature_convergence.png")

MIXES = [("haar", "haar", "haar"), ("db2", "db2", "db2"), ("db3", "db3", "db3"),
         ("haar", "db3", "db2"), ("coif5", "sym5", "haar"), ("db2", "coif1", "sym5")]
FULL_Q = [2, 4, 8, 16, 32, 64, 128, 256]
QUICK_Q = [2, 4, 8, 16, 32, 64]
FIT_FROM = 16            # asymptotic range for the headline order
EXACT_BELOW = 1e-13      # relative error at or below this counts as exact (round-off)


def label(mix):
    if len(set(mix)) == 1:
        return f"{mix[0]}³"
    return "(" + ", ".join(mix) + ")"


def fit_order(qs, errs):
    """Slope of -log(err) against log(q) by least squares (None when < 2 usable points)."""
    qs = np.asarray(qs, dtype=float)
    errs = np.asarray(errs, dtype=float)
    ok = errs > 0
    if ok.sum() < 2:
        return None
    return float(-np.polyfit(np.log(qs[ok]), np.log(errs[ok]), 1)[0])


def _timed(fn, repeat):
    best = math.inf
    out = None
    for _ in range(repeat):
        t0 = time.perf_counter()
        out = fn()
        best = min(best, time.perf_counter() - t0)
    return out, best


def bench_mix(mix, n, qs, repeat):
    # The exact tensor: built fresh each run (no cache), dense for the comparison.
    exact, t_exact = _timed(lambda: wt.binding_tensor(mix, (n,), mode="continuous").todense(),
                            repeat)
    scale = float(np.abs(exact).max())
    rows = []
    for q in qs:
        approx, t_q = _timed(lambda q=q: wt.quadrature_tensor(mix, (n,), q), repeat)
        err = float(np.abs(approx - exact).max())
        rows.append({"oversample": q, "max_abs_error": err, "max_rel_error": err / scale,
                     "time_s": t_q})
    rel = [r["max_rel_error"] for r in rows]
    exact_flag = max(rel) <= EXACT_BELOW
    asym = [(r["oversample"], r["max_abs_error"]) for r in rows if r["oversample"] >= FIT_FROM]
    order = None if exact_flag else fit_order(*zip(*asym)) if len(asym) >= 2 else None
    order_all = None if exact_flag else fit_order(qs, [r["max_abs_error"] for r in rows])
    last = None if exact_flag else fit_order(qs[-2:], [r["max_abs_error"] for r in rows[-2:]])
    return {"families": list(mix), "label": label(mix), "exact": exact_flag,
            "order": order, "order_all_q": order_all, "order_last_octave": last,
            "max_abs_C": scale, "exact_time_s": t_exact, "results": rows}


def environment():
    return {
        "python": platform.python_version(),
        "platform": platform.platform(),
        "machine": platform.machine(),
        "cpu_count": os.cpu_count(),
        "numpy": np.__version__,
        "wavetensor": wt.__version__,
        "date": datetime.datetime.now(datetime.timezone.utc).isoformat(timespec="seconds"),
    }


def order_text(entry):
    if entry["exact"]:
        return "exact"
    return f"{entry['order']:.2f}" if entry["order"] is not None else "n/a"


def print_table(doc, file=sys.stdout):
    qs = doc["oversampling"]
    head = (f"{'mix':<24}" + "".join(f"{'q=' + str(q):>10}" for q in qs) + f"{'order':>8}"
            f"{'last':>7}")
    print(head, file=file)
    print("-" * len(head), file=file)
    for e in doc["mixes"]:
        cells = "".join(f"{r['max_abs_error']:>10.2e}" for r in e["results"])
        last = "" if e["order_last_octave"] is None else f"{e['order_last_octave']:.2f}"
        print(f"{e['label']:<24}{cells}{order_text(e):>8}{last:>7}", file=file)


def plot(doc, path):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    floor = 1e-17
    fig, ax = plt.subplots(figsize=(6.6, 4.6), dpi=120)
    for e in doc["mixes"]:
        qs = [r["oversample"] for r in e["results"]]
        errs = [max(r["max_abs_error"], floor) for r in e["results"]]
        text = "exact (round-off)" if e["exact"] else f"order {e['order']:.2f}"
        ax.loglog(qs, errs, marker="o", markersize=3.5, linewidth=1.4,
                  linestyle="--" if e["exact"] else "-", label=f"{e['label']}: {text}")
    qs = np.asarray(doc["oversampling"], dtype=float)
    for p, style in ((1, ":"), (2, "-.")):
        ref = 0.5 * (qs / qs[0]) ** (-p)
        ax.loglog(qs, ref, color="grey", linestyle=style, linewidth=0.9,
                  label=f"slope −{p} (reference)")
    ax.set_xscale("log", base=2)
    ax.set_xlabel("oversampling q (fine samples per grid cell)")
    ax.set_ylabel("max |C_quadrature − C_exact|")
    ax.set_title(f"Sampled quadrature vs exact continuous binding tensor (1-D, n = {doc['n']})",
                 fontsize=9)
    ax.grid(True, which="both", alpha=0.25)
    ax.legend(fontsize=7, loc="lower left")
    fig.tight_layout()
    os.makedirs(os.path.dirname(os.path.abspath(path)), exist_ok=True)
    fig.savefig(path)
    plt.close(fig)


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0],
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--quick", action="store_true", help="oversampling only up to 64")
    parser.add_argument("--out", default=DEFAULT_OUT, metavar="DIR",
                        help="directory for quadrature.json (default benchmarks/results)")
    parser.add_argument("--figure", default=None, metavar="PNG",
                        help="chart path (default docs/figures/quadrature_convergence.png; "
                             "OUT/quadrature_convergence.png with --quick)")
    parser.add_argument("--n", type=int, default=16, help="1-D grid size (default 16)")
    parser.add_argument("--repeat", type=int, default=3, help="timed runs per case (best of)")
    args = parser.parse_args(argv)

    qs = QUICK_Q if args.quick else FULL_Q
    t0 = time.perf_counter()
    entries = [bench_mix(mix, args.n, qs, args.repeat) for mix in MIXES]
    doc = {
        "benchmark": "bench_quadrature",
        "quick": bool(args.quick),
        "description": ("max abs error of wt.quadrature_tensor (basis functions cascaded q "
                        "times finer, products summed with weight 1/(n q)) against the exact "
                        "continuous tensor wt.binding_tensor(mode='continuous'); order = "
                        f"slope of -log(error) vs log(q) for q >= {FIT_FROM}; times are best "
                        "of repeat runs"),
        "n": args.n,
        "grid": [args.n],
        "levels": int(math.log2(args.n)),
        "oversampling": qs,
        "fit_from": FIT_FROM,
        "repeat": args.repeat,
        "mixes": entries,
        "elapsed_s": None,
        "environment": environment(),
    }
    doc["elapsed_s"] = time.perf_counter() - t0
    os.makedirs(args.out, exist_ok=True)
    json_path = os.path.join(args.out, "quadrature.json")
    write_json(json_path, doc, indent=1)
    figure = args.figure or (os.path.join(args.out, "quadrature_convergence.png") if args.quick
                             else DEFAULT_FIGURE)
    plot(doc, figure)
    print_table(doc)
    print(f"\nwrote {os.path.relpath(json_path)} and {os.path.relpath(figure)} "
          f"in {doc['elapsed_s']:.1f} s")
    return 0


if __name__ == "__main__":
    sys.exit(main())
