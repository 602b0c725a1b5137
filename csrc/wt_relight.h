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


/* The "split" route (Haar visibility, any separable nonstandard transport basis; see
 * wavetensor/relight/_split.py for the decomposition):
 *
 * wt_coarse_block fills, for every face f, each of the R = 4^l0 coarse Haar functions i of the
 * face (nonstandard order) and each coarse transport function j = scale[j] Fy[iy[j]](y)
 * Fx[ix[j]](x), the dense block
 *
 *     D[((f * R + i) * K2 + j) * 4 + c] = sum_{y,x} Haar_i(y, x) t_j(y, x) L[f, y, x, c]
 *
 * with the lighting L in the blocked layout of the split route: face-major, then the
 * 2^l0 x 2^l0 blocks of w x w pixels row by row, each block row-major, 4 lanes per pixel
 * (index ((f * 4^l0 + Y * 2^l0 + X) * w + yy) * w + xx for pixel y = Y w + yy, x = X w + xx).
 *
 * A coarse Haar function is constant on blocks of w x w pixels (w = n / 2^l0): the block sums
 * of t_j L are formed from the distinct x-factors (one pass over the lighting per factor) and
 * then the y-factor of each j, and an orthonormal Haar pyramid on the 2^l0 x 2^l0 grid of
 * block sums gives the coefficients.  Faces are split over OpenMP threads.
 *
 * wt_split_groups evaluates, for every group g (one vertex on one face), res[g * 4 + c] =
 *   sum_{a in gv[2g] .. gv[2g+1]} vd[a] sum_{q in gt[2g] .. gt[2g+1]} cd[q] D[vi[a], cj[q], c]
 *   + sum_{r in gr[2g] .. gr[2g+1]} sum_{k < rl[r]} pw[rw[r] + k] L4[(rs[r] + k) * 4 + c]
 * (vi: rows of D, cj: face-local slots), i.e. the coarse (V, T) pairs through D (four rows
 * of D per pass over the group's transport entries) and the tabulated fine-visibility
 * pixels, stored as runs of consecutive pixels (start rs, length rl, first value rw);
 * groups ordered by face keep one face's rows of D in cache.  *work = pairs + pixels visited.
 *
 * D and L4 are stored in double (_d) or float (_f); every sum is accumulated in double. */
int wt_coarse_block_d(size_t n, size_t l0, const double *L, size_t ny, const double *Fy,
                      size_t nx, const double *Fx, size_t K2, const int64_t *iy,
                      const int64_t *ix, const double *scale, double *D, int num_threads);
int wt_coarse_block_f(size_t n, size_t l0, const double *L, size_t ny, const double *Fy,
                      size_t nx, const double *Fx, size_t K2, const int64_t *iy,
                      const int64_t *ix, const double *scale, float *D, int num_threads);

int wt_split_groups_d(size_t G, size_t K2, const int64_t *gv, const int64_t *gt,
                      const int64_t *gr, const int32_t *vi, const double *vd,
                      const int32_t *cj, const double *cd, const int32_t *rs,
                      const int32_t *rl, const int64_t *rw, const double *pw,
                      const double *D, const double *L4, double *res, int num_threads,
                      int64_t *work);
int wt_split_groups_f(size_t G, size_t K2, const int64_t *gv, const int64_t *gt,
                      const int64_t *gr, const int32_t *vi, const double *vd,
                      const int32_t *cj, const double *cd, const int32_t *rs,
                      const int32_t *rl, const int64_t *rw, const double *pw,
                      const float *D, const float *L4, double *res, int num_threads,
                      int64_t *work);

#endif
