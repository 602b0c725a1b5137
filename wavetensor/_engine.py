"""Orchestration of the binding-coefficient engine (the C kernels do the sums).

The engine works on 1-D *branches* (see csrc/wt_binding.h): one branch per
sorted tuple of 1-D items ``(family, kind, level)``.  Sorting the tuple is the
paper's *mirroring* (C is symmetric under permuting factors), holding the
coarsest item at translation 0 is *sliding*, enumerating only overlapping
supports is the *hierarchy*, and the drop threshold is the declared pruning.
2-D and cube-map tensors are products of two 1-D branches (separability).

Interval bases (``boundary="interval"``, item families ``"db3:interval"``): a branch
key that holds an interval item is *explicit*: every entry is tabulated with all its
translations (anchor −1, one copy, nothing slides), computed as the exact sum
Σ_x Π_q W_q[t_q, x] over the sparse sampled rows of the items
(:func:`wavetensor._blocks.item_rows`).  Keys of periodic items only (Haar, which is the
same basis on the interval) still slide.  The emitters treat an explicit branch as a
sliding one whose anchor step is the whole grid.
"""
from __future__ import annotations

import itertools
import math

import numpy as np

from wavetensor._blocks import (
    blocks_1d,
    blocks_2d_nonstandard,
    is_explicit,
    item_rows,
    prototype,
    split_item_family,
    support_arc,
)
from wavetensor._connection import stencil
from wavetensor._ext import _binding_ext

__all__ = ["DEFAULT_TOL", "BranchTable", "Combos", "build_combos", "scale_bound",
           "explicit_branch", "estimate_build", "check_build_budget"]

EPS = np.finfo(np.float64).eps
DEFAULT_TOL = 64 * float(EPS)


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

    def __init__(self, n, mode, drop, lazy=False):
        self.n = int(n)
        # lazy: branch_id only registers a key; ensure() computes what a request touches.
        self.lazy = bool(lazy)
        self.pending = set()
        self.J = self.n.bit_length() - 1
        self.mode = mode
        self.drop = float(drop)
        # Continuous mode: ∫ Π_q Ψ_q of d factors carries 2^{J(d/2 - 1)} per dimension,
        # i.e. factor ** (d - 2) with factor = 2^{J/2} (one φ_{J,p} normalisation each,
        # one 2^{-J} from the change of variables).
        self.factor = 2.0 ** (self.J / 2) if mode == "continuous" else 1.0
        self.ids = {}
        self.items = []
        self.trans = []
        self.vals = []
        self.scales = []
        self.anchors = []
        self.dropped = []            # per branch: sum of squares pruned, times its copies
        self.stats = {"branches": 0, "candidates": 0, "entries": 0, "ops": 0,
                      "pruned_max": 0.0, "pruned_sumsq": 0.0}
        self._store = None

    # ------------------------------------------------------------ computing
    def branch_id(self, key):
        """Id of the branch for a sorted item tuple, computing it on first use.

        A lazy table only registers the key (an empty placeholder); :meth:`ensure`
        computes it when a request needs it.
        """
        bid = self.ids.get(key)
        if bid is None:
            if self.lazy:
                bid = self._register(key, None)
            else:
                bid = self._compute(key)
        return bid

    def branch_ids(self, keys):
        """Ids of many sorted item tuples, as :meth:`branch_id` one after the other gives them.

        The new branches among them are computed in C, the sliding ones in one call and the
        explicit (interval) ones in another (threads over branches, no Python per branch:
        most of a 1-D build was that per-branch Python); ids, stored arrays and statistics
        are the same, in the same order.
        """
        keys = list(keys)
        new = [k for k in dict.fromkeys(keys) if k not in self.ids]
        if self.lazy or self.mode != "discrete" or len(new) < 2:
            return [self.branch_id(k) for k in keys]
        explicit = [k for k in new if is_explicit(k)]
        slide = [k for k in new if not is_explicit(k)] if explicit else new
        results = dict(zip(slide, self._compute_sliding_many(slide)))
        results.update(zip(explicit, self._compute_explicit_many(explicit)))
        for k in new:
            if k in results:
                self._compute(k, precomputed=results.pop(k))
            else:
                self._compute(k)
        return [self.ids[k] for k in keys]

    def _compute_sliding_many(self, keys):
        """:meth:`_compute_sliding` of many discrete-mode keys in one C call."""
        if not keys:
            return []
        n, d = self.n, len(keys[0])
        items = list(dict.fromkeys(it for key in keys for it in key))
        index = {it: i for i, it in enumerate(items)}
        protos = np.ascontiguousarray(np.stack([prototype(f, k, l, n) for f, k, l in items]))
        arcs = [support_arc(f, k, l, n) for f, k, l in items]
        lo = np.array([a[0] for a in arcs], dtype=np.int64)
        length = np.array([a[1] for a in arcs], dtype=np.int64)
        key_items = np.array([[index[it] for it in key] for key in keys], dtype=np.int64)
        scale = np.array([[l for _, _, l in key] for key in keys], dtype=np.intc)
        anchor = np.argmax(scale, axis=1).astype(np.intc)      # first of the coarsest
        out = _binding_ext.compute_branches(protos, lo, length, key_items, scale, anchor,
                                            self.factor ** (d - 2), self.drop)
        return [(*r, scale[b], int(anchor[b])) for b, r in enumerate(out)]

    def _compute_explicit_many(self, keys):
        """Explicit (interval) branches of discrete mode in one C call
        (:func:`wavetensor._interval_slide.interval_branches`), as :meth:`_compute` takes them."""
        if not keys:
            return []
        from wavetensor._interval_slide import interval_branches

        out = interval_branches(keys, self.n, self.drop)
        return [(*r, np.array([lev for _, _, lev in key], dtype=np.intc), -1)
                for key, r in zip(keys, out)]

    def ensure(self, ids):
        """Compute every pending branch among ``ids`` (no-op for an eager table)."""
        if not self.pending:
            return
        for bid in sorted(self.pending.intersection(int(b) for b in np.unique(ids) if b >= 0)):
            self._compute(self.items[bid], bid)

    def _register(self, key, bid):
        """Placeholder for a registered but not yet computed branch."""
        d = len(key)
        scale = np.array([l for _, _, l in key], dtype=np.int32)
        bid = len(self.items)
        self.ids[key] = bid
        self.items.append(key)
        self.trans.append(np.zeros((0, d), dtype=np.int32))
        self.vals.append(np.zeros(0))
        self.scales.append(scale)
        self.anchors.append(-1 if is_explicit(key) else int(np.argmax(scale)))
        self.dropped.append(0.0)
        self.pending.add(bid)
        self._store = None
        return bid

    def slide_scales(self):
        """Per branch, the scale of its sliding step: the anchor's level, or J for an
        explicit branch (one copy)."""
        return np.array([self.J if a < 0 else int(s[a]) for s, a in zip(self.scales, self.anchors)],
                        dtype=np.int64)

    def _compute(self, key, bid=None, precomputed=None):
        n = self.n
        if precomputed is not None:
            trans, vals, computed, max_dropped, sumsq, ops, scale, anchor = precomputed
        elif is_explicit(key):
            if self.mode != "discrete":
                raise ValueError("continuous binding coefficients of interval bases are not "
                                 "available (their boundary functions have no connection "
                                 "coefficients); use mode='discrete'")
            scale = np.array([l for _, _, l in key], dtype=np.intc)
            trans, vals, computed, max_dropped, sumsq, ops = explicit_branch(key, n, self.drop)
            anchor = -1
        else:
            trans, vals, computed, max_dropped, sumsq, ops, scale, anchor = \
                self._compute_sliding(key)
        if bid is None:
            bid = len(self.items)
            self.ids[key] = bid
            self.items.append(key)
            self.trans.append(trans)
            self.vals.append(vals)
            self.scales.append(scale.astype(np.int32))
            self.anchors.append(anchor)
            self.dropped.append(0.0)
        else:                                   # fill a lazy placeholder
            self.trans[bid], self.vals[bid] = trans, vals
            self.pending.discard(bid)
        copies = 1 if anchor < 0 else n >> int(scale[anchor])
        st = self.stats
        st["branches"] += 1
        st["candidates"] += int(computed)
        st["entries"] += int(vals.size)
        st["ops"] += int(ops)
        st["pruned_max"] = max(st["pruned_max"], float(max_dropped))
        st["pruned_sumsq"] += float(sumsq) * copies
        self.dropped[bid] = float(sumsq) * copies
        self._store = None
        return bid

    def _compute_sliding(self, key):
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
            protos, scale, sup_lo, sup_len, anchor, st_off, st_w, radius,
            self.factor ** (d - 2), self.drop)
        return trans, vals, computed, max_dropped, sumsq, ops, scale, anchor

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

    def residue_index(self):
        """Per canonical position c: entries of each branch grouped by t_c mod lift.

        Holding one factor at translation t, only the branch entries with
        t_e ≡ t (mod lift) can slide onto it; this index lets the C kernel
        visit exactly those (cost in proportion to the answer).
        Returns a list of (rbase int64 (b,), rptr int64, rorder int32).
        """
        cached = getattr(self, "_residue", None)
        if cached is not None and cached[0] is self._store:
            return cached[1]
        starts, counts, scales, anchors, trans, _ = self.store()
        nb = counts.size
        d = scales.shape[1] if nb else 1
        branch_of = np.repeat(np.arange(nb), counts)
        local = np.arange(counts.sum()) - np.repeat(starts, counts)
        out = []
        slide = self.slide_scales()
        for c in range(d):
            lifts = (1 << (slide - scales[:, c])).astype(np.int64)
            rbase = np.concatenate([[0], np.cumsum(lifts + 1)[:-1]]).astype(np.int64)
            res = trans[:, c].astype(np.int64) & (lifts[branch_of] - 1) if nb else np.zeros(0, np.int64)
            slot = rbase[branch_of] + res if nb else res
            order = np.argsort(slot, kind="stable")
            total = int((lifts + 1).sum())
            hist = np.bincount(slot, minlength=total) if nb else np.zeros(0, np.int64)
            rptr = np.concatenate([[0], np.cumsum(hist)]).astype(np.int64)
            # rptr is indexed by slot; entries of slot s are order[rptr[s]:rptr[s+1]].
            out.append((rbase, rptr, np.ascontiguousarray(local[order], dtype=np.int32)))
        self._residue = (self._store, out)
        return out

    # ------------------------------------------------------------ serialization
    STAT_KEYS = ("branches", "candidates", "entries", "ops", "pruned_max", "pruned_sumsq")

    def to_arrays(self):
        """The table's whole state as a flat dict of numpy arrays (no pickling needed).

        Keys: ``n``, ``mode``, ``drop``, ``factor`` (0-d), ``families`` (the family
        names the keys use), ``keys`` (int32 (m, 3): family index, kind, level of every
        item of every branch key, in branch order), ``key_offsets`` (int64 (b + 1,)),
        ``trans`` (int32 (entries, d)), ``vals`` (float64 (entries,)), ``offsets``
        (int64 (b + 1,): branch i owns rows offsets[i]:offsets[i+1]), ``scales``
        (int32 (b, d)), ``anchors`` (int32 (b,)), ``dropped`` (float64 (b,): pruned sum
        of squares per branch, times its copies), ``stats_names``/``stats_values``.
        :meth:`from_arrays` restores an identical table.
        """
        d = len(self.items[0]) if self.items else 1
        if self.items:
            _, counts, scales, anchors, trans, vals = self.store()
        else:
            counts, anchors = np.zeros(0, np.int64), np.zeros(0, np.int32)
            scales, trans, vals = np.zeros((0, d), np.int32), np.zeros((0, d), np.int32), np.zeros(0)
        fams = sorted({f for key in self.items for f, _, _ in key})
        fidx = {f: i for i, f in enumerate(fams)}
        flat = [(fidx[f], k, lev) for key in self.items for f, k, lev in key]
        klen = np.array([len(key) for key in self.items], dtype=np.int64)
        offsets = np.concatenate([[0], np.cumsum(counts)]).astype(np.int64)
        return {
            "n": np.array(self.n, dtype=np.int64),
            "mode": np.array(self.mode),
            "drop": np.array(self.drop, dtype=np.float64),
            "factor": np.array(self.factor, dtype=np.float64),
            "families": np.array(fams, dtype=str) if fams else np.zeros(0, dtype="<U1"),
            "keys": np.array(flat, dtype=np.int32).reshape(-1, 3),
            "key_offsets": np.concatenate([[0], np.cumsum(klen)]).astype(np.int64),
            "trans": np.ascontiguousarray(trans, dtype=np.int32).reshape(-1, d),
            "vals": np.ascontiguousarray(vals, dtype=np.float64),
            "offsets": offsets,
            "scales": np.ascontiguousarray(scales, dtype=np.int32).reshape(-1, d),
            "anchors": np.asarray(anchors, dtype=np.int32),
            "dropped": np.asarray(getattr(self, "dropped", []), dtype=np.float64),
            "stats_names": np.array(self.STAT_KEYS),
            "stats_values": np.array([float(self.stats[k]) for k in self.STAT_KEYS]),
        }

    @classmethod
    def from_arrays(cls, arrays):
        """Rebuild a table from :meth:`to_arrays` output; raises ValueError if inconsistent."""
        a = arrays
        table = cls(int(a["n"]), str(a["mode"]), float(a["drop"]))
        if float(a["factor"]) != table.factor:
            raise ValueError("stored factor does not match the mode and grid")
        fams = [str(f) for f in np.atleast_1d(a["families"])]
        keys = np.asarray(a["keys"]).reshape(-1, 3)
        koff = np.asarray(a["key_offsets"], dtype=np.int64)
        offsets = np.asarray(a["offsets"], dtype=np.int64)
        trans = np.ascontiguousarray(a["trans"], dtype=np.int32)
        vals = np.ascontiguousarray(a["vals"], dtype=np.float64)
        scales = np.ascontiguousarray(a["scales"], dtype=np.int32)
        anchors = np.ascontiguousarray(a["anchors"], dtype=np.int32)
        nb = anchors.size
        if (koff.size != nb + 1 or offsets.size != nb + 1 or scales.shape[0] != nb
                or koff[0] != 0 or koff[-1] != keys.shape[0] or offsets[0] != 0
                or offsets[-1] != vals.size or trans.shape[0] != vals.size
                or np.any(np.diff(koff) < 1) or np.any(np.diff(offsets) < 0)
                or (keys.size and (keys[:, 0].min() < 0 or keys[:, 0].max() >= len(fams)))):
            raise ValueError("stored branch arrays are inconsistent")
        for b in range(nb):
            key = tuple((fams[int(f)], int(k), int(lev)) for f, k, lev in keys[koff[b]:koff[b + 1]])
            if key in table.ids or len(key) != scales.shape[1]:
                raise ValueError("stored branch keys are inconsistent")
            table.ids[key] = b
            table.items.append(key)
            table.trans.append(trans[offsets[b]:offsets[b + 1]])
            table.vals.append(vals[offsets[b]:offsets[b + 1]])
            table.scales.append(scales[b])
            table.anchors.append(int(anchors[b]))
        if "dropped" in a:
            dropped = np.asarray(a["dropped"], dtype=np.float64)
            if dropped.shape != (nb,):
                raise ValueError("stored pruning record is inconsistent")
            table.dropped = [float(v) for v in dropped]
        names = [str(s) for s in np.atleast_1d(a["stats_names"])]
        values = np.atleast_1d(a["stats_values"])
        for name, value in zip(names, values):
            if name in table.stats:
                table.stats[name] = float(value) if name.startswith("pruned") else int(value)
        if nb:
            counts = np.diff(offsets)
            table._store = (offsets[:-1].copy(), counts, scales, anchors, trans, vals)
        return table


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

    _FIELDS = ("rbranch", "rperm", "cbranch", "cperm", "rstart", "mult", "cstart", "blocks")

    def to_arrays(self):
        """The combinations as a dict of compact integer arrays (see :meth:`from_arrays`)."""
        d = self.d
        out = {"d": np.array(d, dtype=np.int64)}
        for name in self._FIELDS:
            a = np.asarray(getattr(self, name), dtype=np.int64)
            if name not in ("rbranch", "cbranch"):
                a = a.reshape(-1, d)
            if a.size and (a.min() < np.iinfo(np.int32).min or a.max() > np.iinfo(np.int32).max):
                raise OverflowError(f"combination field {name} does not fit int32")
            out[name] = a.astype(np.int32)
        return out

    @classmethod
    def from_arrays(cls, arrays, nbranches=None):
        """Rebuild combinations from :meth:`to_arrays`; ValueError if inconsistent.

        With ``nbranches``, every referenced branch id must be below it.
        """
        d = int(arrays["d"])
        combos = cls(d)
        count = None
        for name in cls._FIELDS:
            a = np.asarray(arrays[name]).astype(np.int64)
            want = (a.shape[0],) if name in ("rbranch", "cbranch") else (a.shape[0], d)
            if a.shape != want or a.ndim == 0:
                raise ValueError(f"stored combination field {name} has shape {a.shape}")
            count = a.shape[0] if count is None else count
            if a.shape[0] != count:
                raise ValueError("stored combination fields differ in length")
            setattr(combos, name, a)
        if nbranches is not None and count:
            if (combos.rbranch.min() < 0 or combos.rbranch.max() >= nbranches
                    or combos.cbranch.min() < -1 or combos.cbranch.max() >= nbranches):
                raise ValueError("stored combinations reference missing branches")
        return combos

    def arrays(self, select=None):
        if select is None:
            cached = getattr(self, "_all", None)
            if cached is not None and cached[0] == len(self.rbranch):
                return cached[1]
            out = self._arrays(np.arange(len(self.rbranch)))
            self._all = (len(self.rbranch), out)
            return out
        return self._arrays(np.asarray(select, dtype=np.int64))

    def _arrays(self, idx):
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


def _branch_ids(table, item_keys, uniq):
    """Branch ids of many sorted keys (rows of item codes into ``uniq``), asking the table once
    per distinct key and in order of first appearance, as a loop over the keys would."""
    base = len(uniq)
    code = np.zeros(item_keys.shape[0], dtype=np.int64)
    for q in range(item_keys.shape[1]):
        code = code * base + item_keys[:, q]
    distinct, first, inverse = np.unique(code, return_index=True, return_inverse=True)
    ids = np.empty(distinct.size, dtype=np.int64)
    seq = np.argsort(first, kind="stable")
    keys = [tuple(uniq[c] for c in item_keys[first[u]]) for u in seq]
    many = getattr(table, "branch_ids", None)
    ids[seq] = many(keys) if many is not None else [table.branch_id(k) for k in keys]
    return ids[inverse.ravel()]


def _canonical_many(codes):
    """Vectorised :func:`_canonical` over rows of item codes (codes sort as the items do):
    the sorted rows and each row's factor -> canonical position map."""
    order = np.argsort(codes, axis=1, kind="stable")       # stable, as sorted() is
    keys = np.take_along_axis(codes, order, axis=1)
    perm = np.empty_like(order)
    np.put_along_axis(perm, order, np.broadcast_to(np.arange(codes.shape[1]), codes.shape), axis=1)
    return keys, perm


def _build_combos_arrays(table, families, grid_kind, n, levels):
    """:func:`build_combos` for 1-D and 2-D nonstandard grids, with array operations instead
    of a Python loop per combination (4,096 of them for a 32 x 32 triple tensor): the same
    combinations in the same order, the same branches registered in the same order."""
    d = len(families)
    if grid_kind == 1:
        blocks = blocks_1d(levels, n)
        parts = [[(kind, lev) for kind, lev, _, _ in blocks]]
        starts = np.array([b[2] for b in blocks], dtype=np.int64)
    else:
        blocks = blocks_2d_nonstandard(levels, n)
        parts = [[(b.row_kind, b.level) for b in blocks], [(b.col_kind, b.level) for b in blocks]]
        starts = np.array([b.start for b in blocks], dtype=np.int64)
    nb = len(blocks)
    combo = np.indices((nb,) * d).reshape(d, -1).T            # itertools.product order
    items = sorted({(f, k, lev) for f in families for part in parts for k, lev in part})
    code_of = {it: c for c, it in enumerate(items)}
    keys, perms = [], []
    for part in parts:
        table_f = np.array([[code_of[(f, k, lev)] for k, lev in part] for f in families],
                           dtype=np.int64)
        key, perm = _canonical_many(table_f[np.arange(d), combo])
        keys.append(key)
        perms.append(perm)
    # a loop asks for the row key, then the column key, combination by combination
    ids = _branch_ids(table, np.stack(keys, axis=1).reshape(-1, d), items).reshape(-1, len(parts))
    m = combo.shape[0]
    fields = {"blocks": combo, "rbranch": ids[:, 0], "rperm": perms[0]}
    if grid_kind == 1:
        fields.update(cbranch=np.full(m, -1, dtype=np.int64), cperm=np.zeros((m, d), np.int64),
                      rstart=starts[combo], mult=np.ones((m, d), np.int64),
                      cstart=np.zeros((m, d), np.int64))
    else:
        side = np.array([b.side for b in blocks], dtype=np.int64)
        fields.update(cbranch=ids[:, 1], cperm=perms[1], rstart=np.zeros((m, d), np.int64),
                      mult=side[combo], cstart=starts[combo])
    combos = Combos(d)
    for name, a in fields.items():
        setattr(combos, name, np.ascontiguousarray(a, dtype=np.int64))
    return combos, [int(s) for s in starts]


def build_combos(table, families, grid_kind, n, levels, layout):
    """All block combinations of a tensor; computes the branches they need.

    Returns (combos, block_starts): block ids index the canonical block list of
    one face (for the standard layout, pairs of 1-D blocks, id = row * nb + col).
    """
    if grid_kind == 1 or layout != "standard":
        return _build_combos_arrays(table, families, grid_kind, n, levels)
    return _build_combos_loop(table, families, grid_kind, n, levels, layout)


def _build_combos_loop(table, families, grid_kind, n, levels, layout):
    """:func:`build_combos` one combination at a time (the standard layout; for the others the
    reference that tests/test_engine.py holds the array version to)."""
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


def explicit_branch(key, n, drop, slide=True):
    """Every entry of an explicit (interval) branch: Σ_x Π_q W_q[t_q, x].

    With ``slide`` (the default) the entries come from the C branch kernel,
    :func:`wavetensor._interval_slide.interval_branch`: the interior functions are the
    family's own and slide, the boundary functions are held fixed.  ``slide=False`` is the
    plain sum below, entry by entry over the sampled rows: the reference the tests hold the
    kernel's route to (equal to round-off).

    ``key`` is a sorted tuple of items ``(family, kind, level)``; each item's functions are
    the sparse sampled rows of :func:`wavetensor._blocks.item_rows`.  For every sample x
    all combinations of the functions nonzero at x are formed (the work is Σ_x Π_q c_q(x),
    c_q(x) the functions of item q at x: proportional to the overlapping supports), and
    their products summed per translation tuple in order of x.

    Returns ``(trans int32 (count, d), vals, candidates, max_dropped, sumsq_dropped, ops)``
    as the C branch kernel does; entries are lexicographically sorted by translation.
    """
    if slide:
        from wavetensor._interval_slide import interval_branch

        return interval_branch(key, n, drop)
    d = len(key)
    mats = [item_rows(f, k, lev, n) for f, k, lev in key]
    xs = np.arange(n, dtype=np.int64)
    val = np.ones(n)
    ts = []
    for M in mats:
        ptr = M.indptr.astype(np.int64)
        cnt = (ptr[1:] - ptr[:-1])[xs]
        src = np.repeat(np.arange(xs.size, dtype=np.int64), cnt)
        within = np.arange(src.size, dtype=np.int64) - np.repeat(np.cumsum(cnt) - cnt, cnt)
        e = ptr[xs][src] + within
        xs = xs[src]
        val = val[src] * M.data[e]
        ts = [t[src] for t in ts] + [M.indices[e].astype(np.int64)]
    ops = int(val.size) * (d - 1)
    sizes = [M.shape[1] for M in mats]
    code = ts[0].copy()
    for t, m in zip(ts[1:], sizes[1:]):
        code = code * m + t
    space = math.prod(sizes)
    if space <= max(1 << 12, 4 * code.size):
        # Small translation space: accumulate densely (no sort).
        hits = np.bincount(code, minlength=space)
        uniq = np.flatnonzero(hits)
        sums = np.bincount(code, weights=val, minlength=space)[uniq]
    else:
        uniq, inv = np.unique(code, return_inverse=True)
        sums = np.bincount(inv.ravel(), weights=val, minlength=uniq.size)
    trans = np.empty((uniq.size, d), dtype=np.int64)
    rest = uniq
    for q in range(d - 1, -1, -1):
        trans[:, q] = rest % sizes[q]
        rest = rest // sizes[q]
    keep = np.abs(sums) > drop
    gone = sums[~keep]
    max_dropped = float(np.abs(gone).max()) if gone.size else 0.0
    return (np.ascontiguousarray(trans[keep], dtype=np.int32), np.ascontiguousarray(sums[keep]),
            int(uniq.size), max_dropped, float(gone @ gone), ops)


def scale_bound(families, n, levels, mode):
    """A-priori bound S on max|C| used to make the pruning tolerance relative.

    In discrete mode |C_ijk| <= max|Ψ_i| because the rows of W have unit norm
    (Hölder); continuous entries of d factors carry 2^{J(d/2-1)} per dimension.
    """
    peak = 0.0
    for fam in set(families):
        explicit = split_item_family(fam)[1] != "periodic"
        for lev in range(0, levels + 1):
            for kind in ((0,) if lev == 0 else (0, 1)):
                if explicit:        # boundary functions differ: the largest of the block
                    vals = item_rows(fam, kind, lev, n).data
                    peak = max(peak, float(np.abs(vals).max()) if vals.size else 0.0)
                else:
                    peak = max(peak, float(np.abs(prototype(fam, kind, lev, n)).max()))
    if mode == "continuous":
        peak *= 2.0 ** ((n.bit_length() - 1) / 2 * (len(families) - 2))
    return peak


def _support_length(filter_len, level, n, radius=0):
    """Length of the periodised support of a level-``level`` function (filter length L)."""
    return min(n, (filter_len - 1) * ((1 << level) - 1) + 1 + 2 * radius)


def _key_sets(factor_items):
    """All sorted keys (multisets) with item f drawn from ``factor_items[f]``."""
    keys = {()}
    for items in factor_items:
        keys = {tuple(sorted(k + (it,))) for k in keys for it in items}
    return keys


def estimate_build(families, grid_kind, n, levels, layout, mode):
    """Memory and size estimate of building a tensor, computed without building anything.

    Counts the distinct branches exactly (sorted item tuples) and bounds each branch's
    candidate entries by the overlap walk of the C kernel with analytic support lengths
    (``(L - 1)(2^s - 1) + 1`` samples at level s), so the estimate is an upper bound on the
    entries kept (about n * levels^2 per branch set in 1-D).  Bytes include the prototypes
    (one n-vector per item), the branch arrays (trans + values, with the growth and
    concatenation copies) and the Python block-combination lists.

    Returns
    -------
    dict
        ``bytes``, ``branches``, ``entries`` (upper bound), ``combinations``, ``items``.
    """
    from wavetensor._families import get_family

    d = len(families)
    flen = {f: get_family(f).filter_length for f in set(families)}
    radius = max(flen.values()) - 1 if mode == "continuous" else 0
    kinds_1d = [(0, levels)] + [(1, lev) for lev in range(levels, 0, -1)]
    if grid_kind == 1 or layout == "standard":
        per_factor = [[(f, k, lev) for k, lev in kinds_1d] for f in families]
        sets = [per_factor]
        nblocks = len(kinds_1d)
        ncombo = nblocks ** d if grid_kind == 1 else nblocks ** (2 * d)
    else:
        rows = [(0, levels)] + [(k, lev) for lev in range(levels, 0, -1) for k in (1, 0, 1)]
        cols = [(0, levels)] + [(k, lev) for lev in range(levels, 0, -1) for k in (0, 1, 1)]
        sets = [[[(f, k, lev) for k, lev in sorted(set(rows))] for f in families],
                [[(f, k, lev) for k, lev in sorted(set(cols))] for f in families]]
        ncombo = len(rows) ** d
    keys = set()
    for per_factor in sets:
        keys |= _key_sets(per_factor)
    entries = 0
    for key in keys:
        lens = [_support_length(flen[f], lev, n, radius) for f, _, lev in key]
        scales = [lev for _, _, lev in key]
        anchor = scales.index(max(scales))      # first of the coarsest, as np.argmax (slower)
        narrow, count = lens[anchor], 1
        for q in range(d):
            if q == anchor:
                continue
            step = 1 << scales[q]
            count *= min(n // step, -(-(narrow + lens[q]) // step))
            narrow = min(narrow, lens[q])
        entries += count
    items = {it for key in keys for it in key} | {(f, k, lev) for f in set(families)
                                                 for k, lev in kinds_1d}
    nbytes = (3 * entries * (4 * d + 8) + 2 * 8 * n * len(items)
              + ncombo * (8 * (8 * d + 56) + 64 * d))
    return {"bytes": int(nbytes), "branches": len(keys), "entries": int(entries),
            "combinations": int(ncombo), "items": len(items)}


def check_build_budget(families, grid_kind, n, levels, layout, mode, lazy=False):
    """Raise MemoryBudgetError, before any work, if building would exceed the memory budget.

    Uses :func:`estimate_build` (an upper bound; well under a second even for absurd
    sizes).  ``lazy``: only the block combinations are built up front, so only they count.

    Returns
    -------
    dict
        The estimate.
    """
    from wavetensor._config import MemoryBudgetError, get_memory_budget

    est = estimate_build(families, grid_kind, n, levels, layout, mode)
    need = est["combinations"] * (8 * (8 * len(families) + 56) + 64 * len(families)) \
        if lazy else est["bytes"]
    budget = get_memory_budget()
    if need > budget:
        raise MemoryBudgetError(
            f"building this tensor needs about {need / 2**30:.1f} GiB ({est['branches']} "
            f"branches, up to {est['entries']} branch entries, {est['combinations']} block "
            f"combinations), above the memory budget of {budget / 2**30:.2f} GiB; use a "
            f"smaller grid or fewer levels, or raise the budget with "
            f"wavetensor.set_memory_budget / WAVETENSOR_MEMORY_BUDGET")
    return est
