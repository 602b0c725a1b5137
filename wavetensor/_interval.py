"""Boundary-adapted ("interval") orthonormal wavelet steps: wavelets that do not wrap.

The periodized transform of SPEC §2.1 treats each axis as a circle.  A signal that is smooth
but not periodic (one cube-map face of a smooth environment map) then has a jump at the wrap,
and every smooth wavelet whose support straddles it pays for that jump (docs/relighting.md).
This module builds, for any orthogonal family, an orthonormal multiresolution on the
*interval* instead, in the spirit of Cohen, Daubechies and Vial (1993):

* **Interior functions are the family's own.**  At each analysis step on m coefficients, the
  low- and high-pass rows whose support fits inside [0, m) are the family's filters, unchanged
  (so interior D6 functions are exactly D6 functions).
* **Boundary functions keep the vanishing moments.**  Near each end, the scaling rows are an
  orthonormal basis of what the sampled polynomials of degree < p (p = vanishing moments)
  leave after projection on the interior rows, so the scaling space still contains those
  polynomials and every wavelet, interior or boundary, is orthogonal to them.  The boundary
  wavelets are the orthogonal complement near each end.
* **Short intervals.**  Where an interval is too short for interior rows plus 2p boundary rows
  (the coarsest few levels), the scaling space is the span of the low-degree polynomials (plus
  low-order discrete polynomials in the index to fill it up): the coarsest levels become a
  Legendre-like polynomial basis instead of wrapping.  For Haar the construction gives the
  Haar basis exactly (tested), because Haar never wraps.

Each step is an orthogonal m×m matrix, returned in CSR form and applied by the C kernels
``wt_istep1`` / ``wt_istep2`` (csrc/wt_interval_template.h).  Rows are in spatial order
(left boundary, interior, right boundary), scaling rows first, so the Mallat layout of the
result is the canonical coefficient order, exactly as for the periodized transform.

The steps are built once per (family, n, levels) in float64 with local SVDs and cached.
"""
from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache

import numpy as np

from wavetensor._families import get_family

__all__ = ["IntervalStep", "interval_steps", "BOUNDARIES", "check_boundary"]

#: Accepted values of the ``boundary`` argument of the transforms.
BOUNDARIES = ("periodic", "interval")

_TOL = 1e-9          # relative rank tolerance of the construction (all in float64)
_SPLIT_TOL = 1e-12   # the same for the boundary rows at one end (the residuals of high-degree
                     # polynomials there are small but genuine)
_ORTHO_TOL = 1e-9    # an interior wavelet row counts as orthogonal to a boundary row below this


def check_boundary(boundary):
    """Validate the ``boundary`` argument; returns it."""
    if boundary not in BOUNDARIES:
        raise ValueError(f"boundary={boundary!r}: use 'periodic' (SPEC §2.1, wraps at the grid "
                         f"edge) or 'interval' (boundary-adapted wavelets that do not wrap)")
    return boundary


@dataclass(frozen=True)
class IntervalStep:
    """One orthogonal analysis step on ``m`` coefficients, in CSR form.

    Rows ``0 .. m/2 - 1`` are the scaling functions of the next coarser level, rows
    ``m/2 .. m - 1`` the wavelets, both in spatial order.
    """

    m: int
    indptr: np.ndarray    # int64 (m + 1,)
    indices: np.ndarray   # int64 (nnz,)
    vals: np.ndarray      # float64 (nnz,)
    n_boundary: tuple     # (left, right) boundary scaling rows

    def dense(self):
        """The step as a dense (m, m) matrix (tests, diagnostics)."""
        out = np.zeros((self.m, self.m))
        for r in range(self.m):
            s, e = self.indptr[r], self.indptr[r + 1]
            out[r, self.indices[s:e]] = self.vals[s:e]
        return out


def _rank(a):
    if a.size == 0:
        return 0
    s = np.linalg.svd(a, compute_uv=False)
    return int((s > _TOL * max(1.0, s[0])).sum())


def _orthonormal_columns(cols, tol=None):
    """Gram-Schmidt (twice) in column order, dropping dependent columns: (m, r)."""
    cols = np.asarray(cols, dtype=np.float64)
    out = []
    for c in cols.T:
        v = c.copy()
        for _ in range(2):
            for u in out:
                v -= (u @ v) * u
        norm = np.linalg.norm(v)
        if norm > (_TOL if tol is None else tol) * max(1.0, np.linalg.norm(c)):
            out.append(v / norm)
    return np.array(out).T if out else np.zeros((cols.shape[0], 0))


def _legendre(m, degrees):
    """Sampled Legendre polynomials of degree < ``degrees`` at m cell centres (well
    conditioned, unlike monomials), orthonormalised: (m, degrees)."""
    t = (np.arange(m) + 0.5) / m * 2.0 - 1.0
    return _orthonormal_columns(np.polynomial.legendre.legvander(t, max(degrees, 1) - 1))


class _Row:
    """A sparse row: ``vals`` at positions ``start .. start + len(vals) - 1``."""

    __slots__ = ("start", "vals")

    def __init__(self, start, vals):
        nz = np.nonzero(np.abs(vals) > 1e-15)[0]
        if nz.size:
            self.start = int(start + nz[0])
            self.vals = np.asarray(vals[nz[0]:nz[-1] + 1], dtype=np.float64)
        else:
            self.start, self.vals = int(start), np.zeros(0)

    @property
    def stop(self):
        return self.start + self.vals.size

    def window(self, lo, hi):
        """The row restricted to [lo, hi), as a dense (hi - lo,) vector."""
        out = np.zeros(hi - lo)
        a, b = max(lo, self.start), min(hi, self.stop)
        if a < b:
            out[a - lo:b - lo] = self.vals[a - self.start:b - self.start]
        return out


def _filter_rows(filt, ks):
    return [_Row(2 * k, filt) for k in ks]


def _projection_residual(cols, filt, ks):
    """cols - R^T R cols for the orthonormal interior filter rows R at positions 2k."""
    res = cols.copy()
    if len(ks):
        pos = 2 * np.asarray(ks)[:, None] + np.arange(filt.size)[None, :]
        coef = np.einsum("t,ktq->kq", filt, cols[pos])
        np.subtract.at(res, pos, filt[None, :, None] * coef[:, None, :])
    return res


def _boundary_rows(res, m, split, lo_r, inner):
    """Orthonormal sparse rows whose span contains the columns of ``res``: with ``split``, one
    set localised at each end (the left and right parts of the residuals, spanned
    separately); else one joint set.  Returns (left, right) or None when a split is asked
    for but the two ends overlap."""
    def basis(cols, tol=_TOL):
        # the residual is small next to the polynomials, so one projection leaves it only
        # approximately orthogonal to the interior rows: project again, then orthonormalise
        b = _orthonormal_columns(cols, tol)
        return _orthonormal_columns(_projection_residual(b, lo_r, inner), tol) if b.size else b

    if not split:
        return [_Row(0, v) for v in basis(res).T], []
    half = m // 2
    support = np.nonzero(np.abs(res).max(axis=1) > 1e-13)[0]
    left, right = res.copy(), res.copy()
    left[half:] = 0.0
    right[:half] = 0.0
    if support.size and not (np.abs(res[half - 1]).max() < 1e-13
                             and np.abs(res[half]).max() < 1e-13):
        return None          # the residual reaches the middle: the ends do not separate
    bl, br = basis(left, _SPLIT_TOL), basis(right, _SPLIT_TOL)
    return [_Row(0, v) for v in bl.T], [_Row(0, v) for v in br.T]


def _centered(ks, count):
    drop = len(ks) - count
    a = drop // 2
    return ks[a:len(ks) - (drop - a)]


def _scaling_rows(m, lo_r, polys):
    """Left boundary, interior and right boundary scaling rows (m/2 in all) whose span
    contains the columns of ``polys`` (or as many low degrees of them as fit)."""
    half = m // 2
    ks = list(range(0, (m - lo_r.size) // 2 + 1)) if m >= lo_r.size else []

    def attempt(cols, n_interior, split):
        inner = _centered(ks, n_interior)
        res = _projection_residual(cols, lo_r, inner)
        got = _boundary_rows(res, m, split, lo_r, inner)
        if got is None or len(inner) + len(got[0]) + len(got[1]) != half:
            return None
        return got[0], inner, got[1]

    q = polys.shape[1]
    # 1. all the polynomials, as many interior rows as fit, boundary rows localised per end;
    # 2. short intervals (the coarsest levels): fill up with Legendre polynomials in the
    #    coefficient index, no interior rows needed;
    # 3. last resort: fewer polynomials.
    for split in (True, False):
        for n_interior in range(min(len(ks), half), -1, -1):
            got = attempt(polys, n_interior, split and n_interior > 0)
            if got is not None:
                return got
    for extra in range(1, half + 1):
        cols = _orthonormal_columns(np.hstack([polys, _legendre(m, min(half, q + extra))]))
        for n_interior in range(min(len(ks), half), -1, -1):
            got = attempt(cols, n_interior, False)
            if got is not None:
                return got
    for qq in range(q - 1, 0, -1):
        for n_interior in range(min(len(ks), half), -1, -1):
            got = attempt(polys[:, :qq], n_interior, False)
            if got is not None:
                return got
    raise RuntimeError(f"no interval scaling space of size {half} on {m} coefficients")


def _null_rows(rows, lo, hi):
    """Orthonormal vectors supported in [lo, hi) orthogonal to every row."""
    from scipy.linalg import null_space
    local = [r.window(lo, hi) for r in rows if r.start < hi and r.stop > lo]
    if not local:
        basis = np.eye(hi - lo)
    else:
        basis = null_space(np.array(local)).T
    return [_Row(lo, v) for v in basis]


def _complement_rows(m, known, rest):
    """``rest`` orthonormal rows completing ``known`` to a basis of R^m: the smallest windows
    at each end that hold them, else (short intervals) one joint set."""
    if rest == 0:
        return [], []
    half = m // 2
    for w in range(1, half + 1):
        left = _null_rows(known, 0, w)
        right = _null_rows(known, m - w, m)
        if len(left) + len(right) == rest:
            return left, right
    joint = _null_rows(known, 0, m)
    if len(joint) != rest:
        raise RuntimeError(f"interval step on {m}: complement has {len(joint)} rows, "
                           f"expected {rest}")
    return joint, []


def _reorthogonalise(rows, others, m):
    """``rows`` made exactly orthogonal to ``others`` (already orthogonal to round-off) and
    orthonormal among themselves."""
    if not rows:
        return rows
    dense = np.array([r.window(0, m) for r in rows]).T
    for _ in range(2):
        for g in others:
            if g.stop <= min(r.start for r in rows) or g.start >= max(r.stop for r in rows):
                continue
            gv = g.window(0, m)
            dense -= np.outer(gv, gv @ dense)
    return [_Row(0, v) for v in _orthonormal_columns(dense).T]


def _step(m, lo_r, hi_r, polys):
    half = m // 2
    left, ks, right = _scaling_rows(m, lo_r, polys)
    boundary = left + right
    g_rows = []
    for row in _filter_rows(hi_r, ks):
        # Interior wavelets are orthogonal to the interior scaling rows by the filters'
        # design.  Near the ends they are either orthogonal to the boundary rows in exact
        # arithmetic (vanishing moments; round-off leaves ~1e-15) or clearly not (~1e-2):
        # keep the former and remove their round-off from the boundary rows below.
        if all(abs(row.window(b.start, b.stop) @ b.vals) < _ORTHO_TOL for b in boundary):
            g_rows.append(row)
    if boundary and g_rows:
        left = _reorthogonalise(left, g_rows, m)
        right = _reorthogonalise(right, g_rows, m)
    s_rows = left + _filter_rows(lo_r, ks) + right
    wl, wr = _complement_rows(m, s_rows + g_rows, half - len(g_rows))
    rows = s_rows + wl + g_rows + wr
    if len(rows) != m or len(s_rows) != half:
        raise RuntimeError(f"interval step on {m} coefficients has {len(rows)} rows")
    return rows, (len(left), len(right))


def _to_csr(rows, m, n_boundary):
    indptr = np.zeros(m + 1, dtype=np.int64)
    indptr[1:] = np.cumsum([r.vals.size for r in rows])
    indices = np.concatenate([np.arange(r.start, r.stop) for r in rows]).astype(np.int64)
    vals = np.concatenate([r.vals for r in rows]).astype(np.float64)
    for a in (indptr, indices, vals):
        a.setflags(write=False)
    return IntervalStep(m, indptr, indices, vals, n_boundary)


def _apply_csr(step, x):
    """step (IntervalStep) applied to the columns of x (m, q) in float64 (construction only)."""
    out = np.zeros((step.m, x.shape[1]))
    rows = np.repeat(np.arange(step.m), np.diff(step.indptr))
    np.add.at(out, rows, step.vals[:, None] * x[step.indices])
    return out


@lru_cache(maxsize=64)
def interval_steps(family, n, levels):
    """The ``levels`` analysis steps (finest first) of the interval basis of ``family`` on
    ``n`` samples: a tuple of :class:`IntervalStep`.

    The sampled polynomials of degree < vanishing moments (on pixel centres) lie in every
    scaling space while the interval is long enough for them; their images are carried from
    level to level so that the boundary rows of coarser levels keep them too.
    """
    fam = get_family(family)
    lo_r = np.asarray(fam.dec_lo, dtype=np.float64)[::-1].copy()
    hi_r = np.asarray(fam.dec_hi, dtype=np.float64)[::-1].copy()
    polys = _legendre(n, fam.vanishing_moments)
    out = []
    m = n
    for _ in range(levels):
        rows, nb = _step(m, lo_r, hi_r, polys)
        step = _to_csr(rows, m, nb)
        defect = np.abs(_apply_csr(step, step.dense().T) - np.eye(m)).max() if m <= 1024 \
            else 0.0
        if defect > 1e-12:
            raise RuntimeError(f"interval step on {m} coefficients is not orthogonal "
                               f"(defect {defect:.1e})")
        out.append(step)
        images = _apply_csr(step, polys)[: m // 2]
        back = np.zeros((m, images.shape[1]))
        # polynomials that lie in the scaling space (S^T S p == p) stay in the next level
        srows = np.repeat(np.arange(m), np.diff(step.indptr))
        sel = srows < m // 2
        np.add.at(back, step.indices[sel], step.vals[sel, None] * images[srows[sel]])
        kept = np.linalg.norm(back - polys, axis=0) < 1e-8
        polys = _orthonormal_columns(images[:, kept]) if kept.any() else \
            _orthonormal_columns(np.ones((m // 2, 1)))
        m //= 2
    return tuple(out)
