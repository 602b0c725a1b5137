"""Cython bindings of the fixed-width row kernels (csrc/wt_fixed.c): the precomputation's
per-row truncation and the relighting bilinear form on the store's rows as read.

The callers (wavetensor.relight._precompute.truncate_fixed, wavetensor.relight._run_store)
validate budgets and matrices; these wrappers check shapes and release the GIL.
"""
from libc.stdint cimport int32_t, int64_t
from wavetensor._ext cimport _ckernels as ck
from wavetensor._ext._status cimport check_status


def keep_largest_rows(const double[:, ::1] c, int32_t[:, ::1] ind, double[:, ::1] val,
                      int num_threads=0):
    """Fill ``ind``/``val`` (P, K) with the K largest-magnitude entries of every row of ``c``
    (P, N), in increasing index order, by the rounded-magnitude rule of
    :func:`wavetensor.relight._relighter.keep_largest` (see csrc/wt_fixed.h).
    ``num_threads`` < 1: the kernels' thread setting."""
    cdef size_t P = c.shape[0], N = c.shape[1], K = ind.shape[1]
    cdef int st
    if ind.shape[0] != P or val.shape[0] != P or val.shape[1] != K:
        raise ValueError(f"keep_largest_rows: ind and val must both be ({P}, K), got "
                         f"({ind.shape[0]}, {ind.shape[1]}) and ({val.shape[0]}, {val.shape[1]})")
    if num_threads < 1:
        num_threads = ck.wt_get_threads()
    if P == 0:
        return
    with nogil:
        st = ck.wt_keep_largest_d(P, N, K, &c[0, 0], &ind[0, 0], &val[0, 0], num_threads)
    check_status(st, "truncation to the largest entries per row")


def bilinear_fixed(const int32_t[:, ::1] ai, const float[:, ::1] av, const int32_t[:, ::1] bi,
                   const float[:, ::1] bv, const int64_t[::1] mp, const int32_t[::1] mi,
                   const double[:, ::1] md, double[:, ::1] out, int num_threads=0):
    """Fill ``out`` (P, C) with sum_ij A[p,i] M_c[i,j] B[p,j] for fixed-width rows A
    (``ai``, ``av``: (P, Ka)) and B ((P, Kb)), zero values skipped; M: CSR pattern ``mp``
    (N + 1), ``mi`` with C channel values per entry ``md`` (nnz, C).  Returns the M entries
    scanned."""
    cdef size_t P = out.shape[0], C = out.shape[1], N = mp.shape[0] - 1
    cdef int64_t scanned = 0
    cdef int st
    cdef int32_t izero = 0
    cdef double dzero = 0.0
    if ai.shape[0] != P or av.shape[0] != P or bi.shape[0] != P or bv.shape[0] != P \
            or av.shape[1] != ai.shape[1] or bv.shape[1] != bi.shape[1] \
            or md.shape[0] != mi.shape[0] or (md.shape[0] and md.shape[1] != C) \
            or mp.shape[0] < 1 or mp[mp.shape[0] - 1] != mi.shape[0]:
        raise ValueError("bilinear_fixed: inconsistent shapes")
    if num_threads < 1:
        num_threads = ck.wt_get_threads()
    if P == 0:
        return 0
    if ai.shape[1] == 0 or bi.shape[1] == 0:
        out[:, :] = 0.0
        return 0
    with nogil:
        st = ck.wt_bilinear_fixed_f(P, C, N, ai.shape[1], &ai[0, 0], &av[0, 0], bi.shape[1],
                                    &bi[0, 0], &bv[0, 0], &mp[0],
                                    &mi[0] if mi.shape[0] else &izero,
                                    &md[0, 0] if md.shape[0] else &dzero, &out[0, 0],
                                    num_threads, &scanned)
    check_status(st, "relighting bilinear form on fixed-width rows")
    return int(scanned)
