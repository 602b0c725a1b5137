"""Wavelet triple-product relighting (SPEC §6): B_p = sum_ijk C_ijk V_i T_j L_k.

Each factor lives in its own orthogonal basis on the cube map (default: visibility in Haar,
transport and lighting in D6 = ``db3``; any mix works), through the discrete binding
coefficients ``C = wt.binding_tensor((fam_V, fam_T, fam_L), shape=(6, n, n))``, which make the
wavelet sum *exactly* the pixel sum ``sum_x V_p[x] T_p[x] L[x]`` when nothing is truncated.

Truncation (the approximation being studied) keeps, per factor, a budget of the largest-magnitude
coefficients: per vertex for V and T (stored as sparse rows), globally for L (one index set for
all colour channels, ranked by the coefficient's norm over the channels).

Evaluation per frame (per colour channel):

1. ``M = C.contract(L, axis=2)`` -- the N x N sparse matrix sum_k C_ijk L_k, once per frame;
2. ``B = rowsum((V_sparse @ M) * T_sparse)`` -- one sparse bilinear form per vertex, vectorised
   over all vertices (in row chunks to bound memory).

If contracting the whole lighting vector at once would exceed the memory budget
(:class:`wavetensor.MemoryBudgetError`), its support is split in halves, recursively, and the
partial matrices are summed (same result, more passes).

``method="basis"`` is a comparator that skips the tensor: for the discrete coefficients,
``sum_k C_ijk L_k = (W_V diag(L~) W_T^T)_ij`` with L~ the truncated lighting reconstructed in
the pixel domain, face by face (dense n^2 x n^2 blocks).  It gives the same numbers to round-off
and its cost does not depend on the lighting budget.
"""
from __future__ import annotations

import time

import numpy as np
import scipy.sparse as sp

from wavetensor._config import MemoryBudgetError
from wavetensor._families import canonical
from wavetensor._transforms import basis_matrix, forward, inverse
from wavetensor._validation import check_finite, check_grid

__all__ = ["WaveletRelighter", "truncate_rows", "truncate_global", "DEFAULT_FAMILIES"]

#: (visibility, transport, lighting): Haar for the piecewise-constant visibility, D6 otherwise.
DEFAULT_FAMILIES = ("haar", "db3", "db3")

_CHUNK_ELEMENTS = 1 << 22


def _check_budget(budget, N, what):
    if budget is None:
        return None
    if isinstance(budget, (bool, np.bool_)) or not isinstance(budget, (int, np.integer)):
        raise TypeError(f"{what} must be a positive integer or None (keep all), got {budget!r}")
    budget = int(budget)
    if budget < 1:
        raise ValueError(f"{what} = {budget}: keep at least one coefficient (None keeps all)")
    return min(budget, N)


def truncate_rows(coeffs, budget):
    """Keep the ``budget`` largest-magnitude entries of every row; return a CSR array.

    Parameters
    ----------
    coeffs : (P, N) dense array
    budget : int or None
        None keeps every nonzero.
    """
    coeffs = np.asarray(coeffs, dtype=np.float64)
    P, N = coeffs.shape
    budget = _check_budget(budget, N, "budget")
    if budget is None or budget >= N:
        return sp.csr_array(coeffs)
    keep = np.argpartition(-np.abs(coeffs), budget - 1, axis=1)[:, :budget]
    keep.sort(axis=1)
    rows = np.repeat(np.arange(P), budget)
    vals = np.take_along_axis(coeffs, keep, axis=1).ravel()
    out = sp.csr_array((vals, (rows, keep.ravel())), shape=(P, N))
    out.eliminate_zeros()
    return out


def truncate_global(coeffs, budget):
    """Keep the ``budget`` coefficients of largest norm over the channels.

    Parameters
    ----------
    coeffs : (N,) or (N, C) array
    budget : int or None

    Returns
    -------
    ndarray of the same shape, zero outside the kept set.
    """
    coeffs = np.asarray(coeffs, dtype=np.float64)
    N = coeffs.shape[0]
    budget = _check_budget(budget, N, "budget")
    if budget is None or budget >= N:
        return coeffs.copy()
    mag = np.abs(coeffs) if coeffs.ndim == 1 else np.linalg.norm(coeffs, axis=1)
    keep = np.argpartition(-mag, budget - 1)[:budget]
    out = np.zeros_like(coeffs)
    out[keep] = coeffs[keep]
    return out


class WaveletRelighter:
    """Precomputed, truncated per-vertex visibility and transport in wavelet bases.

    Parameters
    ----------
    V, T : (P, 6, n, n) arrays
        Pixel-domain visibility and transport (see :mod:`wavetensor._visibility` and
        :mod:`wavetensor._brdf`).
    families : (str, str, str)
        Bases of (V, T, L); aliases allowed (``"D6"``).
    v_budget, t_budget : int or None
        Coefficients kept per vertex for V and T (None: all).
    levels : int, optional
        Decomposition levels of every factor (default: full).
    layout : {"nonstandard", "standard"}
    tensor : BindingTensor, optional
        A precomputed ``wt.binding_tensor(families, shape=(6, n, n), ...)``.

    Attributes
    ----------
    Vc, Tc : scipy.sparse.csr_array, shape (P, N)
        The truncated coefficients.
    tensor : BindingTensor
    last_timing : dict
        Seconds spent in the last :meth:`relight`: ``contract_s``, ``bilinear_s``, ``total_s``.
    """

    def __init__(self, V, T, families=DEFAULT_FAMILIES, v_budget=None, t_budget=None,
                 levels=None, layout="nonstandard", tensor=None):
        V = np.asarray(V)
        T = np.asarray(T)
        if V.shape != T.shape or V.ndim != 4:
            raise ValueError(f"V {V.shape} and T {T.shape} must both be (P, 6, n, n)")
        check_finite(V, "V")
        check_finite(T, "T")
        self._setup(V.shape[1:], families, levels, layout, tensor)
        self.Vc = self._encode(V, self.families[0], v_budget, "v_budget")
        self.Tc = self._encode(T, self.families[1], t_budget, "t_budget")
        self.v_budget, self.t_budget = v_budget, t_budget

    # -- construction --------------------------------------------------------------------------
    def _setup(self, shape, families, levels, layout, tensor):
        if len(families) != 3:
            raise ValueError(f"families must name three bases (V, T, L), got {families!r}")
        self.shape, self.n, _ = check_grid(tuple(shape), "cube map")
        if len(self.shape) != 3:
            raise ValueError(f"relighting works on cube maps (6, n, n), got {self.shape}")
        self.N = 6 * self.n * self.n
        self.families = tuple(canonical(f) for f in families)
        self.levels, self.layout = levels, layout
        if tensor is None:
            import wavetensor as wt
            tensor = wt.binding_tensor(self.families, shape=self.shape, layout=layout,
                                       levels=levels, mode="discrete")
        if tuple(tensor.shape) != (self.N,) * 3:
            raise ValueError(f"tensor shape {tensor.shape} does not match the cube map "
                             f"{self.shape} (N = {self.N})")
        tfam = getattr(tensor, "families", None)
        if tfam is not None and tuple(canonical(f) for f in tfam) != self.families:
            raise ValueError(f"tensor families {tuple(tfam)} differ from {self.families}")
        self.tensor = tensor
        self.last_timing = {}

    def _encode(self, X, family, budget, what):
        P = len(X)
        _check_budget(budget, self.N, what)
        step = max(1, _CHUNK_ELEMENTS // self.N)
        parts = []
        for s in range(0, P, step):
            c = forward(np.asarray(X[s:s + step], dtype=np.float64), family, grid=self.shape,
                        levels=self.levels, layout=self.layout)
            parts.append(truncate_rows(c, budget))
        if not parts:
            return sp.csr_array((0, self.N))
        return sp.csr_array(sp.vstack(parts, format="csr"))

    @classmethod
    def from_scene(cls, scene, n, brdf="lambert", families=DEFAULT_FAMILIES, v_budget=None,
                   t_budget=None, levels=None, layout="nonstandard", tensor=None,
                   progress=True, chunk=2048, **visibility_kw):
        """Ray-cast V and evaluate T for every vertex of ``scene`` in chunks of vertices,
        keeping only the truncated coefficients (the pixel-domain arrays are never all held)."""
        from wavetensor._brdf import transport
        from wavetensor._visibility import visibility

        self = cls.__new__(cls)
        self._setup((6, n, n), families, levels, layout, tensor)
        self.v_budget, self.t_budget = v_budget, t_budget
        view = scene.view_directions()
        vparts, tparts = [], []
        from tqdm.auto import tqdm
        for s in tqdm(range(0, scene.n_vertices, chunk), desc="precompute", disable=not progress,
                      leave=False):
            idx = np.arange(s, min(scene.n_vertices, s + chunk))
            V = visibility(scene, n, vertices=idx, progress=False, **visibility_kw)
            T = transport(brdf, scene.normals, view, n, vertices=idx)
            vparts.append(self._encode(V, self.families[0], v_budget, "v_budget"))
            tparts.append(self._encode(T, self.families[1], t_budget, "t_budget"))
        self.Vc = sp.csr_array(sp.vstack(vparts, format="csr"))
        self.Tc = sp.csr_array(sp.vstack(tparts, format="csr"))
        return self

    # -- properties ----------------------------------------------------------------------------
    @property
    def n_vertices(self):
        return self.Vc.shape[0]

    @property
    def stored_per_vertex(self):
        """Mean number of stored (V + T) coefficients per vertex."""
        P = max(1, self.n_vertices)
        return (self.Vc.nnz + self.Tc.nnz) / P

    def __repr__(self):
        return (f"WaveletRelighter(families={self.families}, n={self.n}, "
                f"vertices={self.n_vertices}, v_budget={self.v_budget}, "
                f"t_budget={self.t_budget})")

    # -- evaluation ----------------------------------------------------------------------------
    def lighting_coefficients(self, L, budget=None):
        """Forward-transform the lighting (6, n, n[, C]) in the lighting basis and truncate it
        globally; returns (N, C) (or (N,) for scalar lighting)."""
        L = np.asarray(L, dtype=np.float64)
        if L.shape[:3] != self.shape or L.ndim not in (3, 4):
            raise ValueError(f"lighting must have shape {self.shape} or {self.shape} + (C,), "
                             f"got {L.shape}")
        check_finite(L, "lighting L")
        if L.ndim == 3:
            c = forward(L, self.families[2], grid=self.shape, levels=self.levels,
                        layout=self.layout)
        else:
            c = forward(np.moveaxis(L, -1, 0), self.families[2], grid=self.shape,
                        levels=self.levels, layout=self.layout).T
        return truncate_global(c, budget)

    def relight(self, L, l_budget=None, chunk=None, method="tensor"):
        """Relit radiance per vertex.

        Parameters
        ----------
        L : (6, n, n, C) or (6, n, n) array
            Lighting in the pixel domain.
        l_budget : int or None
            Lighting coefficients kept (global, shared by the channels; None: all).
        chunk : int, optional
            Vertices per sparse product (bounds the memory of V_sparse @ M).
        method : {"tensor", "basis"}
            ``"tensor"``: M = C.contract(L, axis=2) through the binding tensor (the method);
            ``"basis"``: M = W_V diag(L~) W_T^T per face, the tensor-free comparator (see the
            module docstring).

        Returns
        -------
        ndarray, shape (P, C) (or (P,) for scalar lighting)
        """
        if method not in ("tensor", "basis"):
            raise ValueError(f"method={method!r}: use 'tensor' (binding tensor) or 'basis'")
        t0 = time.perf_counter()
        Lc = self.lighting_coefficients(L, l_budget)
        scalar = Lc.ndim == 1
        Lc = Lc[:, None] if scalar else Lc
        P = self.n_vertices
        out = np.zeros((P, Lc.shape[1]))
        t_contract = t_bilinear = 0.0
        if chunk is None:
            chunk = max(256, _CHUNK_ELEMENTS // max(1, self.N))
        for ch in range(Lc.shape[1]):
            t1 = time.perf_counter()
            if method == "tensor":
                M = self.contract(Lc[:, ch])
                t2 = time.perf_counter()
                out[:, ch] = self.bilinear(M, chunk)
            else:
                blocks = self._basis_blocks(Lc[:, ch])
                t2 = time.perf_counter()
                out[:, ch] = self._bilinear_blocks(blocks, chunk)
            t_contract += t2 - t1
            t_bilinear += time.perf_counter() - t2
        self.last_timing = {"contract_s": t_contract, "bilinear_s": t_bilinear,
                            "total_s": time.perf_counter() - t0, "method": method,
                            "l_budget": l_budget,
                            "l_nonzeros": int(np.count_nonzero(np.any(Lc != 0, axis=1)))}
        return out[:, 0] if scalar else out

    def contract(self, lc):
        """M = sum_k C_ijk lc_k as a CSR (N, N) array, splitting the support of ``lc`` when one
        contraction would exceed the memory budget."""
        lc = np.asarray(lc, dtype=np.float64)
        support = np.flatnonzero(lc)
        if support.size == 0:
            return sp.csr_array((self.N, self.N))
        try:
            return sp.csr_array(self.tensor.contract(lc, axis=2))
        except MemoryBudgetError:
            if support.size == 1:
                raise
        half = support.size // 2
        parts = []
        for sel in (support[:half], support[half:]):
            v = np.zeros_like(lc)
            v[sel] = lc[sel]
            parts.append(self.contract(v))
        return sp.csr_array(parts[0] + parts[1])

    def _basis_blocks(self, lc):
        """Per-face dense blocks W_V diag(L~_f) W_T^T of M (the tensor-free comparator)."""
        n = self.n
        if not hasattr(self, "_W"):
            self._W = tuple(basis_matrix(f, (n, n), levels=self.levels, layout=self.layout)
                            for f in self.families[:2])
        Wv, Wt = self._W
        Lpix = inverse(lc, self.families[2], shape=self.shape, levels=self.levels,
                       layout=self.layout).reshape(6, n * n)
        return [(Wv * Lpix[f]) @ Wt.T for f in range(6)]

    def _bilinear_blocks(self, blocks, chunk):
        P = self.n_vertices
        m = self.n * self.n
        out = np.zeros(P)
        for f, Mf in enumerate(blocks):
            Vf = self.Vc[:, f * m:(f + 1) * m]
            Tf = self.Tc[:, f * m:(f + 1) * m]
            for s in range(0, P, chunk):
                prod = Vf[s:s + chunk] @ Mf                      # dense (chunk, m)
                out[s:s + chunk] += np.asarray(Tf[s:s + chunk].multiply(prod).sum(axis=1)).ravel()
        return out

    def bilinear(self, M, chunk=4096):
        """rowsum((V_sparse @ M) * T_sparse): B_p = V_p^T M T_p for every vertex."""
        P = self.n_vertices
        out = np.empty(P)
        for s in range(0, P, chunk):
            Vp = self.Vc[s:s + chunk]
            Tp = self.Tc[s:s + chunk]
            out[s:s + chunk] = np.asarray((Vp @ M).multiply(Tp).sum(axis=1)).ravel()
        return out
