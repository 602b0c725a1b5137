"""The pixel-domain comparator at its strongest for a fixed view: V·T stored once per vertex.

The comparator of ``wavetensor/relight/_pixel.py`` keeps V_p and T_p (at n / 2**k) and forms
their product every frame.  For a fixed view the product is one function per vertex, so it can
be formed once: at k = 0 the stored product is V_p T_p itself and a frame is the ground truth
``sum_x (V T)_p[x] L[x]``; at k > 0 it is the *block sum* of V_p T_p over 2**k x 2**k pixels
(a measure, exact), and a frame is ``sum_b (V T)_p[b] L~[b]`` with L~ the solid-angle-weighted
block mean of the lighting.  Only the lighting is averaged, so this is also more accurate than
the product of the downsampled factors (which averages visibility and transport separately).
"""
from __future__ import annotations

import time

import numpy as np

from wavetensor.relight._pixel import downsample

__all__ = ["StoredPixelRelighter"]


class StoredPixelRelighter:
    """Per-vertex V·T in pixels at n / 2**k, stored once; a frame is one matrix product.

    Parameters
    ----------
    VT : (P, 6, n, n) array, or already downsampled (P, 6, n / 2**k, n / 2**k) with
        ``downsampled=True``
        Pixel-domain products V_p T_p.
    k : int
        Halvings of the face side (0: the ground truth itself).
    downsampled : bool
        ``VT`` is already the block sum at n / 2**k.
    """

    def __init__(self, VT, k=0, downsampled=False):
        VT = np.asarray(VT, dtype=np.float64)
        if VT.ndim != 4 or VT.shape[1] != 6 or VT.shape[2] != VT.shape[3]:
            raise ValueError(f"VT must be (P, 6, m, m), got {VT.shape}")
        self.k = int(k)
        if self.k and not downsampled:
            VT = downsample(VT, self.k, "measure")
        self.m = VT.shape[-1]
        self.n = self.m << self.k
        self.VT = np.ascontiguousarray(VT.reshape(len(VT), -1))
        self.last_timing = {}

    @property
    def n_vertices(self):
        return self.VT.shape[0]

    @property
    def stored_per_vertex(self):
        """6 (n / 2**k)^2 numbers per vertex (one product, not V and T)."""
        return float(self.VT.shape[1])

    def relight(self, L):
        """Relit radiance (P, C) (or (P,)) under L (6, n, n[, C]) at the full face side n."""
        t0 = time.perf_counter()
        L = np.asarray(L, dtype=np.float64)
        if L.shape[:3] != (6, self.n, self.n) or L.ndim not in (3, 4):
            raise ValueError(f"lighting must have shape (6, {self.n}, {self.n}[, C]), "
                             f"got {L.shape}")
        Lk = L if self.k == 0 else downsample(L, self.k, "density", channels_last=L.ndim == 4)
        out = self.VT @ Lk.reshape(self.VT.shape[1], -1)
        t1 = time.perf_counter()
        self.last_timing = {"transform_s": 0.0, "contract_s": 0.0, "bilinear_s": t1 - t0,
                            "total_s": t1 - t0, "method": "pixel_stored", "resolution": self.m}
        return out[:, 0] if L.ndim == 3 else out
