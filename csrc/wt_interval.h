/* Boundary-adapted ("interval") wavelet steps: one orthogonal m x m analysis step, given as a
 * sparse matrix in CSR form (rows: m/2 scaling then m/2 wavelet functions), applied in place.
 *
 *   1-D: to the first m entries of each of `batch` rows of length `n`;
 *   2-D: to the leading m x m block of each of `batch` n x n faces, along both axes
 *        (the nonstandard step: rows first, then columns).
 * Forward computes y = S x, inverse x = S^T y (S is orthogonal).  The CSR arrays come from
 * wavetensor/_interval.py; the kernels check them (indices in range, indptr monotone) and
 * return WT_ERR_BLOCK otherwise.  Steps are always double; data float or double.
 */
#ifndef WT_INTERVAL_H
#define WT_INTERVAL_H

#include <stddef.h>
#include <stdint.h>

int wt_istep1_d(double *a, size_t batch, size_t n, size_t m, const int64_t *indptr,
                const int64_t *indices, const double *vals, int inverse);
int wt_istep2_d(double *a, size_t batch, size_t n, size_t m, const int64_t *indptr,
                const int64_t *indices, const double *vals, int inverse);
int wt_istep1_f(float *a, size_t batch, size_t n, size_t m, const int64_t *indptr,
                const int64_t *indices, const double *vals, int inverse);
int wt_istep2_f(float *a, size_t batch, size_t n, size_t m, const int64_t *indptr,
                const int64_t *indices, const double *vals, int inverse);

#endif
