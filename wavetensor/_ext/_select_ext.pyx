"""Cython binding of the precomputation's per-row truncation (csrc/wt_select.c).

wavetensor.relight._precompute.truncate_fixed validates the budget and falls back to numpy
for inputs the kernel does not take; this wrapper checks shapes and releases the GIL.
"""
from libc.stdint cimport int32_t
from wavetensor._ext cimport _ckernels as ck
from wavetensor._ext._status cimport check_status


def keep_largest_rows(const double[:, ::1] c, int32_t[:, ::1] ind, double[:, ::1] val,
                      int num_threads=0):
    """Fill ``ind``/``val`` (P, K) with the K largest-magnitude entries of every row of ``c``
    (P, N), in increasing index order, by the rounded-magnitude rule of
    :func:`wavetensor.relight._relighter.keep_largest` (see csrc/wt_select.h).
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
