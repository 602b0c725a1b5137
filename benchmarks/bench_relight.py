"""Relighting speed versus accuracy (issue #5): ``wavetensor.relight.bench`` with the repository paths.

Runs every relighting method on the demo scene (12,417 vertices, 6x32x32 cube maps, glossy
BRDF) and both built-in maps at budgets 32, 64, 128, 256 (V = T = L), each timed over several
frames with the lighting turning 20 degrees per frame (medians):

* pixel domain at n = 32 (the ground truth), n/2 and n/4;
* Haar triple product (Ng et al. 2004, closed form);
* D6 triple product (Haar visibility, D6 transport and lighting) through the binding tensor
  and through the factored contraction;
* the same on boundary-adapted (interval) faces, factored contraction;
* mixed bases (Haar V, D6 T, Coif5 L).

Writes benchmarks/results/relight.json and docs/figures/speed_accuracy.png (relative L2 image
error against time per frame and against numbers stored per vertex, Pareto fronts marked) and
answers whether D6's evaluation is within 3x of Haar's at equal budgets.

Usage: python benchmarks/bench_relight.py [--quick]
"""
from __future__ import annotations

import argparse
import os
import sys

from wavetensor.relight import bench

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="a small scene, two budgets")
    ap.add_argument("--n", type=int, default=32)
    args = ap.parse_args(argv)
    os.chdir(ROOT)                      # the JSON records paths relative to the repository
    kwargs = dict(n=args.n, out=os.path.join("benchmarks", "results"),
                  json_path=os.path.join("benchmarks", "results", "relight.json"),
                  figure=os.path.join("docs", "figures", "speed_accuracy.png"))
    if args.quick:
        kwargs.update(size=16, budgets=(32, 64), frames=2, tensor_frames=1)
    doc = bench(**kwargs)
    c = doc["d6_vs_haar"]
    print(f"wrote {doc['json']} and {doc['figure']} (wall {doc['wall_s']:.0f} s); D6 within 3x "
          f"of Haar (factored): {c['within_3x_basis']}, ratios {c['ratio_range_basis']}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
