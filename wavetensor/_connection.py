"""Connection coefficients Λ(l_1..l_{d-1}) = ∫ φ_0(x) Π_q φ_q(x − l_q) dx for mixed families.

They are the unique fixed point of the two-scale relation (docs/design.md §2.3)

    Λ(l) = 2^{d/2−1} Σ_{k_0..k_{d−1}} Π_q h^q_{k_q} Λ(2l_1 + k_1 − k_0, …, 2l_{d−1} + k_{d−1} − k_0)

normalised by Σ Λ = 1 (partition of unity).  The refinement operator is applied
in separable form (one correlation per axis, then a strided diagonal gather),
so a fixed-point iteration costs O(size · Σ filter lengths) per sweep; its
second eigenvalue is ≤ 1/2, so ~60 sweeps reach round-off.
"""
from __future__ import annotations

from functools import lru_cache

import numpy as np

from wavetensor._families import get_family

__all__ = ["connection_coefficients", "stencil"]


def _refine(lam, filters, lows):
    """One application of the two-scale operator to Λ (array over l_1..l_{d-1})."""
    d = len(filters)
    g = lam
    glows = list(lows)
    # Correlate axis q with h^q: G(p) = Σ_k h_k Λ(p + k).  G is nonzero for
    # p in [low − (len h − 1), high], so the axis grows by len h − 1 on the left.
    for axis in range(d - 1):
        h = filters[axis + 1]
        ext = h.size - 1
        shape = list(g.shape)
        size = shape[axis]
        shape[axis] = size + ext
        out = np.zeros(shape)
        for k, hk in enumerate(h):
            # out index j corresponds to p = glow − ext + j; Λ index = p + k − glow = j − ext + k.
            lo_j = max(0, ext - k)
            hi_j = min(size + ext, size + ext - k)
            src = [slice(None)] * (d - 1)
            dst = [slice(None)] * (d - 1)
            src[axis] = slice(lo_j - ext + k, hi_j - ext + k)
            dst[axis] = slice(lo_j, hi_j)
            out[tuple(dst)] += hk * g[tuple(src)]
        g = out
        glows[axis] -= ext
    # Λ_new(l) = c Σ_{k0} h0_{k0} G(2l − k0) with all axes sharing the same k0.
    h0 = filters[0]
    shape = lam.shape
    new = np.zeros(shape)
    grids = np.meshgrid(*[np.arange(s) + lows[q] for q, s in enumerate(shape)], indexing="ij")
    for k0, hk in enumerate(h0):
        idx = []
        valid = np.ones(shape, dtype=bool)
        for q in range(d - 1):
            p = 2 * grids[q] - k0 - glows[q]
            valid &= (p >= 0) & (p < g.shape[q])
            idx.append(np.clip(p, 0, g.shape[q] - 1))
        new += hk * np.where(valid, g[tuple(idx)], 0.0)
    return new * 2.0 ** (d / 2 - 1)


@lru_cache(maxsize=64)
def connection_coefficients(family_names: tuple[str, ...], tol: float = 1e-17, max_iter: int = 400):
    """Λ for the ordered family tuple; returns (array, lows, residual).

    ``array[i_1, ..., i_{d−1}]`` holds Λ(l) at l_q = lows[q] + i_q.

    Examples
    --------
    >>> from wavetensor._connection import connection_coefficients
    >>> lam, lows, res = connection_coefficients(("haar", "haar", "haar"))
    >>> float(lam[-lows[0], -lows[1]])
    1.0
    """
    fams = [get_family(name) for name in family_names]
    d = len(fams)
    if d < 2:
        raise ValueError("connection coefficients need at least two factors")
    # Reconstruction low-pass (two-scale) coefficients: phi(x) = sqrt2 Σ h_k phi(2x − k).
    filters = [np.asarray(f.dec_lo[::-1], dtype=np.float64) for f in fams]
    L0 = filters[0].size - 1
    lows = tuple(-(filters[q].size - 1) for q in range(1, d))
    shape = tuple(L0 - lows[q - 1] + 1 for q in range(1, d))
    lam = np.zeros(shape)
    lam[tuple(-lo for lo in lows)] = 1.0
    residual = np.inf
    for _ in range(max_iter):
        new = _refine(lam, filters, lows)
        new /= new.sum()
        residual = float(np.abs(new - lam).max())
        lam = new
        if residual <= tol * max(1.0, float(np.abs(lam).max())):
            break
    residual = float(np.abs(_refine(lam, filters, lows) - lam).max())
    if residual > 1e-12:
        raise ArithmeticError(f"connection coefficients for {family_names} did not converge "
                              f"(residual {residual:.2e})")
    lam.setflags(write=False)
    return lam, lows, residual


def stencil(family_names: tuple[str, ...], drop=0.0):
    """Sparse stencil (offsets (S, d−1) int64, weights (S,), radius) of Λ for the C kernel."""
    lam, lows, _ = connection_coefficients(tuple(family_names))
    idx = np.argwhere(np.abs(lam) > drop)
    weights = lam[tuple(idx.T)].astype(np.float64)
    offsets = (idx + np.asarray(lows)).astype(np.int64)
    radius = int(np.abs(offsets).max()) if offsets.size else 0
    return np.ascontiguousarray(offsets), np.ascontiguousarray(weights), radius
