/* Kernels of the fixed-width rows of the precomputation and its store: every vertex holds K
 * (index, value) pairs, indices int32 increasing along the row, zeros where a row has fewer
 * than K nonzeros.
 *
 * 1. wt_keep_largest_d: per-row truncation of the precomputation: the ``budget`` largest-magnitude entries of every
 * row, at a fixed width (wavetensor.relight._precompute.truncate_fixed, whose numpy rule this
 * is bit for bit).
 *
 * For row p of the (P, N) array c, the ranking key of entry x is
 *     key[x] = rint(|c[p, x]| * (2^40 / peak)),   peak = max_x |c[p, x]|   (0 if peak == 0),
 * rounded half to even (numpy's rint); the entries kept are every key greater than the
 * budget-th largest key and, of the keys equal to it, those with the lowest indices: exactly
 * K = budget entries per row, written in increasing index order to ind[p * K ...] with their
 * values (c[p, x], sign kept) to val[p * K ...].  O(N) per row (quickselect on a copy of the
 * keys).  Rows are split over OpenMP threads.
 *
 * Returns WT_OK, WT_ERR_KEEP when K is 0 or larger than N, WT_ERR_OVERFLOW when N does not
 * fit an int32 index, WT_ERR_NONFINITE when a row holds a NaN or an infinity (its keys would
 * not be ordered), WT_ERR_NOMEM. */
#ifndef WT_FIXED_H
#define WT_FIXED_H

#include <stddef.h>
#include <stdint.h>

int wt_keep_largest_d(size_t P, size_t N, size_t K, const double *c, int32_t *ind,
                      double *val, int num_threads);

/* 2. wt_bilinear_fixed_f: the relighting bilinear form of wt_bilinear (wt_relight.h) on
 * fixed-width rows as the store holds them (values float32), without converting them to CSR:
 *     out[p, c] = sum_{a < Ka, av[p,a] != 0} av[p,a] sum_{e in M row ai[p,a]}
 *                 [b has column mi[e] with a nonzero value] bv[p, .] md[e * C + c]
 * Zero values (the padding) are skipped, so the sums are the ones wt_bilinear forms on the
 * CSR rows with the zeros dropped, in the same order: the same result bit for bit.
 * Returns WT_OK, WT_ERR_BLOCK when an index lies outside 0 .. N-1, WT_ERR_NOMEM. */
int wt_bilinear_fixed_f(size_t P, size_t C, size_t N, size_t Ka, const int32_t *ai,
                        const float *av, size_t Kb, const int32_t *bi, const float *bv,
                        const int64_t *mp, const int32_t *mi, const double *md, double *out,
                        int num_threads, int64_t *scanned);

#endif
