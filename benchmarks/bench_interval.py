"""Boundary-adapted (interval) wavelets against the periodized ones: construction, accuracy,
compression and speed.

For each family: the largest orthogonality defect of its steps (n = 64 and 1024), the
nonzeros per row (locality), the one-off construction time at n = 1024, and the N-term
approximation error of a smooth non-periodic 1-D signal (12 kept coefficients).  On the
built-in cube maps (6 x 32 x 32): the relative L2 of the lighting truncated to K coefficients
for Haar and for D6 / Sym5 / Coif5, periodized and on the interval.  Transform speed: a batch
of 1,000 cube maps (6 x 32 x 32), interval against periodized (both C kernels), medians of 5.

Writes benchmarks/results/interval.json, docs/figures/interval_compression.png and
docs/figures/interval_functions.png (the functions at the left edge, periodized and interval).

It also rewrites the generated tables of docs/interval.md from that JSON.

Usage: python benchmarks/bench_interval.py
       python benchmarks/bench_interval.py --accuracy-only --json PATH   # no timings, no docs
       (the cross-kernel check: the same accuracy numbers under every OPENBLAS_CORETYPE)
"""
from __future__ import annotations

import argparse
import os
import statistics
import sys
import time

import numpy as np

import wavetensor as wt
from wavetensor._atomic import write_json
from wavetensor._interval import interval_steps
from wavetensor.relight._envmap import sky_envmap, sun_envmap
from wavetensor.relight._relighter import truncate_global

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from _docblocks import load_line, replace_block  # noqa: E402

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
FAMILIES = ["haar", "db2", "db3", "db4", "sym5", "sym10", "coif1", "coif2", "coif5", "db10"]
BUDGETS = [8, 16, 32, 64, 128, 256, 512, 1024]


def construction():
    out = {}
    for fam in FAMILIES:
        rec = {}
        for n in (64, 1024):
            interval_steps.cache_clear()
            t0 = time.perf_counter()
            steps = interval_steps(fam, n, n.bit_length() - 1)
            rec[f"build_s_{n}"] = time.perf_counter() - t0
            rec[f"defect_{n}"] = max(float(np.abs(s.dense() @ s.dense().T
                                                  - np.eye(s.m)).max()) for s in steps)
            rec[f"nnz_per_row_{n}"] = max(len(s.vals) / s.m for s in steps)
        rec["filter_length"] = wt.get_family(fam).filter_length
        rec["boundary_rows_per_end"] = list(interval_steps(fam, 1024, 10)[0].n_boundary)
        out[fam] = rec
    return out


def smooth_1d():
    n = 256
    x = np.exp(np.linspace(0.0, 2.0, n)) + np.sin(np.linspace(0.0, 3.0, n))
    out = {}
    for fam in FAMILIES:
        out[fam] = {}
        for boundary in ("periodic", "interval"):
            c = wt.forward(x, fam, boundary=boundary)
            keep = np.argsort(-np.abs(c))[:12]
            ck = np.zeros_like(c)
            ck[keep] = c[keep]
            y = wt.inverse(ck, fam, shape=(n,), boundary=boundary)
            out[fam][boundary] = float(np.linalg.norm(y - x) / np.linalg.norm(x))
    return out


def lighting(n=32):
    maps = {"sky": sky_envmap(n), "sun": sun_envmap(n)}
    out = {}
    for mp, L in maps.items():
        out[mp] = {}
        X = np.moveaxis(L, -1, 0)
        for fam in ("haar", "db3", "sym5", "coif5"):
            for boundary in (("periodic",) if fam == "haar" else ("periodic", "interval")):
                c = wt.forward(X, fam, shape=(6, n, n), boundary=boundary).T
                errs = {}
                for b in BUDGETS:
                    y = wt.inverse(truncate_global(c, b).T, fam, shape=(6, n, n),
                                   boundary=boundary)
                    errs[str(b)] = float(np.linalg.norm(y - X) / np.linalg.norm(X))
                out[mp][fam if fam == "haar" else f"{fam}:{boundary}"] = errs
    return out


def speed(n=32, batch=1000, repeats=5):
    x = np.random.default_rng(0).standard_normal((batch, 6, n, n))
    out = {}
    for fam in ("db3", "sym5", "coif5"):
        interval_steps(fam, n, n.bit_length() - 1)          # built once, not timed
        rec = {}
        for boundary in ("periodic", "interval"):
            ts = []
            for _ in range(repeats):
                t0 = time.perf_counter()
                wt.forward(x, fam, shape=(6, n, n), boundary=boundary)
                ts.append(time.perf_counter() - t0)
            rec[f"{boundary}_s"] = statistics.median(ts)
        rec["ratio_interval_over_periodic"] = rec["interval_s"] / rec["periodic_s"]
        out[fam] = rec
    return out


def chart(light, path):
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    fig = Figure(figsize=(11, 4.2), dpi=130)
    FigureCanvasAgg(fig)
    axes = fig.subplots(1, 2)
    style = {"haar": ("#d62728", "o", "-"), "db3": ("#1f77b4", "^", None),
             "sym5": ("#2ca02c", "D", None), "coif5": ("#9467bd", "s", None)}
    for ax, (mp, rows) in zip(axes, light.items()):
        for key, errs in rows.items():
            fam, _, boundary = key.partition(":")
            col, mk, ls = style[fam]
            ls = ls or ("--" if boundary == "periodic" else "-")
            label = "Haar" if fam == "haar" else f"{wt.get_family(fam).name} {boundary}"
            ax.plot([int(b) for b in errs], list(errs.values()), color=col, marker=mk,
                    linestyle=ls, label=label, markersize=4,
                    alpha=0.55 if boundary == "periodic" else 1.0)
        ax.set_xscale("log", base=2)
        ax.set_yscale("log")
        ax.set_xlabel("lighting coefficients kept (6 x 32 x 32 cube map)")
        ax.set_ylabel("relative L2 of the truncated lighting")
        ax.set_title(f"{mp} map")
        ax.grid(True, which="both", alpha=0.3)
        ax.legend(fontsize=7)
    fig.suptitle("Periodized (dashed) vs boundary-adapted (solid) smooth wavelets per cube face",
                 fontsize=10)
    fig.tight_layout()
    fig.savefig(path)


def basis_figure(path, n=64):
    """The first functions of a fine and a coarse level, periodized and on the interval: the
    periodized ones wrap to the right end; the interval ones are local boundary functions at
    fine levels and smooth whole-interval modes at the short coarse levels."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    x = np.arange(n)
    fig = Figure(figsize=(11, 5.2), dpi=130)
    FigureCanvasAgg(fig)
    axes = fig.subplots(2, 2, sharex=True)
    # canonical 1-D order: [cA (n >> J), cD coarsest, ..., cD finest]; level-l block starts
    # at n >> l and holds n >> l functions (l = 1 finest)
    for col, boundary in enumerate(("periodic", "interval")):
        W = wt.basis_matrix("db3", n, boundary=boundary)
        for row, (level, label) in enumerate(((1, "finest wavelets"),
                                              (3, "wavelets 2 levels coarser"))):
            ax = axes[row, col]
            start = n >> level
            for k in range(4):
                ax.plot(x, W[start + k], lw=1.1, label=f"function {k} of the level")
            ax.set_title(f"D6 {boundary}: {label}, the first four", fontsize=9)
            ax.grid(True, alpha=0.3)
            if row == 1:
                ax.set_xlabel("sample")
        axes[0, col].legend(fontsize=6.5, loc="upper center")
    fig.suptitle("Periodized D6 functions at the left edge wrap to the right end (a jump for any "
                 "non-periodic signal). Interval D6 never wraps: local boundary functions at fine "
                 "levels,\nsmooth whole-interval modes where the interval is too short to separate "
                 "its two ends (here 16 coefficients)", fontsize=9)
    fig.tight_layout()
    fig.savefig(path)


def _g(x):
    return f"{x:.1e}" if x < 0.01 else f"{x:.3f}"


def docs_tables(doc):
    """The tables of docs/interval.md, rendered from the JSON."""
    names = {"db3": "db3 (D6)"}
    rows = ["| family | orthogonality defect (n = 1024) | nonzeros per row | build at n = 1024 "
            "| 12-term error of a smooth ramp, periodized → interval |", "|---|---|---|---|---|"]
    for fam, r in doc["construction"].items():
        s = doc["smooth_1d_12_terms"][fam]
        rows.append(f"| {names.get(fam, fam)} | {r['defect_1024']:.1e} | "
                    f"{r['nnz_per_row_1024']:.1f} | {r['build_s_1024']:.2f} s | "
                    f"{s['periodic']:.1e} → {s['interval']:.1e} |")
    construction = "\n".join(rows)
    light = doc["lighting_relative_l2"]
    cols = [("haar", "Haar"), ("db3:periodic", "D6 periodized"), ("db3:interval", "D6 interval"),
            ("sym5:interval", "Sym5 interval"), ("coif5:interval", "Coif5 interval")]
    rows = ["| map | " + " | ".join(c for _, c in cols) + " |", "|---" * (len(cols) + 1) + "|"]
    for mp, label in (("sky", "sky (smooth)"), ("sun", "sun (sharp)")):
        cells = [" / ".join(_g(light[mp][key][b]) for b in ("16", "64", "128", "256"))
                 for key, _ in cols]
        rows.append(f"| {label} | " + " | ".join(cells) + " |")
    lighting_table = "\n".join(rows)
    sp = doc.get("speed_1000_cube_maps")
    speed_text = ""
    if sp:
        lo = min(r["ratio_interval_over_periodic"] for r in sp.values())
        hi = max(r["ratio_interval_over_periodic"] for r in sp.values())
        each = ", ".join(f"{f} {r['interval_s']:.2f} vs {r['periodic_s']:.2f} s"
                         for f, r in sp.items())
        speed_text = (f"Speed (1,000 cube maps of 6×32×32, medians of 5, both C kernels; "
                      f"{load_line(doc)}): the interval transform takes {lo:.1f}–{hi:.1f}× the "
                      f"periodized one ({each}).")
    return construction, lighting_table, speed_text


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--accuracy-only", action="store_true",
                    help="only the accuracy numbers (no timings, figures or docs)")
    ap.add_argument("--json", help="write the JSON here instead of benchmarks/results/")
    args = ap.parse_args(argv)
    t0 = time.perf_counter()
    doc = {"machine": {"cpu_count": os.cpu_count(), "loadavg_start": list(os.getloadavg()),
                       "OPENBLAS_CORETYPE": os.environ.get("OPENBLAS_CORETYPE")}}
    if args.accuracy_only:
        doc.update({"defects_64": {f: max(float(np.abs(s.dense() @ s.dense().T
                                                        - np.eye(s.m)).max())
                                          for s in interval_steps(f, 64, 6))
                                   for f in FAMILIES},
                    "smooth_1d_12_terms": smooth_1d(), "lighting_relative_l2": lighting()})
    else:
        doc.update({"construction": construction(), "smooth_1d_12_terms": smooth_1d(),
                    "lighting_relative_l2": lighting(), "speed_1000_cube_maps": speed()})
    doc["wall_s"] = time.perf_counter() - t0
    doc["machine"]["loadavg_end"] = list(os.getloadavg())
    res = args.json or os.path.join(ROOT, "benchmarks", "results", "interval.json")
    write_json(res, doc)
    if args.accuracy_only:
        print(f"wrote {res} ({doc['wall_s']:.0f} s)")
        return
    fig = os.path.join(ROOT, "docs", "figures", "interval_compression.png")
    chart(doc["lighting_relative_l2"], fig)
    basis_figure(os.path.join(ROOT, "docs", "figures", "interval_functions.png"))
    construction_table, lighting_table, speed_text = docs_tables(doc)
    md = os.path.join(ROOT, "docs", "interval.md")
    replace_block(md, "interval-construction", construction_table)
    replace_block(md, "interval-lighting", lighting_table)
    replace_block(md, "interval-speed", speed_text)
    for fam, r in doc["construction"].items():
        s = doc["smooth_1d_12_terms"][fam]
        print(f"{fam:<7} defect {r['defect_1024']:.1e}  nnz/row {r['nnz_per_row_1024']:5.1f}  "
              f"build {r['build_s_1024']:5.2f} s  12-term error periodic {s['periodic']:.2e} "
              f"interval {s['interval']:.2e}")
    print(f"wrote {res}, {fig} and the tables of {md} ({doc['wall_s']:.0f} s)")


if __name__ == "__main__":
    main()
