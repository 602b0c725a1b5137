"""The relighting inner loop: sparse bilinear forms with a shared sparsity pattern.

    out[p, c] = sum_ij V[p, i] M_c[i, j] T[p, j]        for every vertex p and channel c

V and T are CSR matrices (one row per vertex), M is one CSR pattern whose entries carry C
values (``md[e, c]``, the channels of the contracted lighting share the pattern).  Per vertex,
T's row is scattered into a dense work vector, the rows of M selected by V's nonzeros are
scanned once (all channels together), and the work vector is cleared again: the cost is
sum_{i in V_p} nnz(M[i, :]) and nothing of size P x N is ever formed.  Vertices are split over
OpenMP threads (one work vector each).  Python callers (wavetensor._relight) validate shapes
and index ranges and pass int64 indices (int32 column indices for M: half the memory
traffic of the inner loop, which streams M's rows).
"""
cimport cython
from cython.parallel cimport parallel, prange
from libc.stdint cimport int32_t, int64_t
from libc.stdlib cimport calloc, free


@cython.boundscheck(False)
@cython.wraparound(False)
def bilinear(const int64_t[::1] vp, const int64_t[::1] vi, const double[::1] vd,
             const int64_t[::1] tp, const int64_t[::1] ti, const double[::1] td,
             const int64_t[::1] mp, const int32_t[::1] mi, const double[:, ::1] md,
             double[:, ::1] out, int num_threads):
    """Fill ``out`` (P, C) with the bilinear forms; returns the number of M entries scanned."""
    cdef Py_ssize_t P = out.shape[0]
    cdef Py_ssize_t C = out.shape[1]
    cdef Py_ssize_t N = mp.shape[0] - 1
    cdef Py_ssize_t p, a, e, q, c, row
    cdef double *buf
    cdef double *acc
    cdef unsigned char *hit
    cdef double x, w
    cdef int64_t[::1] scanned
    cdef int[::1] failed
    import numpy as np
    scanned_arr = np.zeros(P, dtype=np.int64)
    failed_arr = np.zeros(1, dtype=np.intc)
    scanned = scanned_arr
    failed = failed_arr
    if P == 0:
        return 0
    if num_threads < 1:
        num_threads = 1
    with nogil, parallel(num_threads=num_threads):
        buf = <double *> calloc(N + 1, sizeof(double))
        acc = <double *> calloc(C + 1, sizeof(double))
        hit = <unsigned char *> calloc(N + 1, sizeof(unsigned char))
        if buf == NULL or acc == NULL or hit == NULL:
            failed[0] = 1
        for p in prange(P, schedule="dynamic", chunksize=16):
            if buf != NULL and acc != NULL and hit != NULL:
                for q in range(tp[p], tp[p + 1]):
                    buf[ti[q]] = td[q]
                    hit[ti[q]] = 1
                for c in range(C):
                    acc[c] = 0.0
                for a in range(vp[p], vp[p + 1]):
                    x = vd[a]
                    row = vi[a]
                    scanned[p] = scanned[p] + (mp[row + 1] - mp[row])
                    for e in range(mp[row], mp[row + 1]):
                        if hit[mi[e]]:          # a byte map: stays in L1 for large N
                            w = buf[mi[e]] * x
                            for c in range(C):
                                acc[c] = acc[c] + w * md[e, c]
                for q in range(tp[p], tp[p + 1]):
                    buf[ti[q]] = 0.0
                    hit[ti[q]] = 0
                for c in range(C):
                    out[p, c] = acc[c]
        free(buf)
        free(acc)
        free(hit)
    if failed[0]:
        raise MemoryError("out of memory for the per-thread work vectors of the bilinear form")
    return int(scanned_arr.sum())
