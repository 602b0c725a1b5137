"""Orthonormal wavelet transforms in the canonical coefficient order (docs/design.md §2.1).

``boundary="periodic"`` (the default, docs/design.md §2.1) is the periodized DWT; ``boundary="interval"``
uses the boundary-adapted bases of ``wavetensor/_interval.py`` (no wrap at the grid edges),
in the same canonical order.
"""
from __future__ import annotations

import math
from functools import lru_cache

import numpy as np

from wavetensor._config import MemoryBudgetError, get_memory_budget
from wavetensor._ext import _transform_ext
from wavetensor._families import canonical, get_family
from wavetensor._interval import check_boundary, interval_steps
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


def _run(x, family, shape, levels, layout, inverse, boundary="periodic"):
    fam = get_family(family)
    shape, n, J = check_grid(shape)
    levels = check_levels(levels, J)
    layout = check_layout(layout)
    return _run_checked(x, fam, shape, n, levels, layout, inverse, check_boundary(boundary))


def _run_checked(x, fam, shape, n, levels, layout, inverse, boundary):
    """:func:`_run` on arguments already checked (a Family, a checked grid, levels, layout and
    boundary; x contiguous float32/float64 with the right trailing size and finite): what
    callers that validate once and transform many times use (``product_integral``)."""
    if boundary == "interval":
        return _run_interval(x, fam.name, shape, n, levels, layout, inverse)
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


@lru_cache(maxsize=32)
def _mallat_order(n, levels):
    """Flat indices into an n x n Mallat (in-place nonstandard) array, in canonical order:
    ``canonical = mallat.ravel()[order]``."""
    grid = np.arange(n * n).reshape(n, n)
    m = n >> levels
    parts = [grid[:m, :m].ravel()]
    while m < n:
        # pywt's cH is detail along axis 0 (rows), cV detail along axis 1, cD both
        parts += [grid[m:2 * m, :m].ravel(), grid[:m, m:2 * m].ravel(),
                  grid[m:2 * m, m:2 * m].ravel()]
        m *= 2
    order = np.concatenate(parts)
    order.setflags(write=False)
    return order


def _istep(buf, step, two_d, inverse):
    _transform_ext.interval_step(buf, step.m, step.indptr, step.indices, step.vals,
                                 two_d, inverse)


def _interval_1d(buf, steps, inverse):
    for step in (reversed(steps) if inverse else steps):
        _istep(buf, step, False, inverse)


def _run_interval(x, family, shape, n, levels, layout, inverse):
    """The boundary-adapted transform: the C kernels apply each level's sparse orthogonal
    step in place (Mallat layout), then the coefficients are gathered into canonical order."""
    steps = interval_steps(canonical(family), n, levels)
    size = math.prod(shape)
    batch = x.shape[:-1] if inverse else x.shape[: x.ndim - len(shape)]
    nb = math.prod(batch)
    if len(shape) == 1:
        buf = np.array(x.reshape(nb, n), dtype=x.dtype, order="C", copy=True)
        _interval_1d(buf, steps, inverse)
        return buf.reshape(batch + (shape if inverse else (size,)))
    faces = nb * (6 if len(shape) == 3 else 1)
    if layout == "standard":
        buf = np.array(x.reshape(faces, n, n), dtype=x.dtype, copy=True)
        rows = buf.reshape(faces * n, n)
        _interval_1d(rows, steps, inverse)                       # along axis 1
        cols = np.ascontiguousarray(buf.transpose(0, 2, 1)).reshape(faces * n, n)
        _interval_1d(cols, steps, inverse)                       # along axis 0
        out = cols.reshape(faces, n, n).transpose(0, 2, 1)
        return np.ascontiguousarray(out).reshape(batch + (shape if inverse else (size,)))
    order = _mallat_order(n, levels)
    if inverse:
        buf = np.empty((faces, n * n), dtype=x.dtype)
        buf[:, order] = x.reshape(faces, n * n)
        for step in reversed(steps):
            _istep(buf, step, True, True)
        return buf.reshape(batch + shape)
    buf = np.array(x.reshape(faces, n * n), dtype=x.dtype, copy=True)
    for step in steps:
        _istep(buf, step, True, False)
    return np.ascontiguousarray(buf[:, order]).reshape(batch + (size,))


def forward(x, family, shape=None, levels=None, layout="nonstandard", boundary="periodic", *,
            grid=None):
    """Forward orthonormal DWT in the canonical coefficient order.

    Parameters
    ----------
    x : array_like
        Signal(s).  The trailing axes are the grid; leading axes are a batch.
    family : str or pywt.Wavelet
        Wavelet family or alias (``"db3"``, ``"D6"``, ``"d6"``, ``"haar"`` ...; case does not
        matter), or an orthogonal ``pywt.Wavelet``.
    shape : int or tuple of int, optional
        The grid, ``(n,)``, ``(n, n)`` or a cube map ``(6, n, n)``, as in :func:`inverse`,
        :func:`basis_matrix` and :func:`wavetensor.binding_tensor`.  Default: ``x.shape``.
    levels : int, optional
        Decomposition steps, ``0 <= levels <= log2(n)``; default ``log2(n)``, the full
        depth down to one scaling coefficient per axis (docs/design.md §2.1).  **This differs from**
        ``pywt.wavedec``, whose default ``pywt.dwt_max_level(n, filter_length)`` stops
        before the filter is longer than the signal (e.g. 3 levels for db3 at n = 64, where
        this gives 6); pass ``levels=pywt.dwt_max_level(n, w.dec_len)`` to match it.
    layout : {"nonstandard", "standard"}
        2-D (and cube-face) decomposition.
    boundary : {"periodic", "interval"}
        ``"periodic"`` (docs/design.md §2.1): the periodized DWT, PyWavelets' ``mode="periodization"``.
        ``"interval"``: boundary-adapted wavelets that do not wrap at the grid (or cube-face)
        edges, see ``docs/interval.md``; Haar is the same in both.
    grid : tuple of int, optional
        Deprecated name of ``shape`` (emits a DeprecationWarning).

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

    See ``docs/pywavelets.md`` for the mapping of names and defaults to PyWavelets.
    """
    if grid is not None:
        import warnings

        if shape is not None:
            raise TypeError("forward() got both shape= and its deprecated name grid=; use shape=")
        warnings.warn("forward(..., grid=) is deprecated; use shape= (the name every other "
                      "function uses)", DeprecationWarning, stacklevel=2)
        shape = grid
    x = _as_real(x, "x")
    if shape is None:
        shape = x.shape
    shape, _, _ = check_grid(shape, "shape")
    if x.shape[x.ndim - len(shape):] != shape or x.ndim < len(shape):
        raise ValueError(f"x has shape {x.shape}, whose trailing axes do not match shape {shape}")
    check_finite(x, "x")
    return _run(x, family, shape, levels, layout, inverse=False, boundary=boundary)


def inverse(c, family, shape, levels=None, layout="nonstandard", boundary="periodic"):
    """Inverse of :func:`forward`: coefficients ``batch + (N,)`` to signals ``batch + shape``.

    Parameters
    ----------
    c : array_like, shape batch + (N,)
        Coefficients in the canonical order.
    family : str or pywt.Wavelet
        Family name or alias (any case), or an orthogonal ``pywt.Wavelet``.
    shape : int or tuple
        The grid, ``(n,)``, ``(n, n)`` or ``(6, n, n)``.
    levels : int, optional
        Decomposition levels (default log2 n, the full depth; ``pywt.waverec`` infers it
        from the coefficient list instead).
    layout : {"nonstandard", "standard"}
        2-D basis (ignored in 1-D).
    boundary : {"periodic", "interval"}
        Periodized or boundary-adapted wavelets.

    Returns
    -------
    ndarray, shape batch + shape
        The signals, float64.

    Examples
    --------
    >>> import numpy as np, wavetensor as wt
    >>> x = np.random.default_rng(1).standard_normal((3, 16, 16))
    >>> c = wt.forward(x, "db3", shape=(16, 16))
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
    return _run(c, family, shape, levels, layout, inverse=True, boundary=boundary)


def basis_matrix(family, shape, levels=None, layout="nonstandard", dtype=np.float64,
                 boundary="periodic"):
    """Orthogonal matrix W whose row i is the basis function Ψ_i sampled on the grid.

    ``forward(x) == W @ x.ravel()`` and ``W @ W.T == I`` to round-off.  Refused with
    :class:`wavetensor.MemoryBudgetError` before allocating when the dense matrix (and the
    identity it is synthesised from) would exceed the memory budget.

    Parameters
    ----------
    family : str
        Family name or alias (``"db3"``, ``"D6"``, ...).
    shape : int or tuple
        Grid ``(n,)``, ``(n, n)`` or ``(6, n, n)``; n a power of two.
    levels : int, optional
        Decomposition levels (default log2 n).
    layout : {"nonstandard", "standard"}
        2-D basis (ignored in 1-D).
    dtype : numpy dtype
        float64 (default) or float32.
    boundary : {"periodic", "interval"}
        Periodized or boundary-adapted wavelets.

    Returns
    -------
    ndarray, shape (N, N)
        N = the number of grid points; row i is Ψ_i in the canonical order (docs/design.md §2.1).

    Examples
    --------
    >>> import numpy as np, wavetensor as wt
    >>> W = wt.basis_matrix("db3", 64)
    >>> float(np.abs(W @ W.T - np.eye(64)).max()) < 1e-14
    True
    """
    shape, _, _ = check_grid(shape, "shape")
    size = math.prod(shape)
    need = 2 * np.dtype(dtype).itemsize * size * size      # the identity and the result
    budget = get_memory_budget()
    if need > budget:
        raise MemoryBudgetError(
            f"basis_matrix of a grid of {size} samples is a dense {size} x {size} matrix: "
            f"about {need / 2**30:.1f} GiB with its workspace, above the memory budget of "
            f"{budget / 2**30:.2f} GiB; use forward/inverse on vectors instead, or raise the "
            f"budget with wavetensor.set_memory_budget / WAVETENSOR_MEMORY_BUDGET")
    eye = np.eye(size, dtype=dtype)
    # Row i of W is the synthesis of the i-th unit coefficient vector.
    return inverse(eye, family, shape, levels=levels, layout=layout,
                   boundary=boundary).reshape(size, size)
