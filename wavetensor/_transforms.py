"""Periodized orthonormal wavelet transforms in the canonical coefficient order (SPEC §2.1)."""
from __future__ import annotations

import math

import numpy as np

from wavetensor import _transform_ext
from wavetensor._families import get_family
from wavetensor._validation import check_finite, check_grid, check_layout, check_levels

__all__ = ["forward", "inverse", "basis_matrix"]

_LAYOUT_CODE = {"nonstandard": 0, "standard": 1}


def _as_real(x, what):
    x = np.asarray(x)
    if x.dtype.kind == "c":
        raise TypeError(f"{what} is complex; transform the real and imaginary parts separately")
    if x.dtype.kind not in "fiub":
        raise TypeError(f"{what} must be a real numeric array, got dtype {x.dtype}")
    if x.ndim == 0:
        raise ValueError(f"{what} is a scalar; pass an array whose trailing axes are the grid")
    dtype = np.float32 if x.dtype == np.float32 else np.float64
    return np.ascontiguousarray(x, dtype=dtype)


def _run(x, family, shape, levels, layout, inverse):
    fam = get_family(family)
    shape, n, J = check_grid(shape)
    levels = check_levels(levels, J)
    layout = check_layout(layout)
    lo, hi = fam.dec_lo, fam.dec_hi
    size = math.prod(shape)
    if inverse:
        batch = x.shape[:-1]
    else:
        batch = x.shape[: x.ndim - len(shape)]
    nb = math.prod(batch)
    if len(shape) == 1:
        src = x.reshape(nb, n)
        out = np.empty((nb, n), dtype=x.dtype)
        _transform_ext.dwt1(src, out, lo, hi, levels, inverse)
    else:
        faces = nb * (6 if len(shape) == 3 else 1)
        src = x.reshape(faces, n, n)
        out = np.empty((faces, n * n), dtype=x.dtype)
        _transform_ext.dwt2(src, out, lo, hi, levels, _LAYOUT_CODE[layout], inverse)
    return out.reshape(batch + (shape if inverse else (size,)))


def forward(x, family, grid=None, levels=None, layout="nonstandard"):
    """Forward periodized orthonormal DWT in the canonical coefficient order.

    Parameters
    ----------
    x : array_like
        Signal(s).  The trailing axes are the grid; leading axes are a batch.
    family : str
        Wavelet family or alias (``"db3"``, ``"D6"``, ``"haar"`` ...).
    grid : tuple of int, optional
        ``(n,)``, ``(n, n)`` or a cube map ``(6, n, n)``.  Default: ``x.shape``.
    levels : int, optional
        Decomposition steps, ``0 <= levels <= log2(n)``; default ``log2(n)``.
    layout : {"nonstandard", "standard"}
        2-D (and cube-face) decomposition.

    Returns
    -------
    numpy.ndarray
        ``batch + (N,)`` coefficients, float32 for float32 input, else float64.

    Examples
    --------
    >>> import numpy as np, pywt, wavetensor as wt
    >>> x = np.random.default_rng(0).standard_normal(64)
    >>> ref = np.concatenate(pywt.wavedec(x, "haar", mode="periodization", level=6))
    >>> bool(np.allclose(wt.forward(x, "haar"), ref, atol=1e-12))
    True
    """
    x = _as_real(x, "x")
    if grid is None:
        grid = x.shape
    shape, _, _ = check_grid(grid, "grid")
    if x.shape[x.ndim - len(shape):] != shape or x.ndim < len(shape):
        raise ValueError(f"x has shape {x.shape}, whose trailing axes do not match grid {shape}")
    check_finite(x, "x")
    return _run(x, family, shape, levels, layout, inverse=False)


def inverse(c, family, shape, levels=None, layout="nonstandard"):
    """Inverse of :func:`forward`: coefficients ``batch + (N,)`` to signals ``batch + shape``.

    Examples
    --------
    >>> import numpy as np, wavetensor as wt
    >>> x = np.random.default_rng(1).standard_normal((3, 16, 16))
    >>> c = wt.forward(x, "db3", grid=(16, 16))
    >>> bool(np.allclose(wt.inverse(c, "db3", shape=(16, 16)), x))
    True
    """
    c = _as_real(c, "c")
    shape, _, _ = check_grid(shape, "shape")
    size = math.prod(shape)
    if c.ndim < 1 or c.shape[-1] != size:
        raise ValueError(f"c has shape {c.shape}; its last axis must hold {size} coefficients "
                         f"for shape {shape}")
    check_finite(c, "c")
    return _run(c, family, shape, levels, layout, inverse=True)


def basis_matrix(family, shape, levels=None, layout="nonstandard", dtype=np.float64):
    """Orthogonal matrix W whose row i is the basis function Ψ_i sampled on the grid.

    ``forward(x) == W @ x.ravel()`` and ``W @ W.T == I`` to round-off.

    Examples
    --------
    >>> import numpy as np, wavetensor as wt
    >>> W = wt.basis_matrix("db3", 64)
    >>> float(np.abs(W @ W.T - np.eye(64)).max()) < 1e-14
    True
    """
    shape, _, _ = check_grid(shape, "shape")
    size = math.prod(shape)
    eye = np.eye(size, dtype=dtype)
    # Row i of W is the synthesis of the i-th unit coefficient vector.
    return inverse(eye, family, shape, levels=levels, layout=layout).reshape(size, size)
