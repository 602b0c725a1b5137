"""Speed guard for the binding engine (issue 24): ratios, not seconds, against a committed baseline.

Measured in this one process, interleaved round by round (so a change in the machine's load
hits every method alike).  Each ratio is formed within a round and the median over the
rounds is compared (see measure_case; docs/engine.md, "The speed guard in CI"):

* ``full_over_reference``: engine, build + ``T.coords`` + ``T.data`` (no cache), divided by the
  strong numpy + PyWavelets reference (``benchmarks/reference.py``,
  ``strong_reference_triple_tensor``: i <-> j symmetry, batched PyWavelets calls);
* ``materialise_over_write``: ``T.coords`` + ``T.data`` of a freshly built tensor, divided by
  the write limit: ``np.empty`` + ``fill`` of arrays of the same dtypes and shapes;
* ``full_over_write``: build + materialise over the same write limit.

Lower is better.  The guard fails (exit 1) when a ratio exceeds its baseline times the margin;
the baseline is ``benchmarks/results/guard_baseline.json`` (written by ``--write-baseline``,
which records the run-to-run spread of the runs it took and the margin chosen from it).

Usage: python benchmarks/guard.py [--margin M] [--rounds R] [--json PATH]
       python benchmarks/guard.py --write-baseline [--runs K]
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

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from reference import strong_reference_triple_tensor  # noqa: E402

import wavetensor as wt  # noqa: E402
from wavetensor._atomic import write_json  # noqa: E402

HERE = os.path.dirname(os.path.abspath(__file__))
BASELINE = os.path.join(HERE, "results", "guard_baseline.json")
RUNS = os.path.join(HERE, "results", "guard_runs.json")
CASES = [("1-D n=1024 db3^3", ("db3",) * 3, (1024,), 1),
         ("2-D 32x32 db2^3", ("db2",) * 3, (32, 32), 2)]   # (name, families, shape, ref every k rounds)
RATIOS = ("full_over_reference", "materialise_over_write", "full_over_write")
# Chosen from the spread on 2 shared cores (12 baseline runs and 3 checks on 2026-12-18, load
# average 0.7-3.7): a ratio's largest run was 1.4x the median of its baseline runs, one check
# reached 1.55x; 2x flags regressions like the 3x without tripping on load.
DEFAULT_MARGIN = 2.0


def _clock(fn):
    t0 = time.perf_counter()
    out = fn()
    return time.perf_counter() - t0, out


def _materialise(T):
    t0 = time.perf_counter()
    T.coords, T.data  # noqa: B018 - materialise
    return time.perf_counter() - t0, T.nnz


def _write_limit(nnz, order):
    def run():
        c = np.empty((order, nnz), dtype=np.int64)
        c.fill(1)
        v = np.empty(nnz, dtype=np.float64)
        v.fill(1.0)
        return c, v
    return run


def measure_case(name, fams, shape, ref_every, rounds):
    """Build, materialise, write limit and reference for one case, round by round; ratios.

    Each ratio is formed *within* a round (the write limit is timed just before and just
    after the engine and averaged; the reference in the same round), then the median over
    the rounds is taken: what the other jobs on the machine do changes from second to second,
    and a ratio of two timings taken a second apart shares most of it.  (Ratios of the
    medians and of the fastest rounds are recorded too: with 2 threads at load 12-20 the
    fastest-round ratio failed a check falsely, docs/engine.md.)"""
    build, mat, write, ref, per = [], [], [], [], {k: [] for k in RATIOS}
    nnz = None
    for r in range(rounds):
        T = wt.binding_tensor(fams, shape, cache=False)       # sizes the write limit
        nnz = T.nnz
        T = None
        tw0, _ = _clock(_write_limit(nnz, 3))
        tb, T = _clock(lambda: wt.binding_tensor(fams, shape, cache=False))
        tm, nnz = _materialise(T)
        T = None
        tw1, _ = _clock(_write_limit(nnz, 3))
        tw = (tw0 + tw1) / 2
        build.append(tb)
        mat.append(tm)
        write.append(tw)
        per["materialise_over_write"].append(tm / tw)
        per["full_over_write"].append((tb + tm) / tw)
        if r % ref_every == 0:
            tr, (c, v) = _clock(lambda: strong_reference_triple_tensor(fams, shape))
            ref.append(tr)
            per["full_over_reference"].append((tb + tm) / tr)
            del c, v
    series = (("build_s", build), ("materialise_s", mat), ("write_limit_s", write),
              ("reference_s", ref), ("full_s", [b + m for b, m in zip(build, mat)]))
    med = {k: statistics.median(v) for k, v in series}
    low = {k: min(v) for k, v in series}
    return {"name": name, "families": list(fams), "shape": list(shape), "nnz": int(nnz),
            "bytes_written": int(nnz) * (3 * 8 + 8), "rounds": rounds, "reference_runs": len(ref),
            **med, "min_s": low,
            **{k: statistics.median(v) for k, v in per.items()},
            "per_round_ratios": per,
            "median_ratios": {"full_over_reference": med["full_s"] / med["reference_s"],
                              "materialise_over_write": med["materialise_s"] / med["write_limit_s"],
                              "full_over_write": med["full_s"] / med["write_limit_s"]},
            "fastest_ratios": {"full_over_reference": low["full_s"] / low["reference_s"],
                               "materialise_over_write": low["materialise_s"] / low["write_limit_s"],
                               "full_over_write": low["full_s"] / low["write_limit_s"]},
            "all_s": {"build": build, "materialise": mat, "write_limit": write, "reference": ref}}


def run_all(rounds):
    load = os.getloadavg()
    rows = [measure_case(*case, rounds) for case in CASES]
    return {"load_average_before": list(load), "load_average_after": list(os.getloadavg()),
            "threads": wt.get_threads() if hasattr(wt, "get_threads") else None,
            "machine": {"python": platform.python_version(), "cpus": os.cpu_count()},
            "wavetensor": wt.__version__, "cases": rows}


def _print(result):
    print(f"load average {tuple(round(x, 2) for x in result['load_average_before'])}")
    for row in result["cases"]:
        print(f"  {row['name']}: nnz={row['nnz']} ({row['bytes_written'] / 1e6:.0f} MB)  "
              f"build {row['build_s'] * 1e3:.0f} ms  materialise {row['materialise_s'] * 1e3:.0f} ms  "
              f"write limit {row['write_limit_s'] * 1e3:.0f} ms  reference {row['reference_s']:.2f} s")
        print("    " + "  ".join(f"{k}={row[k]:.3f}" for k in RATIOS)
              + f"  (speed-up vs reference {1 / row['full_over_reference']:.1f}x)")


def write_baseline(runs, rounds, margin):
    results = []
    for k in range(runs):
        print(f"baseline run {k + 1}/{runs}", flush=True)
        res = run_all(rounds)
        _print(res)
        results.append(res)
    base = {"cases": [], "runs": runs, "rounds": rounds, "margin": margin,
            "load_average": [r["load_average_before"] for r in results],
            "machine": results[0]["machine"], "wavetensor": results[0]["wavetensor"],
            "note": "per run, ratios formed within each round, median over the rounds; the "
                    "baseline ratio is the median over the runs; spread = max/min over the runs "
                    "(also for the ratios of medians and of the fastest rounds)"}
    for i, (name, *_rest) in enumerate(CASES):
        rows = [r["cases"][i] for r in results]
        entry = {"name": name, "nnz": rows[0]["nnz"], "bytes_written": rows[0]["bytes_written"]}
        for key in RATIOS:
            vals = [row[key] for row in rows]
            entry[key] = statistics.median(vals)
            entry[key + "_runs"] = vals
            entry[key + "_spread"] = max(vals) / min(vals)
            for alt in ("median_ratios", "fastest_ratios"):           # the statistics not used
                avals = [row[alt][key] for row in rows]
                entry[f"{key}_{alt}_runs"] = avals
                entry[f"{key}_{alt}_spread"] = max(avals) / min(avals)
        for key in ("build_s", "materialise_s", "write_limit_s", "reference_s", "full_s"):
            entry[key] = statistics.median(row[key] for row in rows)
        base["cases"].append(entry)
    write_json(BASELINE, base, indent=1)
    print(f"wrote {BASELINE}")
    return 0


def check(result, base, margin, lines=None):
    failed = []
    for row, ref in zip(result["cases"], base["cases"]):
        for key in RATIOS:
            limit = ref[key] * margin
            status = "ok" if row[key] <= limit else "REGRESSED"
            line = (f"  {row['name']:18s} {key:24s} {row[key]:8.3f}  baseline {ref[key]:7.3f}  "
                    f"limit {limit:7.3f}  {status}")
            print(line)
            if lines is not None:
                lines.append(line)
            if status != "ok":
                failed.append((row["name"], key))
    return failed


def record(name, result, base, margin, lines, verdict, commit):
    """Append this check (what it printed, its ratios, the load) to RUNS under ``name``."""
    runs = {}
    if os.path.exists(RUNS):
        with open(RUNS) as fh:
            runs = json.load(fh)
    runs[name] = {"commit": commit, "verdict": verdict, "margin": margin,
                  "load_average": result["load_average_before"],
                  "load_average_after": result["load_average_after"],
                  "printed": lines, "ratios": {row["name"]: {k: row[k] for k in RATIOS}
                                               for row in result["cases"]},
                  "over_baseline": {row["name"]: {k: row[k] / ref[k] for k in RATIOS}
                                    for row, ref in zip(result["cases"], base["cases"])}}
    write_json(RUNS, runs, indent=1)


def render_docs(base, runs):
    """The engine-guard block of docs/engine.md, from the baseline and the recorded checks."""
    spreads = [c[k + "_spread"] for c in base["cases"] for k in RATIOS]
    med_spreads = [c[f"{k}_median_ratios_spread"] for c in base["cases"] for k in RATIOS]
    low_spreads = [c[f"{k}_fastest_ratios_spread"] for c in base["cases"] for k in RATIOS]
    loads = [la[0] for la in base["load_average"]]
    out = [f"`python benchmarks/guard.py` (in `.ci/run`, before the tests) reruns the two cases "
           f"above, {base['rounds']} interleaved rounds each, and fails (exit 1) when a ratio "
           f"exceeds its baseline by more than **{base['margin']}×**; only ratios are compared, "
           f"never seconds.  The baseline (`benchmarks/results/guard_baseline.json`) is "
           f"{base['runs']} runs at load average {min(loads):.1f}–{max(loads):.1f}; the ratio "
           f"of each case is the median of its runs.  Between those runs a ratio (per round, "
           f"median over the rounds) moved by up to {max(spreads):.2f}× (max ÷ min; ratios of "
           f"the medians up to {max(med_spreads):.2f}×, of the fastest rounds up to "
           f"{max(low_spreads):.2f}×), the largest run was "
           f"{max(max(c[k + '_runs']) / c[k] for c in base['cases'] for k in RATIOS):.2f}× its "
           f"baseline.  The engine runs single-threaded here (`--threads 1`): the reference and "
           f"the write limit are single-threaded, so all three then meet the machine's load "
           f"alike."]
    clean = [r for n, r in runs.items() if n.startswith("check")]
    slowed = [r for n, r in runs.items() if "slowed" in n]
    if clean and slowed:
        worst_ok = max(v for r in clean for case in r["over_baseline"].values()
                       for v in case.values())
        least_slow = min(v for r in slowed for case in r["over_baseline"].values()
                         for v in case.values())
        loads_ok = [r["load_average"][0] for r in clean]
        out.append("")
        out.append(f"Why it is in CI: on unchanged code {len(clean)} checks at load average "
                   f"{min(loads_ok):.0f}–{max(loads_ok):.0f} passed, no ratio above "
                   f"{worst_ok:.2f}× its baseline, while the slowed commit raised every ratio "
                   f"to at least {least_slow:.2f}× — the margin sits between the two.")
    checks = [(n, r) for n, r in runs.items()]
    if checks:
        out.append("")
        out.append("Recorded checks (`benchmarks/results/guard_runs.json`):")
        out.append("")
        for name, r in checks:
            worst = max(v for case in r["over_baseline"].values() for v in case.values())
            out.append(f"* **{name}** (commit `{r['commit']}`, load average "
                       f"{r['load_average'][0]:.1f}): {r['verdict']}, largest ratio "
                       f"{worst:.2f}× its baseline" + (f"; {r['note']}." if r.get("note") else "."))
        for name, r in checks:
            if "slowed" not in name:
                continue
            out.append("")
            out.append(f"What the guard printed on the deliberately slowed commit `{r['commit']}`:")
            out.append("")
            out.append("```")
            out.extend(line.rstrip() for line in r["printed"])
            out.append("```")
    return "\n".join(out)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--margin", type=float, default=None,
                    help=f"fail above baseline x margin (default: the baseline's, else {DEFAULT_MARGIN})")
    ap.add_argument("--rounds", type=int, default=5)
    ap.add_argument("--json", default=None, help="also write this run's measurements here")
    ap.add_argument("--write-baseline", action="store_true")
    ap.add_argument("--runs", type=int, default=3, help="runs behind a new baseline")
    ap.add_argument("--record", metavar="NAME", default=None,
                    help=f"keep this check (printout, ratios, load) in {os.path.relpath(RUNS, HERE)}")
    ap.add_argument("--commit", default="", help="commit id to note with --record")
    ap.add_argument("--docs", action="store_true",
                    help="write the engine-guard block of docs/engine.md and exit")
    ap.add_argument("--threads", type=int, default=1,
                    help="kernel threads (default 1: the reference and the write limit are "
                         "single-threaded, so every method then meets the machine's load alike; "
                         "the guard watches the kernels' work, not their scaling)")
    args = ap.parse_args(argv)
    t0 = time.perf_counter()
    wt.set_threads(args.threads)
    if args.write_baseline:
        return write_baseline(args.runs, args.rounds, args.margin or DEFAULT_MARGIN)
    with open(BASELINE) as fh:
        base = json.load(fh)
    if args.docs:
        from _docblocks import replace_block
        runs = {}
        if os.path.exists(RUNS):
            with open(RUNS) as fh:
                runs = json.load(fh)
        replace_block(os.path.join(os.path.dirname(HERE), "docs", "engine.md"), "engine-guard",
                      render_docs(base, runs))
        return 0
    margin = args.margin or base.get("margin", DEFAULT_MARGIN)
    result = run_all(args.rounds)
    _print(result)
    lines = []
    failed = check(result, base, margin, lines)
    if args.json:
        write_json(args.json, result, indent=1)
    verdict = "FAIL" if failed else "ok"
    tail = f"guard: {verdict} (margin {margin}x, {time.perf_counter() - t0:.1f} s)"
    print(tail)
    if args.record:
        record(args.record, result, base, margin, lines + [tail], verdict, args.commit)
    return 1 if failed else 0


if __name__ == "__main__":
    raise SystemExit(main())
