"""Sampled-quadrature comparator for the continuous binding coefficients (docs/design.md §2.3).

The paper (Michiels et al., §3.2) integrates products of basis functions by
*cascading* each one to a fine grid and summing the sampled product.  This
module implements that comparator so that the exact connection-coefficient
results of ``binding_tensor(..., mode="continuous")`` can be checked against
it and its convergence measured (``benchmarks/bench_quadrature.py``).

Conventions
-----------
A basis function on the n-grid is the continuous periodized function
``Ψ_i = Σ_p W[i, p] φ_{J,p}`` with ``φ_{J,p}(x) = 2^{J/2} φ(2^J x − p)`` and
``φ(x) = √2 Σ_k h_k φ(2x − k)``, ``h = dec_lo[::-1]`` (docs/design.md §2.3).  Refining by
one level is the two-scale relation ``c_{j+1}[2p + k] += h_k c_j[p]``; the
periodized inverse DWT (``wt.inverse``) applies the same relation with the
output shifted by ``s = L/2 − 1`` samples (PyWavelets' periodization
alignment), so after ``m = log2(q)`` synthesis steps the fine coefficients are
rolled back by ``s (q − 1)`` samples.  The fine coefficients are
``c[x] = ⟨Ψ_i, φ_{J+m,x}⟩`` and the samples ``√(n q) c[x]`` approximate
``Ψ_i((x + μ)/(n q))`` with μ the first moment of φ; the product is summed
with weight ``1/(n q)`` per dimension.  Families with different μ are thus
sampled at slightly different points, which is why the quadrature converges
only to first order for mixed families.
"""
from __future__ import annotations

import math
from functools import lru_cache

import numpy as np

from wavetensor._families import canonical, get_family
from wavetensor._transforms import basis_matrix, inverse
from wavetensor._validation import check_grid, check_layout, check_levels, log2_exact

__all__ = ["quadrature_tensor", "quadrature_connection", "MAX_ENTRIES", "MAX_WORK"]

#: Largest dense result (number of entries) :func:`quadrature_tensor` builds by default.
MAX_ENTRIES = 2**24
#: Largest number of multiply-adds (entries × fine samples) it performs by default.
MAX_WORK = 2**35


def _check_families(families, what="families"):
    if isinstance(families, str):
        raise TypeError(f"{what} must be a sequence such as ('haar', 'db3', 'db3'), not a string")
    fams = tuple(canonical(f) for f in families)
    if len(fams) < 2:
        raise ValueError(f"{what} has {len(fams)} entries; a product integral needs at least 2")
    return fams


def _check_oversample(oversample):
    """Oversampling factor q (a power of two >= 1) and m = log2 q."""
    if isinstance(oversample, (int, np.integer)) and not isinstance(oversample, bool) \
            and oversample == 1:
        return 1, 0
    m = log2_exact(oversample, "oversample")
    return 1 << m, m


@lru_cache(maxsize=64)
def _alignment(family: str) -> int:
    """Shift s with ``inverse(delta_p, levels=1)[(2p + k − s) mod N] = h_k`` (probed once)."""
    fam = get_family(family)
    h = np.asarray(fam.dec_lo[::-1], dtype=np.float64)
    N = 4
    while N < 2 * h.size:
        N *= 2
    c = np.zeros(N)
    c[0] = 1.0
    x = inverse(c, family, shape=(N,), levels=1)
    for s in range(N):
        y = np.zeros(N)
        np.add.at(y, (np.arange(h.size) - s) % N, h)
        if np.allclose(x, y, rtol=0, atol=1e-13):
            return s
    raise ArithmeticError(f"cannot align the inverse transform of {family!r} with its "
                          f"two-scale relation")  # pragma: no cover


@lru_cache(maxsize=64)
def _cascade_matrix(family: str, n: int, m: int) -> np.ndarray:
    """R (n, n·2^m): row p holds the coefficients of φ_{J,p} at level J + m (two-scale order)."""
    q = 1 << m
    N = n * q
    pad = np.zeros((n, N))
    pad[:, :n] = np.eye(n)
    R = inverse(pad, family, shape=(N,), levels=m) if m > 0 else pad
    R = np.roll(R, _alignment(family) * (q - 1), axis=1)
    R.setflags(write=False)
    return R


def _fine_samples(family, shape, levels, layout, m):
    """(N_basis, M) fine coefficients ⟨Ψ_i, φ_{J+m,x}⟩ of every basis function."""
    n = shape[0]
    W = basis_matrix(family, shape, levels=levels, layout=layout)
    R = _cascade_matrix(family, n, m)
    if len(shape) == 1:
        return W @ R
    Nq = R.shape[1]
    A = W.reshape(-1, n, n)
    # Separable refinement of the coefficient image: R^T A_i R.
    F = np.einsum("ipq,qb->ipb", A, R, optimize=True)
    F = np.einsum("pa,ipb->iab", R, F, optimize=True)
    return F.reshape(W.shape[0], Nq * Nq)


def _product_sum(F, weight, max_bytes=2**26):
    """Dense Σ_x Π_f F_f[i_f, x] for a list of (N_f, M) arrays, chunked over the first axis."""
    d = len(F)
    M = F[0].shape[1]
    sizes = [f.shape[0] for f in F]
    out = np.empty(sizes)
    inner = math.prod(sizes[1:-1]) if d > 2 else 1
    chunk = max(1, int(max_bytes // (8 * M * inner)))
    for lo in range(0, sizes[0], chunk):
        P = F[0][lo:lo + chunk]
        for f in F[1:-1]:
            P = (P[:, None, :] * f[None, :, :]).reshape(-1, M)
        block = P @ F[-1].T
        out[lo:lo + chunk] = block.reshape((-1,) + tuple(sizes[1:]))
    out *= weight
    return out


def quadrature_tensor(families, shape, oversample, levels=None, layout="nonstandard", *,
                      max_entries=MAX_ENTRIES, max_work=MAX_WORK):
    """Continuous binding coefficients by sampled quadrature (the paper's approach).

    Each basis function is cascaded to a grid ``oversample`` times finer per
    axis (``log2(oversample)`` synthesis steps with zero details), the sampled
    functions are multiplied, and the product is summed with weight
    ``1/(n · oversample)`` per dimension.  This is the comparator for
    ``binding_tensor(..., mode="continuous")``, which integrates exactly.

    Parameters
    ----------
    families : sequence of str
        One family (or alias) per factor, at least two.
    shape : int or tuple of int
        Grid ``(n,)`` or ``(n, n)``; cube maps are not supported here.
    oversample : int
        Refinement factor q per axis, a power of two >= 1.  With q = 1 the
        result is the discrete tensor scaled by ``n^{D(d/2 − 1)}``.
    levels : int, optional
        Decomposition levels (default log2 n).
    layout : {"nonstandard", "standard"}
        2-D basis (ignored in 1-D).
    max_entries : int, optional
        Refuse dense results with more entries than this (default 2**24).
    max_work : int, optional
        Refuse jobs needing more multiply-adds (entries × fine samples) than this.

    Returns
    -------
    numpy.ndarray
        Dense array of shape ``(N,) * len(families)``, N the number of basis
        functions, in the canonical coefficient order.

    Raises
    ------
    ValueError
        For bad arguments, or when the job exceeds ``max_entries`` / ``max_work``.

    Examples
    --------
    >>> import numpy as np, wavetensor as wt
    >>> fam = ("haar", "haar", "haar")
    >>> Q = wt.quadrature_tensor(fam, (8,), oversample=4)
    >>> T = wt.binding_tensor(fam, (8,), mode="continuous")
    >>> bool(np.allclose(Q, T.todense(), atol=1e-13))
    True
    """
    fams = _check_families(families)
    grid, n, J = check_grid(shape)
    if len(grid) == 3:
        raise ValueError(f"shape = {grid}: quadrature_tensor handles 1-D (n,) and 2-D (n, n) "
                         f"grids; a cube map's faces are independent 2-D grids")
    levels = check_levels(levels, J)
    layout = check_layout(layout)
    q, m = _check_oversample(oversample)
    D = len(grid)
    d = len(fams)
    N = n**D
    M = (n * q) ** D
    entries = N**d
    if entries > max_entries or entries * M > max_work:
        raise ValueError(
            f"quadrature_tensor{fams} on shape {grid} with oversample = {q} needs a dense "
            f"result of {entries} entries and {entries * M:.3g} multiply-adds, above the "
            f"limits (max_entries = {max_entries}, max_work = {max_work:.3g}); it is a "
            f"comparator for small sizes: use wavetensor.binding_tensor(..., "
            f"mode='continuous') for exact results at any size, or lower oversample")
    F = [_fine_samples(f, grid, levels, layout, m) for f in fams]
    weight = float(n * q) ** (D * (d / 2 - 1))
    return _product_sum(F, weight)


@lru_cache(maxsize=64)
def _phi_cascade(family: str, m: int) -> np.ndarray:
    """Coefficients ⟨φ, φ_{m,x}⟩, x = 0 … (L−1)·2^m, by m non-periodic two-scale steps."""
    h = np.asarray(get_family(family).dec_lo[::-1], dtype=np.float64)
    c = np.ones(1)
    for _ in range(m):
        up = np.zeros(2 * c.size - 1)
        up[::2] = c
        c = np.convolve(up, h)
    c.setflags(write=False)
    return c


def quadrature_connection(families, oversample):
    """Connection coefficients Λ by sampled quadrature of cascaded scaling functions.

    ``Λ(l_1 … l_{d−1}) = ∫ φ_0(x) Π_q φ_q(x − l_q) dx`` is approximated by
    cascading each φ to the grid ``2^-m`` (``oversample = 2^m``) and summing
    ``Π_f √q c_f`` with weight ``1/q``.  The exact values are those of
    :func:`wavetensor._connection.connection_coefficients`, which uses the same
    array layout.

    Parameters
    ----------
    families : sequence of str
        Family of each factor φ_0, φ_1, …, at least two.
    oversample : int
        Samples per unit interval, a power of two >= 1.

    Returns
    -------
    lam : numpy.ndarray
        ``lam[i_1, …, i_{d−1}]`` approximates Λ(l) at ``l_q = lows[q−1] + i_q``.
    lows : tuple of int
        ``lows[q−1] = −(L_q − 1)``, L_q the filter length of family q.

    Examples
    --------
    >>> import numpy as np
    >>> from wavetensor._quadrature import quadrature_connection
    >>> lam, lows = quadrature_connection(("db2", "db2"), 64)
    >>> bool(abs(lam[-lows[0]] - 1) < 1e-2 and abs(lam.sum() - 1) < 1e-12)
    True
    """
    fams = _check_families(families)
    q, m = _check_oversample(oversample)
    lens = [get_family(f).filter_length for f in fams]
    d = len(fams)
    L0 = lens[0] - 1
    lows = tuple(-(lens[f] - 1) for f in range(1, d))
    shape = tuple(L0 - lo + 1 for lo in lows)
    c = [np.sqrt(q) * _phi_cascade(f, m) for f in fams]
    # Place every factor on the common fine window x ∈ [0, L0·q] (φ_0's support).
    width = c[0].size
    out = np.zeros(shape)
    for idx in np.ndindex(*shape):
        prod = c[0].copy()
        for f in range(1, d):
            shift = (lows[f - 1] + idx[f - 1]) * q          # φ_f(x − l) starts at l·q
            seg = np.zeros(width)
            lo = max(0, shift)
            hi = min(width, shift + c[f].size)
            if hi > lo:
                seg[lo:hi] = c[f][lo - shift:hi - shift]
            prod *= seg
        out[idx] = prod.sum() / q
    return out, lows
