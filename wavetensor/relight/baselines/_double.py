"""The double product (Ng, Ramamoorthi, Hanrahan 2003): B_p = sum_k (V T)_pk L_k.

For a fixed view the visibility and the transport of a vertex are one function, the product
V_p(x) T_p(x) (T already carries dω).  Encoded in an orthonormal basis W of the cube map and
truncated per vertex to ``t_budget`` coefficients, a frame is one sparse dot product per vertex
with the lighting in the same basis, truncated globally to ``l_budget``::

    B_p = sum_k (W (V_p T_p))_k (W L)_k          (= sum_x V_p T_p L by orthonormality)

so with nothing truncated it is the pixel ground truth to round-off.  The basis is a family on
the periodic faces of docs/design.md §2.1 or on the interval (``basis="db3:interval"``); Haar
is the same either way.  No tensor and no visibility budget: ``v_budget`` does not apply.
Fixed view only: the product bakes the BRDF for the view of each vertex.
"""
from __future__ import annotations

import time

import numpy as np
import scipy.sparse as sp

from wavetensor._transforms import forward
from wavetensor.relight._defaults import CHUNK_ELEMENTS
from wavetensor.relight._relighter import _check_budget, truncate_global, truncate_rows

__all__ = ["DoubleRelighter"]


class DoubleRelighter:
    """Per-vertex V·T in one wavelet basis, truncated; relit by a sparse dot product.

    Parameters
    ----------
    VT : (P, 6, n, n) array
        Pixel-domain products V_p T_p.
    basis : str
        ``"haar"``, a family (periodized faces) or ``"family:interval"``.
    t_budget : int or None
        Coefficients of V·T kept per vertex (None: all).

    Attributes
    ----------
    VTc : scipy.sparse.csr_array, shape (P, 6 n^2)
        The truncated coefficient rows.
    last_timing : dict
        Seconds of the last :meth:`relight`: ``transform_s`` (lighting transform and
        truncation), ``bilinear_s`` (the dot products), ``total_s``.
    """

    def __init__(self, VT, basis="haar", t_budget=None):
        VT = np.asarray(VT, dtype=np.float64)
        if VT.ndim != 4 or VT.shape[1] != 6 or VT.shape[2] != VT.shape[3]:
            raise ValueError(f"VT must be (P, 6, n, n), got {VT.shape}")
        self._setup(VT.shape[-1], basis)
        _check_budget(t_budget, self.N, "t_budget")
        step = max(1, CHUNK_ELEMENTS // self.N)
        parts = [truncate_rows(forward(VT[s:s + step], self.family, shape=self.shape,
                                       boundary=self.boundary), t_budget)
                 for s in range(0, len(VT), step)]
        self.VTc = sp.csr_array(sp.vstack(parts, format="csr")) if parts else \
            sp.csr_array((0, self.N))
        self.t_budget = t_budget

    def _setup(self, n, basis):
        from wavetensor.relight._precompute import basis_key, basis_spec

        self.family, self.boundary = basis_spec(basis)
        self.basis = basis_key(basis)
        self.n = int(n)
        self.shape = (6, self.n, self.n)
        self.N = 6 * self.n * self.n
        self.last_timing = {}

    @classmethod
    def from_coefficients(cls, VTc, n, basis="haar", t_budget=None):
        """Wrap already-encoded (truncated) rows ``VTc`` (P, 6 n^2) in ``basis``."""
        self = cls.__new__(cls)
        self._setup(n, basis)
        self.VTc = sp.csr_array(VTc)
        if self.VTc.shape[1] != self.N:
            raise ValueError(f"VTc has {self.VTc.shape[1]} columns, expected {self.N}")
        self.t_budget = t_budget
        return self

    @property
    def n_vertices(self):
        return self.VTc.shape[0]

    @property
    def stored_per_vertex(self):
        """Mean number of stored coefficients per vertex."""
        return self.VTc.nnz / max(1, self.n_vertices)

    def lighting_coefficients(self, L, l_budget=None):
        """The lighting (6, n, n[, C]) in the basis, truncated globally: (N, C) or (N,)."""
        L = np.asarray(L, dtype=np.float64)
        if L.shape[:3] != self.shape or L.ndim not in (3, 4):
            raise ValueError(f"lighting must have shape {self.shape} or {self.shape} + (C,), "
                             f"got {L.shape}")
        x = L if L.ndim == 3 else np.moveaxis(L, -1, 0)
        c = forward(x, self.family, shape=self.shape, boundary=self.boundary)
        return truncate_global(c if L.ndim == 3 else c.T, l_budget)

    def relight(self, L, l_budget=None):
        """Relit radiance per vertex, (P, C) (or (P,) for scalar lighting).

        Parameters
        ----------
        L : (6, n, n, C) or (6, n, n) array
        l_budget : int or None
            Lighting coefficients kept (one set for all channels; None: all).
        """
        t0 = time.perf_counter()
        Lc = self.lighting_coefficients(L, l_budget)
        t1 = time.perf_counter()
        out = self.VTc @ Lc
        t2 = time.perf_counter()
        self.last_timing = {"transform_s": t1 - t0, "contract_s": 0.0, "bilinear_s": t2 - t1,
                            "total_s": t2 - t0, "method": "double", "basis": self.basis,
                            "l_budget": l_budget, "nnz_M": 0,
                            "scanned_per_vertex": self.stored_per_vertex}
        return np.asarray(out)
