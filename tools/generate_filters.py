#!/usr/bin/env python
"""Generate high-precision ("repaired") orthogonal wavelet low-pass filters.

PyWavelets publishes its filter tables with limited accuracy (the symlet
tables carry orthonormality defects of up to ~1e-12).  This script starts
from each published ``dec_lo`` table and refines it with minimum-norm
Newton (Gauss-Newton) steps in 50-digit mpmath arithmetic (80 or 120 digits
for a family that does not converge in 50: WORKING_DIGITS) on the defining
equations of the filter:

* orthonormality        sum_k h_k h_{k+2m} = delta_{m0},       m = 0..p-1
* normalisation         sum_k h_k = sqrt(2)
* wavelet moments       sum_k (-1)^k k^q h_k = 0,              q = 0..vm-1
* (coiflets only) scaling-function moments
                        sum_k (k - s)^q h_k = 0,               q = 1..vm_phi

Linearly dependent equations are dropped (greedy rank test on the float64
Jacobian at the published filter); after convergence *all* equations,
dropped ones included, are checked.  Because the Newton steps have minimum
norm, the result is the solution nearest to the published table: the same
filter, computed accurately.

Outputs ``wavetensor/_filter_data.py`` and ``docs/filters.md``.

Run:  python tools/generate_filters.py                       (every family)
      python tools/generate_filters.py --only coif12,coif13  (incremental)

The high-precision refinement is pure-Python mpmath and takes minutes for each long
filter (coif12 onwards).  ``--only NAMES`` (comma-separated canonical names)
refines only those families; every other family's repaired filter is read
from the existing ``wavetensor/_filter_data.py`` (a family that is neither
named nor there is an error).  Everything else -- the filter-bank convention
check, published/repaired basis defect, filter defect, change vs published,
the wavedec comparison and all the asserts -- is recomputed in float64 for
*every* family, so the module and docs written are exactly what a full run
gives.  Checked by running ``--only db3,coif11`` on the committed outputs of a
full run (68 families, before coif12-coif17): ``git diff --exit-code
wavetensor/_filter_data.py docs/filters.md`` was empty (byte-identical files);
and again, with the final version of this script, on the outputs of the
``--only coif12,...,coif17`` run (``cmp``: byte-identical).  The refinement
is deterministic, so a re-refined family reproduces its committed filter bit
for bit; the same comparison is made in-script (a named family that is
already in the module must come out identical, or the run stops).
"""

from __future__ import annotations

import argparse
import json
import math
import os
import runpy
import sys
import time
import warnings

import mpmath as mp
import numpy as np
import pywt

mp.mp.dps = 50

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
DATA_PATH = os.path.join(ROOT, "wavetensor", "_filter_data.py")
DOCS_PATH = os.path.join(ROOT, "docs", "filters.md")

FAMILIES = (
    ["haar"]
    + [f"db{i}" for i in range(2, 39)]
    + [f"sym{i}" for i in range(2, 21)]
    + [f"coif{i}" for i in range(1, 18)]
)

#: Working precisions (decimal digits), tried in turn: a family is refined in the first one
#: in which Newton converges and every equation holds (coif14 onwards: the equations are so
#: nearly dependent that 50 digits stall, see docs/pywavelets.md).
WORKING_DIGITS = (50, 80, 120)
N_BASIS = 64          # size of the periodized DWT basis used for the defect
RESIDUAL_TOL = mp.mpf("1e-40")
MAX_ITER = 30
REPAIRED_DEFECT_TOL = 1e-14
MAX_CHANGE_TOL = 1e-10
WAVEDEC_TOL = 1e-9


# --------------------------------------------------------------------------
# Filter-bank conventions (must match pywt exactly; verified in main()).
# --------------------------------------------------------------------------
def filter_bank(dec_lo):
    """(dec_lo, dec_hi, rec_lo, rec_hi) from dec_lo using pywt's conventions:
    dec_hi[k] = (-1)^(k+1) dec_lo[L-1-k], rec_lo = reversed dec_lo,
    rec_hi = reversed dec_hi."""
    dec_lo = [float(x) for x in dec_lo]
    L = len(dec_lo)
    dec_hi = [(-1.0) ** (k + 1) * dec_lo[L - 1 - k] for k in range(L)]
    rec_lo = dec_lo[::-1]
    rec_hi = dec_hi[::-1]
    return dec_lo, dec_hi, rec_lo, rec_hi


def make_wavelet(name, dec_lo):
    return pywt.Wavelet(name, filter_bank=filter_bank(dec_lo))


# --------------------------------------------------------------------------
# Constraint system
# --------------------------------------------------------------------------
class System:
    """Equations F_i(h) = 0 (each scaled to O(1)) with exact Jacobians."""

    def __init__(self, name, L):
        w = pywt.Wavelet(name)
        self.L = L
        self.p = L // 2
        self.vm = w.vanishing_moments_psi
        self.vm_phi = w.vanishing_moments_phi if name.startswith("coif") else 0
        self.labels = []
        # Equations are stored as callables on mpmath vectors.
        self._eqs = []
        p = self.p
        for m in range(p):
            self.labels.append(f"orth m={m}")
            self._eqs.append(("orth", m))
        # H(pi) = 0 (q = 0 wavelet moment) comes before the normalisation:
        # on the orthonormality manifold (sum h)^2 + (sum (-1)^k h)^2 = 2
        # identically, so at a solution the gradient of sum h is tangentially
        # dependent on the orthonormality gradients (the rank test drops it),
        # while the alternating sum is transversal.  sum h = sqrt(2) is still
        # checked at the end.
        for q in range(0, self.vm):
            self.labels.append(f"psi moment q={q}")
            self._eqs.append(("psi", q))
        self.shift = None
        if self.vm_phi:
            h = np.asarray(w.dec_lo, dtype=float)
            s = float(np.dot(np.arange(L), h) / h.sum())
            self.shift = int(round(s))
            assert abs(s - self.shift) < 1e-8, (name, s)
            for q in range(1, self.vm_phi + 1):
                self.labels.append(f"phi moment q={q}")
                self._eqs.append(("phi", q))
        self.labels.append("sum")
        self._eqs.append(("sum", None))
        # The moment equations are linear: replace each group by an orthonormal basis of
        # its span (Gram-Schmidt in 50 digits).  Same solutions, but the rows stay well
        # conditioned for long filters, where the raw k^q rows are nearly collinear
        # (db12 onwards the float rank test below would drop a needed psi moment).
        self._coef = {}
        for kind, qs in (("psi", range(0, self.vm)), ("phi", range(1, self.vm_phi + 1))):
            basis = []
            for q in qs:
                if kind == "psi":
                    v = [(-1) ** k * (mp.mpf(k) ** q if q else mp.mpf(1)) for k in range(L)]
                else:
                    v = [mp.mpf(k - self.shift) ** q for k in range(L)]
                for b in basis:
                    dot = mp.fsum(x * y for x, y in zip(b, v))
                    v = [x - dot * y for x, y in zip(v, b)]
                nv = mp.sqrt(mp.fsum(x * x for x in v))
                v = [x / nv for x in v]
                basis.append(v)
                self._coef[(kind, q)] = v

    def residual_and_jacobian(self, h, rows=None):
        L = self.L
        idx = range(len(self._eqs)) if rows is None else rows
        F, J = [], []
        for i in idx:
            kind, q = self._eqs[i]
            grad = [mp.mpf(0)] * L
            if kind == "orth":
                m = q
                val = -mp.mpf(1) if m == 0 else mp.mpf(0)
                for k in range(L - 2 * m):
                    val += h[k] * h[k + 2 * m]
                    grad[k] += h[k + 2 * m]
                    grad[k + 2 * m] += h[k]
            elif kind == "sum":
                val = sum(h) - mp.sqrt(2)
                grad = [mp.mpf(1)] * L
            else:
                coef = self._coef[(kind, q)]
                val = mp.fsum(c * x for c, x in zip(coef, h))
                grad = coef
            F.append(val)
            J.append(grad)
        return F, J

    def independent_rows_mp(self, h, tol=mp.mpf("1e-25")):
        """Greedy rank selection in working precision at a (nearly exact) filter h."""
        _, J = self.residual_and_jacobian(h)
        basis, keep = [], []
        for i, row in enumerate(J):
            nr = mp.sqrt(mp.fsum(x * x for x in row))
            v = [x / nr for x in row]
            for b in basis:
                dot = mp.fsum(x * y for x, y in zip(b, v))
                v = [x - dot * y for x, y in zip(v, b)]
            nv = mp.sqrt(mp.fsum(x * x for x in v))
            if nv > tol:
                basis.append([x / nv for x in v])
                keep.append(i)
        return keep

    def independent_rows(self, h_float):
        """Greedy rank selection (rows in priority order) on the float Jacobian."""
        h = [mp.mpf(x) for x in h_float]
        _, J = self.residual_and_jacobian(h)
        Jf = np.array([[float(x) for x in row] for row in J])
        basis, keep = [], []
        for i, row in enumerate(Jf):
            v = row / np.linalg.norm(row)
            for b in basis:
                v = v - np.dot(b, v) * b
            nv = np.linalg.norm(v)
            if nv > 1e-7:
                basis.append(v / nv)
                keep.append(i)
        return keep


def refine(name, h_pub):
    L = len(h_pub)
    sysm = System(name, L)
    rows = sysm.independent_rows(h_pub)
    h = [mp.mpf(x) for x in h_pub]  # exact binary values of the published table
    history = []
    stalled = False
    for _it in range(MAX_ITER):
        F, J = sysm.residual_and_jacobian(h, rows)
        res = max(abs(x) for x in F)
        history.append(res)
        if res < RESIDUAL_TOL:
            break
        Jm = mp.matrix(J)
        Fm = mp.matrix(F)
        y = mp.lu_solve(Jm * Jm.T, Fm)
        d = Jm.T * y
        h = [h[k] - d[k] for k in range(L)]
    else:
        # The float rank test kept rows that are dependent to ~1e-16 at the published table
        # (coif14 in 50 digits: J J^T is then nearly singular and Newton stalls near 1e-29);
        # the rank test in working precision below is tried instead.
        stalled = True
    # Check every equation, including the ones dropped as dependent.
    F_all, _ = sysm.residual_and_jacobian(h)
    worst = max(abs(x) for x in F_all)
    retry_converged = not stalled
    for _retry in range(3):
        if worst <= mp.mpf("1e-35") and not stalled:
            break
        # The float rank test at the published table dropped an equation that is not
        # dependent (long coiflets), or kept dependent ones (Newton stalled): restart from
        # the published table with the rank test in working precision (threshold 1e-12:
        # dependent rows there are dependent to the table's ~1e-16 accuracy).  Where that
        # system is still too ill-conditioned for the working precision, main() repeats
        # the whole refinement with more digits (WORKING_DIGITS).
        stalled = False
        h = [mp.mpf(x) for x in h_pub]
        rows = sysm.independent_rows_mp(h, tol=mp.mpf("1e-12") * (10 ** _retry))
        retry_converged = False
        for _it in range(MAX_ITER):
            F, J = sysm.residual_and_jacobian(h, rows)
            res = max(abs(x) for x in F)
            history.append(res)
            if res < RESIDUAL_TOL:
                retry_converged = True
                break
            Jm = mp.matrix(J)
            y = mp.lu_solve(Jm * Jm.T, mp.matrix(F))
            d = Jm.T * y
            h = [h[k] - d[k] for k in range(L)]
        F_all, _ = sysm.residual_and_jacobian(h)
        worst = max(abs(x) for x in F_all)
    if worst > mp.mpf("1e-35"):
        bad = [sysm.labels[i] for i, x in enumerate(F_all) if abs(x) > mp.mpf("1e-35")]
        if not retry_converged:       # (then the kept equations fail too)
            raise RuntimeError(f"{name}: Newton did not converge in {mp.mp.dps} digits "
                               f"(last residuals {[mp.nstr(r, 3) for r in history[-3:]]}); "
                               f"{len(bad)} equations above 1e-35")
        raise RuntimeError(f"{name}: dropped equations not satisfied: {bad}")
    dropped = [sysm.labels[i] for i in range(len(sysm.labels)) if i not in rows]
    return h, sysm, rows, dropped, history, worst


# --------------------------------------------------------------------------
# Defect measures
# --------------------------------------------------------------------------
def basis_defect(wavelet, n=N_BASIS):
    level = int(round(math.log2(n)))
    W = np.empty((n, n))
    with warnings.catch_warnings():
        # pywt warns that level 6 is "too high" for the longer filters; the
        # periodized transform is still an exact orthogonal change of basis.
        warnings.simplefilter("ignore", UserWarning)
        for x in range(n):
            e = np.zeros(n)
            e[x] = 1.0
            W[:, x] = np.concatenate(pywt.wavedec(e, wavelet, mode="periodization", level=level))
    return float(np.max(np.abs(W @ W.T - np.eye(n))))


def filter_defect(h_float):
    """max_m |sum_k h_k h_{k+2m} - delta_m0|, evaluated exactly (mpmath) on
    the float64 values."""
    h = [mp.mpf(float(x)) for x in h_float]
    L = len(h)
    worst = mp.mpf(0)
    for m in range(L // 2):
        v = mp.fsum(h[k] * h[k + 2 * m] for k in range(L - 2 * m)) - (1 if m == 0 else 0)
        worst = max(worst, abs(v))
    return float(worst)


# --------------------------------------------------------------------------
# Output writers
# --------------------------------------------------------------------------
def write_data_module(results):
    lines = [
        "# generated by tools/generate_filters.py — do not edit",
        '"""Repaired orthogonal wavelet low-pass (dec_lo) filters.',
        "",
        "Each filter is the PyWavelets table refined by Newton iteration in",
        "50-digit (where needed 80- or 120-digit) arithmetic on the orthonormality,",
        "normalisation and",
        "vanishing-moment equations, then rounded to float64.  See docs/filters.md.",
        "",
        "PUBLISHED_DEFECT / REPAIRED_DEFECT: max|W W^T - I| of the n=64",
        "periodized full-depth DWT matrix in float64 (pywt).  MAX_FILTER_CHANGE:",
        "max_k |h_repaired[k] - h_published[k]|.",
        '"""',
        "",
        "FILTERS = {",
    ]
    for name, r in results.items():
        lines.append(f"    {name!r}: (")
        for x in r["h"]:
            lines.append(f"        {x!r},")
        lines.append("    ),")
    lines.append("}")
    for dictname, key in (
        ("VANISHING_MOMENTS", "vm"),
        ("PUBLISHED_DEFECT", "pub_defect"),
        ("REPAIRED_DEFECT", "rep_defect"),
        ("MAX_FILTER_CHANGE", "change"),
    ):
        lines.append("")
        lines.append(f"{dictname} = {{")
        for name, r in results.items():
            lines.append(f"    {name!r}: {r[key]!r},")
        lines.append("}")
    with open(DATA_PATH, "w", encoding="utf-8") as f:
        f.write("\n".join(lines) + "\n")


def fmt(x):
    return "0" if x == 0 else f"{x:.1e}"


def write_docs(results):
    out = [
        "<!-- generated by tools/generate_filters.py — do not edit -->",
        "# Wavelet filters",
        "",
        "## Why repaired filters",
        "",
        "wavetensor's binding coefficients assume that every wavelet basis is",
        "orthonormal to machine precision.  The filter tables that PyWavelets",
        "publishes are not quite accurate enough for that: the symlet tables in",
        "particular are given to only about 12 correct digits, so the discrete",
        "wavelet basis built from them is orthonormal only to ~1e-12 rather than",
        "to round-off (~1e-16).",
        "",
        "## How",
        "",
        "`tools/generate_filters.py` starts from each published `dec_lo` table",
        "and refines it with minimum-norm Newton steps",
        "(Δ = Jᵀ(JJᵀ)⁻¹ r) in 50-digit `mpmath` arithmetic on the equations",
        "that define the filter (in 80, then 120 digits for a family whose",
        "nearly dependent equations stall the iteration in 50):",
        "",
        "* orthonormality: Σₖ hₖ hₖ₊₂ₘ = δₘ₀ for m = 0 … L/2 − 1;",
        "* normalisation: Σₖ hₖ = √2;",
        "* wavelet vanishing moments: Σₖ (−1)^k k^q hₖ = 0 for q = 0 … vm − 1",
        "  (solved as an orthonormal basis of their span, formed in 50 digits, so",
        "  that the rows stay well conditioned for long filters up to db38/coif17;",
        "  q = 0 is H(π) = 0, which the solver uses in place of the",
        "  normalisation — on the orthonormal filters the latter is tangent, not",
        "  transversal — the normalisation is still verified);",
        "* coiflets additionally: scaling-function moments",
        "  Σₖ (k − s)^q hₖ = 0 for q = 1 … vm − 1 (s = the filter's integer centre).",
        "",
        "Linearly dependent equations are dropped (rank test on the Jacobian);",
        "all equations, dropped ones included, hold to < 1e-35 at the end.  The",
        "iteration stops when the residual is below 1e-40 and the result is",
        "rounded to float64.  Because each Newton step has minimum norm and the",
        "published table is already within ~1e-12 of a solution, the repaired",
        "filter is *the same filter*, computed accurately: it differs from the",
        "published one by at most the published error (last column).",
        "",
        "The high-pass and reconstruction filters follow PyWavelets' own",
        "conventions: `dec_hi[k] = (−1)^(k+1) dec_lo[L−1−k]`, `rec_lo` =",
        "reversed `dec_lo`, `rec_hi` = reversed `dec_hi`.",
        "",
        "Defects are max|W Wᵀ − I| of the 64 × 64 periodized, full-depth",
        "(6-level) DWT matrix, computed in float64 with `pywt.wavedec`.",
        "",
        "| family | length | vanishing moments | published defect | repaired defect | max filter change |",
        "|---|---|---|---|---|---|",
    ]
    for name, r in results.items():
        out.append(
            f"| {name} | {len(r['h'])} | {r['vm']} | {fmt(r['pub_defect'])} | "
            f"{fmt(r['rep_defect'])} | {fmt(r['change'])} |"
        )
    out += [
        "",
        "Filter-level defect max_m |Σₖ hₖ hₖ₊₂ₘ − δₘ₀|, evaluated exactly on",
        "the float64 coefficients:",
        "",
        "| family | published | repaired |",
        "|---|---|---|",
    ]
    for name, r in results.items():
        out.append(f"| {name} | {fmt(r['pub_fdefect'])} | {fmt(r['rep_fdefect'])} |")
    with open(DOCS_PATH, "w", encoding="utf-8") as f:
        f.write("\n".join(out) + "\n")


# --------------------------------------------------------------------------
def load_existing():
    """The repaired filters of the existing data module, as lists of floats (empty if none).

    Read with runpy (not ``import wavetensor``) so the package is not built or imported."""
    if not os.path.exists(DATA_PATH):
        return {}
    return {name: [float(x) for x in h] for name, h in runpy.run_path(DATA_PATH)["FILTERS"].items()}


def parse_args(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--only", default="",
                    help="comma-separated families to refine (others are taken from the "
                         "existing wavetensor/_filter_data.py); default: refine every family")
    ap.add_argument("--dump-refined", default="", metavar="PATH",
                    help="after each refined family, (re)write PATH as JSON {name: filter} "
                         "(keeps the long refinements of a run that stops later)")
    return ap.parse_args(argv)


def main(argv=None):
    args = parse_args(argv)
    t0 = time.time()
    only = [x.strip() for x in args.only.split(",") if x.strip()]
    existing = {}
    if only:
        unknown = [x for x in only if x not in FAMILIES]
        if unknown:
            raise SystemExit(f"--only: not in FAMILIES: {', '.join(unknown)}")
        existing = load_existing()
        missing = [x for x in FAMILIES if x not in only and x not in existing]
        if missing:
            raise SystemExit(f"--only: {', '.join(missing)} are neither named nor in "
                             f"{os.path.relpath(DATA_PATH, ROOT)}; name them too")
    rng = np.random.default_rng(12345)
    signal = rng.standard_normal(1000)
    results = {}
    timings = {}
    refined_so_far = {}
    for name in FAMILIES:
        t_family = time.time()
        w_pub = pywt.Wavelet(name)
        h_pub = np.asarray(w_pub.dec_lo, dtype=float)

        # Verify our filter-bank convention reproduces pywt's own tables.
        fb = filter_bank(h_pub)
        for got, ref, lab in zip(fb[1:], (w_pub.dec_hi, w_pub.rec_lo, w_pub.rec_hi),
                                 ("dec_hi", "rec_lo", "rec_hi")):
            err = np.max(np.abs(np.asarray(got) - np.asarray(ref)))
            assert err <= 1e-15, f"{name}: {lab} convention mismatch ({err})"

        reused = bool(only) and name not in only
        if reused:
            h_rep = existing[name]
            dropped, iters = [], None
        elif name == "haar":
            h_rep = [math.sqrt(0.5)] * 2  # correctly rounded 1/sqrt(2)
            dropped, iters = [], 0
        else:
            failures = []
            for dps in WORKING_DIGITS:
                try:
                    with mp.workdps(dps):
                        h_mp, sysm, rows, dropped, history, worst = refine(name, h_pub)
                    break
                except (RuntimeError, ZeroDivisionError) as exc:
                    failures.append(f"{dps} digits: {exc}")
                    print(f"{name}: not refined in {dps} digits "
                          f"({time.time() - t_family:.1f} s): {str(exc)[:200]}", flush=True)
            else:
                raise RuntimeError(f"{name}: " + "; ".join(failures))
            h_rep = [float(x) for x in h_mp]
            if name == "db2":
                # Closed form (1+r3, 3+r3, 3-r3, 1-r3)/(4 r2), pywt order reversed.
                r3, r2 = mp.sqrt(3), mp.sqrt(2)
                exact = [(1 - r3), (3 - r3), (3 + r3), (1 + r3)]
                err = max(abs(a - b / (4 * r2)) for a, b in zip(h_mp, exact))
                assert err < mp.mpf("1e-45"), f"db2 closed-form check failed ({err})"
            iters = len(history) - 1
            worst_eq = float(worst)
            if only and name in existing and existing[name] != h_rep:
                raise RuntimeError(f"{name}: re-refined filter differs from the one in "
                                   f"{os.path.relpath(DATA_PATH, ROOT)}")
        timings[name] = time.time() - t_family   # the high-precision refinement
        if args.dump_refined and not reused:
            refined_so_far[name] = h_rep
            with open(args.dump_refined, "w", encoding="utf-8") as f:
                json.dump(refined_so_far, f)
        h_rep_arr = np.asarray(h_rep)
        w_rep = make_wavelet(name + "_repaired", h_rep)

        change = float(np.max(np.abs(h_rep_arr - h_pub)))
        pub_defect = basis_defect(w_pub)
        rep_defect = basis_defect(w_rep)
        r = dict(
            h=h_rep,
            vm=int(w_pub.vanishing_moments_psi),
            pub_defect=pub_defect,
            rep_defect=rep_defect,
            change=change,
            pub_fdefect=filter_defect(h_pub),
            rep_fdefect=filter_defect(h_rep),
        )
        results[name] = r

        # Checks.
        assert rep_defect <= REPAIRED_DEFECT_TOL, f"{name}: repaired defect {rep_defect}"
        assert change <= MAX_CHANGE_TOL, f"{name}: filter moved by {change}"
        wd_err = 0.0
        for mode in ("periodization", "symmetric", "zero"):
            c_pub = pywt.wavedec(signal, w_pub, mode=mode)
            c_rep = pywt.wavedec(signal, w_rep, mode=mode)
            wd_err = max(wd_err, max(float(np.max(np.abs(a - b))) for a, b in zip(c_pub, c_rep)))
        assert wd_err <= WAVEDEC_TOL, f"{name}: wavedec differs by {wd_err}"
        r["wavedec_err"] = wd_err

        if reused:
            how = "reused"
        elif name == "haar":
            how = "closed form"
        else:
            how = f"{dps} digits iters={iters} worst eq {worst_eq:.1e}"
        print(
            f"{name:7s} L={len(h_rep):3d} vm={r['vm']:2d} {how} refine {timings[name]:.1f} s, "
            f"checks {time.time() - t_family - timings[name]:.1f} s  "
            f"basis defect {pub_defect:.1e} -> {rep_defect:.1e}  "
            f"filter defect {r['pub_fdefect']:.1e} -> {r['rep_fdefect']:.1e}  "
            f"max change {change:.1e}  wavedec diff {wd_err:.1e}"
            + (f"  dropped: {', '.join(dropped)}" if dropped else ""),
            flush=True,
        )

    # sym2/sym3 are the same filters as db2/db3 (whose pywt tables are
    # accurate): the independently repaired tables must agree bit for bit.
    for a, b in (("db2", "sym2"), ("db3", "sym3")):
        assert results[a]["h"] == results[b]["h"], f"{a} and {b} disagree after repair"

    write_data_module(results)
    write_docs(results)
    refined = [x for x in FAMILIES if not only or x in only]
    print("refinement times: " + ", ".join(f"{x} {timings[x]:.1f} s" for x in refined
                                            if x != "haar"))
    print(f"wrote {os.path.relpath(DATA_PATH, ROOT)} and {os.path.relpath(DOCS_PATH, ROOT)} "
          f"in {time.time() - t0:.1f} s")
    return 0


if __name__ == "__main__":
    sys.exit(main())
