"""Cython binding of the relighting inner loop (csrc/wt_relight.c).

wavetensor.relight._relighter validates shapes and index ranges and passes int64 CSR
indices (int32 column indices for M); this wrapper releases the GIL.
"""
from libc.stdint cimport int32_t, int64_t, uint8_t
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


def coarse_block(const double[:, ::1] L4, int n, int l0, const double[:, ::1] Fy,
                 const double[:, ::1] Fx, const int64_t[::1] iy, const int64_t[::1] ix,
                 const double[::1] scale, floating[:, :, :, ::1] D, int num_threads):
    """Fill ``D`` (6, 4**l0, K2, 4) with the coarse block of the split route for the pixel
    lighting ``L4`` (6 n n, 4 lanes) and the separable coarse transport functions
    ``scale[j] Fy[iy[j]] (x) Fx[ix[j]]`` (see csrc/wt_relight.h)."""
    cdef size_t K2 = scale.shape[0], R
    cdef int st
    if l0 < 1 or n < 2 or (1 << l0) > n:
        raise ValueError(f"coarse_block: l0={l0} outside 1 .. log2(n={n})")
    R = (<size_t>1) << (2 * l0)
    if L4.shape[0] != 6 * n * n or L4.shape[1] != 4 or Fy.shape[1] != n or Fx.shape[1] != n \
            or iy.shape[0] != K2 or ix.shape[0] != K2 or D.shape[0] != 6 or D.shape[1] != R \
            or D.shape[2] != K2 or D.shape[3] != 4 or K2 == 0:
        raise ValueError("coarse_block: inconsistent shapes")
    with nogil:
        if floating is double:
            st = ck.wt_coarse_block_d(n, l0, &L4[0, 0], Fy.shape[0], &Fy[0, 0], Fx.shape[0],
                                      &Fx[0, 0], K2, &iy[0], &ix[0], &scale[0],
                                      &D[0, 0, 0, 0], num_threads)
        else:
            st = ck.wt_coarse_block_f(n, l0, &L4[0, 0], Fy.shape[0], &Fy[0, 0], Fx.shape[0],
                                      &Fx[0, 0], K2, &iy[0], &ix[0], &scale[0],
                                      &D[0, 0, 0, 0], num_threads)
    check_status(st, "split route: coarse block")


def split_groups(const int64_t[:, ::1] gv, const int64_t[:, ::1] gt, const int64_t[:, ::1] gr,
                 const int32_t[::1] vi, const double[::1] vd, const int32_t[::1] cj,
                 const double[::1] cd, const int32_t[::1] rs, const int32_t[::1] rl,
                 const int64_t[::1] rw, const double[::1] pw, const floating[:, :, :, ::1] D,
                 const floating[:, ::1] L4, double[:, ::1] res, int num_threads):
    """Fill ``res`` (G, 4) with each group's coarse pairs through ``D`` and tabulated pixel
    runs against ``L4`` (see csrc/wt_relight.h); returns the pairs + pixels visited."""
    cdef size_t G = gv.shape[0], K2 = D.shape[2]
    cdef int64_t work = 0
    cdef int st
    cdef int32_t izero = 0
    cdef double dzero = 0.0
    if G == 0:
        return 0
    if gt.shape[0] != G or gr.shape[0] != G or gv.shape[1] != 2 or gt.shape[1] != 2 \
            or gr.shape[1] != 2 or res.shape[0] != G or res.shape[1] != 4 \
            or D.shape[3] != 4 or L4.shape[1] != 4 or vi.shape[0] != vd.shape[0] \
            or cj.shape[0] != cd.shape[0] or rs.shape[0] != rl.shape[0] \
            or rw.shape[0] != rs.shape[0] + 1 or rw[rs.shape[0]] != pw.shape[0]:
        raise ValueError("split_groups: inconsistent shapes")
    with nogil:
        if floating is double:
            st = ck.wt_split_groups_d(G, K2, &gv[0, 0], &gt[0, 0], &gr[0, 0],
                                      &vi[0] if vi.shape[0] else &izero,
                                      &vd[0] if vd.shape[0] else &dzero,
                                      &cj[0] if cj.shape[0] else &izero,
                                      &cd[0] if cd.shape[0] else &dzero,
                                      &rs[0] if rs.shape[0] else &izero,
                                      &rl[0] if rl.shape[0] else &izero, &rw[0],
                                      &pw[0] if pw.shape[0] else &dzero, &D[0, 0, 0, 0],
                                      &L4[0, 0], &res[0, 0], num_threads, &work)
        else:
            st = ck.wt_split_groups_f(G, K2, &gv[0, 0], &gt[0, 0], &gr[0, 0],
                                      &vi[0] if vi.shape[0] else &izero,
                                      &vd[0] if vd.shape[0] else &dzero,
                                      &cj[0] if cj.shape[0] else &izero,
                                      &cd[0] if cd.shape[0] else &dzero,
                                      &rs[0] if rs.shape[0] else &izero,
                                      &rl[0] if rl.shape[0] else &izero, &rw[0],
                                      &pw[0] if pw.shape[0] else &dzero, &D[0, 0, 0, 0],
                                      &L4[0, 0], &res[0, 0], num_threads, &work)
    check_status(st, "split route: coarse pairs and fine pixels")
    return int(work)


def table_rows(const int64_t[:, ::1] e, const double[:, ::1] w, const double[:, ::1] a,
               const int32_t[:, ::1] tidx, const double[:, :, ::1] tval,
               int64_t[::1] out_idx, double[::1] out_val, int num_threads):
    """Per-vertex transport rows ``sum_k w[p,k] sum_c a[p,c] E[e[p,k], c]`` from a BRDF table
    (``tidx`` (Q, B), ``tval`` (Q, B, C)) into ``out_idx``/``out_val`` (P K B), duplicates kept
    (see csrc/wt_view.h)."""
    cdef size_t P = e.shape[0], K = e.shape[1], Q = tidx.shape[0], B = tidx.shape[1]
    cdef size_t C = tval.shape[2]
    cdef int st
    if w.shape[0] != P or w.shape[1] != K or a.shape[0] != P or a.shape[1] != C \
            or tval.shape[0] != Q or tval.shape[1] != B \
            or out_idx.shape[0] != P * K * B or out_val.shape[0] != P * K * B:
        raise ValueError("table_rows: inconsistent shapes")
    if P == 0 or K == 0 or B == 0:
        return
    if Q == 0:
        raise ValueError("table_rows: the table has no entries")
    with nogil:
        st = ck.wt_table_rows(P, K, B, C, Q, &e[0, 0], &w[0, 0], &a[0, 0], &tidx[0, 0],
                              &tval[0, 0, 0], &out_idx[0], &out_val[0], num_threads)
    check_status(st, "view-dependent transport rows (entry index outside the table)")


def entry_gather(const int64_t[::1] vp, const int64_t[::1] vi, const double[::1] vd,
                 const int64_t[:, ::1] slot, const double[:, ::1] w, const double[:, ::1] a,
                 const double[:, :, :, ::1] G, double[:, ::1] out, int num_threads):
    """``out[p, h] += sum_k w[p,k] sum_c a[p,c] <V_p, G[slot[p,k], :, c, h]>`` (the grouped
    route, csrc/wt_view.h); ``G`` is (U, N, C, H)."""
    cdef size_t P = out.shape[0], H = out.shape[1], K = slot.shape[1]
    cdef size_t U = G.shape[0], N = G.shape[1], C = G.shape[2]
    cdef int st
    cdef double dummy = 0.0
    if slot.shape[0] != P or w.shape[0] != P or w.shape[1] != K or a.shape[0] != P \
            or a.shape[1] != C or G.shape[3] != H or vp.shape[0] != P + 1:
        raise ValueError("entry_gather: inconsistent shapes")
    if C * H > 48:
        raise ValueError(f"entry_gather: at most 48 component x channel lanes, got {C * H}")
    if P == 0:
        return
    if U == 0 or N == 0:
        return
    with nogil:
        st = ck.wt_entry_gather(P, K, C, H, N, U, &vp[0], &vi[0] if vi.shape[0] else NULL,
                                &vd[0] if vd.shape[0] else &dummy, &slot[0, 0], &w[0, 0],
                                &a[0, 0], &G[0, 0, 0, 0], &out[0, 0], num_threads)
    check_status(st, "grouped relighting route (entry slot outside the products)")


def entry_products_haar(const double[:, :, ::1] E, const double[:, ::1] L, int n,
                        double[:, :, :, ::1] G, int num_threads):
    """``G[u, :, c, h] = Haar(E[u, c] * L[h])`` (nonstandard, full depth, cube faces of side n):
    the products of the grouped route for Haar visibility (csrc/wt_view.h)."""
    cdef size_t U = E.shape[0], C = E.shape[1], H = L.shape[0], N = 6 * n * n
    cdef int st
    if n < 2 or (n & (n - 1)):
        raise ValueError(f"entry_products_haar: n = {n} is not a power of two >= 2")
    if E.shape[2] != N or L.shape[1] != N or G.shape[0] != U or G.shape[1] != N \
            or G.shape[2] != C or G.shape[3] != H:
        raise ValueError("entry_products_haar: inconsistent shapes")
    if U == 0 or C == 0 or H == 0:
        return
    with nogil:
        st = ck.wt_entry_products_haar(U, C, H, n, &E[0, 0, 0], &L[0, 0], &G[0, 0, 0, 0],
                                       num_threads)
    check_status(st, "grouped relighting route: Haar products")


def entry_route_haar(const int64_t[::1] ent, const uint8_t[:, ::1] faces,
                     const double[:, :, ::1] E, const double[:, ::1] L,
                     int n, const int64_t[::1] sptr, const int64_t[::1] slist,
                     const int64_t[::1] vp, const int64_t[::1] vi, const double[::1] vd,
                     const double[:, ::1] w, const double[:, ::1] a, double[:, ::1] out,
                     int num_threads):
    """The grouped route for Haar visibility in one pass per entry in use (csrc/wt_view.h):
    ``out[p, h] = sum_k w[p,k] sum_c a[p,c] <V_p, Haar(E[ent[u], c] L[h])>``."""
    cdef size_t P = out.shape[0], H = out.shape[1], K = w.shape[1], U = ent.shape[0]
    cdef size_t Q = E.shape[0], C = E.shape[1], N = 6 * n * n
    cdef int st
    cdef double dummy = 0.0
    if n < 2 or (n & (n - 1)):
        raise ValueError(f"entry_route_haar: n = {n} is not a power of two >= 2")
    if E.shape[2] != N or L.shape[0] != H or L.shape[1] != N or sptr.shape[0] != U + 1 \
            or w.shape[0] != P or a.shape[0] != P or a.shape[1] != C or vp.shape[0] != P + 1 \
            or slist.shape[0] != P * K or faces.shape[0] != U or faces.shape[1] != 6:
        raise ValueError("entry_route_haar: inconsistent shapes")
    if C * H > 48:
        raise ValueError(f"entry_route_haar: at most 48 component x channel lanes, got {C * H}")
    if P == 0 or H == 0:
        return
    if U == 0 or Q == 0:
        out[:, :] = 0.0
        return
    with nogil:
        st = ck.wt_entry_route_haar(P, K, C, H, n, U, Q, &ent[0], &faces[0, 0], &E[0, 0, 0],
                                    &L[0, 0],
                                    &sptr[0], &slist[0], &vp[0],
                                    &vi[0] if vi.shape[0] else NULL,
                                    &vd[0] if vd.shape[0] else &dummy, &w[0, 0], &a[0, 0],
                                    &out[0, 0], num_threads)
    check_status(st, "grouped relighting route (entry outside the table)")
