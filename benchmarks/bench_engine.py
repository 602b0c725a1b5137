"""The binding engine against the strong reference and against the memory-write limit (issue 24).

Everything is measured in this one process, interleaved round by round (so a change in the
shared machine's load hits every method alike), warm, with medians over the rounds:

* ``build``: ``wt.binding_tensor(families, shape, cache=False)`` (branches + combinations);
* ``materialise``: ``T.coords`` and ``T.data`` of that freshly built tensor (sorted COO,
  ``wt_emit_runs``: in order by construction);
* ``previous``: the same materialisation through the previous path
  (``wt_emit_sorted_first``: expand per first index, counting-sort in cache), which the
  package keeps for orders 4 and the standard layout;
* ``write_limit``: ``np.empty`` + ``fill`` of arrays with the dtypes and shapes of
  ``T.coords`` (int64) and ``T.data`` (float64): the cost of writing the result's bytes once,
  page faults included; ``write_limit_int32`` the same with int32 coordinates (what int32
  indices could save at most);
* ``reference``: ``strong_reference_triple_tensor`` (``benchmarks/reference.py``: i <-> j
  symmetry, batched PyWavelets calls, sorted pairs instead of sorted entries), the same COO;
* ``factored_512``: the paper's 512 x 512 D4 triple tensor in factored form (build only).

Writes ``benchmarks/results/engine.json``, ``docs/figures/bench_engine.png`` and the generated
blocks ``engine-speed`` of docs/engine.md and ``readme-engine`` of README.md.

Usage: python benchmarks/bench_engine.py [--rounds R] [--no-docs | --from-json]
"""
from __future__ import annotations

import argparse
import json
import os
import platform
import statistics
import sys
import time

import numpy as np

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, HERE)
from _docblocks import load_line, replace_block  # noqa: E402
from reference import strong_reference_triple_tensor  # noqa: E402

import wavetensor as wt  # noqa: E402
from wavetensor._atomic import write_json  # noqa: E402

ROOT = os.path.dirname(HERE)
RESULT = os.path.join(HERE, "results", "engine.json")
FIGURE = os.path.join(ROOT, "docs", "figures", "bench_engine.png")
# (name, families, shape, reference every k rounds): the two cases of issue 24
CASES = [("1-D n=1024 db3^3", ("db3",) * 3, (1024,), 1),
         ("2-D 32x32 db2^3", ("db2",) * 3, (32, 32), 2)]
TARGETS = {"speedup_vs_reference": 15.0, "materialise_over_write": 3.0}


def _clock(fn):
    t0 = time.perf_counter()
    out = fn()
    return time.perf_counter() - t0, out


def _write(nnz, order, itype):
    c = np.empty((order, nnz), dtype=itype)
    c.fill(1)
    v = np.empty(nnz, dtype=np.float64)
    v.fill(1.0)
    return c, v


def _materialise(T, previous=False):
    if previous:
        T._runs_apply = lambda: False       # the instance only; the class keeps the new path
    t0 = time.perf_counter()
    T.coords, T.data  # noqa: B018 - materialise
    return time.perf_counter() - t0


def measure_case(name, fams, shape, ref_every, rounds):
    s = {k: [] for k in ("build", "materialise", "previous", "write_limit", "write_limit_int32",
                         "reference")}
    nnz = None
    for r in range(rounds):
        tb, T = _clock(lambda: wt.binding_tensor(fams, shape, cache=False))
        s["build"].append(tb)
        s["materialise"].append(_materialise(T))
        nnz = T.nnz
        del T
        T = wt.binding_tensor(fams, shape, cache=False)
        s["previous"].append(_materialise(T, previous=True))
        del T
        s["write_limit"].append(_clock(lambda: _write(nnz, len(fams), np.int64))[0])
        s["write_limit_int32"].append(_clock(lambda: _write(nnz, len(fams), np.int32))[0])
        if r % ref_every == 0:
            tr, out = _clock(lambda: strong_reference_triple_tensor(fams, shape))
            s["reference"].append(tr)
            del out
    med = {k + "_s": statistics.median(v) for k, v in s.items()}
    full = statistics.median([b + m for b, m in zip(s["build"], s["materialise"])])
    full_prev = statistics.median([b + m for b, m in zip(s["build"], s["previous"])])
    med.update(full_s=full, full_previous_s=full_prev)
    return {"name": name, "families": list(fams), "shape": list(shape), "nnz": int(nnz),
            "bytes_written": int(nnz) * (8 * len(fams) + 8), "rounds": rounds,
            "reference_runs": len(s["reference"]), **med,
            "speedup_vs_reference": med["reference_s"] / full,
            "speedup_vs_reference_previous": med["reference_s"] / full_prev,
            "materialise_over_write": med["materialise_s"] / med["write_limit_s"],
            "previous_over_write": med["previous_s"] / med["write_limit_s"],
            "full_over_write": full / med["write_limit_s"],
            "write_int32_over_int64": med["write_limit_int32_s"] / med["write_limit_s"],
            "samples_s": s}


def measure_factored(rounds):
    times = [_clock(lambda: wt.binding_tensor(("db2",) * 3, (512, 512), cache=False))[0]
             for _ in range(rounds)]
    T = wt.binding_tensor(("db2",) * 3, (512, 512), cache=False)
    st = T.stats
    return {"families": ["db2"] * 3, "shape": [512, 512], "build_s": statistics.median(times),
            "samples_s": times, "branches": int(st["branches"]), "entries": int(st["entries"]),
            "ops": int(st["ops"]), "nnz": int(T.nnz)}


def measure_product(rounds, calls=200):
    """``product_integral`` (discrete) against three ``inverse`` calls and the pixel sum it
    amounts to: what its argument checks cost on top (issue 24: 1.65x before)."""
    rng = np.random.default_rng(0)
    out = []
    for shape in [(64,), (32, 32), (6, 16, 16)]:
        fams = ("haar", "db3", "db2")
        F = [rng.standard_normal(int(np.prod(shape))) for _ in fams]

        def integral(F=F, fams=fams, shape=shape):
            return wt.product_integral(F, fams, shape)

        def by_hand(F=F, fams=fams, shape=shape):
            p = None
            for v, f in zip(F, fams):
                x = wt.inverse(v, f, shape)
                p = x if p is None else p * x
            return float(p.sum())
        a, b = [], []
        for _ in range(rounds):
            for fn, acc in ((integral, a), (by_hand, b)):
                t0 = time.perf_counter()
                for _ in range(calls):
                    fn()
                acc.append((time.perf_counter() - t0) / calls)
        out.append({"families": list(fams), "shape": list(shape),
                    "product_integral_s": statistics.median(a),
                    "inverse_and_sum_s": statistics.median(b),
                    "ratio": statistics.median(a) / statistics.median(b)})
    return out


def run(rounds):
    doc = {"machine": {"cpu_count": os.cpu_count(), "python": platform.python_version(),
                       "threads": wt.get_threads(), "loadavg_start": list(os.getloadavg())},
           "wavetensor": wt.__version__, "date": time.strftime("%Y-%m-%d %H:%M UTC", time.gmtime()),
           "targets": TARGETS}
    for _name, fams, shape, _every in CASES:
        wt.binding_tensor(fams, shape, cache=False).coords    # warm: code paths, allocator
    doc["cases"] = [measure_case(*c, rounds) for c in CASES]
    doc["factored_512"] = measure_factored(3)
    doc["product_integral"] = measure_product(rounds)
    doc["machine"]["loadavg_end"] = list(os.getloadavg())
    return doc


def _ms(x):
    return f"{x * 1e3:.0f} ms" if x < 1 else f"{x:.2f} s"


def _int32_saving(c):
    """Fraction of the materialisation that int32 coordinates could save at most: the write
    time they save, over the time materialising takes."""
    return (c["write_limit_s"] - c["write_limit_int32_s"]) / c["materialise_s"]


def render(doc):
    """The docs' generated text: (engine.md table, README sentence)."""
    rows = ["| tensor | nonzeros (bytes of coords + data) | build | materialise | write limit | "
            "engine total | strong reference | speed-up | materialise ÷ write | previous path: "
            "materialise ÷ write, speed-up |",
            "|---|---|---|---|---|---|---|---|---|---|"]
    for c in doc["cases"]:
        rows.append(f"| {c['name'].replace('^3', '³').replace('x', '×')} | {c['nnz']:,} "
                    f"({c['bytes_written'] / 1e6:.0f} MB) | {_ms(c['build_s'])} | "
                    f"{_ms(c['materialise_s'])} | {_ms(c['write_limit_s'])} | {_ms(c['full_s'])} | "
                    f"{_ms(c['reference_s'])} | **{c['speedup_vs_reference']:.1f}×** | "
                    f"**{c['materialise_over_write']:.2f}×** | {c['previous_over_write']:.2f}×, "
                    f"{c['speedup_vs_reference_previous']:.1f}× |")
    f = doc["factored_512"]
    c0 = doc["cases"][0]
    table = "\n".join(rows) + (
        f"\n\nRun of {doc['date']}, `benchmarks/results/engine.json`, medians of "
        f"{c0['rounds']} interleaved rounds in one process ({c0['reference_runs']} and "
        f"{doc['cases'][1]['reference_runs']} of the reference), {doc['machine']['threads']} "
        f"threads, {load_line(doc)}.  Targets (issue 24): speed-up ≥ "
        f"{TARGETS['speedup_vs_reference']:.0f}×, materialise ≤ "
        f"{TARGETS['materialise_over_write']:.0f}× the write limit.  Writing int32 instead of "
        f"int64 coordinates takes {c0['write_int32_over_int64']:.2f}× / "
        f"{doc['cases'][1]['write_int32_over_int64']:.2f}× the time, so int32 indices could "
        f"save at most {_int32_saving(c0):.0%} / {_int32_saving(doc['cases'][1]):.0%} of the "
        f"materialisation: writing int64 is not what limits it, and `coords` stays int64 (its "
        f"documented dtype).\n\nThe paper's 512×512 D4 triple tensor in factored form: "
        f"{f['branches']:,} branches, {f['entries']:.2g} branch entries, {f['ops']:.2g} "
        f"multiply-adds, {f['nnz']:.2g} nonzeros, built in {_ms(f['build_s'])} (median of "
        f"{len(f['samples_s'])}; paper: naive 9.5e14, hierarchical 6.5e10, sliding 3.1e8 "
        f"operations).\n\n`product_integral` (discrete, haar/db3/db2) takes "
        + ", ".join(f"{p['ratio']:.2f}× ({'×'.join(map(str, p['shape']))}, "
                    f"{p['product_integral_s'] * 1e6:.0f} µs)" for p in doc["product_integral"])
        + " the time of the three `inverse` calls and the pixel sum it amounts to: its "
        "arguments are checked once, not again by each inverse.")
    c1 = doc["cases"][1]
    readme = (
        "* **Binding tensors** (`docs/engine.md`, `benchmarks/bench_engine.py`): exact against "
        "brute force (≤ 1e-12) for every tested mix, layout, level count and order 2–4. Against "
        "the strong numpy + PyWavelets reference (`benchmarks/reference.py`: i↔j symmetry, "
        "batched PyWavelets calls over many i): "
        f"build + sorted COO of 1-D n = 1024 db3³ ({c0['nnz'] / 1e6:.1f} M nonzeros, "
        f"{c0['bytes_written'] / 1e6:.0f} MB) in {_ms(c0['full_s'])} against "
        f"{_ms(c0['reference_s'])} ({c0['speedup_vs_reference']:.1f}×), 2-D 32×32 db2³ "
        f"({c1['nnz'] / 1e6:.0f} M nonzeros, {c1['bytes_written'] / 1e6:.0f} MB) in "
        f"{_ms(c1['full_s'])} against {_ms(c1['reference_s'])} "
        f"({c1['speedup_vs_reference']:.1f}×); materialising takes "
        f"{c0['materialise_over_write']:.1f}× / {c1['materialise_over_write']:.1f}× the time of "
        f"writing the same bytes; the paper's 512×512 D4 triple tensor in factored form takes "
        f"{_ms(f['build_s'])} and {f['ops']:.2g} multiply-adds (paper: 9.5e14 naive, 6.5e10 "
        f"hierarchical, 3.1e8 sliding) (`benchmarks/results/engine.json`, run of "
        f"{doc['date']}, medians, {load_line(doc)}); `python benchmarks/guard.py` re-checks "
        f"the ratios in CI.")
    return table, readme


def chart(doc, path):
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    fig = Figure(figsize=(8, 3.6), dpi=110)
    FigureCanvasAgg(fig)
    ax = fig.add_subplot(1, 1, 1)
    keys = [("write_limit_s", "write limit"), ("materialise_s", "materialise"),
            ("previous_s", "materialise, previous path"), ("full_s", "engine total"),
            ("reference_s", "strong reference")]
    width = 0.8 / len(keys)
    for k, (key, label) in enumerate(keys):
        vals = [c[key] for c in doc["cases"]]
        ax.bar(np.arange(len(vals)) + k * width, vals, width, label=label)
    ax.set_yscale("log")
    ax.set_ylabel("seconds (median)")
    ax.set_xticks(np.arange(len(doc["cases"])) + 0.4 - width / 2)
    ax.set_xticklabels([f"{c['name']}\n{c['speedup_vs_reference']:.1f}× vs reference, "
                        f"{c['materialise_over_write']:.1f}× write limit" for c in doc["cases"]])
    ax.set_title(f"binding engine, sorted COO ({load_line(doc)})", fontsize=9)
    ax.legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(path)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--rounds", type=int, default=7)
    ap.add_argument("--no-docs", action="store_true", help="write the JSON only")
    ap.add_argument("--from-json", action="store_true",
                    help="measure nothing: regenerate the chart and the docs from engine.json")
    args = ap.parse_args(argv)
    if args.from_json:
        with open(RESULT) as fh:
            doc = json.load(fh)
    else:
        doc = run(args.rounds)
        write_json(RESULT, doc, indent=1)
    table, readme = render(doc)
    print(table)
    print(readme)
    if not args.no_docs:
        chart(doc, FIGURE)
        replace_block(os.path.join(ROOT, "docs", "engine.md"), "engine-speed", table)
        replace_block(os.path.join(ROOT, "README.md"), "readme-engine", readme)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
