/* Per-row truncation of the precomputation: the ``budget`` largest-magnitude entries of every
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
#ifndef WT_SELECT_H
#define WT_SELECT_H

#include <stddef.h>
#include <stdint.h>

int wt_keep_largest_d(size_t P, size_t N, size_t K, const double *c, int32_t *ind,
                      double *val, int num_threads);

#endif
