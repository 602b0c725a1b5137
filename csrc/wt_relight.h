/* Relighting inner loop: sparse bilinear forms sharing one sparsity pattern.
 *
 *     out[p, c] = sum_ij V[p, i] M_c[i, j] T[p, j]    for every vertex p and channel c
 *
 * V, T: CSR rows per vertex (int64 indptr/indices); M: one CSR pattern (int64 indptr, int32
 * indices) whose entries carry C channel values md[e * C + c].  Per vertex, T's row is
 * scattered into a dense work vector (plus a byte map of its support), the rows of M selected
 * by V's nonzeros are scanned once for all channels, and the work vector is cleared again:
 * the cost is sum_{i in V_p} nnz(M[i, :]); nothing of size P x N is formed.  Vertices are
 * split over OpenMP threads, one work vector each. */
#ifndef WT_RELIGHT_H
#define WT_RELIGHT_H

#include <stddef.h>
#include <stdint.h>

int wt_bilinear(size_t P, size_t C, size_t N, const int64_t *vp, const int64_t *vi,
                const double *vd, const int64_t *tp, const int64_t *ti, const double *td,
                const int64_t *mp, const int32_t *mi, const double *md, double *out,
                int num_threads, int64_t *scanned);


/* The "split" route (Haar visibility, any separable nonstandard transport basis):
 *
 * wt_haar_coarse_block fills, for every face f, every Haar function i of the face (nonstandard
 * order, all levels) and every one of the K^2 coarsest transport functions jc (a separable
 * function uy[jc](y) * ux[jc](x) of the face), the dense block
 *
 *     D[((f * m + i) * K2 + jc) * C + c] = sum_{y,x} Haar_i(y, x) uy[jc](y) ux[jc](x) L[f, y, x, c]
 *
 * (m = n * n) by one Haar pyramid per group of transport functions: the products are formed in a
 * work block of n * n * (Q * C) values and reduced level by level, vectorised over the Q
 * functions and C channels of the group.  Faces are split over OpenMP threads.
 *
 * wt_bilinear_split evaluates out[p, c] = sum_ij V[p, i] M_c[i, j] T[p, j] with M's columns split
 * in two: the coarse ones through D (one lookup per (i, j) pair on the same face: the cost is
 * sum_f |V_p,f| |T_p,f coarse|), the fine ones through the columns of a sparse matrix (CSR over
 * fine columns, rows = global Haar index), scanned with V_p scattered into a work vector.
 * D carries CD >= C lanes per entry; with CD = 4 a pair is one 4-lane load and multiply-add.
 * D is stored in double (_d) or float (_f); every sum is accumulated in double. */
int wt_haar_coarse_block_d(size_t n, size_t C, size_t K2, const double *L, const double *uy,
                           const double *ux, double *D, int num_threads);
int wt_haar_coarse_block_f(size_t n, size_t C, size_t K2, const double *L, const double *uy,
                           const double *ux, float *D, int num_threads);

int wt_bilinear_split_d(size_t P, size_t C, size_t CD, size_t N, size_t m, size_t K2,
                      const int64_t *vp, const int64_t *vi, const double *vd,
                      const int64_t *cp, const int32_t *cj, const double *cd,
                      const double *D,
                      const int64_t *fp, const int64_t *fq, const double *fdv,
                      const int64_t *qp, const int32_t *qi, const double *qd,
                      double *out, int num_threads, int64_t *pairs);
int wt_bilinear_split_f(size_t P, size_t C, size_t CD, size_t N, size_t m, size_t K2,
                      const int64_t *vp, const int64_t *vi, const double *vd,
                      const int64_t *cp, const int32_t *cj, const double *cd,
                      const float *D,
                      const int64_t *fp, const int64_t *fq, const double *fdv,
                      const int64_t *qp, const int32_t *qi, const double *qd,
                      double *out, int num_threads, int64_t *pairs);

/* The coarse pairs of wt_bilinear_split visited row by row of D instead of vertex by vertex
 * (each row of D is read once per frame and stays in L1 while every vertex that keeps that
 * visibility function is served): ip/iv/ivd are V's columns (CSC: the vertices and values of
 * each global Haar index i), tfs[p * 7 + f] .. tfs[p * 7 + f + 1] the range of vertex p's
 * coarse transport entries (cj, cd) on face f.  Needs CD = 4.  out is overwritten. */
int wt_bilinear_split_rows_d(size_t P, size_t C, size_t CD, size_t N, size_t m, size_t K2,
                             const int64_t *ip, const int32_t *iv, const double *ivd,
                             const int64_t *tfs, const int32_t *cj, const double *cd,
                             const double *D, double *out, int num_threads, int64_t *pairs);
int wt_bilinear_split_rows_f(size_t P, size_t C, size_t CD, size_t N, size_t m, size_t K2,
                             const int64_t *ip, const int32_t *iv, const double *ivd,
                             const int64_t *tfs, const int32_t *cj, const double *cd,
                             const float *D, double *out, int num_threads, int64_t *pairs);

#endif
