"""Pixel-domain relighting: the ground truth and reduced-resolution approximations.

Ground truth, per vertex p and colour channel c (cube-map directions x, see
:mod:`wavetensor.relight._envmap`)::

    B[p, c] = sum_x V[p, x] T[p, x] L[x, c]

The reduced-resolution method downsamples the three factors to faces of n / 2**k pixels by
solid-angle-weighted block averaging, then sums there: visibility and lighting are densities
(their block value is the solid-angle-weighted mean), the transport already carries d omega (its
block value is the block sum).  It is the pixel-domain competitor of wavelet truncation in the
speed-versus-accuracy chart.
"""
from __future__ import annotations

import numpy as np

from wavetensor._validation import log2_exact
from wavetensor.relight._defaults import CHUNK_ELEMENTS
from wavetensor.relight._envmap import cube_solid_angles

__all__ = ["ground_truth", "downsample", "reduced_resolution"]

_CHUNK_ELEMENTS = CHUNK_ELEMENTS


def _check_cube(x, what, batch):
    x = np.asarray(x)
    nd = 3 + batch
    if x.ndim < nd or x.shape[-3] != 6 or x.shape[-2] != x.shape[-1]:
        raise ValueError(f"{what} must end with a cube-map grid (6, n, n), got shape {x.shape}")
    log2_exact(x.shape[-1], f"{what} face side")
    return x


def _lighting(L):
    """(6, n, n) or (6, n, n, C) lighting -> (6 n n, C) float64 and whether it was scalar."""
    L = np.asarray(L, dtype=np.float64)
    if L.ndim == 3:
        return L.reshape(-1, 1), True
    if L.ndim == 4 and L.shape[0] == 6 and L.shape[1] == L.shape[2]:
        return L.reshape(-1, L.shape[3]), False
    raise ValueError(f"lighting must have shape (6, n, n) or (6, n, n, C), got {L.shape}")


def ground_truth(V, T, L):
    """B[p, c] = sum_x V[p, x] T[p, x] L[x, c].

    Parameters
    ----------
    V : (P, 6, n, n) array (uint8 or float)
        Visibility.
    T : (P, 6, n, n) float array
        Transport (including d omega).
    L : (6, n, n, C) or (6, n, n) array
        Lighting (radiance).

    Returns
    -------
    ndarray, shape (P, C) (or (P,) for scalar lighting), float64
    """
    V = _check_cube(V, "V", 1)
    T = _check_cube(T, "T", 1)
    if V.shape != T.shape:
        raise ValueError(f"V {V.shape} and T {T.shape} must have the same shape")
    Lf, scalar = _lighting(L)
    N = Lf.shape[0]
    if N != np.prod(V.shape[1:]):
        raise ValueError(f"lighting grid {np.shape(L)[:3]} does not match V/T grid {V.shape[1:]}")
    P = V.shape[0]
    Vf, Tf = V.reshape(P, N), T.reshape(P, N)
    out = np.empty((P, Lf.shape[1]), dtype=np.float64)
    step = max(1, _CHUNK_ELEMENTS // N)
    for s in range(0, P, step):
        out[s:s + step] = (Vf[s:s + step] * np.asarray(Tf[s:s + step], np.float64)) @ Lf
    return out[:, 0] if scalar else out


def downsample(x, k=1, kind="density", channels_last=False):
    """Downsample cube maps by 2**k per axis with solid-angle weighting.

    Parameters
    ----------
    x : array_like, shape (..., 6, n, n), or (6, n, n, C) with ``channels_last=True``
    k : int
        Number of 2x2 halvings (n / 2**k must be >= 2).
    kind : {"density", "measure"}
        ``"density"`` (visibility, radiance): solid-angle-weighted block mean;
        ``"measure"`` (quantities already multiplied by d omega, like T): block sum.
    channels_last : bool
        x is a colour cube map (6, n, n, C).
    """
    if kind not in ("density", "measure"):
        raise ValueError(f"kind={kind!r}: use 'density' or 'measure'")
    x = np.asarray(x, dtype=np.float64)
    if channels_last:
        if x.ndim != 4:
            raise ValueError(f"channels_last=True needs shape (6, n, n, C), got {x.shape}")
        x = np.moveaxis(x, -1, 0)
    x = _check_cube(x, "x", 0)
    n = x.shape[-1]
    k = int(k)
    b = 1 << k
    if k < 0 or 2 * b > n:
        raise ValueError(f"k={k}: a face of side {n} can be halved at most "
                         f"{log2_exact(n) - 1} times (to faces of side 2)")
    m = n // b
    shape = x.shape[:-2] + (m, b, m, b)
    if kind == "measure":
        out = x.reshape(shape).sum(axis=(-3, -1))
    else:
        w = cube_solid_angles(n)
        wb = w.reshape(6, m, b, m, b)
        out = (x.reshape(shape) * wb).sum(axis=(-3, -1)) / wb.sum(axis=(-3, -1))
    return np.moveaxis(out, 0, -1) if channels_last else out


def reduced_resolution(V, T, L, k=1):
    """The ground-truth sum evaluated on cube maps downsampled by 2**k (see module docstring).

    Returns
    -------
    ndarray, shape (P, C) (or (P,) for scalar lighting)
    """
    L = np.asarray(L, dtype=np.float64)
    if k == 0:
        return ground_truth(V, T, L)
    return ground_truth(downsample(V, k, "density"), downsample(T, k, "measure"),
                        downsample(L, k, "density", channels_last=L.ndim == 4))
