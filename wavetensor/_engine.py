"""Orchestration of the binding-coefficient engine (the C kernels do the sums).

The engine works on 1-D *branches* (see csrc/wt_binding.h): one branch per
sorted tuple of 1-D items ``(family, kind, level)``.  Sorting the tuple is the
paper's *mirroring* (C is symmetric under permuting factors), holding the
coarsest item at translation 0 is *sliding*, enumerating only overlapping
supports is the *hierarchy*, and the drop threshold is the declared pruning.
2-D and cube-map tensors are products of two 1-D branches (separability).
"""
from __future__ import annotations

import itertools

import numpy as np

from wavetensor import _binding_ext
from wavetensor._blocks import blocks_1d, blocks_2d_nonstandard, prototype, support_arc
from wavetensor._connection import stencil

__all__ = ["DEFAULT_TOL", "BranchTable", "Combos", "build_combos", "scale_bound"]

EPS = np.finfo(np.float64).eps
DEFAULT_TOL = 64 * EPS


class BranchTable:
    """Lazily computed 1-D branches on an n-grid, in one mode, with one drop threshold.

    Parameters
    ----------
    n : int
        1-D grid size (a power of two).
    mode : {"discrete", "continuous"}
    drop : float
        Absolute threshold: branch entries with ``|value| <= drop`` are pruned.
    """

    def __init__(self, n, mode, drop):
        self.n = int(n)
        self.J = self.n.bit_length() - 1
        self.mode = mode
        self.drop = float(drop)
        self.factor = 2.0 ** (self.J / 2) if mode == "continuous" else 1.0
        self.ids = {}
        self.items = []
        self.trans = []
        self.vals = []
        self.scales = []
        self.anchors = []
        self.stats = {"branches": 0, "candidates": 0, "entries": 0, "ops": 0,
                      "pruned_max": 0.0, "pruned_sumsq": 0.0}
        self._store = None

    # ------------------------------------------------------------ computing
    def branch_id(self, key):
        """Id of the branch for a sorted item tuple, computing it on first use."""
        bid = self.ids.get(key)
        if bid is None:
            bid = self._compute(key)
        return bid

    def _compute(self, key):
        n, d = self.n, len(key)
        protos = np.ascontiguousarray(np.stack([prototype(f, k, l, n) for f, k, l in key]))
        scale = np.array([l for _, _, l in key], dtype=np.intc)
        arcs = [support_arc(f, k, l, n) for f, k, l in key]
        sup_lo = np.array([a[0] for a in arcs], dtype=np.int64)
        sup_len = np.array([a[1] for a in arcs], dtype=np.int64)
        anchor = int(np.argmax(scale))          # first of the coarsest
        if self.mode == "continuous":
            st_off, st_w, radius = stencil(tuple(f for f, _, _ in key))
        else:
            st_off, st_w, radius = np.zeros((1, d - 1), dtype=np.int64), np.ones(1), 0
        trans, vals, computed, max_dropped, sumsq, ops = _binding_ext.compute_branch(
            protos, scale, sup_lo, sup_len, anchor, st_off, st_w, radius, self.factor, self.drop)
        bid = len(self.items)
        self.ids[key] = bid
        self.items.append(key)
        self.trans.append(trans)
        self.vals.append(vals)
        self.scales.append(scale.astype(np.int32))
        self.anchors.append(anchor)
        copies = n >> int(scale[anchor])
        st = self.stats
        st["branches"] += 1
        st["candidates"] += int(computed)
        st["entries"] += int(vals.size)
        st["ops"] += int(ops)
        st["pruned_max"] = max(st["pruned_max"], float(max_dropped))
        st["pruned_sumsq"] += float(sumsq) * copies
        self._store = None
        return bid

    def store(self):
        """Concatenated arrays for the C emitter (cached until a branch is added)."""
        if self._store is None:
            counts = np.array([v.size for v in self.vals], dtype=np.int64)
            starts = np.concatenate([[0], np.cumsum(counts)[:-1]]).astype(np.int64)
            d = len(self.items[0]) if self.items else 1
            trans = (np.concatenate(self.trans) if self.trans else np.zeros((0, d), np.int32))
            vals = np.concatenate(self.vals) if self.vals else np.zeros(0)
            self._store = (starts, counts,
                           np.ascontiguousarray(np.stack(self.scales)).astype(np.int32),
                           np.array(self.anchors, dtype=np.int32),
                           np.ascontiguousarray(trans, dtype=np.int32),
                           np.ascontiguousarray(vals))
        return self._store


def _canonical(items):
    """Sorted key and factor -> canonical position map."""
    order = sorted(range(len(items)), key=lambda f: items[f])
    key = tuple(items[f] for f in order)
    perm = [0] * len(items)
    for pos, f in enumerate(order):
        perm[f] = pos
    return key, perm


class Combos:
    """Block combinations of a tensor, each a (row branch, column branch) pair."""

    def __init__(self, d):
        self.d = d
        self.rbranch, self.rperm, self.cbranch, self.cperm = [], [], [], []
        self.rstart, self.mult, self.cstart = [], [], []
        self.blocks = []          # per combo: tuple of block ids per factor

    def add(self, blocks, rb, rp, cb, cp, rstart, mult, cstart):
        self.blocks.append(blocks)
        self.rbranch.append(rb)
        self.rperm.append(rp)
        self.cbranch.append(cb)
        self.cperm.append(cp)
        self.rstart.append(rstart)
        self.mult.append(mult)
        self.cstart.append(cstart)

    def arrays(self, select=None):
        idx = np.arange(len(self.rbranch)) if select is None else np.asarray(select, dtype=np.int64)
        d = self.d

        def take(lst, dtype, shape2=False):
            a = np.asarray(lst, dtype=dtype)
            if a.size == 0:
                a = a.reshape((0, d) if shape2 else (0,))
            return np.ascontiguousarray(a[idx])
        return (take(self.rbranch, np.int64), take(self.rperm, np.int32, True),
                take(self.cbranch, np.int64), take(self.cperm, np.int32, True),
                take(self.rstart, np.int64, True), take(self.mult, np.int64, True),
                take(self.cstart, np.int64, True))


def build_combos(table, families, grid_kind, n, levels, layout):
    """All block combinations of a tensor; computes the branches they need.

    Returns (combos, block_starts): block ids index the canonical block list of
    one face (for the standard layout, pairs of 1-D blocks, id = row * nb + col).
    """
    d = len(families)
    combos = Combos(d)
    if grid_kind == 1:
        blocks = blocks_1d(levels, n)
        starts = [b[2] for b in blocks]
        for combo in itertools.product(range(len(blocks)), repeat=d):
            items = [(families[f], blocks[b][0], blocks[b][1]) for f, b in enumerate(combo)]
            key, perm = _canonical(items)
            rb = table.branch_id(key)
            combos.add(combo, rb, perm, -1, [0] * d, [blocks[b][2] for b in combo], [1] * d, [0] * d)
        return combos, starts
    if layout == "standard":
        blocks = blocks_1d(levels, n)
        nb = len(blocks)
        starts = [b[2] for b in blocks]     # 1-D starts; block id = row block * nb + col block
        cache = {}

        def branch_for(combo):
            if combo not in cache:
                items = [(families[f], blocks[b][0], blocks[b][1]) for f, b in enumerate(combo)]
                key, perm = _canonical(items)
                cache[combo] = (table.branch_id(key), perm)
            return cache[combo]
        for rows in itertools.product(range(nb), repeat=d):
            rb, rp = branch_for(rows)
            for cols in itertools.product(range(nb), repeat=d):
                cb, cp = branch_for(cols)
                combos.add(tuple(r * nb + c for r, c in zip(rows, cols)), rb, rp, cb, cp,
                           [blocks[b][2] for b in rows], [n] * d, [blocks[b][2] for b in cols])
        return combos, starts
    blocks = blocks_2d_nonstandard(levels, n)
    starts = [b.start for b in blocks]
    for combo in itertools.product(range(len(blocks)), repeat=d):
        bl = [blocks[b] for b in combo]
        rkey, rp = _canonical([(families[f], b.row_kind, b.level) for f, b in enumerate(bl)])
        ckey, cp = _canonical([(families[f], b.col_kind, b.level) for f, b in enumerate(bl)])
        combos.add(combo, table.branch_id(rkey), rp, table.branch_id(ckey), cp,
                   [0] * d, [b.side for b in bl], [b.start for b in bl])
    return combos, starts


def scale_bound(families, n, levels, mode):
    """A-priori bound S on max|C| used to make the pruning tolerance relative.

    In discrete mode |C_ijk| <= max|Ψ_i| because the rows of W have unit norm
    (Hölder); continuous entries carry the factor 2^{J/2} per dimension.
    """
    peak = 0.0
    for fam in set(families):
        for lev in range(0, levels + 1):
            for kind in ((0,) if lev == 0 else (0, 1)):
                peak = max(peak, float(np.abs(prototype(fam, kind, lev, n)).max()))
    if mode == "continuous":
        peak *= 2.0 ** ((n.bit_length() - 1) / 2)
    return peak
