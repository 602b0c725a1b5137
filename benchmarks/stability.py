#!/usr/bin/env python
"""Where methods fail: the stability report (issue #6).

Measures, for the failure modes that ``tests/test_stability.py`` asserts:

* sampled quadrature (the paper's method) against the exact continuous tensor: error per
  oversampling factor and fitted order, per family mix;
* float32 against float64: tensor rounding, the product-integral identity as n and the number
  of retained coefficients grow (sequential and numpy pairwise summation) against the derived
  bound, relighting sums;
* PyWavelets' published filter tables against wavetensor's repaired ones;
* pruning: reported against true Frobenius error, entries saved, per tolerance;
* wrap-around levels, levels = 0, n = 2, and extreme inputs (budget 1, huge requests, …).

Writes ``benchmarks/results/stability.json``, ``docs/stability.md`` and the charts
``docs/figures/stability_{quadrature,precision,pruning,filters}.png``.  With ``--quick``
everything is smaller and goes to ``OUT`` only (default: a fresh temporary folder), so a
smoke run does not replace the published report.

Run:  python benchmarks/stability.py            # about 1 minute on 2 cores
      python benchmarks/stability.py --quick
"""
from __future__ import annotations

import argparse
import datetime
import math
import os
import platform
import sys
import tempfile
import time
import tracemalloc
import warnings

import numpy as np

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
os.environ.setdefault("WAVETENSOR_CACHE", tempfile.mkdtemp(prefix="wt-stability-"))

import pywt  # noqa: E402

import wavetensor as wt  # noqa: E402
from wavetensor._atomic import write_json  # noqa: E402
from wavetensor.relight._pixel import ground_truth  # noqa: E402
from wavetensor.relight._relighter import WaveletRelighter  # noqa: E402

U32 = float(np.finfo(np.float32).eps / 2)
EPS32 = float(np.finfo(np.float32).eps)
MIX = ("haar", "db3", "db3")


def gamma(m, u=U32):
    return m * u / (1 - m * u)


def label(mix):
    return f"{mix[0]}³" if len(set(mix)) == 1 else "(" + ", ".join(mix) + ")"


def fit_order(qs, errs):
    qs, errs = np.asarray(qs, float), np.asarray(errs, float)
    ok = errs > 0
    if ok.sum() < 2:
        return None
    return float(-np.polyfit(np.log(qs[ok]), np.log(errs[ok]), 1)[0])


def environment():
    return {"python": platform.python_version(), "platform": platform.platform(),
            "cpu_count": os.cpu_count(), "numpy": np.__version__, "pywt": pywt.__version__,
            "wavetensor": wt.__version__,
            "date": datetime.datetime.now(datetime.timezone.utc).isoformat(timespec="seconds")}


# ---------------------------------------------------------------------------------------
# 1. quadrature
# ---------------------------------------------------------------------------------------
QUAD_MIXES = [("haar",) * 3, ("db2",) * 3, ("db3",) * 3, ("haar", "db3", "db2"),
              ("haar", "db3", "db3"), ("db2", "db3", "db3"), ("coif5", "sym5", "haar")]


def quadrature_section(quick):
    n = 16
    qs = [1, 2, 4, 8, 16, 32, 64] + ([] if quick else [128, 256])
    fit_from = 16
    out = []
    for mix in QUAD_MIXES:
        exact = wt.binding_tensor(mix, (n,), mode="continuous", cache=False).todense()
        scale = float(np.abs(exact).max())
        errs = [float(np.abs(wt.quadrature_tensor(mix, (n,), q) - exact).max()) / scale
                for q in qs]
        is_exact = max(errs) <= 1e-13
        asym = [(q, e) for q, e in zip(qs, errs) if q >= fit_from]
        order = None if is_exact else fit_order(*zip(*asym))
        need = {}
        if not is_exact and order:
            for target in (1e-3, 1e-6):
                q_last, e_last = qs[-1], errs[-1]
                need[f"{target:g}"] = (max(1.0, q_last * (e_last / target) ** (1 / order))
                                       if e_last > target else
                                       float(next(q for q, e in zip(qs, errs) if e <= target)))
        out.append({"families": list(mix), "label": label(mix), "exact": is_exact,
                    "order": order, "rel_error": errs, "q_needed": need})
    # 2-D: the same story on an (8, 8) nonstandard grid
    mix2 = ("haar", "db3", "db3")
    exact2 = wt.binding_tensor(mix2, (8, 8), mode="continuous", cache=False).todense()
    q2 = [1, 2, 4] + ([] if quick else [8])
    e2 = [float(np.abs(wt.quadrature_tensor(mix2, (8, 8), q) - exact2).max()
                / np.abs(exact2).max()) for q in q2]
    return {"n": n, "oversampling": qs, "fit_from": fit_from, "mixes": out,
            "two_d": {"families": list(mix2), "shape": [8, 8], "oversampling": q2,
                      "rel_error": e2, "order": fit_order(q2[1:], e2[1:])}}


# ---------------------------------------------------------------------------------------
# 2. precision
# ---------------------------------------------------------------------------------------
def _terms(T, vecs):
    c = T.coords
    t64 = T.data * vecs[0][c[0]] * vecs[1][c[1]] * vecs[2][c[2]]
    v32 = [np.asarray(v, np.float32) for v in vecs]
    t32 = T.data.astype(np.float32) * v32[0][c[0]] * v32[1][c[1]] * v32[2][c[2]]
    return t64, t32


def precision_section(quick, rng):
    ns = [16, 64, 256, 1024] + ([] if quick else [4096])
    seeds = 4 if quick else 8
    rounding = None
    by_n = []
    for n in ns:
        T = wt.binding_tensor(MIX, (n,), cache=False)
        if n == 256:
            rel = np.abs(T.data.astype(np.float32).astype(float) - T.data) / np.abs(T.data)
            rounding = {"n": n, "max_rel": float(rel.max()), "median_rel": float(np.median(rel)),
                        "unit_roundoff": U32}
        for kind in ("positive", "signed"):
            rows = []
            for _ in range(seeds):
                if kind == "positive":
                    x = rng.random((3, n)) + 0.5
                else:
                    x = rng.standard_normal((3, n))
                vecs = [wt.forward(v, a) for v, a in zip(x, MIX)]
                t64, t32 = _terms(T, vecs)
                exact = float(np.sum(x[0] * x[1] * x[2]))
                A = float(np.abs(t64).sum())
                seq = abs(float(np.cumsum(t32, dtype=np.float32)[-1]) - exact)
                pair = abs(float(t32.sum()) - exact)
                rows.append((seq, pair, A, abs(exact)))
            r = np.array(rows)
            by_n.append({
                "n": n, "signals": kind, "nnz": T.nnz,
                "seq_rel_mean": float(np.mean(r[:, 0] / r[:, 3])),
                "seq_rel_max": float(np.max(r[:, 0] / r[:, 3])),
                "pair_rel_mean": float(np.mean(r[:, 1] / r[:, 3])),
                "pair_rel_max": float(np.max(r[:, 1] / r[:, 3])),
                "A_over_S": float(np.median(r[:, 2] / r[:, 3])),
                "seq_c_max": float(np.max(r[:, 0] / (math.sqrt(T.nnz) * EPS32 * r[:, 2]))),
                "pair_over_uA_max": float(np.max(r[:, 1] / (U32 * r[:, 2]))),
                "bound_sqrt_rel": float(math.sqrt(T.nnz) * EPS32 * np.median(r[:, 2] / r[:, 3])),
                "bound_rigorous_rel": float(gamma(T.nnz + 6) * np.median(r[:, 2] / r[:, 3])),
            })
    # error against the number of retained coefficients (n = 1024)
    n = 1024
    T = wt.binding_tensor(MIX, (n,), cache=False)
    by_budget = []
    budgets = [4, 8, 16, 32, 64, 128, 256, 512, 1024]
    for b in budgets:
        errs, ks, As = [], [], []
        for _ in range(seeds):
            x = rng.random((3, n)) + 0.5
            vecs = []
            for v, a in zip(x, MIX):
                c = wt.forward(v, a)
                keep = np.argsort(-np.abs(c))[:b]
                kept = np.zeros(n)
                kept[keep] = c[keep]
                vecs.append(kept)
            t64, t32 = _terms(T, vecs)
            nz = t64 != 0
            t64, t32 = t64[nz], t32[nz]
            ref = math.fsum(t64)
            A = float(np.abs(t64).sum())
            errs.append(abs(float(np.cumsum(t32, dtype=np.float32)[-1]) - ref) / abs(ref))
            ks.append(int(t64.size))
            As.append(A / abs(ref))
        k = float(np.mean(ks))
        by_budget.append({"budget": b, "terms": k, "seq_rel_mean": float(np.mean(errs)),
                          "seq_rel_max": float(np.max(errs)),
                          "bound_sqrt_rel": float(math.sqrt(k) * EPS32 * np.mean(As))})
    # relighting in float32
    relight = []
    for n_cube in ([8] if quick else [8, 16]):
        V, Tr, L = cube_factors(rng, n_cube, 40)
        gt64 = ground_truth(V, Tr, L)
        P, N = V.shape[0], V[0].size
        gt32 = (V.reshape(P, N).astype(np.float32) * Tr.reshape(P, N).astype(np.float32)) \
            @ L.reshape(N, -1).astype(np.float32)
        pix = float(np.abs(gt32 - gt64).max() / np.abs(gt64).max())
        for budget in (None, 64, 16):
            R = WaveletRelighter(Tr * 0 + V, Tr, v_budget=budget, t_budget=budget)
            B64 = R.relight(L, l_budget=budget)
            Lc = R.lighting_coefficients(L, budget)
            V32, T32 = R.Vc.astype(np.float32), R.Tc.astype(np.float32)
            worst, worst_bound = 0.0, 0.0
            kV, kT = np.diff(R.Vc.indptr), np.diff(R.Tc.indptr)
            for ch in range(Lc.shape[1]):
                M = R.contract(Lc[:, ch])
                B32 = np.asarray((V32 @ M.astype(np.float32)).multiply(T32).sum(axis=1)).ravel()
                A = np.asarray((abs(R.Vc) @ abs(M)).multiply(abs(R.Tc)).sum(axis=1)).ravel()
                scale = np.abs(B64[:, ch]).max()
                worst = max(worst, float(np.abs(B32 - B64[:, ch]).max() / scale))
                worst_bound = max(worst_bound, float((gamma(kV + kT + 5) * A).max() / scale))
            relight.append({"n": n_cube, "budget": budget, "vertices": P,
                            "rel_error_f32": worst, "rigorous_bound_rel": worst_bound,
                            "pixel_ground_truth_rel_error_f32": pix})
    return {"unit_roundoff": U32, "families": list(MIX), "tensor_rounding": rounding,
            "by_n": by_n, "by_budget": {"n": n, "rows": by_budget}, "relighting": relight}


def cube_factors(rng, n, P):
    y, x = np.meshgrid(np.linspace(0, 1, n), np.linspace(0, 1, n), indexing="ij")
    V = ((x + y)[None, None] > 2 * rng.random((P, 6, 1, 1))).astype(np.float64)
    T = np.exp(-3 * (x[None, None] - rng.random((P, 6, 1, 1))) ** 2) / (6 * n * n)
    L = np.stack([1 + np.sin(3 * x) * np.cos(2 * y) * k / 6 for k in range(1, 7)])
    return V, T, L[..., None] * np.array([1.0, 0.5, 0.2])


# ---------------------------------------------------------------------------------------
# 3. filters
# ---------------------------------------------------------------------------------------
def published_basis(name, n):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", UserWarning)
        blocks = pywt.wavedec(np.eye(n), pywt.Wavelet(name), mode="periodization",
                              level=int(math.log2(n)), axis=-1)
    return np.concatenate(blocks, axis=-1).T


def orth_defect(W):
    return float(np.abs(W @ W.T - np.eye(W.shape[0])).max())


def filters_section(quick, rng):
    n = 32 if quick else 64
    names = [f for f in wt.families() if not quick or f in ("haar", "db3", "sym3", "sym5")]
    rows = []
    for name in names:
        Wp, Wr = published_basis(name, n), wt.basis_matrix(name, n)
        Cp = np.einsum("ix,jx,kx->ijk", Wp, Wp, Wp)
        Cr = wt.binding_tensor((name,) * 3, (n,), cache=False).todense()
        ep, er = [], []
        for _ in range(4):
            f, g, h = rng.random((3, n))
            exact = float(np.sum(f * g * h))
            ep.append(abs(np.einsum("ijk,i,j,k->", Cp, Wp @ f, Wp @ g, Wp @ h) - exact) / exact)
            er.append(abs(np.einsum("ijk,i,j,k->", Cr, Wr @ f, Wr @ g, Wr @ h) - exact) / exact)
        rows.append({"family": name, "published_defect": orth_defect(Wp),
                     "repaired_defect": orth_defect(Wr),
                     "identity_rel_error_published": float(max(ep)),
                     "identity_rel_error_repaired": float(max(er)),
                     "tensor_difference": float(np.abs(Cp - Cr).max())})
    return {"n": n, "rows": rows}


# ---------------------------------------------------------------------------------------
# 4. pruning
# ---------------------------------------------------------------------------------------
def true_error(T0, T):
    k0 = np.ravel_multi_index(tuple(T0.coords), T0.shape)
    k = np.ravel_multi_index(tuple(T.coords), T.shape)
    pos = np.searchsorted(k0, k)
    diff = T0.data.copy()
    diff[pos] -= T.data
    return float(np.sqrt(np.sum(diff**2)))


def pruning_section(quick, rng):
    tols = [10.0**e for e in range(-14, -1)]
    cases = [(("db3",) * 3, (256,), "nonstandard", "discrete"),
             (("haar", "db3", "db3"), (16, 16), "nonstandard", "discrete"),
             (("haar", "db3", "db2"), (6, 8, 8), "nonstandard", "discrete"),
             (("db2", "db3", "db3"), (8, 8), "nonstandard", "continuous")]
    if quick:
        tols = tols[::3]
        cases = [(f, s, lay, m) for f, s, lay, m in cases if math.prod(s) <= 256][:2]
    out = []
    for fams, shape, layout, mode in cases:
        kw = dict(layout=layout, mode=mode, cache=False)
        T0 = wt.binding_tensor(fams, shape, tol=0, **kw)
        fro0 = float(np.linalg.norm(T0.data))
        # smooth positive test signals (the relighting use case)
        grid = np.indices(shape[-2:] if len(shape) > 1 else shape) / shape[-1]
        sig = [1.2 + np.sin(2 * np.pi * (k + 1) * grid.sum(axis=0) / 3 + k) for k in range(3)]
        sig = [np.broadcast_to(s, shape) for s in sig]
        F = [wt.forward(np.ascontiguousarray(s), f) for s, f in zip(sig, fams)]
        full = float(np.sum(T0.data * F[0][T0.coords[0]] * F[1][T0.coords[1]]
                            * F[2][T0.coords[2]]))
        rows = []
        for tol in tols:
            T = wt.binding_tensor(fams, shape, tol=tol, **kw)
            true = true_error(T0, T)
            rep = T.stats["pruned_frobenius"]
            part = float(np.sum(T.data * F[0][T.coords[0]] * F[1][T.coords[1]]
                                * F[2][T.coords[2]]))
            rows.append({"tol": tol, "nnz": T.nnz, "kept_fraction": T.nnz / T0.nnz,
                         "true_frobenius": true, "reported_frobenius": rep,
                         "report_rel_mismatch": abs(rep - true) / true if true else 0.0,
                         "rel_frobenius": true / fro0,
                         "product_integral_rel_error": abs(full - part) / abs(full)})
        out.append({"families": list(fams), "shape": list(shape), "layout": layout,
                    "mode": mode, "nnz_unpruned": T0.nnz, "frobenius_unpruned": fro0,
                    "rows": rows})
    return {"tolerances": tols, "cases": out}


# ---------------------------------------------------------------------------------------
# 5. wrap-around, degenerate levels, extreme inputs
# ---------------------------------------------------------------------------------------
def edges_section(quick, rng):
    res = {}
    wrap = []
    for shape in [(8,), (16,), (8, 8), (6, 4, 4)]:
        fams = ("coif5", "haar", "coif5")
        Ws = [wt.basis_matrix(f, shape) for f in fams]
        T = wt.binding_tensor(fams, shape, cache=False)
        wrap.append({"shape": list(shape), "families": list(fams),
                     "tensor_error": float(np.abs(T.todense()
                                                  - np.einsum("ix,jx,kx->ijk", *Ws)).max()),
                     "orth_defect": max(orth_defect(W) for W in Ws)})
    C = wt.binding_tensor(("coif5",) * 3, (8,), mode="continuous", cache=False).todense()
    Q = wt.quadrature_tensor(("coif5",) * 3, (8,), 64)
    res["wraparound"] = {"discrete": wrap,
                         "continuous_coif5_n8_vs_quadrature_q64":
                             float(np.abs(Q - C).max() / np.abs(C).max())}
    n2 = 0.0
    for name in wt.families():
        for shape in [(2,), (2, 2)]:
            Ws = [wt.basis_matrix(f, shape) for f in (name, "haar", name)]
            T = wt.binding_tensor((name, "haar", name), shape, cache=False)
            n2 = max(n2, float(np.abs(T.todense() - np.einsum("ix,jx,kx->ijk", *Ws)).max()))
    res["n2_max_error"] = n2
    T = wt.binding_tensor(("coif5", "sym5", "db10"), (6, 4, 4), levels=0, cache=False)
    res["levels0"] = {"nnz": T.nnz, "N": T.shape[0],
                      "diagonal_ones": bool(np.all(T.coords == T.coords[0])
                                            and np.all(T.data == 1.0))}
    # budget 1
    V, Tr, L = cube_factors(rng, 8, 40)
    gt = ground_truth(V, Tr, L)
    budget = []
    for b in (1, 2, 6, 16, 64, None):
        R = WaveletRelighter(V, Tr, v_budget=b, t_budget=b)
        B = R.relight(L, l_budget=b)
        budget.append({"budget": b, "rel_l2": float(np.linalg.norm(B - gt) / np.linalg.norm(gt)),
                       "zero_vertices": float(np.all(B == 0, axis=1).mean())})
    res["relight_budget"] = budget
    # huge request
    t0 = time.perf_counter()
    T = wt.binding_tensor(("haar", "db3", "db3"), (6, 512, 512), cache=False)
    t_build = time.perf_counter() - t0
    tracemalloc.start()
    t1 = time.perf_counter()
    try:
        T.coords
        refused = False
    except wt.MemoryBudgetError:
        refused = True
    t_refuse = time.perf_counter() - t1
    peak = tracemalloc.get_traced_memory()[1]
    tracemalloc.stop()
    res["huge"] = {"shape": [6, 512, 512], "nnz": T.nnz, "build_s": t_build,
                   "refused": refused, "refuse_s": t_refuse, "peak_traced_bytes": peak,
                   "materialise_gib": T.nnz * (8 * 3 + 40) / 2**30}
    # contractions count their entries in C before allocating: over the budget they refuse
    T = wt.binding_tensor(("haar", "db3", "db3"), (6, 8, 8), cache=False)
    wt.set_memory_budget(2 * 2**20)
    try:
        try:
            T.coords
            coords_refused = False
        except wt.MemoryBudgetError:
            coords_refused = True
        tracemalloc.start()
        try:
            M = T.contract(np.ones(T.shape[0]), axis=2)
            contract_refused, result = False, int(M.data.nbytes + M.indices.nbytes
                                                  + M.indptr.nbytes)
        except wt.MemoryBudgetError:
            contract_refused, result = True, 0
        peak = tracemalloc.get_traced_memory()[1]
        tracemalloc.stop()
    finally:
        wt.set_memory_budget(None)
    res["contract_budget"] = {"shape": [6, 8, 8], "budget_bytes": 2 * 2**20,
                              "coords_refused": coords_refused,
                              "contract_refused": contract_refused,
                              "contract_peak_bytes": peak, "result_bytes": result}
    return res


# ---------------------------------------------------------------------------------------
# charts
# ---------------------------------------------------------------------------------------
def _plt():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    return plt


def plot_quadrature(q, path):
    plt = _plt()
    fig, ax = plt.subplots(figsize=(7, 4.8), dpi=120)
    floor = 1e-17
    for e in q["mixes"]:
        errs = [max(v, floor) for v in e["rel_error"]]
        text = "exact" if e["exact"] else f"order {e['order']:.2f}"
        ax.loglog(q["oversampling"], errs, marker="o", ms=3.5, lw=1.3,
                  ls="--" if e["exact"] else "-", label=f"{e['label']}: {text}")
    ax.axvline(1, color="k", lw=0.8, ls=":")
    ax.text(1.1, 1e-10, "q = 1: the paper's resolution\n(= the discrete tensor)", fontsize=7)
    ax.axhline(1e-3, color="grey", lw=0.8, ls="-.")
    ax.text(1.1, 1.3e-3, "1e-3", fontsize=7)
    ax.set_xscale("log", base=2)
    ax.set_xlabel("oversampling q (quadrature samples per grid cell)")
    ax.set_ylabel("max |C_quad − C_exact| / max |C_exact|")
    ax.set_title(f"Sampled quadrature vs exact continuous coefficients (1-D, n = {q['n']}; "
                 f"orders fitted for q ≥ {q['fit_from']})", fontsize=9)
    ax.grid(True, which="both", alpha=0.25)
    ax.legend(fontsize=7, loc="lower right", bbox_to_anchor=(1.0, 0.17))
    fig.tight_layout()
    fig.savefig(path)
    plt.close(fig)


def plot_precision(p, path):
    plt = _plt()
    fig, axes = plt.subplots(1, 2, figsize=(11, 4.6), dpi=120)
    ax = axes[0]
    for kind, color in (("positive", "C0"), ("signed", "C3")):
        rows = [r for r in p["by_n"] if r["signals"] == kind]
        nnz = [r["nnz"] for r in rows]
        ax.loglog(nnz, [r["seq_rel_mean"] for r in rows], "o-", color=color,
                  label=f"{kind} signals, sequential sum")
        ax.loglog(nnz, [r["pair_rel_mean"] for r in rows], "s--", color=color, ms=3.5,
                  label=f"{kind} signals, numpy pairwise sum")
        ax.loglog(nnz, [r["bound_sqrt_rel"] for r in rows], ":", color=color,
                  label=f"bound √nnz·eps32·Σ|t|/|S| ({kind})")
    for r in (r for r in p["by_n"] if r["signals"] == "positive"):
        ax.annotate(f"n={r['n']}", (r["nnz"], r["seq_rel_mean"]), fontsize=6,
                    textcoords="offset points", xytext=(3, -9))
    ax.axhline(U32, color="grey", lw=0.8)
    ax.text(ax.get_xlim()[0] * 1.3, U32 * 1.2, "u = eps32/2", fontsize=7)
    ax.set_xlabel("tensor nonzeros (terms summed)")
    ax.set_ylabel("relative error of Σ C F G H in float32")
    ax.set_title(f"float32 identity error vs n ({', '.join(p['families'])}), mean over seeds",
                 fontsize=9)
    ax.grid(True, which="both", alpha=0.25)
    ax.legend(fontsize=6.5, loc="upper left")
    ax = axes[1]
    rows = p["by_budget"]["rows"]
    k = [r["terms"] for r in rows]
    ax.loglog(k, [r["seq_rel_mean"] for r in rows], "o-", label="sequential float32, mean")
    ax.loglog(k, [r["seq_rel_max"] for r in rows], "^", ms=4, label="max over seeds")
    ax.loglog(k, [r["bound_sqrt_rel"] for r in rows], ":", label="bound √k·eps32·Σ|t|/|S|")
    for r in rows:
        ax.annotate(f"b={r['budget']}", (r["terms"], r["seq_rel_mean"]), fontsize=6,
                    textcoords="offset points", xytext=(3, -9))
    ax.set_xlabel("retained terms k (each factor truncated to b largest coefficients)")
    ax.set_ylabel("relative error, float32 vs float64 of the same truncated sum")
    ax.set_title(f"float32 error vs budget (n = {p['by_budget']['n']}, positive signals)",
                 fontsize=9)
    ax.grid(True, which="both", alpha=0.25)
    ax.legend(fontsize=7, loc="upper left")
    fig.tight_layout()
    fig.savefig(path)
    plt.close(fig)


def plot_pruning(pr, path):
    plt = _plt()
    fig, axes = plt.subplots(1, 2, figsize=(11, 4.6), dpi=120)
    for i, c in enumerate(pr["cases"]):
        name = f"{label(tuple(c['families']))} {tuple(c['shape'])} {c['mode']}"
        tols = [r["tol"] for r in c["rows"]]
        axes[0].loglog(tols, [max(r["rel_frobenius"], 1e-18) for r in c["rows"]], "o-",
                       color=f"C{i}", ms=3.5, label=f"{name}: true ‖ΔC‖/‖C‖")
        axes[0].loglog(tols, [max(r["reported_frobenius"] / c["frobenius_unpruned"], 1e-18)
                              for r in c["rows"]], "x", color=f"C{i}", ms=7)
        axes[0].loglog(tols, [max(r["product_integral_rel_error"], 1e-18) for r in c["rows"]],
                       ":", color=f"C{i}", lw=1)
        axes[1].semilogx(tols, [100 * (1 - r["kept_fraction"]) for r in c["rows"]], "o-",
                         color=f"C{i}", ms=3.5, label=name)
    tols = pr["tolerances"]
    axes[0].loglog(tols, tols, color="grey", lw=0.8, ls="--", label="y = tol")
    axes[0].plot([], [], "kx", label="reported (T.stats['pruned_frobenius'])")
    axes[0].plot([], [], "k:", label="product-integral rel. error (smooth signals)")
    axes[0].set_xlabel("pruning tolerance tol")
    axes[0].set_ylabel("relative error")
    axes[0].set_title("Pruning error vs tolerance (Frobenius, relative to ‖C‖_F)", fontsize=9)
    axes[0].legend(fontsize=6.5, loc="upper left")
    axes[0].grid(True, which="both", alpha=0.25)
    axes[1].set_xlabel("pruning tolerance tol")
    axes[1].set_ylabel("entries dropped (% of the un-pruned nnz)")
    axes[1].set_title("Entries saved vs tolerance", fontsize=9)
    axes[1].legend(fontsize=7, loc="upper left")
    axes[1].grid(True, which="both", alpha=0.25)
    fig.tight_layout()
    fig.savefig(path)
    plt.close(fig)


def plot_filters(f, path):
    plt = _plt()
    rows = f["rows"]
    x = np.arange(len(rows))
    fig, ax = plt.subplots(figsize=(11, 4.4), dpi=120)
    floor = 1e-17
    ax.semilogy(x - 0.12, [max(r["published_defect"], floor) for r in rows], "o", color="C3",
                label="orthonormality defect, published (PyWavelets)")
    ax.semilogy(x + 0.12, [max(r["repaired_defect"], floor) for r in rows], "o", color="C2",
                label="orthonormality defect, repaired (wavetensor)")
    ax.semilogy(x - 0.12, [max(r["identity_rel_error_published"], floor) for r in rows], "^",
                color="C3", mfc="none", label="Σ C F G H vs Σ f g h, published")
    ax.semilogy(x + 0.12, [max(r["identity_rel_error_repaired"], floor) for r in rows], "^",
                color="C2", mfc="none", label="Σ C F G H vs Σ f g h, repaired")
    ax.axhline(1e-14, color="grey", lw=0.8, ls="--")
    ax.text(len(rows) - 0.5, 1.3e-14, "1e-14", fontsize=7, ha="right")
    ax.set_xticks(x, [r["family"] for r in rows], rotation=60, fontsize=7)
    ax.set_ylabel("max |W Wᵀ − I|  /  relative identity error")
    ax.set_title(f"Published vs repaired filter tables (periodized full-depth DWT, n = {f['n']})",
                 fontsize=9)
    ax.grid(True, axis="y", which="both", alpha=0.25)
    ax.legend(fontsize=7, loc="upper left")
    fig.tight_layout()
    fig.savefig(path)
    plt.close(fig)


# ---------------------------------------------------------------------------------------
# markdown
# ---------------------------------------------------------------------------------------
def e(v):
    return "—" if v is None else f"{v:.1e}"


def markdown(doc):
    q, p, f, pr, ed = (doc[k] for k in ("quadrature", "precision", "filters", "pruning",
                                        "edges"))
    L = ["<!-- generated by benchmarks/stability.py — do not edit -->",
         "# Where methods fail: stability report",
         "",
         "Each failure mode below is asserted by `tests/test_stability.py`; the numbers are "
         f"measured by `benchmarks/stability.py` ({doc['environment']['date']}, "
         f"{doc['elapsed_s']:.0f} s) and stored in `benchmarks/results/stability.json`.",
         ""]
    # quadrature
    mixed = [m for m in q["mixes"] if len(set(m["families"])) > 1 and not m["exact"]]
    d4d6 = [m for m in q["mixes"] if set(m["families"]) <= {"haar", "db2", "db3"}
            and not m["exact"]]
    q1 = [m["rel_error"][0] for m in d4d6]
    L += ["## 1. Sampled quadrature (the paper's method) vs exact continuous coefficients",
          "",
          "![quadrature](figures/stability_quadrature.png)",
          "",
          f"1-D grid n = {q['n']}, full depth; error = max|C_quad − C_exact| / max|C_exact|, "
          f"C_exact from `binding_tensor(..., mode=\"continuous\")`; order = slope for "
          f"q ≥ {q['fit_from']}; q needed = extrapolated with that order.",
          "",
          "| mix | q = 1 | q = 16 | q = " + str(q["oversampling"][-1]) +
          " | order | q for 1e-3 | q for 1e-6 |",
          "|---|---|---|---|---|---|---|"]
    i16 = q["oversampling"].index(16)
    for m in q["mixes"]:
        need = m["q_needed"]
        order = "exact" if m["exact"] else f"{m['order']:.2f}"
        n3 = "—" if m["exact"] else f"{need.get('0.001', 0):.3g}"
        n6 = "—" if m["exact"] else f"{need.get('1e-06', 0):.3g}"
        L.append(f"| {m['label']} | {e(m['rel_error'][0])} | {e(m['rel_error'][i16])} | "
                 f"{e(m['rel_error'][-1])} | {order} | {n3} | {n6} |")
    t2 = q["two_d"]
    L += ["",
          f"2-D check, {label(tuple(t2['families']))} on (8, 8): errors "
          + ", ".join(f"q = {qq}: {e(v)}" for qq, v in zip(t2["oversampling"], t2["rel_error"]))
          + f" (order {t2['order']:.2f}).",
          "",
          "**Failure mode.** At the paper's resolution (q = 1, integrating at the signal's own "
          f"resolution) the quadrature of every D4/D6 mix is off by {min(q1):.0%} … "
          f"{max(q1):.0%} of max|C| (asserted: > 10 %). q = 1 is exactly the discrete tensor "
          "(times n^{1/2}), so this is no error for pixel sums, but it is not the integral of "
          "the continuous wavelets. Mixed families converge only at first order "
          f"(measured {', '.join('%.2f' % m['order'] for m in mixed)}): 1e-3 needs "
          f"q ≈ {min(m['q_needed']['0.001'] for m in mixed):.0f} … "
          f"{max(m['q_needed']['0.001'] for m in mixed):.2g} samples per cell, 1e-6 "
          f"{min(m['q_needed']['1e-06'] for m in mixed):.1g} or more. One family converges "
          f"faster (db2³ "
          f"{q['mixes'][1]['order']:.1f}, db3³ {q['mixes'][2]['order']:.1f}); Haar is exact "
          "at every q.",
          "",
          "**Recommendation.** Use `mode=\"discrete\"` when the factors are pixel samples (the "
          "identity Σ f g h = Σ C F G H is exact), and `mode=\"continuous\"` — never "
          "quadrature — when the continuous integral is wanted, above all for mixed families; "
          "keep `quadrature_tensor` as a comparator.",
          ""]
    # precision
    pos = [r for r in p["by_n"] if r["signals"] == "positive"]
    sig = [r for r in p["by_n"] if r["signals"] == "signed"]
    rr = p["tensor_rounding"]
    L += ["## 2. float32 vs float64",
          "",
          "![precision](figures/stability_precision.png)",
          "",
          f"Rounding the tensor to float32 (n = {rr['n']}) changes each entry by at most "
          f"{rr['max_rel']:.2e} relative (median {rr['median_rel']:.2e}; u = eps32/2 = "
          f"{U32:.2e}).",
          "",
          "**Bound.** Each term C_ijk F_i G_j H_k evaluated in float32 carries 7 roundings "
          "(C, F, G, H and three products); a left-to-right sum chains up to k − 1 more, so "
          "rigorously |Ŝ − S| ≤ γ_{k+6} Σ|t| (γ_m = m u / (1 − m u)). Rounding errors behave "
          "like independent zero-mean variables, and the probabilistic bound "
          "(Higham & Mary 2019) replaces k·u by λ·√k·u: we assert "
          "|Ŝ − S| ≤ √nnz · eps32 · Σ|t|. numpy's pairwise `np.sum` chains only "
          "≈ log2 k additions.",
          "",
          "| n | nnz | Σ\\|t\\| / \\|S\\| (positive) | sequential rel. error | "
          "pairwise rel. error | √nnz·eps32·Σ\\|t\\|/\\|S\\| | "
          "c = err / (√nnz·eps32·Σ\\|t\\|) | signed signals: Σ\\|t\\|/\\|S\\|, "
          "sequential rel. error |",
          "|---|---|---|---|---|---|---|---|"]
    for a, b in zip(pos, sig):
        L.append(f"| {a['n']} | {a['nnz']} | {a['A_over_S']:.2f} | {e(a['seq_rel_mean'])} | "
                 f"{e(a['pair_rel_mean'])} | {e(a['bound_sqrt_rel'])} | {a['seq_c_max']:.2f} | "
                 f"{b['A_over_S']:.1f}, {e(b['seq_rel_mean'])} |")
    bb = p["by_budget"]["rows"]
    L += ["",
          f"Against the budget (n = {p['by_budget']['n']}, each factor truncated to its b "
          "largest coefficients; error of the same truncated sum in float32 vs float64):",
          "",
          "| b | retained terms | rel. error (mean) | bound |", "|---|---|---|---|"]
    for r in bb:
        L.append(f"| {r['budget']} | {r['terms']:.0f} | {e(r['seq_rel_mean'])} | "
                 f"{e(r['bound_sqrt_rel'])} |")
    L += ["", "Relighting (synthetic cube-map vertices, float32 V, T, M = Σ_k C_ijk L_k and "
          "sparse products vs float64):", "",
          "| n | budget | rel. error float32 | rigorous bound | pixel ground truth in float32 |",
          "|---|---|---|---|---|"]
    for r in p["relighting"]:
        L.append(f"| {r['n']} | {r['budget'] or 'all'} | {e(r['rel_error_f32'])} | "
                 f"{e(r['rigorous_bound_rel'])} | {e(r['pixel_ground_truth_rel_error_f32'])} |")
    worst_pos = max(r["seq_rel_max"] for r in pos)
    cmax = max(r["seq_c_max"] for r in p["by_n"])
    L += ["",
          "**Failure mode.** The float32 error of a sequential sum grows like √nnz (from "
          f"{e(pos[0]['seq_rel_mean'])} at n = {pos[0]['n']} to {e(pos[-1]['seq_rel_mean'])} "
          f"at n = {pos[-1]['n']}) and with the number of retained coefficients; pairwise "
          f"summation stays at a few u. The measured constant is c ≤ {cmax:.2f}. The "
          "bound on the relative error is Σ|t|/|S| times that: ≈ "
          f"{pos[-1]['A_over_S']:.1f} for positive signals, but up to "
          f"{max(r['A_over_S'] for r in sig):.0f} for zero-mean signals, where the measured "
          f"error grew only {sig[-1]['seq_rel_mean'] / pos[-1]['seq_rel_mean']:.1f}x (the "
          "worst case is loose); a product integral that cancels to (near) 0 — disjoint "
          "spikes, a shadow boundary against a signed lobe — has no relative accuracy at all, "
          "only the absolute bound.",
          "",
          "**Recommendation.** float32 is safe for relighting-type sums (positive factors): "
          f"relative error ≤ {worst_pos:.0e} up to n = {pos[-1]['n']} "
          f"({pos[-1]['nnz']:.2g} terms) even when summed sequentially, and ≈ "
          f"{max(r['rel_error_f32'] for r in p['relighting']):.0e} in the relighter. "
          "Accumulate in float64 (or pairwise) when nnz·u approaches the accuracy you need, "
          "and whenever the integrand changes sign; keep tensors in float64 when they feed "
          "error estimates below 1e-7.",
          ""]
    # filters
    rows = f["rows"]
    syms = [r for r in rows if r["family"] in ("sym2", "sym3", "sym4", "sym5", "sym6",
                                               "sym7", "sym8")]
    s3 = next((r for r in rows if r["family"] == "sym3"), None)
    L += ["## 3. Filter tables: published vs repaired",
          "",
          "![filters](figures/stability_filters.png)",
          "",
          f"Basis built with PyWavelets directly (`pywt.Wavelet(name)`, `pywt.wavedec(..., "
          f"mode=\"periodization\", level=log2 n)`, n = {f['n']}) against `wt.basis_matrix`; "
          "identity error = max over random positive signals of "
          "|Σ C F G H − Σ f g h| / Σ f g h with C built from the same basis.",
          "",
          "| family | published defect | repaired defect | identity error, published | "
          "identity error, repaired | max \\|C_pub − C_repaired\\| |",
          "|---|---|---|---|---|---|"]
    for r in rows:
        L.append(f"| {r['family']} | {e(r['published_defect'])} | {e(r['repaired_defect'])} | "
                 f"{e(r['identity_rel_error_published'])} | "
                 f"{e(r['identity_rel_error_repaired'])} | {e(r['tensor_difference'])} |")
    L += ["",
          "**Failure mode.** PyWavelets' symlet tables (sym2 … sym8) are accurate to about 12 "
          "digits: the basis is orthonormal only to "
          f"{e(min(r['published_defect'] for r in syms))} … "
          f"{e(max(r['published_defect'] for r in syms))}"
          + (f" (sym3: {e(s3['published_defect'])})" if s3 else "") +
          ", and the triple-product identity breaks at that level "
          f"(up to {e(max(r['identity_rel_error_published'] for r in syms))}). The Daubechies "
          "and Coiflet tables need no repair; sym9 and sym10 are off by only ~1e-14.",
          "",
          "**Recommendation.** Build tensors only through wavetensor's repaired filters "
          f"(defect ≤ {e(max(r['repaired_defect'] for r in rows))}, identity ≤ "
          f"{e(max(r['identity_rel_error_repaired'] for r in rows))}); do not mix "
          "coefficients computed with `pywt.Wavelet('symN')` into them when agreement beyond "
          "1e-11 matters (see [filters.md](filters.md)).",
          ""]
    # pruning
    L += ["## 4. Pruning: error vs tolerance",
          "",
          "![pruning](figures/stability_pruning.png)",
          "",
          "For each tolerance the tensor is rebuilt with `tol` and compared entry by entry "
          "with the un-pruned one (`tol=0`). \"reported\" is `T.stats[\"pruned_frobenius\"]`.",
          ""]
    for c in pr["cases"]:
        L += [f"**{label(tuple(c['families']))}, shape {tuple(c['shape'])}, {c['mode']}** "
              f"(un-pruned nnz {c['nnz_unpruned']}, ‖C‖_F = {c['frobenius_unpruned']:.3g})",
              "",
              "| tol | entries dropped | ‖ΔC‖_F true | reported | mismatch | ‖ΔC‖/‖C‖ | "
              "product-integral rel. error |",
              "|---|---|---|---|---|---|---|"]
        for r in c["rows"]:
            L.append(f"| {r['tol']:.0e} | {100 * (1 - r['kept_fraction']):.1f} % | "
                     f"{e(r['true_frobenius'])} | {e(r['reported_frobenius'])} | "
                     f"{e(r['report_rel_mismatch'])} | {e(r['rel_frobenius'])} | "
                     f"{e(r['product_integral_rel_error'])} |")
        L.append("")
    mism = max(r["report_rel_mismatch"] for c in pr["cases"] for r in c["rows"])

    def at(case, tol):
        return next((r for r in case["rows"] if abs(r["tol"] / tol - 1) < 1e-9), None)

    L += ["Summary (entries dropped / relative Frobenius error / product-integral error "
          "for smooth signals):", "",
          "| case | tol 1e-14 | tol 1e-8 | tol 1e-4 | tol 1e-2 |", "|---|---|---|---|---|"]
    for c in pr["cases"]:
        cells = []
        for tol in (1e-14, 1e-8, 1e-4, 1e-2):
            r = at(c, tol)
            cells.append("—" if r is None else
                         f"{100 * (1 - r['kept_fraction']):.1f} % / {e(r['rel_frobenius'])} / "
                         f"{e(r['product_integral_rel_error'])}")
        L.append(f"| {label(tuple(c['families']))} {tuple(c['shape'])} {c['mode']} | "
                 + " | ".join(cells) + " |")
    big = [(r["rel_frobenius"] / r["tol"]) for c in pr["cases"] for r in c["rows"]
           if r["tol"] >= 1e-4 and r["rel_frobenius"] > 1e-12]
    onset, costly = [], []
    for c in pr["cases"]:
        base = 1 - c["rows"][0]["kept_fraction"]
        first = next((r for r in c["rows"] if 1 - r["kept_fraction"] > base + 0.01), None)
        if first is not None and len(c["shape"]) > 1:
            onset.append(first["tol"])
        costly += [r["rel_frobenius"] for r in c["rows"] if 1 - r["kept_fraction"] > 0.25]
    one_d = next((c for c in pr["cases"] if len(c["shape"]) == 1), None)
    r8 = at(one_d, 1e-8) if one_d else None
    r8_text = "" if r8 is None else (
        f" For {label(tuple(one_d['families']))} on {tuple(one_d['shape'])}, tol 1e-8 drops "
        f"{100 * (1 - r8['kept_fraction']):.1f} % of the entries (round-off zeros included) "
        f"at relative error {e(r8['rel_frobenius'])} (product integral "
        f"{e(r8['product_integral_rel_error'])}).")
    L += ["",
          f"The reported error matches the true one to {e(mism)} relative in every case, it "
          "is monotone in tol, and |Σ (C − C_pruned) F G H| ≤ reported · ‖F‖‖G‖‖H‖ "
          "(Cauchy–Schwarz) turns it into a bound on any product integral.",
          "",
          "**Failure mode.** The tolerance is a threshold on 1-D branch entries "
          "(|C| ≤ tol · S), not an error bound: once it bites, the relative Frobenius error "
          f"is {min(big):.1f} … {max(big):.1f} × tol here, above tol in 1-D, because many "
          "dropped entries add up. The first few percent dropped (at any tol ≤ 1e-14, the "
          "default 64 eps included) are round-off zeros; beyond them 2-D and cube-map tensors "
          f"save nothing more until tol ≈ {e(min(onset)) if onset else '—'} … "
          f"{e(max(onset)) if onset else '—'}, and large savings (> 25 % of the entries) cost "
          f"a relative tensor error of {e(min(costly)) if costly else '—'} … "
          f"{e(max(costly)) if costly else '—'}. Product integrals of smooth signals "
          "degrade much less than the Frobenius norm suggests (last column)." + r8_text,
          "",
          "**Recommendation.** Keep the default (64 eps) for exact work; choose tol from the "
          "table when memory matters, and read the cost from `T.stats[\"pruned_frobenius\"]`.",
          ""]
    # edges
    w = ed["wraparound"]
    hb = ed["huge"]
    cb = ed["contract_budget"]
    L += ["## 5. Wrap-around, degenerate levels and extreme inputs",
          "",
          "| case | result |", "|---|---|"]
    for r in w["discrete"]:
        L.append(f"| {label(tuple(r['families']))} on {tuple(r['shape'])}, levels = log2 n "
                 f"(support 29 > period) | tensor error vs brute force {e(r['tensor_error'])}, "
                 f"orthonormality {e(r['orth_defect'])} |")
    L += [f"| coif5³ continuous on (8,), vs quadrature q = 64 | "
          f"{e(w['continuous_coif5_n8_vs_quadrature_q64'])} relative |",
          f"| n = 2, every family (1-D and 2-D) | max error vs brute force {e(ed['n2_max_error'])} |",
          f"| levels = 0 (pixel basis), (6, 4, 4) | nnz = {ed['levels0']['nnz']} = N, "
          f"C_ijk = δ_ij δ_jk exactly: {ed['levels0']['diagonal_ones']} |"]
    for r in ed["relight_budget"]:
        L.append(f"| WaveletRelighter, budget {r['budget'] or 'all'} for V, T and L | "
                 f"relative L2 error {r['rel_l2']:.3g}, vertices relit to 0: "
                 f"{100 * r['zero_vertices']:.0f} % |")
    L += [f"| binding_tensor((haar, db3, db3), (6, 512, 512)) then .coords | built in "
          f"{hb['build_s']:.2f} s (nnz {hb['nnz']:.3g}, {hb['materialise_gib']:.0f} GiB to "
          f"materialise); MemoryBudgetError naming T.slice / T.contract after "
          f"{1e3 * hb['refuse_s']:.0f} ms, {hb['peak_traced_bytes'] / 2**20:.0f} MiB traced |",
          f"| T.contract(dense vector), (6, 8, 8), budget {cb['budget_bytes'] / 2**20:.0f} MiB "
          f"| .coords refused: {cb['coords_refused']}; dense-vector contract "
          + (f"refused before allocating (MemoryBudgetError, "
             f"{cb['contract_peak_bytes'] / 2**20:.1f} MiB traced) |" if cb["contract_refused"]
             else f"ran with {cb['contract_peak_bytes'] / 2**20:.1f} MiB peak for a "
                  f"{cb['result_bytes'] / 2**20:.2f} MiB result |"),
          "| all-zero signals | product integral exactly 0.0 |",
          "| constant signals | only the scaling coefficient(s) nonzero (others ≤ 1e-14); "
          "product integral = N·c³ to 1e-14 |",
          "| single-pixel spikes | same pixel: 1 to 1e-14; disjoint pixels: \\|result\\| ≤ 1e-14 "
          "(round-off of O(1) terms that cancel) |",
          "| NaN / Inf | ValueError naming the argument (`x`, `c`, `factors[i]`, `vector`, `V`, "
          "`T`, `lighting L`) |",
          "| wrong-length factors, wrong number of families, non-square or non-power-of-two "
          "grids, mismatched relighter tensor | ValueError / TypeError saying what to fix |",
          "",
          "**Failure modes.** A budget of 1 (or any budget below the 6 face-scaling "
          "coefficients of a cube map) keeps one face's average per factor: most vertices "
          "come out exactly 0 (relative error ≈ 1); the result is finite and the error is "
          "reported, but meaningless — use budgets ≥ 6, in practice ≥ 16.",
          "",
          "**Memory budget of slices and contractions.** `BindingTensor.contract` and "
          "`slice` count the entries they would expand in C before allocating anything and "
          "raise `MemoryBudgetError` over the budget; `WaveletRelighter.contract` then splits "
          "the lighting support and retries (`test_contract_respects_the_memory_budget`). "
          "(An earlier version expanded every touched entry first: a dense contraction at "
          "(6, 64, 64) needed ≈ 47 GB.)",
          ""]
    return "\n".join(L) + "\n"


# ---------------------------------------------------------------------------------------
def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0],
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--quick", action="store_true", help="small sizes, output to OUT only")
    ap.add_argument("--out", default=None, metavar="DIR",
                    help="results folder (default benchmarks/results; a temporary folder "
                         "with --quick)")
    args = ap.parse_args(argv)
    out = args.out or (tempfile.mkdtemp(prefix="wt-stability-quick-") if args.quick
                       else os.path.join(ROOT, "benchmarks", "results"))
    docs = out if args.quick else os.path.join(ROOT, "docs")
    figs = out if args.quick else os.path.join(docs, "figures")
    os.makedirs(out, exist_ok=True)
    os.makedirs(figs, exist_ok=True)
    rng = np.random.default_rng(20240606)
    t0 = time.perf_counter()
    doc = {"benchmark": "stability", "quick": bool(args.quick)}
    for name, fn in (("quadrature", quadrature_section), ("precision", precision_section),
                     ("filters", filters_section), ("pruning", pruning_section),
                     ("edges", edges_section)):
        t = time.perf_counter()
        doc[name] = fn(args.quick) if name == "quadrature" else fn(args.quick, rng)
        print(f"{name}: {time.perf_counter() - t:.1f} s", flush=True)
    doc["elapsed_s"] = time.perf_counter() - t0
    doc["environment"] = environment()
    path = os.path.join(out, "stability.json")
    write_json(path, doc, indent=1)
    plot_quadrature(doc["quadrature"], os.path.join(figs, "stability_quadrature.png"))
    plot_precision(doc["precision"], os.path.join(figs, "stability_precision.png"))
    plot_pruning(doc["pruning"], os.path.join(figs, "stability_pruning.png"))
    plot_filters(doc["filters"], os.path.join(figs, "stability_filters.png"))
    md = os.path.join(docs, "stability.md")
    with open(md, "w") as fh:
        fh.write(markdown(doc))
    print(f"wrote {os.path.relpath(path)}, {os.path.relpath(md)} and 4 charts in "
          f"{doc['elapsed_s']:.0f} s")
    return 0


if __name__ == "__main__":
    sys.exit(main())
