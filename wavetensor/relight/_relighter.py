"""Wavelet triple-product relighting (docs/design.md §6): B_p = sum_ijk C_ijk V_i T_j L_k.

Each factor lives in its own orthogonal basis on the cube map (default: visibility in Haar,
transport and lighting in D6 = ``db3``; any mix works), through the discrete binding
coefficients ``C = wt.binding_tensor((fam_V, fam_T, fam_L), shape=(6, n, n))``, which make the
wavelet sum *exactly* the pixel sum ``sum_x V_p[x] T_p[x] L[x]`` when nothing is truncated.

Truncation (the approximation being studied) keeps, per factor, a budget of the largest-magnitude
coefficients: per vertex for V and T (stored as sparse rows), globally for L (one index set for
all colour channels, ranked by the coefficient's norm over the channels).

Evaluation per frame (all colour channels together):

1. the contraction ``M_c = sum_k C_ijk L[k, c]``, one sparse N x N matrix per channel, stored as
   one CSR pattern with C values per entry (:class:`ChannelMatrix`);
2. ``B[p, c] = V_p^T M_c T_p`` for every vertex, by the bilinear kernel of
   :mod:`wavetensor._ext._relight_ext`: T_p is scattered into a work vector and the rows of M picked
   by V_p's nonzeros are scanned once for all channels, so the cost is
   ``sum_{i in V_p} nnz(M[i, :])`` per vertex (OpenMP over vertices; ``WAVETENSOR_THREADS``
   sets the thread count).

Three ways to get M (``method=``):

* ``"tensor"`` (the method of Michiels et al.): ``C.contract(L_c, axis=2)`` through the cached
  binding tensor, one channel at a time.  If contracting the whole lighting vector at once
  would exceed the memory budget (:class:`wavetensor.MemoryBudgetError`), its support is split
  in halves, recursively, and the partial matrices are summed (same result, more passes).
* ``"basis"`` (factored contraction, the fast route for the discrete tensors): for
  ``mode="discrete"``, ``sum_k C_ijk L_k = (W_V diag(L~) W_T^T)_ij`` with L~ the truncated
  lighting reconstructed in the pixel domain.  The pixel-lighting tensor
  ``Q[(i, j), x] = W_V[i, x] W_T[j, x]`` of one face is precomputed once (sparse), so that
  M's entries for all faces and channels are one sparse-dense product ``Q @ L~``.  Same
  numbers to round-off; its cost does not depend on the lighting budget.
* ``"haar"`` (Ng et al. 2004, all three factors in Haar): the closed form of
  :mod:`wavetensor._haar_triple`, no tensor at all.
* ``"split"`` (the fast route for Haar visibility with a smooth transport basis, e.g. the
  default ``haar, db3, db3`` on interval faces; :mod:`wavetensor.relight._split`): no M at
  all.  V is split at a Haar level l0 and T after its K^2 coarsest functions (``split_level``,
  default: the least counted work for the stored rows; ``split_coarse = K``, default 16);
  the coarse x coarse pairs are looked up in a small dense block D (6 x 4^l0 x K^2, formed
  per frame by two passes over the lighting and a small Haar pyramid: the coarse transport
  functions are separable), and everything else of V_p T_p (the fine visibility, and the
  coarse visibility times the fine transport) is tabulated per vertex in pixels once, so a
  frame costs one multiply-add per tabulated pixel.  Same numbers as ``"basis"`` to
  round-off; needs Haar visibility, the nonstandard layout and all levels.

M's entries at round-off (``|M| <= 64 eps max|M|``, docs/design.md §3) are dropped.
"""
from __future__ import annotations

import time

import numpy as np
import scipy.sparse as sp

from wavetensor._config import MemoryBudgetError
from wavetensor._families import canonical
from wavetensor._interval import check_boundary
from wavetensor._transforms import forward, inverse
from wavetensor._validation import check_finite, check_grid
from wavetensor.relight._defaults import CHUNK_ELEMENTS

__all__ = ["WaveletRelighter", "ChannelMatrix", "truncate_rows", "truncate_global", "keep_largest",
           "tie_key", "TIE_PRECISION",
           "stack_channels", "stack_csr", "bilinear_channels", "DEFAULT_FAMILIES", "METHODS"]

#: (visibility, transport, lighting): Haar for the piecewise-constant visibility, D6 otherwise.
DEFAULT_FAMILIES = ("haar", "db3", "db3")

#: Ways of contracting the lighting (see the module docstring).
METHODS = ("tensor", "basis", "haar", "split")


_CHUNK_ELEMENTS = CHUNK_ELEMENTS
_ROUNDOFF = 64 * np.finfo(np.float64).eps


def _check_budget(budget, N, what):
    if budget is None:
        return None
    if isinstance(budget, (bool, np.bool_)) or not isinstance(budget, (int, np.integer)):
        raise TypeError(f"{what} must be a positive integer or None (keep all), got {budget!r}")
    budget = int(budget)
    if budget < 1:
        raise ValueError(f"{what} = {budget}: keep at least one coefficient (None keeps all)")
    return min(budget, N)


#: Truncation ranks magnitudes rounded to this precision relative to the row's largest
#: (:func:`keep_largest`): 2^-40 = 9.1e-13, some thousand times the round-off of a transform
#: of a few hundred thousand pixels and far below any difference that matters.
TIE_PRECISION = 2.0 ** -40


def tie_key(mag):
    """The magnitudes :func:`keep_largest` ranks: ``rint(mag / max * 2^40)`` per row (last
    axis), integers held exactly in float64; a zero row is all zeros."""
    mag = np.asarray(mag, dtype=np.float64)
    peak = mag.max(axis=-1, keepdims=True) if mag.size else np.zeros(mag.shape[:-1] + (1,))
    scale = np.divide(1.0 / TIE_PRECISION, peak, out=np.zeros_like(peak), where=peak > 0)
    return np.rint(mag * scale)


def keep_largest(mag, budget):
    """Boolean mask of the ``budget`` largest entries of each row of ``mag`` (last axis).

    The rule is deterministic and does not depend on round-off: the magnitudes are first
    rounded to :data:`TIE_PRECISION` (2^-40) relative to the row's largest (:func:`tie_key`),
    then kept by (rounded magnitude descending, index ascending), what a stable sort by
    decreasing rounded magnitude keeps.  So coefficients that are mathematically equal, such
    as the equal Haar coefficients of binary visibility, tie however they were computed
    (two transforms that differ in the last bits keep the same index set), and ties are
    broken by the lower index by every implementation.  Magnitudes below 2^-41 of the row's
    largest round to 0 and rank by index.  (Two values within round-off of a rounding
    boundary, odds about 2^-12 per tie, can still round apart.)  O(N) per row: the
    budget-th largest key is found by partition, every larger entry is kept, and the ties at
    that key are taken in index order.

    Parameters
    ----------
    mag : (..., N) array
        Non-negative ranking values (magnitudes or norms over channels).
    budget : int
        1 <= budget <= N.

    Returns
    -------
    ndarray of bool, shape of ``mag``
        Exactly ``budget`` True entries per row.
    """
    mag = np.asarray(mag, dtype=np.float64)
    N = mag.shape[-1]
    if budget >= N:
        return np.ones(mag.shape, dtype=bool)
    key = tie_key(mag)
    thr = -np.partition(-key, budget - 1, axis=-1)[..., budget - 1:budget]
    greater = key > thr
    equal = key == thr
    need = budget - greater.sum(axis=-1, keepdims=True)
    return greater | (equal & (np.cumsum(equal, axis=-1) <= need))


def truncate_rows(coeffs, budget):
    """Keep the ``budget`` largest-magnitude entries of every row; return a CSR array.

    Magnitudes are compared rounded to 2^-40 of the row's largest, ties kept by the lower
    index (see :func:`keep_largest`).

    Parameters
    ----------
    coeffs : (P, N) dense array
    budget : int or None
        None keeps every nonzero.

    Returns
    -------
    scipy.sparse.csr_array, shape (P, N)
        At most ``budget`` nonzeros per row, sorted indices.
    """
    coeffs = np.asarray(coeffs, dtype=np.float64)
    P, N = coeffs.shape
    budget = _check_budget(budget, N, "budget")
    if budget is None or budget >= N:
        return sp.csr_array(coeffs)
    mask = keep_largest(np.abs(coeffs), budget)
    rows, cols = np.nonzero(mask)                      # row-major: sorted within rows
    out = sp.csr_array((coeffs[rows, cols], (rows, cols)), shape=(P, N))
    out.eliminate_zeros()
    return out


def truncate_global(coeffs, budget):
    """Keep the ``budget`` coefficients of largest norm over the channels.

    Norms are compared rounded to 2^-40 of the largest, ties kept by the lower index (see
    :func:`keep_largest`).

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
    out = np.zeros_like(coeffs)
    keep = keep_largest(mag, budget)
    out[keep] = coeffs[keep]
    return out


# ---------------------------------------------------------------------------------------------
# contracted lighting matrices with one pattern for all channels, and the bilinear kernel
# ---------------------------------------------------------------------------------------------
class ChannelMatrix:
    """An N x N sparse matrix per colour channel, sharing one CSR pattern.

    Attributes
    ----------
    indptr, indices : int64 arrays
        CSR structure (sorted column indices, no duplicates).
    data : (nnz, C) float64 array
        The entries of every channel.
    N : int
    """

    def __init__(self, indptr, indices, data, N):
        self.indptr = np.ascontiguousarray(indptr, dtype=np.int64)
        self.indices = np.ascontiguousarray(indices, dtype=np.int64)
        data = np.asarray(data, dtype=np.float64)
        self.data = np.ascontiguousarray(data[:, None] if data.ndim == 1 else data)
        self.N = int(N)
        if self.indptr.shape != (self.N + 1,) or self.data.shape[0] != self.indices.size:
            raise ValueError("inconsistent ChannelMatrix arrays")

    @property
    def nnz(self):
        return int(self.indices.size)

    @property
    def channels(self):
        return int(self.data.shape[1])

    def row_nnz(self):
        return np.diff(self.indptr)

    def indices32(self):
        """The column indices as int32 (cached; N < 2**31 always holds for cube maps)."""
        got = self.__dict__.get("_indices32")
        if got is None:
            got = self._indices32 = self.indices.astype(np.int32)
        return got

    def channel(self, c):
        """Channel ``c`` as a scipy CSR array."""
        return sp.csr_array((self.data[:, c], self.indices, self.indptr), shape=(self.N, self.N))

    def transpose(self):
        """The transposed matrices (same channels), also as one CSR pattern."""
        rows = np.repeat(np.arange(self.N, dtype=np.int64), self.row_nnz())
        order = np.argsort(self.indices, kind="stable")       # rows stay sorted within a column
        indptr = np.zeros(self.N + 1, dtype=np.int64)
        np.cumsum(np.bincount(self.indices, minlength=self.N), out=indptr[1:])
        return ChannelMatrix(indptr, rows[order], self.data[order], self.N)

    def __repr__(self):
        return f"ChannelMatrix(N={self.N}, nnz={self.nnz}, channels={self.channels})"


def _prune(indptr, indices, data, N, min_fraction=0.0):
    """Drop entries at round-off in every channel (|x| <= 64 eps max|M|, docs/design.md §3), unless
    fewer than ``min_fraction`` of them are (then compressing costs more than it saves in
    the bilinear forms; the round-off entries are harmless)."""
    if data.size == 0:
        return ChannelMatrix(indptr, indices, data, N)
    mag = np.abs(data[:, 0])
    for c in range(1, data.shape[1]):          # (faster than .max(axis=1) for few channels)
        np.maximum(mag, np.abs(data[:, c]), out=mag)
    keep = mag > _ROUNDOFF * mag.max()
    if keep.all() or (min_fraction and (keep.size - np.count_nonzero(keep))
                      < min_fraction * keep.size):
        return ChannelMatrix(indptr, indices, data, N)
    kept_before = np.concatenate([[0], np.cumsum(keep, dtype=np.int64)])
    return ChannelMatrix(kept_before[indptr], indices[keep], data[keep], N)


def stack_channels(rows, cols, data, N):
    """A :class:`ChannelMatrix` from COO entries ``data`` (nnz, C); duplicates are summed."""
    rows = np.asarray(rows, dtype=np.int64)
    cols = np.asarray(cols, dtype=np.int64)
    data = np.asarray(data, dtype=np.float64)
    data = data[:, None] if data.ndim == 1 else data
    key = rows * N + cols
    order = np.argsort(key, kind="stable")
    key = key[order]
    start = np.flatnonzero(np.concatenate([[True], key[1:] != key[:-1]])) if key.size else \
        np.zeros(0, dtype=np.int64)
    summed = np.add.reduceat(data[order], start, axis=0) if key.size else data[:0]
    ukey = key[start]
    urow, ucol = np.divmod(ukey, N)
    indptr = np.zeros(N + 1, dtype=np.int64)
    np.cumsum(np.bincount(urow, minlength=N), out=indptr[1:])
    return _prune(indptr, ucol, summed, N)


def stack_csr(mats):
    """A :class:`ChannelMatrix` from one scipy sparse (N, N) matrix per channel."""
    mats = [sp.csr_array(m) for m in mats]
    N = mats[0].shape[0]
    for m in mats:
        m.sum_duplicates()                      # also sorts the indices
    first = mats[0]
    if all(np.array_equal(m.indptr, first.indptr) and np.array_equal(m.indices, first.indices)
           for m in mats[1:]):
        data = np.stack([m.data for m in mats], axis=1)
        return _prune(first.indptr, first.indices, data, N)
    rows, cols, data = [], [], []
    C = len(mats)
    for c, m in enumerate(mats):
        coo = m.tocoo()
        d = np.zeros((coo.nnz, C))
        d[:, c] = coo.data
        rows.append(coo.row)
        cols.append(coo.col)
        data.append(d)
    return stack_channels(np.concatenate(rows), np.concatenate(cols), np.concatenate(data), N)


def _threads():
    # the one thread setting of the package (wavetensor.set_threads / WAVETENSOR_THREADS)
    from wavetensor._config import get_threads

    return get_threads()


def _csr64(X):
    X = sp.csr_array(X)
    X.sum_duplicates()
    return (np.ascontiguousarray(X.indptr, dtype=np.int64),
            np.ascontiguousarray(X.indices, dtype=np.int64),
            np.ascontiguousarray(X.data, dtype=np.float64))


def bilinear_channels(Vc, Tc, M, orientation="auto", info=None, counts=None):
    """``B[p, c] = Vc[p] M_c Tc[p]^T`` for every row p and channel c.

    Parameters
    ----------
    Vc, Tc : (P, N) sparse arrays (CSR preferred), or tuples (indptr, indices, data) of int64
        CSR arrays as returned by ``_csr64``.
    M : ChannelMatrix
    orientation : {"auto", "V", "T"}
        ``"V"`` scans the rows of M picked by Vc's nonzeros, ``"T"`` the columns picked by Tc's
        (through M's transpose); ``"auto"`` takes the cheaper one (counted exactly).
    info : dict, optional
        Filled with ``orientation`` and ``scanned`` (M entries visited per vertex).
    counts : (array, array), optional
        ``bincount`` of Vc's and Tc's column indices (length N), if already known: the
        orientation's cost is then counted in O(N) instead of O(nnz).

    Returns
    -------
    (P, C) float64 array
    """
    V = Vc if isinstance(Vc, tuple) else _csr64(Vc)
    T = Tc if isinstance(Tc, tuple) else _csr64(Tc)
    P = V[0].size - 1
    if T[0].size - 1 != P:
        raise ValueError(f"V has {P} rows and T has {T[0].size - 1}")
    if orientation not in ("auto", "V", "T"):
        raise ValueError(f"orientation={orientation!r}: use 'auto', 'V' or 'T'")
    if orientation == "auto":
        if counts is None:
            counts = (np.bincount(V[1], minlength=M.N), np.bincount(T[1], minlength=M.N))
        cost_v = float(counts[0] @ M.row_nnz())
        cost_t = float(counts[1] @ np.bincount(M.indices, minlength=M.N))
        orientation = "T" if cost_t < 0.7 * cost_v else "V"
    if orientation == "T":
        M = M.transpose()
        V, T = T, V
    out = np.empty((P, M.channels))
    try:
        from wavetensor._ext import _relight_ext
    except ImportError:  # pragma: no cover - the extension is part of the build
        scanned = _bilinear_scipy(V, T, M, out)
    else:
        scanned = _relight_ext.bilinear(*V, *T, M.indptr, M.indices32(), M.data, out,
                                        _threads())
    if info is not None:
        info.update(orientation=orientation, scanned=scanned / max(1, P))
    return out


def _bilinear_scipy(V, T, M, out, chunk=4096):
    P = out.shape[0]
    N = M.N
    Vs = sp.csr_array((V[2], V[1], V[0]), shape=(P, N))
    Ts = sp.csr_array((T[2], T[1], T[0]), shape=(P, N))
    for c in range(M.channels):
        Mc = M.channel(c)
        for s in range(0, P, chunk):
            out[s:s + chunk, c] = np.asarray(
                (Vs[s:s + chunk] @ Mc).multiply(Ts[s:s + chunk]).sum(axis=1)).ravel()
    return int(M.row_nnz()[V[1]].sum())


class WaveletRelighter:
    """Precomputed, truncated per-vertex visibility and transport in wavelet bases.

    Parameters
    ----------
    V, T : (P, 6, n, n) arrays
        Pixel-domain visibility and transport (see :func:`wavetensor.relight.visibility` and
        :func:`wavetensor.relight.transport`).
    families : (str, str, str)
        Bases of (V, T, L); aliases allowed (``"D6"``).
    v_budget, t_budget : int or None
        Coefficients kept per vertex for V and T (None: all).
    levels : int, optional
        Decomposition levels of every factor (default: full).
    layout : {"nonstandard", "standard"}
    tensor : BindingTensor, optional
        A precomputed ``wt.binding_tensor(families, shape=(6, n, n), ...)``.
    boundary : {"periodic", "interval"}
        Basis on each cube face (all three factors): the periodized bases of docs/design.md §2.1, or
        the boundary-adapted bases of ``docs/interval.md`` that do not wrap at the
        face edges.  Either works with every route: ``method="tensor"`` uses the interval
        binding tensor (``wt.binding_tensor(..., boundary="interval")``, cached like the
        periodic ones), ``"basis"`` the factored contraction (the same numbers), and Haar
        (the same basis in both) the closed form.

    Attributes
    ----------
    Vc, Tc : scipy.sparse.csr_array, shape (P, N)
        The truncated coefficients.
    tensor : BindingTensor
    last_timing : dict
        Seconds spent in the last :meth:`relight`: ``contract_s``, ``bilinear_s``, ``total_s``.
    """

    def __init__(self, V, T, families=DEFAULT_FAMILIES, v_budget=None, t_budget=None,
                 levels=None, layout="nonstandard", tensor=None, boundary="periodic"):
        V = np.asarray(V)
        T = np.asarray(T)
        if V.shape != T.shape or V.ndim != 4:
            raise ValueError(f"V {V.shape} and T {T.shape} must both be (P, 6, n, n)")
        check_finite(V, "V")
        check_finite(T, "T")
        self._setup(V.shape[1:], families, levels, layout, tensor, boundary)
        self.Vc = self._encode(V, self.families[0], v_budget, "v_budget")
        self.Tc = self._encode(T, self.families[1], t_budget, "t_budget")
        self.v_budget, self.t_budget = v_budget, t_budget

    # -- construction --------------------------------------------------------------------------
    def _setup(self, shape, families, levels, layout, tensor, boundary="periodic"):
        if len(families) != 3:
            raise ValueError(f"families must name three bases (V, T, L), got {families!r}")
        self.shape, self.n, _ = check_grid(tuple(shape), "cube map")
        if len(self.shape) != 3:
            raise ValueError(f"relighting works on cube maps (6, n, n), got {self.shape}")
        self.N = 6 * self.n * self.n
        self.families = tuple(canonical(f) for f in families)
        self.levels, self.layout = levels, layout
        self.boundary = check_boundary(boundary)
        if tensor is not None:
            tb = getattr(tensor, "boundary", "periodic")
            if tb != self.boundary and self.families != ("haar", "haar", "haar"):
                raise ValueError(f"tensor boundary {tb!r} differs from boundary "
                                 f"{self.boundary!r}")
            if tuple(tensor.shape) != (self.N,) * 3:
                raise ValueError(f"tensor shape {tensor.shape} does not match the cube map "
                                 f"{self.shape} (N = {self.N})")
            tfam = getattr(tensor, "families", None)
            if tfam is not None and tuple(canonical(f) for f in tfam) != self.families:
                raise ValueError(f"tensor families {tuple(tfam)} differ from {self.families}")
        self._tensor = tensor
        self.last_timing = {}

    @property
    def tensor(self):
        """The discrete binding tensor of (V, T, L) on the cube map, built (or read from the
        tensor cache) on first use; ``method="haar"`` and ``"basis"`` never need it."""
        if self._tensor is None:
            import wavetensor as wt
            self._tensor = wt.binding_tensor(self.families, shape=self.shape, layout=self.layout,
                                             levels=self.levels, mode="discrete",
                                             boundary=self.boundary)
        return self._tensor

    def _encode(self, X, family, budget, what):
        P = len(X)
        _check_budget(budget, self.N, what)
        step = max(1, _CHUNK_ELEMENTS // self.N)
        parts = []
        for s in range(0, P, step):
            c = forward(np.asarray(X[s:s + step], dtype=np.float64), family, shape=self.shape,
                        levels=self.levels, layout=self.layout, boundary=self.boundary)
            parts.append(truncate_rows(c, budget))
        if not parts:
            return sp.csr_array((0, self.N))
        return sp.csr_array(sp.vstack(parts, format="csr"))

    @classmethod
    def from_coefficients(cls, Vc, Tc, shape, families=DEFAULT_FAMILIES, v_budget=None,
                          t_budget=None, levels=None, layout="nonstandard", tensor=None,
                          boundary="periodic"):
        """Wrap already-encoded (and truncated) coefficient rows ``Vc``, ``Tc`` (P, N) in the
        bases ``families[0]`` and ``families[1]``; the budgets are recorded, not applied."""
        self = cls.__new__(cls)
        self._setup(tuple(shape), families, levels, layout, tensor, boundary)
        Vc, Tc = sp.csr_array(Vc), sp.csr_array(Tc)
        if Vc.shape != Tc.shape or Vc.shape[1] != self.N:
            raise ValueError(f"Vc {Vc.shape} and Tc {Tc.shape} must both be (P, {self.N})")
        self.Vc, self.Tc = Vc, Tc
        self.v_budget, self.t_budget = v_budget, t_budget
        return self

    def with_view_table(self, table, normals, points, lookup="smooth"):
        """This relighter's visibility with the transport of every frame taken from a
        view-dependent BRDF table (:class:`wavetensor.relight.dynamic.ViewRelighter`, whose
        ``relight`` takes the frame's camera or per-vertex views); ``Tc`` is not used.

        Parameters
        ----------
        table : wavetensor.relight.dynamic.BRDFTable
            In ``families[1]``, on this relighter's grid, boundary, levels and layout.
        normals, points : (P, 3) arrays
            Unit vertex normals and positions.
        lookup : {"smooth", "nearest", "exact"}
        """
        from wavetensor.relight.dynamic import ViewRelighter

        return ViewRelighter(self.Vc, table, normals, points, self.families, self.v_budget,
                             boundary=self.boundary, lookup=lookup, levels=self.levels,
                             layout=self.layout, tensor=self._tensor)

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
        return (f"WaveletRelighter(families={self.families}, boundary={self.boundary!r}, "
                f"n={self.n}, "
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
            c = forward(L, self.families[2], shape=self.shape, levels=self.levels,
                        layout=self.layout, boundary=self.boundary)
        else:
            c = forward(np.moveaxis(L, -1, 0), self.families[2], shape=self.shape,
                        levels=self.levels, layout=self.layout, boundary=self.boundary).T
        return truncate_global(c, budget)

    def relight(self, L, l_budget=None, method="auto"):
        """Relit radiance per vertex.

        Parameters
        ----------
        L : (6, n, n, C) or (6, n, n) array
            Lighting in the pixel domain.
        l_budget : int or None
            Lighting coefficients kept (global, shared by the channels; None: all).
        method : {"auto", "tensor", "basis", "haar", "split"}
            How M = sum_k C_ijk L_k is formed (see the module docstring). ``"auto"`` (default)
            picks the fastest measured route for the bases, as ``wavetensor relight`` does:
            ``"haar"`` for three Haar bases, ``"split"`` for Haar visibility on interval
            faces, ``"tensor"`` on periodized faces, ``"basis"`` otherwise. ``"tensor"`` through
            the binding tensor (the method), ``"basis"`` by the factored contraction
            W_V diag(L~) W_T^T (tensor-free, same numbers), ``"haar"`` by Ng et al.'s closed
            form (all three families Haar), ``"split"`` by a small dense block for the coarse
            (V, T) pairs and per-vertex pixel tables for the rest (Haar visibility; same
            numbers as ``"basis"``).

        Returns
        -------
        ndarray, shape (P, C) (or (P,) for scalar lighting)
        """
        if method == "auto":
            from wavetensor.relight._inputs import route_for

            method = route_for(self.families, "auto", self.boundary)
        if method not in METHODS:
            raise ValueError(f"method={method!r}: use 'tensor' (binding tensor), 'basis' "
                             f"(factored contraction), 'haar' (Ng et al. closed form) or "
                             f"'split' (coarse block + pixel tables, Haar visibility)")
        if method == "haar":
            self._check_haar()
        if method == "split":
            self._check_split()
        t0 = time.perf_counter()
        Lc = self.lighting_coefficients(L, l_budget)
        scalar = Lc.ndim == 1
        Lc = Lc[:, None] if scalar else Lc
        t1 = time.perf_counter()
        if method == "split":
            out = self._split_relight(Lc, t0, t1, l_budget, method)
            return out[:, 0] if scalar else out
        M = self.contract_channels(Lc, method)
        t2 = time.perf_counter()
        info = {}
        out = bilinear_channels(self._rows64("V"), self._rows64("T"), M, info=info,
                                counts=self._index_counts())
        t3 = time.perf_counter()
        self.last_timing = {"transform_s": t1 - t0, "contract_s": t2 - t1,
                            "bilinear_s": t3 - t2, "total_s": t3 - t0, "method": method,
                            "l_budget": l_budget,
                            "l_nonzeros": int(np.count_nonzero(np.any(Lc != 0, axis=1))),
                            "nnz_M": M.nnz, "scanned_per_vertex": info["scanned"],
                            "orientation": info["orientation"]}
        return out[:, 0] if scalar else out

    def _rows64(self, which):
        """int64 CSR arrays of Vc or Tc, converted once (the kernel's input format)."""
        X = self.Vc if which == "V" else self.Tc
        cache = self.__dict__.setdefault("_rows_cache", {})
        hit = cache.get(which)
        if hit is None or hit[0] is not X:
            hit = cache[which] = (X, _csr64(X))
        return hit[1]

    def _index_counts(self):
        """How many vertices keep each coefficient of V and of T (cached with the rows)."""
        cache = self.__dict__.setdefault("_rows_cache", {})
        key = ("counts", id(self._rows64("V")), id(self._rows64("T")))
        if cache.get("counts_key") != key:
            cache["counts"] = (np.bincount(self._rows64("V")[1], minlength=self.N),
                               np.bincount(self._rows64("T")[1], minlength=self.N))
            cache["counts_key"] = key
        return cache["counts"]

    def _check_haar(self):
        if self.families != ("haar", "haar", "haar") or self.layout != "nonstandard":
            raise ValueError(f"method='haar' (Ng et al.'s closed form) needs all three factors "
                             f"in Haar and the nonstandard layout, got {self.families} "
                             f"({self.layout}); use method='tensor' for mixed bases")

    def contract_channels(self, Lc, method="tensor"):
        """The contracted lighting M_c = sum_k C_ijk Lc[k, c] of every channel, as a
        :class:`ChannelMatrix`; ``method`` as in :meth:`relight` (``"split"`` gives the
        factored contraction's matrix: the same numbers, one CSR pattern)."""
        Lc = np.asarray(Lc, dtype=np.float64)
        Lc = Lc[:, None] if Lc.ndim == 1 else Lc
        if method == "tensor":
            # All channels in one expansion of the tensor when the dense per-face
            # accumulators fit the memory budget; otherwise channel by channel, splitting
            # the lighting support as needed (see contract).
            many = getattr(self.tensor, "contract_channels", None)
            if many is not None and Lc.shape[1] > 1:
                try:
                    return stack_csr(many(Lc, axis=2))
                except MemoryBudgetError:
                    pass
            return stack_csr([self.contract(Lc[:, c]) for c in range(Lc.shape[1])])
        if method in ("basis", "split"):
            return self._basis_matrix(Lc)
        if method == "haar":
            self._check_haar()
            if getattr(self, "_haar", None) is None:
                from wavetensor._haar_triple import HaarTriple
                self._haar = HaarTriple(self.shape, self.levels)
            return stack_channels(*self._haar.matrix_entries(Lc), self.N)
        raise ValueError(f"method={method!r}: use one of {', '.join(METHODS)}")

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

    def _sparse_basis(self, family):
        """Sparse (n^2, n^2) basis matrix of one face (rows: basis functions), built in row
        chunks so that no dense matrix is held for large faces."""
        cache = self.__dict__.setdefault("_basis_cache", {})
        if family not in cache:
            n, m = self.n, self.n * self.n
            step = max(1, _CHUNK_ELEMENTS // m)
            parts = []
            for s in range(0, m, step):
                e = min(m, s + step)
                eye = np.zeros((e - s, m))
                eye[np.arange(e - s), np.arange(s, e)] = 1.0
                rows = inverse(eye, family, shape=(n, n), levels=self.levels,
                               layout=self.layout, boundary=self.boundary).reshape(e - s, m)
                rows[np.abs(rows) <= _ROUNDOFF] = 0.0
                parts.append(sp.csr_array(rows))
            cache[family] = sp.csr_array(sp.vstack(parts, format="csr"))
        return cache[family]

    def _basis_products(self):
        """The pixel-lighting tensor of one face, Q[e, x] = W_V[i, x] W_T[j, x] for the pattern
        entries e = (i, j) of W_V W_T^T, as a CSR (entries, n^2) array with the pattern's
        (indptr, indices); cached (it depends on the V and T bases only).  The factored
        contraction of any lighting L~ is then ``M.data = Q @ L~`` (one sparse-dense
        product for all faces and channels)."""
        got = self.__dict__.get("_basis_q")
        if got is None:
            m = self.n * self.n
            Wv = sp.csc_array(self._sparse_basis(self.families[0]))
            Wt = sp.csc_array(self._sparse_basis(self.families[1]))
            Wv.sort_indices()
            Wt.sort_indices()
            a, b = np.diff(Wv.indptr), np.diff(Wt.indptr)         # functions per pixel
            cnt = a * b
            total = int(cnt.sum())
            base = np.concatenate([[0], np.cumsum(cnt)[:-1]])
            x = np.repeat(np.arange(m, dtype=np.int64), cnt)
            local = np.arange(total, dtype=np.int64) - base[x]
            bx = b[x]
            vi = Wv.indptr[x] + local // bx
            ti = Wt.indptr[x] + local % bx
            key = Wv.indices[vi].astype(np.int64) * m + Wt.indices[ti]
            ukey, e = np.unique(key, return_inverse=True)
            Q = sp.csr_array((Wv.data[vi] * Wt.data[ti], (e.ravel(), x)), shape=(ukey.size, m))
            rows, cols = np.divmod(ukey, m)
            ptr0 = np.zeros(m + 1, dtype=np.int64)
            np.cumsum(np.bincount(rows, minlength=m), out=ptr0[1:])
            k = ukey.size                          # the same pattern on all six faces
            indptr = np.concatenate([[0], (ptr0[1:][None, :] + k * np.arange(6)[:, None])
                                     .ravel()])
            indices = (cols[None, :] + m * np.arange(6)[:, None]).ravel()
            got = self._basis_q = (Q, indptr, indices)
        return got

    def _basis_matrix(self, Lc):
        """Factored contraction: M_c = W_V diag(L~_c) W_T^T face by face, i.e.
        M.data = Q @ L~ with the cached pixel-lighting tensor Q (:meth:`_basis_products`)."""
        m = self.n * self.n
        Q, indptr, indices = self._basis_products()
        C = Lc.shape[1]
        Lpix = inverse(Lc.T, self.families[2], shape=self.shape, levels=self.levels,
                       layout=self.layout, boundary=self.boundary).reshape(C * 6, m)
        vals = Q @ Lpix.T                                    # (entries, C * 6): [c, f]
        k = vals.shape[0]
        data = vals.reshape(k, C, 6).transpose(2, 0, 1).reshape(6 * k, C)
        return _prune(indptr, indices, np.ascontiguousarray(data), self.N)

    # -- the "split" route ------------------------------------------------------------------------
    def _check_split(self):
        J = self.n.bit_length() - 1
        if self.families[0] != "haar" or self.layout != "nonstandard" or \
                self.levels not in (None, J):
            raise ValueError(f"method='split' needs Haar visibility, the nonstandard layout "
                             f"and all levels, got {self.families} ({self.layout}, levels="
                             f"{self.levels}); use method='basis'")

    def _split_relight(self, Lc, t0, t1, l_budget, method="split"):
        """The split route (:func:`wavetensor.relight._split.split_relight`)."""
        from wavetensor.relight._split import split_relight

        C = Lc.shape[1]
        Lpix = inverse(Lc.T, self.families[2], shape=self.shape, levels=self.levels,
                       layout=self.layout, boundary=self.boundary)       # (C, 6, n, n)
        t2 = time.perf_counter()
        out, info = split_relight(self, Lpix.reshape(C, 6, self.n, self.n), method)
        t3 = time.perf_counter()
        P = out.shape[0]
        self.last_timing = {"transform_s": t1 - t0 + t2 - t1, "contract_s": info["form_s"],
                            "bilinear_s": info["pairs_s"], "total_s": t3 - t0,
                            "method": method, "l_budget": l_budget,
                            "l_nonzeros": int(np.count_nonzero(np.any(Lc != 0, axis=1))),
                            "nnz_M": info["nnz_M"],
                            "scanned_per_vertex": info["pairs"] / max(1, P),
                            "orientation": "pairs", "coarse": info["coarse"],
                            "split_level": info["split_level"],
                            "fine_transport_entries": info["fine_transport_entries"],
                            "stored_pixels_per_vertex": info["stored_pixels_per_vertex"]}
        return out


def haar_triple_product(V, T, L, shape, levels=None):
    """B_p = sum_ijk C_ijk V[p, i] T[p, j] L_k for Haar coefficient rows V, T (dense or
    sparse (P, N)) and lighting coefficients L ((N,) or (N, C)), by Ng et al.'s closed form.

    Returns (P,) or (P, C).  A convenience wrapper; :class:`WaveletRelighter`
    with ``method="haar"`` is the vectorised relighting path.

    Parameters
    ----------
    V, T : array_like or sparse, shape (P, N)
        Haar coefficient rows of visibility and transport.
    L : array_like, shape (N,) or (N, C)
        Haar coefficients of the lighting.
    shape : tuple
        The grid, e.g. ``(6, n, n)``.
    levels : int, optional
        Decomposition levels (default log2 n).

    Returns
    -------
    ndarray, shape (P,) or (P, C)
    """
    from wavetensor._haar_triple import HaarTriple

    ht = HaarTriple(shape, levels)
    L2, scalar = ht._check_lighting(L)
    M = stack_channels(*ht.matrix_entries(L2), ht.N)
    out = bilinear_channels(sp.csr_array(V), sp.csr_array(T), M)
    return out[:, 0] if scalar else out
