"""Boundary-adapted ("interval") orthonormal wavelet steps: wavelets that do not wrap.

The periodized transform of docs/design.md §2.1 treats each axis as a circle.  A signal that is smooth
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
  wavelets are the orthogonal complement near each end.  At each end the polynomials are
  monomials in the distance from that end (well conditioned there for any n), and their
  coefficients are carried to the next coarser level so that its boundary rows keep them.
* **Short intervals.**  Where an interval is too short for interior rows plus 2p boundary rows
  (the coarsest few levels), the scaling space is the span of the low-degree polynomials (plus
  low-order discrete polynomials in the index to fill it up) in degree order, and the
  wavelets are ordered smoothest first: the coarsest levels become a Legendre-like polynomial
  basis instead of wrapping.  For Haar the construction gives the Haar basis exactly
  (tested), because Haar never wraps.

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

__all__ = ["IntervalStep", "interval_steps", "construct_steps", "BOUNDARIES", "check_boundary",
           "basis_fingerprint", "CONSTRUCTION_VERSION", "TABLE_MAX_N"]

#: Accepted values of the ``boundary`` argument of the transforms.
BOUNDARIES = ("periodic", "interval")

_TOL = 1e-9          # relative rank tolerance of the construction (all in float64)
_SPLIT_TOL = 1e-12   # the same for the boundary rows at one end (the residuals of high-degree
                     # polynomials there are small but genuine)
_ORTHO_TOL = 1e-9    # an interior wavelet row counts as orthogonal to a boundary row below this
_GAP_TOL = 1e-8      # smallest relative gap between the Laplacian eigenvalues of a boundary space
_SIGN_TOL = 1e-6     # the sign of a boundary vector is that of its first entry above this x max

#: Version of the boundary construction; it enters every interval basis fingerprint, so an
#: entry built by another construction is never taken for this one.  Bump it whenever a
#: change alters any step's values.
CONSTRUCTION_VERSION = 2


def basis_fingerprint(families, boundary="periodic", n=None) -> str:
    """SHA-256 (hex) of what the bases of ``families`` on ``boundary`` (``n`` samples per
    axis) are built from.

    For each family in order: its name and its exact float64 decomposition filter (the
    shipped table, :mod:`wavetensor._filter_data`); for a non-Haar family on the interval
    also its boundary functions: the SHA-256 of the shipped interval table's entry for
    (family, n) where the table holds it (n <= :data:`TABLE_MAX_N`), else the construction
    that makes them at run time (:data:`CONSTRUCTION_VERSION` and the tolerances that decide
    its ranks and signs).  Every cache key carries it (docs/cache.md), so an entry built
    from other filters or other boundary functions is never a hit.

    A run-time construction's float64 output is not hashed: it is the same on every machine
    only to round-off, and a hash of it would differ between machines.

    Examples
    --------
    >>> from wavetensor._interval import basis_fingerprint
    >>> len(basis_fingerprint(["haar", "db3"], "interval", 32))
    64
    >>> basis_fingerprint(["haar"], "interval", 32) == basis_fingerprint(["haar"], "periodic")
    True
    """
    import hashlib

    digest = hashlib.sha256(b"wavetensor basis fingerprint 1\0")
    construction = repr((CONSTRUCTION_VERSION, _TOL, _SPLIT_TOL, _ORTHO_TOL, _GAP_TOL,
                         _SIGN_TOL)).encode()
    for name in families:
        fam = get_family(name)
        digest.update(fam.name.encode() + b"\0")
        digest.update(np.ascontiguousarray(fam.dec_lo, dtype=np.float64).tobytes())
        if check_boundary(boundary) == "interval" and fam.name != "haar":
            if n is None:
                raise ValueError("basis_fingerprint: give n for interval bases")
            table = table_digest(fam.name, n)
            digest.update(b"interval table\0" + table.encode() if table is not None
                          else b"interval construction\0" + construction)
        digest.update(b"\0")
    return digest.hexdigest()


def check_boundary(boundary):
    """Validate the ``boundary`` argument; returns it."""
    if boundary not in BOUNDARIES:
        raise ValueError(f"boundary={boundary!r}: use 'periodic' (docs/design.md §2.1, wraps at the grid "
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


def _local_monomials(m, q, width, right=False):
    """Monomials of degree < q in the distance (in units of ``width`` samples) from the left
    end, or from the right end: near that end they are as well conditioned as monomials on
    a few samples, whatever m is (global Legendre polynomials are not, near the ends)."""
    t = (np.arange(m) + 0.5) / width
    if right:
        t = t[::-1]
    return np.vander(t, q, increasing=True)


def _scale_local(cols, right, width):
    """Columns scaled to unit maximum over the ``width`` samples at their end."""
    if cols.size == 0:
        return cols
    win = cols[-width:] if right else cols[:width]
    scale = np.abs(win).max(axis=0)
    scale[scale == 0] = 1.0
    return cols / scale


def _basis_rows(cols, lo_r, inner, tol=_TOL):
    """Orthonormal rows spanning ``cols`` (residuals, orthogonal to the interior rows).
    The residual is small next to the polynomials, so one projection leaves it only
    approximately orthogonal to the interior rows: project again, then orthonormalise."""
    b = _orthonormal_columns(cols, tol)
    if b.size:
        b = _orthonormal_columns(_projection_residual(b, lo_r, inner), tol)
    return [_Row(0, v) for v in b.T]


def _centered(ks, count):
    drop = len(ks) - count
    a = drop // 2
    return ks[a:len(ks) - (drop - a)]


def _scaling_rows(m, lo_r, polys):
    """Left boundary, interior and right boundary scaling rows (m/2 in all) whose span
    contains the polynomials ``polys = (P_left, P_right)`` (the same space, each basis well
    conditioned at its end), or as many low degrees of them as fit."""
    half = m // 2
    F = lo_r.size
    ks = list(range(0, (m - F) // 2 + 1)) if m >= F else []
    p_left, p_right = polys
    q = p_left.shape[1]

    def split_attempt(n_interior, qq):
        inner = _centered(ks, n_interior)
        if not inner:
            return None
        k0, k1 = inner[0], inner[-1]
        # every lattice row covering x is interior for 2 k0 + F - 1 <= x <= 2 k1 + 1, so the
        # residual vanishes there exactly: left part before, right part after
        lo_end, hi_start = 2 * k0 + F - 1, 2 * k1 + 2
        if lo_end > hi_start:
            return None
        res_l = _projection_residual(p_left[:, :qq], lo_r, inner)
        res_r = _projection_residual(p_right[:, :qq], lo_r, inner)
        res_l[lo_end:] = 0.0
        res_r[:hi_start] = 0.0
        left = _basis_rows(res_l, lo_r, inner, _SPLIT_TOL)
        right = _basis_rows(res_r, lo_r, inner, _SPLIT_TOL)
        if len(inner) + len(left) + len(right) != half:
            return None
        # At coarser levels the carried polynomials are not polynomial sequences in the
        # first and last few coefficients; an interior row reaching those breaks the exact
        # zero between the ends.  Accept only if both bases still hold the polynomials.
        for P in (p_left[:, :qq], p_right[:, :qq]):
            r = _projection_residual(P, lo_r, inner)
            for row in left + right:
                r[row.start:row.stop] -= np.outer(row.vals, row.vals @ r[row.start:row.stop])
            if np.any(np.linalg.norm(r, axis=0) > 1e-9 * np.linalg.norm(P, axis=0)):
                return None
        return left, inner, right

    def inner_of(n_interior):
        return _centered(ks, n_interior)

    def joint_attempt(cols, n_interior):
        inner = _centered(ks, n_interior)
        res = _projection_residual(cols, lo_r, inner)
        rows = _basis_rows(res, lo_r, inner)
        if len(inner) + len(rows) != half:
            return None
        return rows, []

    # 1. all the polynomials, as many interior rows as fit, boundary rows localised per end;
    for n_interior in range(min(len(ks), half), 0, -1):
        got = split_attempt(n_interior, q)
        if got is not None:
            return got
    # 2. short intervals (the coarsest levels): one joint boundary set, filled up with
    #    Legendre polynomials in the coefficient index where the polynomials are too few;
    joint = _orthonormal_columns(p_left)
    filled = _orthonormal_columns(np.hstack([joint, _legendre(m, half)]))
    for extra in range(0, half + 1):
        cols = filled[:, :joint.shape[1] + extra]
        for n_interior in range(min(len(ks), half), -1, -1):
            got = joint_attempt(cols, n_interior)
            if got is not None:
                return got[0], inner_of(n_interior), got[1]
    # 3. last resort: fewer polynomials.
    for qq in range(q - 1, 0, -1):
        for n_interior in range(min(len(ks), half), -1, -1):
            got = joint_attempt(joint[:, :qq], n_interior)
            if got is not None:
                return got[0], inner_of(n_interior), got[1]
    raise RuntimeError(f"no interval scaling space of size {half} on {m} coefficients")


def _null_rows(rows, lo, hi):
    """Orthonormal vectors supported in [lo, hi) orthogonal to every row, in the canonical
    basis of :func:`_canonical_rows` (smoothest first, signs fixed).

    The *space* is well defined: an SVD finds it to round-off whatever LAPACK does.  Its
    *basis* is not (the SVD's null vectors differ between BLAS kernels by a rotation), so it
    is replaced by the one basis the space determines: the eigenvectors of the discrete
    Laplacian restricted to it.
    """
    from scipy.linalg import null_space
    local = [r.window(lo, hi) for r in rows if r.start < hi and r.stop > lo]
    if not local:
        basis = np.eye(hi - lo)
    else:
        basis = null_space(np.array(local))
    return [_Row(lo, v) for v in _canonical_rows(basis)]


def _canonical_rows(basis):
    """The canonical orthonormal basis of the span of ``basis``'s orthonormal columns (w, k):
    rows of ``(k, w)``.

    Convention (docs/interval.md, "Sign and order"): the eigenvectors of the path-graph
    Laplacian D^T D restricted to the span, by increasing eigenvalue (smoothest first, a
    DCT-like order), each signed so that its first entry above 1e-6 of its largest is
    positive.  Eigenvalues are checked to be distinct (relative gap > 1e-8), so each vector
    is determined by the span alone to round-off: nothing depends on the SVD's, or the BLAS
    kernel's, choice of basis.
    """
    basis = np.asarray(basis, dtype=np.float64)
    w, k = basis.shape
    if k == 0:
        return np.zeros((0, w))
    if k > 1:
        D = np.diff(basis, axis=0)
        lam, Q = np.linalg.eigh(D.T @ D)
        scale = max(float(np.abs(lam).max()), 1.0)
        if np.any(np.diff(lam) <= _GAP_TOL * scale):
            raise RuntimeError(f"interval construction: the Laplacian on a {k}-dimensional "
                               f"boundary space has a repeated eigenvalue (gap "
                               f"{np.diff(lam).min():.1e}); the canonical basis is undefined")
        basis = basis @ Q
    out = basis.T.copy()
    for v in out:
        big = np.nonzero(np.abs(v) > _SIGN_TOL * np.abs(v).max())[0]
        if v[big[0]] < 0:
            v *= -1.0
    return out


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
    return _smoothest_first(joint, m)


def _smoothest_first(rows, m):
    """The same span in the canonical basis of :func:`_canonical_rows` (smoothest first).
    Used for the wavelets of short intervals, where the two ends cannot be separated: a
    smooth signal's part in that space then sits in the first few functions."""
    if not rows:
        return [], []
    R = _canonical_rows(np.array([r.window(0, m) for r in rows]).T)
    R[np.abs(R) < 1e-15 * np.abs(R).max()] = 0.0
    return [_Row(0, v) for v in R], []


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


def _carry(step, P, right, width):
    """The coefficients, in the next scaling space, of the polynomials that lie in it
    (S^T S p == p): what the coarser level's boundary rows must keep."""
    m = step.m
    srows = np.repeat(np.arange(m), np.diff(step.indptr))
    sel = srows < m // 2
    images = np.zeros((m // 2, P.shape[1]))
    np.add.at(images, srows[sel], step.vals[sel, None] * P[step.indices[sel]])
    back = np.zeros_like(P)
    np.add.at(back, step.indices[sel], step.vals[sel, None] * images[srows[sel]])
    kept = np.linalg.norm(back - P, axis=0) <= 1e-9 * np.linalg.norm(P, axis=0)
    # keep the lowest degrees only (a polynomial space), however round-off scatters `kept`
    q = int(np.argmin(kept)) if not kept.all() else P.shape[1]
    if q == 0:
        return np.ones((m // 2, 1))
    return _scale_local(images[:, :q], right, max(2, min(width, m // 2)))


@lru_cache(maxsize=64)
def interval_steps(family, n, levels):
    """The ``levels`` analysis steps (finest first) of the interval basis of ``family`` on
    ``n`` samples: a tuple of :class:`IntervalStep`.

    The sampled polynomials of degree < vanishing moments (on pixel centres) lie in every
    scaling space while the interval is long enough for them; their images are carried from
    level to level so that the boundary rows of coarser levels keep them too.  Step i
    depends only on the steps before it, so every ``levels`` shares the first steps of the
    full-depth construction (built once per (family, n)).
    """
    J = int(n).bit_length() - 1
    if not 0 <= levels <= J:
        raise ValueError(f"levels = {levels} is outside 0..{J} for n = {n}")
    return _all_steps(family, n)[:levels]


@lru_cache(maxsize=64)
def _all_steps(family, n):
    """The full-depth steps (log2 n of them) behind :func:`interval_steps`: from the shipped
    table where it holds (family, n), else constructed now."""
    fam = get_family(family)
    tabulated = _table_steps(fam.name, int(n))
    return tabulated if tabulated is not None else construct_steps(fam.name, n)


def construct_steps(family, n):
    """The full-depth construction (log2 n steps) in float64, as it runs on this machine.

    Deterministic (no basis is left to LAPACK), but its round-off is amplified by the
    conditioning of the boundary spaces, which grows with the vanishing moments: the shipped
    table (``tools/generate_interval_tables.py``) fixes the result for n <= TABLE_MAX_N.
    """
    levels = int(n).bit_length() - 1
    fam = get_family(family)
    lo_r = np.asarray(fam.dec_lo, dtype=np.float64)[::-1].copy()
    hi_r = np.asarray(fam.dec_hi, dtype=np.float64)[::-1].copy()
    q = fam.vanishing_moments
    width = max(fam.filter_length, 2)
    polys = (_local_monomials(n, q, width), _local_monomials(n, q, width, right=True))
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
        polys = tuple(_carry(step, P, right, width) for right, P in zip((False, True), polys))
        m //= 2
    return tuple(out)


# ---------------------------------------------------------------------------------------
# The shipped table: the construction's output fixed once, as the filters are
# ---------------------------------------------------------------------------------------
#: The table holds every family at n = 2, 4, ..., TABLE_MAX_N (every cube-face size the
#: relighting uses); larger n are constructed at run time.
TABLE_MAX_N = 64
_TABLE_FILE = "_interval_tables.npz"
_DIGEST_FILE = "_interval_tables.json"


def table_key(family, n):
    return f"{family}/{int(n)}"


def table_arrays(steps):
    """One (family, n)'s steps as the table stores them: concatenated CSR arrays."""
    sizes = np.array([s.m for s in steps], dtype=np.int64)
    nnz = np.array([s.vals.size for s in steps], dtype=np.int64)
    return {"m": sizes, "nnz": nnz,
            "n_boundary": np.array([s.n_boundary for s in steps], dtype=np.int64).reshape(-1, 2),
            "indptr": np.concatenate([s.indptr for s in steps]) if steps else np.zeros(0, np.int64),
            "indices": np.concatenate([s.indices for s in steps]).astype(np.int32)
            if steps else np.zeros(0, np.int32),
            "vals": np.concatenate([s.vals for s in steps]) if steps else np.zeros(0)}


def arrays_digest(arrays):
    """SHA-256 over one key's arrays (name, dtype, shape, bytes; sorted by name)."""
    import hashlib

    digest = hashlib.sha256()
    for name in sorted(arrays):
        a = np.ascontiguousarray(arrays[name])
        digest.update(f"{name}\0{a.dtype.str}\0{a.shape}\0".encode())
        digest.update(a.tobytes())
    return digest.hexdigest()


@lru_cache(maxsize=1)
def _table():
    """The shipped table, its file checked against the SHA-256 recorded beside it: a dict
    ``{key: (digest, loader)}`` (an empty dict where the package ships no table)."""
    import hashlib
    import json
    from pathlib import Path

    here = Path(__file__).resolve().parent
    path, meta_path = here / _TABLE_FILE, here / _DIGEST_FILE
    if not path.is_file() or not meta_path.is_file():
        return {}
    meta = json.loads(meta_path.read_text(encoding="utf-8"))
    data = path.read_bytes()
    if hashlib.sha256(data).hexdigest() != meta.get("sha256"):
        raise RuntimeError(f"{path} does not match the SHA-256 in {meta_path.name}: the "
                           f"package's interval table is damaged; reinstall wavetensor")
    if meta.get("construction_version") != CONSTRUCTION_VERSION:
        raise RuntimeError(f"{path} was made by interval construction "
                           f"{meta.get('construction_version')}, this is {CONSTRUCTION_VERSION}; "
                           f"rerun tools/generate_interval_tables.py")
    import io
    archive = np.load(io.BytesIO(data))
    return {key: (digest, archive) for key, digest in meta["keys"].items()}


def table_digest(family, n):
    """The shipped table's SHA-256 for (family, n), or None where it is constructed."""
    entry = _table().get(table_key(family, n))
    return entry[0] if entry else None


def _table_steps(family, n):
    entry = _table().get(table_key(family, n))
    if entry is None:
        return None
    digest, archive = entry
    key = table_key(family, n)
    arrays = {name: archive[f"{key}/{name}"] for name in
              ("m", "nnz", "n_boundary", "indptr", "indices", "vals")}
    if arrays_digest(arrays) != digest:
        raise RuntimeError(f"interval table entry {key} does not match its SHA-256; "
                           f"reinstall wavetensor")
    steps, p0, v0 = [], 0, 0
    for m, nnz, nb in zip(arrays["m"], arrays["nnz"], arrays["n_boundary"]):
        m, nnz = int(m), int(nnz)
        indptr = arrays["indptr"][p0:p0 + m + 1].astype(np.int64)
        indices = arrays["indices"][v0:v0 + nnz].astype(np.int64)
        vals = arrays["vals"][v0:v0 + nnz].astype(np.float64)
        for a in (indptr, indices, vals):
            a.setflags(write=False)
        steps.append(IntervalStep(m, indptr, indices, vals, (int(nb[0]), int(nb[1]))))
        p0, v0 = p0 + m + 1, v0 + nnz
    return tuple(steps)
