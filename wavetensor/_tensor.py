"""BindingTensor: the factored binding-coefficient tensor and its on-demand views."""
from __future__ import annotations

import math

import numpy as np
import scipy.sparse as sp

from wavetensor import _binding_ext
from wavetensor._config import MemoryBudgetError, get_memory_budget
from wavetensor._engine import DEFAULT_TOL, BranchTable, build_combos, scale_bound
from wavetensor._families import canonical
from wavetensor._validation import check_finite, check_grid, check_layout, check_levels

__all__ = ["BindingTensor", "binding_tensor", "product_integral"]

MODES = ("discrete", "continuous")


class BindingTensor:
    """Sparse n-product binding coefficients C_{i_1…i_d} = Σ_x Π_f Ψ^{(f)}_{i_f}(x).

    Held in factored form (1-D branches plus block combinations); the sorted
    COO arrays, slices and contractions are reconstructed on demand.  Build
    with :func:`binding_tensor`.

    Attributes
    ----------
    order : int
        Number of factors d.
    shape : tuple of int
        ``(N,) * d`` with N the number of basis functions of the grid.
    families : tuple of str
        Canonical family of each factor.
    grid, layout, levels, mode, tol
        The parameters the tensor was built with.
    stats : dict
        Work counters: branches, unique branch entries, candidates evaluated,
        multiply-adds, combinations, pruning error.
    """

    def __init__(self, families, grid, layout, levels, mode, tol, table, combos, block_starts):
        self.families = tuple(families)
        self.grid = tuple(grid)
        self.layout = layout
        self.levels = levels
        self.mode = mode
        self.tol = tol
        self.order = len(families)
        self._faces = 6 if len(grid) == 3 else 1
        self._face_size = math.prod(grid[1:]) if self._faces == 6 else math.prod(grid)
        self.shape = (self._faces * self._face_size,) * self.order
        self._table = table
        self._combos = combos
        self._block_starts = np.asarray(block_starts, dtype=np.int64)
        self._coo = None
        self._nnz = None

    # ------------------------------------------------------------ bookkeeping
    def __repr__(self):
        fam = ", ".join(self.families)
        return (f"BindingTensor(families=({fam}), grid={self.grid}, layout={self.layout!r}, "
                f"levels={self.levels}, mode={self.mode!r}, nnz={self.nnz})")

    def _store_args(self):
        return self._table.store()

    def _emit(self, select=None, sort=True):
        t = self._table
        d = self.order
        combos = self._combos.arrays(select)
        face_logN = int(self._face_size).bit_length() - 1
        budget = get_memory_budget()
        per_entry = 8 * d + 40
        limit = max(0, budget // per_entry // self._faces)
        try:
            coords, data = _binding_ext.emit(d, t.J, face_logN, sort, *self._store_args(), *combos,
                                             limit)
        except MemoryError as exc:
            raise MemoryBudgetError(self._budget_message(budget)) from exc
        if not sort:
            keys = coords
            mask = np.uint64((1 << face_logN) - 1)
            coords = np.empty((d, keys.size), dtype=np.int64)
            for f in range(d):
                coords[f] = (keys >> np.uint64(face_logN * (d - 1 - f))) & mask
        if self._faces > 1:
            coords = np.concatenate([coords + f * self._face_size for f in range(6)], axis=1)
            data = np.tile(data, 6)
        return coords, data

    def _budget_message(self, budget):
        return (f"materialising this tensor needs about {self.nnz * (8 * self.order + 40) / 2**30:.2f} "
                f"GiB ({self.nnz} nonzeros), above the memory budget of {budget / 2**30:.2f} GiB; "
                f"use T.slice(axis, index) or T.contract(vector, axis), or raise the budget with "
                f"wavetensor.set_memory_budget / WAVETENSOR_MEMORY_BUDGET")

    @property
    def nnz(self) -> int:
        """Number of stored nonzeros (computed from the factored form; nothing materialised)."""
        if self._nnz is None:
            if self._coo is not None:
                self._nnz = int(self._coo[1].size)
            else:
                t = self._table
                self._nnz = self._faces * _binding_ext.count_entries(
                    self.order, t.J, *self._store_args(), *self._combos.arrays())
        return self._nnz

    @property
    def stats(self) -> dict:
        st = dict(self._table.stats)
        st["pruned_frobenius_1d"] = math.sqrt(st.pop("pruned_sumsq"))
        st["combinations"] = len(self._combos.rbranch)
        st["nnz"] = self.nnz
        st["drop_threshold"] = self._table.drop
        return st

    # ------------------------------------------------------------ full tensor
    def _materialise(self):
        if self._coo is None:
            self._coo = self._emit()
            self._coo[0].setflags(write=False)
            self._coo[1].setflags(write=False)
        return self._coo

    @property
    def coords(self) -> np.ndarray:
        """int64 array (order, nnz), unique and lexicographically sorted."""
        return self._materialise()[0]

    @property
    def data(self) -> np.ndarray:
        """float64 array (nnz,) aligned with :attr:`coords`."""
        return self._materialise()[1]

    def todense(self) -> np.ndarray:
        """Dense ndarray of shape :attr:`shape`; refused above the memory budget."""
        need = 8 * math.prod(self.shape)
        budget = get_memory_budget()
        if need > budget:
            raise MemoryBudgetError(
                f"a dense {'x'.join(map(str, self.shape))} tensor needs {need / 2**30:.2f} GiB, "
                f"above the memory budget of {budget / 2**30:.2f} GiB; use T.coords/T.data, "
                f"T.slice(axis, index) or T.contract(vector, axis)")
        out = np.zeros(self.shape)
        out[tuple(self.coords)] = self.data
        return out

    # ------------------------------------------------------------ partial views
    def _check_axis(self, axis):
        if isinstance(axis, bool) or not isinstance(axis, (int, np.integer)):
            raise TypeError(f"axis must be an integer, got {axis!r}")
        if not -self.order <= axis < self.order:
            raise ValueError(f"axis = {axis} is out of range for an order-{self.order} tensor")
        return int(axis) % self.order

    def _blocks_touching(self, axis, indices):
        """Combination ids whose block on `axis` contains any of the (face-local) indices."""
        local = np.unique(np.asarray(indices) % self._face_size)
        starts = self._block_starts
        if len(self.grid) >= 2 and self.layout == "standard":
            # Blocks are (row block, column block) pairs of the 1-D canonical blocks.
            n = self.grid[-1]
            rows = np.searchsorted(starts, local // n, side="right") - 1
            cols = np.searchsorted(starts, local % n, side="right") - 1
            ids = rows * len(starts) + cols
            hit = np.zeros(len(starts) ** 2, dtype=bool)
        else:
            ids = np.searchsorted(starts, local, side="right") - 1
            hit = np.zeros(len(starts), dtype=bool)
        hit[ids] = True
        blocks = np.asarray(self._combos.blocks, dtype=np.int64)
        return np.flatnonzero(hit[blocks[:, axis]])

    def _check_index(self, index):
        if isinstance(index, bool) or not isinstance(index, (int, np.integer)):
            raise TypeError(f"index must be an integer, got {index!r}")
        if not 0 <= index < self.shape[0]:
            raise IndexError(f"index = {index} is out of range 0..{self.shape[0] - 1}")
        return int(index)

    def _partial(self, axis, indices):
        """COO entries whose coordinate on `axis` lies in `indices` (computed lazily)."""
        if self._coo is not None:
            coords, data = self._coo
        else:
            coords, data = self._emit(self._blocks_touching(axis, indices), sort=False)
        mask = np.isin(coords[axis], indices)
        return coords[:, mask], data[mask]

    def slice(self, axis, index):
        """The tensor with one index fixed: a scipy.sparse.csr_array for order 3.

        Order 2 gives a dense vector; order 4 a 3-D scipy.sparse.coo_array.
        """
        axis = self._check_axis(axis)
        index = self._check_index(index)
        coords, data = self._partial(axis, [index])
        rest = [a for a in range(self.order) if a != axis]
        return self._assemble(coords[rest], data)

    def _assemble(self, coords, data):
        N = self.shape[0]
        if coords.shape[0] == 1:
            out = np.zeros(N)
            np.add.at(out, coords[0], data)
            return out
        if coords.shape[0] == 2:
            return sp.coo_array((data, (coords[0], coords[1])), shape=(N, N)).tocsr()
        return sp.coo_array((data, tuple(coords)), shape=(N,) * coords.shape[0])

    def contract(self, vector, axis=-1):
        """Σ_k C_{…k…} v_k over one axis.

        ``vector`` may be a dense 1-D array or a scipy sparse vector.  Only the
        blocks that the nonzeros of ``vector`` touch are reconstructed.
        Returns a csr_array for order 3, a dense vector for order 2 and a 3-D
        coo_array for order 4.
        """
        axis = self._check_axis(axis)
        N = self.shape[0]
        if sp.issparse(vector):
            vec = np.asarray(vector.toarray()).ravel()
        else:
            vec = np.asarray(vector, dtype=np.float64).ravel()
        if vec.size != N:
            raise ValueError(f"vector has {vec.size} entries; axis {axis} has length {N}")
        check_finite(vec, "vector")
        support = np.flatnonzero(vec)
        rest = [a for a in range(self.order) if a != axis]
        if support.size == 0:
            return self._assemble(np.zeros((len(rest), 0), dtype=np.int64), np.zeros(0))
        if self._coo is not None:
            coords, data = self._coo
        else:
            coords, data = self._emit(self._blocks_touching(axis, support), sort=False)
        weights = vec[coords[axis]]
        keep = weights != 0
        return self._assemble(coords[rest][:, keep], data[keep] * weights[keep])


def _check_families(families):
    if isinstance(families, str):
        raise TypeError("families must be a sequence such as ('haar', 'db3', 'db3'), not a string")
    fams = tuple(canonical(f) for f in families)
    if not 2 <= len(fams) <= 4:
        raise ValueError(f"families has {len(fams)} entries; products of order 2, 3 or 4 are supported")
    return fams


def binding_tensor(families, shape, layout="nonstandard", levels=None, mode="discrete",
                   tol=DEFAULT_TOL):
    """Binding coefficients C_{ijk} for a mix of orthogonal wavelet families.

    Parameters
    ----------
    families : sequence of str
        One family per factor (2, 3 or 4 factors), e.g. ``("haar", "db3", "db3")``.
    shape : int or tuple
        Grid ``(n,)``, ``(n, n)`` or cube map ``(6, n, n)``.
    layout : {"nonstandard", "standard"}
        2-D basis (ignored in 1-D).
    levels : int, optional
        Decomposition levels (default log2 n).
    mode : {"discrete", "continuous"}
        Pixel-exact sums (SPEC §2.2) or exact integrals of the continuous
        periodized wavelets via connection coefficients (SPEC §2.3).
    tol : float
        Relative pruning tolerance: 1-D branch entries with
        ``|C| <= tol * S`` are dropped, S an a-priori bound on max|C|.  The
        error this introduces is reported in ``T.stats``.

    Examples
    --------
    >>> import numpy as np, wavetensor as wt
    >>> T = wt.binding_tensor(("haar", "db2", "db2"), shape=(8,))
    >>> W = [wt.basis_matrix(f, 8) for f in ("haar", "db2", "db2")]
    >>> dense = np.einsum("ix,jx,kx->ijk", *W)
    >>> bool(np.allclose(T.todense(), dense, atol=1e-13))
    True
    """
    fams = _check_families(families)
    grid, n, J = check_grid(shape)
    levels = check_levels(levels, J)
    layout = check_layout(layout)
    if mode not in MODES:
        raise ValueError(f"mode = {mode!r} is unknown; use 'discrete' or 'continuous'")
    tol = float(tol)
    if not (tol >= 0 and math.isfinite(tol)):
        raise ValueError(f"tol = {tol} must be a finite number >= 0")
    drop = tol * scale_bound(fams, n, levels, mode)
    table = BranchTable(n, mode, drop)
    combos, starts = build_combos(table, fams, len(grid) if len(grid) < 3 else 2, n,
                                         levels, layout)
    return BindingTensor(fams, grid, layout, levels, mode, tol, table, combos, starts)


def product_integral(factors, families, shape, layout="nonstandard", levels=None,
                     mode="discrete"):
    """Σ C_{i…} F_i G_j H_k … for coefficient vectors in their own bases.

    Examples
    --------
    >>> import numpy as np, wavetensor as wt
    >>> rng = np.random.default_rng(0)
    >>> f, g, h = rng.standard_normal((3, 16))
    >>> fam = ("haar", "db3", "db2")
    >>> F, G, H = (wt.forward(x, a) for x, a in zip((f, g, h), fam))
    >>> bool(np.isclose(wt.product_integral([F, G, H], fam, shape=(16,)), np.sum(f * g * h)))
    True
    """
    fams = _check_families(families)
    if len(factors) != len(fams):
        raise ValueError(f"{len(factors)} factors given for {len(fams)} families")
    T = binding_tensor(fams, shape, layout=layout, levels=levels, mode=mode)
    vecs = []
    for i, v in enumerate(factors):
        v = np.asarray(v, dtype=np.float64).ravel()
        if v.size != T.shape[0]:
            raise ValueError(f"factor {i} has {v.size} coefficients; shape {T.grid} needs {T.shape[0]}")
        check_finite(v, f"factors[{i}]")
        vecs.append(v)
    prod = T.data.copy()
    for axis, v in enumerate(vecs):
        prod *= v[T.coords[axis]]
    return float(prod.sum())
