"""Interval branches by the C branch kernel: interior functions slide, boundary ones are held.

An interval item's functions away from the boundary are translates of the periodic family's
function (by ``t * 2**level + delta`` samples: the interval basis places its interior on a
grid offset by ``delta`` from the periodic prototype's).  The entries of an explicit
(interval) branch are split by which factors hold a boundary function:

* none: the entries of a *sliding* branch over the shifted prototypes, computed once at
  translation 0 and slid over the anchor's interior translations;
* a set S of factors: for every choice of one boundary function per factor in S, a branch
  whose S factors are those fixed vectors (one translation each) and whose other factors are
  the shifted prototypes at every translation, the interior ones kept.

Every part is computed by the same C kernel (``wt_branch_compute_many``, threads over the
branches), instead of the sum Σ_x Π_q W_q[t_q, x] in numpy over every sample
(:func:`wavetensor._engine.explicit_branch` with ``slide=False``, the reference).  Each
entry belongs to exactly one part (its factors' boundary set S and their functions), so the
union is the branch; ``wt_held_assemble`` (csrc/wt_held.c) slides, filters, prunes at
``drop`` and sorts it, so that the statistics count exactly the entries the tensor omits
(docs/interval.md, "How").

A function counts as interior when every sample equals the translate's to within
``INTERIOR_ULPS`` units in the last place of the prototype's largest sample: the interval
construction computes its interior rows in its own order, so most agree bit for bit and the
rest to a few ulps.  An entry therefore equals the plain sum to round-off
(≲ support × INTERIOR_ULPS × eps · max|W|³); the tests hold every entry to 1e-15 relative.
"""
from __future__ import annotations

from functools import lru_cache

import numpy as np

from wavetensor._blocks import item_rows, prototype, split_item_family, support_arc, vector_arc
from wavetensor._ext import _binding_ext

__all__ = ["INTERIOR_ULPS", "interior_translates", "boundary_functions", "interval_branch",
           "interval_branches"]

INTERIOR_ULPS = 16
_EPS = np.finfo(np.float64).eps


@lru_cache(maxsize=1024)
def interior_translates(spec: str, kind: int, level: int, n: int):
    """Which functions of a 1-D item are translates of the periodic family's prototype.

    Returns
    -------
    proto : ndarray (n,)
        The shifted prototype: function t of the item is ``np.roll(proto, t << level)`` for
        every interior t (read-only).
    arc : (int, int)
        Its support arc (start, length).
    interior : ndarray of bool (n >> level,)
        The interior translations; all True for a periodic item (Haar on the interval).
    """
    family, boundary = split_item_family(spec)
    p = prototype(family, kind, level, n)
    start, length = support_arc(family, kind, level, n)
    m = n >> level
    if boundary == "periodic":
        return p, (start, length), np.ones(m, dtype=bool)
    cols = item_rows(spec, kind, level, n).tocsc()
    cols.sort_indices()
    # The offset from the middle function (interior whenever any is): its first sample
    # against the prototype's, both without wrap-around.
    mid = m // 2
    rows = cols.indices[cols.indptr[mid]:cols.indptr[mid + 1]]
    if rows.size == 0:
        return p, (start, length), np.zeros(m, dtype=bool)
    delta = int((int(rows[0]) - start - (mid << level)) % n)
    proto = np.roll(p, delta)
    proto.setflags(write=False)
    tol = INTERIOR_ULPS * _EPS * float(np.abs(p).max())
    dense = cols.toarray()                                   # (n, m): column t = function t
    x = np.arange(n)[:, None]
    interior = np.zeros(m, dtype=bool)
    step = max(1, (1 << 20) // n)                            # columns per chunk (~8 MB)
    for t0 in range(0, m, step):
        t = np.arange(t0, min(m, t0 + step))
        expect = proto[(x - (t[None, :] << level)) % n]
        interior[t] = np.abs(dense[:, t] - expect).max(axis=0) <= tol
    interior.setflags(write=False)
    return proto, ((start + delta) % n, length), interior


@lru_cache(maxsize=1024)
def boundary_functions(spec: str, kind: int, level: int, n: int):
    """The item's functions that are not interior: ``(translations int64 (k,), samples (k, n),
    arc starts (k,), arc lengths (k,))``, read-only."""
    interior = interior_translates(spec, kind, level, n)[2]
    ts = np.flatnonzero(~interior).astype(np.int64)
    vecs = np.ascontiguousarray(item_rows(spec, kind, level, n)[:, ts].toarray().T)
    arcs = [vector_arc(v) for v in vecs]
    out = (ts, vecs, np.array([a[0] for a in arcs], dtype=np.int64),
           np.array([a[1] for a in arcs], dtype=np.int64))
    for a in out:
        a.setflags(write=False)
    return out


def interval_branch(key, n, drop):
    """One explicit branch: :func:`interval_branches` of ``[key]``."""
    return interval_branches([key], n, drop)[0]


def _segments(arrays):
    """Concatenation of 1-D arrays and each one's offset in it."""
    offsets = np.zeros(len(arrays) + 1, dtype=np.int64)
    np.cumsum([a.size for a in arrays], out=offsets[1:])
    return (np.concatenate(arrays) if arrays else np.zeros(0)), offsets


def _mixed_radix(dims, count):
    """Row r of the rows ``0 .. count[k] - 1`` of group k: each group's digits of r in its
    own radices ``dims[k]`` (groups, columns), last digit fastest."""
    total = int(count.sum())
    group = np.repeat(np.arange(count.size), count)
    r = np.arange(total, dtype=np.int64) - np.repeat(np.cumsum(count) - count, count)
    digits = np.empty((total, dims.shape[1]), dtype=np.int64)
    for c in range(dims.shape[1] - 1, -1, -1):
        radix = dims[group, c]
        digits[:, c] = r % radix
        r //= radix
    return group, digits


def interval_branches(keys, n, drop):
    """Every entry of many explicit (interval) branches, in one call of the C kernel.

    Per key: a sliding branch over the shifted prototypes (no factor held), and for every
    nonempty set S of factors and every choice of one boundary function per factor in S, a
    branch holding those (module docstring).  The kernel computes all of them with nothing
    pruned; ``held_assemble`` slides the sliding ones over their anchor's interior
    translations, leaves out every entry with an unheld factor that is not interior (another
    part has it), prunes the rest at ``drop`` and sorts each key's entries.

    Returns
    -------
    list of tuple
        Per key ``(trans int32 (count, d), vals, candidates, max_dropped, sumsq_dropped,
        ops)``, lexicographically sorted, as :func:`wavetensor._engine.explicit_branch`.
    """
    keys = list(keys)
    nk, d = len(keys), len(keys[0])
    J = n.bit_length() - 1
    # Kernel rows: per distinct item its shifted prototype, then its boundary functions.
    items = list(dict.fromkeys(it for key in keys for it in key))
    index = {it: i for i, it in enumerate(items)}
    rows, lo, length, fixed, row_item = [], [], [], [], []
    first, nbound, masks, inner = [], [], [], []
    for i, it in enumerate(items):
        proto, arc, interior = interior_translates(*it, n)
        ts, vecs, blo, blen = boundary_functions(*it, n)
        first.append(len(rows))
        nbound.append(ts.size)
        rows.append(proto)
        rows.extend(vecs)
        lo.extend([arc[0], *blo.tolist()])
        length.extend([arc[1], *blen.tolist()])
        fixed.extend([-1, *ts.tolist()])
        row_item.extend([i] * (1 + ts.size))
        masks.append(interior)
        inner.append(np.flatnonzero(interior).astype(np.int64))
    first, nbound = np.array(first, dtype=np.int64), np.array(nbound, dtype=np.int64)
    mask_all, mask_off = _segments([m.astype(np.uint8) for m in masks])
    inner_all, inner_off = _segments(inner)
    fixed, row_item = np.array(fixed, dtype=np.int64), np.array(row_item, dtype=np.int64)
    key_item = np.array([[index[it] for it in key] for key in keys], dtype=np.int64)
    key_level = np.array([[lev for _, _, lev in key] for key in keys], dtype=np.intc)
    has_inner = np.array([m.any() for m in masks], dtype=bool)[key_item]     # (nk, d)
    # The kernel's parts, pattern by pattern (held set S as a bit mask), all keys at once.
    b_rows, b_scale, b_owner, b_held = [], [], [], []
    nb_key = nbound[key_item]                                                # (nk, d)
    for subset in range(1 << d):
        held = np.array([subset >> q & 1 for q in range(d)], dtype=bool)
        ok = np.all(nb_key[:, held] > 0, axis=1) & np.all(has_inner[:, ~held], axis=1)
        dims = np.where(held[None, :], nb_key, 1)[ok]
        owner, digits = _mixed_radix(dims, dims.prod(axis=1))
        owner = np.flatnonzero(ok)[owner]
        b_rows.append(first[key_item[owner]] + np.where(held[None, :], 1 + digits, 0))
        b_scale.append(np.where(held[None, :], J, key_level[owner]).astype(np.intc))
        b_owner.append(owner)
        b_held.append(np.full(owner.size, subset, dtype=np.int64))
    b_owner = np.concatenate(b_owner)
    if b_owner.size == 0:
        return [(np.zeros((0, d), dtype=np.int32), np.zeros(0), 0, 0.0, 0.0, 0)] * nk
    by_key = np.argsort(b_owner, kind="stable")             # a key's parts contiguous
    b_owner = b_owner[by_key]
    b_rows = np.ascontiguousarray(np.concatenate(b_rows)[by_key])
    b_scale = np.ascontiguousarray(np.concatenate(b_scale)[by_key])
    b_held = np.ascontiguousarray(np.concatenate(b_held)[by_key])
    b_anchor = np.argmax(b_scale, axis=1).astype(np.intc)             # first of the coarsest
    counts, trans, vals, ops = _binding_ext.compute_branches_flat(
        np.ascontiguousarray(np.stack(rows)), np.array(lo, dtype=np.int64),
        np.array(length, dtype=np.int64), b_rows, b_scale, b_anchor, 1.0, 0.0)
    start = np.zeros(counts.size + 1, dtype=np.int64)
    np.cumsum(counts, out=start[1:])
    b_item = np.ascontiguousarray(row_item[b_rows])
    a_item = b_item[np.arange(b_item.shape[0]), b_anchor]
    copies = np.where(b_held == 0, inner_off[a_item + 1] - inner_off[a_item], 1)
    key_part = np.searchsorted(b_owner, np.arange(nk + 1)).astype(np.int64)
    key_room = np.zeros(nk + 1, dtype=np.int64)
    np.cumsum(np.bincount(b_owner, weights=counts * copies, minlength=nk).astype(np.int64),
              out=key_room[1:])
    t, v, kept, cand, worst, sumsq = _binding_ext.held_assemble(
        d, n, start, trans, vals, b_held, b_anchor.astype(np.int32),
        b_scale.astype(np.int32), np.ascontiguousarray(fixed[b_rows]), b_item, mask_all,
        mask_off, inner_all, inner_off, float(drop), key_part, key_room)
    kops = np.bincount(b_owner, weights=ops, minlength=nk)
    return [(t[a:a + c], v[a:a + c], int(cand[k]), float(worst[k]), float(sumsq[k]),
             int(kops[k])) for k, (a, c) in enumerate(zip(key_room[:-1], kept))]
