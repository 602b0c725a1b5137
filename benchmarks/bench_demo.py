"""The relighting demo (Figures 8-10) as a benchmark: run it, keep its metrics and figures,
and write its tables into docs/relighting.md from the JSON.

Runs ``wavetensor.relight.demo`` on its defaults (knot-64, 12,417 vertices, 6x32x32, sky and
sun, Haar against D6 periodized and on the interval at 16 / 64 / 128 lighting coefficients)
into a temporary folder; copies ``metrics.json`` to ``benchmarks/results/relight_demo.json``
(with the load average) and the four figures to ``docs/figures/``; rewrites the generated
blocks ``demo-table`` and ``demo-claim`` of docs/relighting.md.

``--json PATH`` only writes the metrics there (no figures, no docs): the cross-kernel check
runs it under each ``OPENBLAS_CORETYPE`` and compares the errors (``--compare A B``).

Usage: python benchmarks/bench_demo.py
       python benchmarks/bench_demo.py --json /tmp/demo_nehalem.json
       python benchmarks/bench_demo.py --compare benchmarks/results/relight_demo.json /tmp/x.json
"""
from __future__ import annotations

import argparse
import json
import os
import shutil
import sys
import tempfile

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from _docblocks import load_line, replace_block  # noqa: E402

ROWS = [("haar", "Haar (Ng et al.)"), ("d6", "D6 periodized (tensor)"),
        ("d6_interval", "D6 interval (factored)")]


def _errors(doc):
    """Every relative L2 of the document, keyed by map / method / budget."""
    out = {}
    for mp, rec in doc["maps"].items():
        for method, per_budget in rec["methods"].items():
            for budget, r in per_budget.items():
                out[f"{mp}/{method}/{budget}"] = r["relative_l2"]
    return out


def compare(a_path, b_path):
    with open(a_path, encoding="utf-8") as fh:
        a = _errors(json.load(fh))
    with open(b_path, encoding="utf-8") as fh:
        b = _errors(json.load(fh))
    if a.keys() != b.keys():
        raise SystemExit(f"different entries: {sorted(set(a) ^ set(b))}")
    worst = max(abs(a[k] - b[k]) / max(abs(a[k]), 1e-300) for k in a)
    print(f"{len(a)} relative L2 errors; largest relative difference {worst:.1e}")
    return worst


def tables(doc):
    budgets = [str(b) for b in doc["settings"]["budgets"]]
    lines = ["| map | lighting | " + " | ".join(budgets) + " |", "|---|---|" + "---|" * len(budgets)]
    for mp in ("sky", "sun"):
        methods = doc["maps"][mp]["methods"]
        best = {b: min(methods[m][b]["relative_l2"] for m, _ in ROWS) for b in budgets}
        for key, label in ROWS:
            cells = []
            for b in budgets:
                r = methods[key][b]
                err = f"{r['relative_l2']:.4f}"
                if r["relative_l2"] == best[b]:
                    err = f"**{err}**"
                cells.append(f"{err} ({r['psnr']:.1f}, {r['ssim']:.3f})")
            lines.append(f"| {mp} | {label} | " + " | ".join(cells) + " |")
    table = "\n".join(lines) + f"\n\n({load_line(doc)}; {doc['wall_s']:.0f} s in all.)"
    c = doc["claim"]
    sky, sun = c["sky"], c["sun"]

    def row(d):
        return " / ".join(f"{d[b]:.4f}" for b in budgets)

    claim = (f"* On interval faces the claim {'holds' if c['holds'] else 'does not hold'} "
             f"(`claim.holds = {str(c['holds']).lower()}`): on the smooth sky, D6 lighting and "
             f"transport with Haar visibility give {row(sky['d6_relative_l2'])} against Haar's "
             f"{row(sky['haar_relative_l2'])} at {' / '.join(budgets)} lighting coefficients. With "
             f"V and T not truncated (lighting only): "
             f"{row(sky['lighting_only_magnitude']['d6_relative_l2'])} against "
             f"{row(sky['lighting_only_magnitude']['haar_relative_l2'])}.\n"
             f"* On the sharp sun map: Haar {row(sun['haar_relative_l2'])} against D6 interval "
             f"{row(sun['d6_relative_l2'])} and D6 periodized "
             f"{row(sun['d6_periodized_relative_l2'])}.\n"
             f"* With periodized faces (`claim.holds_periodized = "
             f"{str(c['holds_periodized']).lower()}`): sky D6 periodized "
             f"{row(sky['d6_periodized_relative_l2'])}.")
    mb = str(doc["settings"]["mixed_budget"])
    sky_m = doc["maps"]["sky"]["methods"]

    def mixed(prefix, d6):
        return ", ".join(f"{label} {sky_m[f'{prefix}_{key}'][mb]['relative_l2']:.4f}"
                         for key, label in (("haar", "Haar"), ("coif5", "Coif5"),
                                            ("sym5", "Sym5"))) + \
            f", D6 {sky_m[d6][mb]['relative_l2']:.4f}"

    mixed_text = (f"Mixed bases on the sky map at {mb} lighting coefficients (V Haar, T D6), "
                  f"lighting in each basis: periodized — {mixed('mixed', 'd6')}; on the interval — "
                  f"{mixed('mixedi', 'd6_interval')}.")
    return table, claim, mixed_text


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--json", help="write only the metrics here (no figures, no docs)")
    ap.add_argument("--compare", nargs=2, metavar=("A", "B"),
                    help="largest relative difference between the errors of two runs")
    args = ap.parse_args(argv)
    if args.compare:
        compare(*args.compare)
        return
    from wavetensor.relight import demo

    load0 = list(os.getloadavg())
    with tempfile.TemporaryDirectory() as tmp:
        out = os.path.join(tmp, "demo")
        doc = demo(out=out, progress=False)
        doc["machine"] = {"cpu_count": os.cpu_count(), "loadavg_start": load0,
                          "loadavg_end": list(os.getloadavg()),
                          "OPENBLAS_CORETYPE": os.environ.get("OPENBLAS_CORETYPE")}
        doc.pop("metrics", None)
        target = args.json or os.path.join(ROOT, "benchmarks", "results", "relight_demo.json")
        with open(target, "w", encoding="utf-8") as fh:
            json.dump(doc, fh, indent=1, sort_keys=True, default=str)
            fh.write("\n")
        if args.json:
            print(f"wrote {target}")
            return
        for name in doc["figures"].values():
            shutil.copy(os.path.join(out, name), os.path.join(ROOT, "docs", "figures", name))
    table, claim, mixed_text = tables(doc)
    md = os.path.join(ROOT, "docs", "relighting.md")
    replace_block(md, "demo-table", table)
    replace_block(md, "demo-claim", claim)
    replace_block(md, "demo-mixed", mixed_text)
    print(f"wrote {target}, the figures and the tables of {md}")


if __name__ == "__main__":
    main()
