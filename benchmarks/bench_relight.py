"""Relighting speed versus accuracy (issue #5): ``wavetensor bench`` with the repository paths.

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

Usage: python benchmarks/bench_relight.py [--quick] [any ``wavetensor bench`` option]
"""
from __future__ import annotations

import os
import sys

from wavetensor.cli import main

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))


def argv(extra):
    quick = "--quick" in extra
    extra = [a for a in extra if a != "--quick"]
    args = ["bench", "--out", os.path.join("benchmarks", "results"),
            "--json-path", os.path.join("benchmarks", "results", "relight.json"),
            "--figure", os.path.join("docs", "figures", "speed_accuracy.png")]
    if quick:
        args += ["--size", "16", "--budgets", "32,64", "--frames", "2", "--tensor-frames", "1"]
    return args + extra


if __name__ == "__main__":
    os.chdir(ROOT)                      # the JSON records paths relative to the repository
    sys.exit(main(argv(sys.argv[1:])))
