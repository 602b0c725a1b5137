#!/usr/bin/env python
"""Do the committed numbers reproduce under other BLAS kernels?  (issue 20)

Reruns the accuracy part of ``benchmarks/bench_interval.py`` under each
``OPENBLAS_CORETYPE`` (Haswell, Nehalem, Sandybridge) and the relighting demo
(``benchmarks/bench_demo.py``) under the kernels given with ``--demo-kernels``, each in a
child process, and compares every accuracy number with the committed
``benchmarks/results/interval.json`` and ``relight_demo.json``.  Writes the largest relative
differences to ``benchmarks/results/reproducibility.json``; exits 1 if any exceeds 1e-9.

``--construction`` also runs the interval construction itself (``construct_steps``, no
shipped table) for every family at n = 8 ... 128 under each kernel and records, per family
and size, the largest difference of the step matrices from Haswell's: why the table ships.

Run:  python tools/check_reproducible.py                     # interval x3, demo under Nehalem
      python tools/check_reproducible.py --demo-kernels ""   # interval only (a minute)
      python tools/check_reproducible.py --construction      # + the raw construction (~10 min)
"""
from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
RESULTS = os.path.join(ROOT, "benchmarks", "results")
KERNELS = ("Haswell", "Nehalem", "Sandybridge")
LIMIT = 1e-9


def _flat(d, pre=""):
    out = {}
    for k, v in d.items():
        if isinstance(v, dict):
            out.update(_flat(v, f"{pre}{k}/"))
        elif isinstance(v, (int, float)) and not isinstance(v, bool):
            out[f"{pre}{k}"] = float(v)
    return out


def _worst(a, b):
    keys = sorted(set(a) & set(b))
    if set(a) != set(b):
        raise SystemExit(f"different entries: {sorted(set(a) ^ set(b))[:5]}")
    rel = [(abs(a[k] - b[k]) / max(abs(a[k]), 1e-300), k) for k in keys]
    return max(rel) if rel else (0.0, "")


def _run(script, args, kernel):
    env = dict(os.environ, OPENBLAS_CORETYPE=kernel)
    subprocess.run([sys.executable, os.path.join(ROOT, "benchmarks", script), *args],
                   check=True, env=env, cwd=ROOT)


def interval(tmp, kernel):
    path = os.path.join(tmp, f"interval_{kernel}.json")
    _run("bench_interval.py", ["--accuracy-only", "--json", path], kernel)
    keys = ("smooth_1d_12_terms", "lighting_relative_l2")
    with open(os.path.join(RESULTS, "interval.json"), encoding="utf-8") as fh:
        ref = json.load(fh)
    with open(path, encoding="utf-8") as fh:
        got = json.load(fh)
    a, b = _flat({k: ref[k] for k in keys}), _flat({k: got[k] for k in keys})
    worst, where = _worst(a, b)
    return {"numbers": len(a), "largest_relative_difference": worst, "where": where}


def demo(tmp, kernel):
    path = os.path.join(tmp, f"demo_{kernel}.json")
    _run("bench_demo.py", ["--json", path], kernel)

    def errors(p):
        with open(p, encoding="utf-8") as fh:
            doc = json.load(fh)
        return {f"{mp}/{m}/{b}/{key}": r[key] for mp, rec in doc["maps"].items()
                for m, per in rec["methods"].items() for b, r in per.items()
                for key in ("relative_l2", "vertex_relative_l2") if key in r}

    a, b = errors(os.path.join(RESULTS, "relight_demo.json")), errors(path)
    worst, where = _worst(a, b)
    return {"numbers": len(a), "largest_relative_difference": worst, "where": where}


_CONSTRUCT = """
import sys, numpy as np, wavetensor as wt
from wavetensor._interval import construct_steps
out = {}
for f in wt.families():
    for n in (8, 16, 32, 64, 128):
        try:
            steps = construct_steps(f, n)
        except RuntimeError:
            continue
        for i, st in enumerate(steps):
            out[f"{f}/{n}/{i}"] = st.dense()
np.savez(sys.argv[1], **out)
"""


def construction(tmp):
    import numpy as np

    dumps = {}
    for kernel in KERNELS:
        path = os.path.join(tmp, f"construct_{kernel}.npz")
        subprocess.run([sys.executable, "-c", _CONSTRUCT, path], check=True, cwd=tmp,
                       env=dict(os.environ, OPENBLAS_CORETYPE=kernel))
        dumps[kernel] = np.load(path)
    ref = dumps[KERNELS[0]]
    out = {}
    for kernel in KERNELS[1:]:
        worst = {}
        for key in ref.files:
            fam, n, _ = key.split("/")
            d = float(np.abs(ref[key] - dumps[kernel][key]).max())
            worst[f"{fam}/{n}"] = max(worst.get(f"{fam}/{n}", 0.0), d)
        out[f"{KERNELS[0]} vs {kernel}"] = worst
    return out


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--demo-kernels", default="Nehalem",
                    help="comma-separated kernels to rerun the demo under ('' for none)")
    ap.add_argument("--construction", action="store_true",
                    help="also compare the raw interval construction across kernels")
    args = ap.parse_args(argv)
    t0 = time.perf_counter()
    out = {"limit": LIMIT, "interval": {}, "demo": {},
           "compared_with": ["benchmarks/results/interval.json",
                             "benchmarks/results/relight_demo.json"],
           "loadavg_start": list(os.getloadavg())}
    with tempfile.TemporaryDirectory() as tmp:
        for kernel in KERNELS:
            out["interval"][kernel] = interval(tmp, kernel)
            print(f"interval under {kernel}: {out['interval'][kernel]}")
        for kernel in filter(None, args.demo_kernels.split(",")):
            out["demo"][kernel] = demo(tmp, kernel)
            print(f"demo under {kernel}: {out['demo'][kernel]}")
        if args.construction:
            out["construction_max_abs_difference"] = construction(tmp)
            for pair, worst in out["construction_max_abs_difference"].items():
                within = sum(1 for v in worst.values() if v <= 1e-13)
                print(f"construction {pair}: {within} of {len(worst)} (family, n) within 1e-13")
    out["wall_s"] = round(time.perf_counter() - t0, 1)
    path = os.path.join(RESULTS, "reproducibility.json")
    with open(path + ".tmp", "w", encoding="utf-8") as fh:
        json.dump(out, fh, indent=1, sort_keys=True)
        fh.write("\n")
    os.replace(path + ".tmp", path)
    bad = [r for part in ("interval", "demo") for r in out[part].values()
           if r["largest_relative_difference"] > LIMIT]
    print(f"wrote {path}; {'all within' if not bad else 'NOT all within'} {LIMIT:g}")
    return 1 if bad else 0


if __name__ == "__main__":
    sys.exit(main())
