"""The ground truth's own error (docs/design.md §6, "Reference error").

The pixel-domain ground truth at face size n, B_p = Σ_x V_p[x] T_p[x] L[x] dω, is itself a
quadrature of the rendering integral: visibility, transport and lighting are sampled at one
direction per pixel.  Its error is estimated on a fixed vertex sample against the same sum
at a finer face size (2n, or 4n), where everything (rays, BRDF, map) is sampled afresh:

    reference error = ‖B(n) − B(m)‖ / ‖B(m)‖ over the sample, m = 2n or 4n.

Wavelet errors measured against B(n) are meaningful only well above this number.
"""
from __future__ import annotations

import time

import numpy as np

__all__ = ["reference_error", "DEFAULT_SAMPLE"]

#: Vertices in the sample (fixed seed): enough for two significant digits of the error.
DEFAULT_SAMPLE = 192


def _light_at(envmap, m):
    from wavetensor.relight._envmap import load_envmap

    if callable(envmap):
        return np.asarray(envmap(m), dtype=np.float64)
    return np.asarray(load_envmap(envmap, m), dtype=np.float64)


def truth_on_sample(scene, n, brdf, envmap, idx):
    """B(n) on the vertices ``idx``: (len(idx), C) radiance."""
    from wavetensor.relight._brdf import transport
    from wavetensor.relight._pixel import ground_truth
    from wavetensor.relight._visibility import visibility

    V = visibility(scene, n, vertices=idx, progress=False).astype(np.float64)
    T = transport(brdf, scene.normals, scene.view_directions(), n, vertices=idx)
    return ground_truth(V, T, _light_at(envmap, n))


def reference_error(scene, n, brdf, envmap, factor=2, sample=DEFAULT_SAMPLE, seed=0):
    """Relative L2 error of the ground truth at ``n`` against ``factor * n`` on a sample.

    Parameters
    ----------
    scene : Scene
    n : int
        Face size of the ground truth being judged.
    brdf : BRDF
    envmap : str or callable
        A map name or file (resampled at each face size) or ``envmap(m) -> (6, m, m, C)``.
        An array cannot be resampled finer: the result then says so
        (``vertex_relative_l2`` None).
    factor : {2, 4}
        The finer face size is ``factor * n``.
    sample : int
        Vertices in the sample (fixed ``seed``).

    Returns
    -------
    dict
        ``n``, ``against_n``, ``sample`` (vertices used), ``vertex_relative_l2`` (over the
        sample's vertices, ``vertex_truth: "sampled"``; None when it cannot be measured, with
        ``note``), ``seconds``.
    """
    if factor not in (2, 4):
        raise ValueError(f"factor {factor}: use 2 or 4")
    m = factor * n
    out = {"n": int(n), "against_n": int(m), "sample": 0, "vertex_relative_l2": None,
           "vertex_truth": "sampled",
           "what": "ground truth at n against the same pixel sum at a finer face size, "
                   "on a vertex sample"}
    if isinstance(envmap, np.ndarray):
        out["note"] = "the map was given as an array at one size: it cannot be resampled finer"
        return out
    t0 = time.perf_counter()
    rng = np.random.default_rng(seed)
    P = scene.n_vertices
    idx = np.sort(rng.choice(P, size=min(sample, P), replace=False))
    coarse = truth_on_sample(scene, n, brdf, envmap, idx)
    fine = truth_on_sample(scene, m, brdf, envmap, idx)
    den = float(np.linalg.norm(fine))
    out["sample"] = int(idx.size)
    out["vertex_relative_l2"] = float(np.linalg.norm(coarse - fine) / den) if den > 0 else 0.0
    out["seconds"] = time.perf_counter() - t0
    return out
