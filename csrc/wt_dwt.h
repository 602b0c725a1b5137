/* Periodized orthonormal discrete wavelet transforms (1-D, 2-D nonstandard,
 * 2-D standard), batched over contiguous signals, in float and double.
 *
 * Conventions (identical to PyWavelets' mode="periodization"):
 *   a[o] = sum_j dec_lo[j] * x[(2o + F/2 - j) mod m],  d[o] likewise with dec_hi,
 * and the output is in the canonical coefficient order of docs/design.md section 2.1.
 * Filters are always passed as double; they are rounded to the data type once.
 */
#ifndef WT_DWT_H
#define WT_DWT_H

#include <stddef.h>

#define WT_LAYOUT_NONSTANDARD 0
#define WT_LAYOUT_STANDARD 1

int wt_log2_exact(size_t n);   /* log2(n) for a power of two n >= 2, else -1 */

int wt_dwt1_d(const double *in, double *out, size_t batch, size_t n,
              const double *dec_lo, const double *dec_hi, size_t flen, int levels);
int wt_idwt1_d(const double *in, double *out, size_t batch, size_t n,
               const double *dec_lo, const double *dec_hi, size_t flen, int levels);
int wt_dwt2_d(const double *in, double *out, size_t batch, size_t n,
              const double *dec_lo, const double *dec_hi, size_t flen, int levels, int layout);
int wt_idwt2_d(const double *in, double *out, size_t batch, size_t n,
               const double *dec_lo, const double *dec_hi, size_t flen, int levels, int layout);

int wt_dwt1_f(const float *in, float *out, size_t batch, size_t n,
              const double *dec_lo, const double *dec_hi, size_t flen, int levels);
int wt_idwt1_f(const float *in, float *out, size_t batch, size_t n,
               const double *dec_lo, const double *dec_hi, size_t flen, int levels);
int wt_dwt2_f(const float *in, float *out, size_t batch, size_t n,
              const double *dec_lo, const double *dec_hi, size_t flen, int levels, int layout);
int wt_idwt2_f(const float *in, float *out, size_t batch, size_t n,
               const double *dec_lo, const double *dec_hi, size_t flen, int levels, int layout);

#endif
