"""Cython binding of the relighting inner loop (csrc/wt_relight.c).

wavetensor.relight._relighter validates shapes and index ranges and passes int64 CSR
indices (int32 column indices for M); this wrapper releases the GIL.
"""
from libc.stdint cimport int32_t, int64_t
from cython cimport floating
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


def haar_coarse_block(const double[:, :, :, ::1] L, const double[:, ::1] uy,
                      const double[:, ::1] ux, floating[:, :, :, ::1] D, int num_threads):
    """Fill ``D`` (6, n*n, K2, C) (float64 or float32; C lanes: pad the lighting with zero channels for more) with the Haar coefficients of ``uy[j](y) ux[j](x) L[f, y, x, c]``
    for every face f, coarse transport function j and channel c (see csrc/wt_relight.h)."""
    cdef size_t n = L.shape[1], C = L.shape[3], K2 = uy.shape[0]
    cdef int st
    if L.shape[0] != 6 or L.shape[2] != n or uy.shape[1] != n or ux.shape[0] != K2 \
            or ux.shape[1] != n or D.shape[0] != 6 or D.shape[1] != n * n \
            or D.shape[2] != K2 or D.shape[3] != C:
        raise ValueError("haar_coarse_block: inconsistent shapes")
    with nogil:
        if floating is double:
            st = ck.wt_haar_coarse_block_d(n, C, K2, &L[0, 0, 0, 0], &uy[0, 0], &ux[0, 0],
                                           &D[0, 0, 0, 0], num_threads)
        else:
            st = ck.wt_haar_coarse_block_f(n, C, K2, &L[0, 0, 0, 0], &uy[0, 0], &ux[0, 0],
                                           &D[0, 0, 0, 0], num_threads)
    check_status(st, "split route: coarse block")


def bilinear_split(const int64_t[::1] vp, const int64_t[::1] vi, const double[::1] vd,
                   const int64_t[::1] cp, const int32_t[::1] cj, const double[::1] cd,
                   const floating[:, :, :, ::1] D,
                   const int64_t[::1] fp, const int64_t[::1] fq, const double[::1] fdv,
                   const int64_t[::1] qp, const int32_t[::1] qi, const double[:, ::1] qd,
                   double[:, ::1] out, int num_threads):
    """Fill ``out`` (P, C) with V_p^T M_c T_p, M's coarse columns dense in ``D`` and its fine
    columns sparse (``qp``, ``qi``, ``qd``); returns the pairs and entries visited."""
    cdef size_t P = out.shape[0], C = out.shape[1]
    cdef size_t m = D.shape[1], K2 = D.shape[2], N = 6 * D.shape[1]
    cdef int64_t pairs = 0
    cdef int st
    cdef int32_t izero = 0
    cdef int64_t lzero = 0
    cdef double dzero = 0.0
    if P == 0:
        return 0
    cdef size_t CD = D.shape[3]
    if CD < C or qd.shape[1] != C:
        raise ValueError("bilinear_split: channel counts differ")
    with nogil:
        if floating is double:
            st = ck.wt_bilinear_split_d(
                P, C, CD, N, m, K2, &vp[0], &vi[0] if vi.shape[0] else &lzero,
                &vd[0] if vd.shape[0] else &dzero, &cp[0], &cj[0] if cj.shape[0] else &izero,
                &cd[0] if cd.shape[0] else &dzero, &D[0, 0, 0, 0], &fp[0],
                &fq[0] if fq.shape[0] else &lzero, &fdv[0] if fdv.shape[0] else &dzero, &qp[0],
                &qi[0] if qi.shape[0] else &izero, &qd[0, 0] if qd.shape[0] else &dzero,
                &out[0, 0], num_threads, &pairs)
        else:
            st = ck.wt_bilinear_split_f(
                P, C, CD, N, m, K2, &vp[0], &vi[0] if vi.shape[0] else &lzero,
                &vd[0] if vd.shape[0] else &dzero, &cp[0], &cj[0] if cj.shape[0] else &izero,
                &cd[0] if cd.shape[0] else &dzero, &D[0, 0, 0, 0], &fp[0],
                &fq[0] if fq.shape[0] else &lzero, &fdv[0] if fdv.shape[0] else &dzero, &qp[0],
                &qi[0] if qi.shape[0] else &izero, &qd[0, 0] if qd.shape[0] else &dzero,
                &out[0, 0], num_threads, &pairs)
    check_status(st, "split route: bilinear forms")
    return int(pairs)


def bilinear_split_rows(const int64_t[::1] ip, const int32_t[::1] iv, const double[::1] ivd,
                        const int64_t[::1] tfs, const int32_t[::1] cj, const double[::1] cd,
                        const floating[:, :, :, ::1] D, double[:, ::1] out, int num_threads):
    """Overwrite ``out`` (P, C) with the coarse part of V_p^T M_c T_p, visiting D row by row
    (V given by columns: ``ip``, ``iv``, ``ivd``); returns the pairs visited."""
    cdef size_t P = out.shape[0], C = out.shape[1]
    cdef size_t m = D.shape[1], K2 = D.shape[2], CD = D.shape[3], N = 6 * D.shape[1]
    cdef int64_t pairs = 0
    cdef int st
    cdef int32_t izero = 0
    cdef double dzero = 0.0
    if P == 0:
        return 0
    if CD != 4 or C > 4 or ip.shape[0] != N + 1 or tfs.shape[0] != 7 * P:
        raise ValueError("bilinear_split_rows: inconsistent shapes")
    with nogil:
        if floating is double:
            st = ck.wt_bilinear_split_rows_d(
                P, C, CD, N, m, K2, &ip[0], &iv[0] if iv.shape[0] else &izero,
                &ivd[0] if ivd.shape[0] else &dzero, &tfs[0],
                &cj[0] if cj.shape[0] else &izero, &cd[0] if cd.shape[0] else &dzero,
                &D[0, 0, 0, 0], &out[0, 0], num_threads, &pairs)
        else:
            st = ck.wt_bilinear_split_rows_f(
                P, C, CD, N, m, K2, &ip[0], &iv[0] if iv.shape[0] else &izero,
                &ivd[0] if ivd.shape[0] else &dzero, &tfs[0],
                &cj[0] if cj.shape[0] else &izero, &cd[0] if cd.shape[0] else &dzero,
                &D[0, 0, 0, 0], &out[0, 0], num_threads, &pairs)
    check_status(st, "split route: bilinear forms by rows")
    return int(pairs)
