"""Cython binding of the relighting inner loop (csrc/wt_relight.c).

wavetensor.relight._relighter validates shapes and index ranges and passes int64 CSR
indices (int32 column indices for M); this wrapper releases the GIL.
"""
from libc.stdint cimport int32_t, int64_t
from wavetensor._ext cimport _ckernels as ck
from wavetensor._ext._status cimport check_status


def bilinear(const int64_t[::1] vp, const int64_t[::1] vi, const double[::1] vd,
             const int64_t[::1] tp, const int64_t[::1] ti, const double[::1] td,
             const int64_t[::1] mp, const int32_t[::1] mi, const double[:, ::1] md,
             double[:, ::1] out, int num_threads):
    """Fill ``out`` (P, C) with Σ_ij V[p,i] M_c[i,j] T[p,j]; returns the M entries scanned."""
    cdef size_t P = out.shape[0], C = out.shape[1], N = mp.shape[0] - 1
    cdef int64_t scanned = 0
    cdef int st
    cdef double dummy = 0.0
    if P == 0:
        return 0
    with nogil:
        st = ck.wt_bilinear(P, C, N, &vp[0], &vi[0] if vi.shape[0] else NULL,
                            &vd[0] if vd.shape[0] else &dummy, &tp[0],
                            &ti[0] if ti.shape[0] else NULL, &td[0] if td.shape[0] else &dummy,
                            &mp[0], &mi[0] if mi.shape[0] else NULL,
                            &md[0, 0] if md.shape[0] else &dummy, &out[0, 0], num_threads,
                            &scanned)
    check_status(st, "relighting bilinear form")
    return int(scanned)
