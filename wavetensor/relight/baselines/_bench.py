"""The baselines' points of ``wavetensor bench`` (fixed view, beside the triple products)."""
from __future__ import annotations

import statistics
import time

import numpy as np

__all__ = ["baseline_records"]


def baseline_records(V, T, n, budgets, maps, rot, frames, imager, truth_img, truth):
    """Records of the double product (Haar, D6 interval), SH and the stored pixel product.

    Parameters
    ----------
    V, T : (P, 6, n, n) arrays
        Visibility and transport at the full face side.
    n : int
    budgets : sequence of int
        Per-vertex and lighting budgets of the double product; SH at the degree whose
        (D + 1)^2 is nearest each.
    maps : sequence of str
    rot : dict map -> list of (6, n, n, 3) lightings
        The timed frames (the first is measured).
    frames : int
    imager : Imager
    truth_img, truth : dict map -> image, (P, 3) ground truth

    Returns
    -------
    list of dict
        One record per (map, method, point), the fields of the bench's wavelet records.
    """
    from wavetensor.relight._pixel import downsample
    from wavetensor.relight._precompute import image_record
    from wavetensor.relight.baselines._double import DoubleRelighter
    from wavetensor.relight.baselines._pixel import StoredPixelRelighter
    from wavetensor.relight.baselines._sh import SHRelighter, sh_count, sh_degree_for

    P = len(V)
    VT = np.empty(V.shape)
    for s in range(0, P, 1024):
        np.multiply(V[s:s + 1024], T[s:s + 1024], out=VT[s:s + 1024])
    jobs = []                                # method, group, label, point, budget, relighter
    for basis, key, label in (("haar", "double_haar", "double product, Haar (Ng 2003)"),
                              ("db3:interval", "double_d6i", "double product, D6 interval")):
        for b in budgets:
            jobs.append((key, key, label, str(b), b, DoubleRelighter(VT, basis, b),
                         lambda r, L, b=b: r.relight(L, b)))
    Y = None
    for D in sorted({sh_degree_for(b) for b in budgets}):
        from wavetensor.relight.baselines._sh import cube_sh_basis
        Y = cube_sh_basis(n, D)
        sh = SHRelighter(VT.reshape(P, -1) @ Y, n, D)
        jobs.append(("sh", "sh", "spherical harmonics (Sloan 2002)", f"D={D}", sh_count(D), sh,
                     lambda r, L: r.relight(L)))
    for k in (0, 1, 2):
        rl = StoredPixelRelighter(VT if k == 0 else downsample(VT, k, "measure"), k,
                                  downsampled=True)
        jobs.append((f"pixel_stored_n{1 << k}" if k else "pixel_stored", "pixel_stored",
                     "pixel domain, V·T stored", f"n={n >> k}", None, rl,
                     lambda r, L: r.relight(L)))
    del VT
    out = []
    for mp in maps:
        for method, group, label, point, budget, rl, run in jobs:
            run(rl, rot[mp][-1])                                 # warm-up, not timed
            times, B0 = [], None
            for f in range(frames):
                t0 = time.perf_counter()
                B = run(rl, rot[mp][f % len(rot[mp])])
                times.append(time.perf_counter() - t0)
                B0 = B if f == 0 else B0
            rec = image_record(imager(B0), truth_img[mp], imager.mask, B0, truth[mp])
            rec.update(map=mp, method=method, group=group, label=label, point=point,
                       budget=budget, time_per_frame_s=statistics.median(times),
                       times_s=times, stored_per_vertex=float(rl.stored_per_vertex),
                       view="fixed")
            out.append(rec)
    return out
