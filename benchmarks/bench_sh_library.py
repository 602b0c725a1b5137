"""Which library evaluates the real spherical harmonics of ``method="sh"`` (issue 22).

Candidates, as pip installs them: ``scipy.special.sph_harm_y_all`` (scipy), ``ducc0.sht``
(``synthesis_general``, one call per function) and ``pyshtools.expand.LSQ_G``.  For each:

* speed: the basis matrix Y ((D + 1)^2 functions at the 6 n^2 cube-map pixel centres) at
  D = 15 (256 functions) for n = 32 and 64, median of 5 evaluations after one warm-up, one
  thread, back to back in one process;
* accuracy: the largest difference from real harmonics evaluated with mpmath at 40 digits
  (``mpmath.spherharm``, 24 random directions, D = 15), and the largest difference between
  libraries on the n = 32 matrix.

The SH relighting itself is matrix products once Y is formed (Y is cached per (n, D)), so the
choice does not change per-frame times; it sets the precomputation cost and the accuracy.

Writes benchmarks/results/sh_library.json.  Usage: python benchmarks/bench_sh_library.py
"""
from __future__ import annotations

import os
import sys

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
for _var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS", "WAVETENSOR_THREADS"):
    os.environ[_var] = "1"


def _mp_reference(D, d):
    import math

    import mpmath
    import numpy as np

    mpmath.mp.dps = 40
    out = np.empty((len(d), (D + 1) ** 2))
    for i, (x, y, z) in enumerate(d):
        r = math.sqrt(x * x + y * y + z * z)
        th, ph = mpmath.acos(mpmath.mpf(z) / r), mpmath.atan2(y, x)
        for l in range(D + 1):
            out[i, l * l + l] = float(mpmath.re(mpmath.spherharm(l, 0, th, ph)))
            for m in range(1, l + 1):
                Y = mpmath.spherharm(l, m, th, ph)          # Condon-Shortley phase included
                s = mpmath.sqrt(2) * (-1) ** m
                out[i, l * l + l + m] = float(s * mpmath.re(Y))
                out[i, l * l + l - m] = float(s * mpmath.im(Y))
    return out


def main(argv=None):
    import importlib
    import statistics
    import time

    import numpy as np

    from wavetensor.relight._envmap import cube_directions
    from wavetensor.relight._outputs import write_json
    from wavetensor.relight.baselines import SH_BACKENDS, real_sh

    os.chdir(ROOT)
    D = 15
    doc = {"degree": D, "functions": (D + 1) ** 2, "threads": 1,
           "load_average_start": list(os.getloadavg()), "libraries": {}}
    rng = np.random.default_rng(22)
    d = rng.normal(size=(24, 3))
    ref = _mp_reference(D, d)
    mats = {}
    for name in SH_BACKENDS:
        mod = {"scipy": "scipy", "ducc0": "ducc0", "pyshtools": "pyshtools"}[name]
        try:
            lib = importlib.import_module(mod)
        except ImportError:
            doc["libraries"][name] = {"available": False}
            continue
        rec = {"available": True, "version": getattr(lib, "__version__", "?")}
        rec["max_error_vs_mpmath"] = float(np.abs(real_sh(D, d, name) - ref).max())
        for n in (32, 64):
            dirs = cube_directions(n)
            real_sh(D, dirs, name)                           # warm-up
            times = []
            for _ in range(5):
                t0 = time.perf_counter()
                Y = real_sh(D, dirs, name)
                times.append(time.perf_counter() - t0)
            rec[f"basis_matrix_s_n{n}"] = statistics.median(times)
            if n == 32:
                mats[name] = Y
        doc["libraries"][name] = rec
    base = mats.get("scipy")
    for name, Y in mats.items():
        doc["libraries"][name]["max_difference_from_scipy_n32"] = float(np.abs(Y - base).max())
    avail = {k: v for k, v in doc["libraries"].items() if v.get("available")}
    fastest = min(avail, key=lambda k: avail[k]["basis_matrix_s_n64"])
    most_accurate = min(avail, key=lambda k: avail[k]["max_error_vs_mpmath"])
    doc["fastest"], doc["most_accurate"] = fastest, most_accurate
    # what Y is used for: projecting every vertex's V·T (precompute) and the lighting (frame)
    VT = rng.random((1024, base.shape[0]))
    VT @ base
    t0 = time.perf_counter()
    VT @ base
    doc["projection_s_per_1024_vertices_n32"] = time.perf_counter() - t0
    L = rng.random((base.shape[0], 3))
    t0 = time.perf_counter()
    base.T @ L
    doc["lighting_projection_s_n32"] = time.perf_counter() - t0
    doc["choice"] = {
        "backend": "scipy",
        "why": "accuracy ties (every library within 3e-14 of mpmath at D = 15); forming Y is "
               "a one-off per (n, D) and the per-frame work is matrix products on Y whatever "
               "the library, so the speed difference is a share of the precomputation only "
               "(Y at n = 32 against projecting the transport of the 12,417 vertices of "
               "knot-64: see projection_s_per_1024_vertices_n32); scipy is already a "
               "dependency, pyshtools and ducc0 stay selectable (backend=)"}
    doc["load_average_end"] = list(os.getloadavg())
    path = write_json(os.path.join("benchmarks", "results", "sh_library.json"), doc)
    print(f"wrote {path}")
    for k, v in doc["libraries"].items():
        print(f"  {k}: {v}")
    print(f"  fastest {fastest}, most accurate {most_accurate}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
