"""Cython bindings of the binding-coefficient kernels (csrc/wt_binding.c, wt_sort.c).

wavetensor._engine prepares every array (types, contiguity, shapes) before
calling; these functions release the GIL around the C work.
"""
cimport cython
import numpy as np
from libc.stdint cimport int32_t, int64_t, uint8_t, uint64_t
from libc.string cimport memcpy
from cpython.mem cimport PyMem_Malloc, PyMem_Free
from wavetensor._ext cimport _ckernels as ck
from wavetensor._ext._status cimport check_status


@cython.boundscheck(False)
def compute_branch(const double[:, ::1] protos, const int[::1] scale, const int64_t[::1] sup_lo,
                   const int64_t[::1] sup_len, int anchor, const int64_t[:, ::1] st_off,
                   const double[::1] st_w, int64_t st_radius, double factor, double drop):
    """One branch: returns (trans (count, d) int32, vals, computed, max_dropped, sumsq_dropped, ops)."""
    cdef ck.wt_branch_spec spec
    cdef ck.wt_branch_result res
    cdef int st
    cdef int64_t dummy_off = 0
    spec.d = protos.shape[0]
    spec.n = protos.shape[1]
    spec.protos = &protos[0, 0]
    spec.rows = NULL
    spec.scale = &scale[0]
    spec.sup_lo = <const int64_t *> &sup_lo[0]
    spec.sup_len = <const int64_t *> &sup_len[0]
    spec.anchor = anchor
    spec.nstencil = st_w.shape[0]
    spec.st_off = <const int64_t *> &st_off[0, 0] if st_off.shape[1] > 0 else &dummy_off
    spec.st_w = &st_w[0]
    spec.st_radius = st_radius
    spec.factor = factor
    spec.drop = drop
    with nogil:
        st = ck.wt_branch_compute(&spec, &res)
    check_status(st, "branch computation")
    trans = np.empty((res.count, spec.d), dtype=np.int32)
    vals = np.empty(res.count, dtype=np.float64)
    cdef int32_t[:, ::1] tv = trans
    cdef double[::1] vv = vals
    if res.count:
        memcpy(&tv[0, 0], res.trans, res.count * spec.d * sizeof(int32_t))
        memcpy(&vv[0], res.vals, res.count * sizeof(double))
    ck.wt_branch_free(&res)
    return trans, vals, res.computed, res.max_dropped, res.sumsq_dropped, res.ops


@cython.boundscheck(False)
cdef ck.wt_branch_result *_compute_many(const double[:, ::1] item_protos,
                                       const int64_t[::1] item_lo, const int64_t[::1] item_len,
                                       const int64_t[:, ::1] key_items,
                                       const int[:, ::1] key_scale, const int[::1] anchors,
                                       double factor, double drop) except NULL:
    """Checked call of wt_branch_compute_many; the caller frees every result and the array."""
    cdef size_t nb = key_items.shape[0], b
    cdef int d = key_items.shape[1], st, q
    if key_scale.shape[0] != nb or key_scale.shape[1] != d or anchors.shape[0] != nb:
        raise ValueError("key_items, key_scale and anchors must describe the same branches")
    if item_lo.shape[0] != item_protos.shape[0] or item_len.shape[0] != item_protos.shape[0]:
        raise ValueError("item_lo and item_len need one entry per item")
    for b in range(nb):
        for q in range(d):
            if key_items[b, q] < 0 or key_items[b, q] >= item_protos.shape[0]:
                raise ValueError("key_items refers to a missing item")
        if anchors[b] < 0 or anchors[b] >= d:
            raise ValueError("anchors must name one of the branch's functions")
    cdef ck.wt_branch_result *res = <ck.wt_branch_result *> PyMem_Malloc(
        (nb if nb else 1) * sizeof(ck.wt_branch_result))
    if res == NULL:
        raise MemoryError()
    with nogil:
        st = ck.wt_branch_compute_many(nb, d, item_protos.shape[1], &item_protos[0, 0],
                                       &item_lo[0], &item_len[0], &key_items[0, 0],
                                       &key_scale[0, 0], &anchors[0], factor, drop, res)
    if st != 0:
        PyMem_Free(res)                 # wt_branch_compute_many freed the results
        check_status(st, "branch computation")
    return res


def compute_branches(const double[:, ::1] item_protos, const int64_t[::1] item_lo,
                     const int64_t[::1] item_len, const int64_t[:, ::1] key_items,
                     const int[:, ::1] key_scale, const int[::1] anchors, double factor,
                     double drop):
    """Discrete-mode branches at once (wt_branch_compute_many): one result tuple per key row,
    as :func:`compute_branch` returns."""
    cdef size_t nb = key_items.shape[0], b
    if nb == 0:
        return []
    cdef ck.wt_branch_result *res = _compute_many(item_protos, item_lo, item_len, key_items,
                                                  key_scale, anchors, factor, drop)
    try:
        return [_result_arrays(&res[b], key_items.shape[1]) for b in range(nb)]
    finally:
        for b in range(nb):
            ck.wt_branch_free(&res[b])
        PyMem_Free(res)


def compute_branches_flat(const double[:, ::1] item_protos, const int64_t[::1] item_lo,
                          const int64_t[::1] item_len, const int64_t[:, ::1] key_items,
                          const int[:, ::1] key_scale, const int[::1] anchors, double factor,
                          double drop):
    """:func:`compute_branches` for many small branches: every branch's entries in one pair of
    arrays instead of a tuple each.  Returns ``(counts int64 (nb,), trans int32 (total, d),
    vals (total,), ops int64 (nb,))``, branch b's entries the b-th ``counts[b]`` rows."""
    cdef size_t nb = key_items.shape[0], b
    cdef int d = key_items.shape[1]
    counts = np.zeros(nb, dtype=np.int64)
    ops = np.zeros(nb, dtype=np.int64)
    if nb == 0:
        return counts, np.zeros((0, d), dtype=np.int32), np.zeros(0), ops
    cdef ck.wt_branch_result *res = _compute_many(item_protos, item_lo, item_len, key_items,
                                                  key_scale, anchors, factor, drop)
    cdef int64_t[::1] cv = counts, ov = ops
    try:
        for b in range(nb):
            cv[b] = res[b].count
            ov[b] = res[b].ops
        total = int(counts.sum())
        trans = np.empty((total, d), dtype=np.int32)
        vals = np.empty(total, dtype=np.float64)
        if total:
            tview = trans
            vview = vals
            _copy_results(res, nb, d, tview, vview)
        return counts, trans, vals, ops
    finally:
        for b in range(nb):
            ck.wt_branch_free(&res[b])
        PyMem_Free(res)


def held_assemble(int d, int64_t n, const int64_t[::1] start, const int32_t[:, ::1] trans,
                  const double[::1] vals, const int64_t[::1] held, const int32_t[::1] anchor,
                  const int32_t[:, ::1] scale, const int64_t[:, ::1] fixed,
                  const int64_t[:, ::1] item, const uint8_t[::1] mask_all,
                  const int64_t[::1] mask_off, const int64_t[::1] inner_all,
                  const int64_t[::1] inner_off, double drop, const int64_t[::1] key_part,
                  const int64_t[::1] key_room):
    """Explicit branches from the kernel's parts (wt_held_assemble): returns ``(trans int32
    (rows, d), vals, kept, candidates, max_dropped, sumsq_dropped)``; key k's entries are
    rows ``key_room[k] .. key_room[k] + kept[k]``, sorted."""
    cdef size_t nb = held.shape[0], nkeys = key_part.shape[0] - 1, b
    cdef int q
    if d < 2 or d > 4 or trans.shape[1] != d or scale.shape[1] != d or fixed.shape[1] != d \
            or item.shape[1] != d:
        raise ValueError("every per-factor array needs d columns")
    if start.shape[0] != nb + 1 or anchor.shape[0] != nb or scale.shape[0] != nb \
            or fixed.shape[0] != nb or item.shape[0] != nb:
        raise ValueError("start, anchor, scale, fixed and item must describe the same parts")
    if start[0] != 0 or start[nb] != trans.shape[0] or vals.shape[0] != trans.shape[0]:
        raise ValueError("start must cover the raw entries")
    if key_room.shape[0] != nkeys + 1 or key_part[0] != 0 or key_part[nkeys] != <int64_t> nb:
        raise ValueError("key_part and key_room need one entry per key plus one")
    cdef int64_t nitems = mask_off.shape[0] - 1
    if inner_off.shape[0] != nitems + 1 or mask_off[nitems] != mask_all.shape[0] \
            or inner_off[nitems] != inner_all.shape[0]:
        raise ValueError("mask_off and inner_off need one entry per item plus one")
    for b in range(nb):
        if start[b + 1] < start[b] or anchor[b] < 0 or anchor[b] >= d:
            raise ValueError("start must be non-decreasing and anchors name a factor")
        for q in range(d):
            if item[b, q] < 0 or item[b, q] >= nitems or scale[b, q] < 0 \
                    or (<int64_t> 1 << scale[b, q]) > n \
                    or mask_off[item[b, q] + 1] - mask_off[item[b, q]] != n >> scale[b, q] \
                    and fixed[b, q] < 0:
                raise ValueError("a part's item, scale and mask disagree")
    for b in range(nkeys):
        if key_part[b + 1] < key_part[b] or key_room[b + 1] < key_room[b]:
            raise ValueError("key_part and key_room must be non-decreasing")
    rows = int(key_room[nkeys])
    out_t = np.empty((rows, d), dtype=np.int32)
    out_v = np.empty(rows, dtype=np.float64)
    kept = np.zeros(nkeys, dtype=np.int64)
    cand = np.zeros(nkeys, dtype=np.int64)
    worst = np.zeros(nkeys)
    sumsq = np.zeros(nkeys)
    cdef int32_t[:, ::1] otv = out_t
    cdef double[::1] ovv = out_v
    cdef int64_t[::1] kv = kept, cv = cand
    cdef double[::1] wv = worst, sv = sumsq
    cdef int32_t dummy_t = 0
    cdef double dummy_v = 0.0
    cdef ck.wt_held_parts parts
    parts.d = d
    parts.n = n
    parts.start = &start[0]
    parts.trans = &trans[0, 0] if trans.shape[0] else &dummy_t
    parts.vals = &vals[0] if vals.shape[0] else &dummy_v
    parts.held = &held[0] if nb else NULL
    parts.anchor = &anchor[0] if nb else NULL
    parts.scale = &scale[0, 0] if nb else NULL
    parts.fixed = &fixed[0, 0] if nb else NULL
    parts.item = &item[0, 0] if nb else NULL
    parts.mask_all = &mask_all[0] if mask_all.shape[0] else NULL
    parts.mask_off = &mask_off[0]
    parts.inner_all = &inner_all[0] if inner_all.shape[0] else NULL
    parts.inner_off = &inner_off[0]
    parts.drop = drop
    cdef int st
    if nkeys == 0:
        return out_t, out_v, kept, cand, worst, sumsq
    with nogil:
        st = ck.wt_held_assemble(&parts, nkeys, &key_part[0], &key_room[0], &kv[0], &cv[0],
                                 &wv[0], &sv[0], &otv[0, 0] if rows else &dummy_t,
                                 &ovv[0] if rows else &dummy_v)
    check_status(st, "interval branch assembly")
    return out_t, out_v, kept, cand, worst, sumsq


cdef void _copy_results(ck.wt_branch_result *res, size_t nb, int d, int32_t[:, ::1] trans,
                        double[::1] vals) noexcept:
    cdef size_t b, pos = 0
    for b in range(nb):
        if res[b].count:
            memcpy(&trans[pos, 0], res[b].trans, res[b].count * d * sizeof(int32_t))
            memcpy(&vals[pos], res[b].vals, res[b].count * sizeof(double))
            pos += res[b].count


cdef tuple _result_arrays(ck.wt_branch_result *res, int d):
    trans = np.empty((res.count, d), dtype=np.int32)
    vals = np.empty(res.count, dtype=np.float64)
    cdef int32_t[:, ::1] tv = trans
    cdef double[::1] vv = vals
    if res.count:
        memcpy(&tv[0, 0], res.trans, res.count * d * sizeof(int32_t))
        memcpy(&vv[0], res.vals, res.count * sizeof(double))
    return trans, vals, res.computed, res.max_dropped, res.sumsq_dropped, res.ops


cdef void _fill(ck.wt_branch_store *store, ck.wt_combos *cb, int d, int log2n,
                const int64_t[::1] bstart, const int64_t[::1] bcount, const int32_t[:, ::1] bscale,
                const int32_t[::1] banchor, const int32_t[:, ::1] trans, const double[::1] vals,
                const int64_t[::1] rbranch, const int32_t[:, ::1] rperm,
                const int64_t[::1] cbranch, const int32_t[:, ::1] cperm,
                const int64_t[:, ::1] rstart, const int64_t[:, ::1] mult,
                const int64_t[:, ::1] cstart) noexcept:
    store.d = d
    store.log2n = log2n
    store.bstart = &bstart[0]
    store.bcount = &bcount[0]
    store.bscale = &bscale[0, 0]
    store.banchor = &banchor[0]
    store.trans = &trans[0, 0] if trans.shape[0] else NULL
    store.vals = &vals[0] if vals.shape[0] else NULL
    cb.ncombo = rbranch.shape[0]
    cb.rbranch = &rbranch[0]
    cb.rperm = &rperm[0, 0]
    cb.cbranch = &cbranch[0]
    cb.cperm = &cperm[0, 0]
    cb.rstart = &rstart[0, 0]
    cb.mult = &mult[0, 0]
    cb.cstart = &cstart[0, 0]


def emit(int d, int log2n, int logN, bint sort, bstart, bcount, bscale, banchor, trans, vals,
         rbranch, rperm, cbranch, cperm, rstart, mult, cstart, uint64_t limit):
    """Expand combinations into a COO tensor.

    With ``sort`` returns (coords (d, nnz) int64 sorted lexicographically, data);
    without, the raw (keys uint64, vals) in emission order.
    """
    cdef ck.wt_branch_store store
    cdef ck.wt_combos cb
    cdef uint64_t total = 0
    cdef int st
    if len(rbranch) == 0:
        return np.empty((d, 0), dtype=np.int64), np.empty(0, dtype=np.float64)
    _fill(&store, &cb, d, log2n, bstart, bcount, bscale, banchor, trans, vals,
          rbranch, rperm, cbranch, cperm, rstart, mult, cstart)
    st = ck.wt_emit_count(&store, &cb, &total)
    check_status(st, "tensor emission")
    if total > limit:
        raise MemoryError(f"{total} entries exceed the limit {limit}")
    if total == 0:
        return np.empty((d, 0), dtype=np.int64), np.empty(0, dtype=np.float64)
    if not sort:
        keys = np.empty(total, dtype=np.uint64)
        out_vals = np.empty(total, dtype=np.float64)
        return _emit_raw(&store, &cb, logN, keys, out_vals)
    coords = np.empty((d, total), dtype=np.int64)
    data = np.empty(total, dtype=np.float64)
    cdef int64_t[:, ::1] cv = coords
    cdef double[::1] dv = data
    with nogil:
        st = ck.wt_emit_sorted(&store, &cb, logN, total, &cv[0, 0], &dv[0])
    check_status(st, "sorted tensor emission")
    return coords, data


def emit_sorted_first(int d, int log2n, int logN, bstart, bcount, bscale, banchor, trans, vals,
                      rbranch, rperm, cbranch, cperm, rstart, mult, cstart, residue_index,
                      const int64_t[::1] pptr, const int64_t[::1] pair_combo, uint64_t limit):
    """Sorted COO (coords (d, nnz) int64, data), one first index at a time (wt_emit_sorted_first).

    ``pptr`` (2**logN + 1) and ``pair_combo`` list, for each face-local first index i, the
    combinations whose first factor's block holds i.  Raises MemoryError (before allocating)
    when more than ``limit`` entries would result.
    """
    cdef ck.wt_branch_store store
    cdef ck.wt_combos cb
    cdef ck.wt_residue_index rix[4]
    cdef uint64_t total = 0
    cdef int st
    if len(rbranch) == 0:
        return np.empty((d, 0), dtype=np.int64), np.empty(0, dtype=np.float64)
    if pptr.shape[0] != (1 << logN) + 1 or pptr[pptr.shape[0] - 1] != pair_combo.shape[0]:
        raise ValueError("pptr must have 2**logN + 1 entries ending at len(pair_combo)")
    _fill_residues(rix, residue_index, d)
    _fill(&store, &cb, d, log2n, bstart, bcount, bscale, banchor, trans, vals,
          rbranch, rperm, cbranch, cperm, rstart, mult, cstart)
    st = ck.wt_emit_count(&store, &cb, &total)
    check_status(st, "tensor emission")
    if total > limit:
        raise MemoryError(f"{total} entries exceed the limit {limit}")
    coords = np.empty((d, total), dtype=np.int64)
    data = np.empty(total, dtype=np.float64)
    if total == 0:
        return coords, data
    cdef int64_t[:, ::1] cv = coords
    cdef double[::1] dv = data
    cdef const int64_t *pc = &pair_combo[0] if pair_combo.shape[0] else NULL
    with nogil:
        st = ck.wt_emit_sorted_first(&store, &cb, logN, rix, &pptr[0], pc, total, &cv[0, 0],
                                     &dv[0])
    check_status(st, "sorted tensor emission")
    return coords, data


def emit_runs(int d, int log2n, int logN, bstart, bcount, bscale, banchor, trans, vals,
              rbranch, rperm, cbranch, cperm, rstart, mult, cstart,
              const int64_t[::1] bfirst, const int64_t[::1] bptr, const int64_t[::1] bcombo,
              int nfaces, uint64_t limit, int64_t count=-1):
    """Sorted COO (coords (d, nfaces * nnz) int64, data) built in order, no sort (wt_emit_runs).

    Block ``blk`` covers the face-local indices ``bfirst[blk] .. bfirst[blk + 1]``; the
    combinations whose first factor lies in it are ``bcombo[bptr[blk] .. bptr[blk + 1]]``, in
    increasing block of the last factor.  Raises MemoryError (before allocating) when more
    than ``limit`` entries per face would result.  ``count``: one face's entry count when the
    caller knows it (else it is counted here); the kernel checks it against its own per-index
    counts and fails on a mismatch, so a wrong count cannot give a wrong tensor.
    """
    cdef ck.wt_branch_store store
    cdef ck.wt_combos cb
    cdef uint64_t total = 0
    cdef int st
    cdef size_t nblocks = bptr.shape[0] - 1
    if len(rbranch) == 0:
        return np.empty((d, 0), dtype=np.int64), np.empty(0, dtype=np.float64)
    if bfirst.shape[0] != bptr.shape[0] or bptr.shape[0] < 2 or nfaces < 1:
        raise ValueError("bfirst and bptr must both have one entry per block plus one")
    if bptr[nblocks] > bcombo.shape[0]:
        raise ValueError("bptr points past bcombo")
    cdef size_t p, ncombo = len(rbranch)
    for p in range(<size_t> bptr[nblocks]):        # the kernel indexes the combinations with them
        if bcombo[p] < 0 or <size_t> bcombo[p] >= ncombo:
            raise ValueError("bcombo refers to a missing combination")
    for p in range(nblocks):
        if bfirst[p + 1] < bfirst[p] or bptr[p + 1] < bptr[p]:
            raise ValueError("bfirst and bptr must be non-decreasing")
    _fill(&store, &cb, d, log2n, bstart, bcount, bscale, banchor, trans, vals,
          rbranch, rperm, cbranch, cperm, rstart, mult, cstart)
    if count >= 0:
        total = <uint64_t> count
    else:
        st = ck.wt_emit_count(&store, &cb, &total)
        check_status(st, "tensor emission")
    if total > limit:
        raise MemoryError(f"{total} entries exceed the limit {limit}")
    coords = np.empty((d, total * nfaces), dtype=np.int64)
    data = np.empty(total * nfaces, dtype=np.float64)
    if total == 0:
        return coords, data
    cdef int64_t[:, ::1] cv = coords
    cdef double[::1] dv = data
    cdef const int64_t *pc = &bcombo[0] if bcombo.shape[0] else NULL
    with nogil:
        st = ck.wt_emit_runs(&store, &cb, logN, nblocks, &bfirst[0], &bptr[0], pc, nfaces, total,
                             &cv[0, 0], &dv[0])
    check_status(st, "sorted tensor emission")
    return coords, data


cdef _emit_raw(ck.wt_branch_store *store, ck.wt_combos *cb, int logN, uint64_t[::1] kv,
               double[::1] vv):
    cdef int st
    with nogil:
        st = ck.wt_emit(store, cb, logN, &kv[0], &vv[0])
    check_status(st, "tensor emission")
    return kv.base, vv.base


def count_entries(int d, int log2n, bstart, bcount, bscale, banchor, trans, vals,
                  rbranch, rperm, cbranch, cperm, rstart, mult, cstart):
    """Number of tensor entries the combinations expand to."""
    cdef ck.wt_branch_store store
    cdef ck.wt_combos cb
    cdef uint64_t total = 0
    if len(rbranch) == 0:
        return 0
    _fill(&store, &cb, d, log2n, bstart, bcount, bscale, banchor, trans, vals,
          rbranch, rperm, cbranch, cperm, rstart, mult, cstart)
    check_status(ck.wt_emit_count(&store, &cb, &total), "tensor emission")
    return int(total)


cdef int _fill_residues(ck.wt_residue_index *rix, residue_index, int d) except -1:
    """Point rix[0..d) at the (rbase, rptr, rorder) arrays of each canonical position.

    The arrays stay owned by ``residue_index``, which the caller keeps alive for the call.
    """
    cdef const int64_t[::1] rb
    cdef const int64_t[::1] rp
    cdef const int32_t[::1] ro
    cdef int c
    if len(residue_index) != d or d > 4:
        raise ValueError("residue_index needs one entry per canonical position")
    for c in range(d):
        rb, rp, ro = residue_index[c]
        rix[c].rbase = &rb[0]
        rix[c].rptr = &rp[0]
        rix[c].rorder = &ro[0] if ro.shape[0] else NULL
    return 0


def emit_fixed(int d, int log2n, int logN, int axis, bstart, bcount, bscale, banchor, trans, vals,
               rbranch, rperm, cbranch, cperm, rstart, mult, cstart, residue_index,
               const int64_t[::1] pair_combo, const int64_t[::1] pair_index,
               const double[::1] pair_weight, size_t limit):
    """Entries with one factor's index held fixed (weighted); returns (keys uint64, vals).

    Raises MemoryError (before allocating) when more than ``limit`` entries would result.

    ``residue_index`` is a list of d (rbase, rptr, rorder) triples, one per
    canonical position (see wavetensor._engine.BranchTable.residue_index).
    """
    cdef ck.wt_branch_store store
    cdef ck.wt_combos cb
    cdef ck.wt_residue_index rix[4]
    cdef uint64_t *keys = NULL
    cdef double *out = NULL
    cdef size_t count = 0
    cdef size_t npairs = pair_combo.shape[0]
    cdef int st
    if npairs == 0 or len(rbranch) == 0:
        return np.empty(0, dtype=np.uint64), np.empty(0, dtype=np.float64)
    _fill_residues(rix, residue_index, d)
    _fill(&store, &cb, d, log2n, bstart, bcount, bscale, banchor, trans, vals,
          rbranch, rperm, cbranch, cperm, rstart, mult, cstart)
    with nogil:
        st = ck.wt_emit_fixed(&store, &cb, logN, axis, rix, npairs, &pair_combo[0], &pair_index[0],
                              &pair_weight[0], limit, &keys, &out, &count)
    check_status(st, "fixed-index emission")
    k_arr = np.empty(count, dtype=np.uint64)
    v_arr = np.empty(count, dtype=np.float64)
    cdef uint64_t[::1] kv = k_arr
    cdef double[::1] vv = v_arr
    if count:
        memcpy(&kv[0], keys, count * sizeof(uint64_t))
        memcpy(&vv[0], out, count * sizeof(double))
    ck.wt_free(keys)
    ck.wt_free(out)
    return k_arr, v_arr


def contract_dense(int d, int log2n, int logN, int axis, bstart, bcount, bscale, banchor, trans,
                   vals, rbranch, rperm, cbranch, cperm, rstart, mult, cstart, residue_index,
                   const int64_t[::1] pair_combo, const int64_t[::1] pair_index,
                   const double[:, ::1] pair_weight, double[:, :, ::1] dense):
    """Order-3 contraction of C weight vectors into dense (C, F, F) accumulators (one face)."""
    cdef ck.wt_branch_store store
    cdef ck.wt_combos cb
    cdef ck.wt_residue_index rix[4]
    cdef size_t npairs = pair_combo.shape[0]
    cdef size_t C = pair_weight.shape[1]
    cdef int st
    if npairs == 0 or len(rbranch) == 0:
        return
    _fill_residues(rix, residue_index, d)
    _fill(&store, &cb, d, log2n, bstart, bcount, bscale, banchor, trans, vals,
          rbranch, rperm, cbranch, cperm, rstart, mult, cstart)
    with nogil:
        st = ck.wt_contract_dense(&store, &cb, logN, axis, rix, npairs, &pair_combo[0],
                                  &pair_index[0], &pair_weight[0, 0], C, &dense[0, 0, 0])
    check_status(st, "dense contraction")


def product_fixed(int d, int log2n, int logN, int axis, bstart, bcount, bscale, banchor, trans,
                  vals, rbranch, rperm, cbranch, cperm, rstart, mult, cstart, residue_index,
                  const int64_t[::1] pair_combo, const int64_t[::1] pair_index,
                  const double[::1] pair_weight, const double[:, ::1] vecs):
    """Σ over the pairs' entries of w C Π_{f≠axis} vecs[f, i_f] (one face); a float.

    ``vecs`` is (d, F): row f holds factor f's face coefficients (row ``axis`` unused).
    """
    cdef ck.wt_branch_store store
    cdef ck.wt_combos cb
    cdef ck.wt_residue_index rix[4]
    cdef const double *ptrs[4]
    cdef size_t npairs = pair_combo.shape[0]
    cdef double out = 0.0
    cdef int st, f
    if npairs == 0 or len(rbranch) == 0:
        return 0.0
    if vecs.shape[0] != d or vecs.shape[1] != (1 << logN) or d > 4:
        raise ValueError("vecs must have shape (d, 2**logN)")
    for f in range(d):
        ptrs[f] = &vecs[f, 0]
    _fill_residues(rix, residue_index, d)
    _fill(&store, &cb, d, log2n, bstart, bcount, bscale, banchor, trans, vals,
          rbranch, rperm, cbranch, cperm, rstart, mult, cstart)
    with nogil:
        st = ck.wt_product_fixed(&store, &cb, logN, axis, rix, npairs, &pair_combo[0],
                                 &pair_index[0], &pair_weight[0], ptrs, &out)
    check_status(st, "product integral")
    return out


def set_kernel_threads(int n):
    """Threads of this extension's kernels (emission, sorting, branches).

    The thread setting lives in the static C library, and every extension links its own copy
    of it: :func:`wavetensor.set_threads` sets it in each extension whose kernels read it
    (``wavetensor._config.apply_threads``)."""
    ck.wt_set_threads(n)


def kernel_threads():
    """Threads this extension's kernels use now."""
    return ck.wt_get_threads()
