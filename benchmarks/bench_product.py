#!/usr/bin/env python
"""product_integral, Haar contraction, block and repeated lookups: what they cost (issue 14).

Measured, warm, in one process, each the median of ``--repeat`` runs (methods compared are
interleaved run by run):

* ``discrete``: ``wt.product_integral`` at 32x32 (sym8/coif2/haar and haar^3) against its
  floor, three ``wt.inverse`` calls and the pixel sum ``np.sum(f * g * h)``, plus the error
  against Σ_x f g h of the original signals;
* ``continuous``: ``product_integral(..., mode="continuous")`` for sym8/coif2/haar at 32x32
  with F and G dense and the Haar factor keeping its K largest coefficients: the time should
  fall with K (only the entries on the sparsest factor's support are expanded);
* ``block``: ``T.block([(i, i + 1), None, None])`` against ``T.slice(0, i)`` (haar/coif5/sym5,
  32x32, shipped, 3.0e8 nonzeros: the whole tensor is never listed);
* ``lookup``: ``binding_tensor`` of a shipped 32x32 entry read from its file against a repeat
  lookup (the in-process LRU);
* ``haar_contract``: ``T.contract(L, 2)`` for haar^3 32x32 (now the closed form) against
  ``HaarTriple.contract`` and the engine's entry expansion (``T._fixed`` + CSR assembly).

Outputs ``OUT/product.json`` and ``docs/figures/bench_product.png``.

Run:  python benchmarks/bench_product.py           # ~1-2 minutes on 2 cores
      python benchmarks/bench_product.py --quick
"""
from __future__ import annotations

import argparse
import datetime
import os
import platform
import statistics
import sys
import time

import numpy as np
import scipy.sparse as sp

import wavetensor as wt
from wavetensor import _tensor
from wavetensor._atomic import write_json
from wavetensor._haar_triple import HaarTriple

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
DEFAULT_OUT = os.path.join(ROOT, "benchmarks", "results")
FIGURE = os.path.join(ROOT, "docs", "figures", "bench_product.png")


def interleaved(fns, repeat):
    """Median seconds of each callable, run in turn ``repeat`` times."""
    runs = [[] for _ in fns]
    for _ in range(repeat):
        for i, fn in enumerate(fns):
            t0 = time.perf_counter()
            fn()
            runs[i].append(time.perf_counter() - t0)
    return [statistics.median(r) for r in runs]


def bench_discrete(fams, shape, repeat, rng):
    xs = rng.standard_normal((3,) + shape)
    F = [wt.forward(x, f) for x, f in zip(xs, fams)]
    exact = float(np.sum(xs[0] * xs[1] * xs[2]))

    def floor():
        a, b, c = (wt.inverse(v, f, shape) for v, f in zip(F, fams))
        return float(np.sum(a * b * c))

    def pi():
        return wt.product_integral(F, fams, shape)

    got = pi()
    t_pi, t_floor = interleaved([pi, floor], repeat)
    return {"families": list(fams), "shape": list(shape), "product_integral_s": t_pi,
            "three_inverse_plus_sum_s": t_floor, "ratio": t_pi / t_floor,
            "abs_error": abs(got - exact),
            "rel_error": abs(got - exact) / float(np.sum(np.abs(xs[0] * xs[1] * xs[2])))}


def bench_continuous(fams, shape, ks, repeat, rng):
    xs = rng.standard_normal((3,) + shape)
    F = [wt.forward(x, f) for x, f in zip(xs, fams)]
    T = wt.binding_tensor(fams, shape, mode="continuous")      # looked up / built once
    rows = []
    full = F[2]
    order = np.argsort(-np.abs(full), kind="stable")
    for K in ks:
        H = np.zeros_like(full)
        H[order[:K]] = full[order[:K]]
        args = [F[0], F[1], H]
        t0 = time.perf_counter()
        value = wt.product_integral(args, fams, shape, mode="continuous")
        first = time.perf_counter() - t0
        reps = repeat if first < 0.5 else 1
        (t,) = interleaved([lambda a=args: wt.product_integral(a, fams, shape,
                                                              mode="continuous")], reps)
        rows.append({"K": int(K), "seconds": min(t, first), "value": value})
    return {"families": list(fams), "shape": list(shape), "nnz": int(T.nnz), "rows": rows}


def bench_block(fams, shape, repeat):
    T = wt.binding_tensor(fams, shape)
    i = T.shape[0] // 3
    c, d = T.block([(i, i + 1), None, None])
    S = T.slice(0, i)
    same = bool(np.array_equal(sp.coo_array((d, (c[1], c[2])), shape=S.shape).toarray(),
                               S.toarray()))
    t_block, t_slice = interleaved([lambda: T.block([(i, i + 1), None, None]),
                                    lambda: T.slice(0, i)], repeat)
    return {"families": list(fams), "shape": list(shape), "nnz": int(T.nnz), "index": int(i),
            "block_s": t_block, "slice_s": t_slice, "ratio": t_block / t_slice,
            "entries": int(d.size), "same_entries": same}


def bench_lookup(fams, shape, repeat):
    def from_file():
        _tensor._MEMO.clear()
        T = wt.binding_tensor(fams, shape)
        assert not T.from_memory

    def from_memory():
        T = wt.binding_tensor(fams, shape)
        assert T.from_memory

    from_file()
    t_file, t_mem = interleaved([from_file, from_memory], repeat)
    return {"families": list(fams), "shape": list(shape), "file_s": t_file, "memory_s": t_mem}


def bench_haar_contract(shape, repeat, rng):
    T = wt.binding_tensor(("haar",) * 3, shape)
    H = HaarTriple(shape)
    L = rng.standard_normal(T.shape[0])
    support = np.arange(L.size)
    rest = [0, 1]

    def engine():
        coords, data = T._fixed(2, support, L)
        return T._assemble(coords[rest], data)

    M = T.contract(L, 2)
    diff = float(np.abs((M - engine()).toarray()).max())
    t_contract, t_closed, t_engine = interleaved(
        [lambda: T.contract(L, 2), lambda: H.contract(L), engine], repeat)
    return {"shape": list(shape), "contract_s": t_contract, "closed_form_s": t_closed,
            "engine_expansion_s": t_engine, "max_abs_difference": diff}


def chart(doc, path):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(1, 3, figsize=(13, 3.8))
    labels, a, b = [], [], []
    for r in doc["discrete"]:
        labels.append("/".join(r["families"]))
        a.append(r["product_integral_s"] * 1e6)
        b.append(r["three_inverse_plus_sum_s"] * 1e6)
    x = np.arange(len(labels))
    ax[0].bar(x - 0.2, a, 0.4, label="product_integral")
    ax[0].bar(x + 0.2, b, 0.4, label="3 x inverse + sum")
    ax[0].set_xticks(x, labels)
    ax[0].set_ylabel("µs (median)")
    ax[0].set_title("discrete, 32x32")
    ax[0].legend(fontsize=8)
    c = doc["continuous"]
    ax[1].loglog([r["K"] for r in c["rows"]], [r["seconds"] for r in c["rows"]], "o-")
    ax[1].set_xlabel("nonzeros of the Haar factor K")
    ax[1].set_ylabel("seconds")
    ax[1].set_title("continuous " + "/".join(c["families"]) + " 32x32")
    bl, lk, hc = doc["block"], doc["lookup"], doc["haar_contract"]
    names = ["block 1 row", "slice", "lookup file", "lookup memory", "Haar contract",
             "engine expand"]
    vals = [bl["block_s"], bl["slice_s"], lk["file_s"], lk["memory_s"], hc["contract_s"],
            hc["engine_expansion_s"]]
    ax[2].barh(names, [v * 1e3 for v in vals])
    ax[2].set_xscale("log")
    ax[2].set_xlabel("ms (median)")
    ax[2].set_title("block / lookup / Haar contraction")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", default=DEFAULT_OUT)
    ap.add_argument("--repeat", type=int, default=50)
    ap.add_argument("--quick", action="store_true")
    ap.add_argument("--no-chart", action="store_true")
    args = ap.parse_args(argv)
    repeat = 9 if args.quick else args.repeat
    rng = np.random.default_rng(20260115)
    shape = (32, 32)
    ks = (1, 16, 256) if args.quick else (1, 4, 16, 64, 256, 1024)
    doc = {
        "environment": {"python": platform.python_version(), "platform": platform.platform(),
                        "cpu_count": os.cpu_count(), "numpy": np.__version__,
                        "wavetensor": wt.__version__,
                        "date": datetime.datetime.now(datetime.timezone.utc).isoformat(
                            timespec="seconds")},
        "discrete": [bench_discrete(f, shape, repeat * 4, rng)
                     for f in (("sym8", "coif2", "haar"), ("haar", "haar", "haar"))],
        "continuous": bench_continuous(("sym8", "coif2", "haar"), shape, ks, max(3, repeat // 10),
                                       rng),
        "block": bench_block(("haar", "coif5", "sym5"), shape, repeat),
        "lookup": bench_lookup(("haar", "coif5", "sym5"), shape, max(5, repeat // 5)),
        "haar_contract": bench_haar_contract(shape, repeat, rng),
    }
    os.makedirs(args.out, exist_ok=True)
    path = os.path.join(args.out, "product.json")
    write_json(path, doc, indent=1)
    if not args.no_chart:
        chart(doc, FIGURE)
    d = doc["discrete"]
    print("discrete: " + "; ".join(f"{'/'.join(r['families'])} {r['product_integral_s']*1e6:.0f} µs"
                                    f" vs floor {r['three_inverse_plus_sum_s']*1e6:.0f} µs "
                                    f"(x{r['ratio']:.2f}), rel err {r['rel_error']:.1e}" for r in d))
    print("continuous: " + ", ".join(f"K={r['K']}: {r['seconds']*1e3:.2f} ms"
                                     for r in doc["continuous"]["rows"]))
    b = doc["block"]
    print(f"block 1 row {b['block_s']*1e3:.2f} ms vs slice {b['slice_s']*1e3:.2f} ms "
          f"(x{b['ratio']:.2f}, same={b['same_entries']})")
    lk = doc["lookup"]
    print(f"lookup file {lk['file_s']*1e3:.2f} ms, memory {lk['memory_s']*1e6:.0f} µs")
    h = doc["haar_contract"]
    print(f"haar contract {h['contract_s']*1e3:.2f} ms, closed form {h['closed_form_s']*1e3:.2f} ms,"
          f" engine expansion {h['engine_expansion_s']*1e3:.2f} ms, max diff "
          f"{h['max_abs_difference']:.1e}")
    print(f"wrote {path}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
