"""BindingTensor: the factored binding-coefficient tensor and its on-demand views."""
from __future__ import annotations

import math
import os
from collections import OrderedDict
from functools import lru_cache

import numpy as np
import scipy.sparse as sp

from wavetensor import _cache
from wavetensor._blocks import item_family
from wavetensor._config import MemoryBudgetError, get_memory_budget
from wavetensor._engine import (
    DEFAULT_TOL,
    BranchTable,
    build_combos,
    check_build_budget,
    scale_bound,
)
from wavetensor._ext import _binding_ext
from wavetensor._families import canonical, get_family
from wavetensor._interval import check_boundary
from wavetensor._transforms import _run_checked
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
    grid, layout, levels, mode, tol, boundary
        The parameters the tensor was built with.
    stats : dict
        Work counters: branches, unique branch entries, candidates evaluated,
        multiply-adds, combinations, pruning error.
    cache_info : dict or None
        How :func:`binding_tensor` used the tensor cache (status, path, …).
    from_memory : bool
        True when :func:`binding_tensor` reused a tensor this process had already looked
        up (an in-process LRU, checked against the cache files), instead of reading it.
    """

    cache_info = None
    #: True when :func:`binding_tensor` reused a tensor this process had already looked up.
    from_memory = False

    def __init__(self, families, grid, layout, levels, mode, tol, table, combos, block_starts,
                 boundary="periodic"):
        self.families = tuple(families)
        self.boundary = boundary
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
                f"levels={self.levels}, mode={self.mode!r}, boundary={self.boundary!r}, "
                f"nnz={self.nnz})")

    def _ensure(self, combos):
        """Compute the pending (lazy) branches that these combination arrays use."""
        if self._table.pending:
            self._table.ensure(np.concatenate([combos[0], combos[2]]))

    def _store_args(self):
        return self._table.store()

    def _emit(self, select=None, sort=True):
        t = self._table
        d = self.order
        if select is not None and len(select) == 0:
            return np.zeros((d, 0), dtype=np.int64), np.zeros(0)
        combos = self._combos.arrays(select)
        self._ensure(combos)
        face_logN = int(self._face_size).bit_length() - 1
        budget = get_memory_budget()
        per_entry = 8 * d + 40
        limit = max(0, budget // per_entry // self._faces)
        try:
            if sort and select is None:
                # the whole face: refuse before the per-index tables are built (they are
                # sized by the face, not by the budget)
                if self.nnz > limit * self._faces:
                    raise MemoryError
                if self._runs_apply():
                    # in order by construction, every face at once: nothing left to do here
                    return _binding_ext.emit_runs(d, t.J, face_logN, *self._store_args(), *combos,
                                                  *self._run_blocks(), self._faces, limit,
                                                  self.nnz // self._faces)
                coords, data = self._emit_sorted_first(face_logN, combos, limit)
            else:
                coords, data = _binding_ext.emit(d, t.J, face_logN, sort, *self._store_args(),
                                                 *combos, limit)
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

    def _runs_apply(self):
        """Whether wt_emit_runs builds the whole sorted COO: orders 2 and 3, and layouts whose
        blocks are contiguous index ranges (1-D, 2-D nonstandard; not the standard layout)."""
        return self.order in (2, 3) and (len(self.grid) == 1 or self.layout == "nonstandard")

    def _run_blocks(self):
        """(bfirst, bptr, bcombo) for wt_emit_runs: each block's first face-local index, and
        the combinations by block of the first factor, in increasing block of the last."""
        blocks = np.asarray(self._combos.blocks, dtype=np.int64).reshape(-1, self.order)
        order = np.lexsort((blocks[:, -1], blocks[:, 0]))
        nb = self._block_starts.size
        bptr = np.searchsorted(blocks[order, 0], np.arange(nb + 1)).astype(np.int64)
        bfirst = np.append(self._block_starts, self._face_size).astype(np.int64)
        return bfirst, bptr, order.astype(np.int64)

    def _emit_sorted_first(self, face_logN, combos, limit):
        """The whole face's sorted COO, one first index at a time (csrc/wt_sort.c).

        Each first index's entries are expanded from the residue index, sorted in cache and
        written once at their final place (docs/engine.md, "Reconstruction on demand").
        """
        t = self._table
        F = self._face_size
        pair_combo, _, counts = self._pairs(0, np.arange(F, dtype=np.int64))
        pptr = np.zeros(F + 1, dtype=np.int64)
        np.cumsum(counts, out=pptr[1:])
        return _binding_ext.emit_sorted_first(self.order, t.J, face_logN, *self._store_args(),
                                              *combos, t.residue_index(), pptr, pair_combo, limit)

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
                self._ensure(self._combos.arrays())
                self._nnz = self._faces * _binding_ext.count_entries(
                    self.order, t.J, *self._store_args(), *self._combos.arrays())
        return self._nnz

    def summary(self, seconds=None) -> dict:
        """What the tensor is and what building it cost, as plain JSON-ready values.

        Parameters
        ----------
        seconds : float, optional
            Build time to record.

        Returns
        -------
        dict
            Families, grid, layout, levels, mode, size, nonzeros, branch counts, multiply-adds
            and what the cache did (``wavetensor build --json`` prints this).
        """
        st = self.stats
        info = self.cache_info or {}
        return {
            "families": list(self.families), "shape": list(self.grid), "layout": self.layout,
            "boundary": self.boundary, "levels": self.levels, "mode": self.mode,
            "tol": self.tol, "order": self.order,
            "size": self.shape[0], "nnz": int(self.nnz), "branches": int(st["branches"]),
            "entries": int(st["entries"]), "candidates": int(st["candidates"]),
            "ops": int(st["ops"]), "combinations": int(st["combinations"]),
            "pruned_max": st["pruned_max"], "seconds": seconds,
            "cache": {"status": info.get("status"), "path": info.get("path"),
                      "location": info.get("location"), "computed": info.get("computed", 0),
                      "problems": list(info.get("problems", []))},
        }

    @property
    def stats(self) -> dict:
        """Work counters (see docs/engine.md).

        For a lazy tensor with branches still pending, ``nnz`` and
        ``pruned_frobenius`` are None (they would force every branch) and
        ``branches_pending`` says how much of the tensor was never needed.
        """
        t = self._table
        st = dict(t.stats)
        st["pruned_frobenius_1d"] = math.sqrt(st.pop("pruned_sumsq"))
        st["branches_registered"] = len(t.items)
        st["branches_pending"] = len(t.pending)
        st["combinations"] = len(self._combos.rbranch)
        if t.pending:
            st["pruned_frobenius"] = None
            st["nnz"] = None
        else:
            st["pruned_frobenius"] = self._pruned_frobenius()
            st["nnz"] = self.nnz
        st["drop_threshold"] = t.drop
        return st

    def _pruned_frobenius(self):
        """Frobenius norm of everything pruning removed from this tensor (all faces).

        A branch's drops appear once per combination that uses it; in 2-D an
        entry is a row value times a column value, so the removed mass is
        dropped_r * (kept_c + dropped_c) + kept_r * dropped_c.
        """
        t = self._table
        dropped = getattr(t, "dropped", None)
        if dropped is None or len(dropped) != len(t.vals):
            return None
        dropped = np.asarray(dropped)
        kept = np.array([float(v @ v) * (t.n >> int(s)) for v, s
                         in zip(t.vals, t.slide_scales())])
        rb = np.asarray(self._combos.rbranch, dtype=np.int64)
        cb = np.asarray(self._combos.cbranch, dtype=np.int64)
        if rb.size == 0:
            return 0.0
        if np.all(cb < 0):
            total = dropped[rb].sum()
        else:
            dr, kr, dc, kc = dropped[rb], kept[rb], dropped[cb], kept[cb]
            total = (dr * (kc + dc) + kr * dc).sum()
        return math.sqrt(self._faces * total)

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

    def _block_ids(self, local):
        """Block id (within one face) of each face-local index; also the block count."""
        starts = self._block_starts
        local = np.asarray(local, dtype=np.int64)
        if len(self.grid) >= 2 and self.layout == "standard":
            # Blocks are (row block, column block) pairs of the 1-D canonical blocks.
            n = self.grid[-1]
            rows = np.searchsorted(starts, local // n, side="right") - 1
            cols = np.searchsorted(starts, local % n, side="right") - 1
            return rows * len(starts) + cols, len(starts) ** 2
        return np.searchsorted(starts, local, side="right") - 1, len(starts)

    def _blocks_touching(self, axis, indices):
        """Combination ids whose block on `axis` contains any of the (face-local) indices."""
        ids, nblocks = self._block_ids(np.unique(np.asarray(indices) % self._face_size))
        hit = np.zeros(nblocks, dtype=bool)
        hit[ids] = True
        blocks = np.asarray(self._combos.blocks, dtype=np.int64)
        return np.flatnonzero(hit[blocks[:, axis]])

    def _combos_by_block(self, axis):
        """For `axis`: combination ids sorted by their block there, and each block's range."""
        cache = self.__dict__.setdefault("_by_block", {})
        if axis not in cache:
            blocks = np.asarray(self._combos.blocks, dtype=np.int64)[:, axis]
            order = np.argsort(blocks, kind="stable")
            _, nblocks = self._block_ids(np.zeros(1, dtype=np.int64))
            bounds = np.searchsorted(blocks[order], np.arange(nblocks + 1))
            cache[axis] = (order, bounds)
        return cache[axis]

    def _pairs(self, axis, local):
        """(combination, index) pairs for face-local indices on `axis`, with the count per
        index; computes any pending (lazy) branch the pairs use."""
        order, bounds = self._combos_by_block(axis)
        ids, _ = self._block_ids(local)
        counts = bounds[ids + 1] - bounds[ids]
        pair_index = np.repeat(np.asarray(local, dtype=np.int64), counts)
        pair_combo = np.concatenate([order[bounds[b]:bounds[b + 1]] for b in ids]) \
            if ids.size else np.zeros(0, dtype=np.int64)
        t = self._table
        if t.pending:
            allc = self._combos.arrays()
            t.ensure(np.concatenate([allc[0][pair_combo], allc[2][pair_combo]]))
        return (np.ascontiguousarray(pair_combo, dtype=np.int64),
                np.ascontiguousarray(pair_index, dtype=np.int64), counts)

    def contract_channels(self, vectors, axis=-1):
        """Σ_k C_ijk v_kc for several vectors at once (order 3): a list of csr_arrays.

        ``vectors`` is (N, C), e.g. the colour channels of a lighting.  Every branch
        entry is expanded once and summed into dense per-face accumulators for all
        channels (no per-entry storage or sorting), so this costs about one
        :meth:`contract`.  Refused with MemoryBudgetError when the accumulators (C
        dense face x face arrays) would exceed the memory budget.
        """
        if self.order != 3:
            raise ValueError("contract_channels needs an order-3 tensor; use contract")
        axis = self._check_axis(axis)
        vec = np.asarray(vectors, dtype=np.float64)
        N = self.shape[0]
        if vec.ndim != 2 or vec.shape[0] != N:
            raise ValueError(f"vectors must have shape ({N}, C), got {vec.shape}")
        check_finite(vec, "vectors")
        F, C = self._face_size, vec.shape[1]
        need = 8 * C * F * F
        if need > get_memory_budget():
            raise MemoryBudgetError(
                f"contract_channels needs {need / 2**30:.2f} GiB of dense accumulators, above "
                f"the memory budget; use contract(vector, axis) per channel")
        t = self._table
        face_logN = int(F).bit_length() - 1
        rows = np.flatnonzero(np.any(vec != 0, axis=1))
        blocks = [[] for _ in range(C)]
        for face in range(self._faces):
            sel = rows[(rows // F) == face]
            dense = np.zeros((C, F, F))
            if sel.size:
                pair_combo, pair_index, counts = self._pairs(axis, sel % F)
                weights = np.ascontiguousarray(np.repeat(vec[sel], counts, axis=0))
                _binding_ext.contract_dense(
                    3, t.J, face_logN, axis, *self._store_args(), *self._combos.arrays(),
                    t.residue_index(), pair_combo, pair_index, weights, dense)
            for c in range(C):
                blocks[c].append(sp.csr_array(dense[c]))
        return [sp.csr_array(sp.block_diag(b, format="csr")) if self._faces > 1 else b[0]
                for b in blocks]

    def _fixed(self, axis, indices, weights, sort=False):
        """COO (coords of all axes, data) of Σ over the given indices on `axis`, weighted.

        Only the branch entries whose slide puts `axis` at a requested index are
        expanded (csrc/wt_binding.c: wt_emit_fixed), so the cost follows the
        size of the answer, not of the tensor.
        """
        indices = np.asarray(indices, dtype=np.int64)
        weights = np.asarray(weights, dtype=np.float64)
        d, t = self.order, self._table
        face_logN = int(self._face_size).bit_length() - 1
        mask = np.uint64((1 << face_logN) - 1)
        faces = indices // self._face_size
        coords_all, data_all = [], []
        for face in np.unique(faces):
            sel = faces == face
            pair_combo, pair_index, counts = self._pairs(axis, indices[sel] % self._face_size)
            pair_weight = np.repeat(weights[sel], counts)
            budget = get_memory_budget()
            per_entry = 8 * d + 40          # keys + values + decoded coords + sparse assembly
            try:
                keys, data = _binding_ext.emit_fixed(
                    d, t.J, face_logN, axis, *self._store_args(), *self._combos.arrays(),
                    t.residue_index(), np.ascontiguousarray(pair_combo, dtype=np.int64),
                    np.ascontiguousarray(pair_index, dtype=np.int64),
                    np.ascontiguousarray(pair_weight), budget // per_entry)
            except MemoryError as exc:
                raise MemoryBudgetError(
                    f"this slice/contraction expands more than {budget // per_entry} entries "
                    f"({budget / 2**30:.2f} GiB memory budget); contract with fewer nonzeros at "
                    f"a time (split the vector), or raise the budget with "
                    f"wavetensor.set_memory_budget / WAVETENSOR_MEMORY_BUDGET") from exc
            if sort:                     # face-local keys sort lexicographically
                order = np.argsort(keys)
                keys, data = keys[order], data[order]
            coords = np.empty((d, keys.size), dtype=np.int64)
            for f in range(d):
                coords[f] = ((keys >> np.uint64(face_logN * (d - 1 - f))) & mask).astype(np.int64)
            coords += face * self._face_size
            coords_all.append(coords)
            data_all.append(data)
        if not coords_all:
            return np.zeros((d, 0), dtype=np.int64), np.zeros(0)
        return np.concatenate(coords_all, axis=1), np.concatenate(data_all)

    def _check_index(self, index):
        if isinstance(index, bool) or not isinstance(index, (int, np.integer)):
            raise TypeError(f"index must be an integer, got {index!r}")
        if not 0 <= index < self.shape[0]:
            raise IndexError(f"index = {index} is out of range 0..{self.shape[0] - 1}")
        return int(index)

    def slice(self, axis, index):
        """The tensor with one index fixed: a scipy.sparse.csr_array for order 3.

        Order 2 gives a dense vector; order 4 a 3-D scipy.sparse.coo_array.
        """
        axis = self._check_axis(axis)
        index = self._check_index(index)
        coords, data = self._fixed(axis, [index], [1.0])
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

    def block(self, ranges):
        """COO entries inside a box of indices: ``(coords, data)``, lexicographically sorted.

        Parameters
        ----------
        ranges : sequence
            One entry per axis: ``None`` (the whole axis), a ``(start, stop)`` pair, a
            ``range`` with step 1 or a ``slice``.

        Returns
        -------
        coords : ndarray, int64 (order, nnz)
        data : ndarray, float64 (nnz,)

        Notes
        -----
        The narrowest restricted axis is held fixed at each of its indices and only the
        entries with those indices are expanded (as :meth:`slice` does, so a one-row block
        costs about one slice); the other ranges are then applied.  A block whose
        expansion would exceed the memory budget is refused with a message naming that
        block.  With every axis whole, this is the whole tensor (:attr:`coords`).
        """
        if len(ranges) != self.order:
            raise ValueError(f"ranges has {len(ranges)} entries for an order-{self.order} tensor")
        N = self.shape[0]
        bounds = []
        for axis, r in enumerate(ranges):
            if r is None:
                lo, hi = 0, N
            elif isinstance(r, slice):
                if r.step not in (None, 1):
                    raise ValueError(f"ranges[{axis}] = {r!r}: only step 1 is supported")
                lo, hi, _ = r.indices(N)
            elif isinstance(r, range):
                if r.step != 1:
                    raise ValueError(f"ranges[{axis}] = {r!r}: only step 1 is supported")
                lo, hi = max(r.start, 0), min(r.stop, N)
            else:
                lo, hi = (int(v) for v in r)
                if not 0 <= lo <= hi <= N:
                    raise ValueError(f"ranges[{axis}] = {r!r} is not within 0..{N}")
            bounds.append((lo, max(lo, hi)))
        empty = (np.zeros((self.order, 0), dtype=np.int64), np.zeros(0))
        if any(lo == hi for lo, hi in bounds):
            return empty
        restricted = [a for a, b in enumerate(bounds) if b != (0, N)]
        if self._coo is not None or not restricted:
            if self._coo is None:
                try:
                    self._materialise()
                except MemoryBudgetError as exc:
                    raise MemoryBudgetError(
                        f"the block {self._describe(bounds)} is the whole tensor: "
                        f"{exc}") from None
            coords, data = self._coo
            mask = np.ones(data.size, dtype=bool)
            for axis in restricted:
                lo, hi = bounds[axis]
                mask &= (coords[axis] >= lo) & (coords[axis] < hi)
            return coords[:, mask], data[mask]
        axis = min(restricted, key=lambda a: bounds[a][1] - bounds[a][0])
        lo, hi = bounds[axis]
        idx = np.arange(lo, hi, dtype=np.int64)
        try:
            coords, data = self._fixed(axis, idx, np.ones(idx.size), sort=True)
        except MemoryBudgetError:
            budget = get_memory_budget()
            raise MemoryBudgetError(
                f"the block {self._describe(bounds)} needs every entry with index {lo}..{hi - 1} "
                f"on axis {axis} expanded, more than the memory budget of "
                f"{budget / 2**30:.2f} GiB allows; ask for a narrower range on one axis "
                f"(a one-index range costs one T.slice), split the block, or raise the budget "
                f"with wavetensor.set_memory_budget / WAVETENSOR_MEMORY_BUDGET") from None
        others = [a for a in restricted if a != axis]
        if others:
            mask = np.ones(data.size, dtype=bool)
            for a in others:
                blo, bhi = bounds[a]
                mask &= (coords[a] >= blo) & (coords[a] < bhi)
            coords, data = coords[:, mask], data[mask]
        return coords, data

    def _describe(self, bounds):
        N = self.shape[0]
        return "[" + ", ".join(":" if b == (0, N) else f"{b[0]}:{b[1]}" for b in bounds) + "]"

    def _haar_closed_form(self):
        """The Ng et al. closed form for this tensor (and its scale), or None."""
        if (self.order != 3 or len(self.grid) < 2 or self.layout != "nonstandard"
                or any(f != "haar" for f in self.families)):
            return None
        n = self.grid[-1]
        # Every closed-form entry has |C| >= 1/n (discrete) and S <= 1, so the engine prunes
        # none of them unless tol is huge; then the engine's own pruned tensor is used.
        if self.tol >= 0.25 / n:
            return None
        scale = float(n) if self.mode == "continuous" else 1.0
        return _haar_triple(self.grid, self.levels), scale

    def contract(self, vector, axis=-1):
        """Σ_k C_{…k…} v_k over one axis.

        Parameters
        ----------
        vector : array_like or scipy sparse
            Dense 1-D array (N,) or a scipy sparse vector/matrix with N entries.
        axis : int
            The axis summed over.

        Returns
        -------
        scipy.sparse.csr_array or ndarray or scipy.sparse.coo_array
            A csr_array (N, N) for order 3, a dense vector for order 2 and a 3-D
            coo_array for order 4.

        Notes
        -----
        Nothing of the tensor is materialised.  Only the entries whose index on ``axis``
        is a nonzero of ``vector`` are expanded, so a sparse vector costs in proportion to
        its support.  For order 3, when that expansion would be larger than dense
        accumulators for the answer, the entries are summed straight into those
        (:meth:`contract_channels`), never listed.  Haar³ tensors of 2-D grids and cube
        maps (nonstandard layout) contract through Ng et al.'s closed form
        (``wavetensor/_haar_triple.py``).
        """
        axis = self._check_axis(axis)
        N = self.shape[0]
        vec = _as_vector(vector, N, f"vector has {{size}} entries; axis {axis} has length {N}")
        check_finite(vec, "vector")
        support = np.flatnonzero(vec)
        rest = [a for a in range(self.order) if a != axis]
        if support.size == 0:
            return self._assemble(np.zeros((len(rest), 0), dtype=np.int64), np.zeros(0))
        haar = self._haar_closed_form()
        if haar is not None:
            H, scale = haar
            M = H.contract(vec)
            if scale != 1.0:
                M = M * scale
            return sp.csr_array(M)
        if self.order == 3 and self._dense_pays(support.size):
            return self.contract_channels(vec[:, None], axis)[0]
        coords, data = self._fixed(axis, support, vec[support])
        return self._assemble(coords[rest], data)

    def _dense_pays(self, nsupport):
        """Order 3: whether dense per-face accumulators beat listing the expanded entries."""
        F = self._face_size
        dense = 8 * F * F
        if dense > get_memory_budget() or self._table.pending:
            # (a lazy tensor with pending branches: counting its entries would compute
            # every branch, so it lists the entries of the branches the support touches)
            return False
        expected = self.nnz * nsupport / self.shape[0]        # entries on the support
        return expected * (8 * self.order + 40) > 4 * dense * self._faces

    def _product(self, axis, vecs):
        """Σ C Π_f vecs[f][i_f], expanding only the entries whose index on `axis` is in the
        support of vecs[axis] (csrc/wt_binding.c: wt_product_fixed); nothing is stored."""
        t, F = self._table, self._face_size
        face_logN = int(F).bit_length() - 1
        va = vecs[axis]
        support = np.flatnonzero(va)
        total = 0.0
        for face in np.unique(support // F):
            lo = face * F
            local = np.ascontiguousarray(np.stack([v[lo:lo + F] for v in vecs]))
            if any(not local[f].any() for f in range(self.order)):
                continue
            sel = support[(support >= lo) & (support < lo + F)]
            pair_combo, pair_index, counts = self._pairs(axis, sel - lo)
            weights = np.ascontiguousarray(np.repeat(va[sel], counts))
            total += _binding_ext.product_fixed(
                self.order, t.J, face_logN, axis, *self._store_args(), *self._combos.arrays(),
                t.residue_index(), pair_combo, pair_index, weights, local)
        return float(total)


@lru_cache(maxsize=8)
def _haar_triple(grid, levels):
    from wavetensor._haar_triple import HaarTriple

    return HaarTriple(grid, levels=levels)


def _as_vector(v, N, message):
    """A float64 (N,) copy-free view of a dense or scipy sparse vector; ValueError if the
    size differs (``message`` may use ``{size}``)."""
    if sp.issparse(v):
        v = v.toarray()
    v = np.asarray(v, dtype=np.float64).ravel()
    if v.size != N:
        raise ValueError(message.format(size=v.size))
    return v


def _check_families(families):
    if isinstance(families, str):
        raise TypeError("families must be a sequence such as ('haar', 'db3', 'db3'), not a string")
    fams = tuple(canonical(f) for f in families)
    if not 2 <= len(fams) <= 4:
        raise ValueError(f"families has {len(fams)} entries; products of order 2, 3 or 4 are supported")
    return fams


def binding_tensor(families, shape, layout="nonstandard", levels=None, mode="discrete",
                   tol=DEFAULT_TOL, cache=True, cache_dir=None, lazy=False, progress=None,
                   boundary="periodic", databases=None):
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
        Pixel-exact sums (docs/design.md §2.2) or exact integrals of the continuous
        periodized wavelets via connection coefficients (docs/design.md §2.3).
    tol : float
        Pruning tolerance: 1-D branch entries with ``|c| <= tol * S`` are
        dropped, S = ``scale_bound(...)`` an a-priori upper bound on max|C|
        (1 in discrete mode), so an entry of a 1-D tensor above ``tol * S``
        (of a 2-D one above ``tol * S**2``) is never dropped
        (docs/engine.md, "The pruning bound").  The error this introduces is
        reported in ``T.stats``.
    cache : bool
        Look the tensor's branches up in the tensor cache (user directory, then the
        shipped database) and store them there after a build (docs/design.md §5); ``False``
        computes in memory only.  ``T.cache_info`` says what happened.  Tensors already
        looked up in this process are reused from memory (a small LRU) while their cache
        files are unchanged; ``T.from_memory`` says so.
    cache_dir : str or path-like, optional
        User cache directory (default ``$WAVETENSOR_CACHE`` or the platform's cache).
    lazy : bool
        Register the branches without computing them; slices, contractions and
        blocks then compute only the branches they touch (``T.stats`` reports
        ``branches`` computed of ``branches_registered``).  Lazy tensors bypass
        the cache.
    progress : callable, optional
        ``progress(done, total)`` is called as branches are computed (for a progress bar).
    boundary : {"periodic", "interval"}
        Basis of every factor on each axis / face (docs/design.md §2.1): periodized, or the
        boundary-adapted interval wavelets of ``docs/interval.md``.  The tensor is
        the same discrete sum Σ_x W_a W_b W_c, exact; branches holding an interval
        function are tabulated explicitly (nothing slides), Haar-only branches slide as
        in the periodic case (Haar is the same basis).  ``mode="continuous"`` is refused
        for interval bases.
    databases : sequence of path-like, optional
        Read-only tensor databases searched (in order, each checked against its
        ``manifest.json``) after the user cache and before ``$WAVETENSOR_DATABASES`` and
        the shipped database.

    Returns
    -------
    BindingTensor
        The tensor in factored form; ``T.cache_info`` says whether it was a cache hit.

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
    boundary = check_boundary(boundary)
    specs = tuple(item_family(f, boundary) for f in fams)
    if mode == "continuous" and specs != fams:
        raise ValueError("mode='continuous' is not available with boundary='interval': the "
                         "exact integrals need connection coefficients of every scaling "
                         "function, and the boundary functions have no two-scale relation "
                         "with the family's filter; use mode='discrete' (exact on the pixel "
                         "grid), or boundary='periodic'")
    memo_key = None
    if cache and not lazy:
        dbs = None if databases is None else tuple(str(d) for d in databases)
        memo_key = (fams, grid, layout, levels, mode, tol, boundary, dbs,
                    str(_cache._user_dir(cache_dir)))
        found = _MEMO.get(memo_key)
        if found is not None:
            return found
    if lazy:
        # Branches are computed only when a request touches them, so there is no
        # complete entry to store: lazy tensors bypass the cache.
        check_build_budget(fams, len(grid) if len(grid) < 3 else 2, n, levels, layout, mode,
                           lazy=True)
        table = BranchTable(n, mode, tol * scale_bound(specs, n, levels, mode), lazy=True)
        combos, starts = build_combos(table, specs, len(grid) if len(grid) < 3 else 2, n, levels,
                                      layout)
        info = {"status": "lazy", "path": None, "location": None, "computed": 0, "problems": []}
    else:
        table, combos, starts, info = _cache.build_table(fams, grid, n, levels, layout, mode, tol,
                                                         cache=cache, cache_dir=cache_dir,
                                                         progress=progress, boundary=boundary,
                                                         databases=databases)
    T = BindingTensor(fams, grid, layout, levels, mode, tol, table, combos, starts,
                      boundary=boundary)
    T.cache_info = info
    if memo_key is not None:
        _MEMO.put(memo_key, T, fams, grid, layout, levels, mode, tol, cache_dir)
    return T


class _Memo:
    """In-process LRU of the tensors :func:`binding_tensor` looked up through the cache.

    Keyed like the cache entry (and the user directory).  An entry is reused only while
    the files it was found among are unchanged (same size, mtime and inode of the user
    and shipped files), so a cleared, rewritten or corrupted file is looked up again
    through the cache with its usual reporting.  A reuse costs two ``os.stat`` calls.
    """

    def __init__(self, maxsize=8):
        self.maxsize = maxsize
        self._items = OrderedDict()

    @staticmethod
    def _signature(paths):
        sig = []
        for path in paths:
            try:
                st = os.stat(path)
            except OSError:
                sig.append(None)
            else:
                sig.append((st.st_size, st.st_mtime_ns, st.st_ino))
        return tuple(sig)

    def get(self, key):
        item = self._items.get(key)
        if item is None:
            return None
        T, paths, sig = item
        if self._signature(paths) != sig:
            del self._items[key]
            return None
        self._items.move_to_end(key)
        out = BindingTensor(T.families, T.grid, T.layout, T.levels, T.mode, T.tol, T._table,
                            T._combos, T._block_starts, boundary=T.boundary)
        out._nnz = T._nnz
        info = dict(T.cache_info)
        info.update(status="hit", computed=0, problems=[])
        out.cache_info = info
        out.from_memory = True
        return out

    def put(self, key, T, fams, grid, layout, levels, mode, tol, cache_dir):
        info = T.cache_info or {}
        if info.get("status") not in ("hit", "miss", "updated") or T._table.pending:
            return
        # the file the tensor was found as (an interval entry has its own name)
        params = _cache.entry_params(fams, grid, layout, levels, mode, tol, boundary=T.boundary)
        name = _cache.entry_name(params)
        paths = [_cache._user_dir(cache_dir) / name]
        ship = _cache.shipped_dir()
        if ship is not None:
            paths.append(ship / name)
        self._items[key] = (T, paths, self._signature(paths))
        self._items.move_to_end(key)
        while len(self._items) > self.maxsize:
            self._items.popitem(last=False)

    def clear(self):
        self._items.clear()


_MEMO = _Memo()


def product_integral(factors, families, shape, layout="nonstandard", levels=None,
                     mode="discrete", boundary="periodic"):
    """Σ C_{i…} F_i G_j H_k … for coefficient vectors in their own bases.

    Parameters
    ----------
    factors : sequence of array_like or scipy sparse
        One coefficient vector (N,) per factor, each in its family's canonical order;
        dense arrays or scipy sparse vectors/matrices with N entries.
    families : sequence of str
        One family per factor (2, 3 or 4).
    shape : int or tuple
        The grid, ``(n,)``, ``(n, n)`` or ``(6, n, n)``.
    layout : {"nonstandard", "standard"}
        2-D basis (ignored in 1-D).
    levels : int, optional
        Decomposition levels (default log2 n).
    mode : {"discrete", "continuous"}
        Pixel-exact sums or exact integrals (see :func:`binding_tensor`).
    boundary : {"periodic", "interval"}
        Basis of the coefficients (as in :func:`forward`); ``"interval"`` needs
        ``mode="discrete"`` unless every family is Haar.

    Returns
    -------
    float
        The product integral.

    Notes
    -----
    No tensor is built or materialised.  In discrete mode the sum is the identity
    Σ C F G H = Σ_x f g h (docs/design.md §2.2) with f = ``inverse(F)`` etc., so it costs the
    inverse transforms and one pixel sum.  In continuous mode Haar-only products are
    the discrete sum times n^{(d-2)/2} per grid dimension; other mixes use the cached
    tensor (looked up once per process) and expand only the entries whose index is a
    nonzero of the sparsest factor, summing them on the fly: the cost falls with that
    factor's nonzeros.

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
    grid, n, J = check_grid(shape)
    levels = check_levels(levels, J)
    layout = check_layout(layout)
    if mode not in MODES:
        raise ValueError(f"mode = {mode!r} is unknown; use 'discrete' or 'continuous'")
    boundary = check_boundary(boundary)
    N = math.prod(grid)
    vecs = []
    for i, v in enumerate(factors):
        v = _as_vector(v, N, f"factor {i} has {{size}} coefficients; shape {grid} needs {N}")
        check_finite(v, f"factors[{i}]")
        vecs.append(v)
    haar_only = all(f == "haar" for f in fams)
    if mode == "discrete" or haar_only:
        if any(not v.any() for v in vecs):
            return 0.0
        prod = None
        for v, f in zip(vecs, fams):
            # everything was checked above: the inverse transform without inverse()'s checks
            # (they were most of the cost of a small product integral, issue 24)
            x = _run_checked(v, get_family(f), grid, n, levels, layout, True, boundary)
            prod = x if prod is None else np.multiply(prod, x, out=prod)
        total = float(prod.sum())
        if mode == "continuous":
            # continuous Haar = discrete x 2^{J/2} per dimension and extra factor (docs/design.md §2.3)
            total *= 2.0 ** (J / 2 * (len(fams) - 2) * (1 if len(grid) == 1 else 2))
        return total
    if boundary != "periodic":
        raise ValueError("mode='continuous' is not available with boundary='interval' "
                         "(the boundary functions have no connection coefficients); use "
                         "mode='discrete', exact on the pixel grid")
    nnz = [np.count_nonzero(v) for v in vecs]
    if min(nnz) == 0:
        return 0.0
    T = binding_tensor(fams, grid, layout=layout, levels=levels, mode=mode)
    return T._product(int(np.argmin(nnz)), vecs)
