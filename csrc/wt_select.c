/* See wt_select.h. */
#include <math.h>
#include <stdlib.h>
#include "wt_select.h"
#include "wt_status.h"

/* The k-th largest (k counted from 0) of a[0 .. n-1]; a is reordered. */
static double kth_largest(double *a, size_t n, size_t k)
{
    size_t lo = 0, hi = n - 1;
    while (lo < hi) {
        /* median of three as the pivot, then a Hoare partition into >= pivot | <= pivot */
        size_t mid = lo + (hi - lo) / 2;
        double x = a[lo], y = a[mid], z = a[hi];
        double piv = (x > y) ? ((y > z) ? y : ((x > z) ? z : x))
                             : ((x > z) ? x : ((y > z) ? z : y));
        size_t i = lo, j = hi;
        for (;;) {
            while (a[i] > piv) ++i;
            while (a[j] < piv) --j;
            if (i >= j) break;
            double t = a[i];
            a[i] = a[j];
            a[j] = t;
            ++i;
            --j;
        }
        /* a[lo .. j] >= piv >= a[j+1 .. hi] */
        if (k <= j) hi = j;
        else lo = j + 1;
    }
    return a[k];
}

int wt_keep_largest_d(size_t P, size_t N, size_t K, const double *c, int32_t *ind,
                      double *val, int num_threads)
{
    int status = WT_OK;
    if (K == 0 || K > N) return WT_ERR_KEEP;
    if (N > (size_t)INT32_MAX) return WT_ERR_OVERFLOW;
    if (num_threads < 1) num_threads = 1;
    #pragma omp parallel num_threads(num_threads)
    {
        double *key = malloc(N * sizeof(double));
        double *work = malloc(N * sizeof(double));
        if (!key || !work) {
            #pragma omp atomic write
            status = WT_ERR_NOMEM;
        } else {
            #pragma omp for schedule(dynamic, 16)
            for (size_t p = 0; p < P; ++p) {
                const double *row = c + p * N;
                double peak = 0.0;
                int finite = 1;
                for (size_t x = 0; x < N; ++x) {
                    double m = fabs(row[x]);
                    if (!isfinite(m)) finite = 0;
                    if (m > peak) peak = m;
                }
                int32_t *oi = ind + p * K;
                double *ov = val + p * K;
                if (!finite) {
                    #pragma omp atomic write
                    status = WT_ERR_NONFINITE;
                    for (size_t q = 0; q < K; ++q) {
                        oi[q] = 0;
                        ov[q] = 0.0;
                    }
                    continue;
                }
                /* numpy: scale = divide(1 / 2^-40, peak) where peak > 0, else 0 */
                double scale = peak > 0.0 ? 1099511627776.0 / peak : 0.0;
                for (size_t x = 0; x < N; ++x) {
                    /* rint for 0 <= v <= 2^40 (< 2^52): adding and removing 2^52 rounds to
                     * an integer, half to even, as numpy's rint (and inlines, unlike it) */
                    double v = fabs(row[x]) * scale;
                    key[x] = (v + 4503599627370496.0) - 4503599627370496.0;
                    work[x] = key[x];
                }
                double thr = kth_largest(work, N, K - 1);
                size_t greater = 0;
                for (size_t x = 0; x < N; ++x) greater += key[x] > thr;
                size_t need = K - greater, q = 0;
                for (size_t x = 0; x < N && q < K; ++x) {
                    if (key[x] > thr || (key[x] == thr && need > 0)) {
                        if (key[x] == thr) --need;
                        oi[q] = (int32_t)x;
                        ov[q] = row[x];
                        ++q;
                    }
                }
            }
        }
        free(key);
        free(work);
    }
    return status;
}
