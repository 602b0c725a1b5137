"""One precomputation for the triple products and the baselines (rays cast once).

:func:`precompute_products` runs the per-chunk work of :func:`wavetensor.relight.precompute`
(``encode_batches``: ray casting, transport, the truncated V and T rows of the triple
products) and, from the same pixels, the fixed-view products V_p T_p in every double-product
basis (truncated per vertex), their SH transport vectors, the stored pixel-domain products at
n / 2**k and the factors of the per-frame pixel comparator, and the ground truth of every map.
Memory: the kept pixel arrays (``pixel_steps`` and ``factor_steps``) are P x 6 (n / 2**k)^2
each; everything else is bounded by the chunk.
"""
from __future__ import annotations

import time
from dataclasses import dataclass, field

import numpy as np
import scipy.sparse as sp

__all__ = ["Products", "precompute_products"]


@dataclass
class Products:
    """What :func:`precompute_products` returns.

    Attributes
    ----------
    n, n_vertices : int
        Face side and vertex count.
    budget, sh_degree : int or None
        The per-vertex budget of every row and the highest SH degree.
    Vc, Tc : dict basis key -> CSR (P, N)
        Truncated rows of the triple products (``v_families``, ``t_families``).
    VTc : dict basis key -> CSR (P, N)
        Truncated rows of the products V_p T_p (``double_bases``).
    sh_transport : (P, (D + 1)^2) array or None
        ``Y^T (V_p T_p)`` up to ``sh_degree`` (a lower degree D' is the first (D' + 1)^2
        columns).
    pixel_products : dict k -> (P, 6, m, m) array
        Block sums of V_p T_p at m = n / 2**k.
    pixel_factors : dict k -> (V, T)
        The downsampled factors of the per-frame comparator (``downsample`` of
        ``wavetensor/relight/_pixel.py``).
    truth : dict map name -> (P, C) array
        Pixel-domain ground truth.
    timing : dict
        Seconds per stage.
    """

    n: int
    n_vertices: int
    budget: object
    sh_degree: object
    Vc: dict = field(default_factory=dict)
    Tc: dict = field(default_factory=dict)
    VTc: dict = field(default_factory=dict)
    sh_transport: object = None
    pixel_products: dict = field(default_factory=dict)
    pixel_factors: dict = field(default_factory=dict)
    truth: dict = field(default_factory=dict)
    timing: dict = field(default_factory=dict)


def precompute_products(scene, n, brdf, lights, *, v_families=("haar",),
                        t_families=("haar", "db3:interval"), double_bases=("haar",),
                        budget=None, sh_degree=None, pixel_steps=(), factor_steps=(),
                        chunk=1024, epsilon=None, progress=False):
    """Visibility and transport once; every model's per-vertex data and the ground truth.

    Parameters
    ----------
    scene : Scene
    n : int
        Cube-map face side.
    brdf : BRDF
    lights : dict name -> (6, n, n, C) array
    v_families, t_families : sequences of str
        Bases of the triple products' V and T rows (may be empty).
    double_bases : sequence of str
        Bases of the double product's V·T rows.
    budget : int or None
        Coefficients kept per vertex for every row (lower budgets: ``retruncate``).
    sh_degree : int or None
        Highest SH degree of the transport vectors (None: no SH).
    pixel_steps, factor_steps : sequences of int
        Halvings k of the stored products and of the per-frame factors kept.
    chunk : int
        Vertices per batch (capped as in :func:`wavetensor.relight.precompute`).
    epsilon : float, optional
        Ray offset.
    progress : bool
        A progress bar on stderr.

    Returns
    -------
    Products
    """
    from wavetensor._transforms import forward
    from wavetensor.relight._pixel import downsample
    from wavetensor.relight._precompute import (
        _bar,
        basis_key,
        basis_spec,
        batch_vertices,
        encode_batches,
        fixed_to_csr,
        truncate_fixed,
    )
    from wavetensor.relight.baselines._sh import cube_sh_basis

    N = 6 * n * n
    P = scene.n_vertices
    v_families = tuple(dict.fromkeys(basis_key(f) for f in v_families))
    t_families = tuple(dict.fromkeys(basis_key(f) for f in t_families))
    double_bases = tuple(dict.fromkeys(basis_key(f) for f in double_bases))
    out = Products(n=n, n_vertices=P, budget=budget, sh_degree=sh_degree)
    Lflat = {k: np.asarray(L, np.float64).reshape(N, -1) for k, L in lights.items()}
    out.truth = {k: np.zeros((P, L.shape[1])) for k, L in Lflat.items()}
    Y = cube_sh_basis(n, sh_degree) if sh_degree is not None else None
    if Y is not None:
        out.sh_transport = np.zeros((P, Y.shape[1]))
    parts = {("V", f): [] for f in v_families}
    parts.update({("T", f): [] for f in t_families})
    parts.update({("VT", f): [] for f in double_bases})
    pix = {k: [] for k in pixel_steps}
    fac = {k: ([], []) for k in factor_steps}
    tim = dict(visibility_s=0.0, transport_s=0.0, encode_s=0.0, products_s=0.0)
    batch = min(int(chunk), batch_vertices(n))
    with _bar(progress, total=P, desc=f"precompute n={n}", unit="vtx") as bar:
        for b in encode_batches(scene, n, brdf, np.arange(P), v_families, t_families, budget,
                                budget, epsilon=epsilon, batch=batch):
            t0 = time.perf_counter()
            for f in v_families:
                parts["V", f].append(fixed_to_csr(*b.Vrows[f], N))
            for f in t_families:
                parts["T", f].append(fixed_to_csr(*b.Trows[f], N))
            Vf = b.V.astype(np.float64)
            VT = Vf * b.T
            flat = VT.reshape(len(b.idx), N)
            for name, L in Lflat.items():
                out.truth[name][b.idx] = flat @ L
            for f in double_bases:
                fam, bd = basis_spec(f)
                parts["VT", f].append(fixed_to_csr(*truncate_fixed(
                    forward(VT, fam, shape=(6, n, n), boundary=bd), budget), N))
            if Y is not None:
                out.sh_transport[b.idx] = flat @ Y
            for k in pixel_steps:
                pix[k].append(VT if k == 0 else downsample(VT, k, "measure"))
            for k in factor_steps:
                fac[k][0].append(b.V if k == 0 else downsample(Vf, k, "density"))
                fac[k][1].append(b.T if k == 0 else downsample(b.T, k, "measure"))
            for key in ("visibility_s", "transport_s", "encode_s"):
                tim[key] += b.timing[key]
            tim["products_s"] += time.perf_counter() - t0
            bar.update(len(b.idx))

    def stack(p):
        return sp.csr_array(sp.vstack(p, format="csr")) if p else sp.csr_array((0, N))
    out.Vc = {f: stack(parts["V", f]) for f in v_families}
    out.Tc = {f: stack(parts["T", f]) for f in t_families}
    out.VTc = {f: stack(parts["VT", f]) for f in double_bases}
    out.pixel_products = {k: np.concatenate(v) for k, v in pix.items()}
    out.pixel_factors = {k: (np.concatenate(v), np.concatenate(t)) for k, (v, t) in fac.items()}
    out.timing = tim
    return out
