"""``wavetensor relight`` at its default settings: the new default (interval faces) against the
old one (periodized faces), and any other boundary/route given (issue #11, "Must show" 3).

Both runs are :func:`wavetensor.relight.relight` with every argument at its default except
``boundary`` (and ``method``), in this one process, so the numbers compare directly: the knot
scene (size 64), the sky map, n = 32, Haar visibility with D6 transport and lighting, 128 V
and T coefficients per vertex, 16 / 64 / 128 lighting coefficients.  Each run also reports
the ground truth's own error (n against 2n on a vertex sample).

Usage: python benchmarks/bench_relight_default.py [--envmap sky] [--out DIR]
"""
from __future__ import annotations

import argparse
import os
import tempfile

from wavetensor._atomic import write_json
from wavetensor.relight import relight

RUNS = (("interval", "auto"), ("periodic", "auto"), ("interval", "tensor"))


def main(argv=None):
    here = os.path.dirname(os.path.abspath(__file__))
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--envmap", default="sky")
    ap.add_argument("--out", default=os.path.join(here, "results"))
    args = ap.parse_args(argv)
    docs = {}
    with tempfile.TemporaryDirectory() as tmp:
        for boundary, method in RUNS:
            key = f"{boundary}-{method}"
            doc = relight(envmap=args.envmap, boundary=boundary, method=method,
                          out=os.path.join(tmp, key), progress=False)
            for k in ("views", "metrics"):
                doc.pop(k, None)
            for r in doc["results"]:
                r.pop("files", None)
            docs[key] = doc
            errs = " / ".join(f"{r['relative_l2']:.4f}" for r in doc["results"])
            times = " / ".join(f"{r['time_per_frame_s']:.3f}" for r in doc["results"])
            print(f"{key:<18} rel. L2 {errs}  s/frame {times}  route {doc['method']}  "
                  f"reference {doc['reference']['vertex_relative_l2']:.4f}", flush=True)
    new, old = docs["interval-auto"], docs["periodic-auto"]
    summary = {
        "settings": "wavetensor relight defaults (knot size 64, n = 32, haar/db3/db3, "
                    "V = T = 128, L = 16/64/128, glossy 32) on map " + args.envmap,
        "new_default_boundary": new["boundary"],
        "old_default_boundary": old["boundary"],
        "relative_l2_new": [r["relative_l2"] for r in new["results"]],
        "relative_l2_old": [r["relative_l2"] for r in old["results"]],
        "new_beats_old_at_every_budget": all(
            a["relative_l2"] < b["relative_l2"] for a, b in zip(new["results"], old["results"])),
        "reference_vertex_relative_l2": new["reference"]["vertex_relative_l2"],
        "interval_tensor_vs_factored_vertex_l2": [
            abs(a["vertex_relative_l2"] - b["vertex_relative_l2"])
            for a, b in zip(docs["interval-tensor"]["results"], new["results"])],
    }
    path = os.path.join(args.out, f"relight_default_{args.envmap}.json")
    write_json(path, {"summary": summary, "runs": docs}, indent=1)
    print(f"wrote {path}")


if __name__ == "__main__":
    main()
