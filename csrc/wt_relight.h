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

#endif
