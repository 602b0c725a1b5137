/* See wt_fixed.h. */
#include <math.h>
#include <stdlib.h>
#include "wt_fixed.h"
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

int wt_bilinear_fixed_f(size_t P, size_t C, size_t N, size_t Ka, const int32_t *ai,
                        const float *av, size_t Kb, const int32_t *bi, const float *bv,
                        const int64_t *mp, const int32_t *mi, const double *md, double *out,
                        int num_threads, int64_t *scanned)
{
    int status = WT_OK;
    int64_t total = 0;
    if (num_threads < 1) num_threads = 1;
    #pragma omp parallel num_threads(num_threads) reduction(+:total)
    {
        double *buf = calloc(N + 1, sizeof(double));
        double *acc = calloc(C + 1, sizeof(double));
        unsigned char *hit = calloc(N + 1, 1);
        if (!buf || !acc || !hit) {
            #pragma omp atomic write
            status = WT_ERR_NOMEM;
        } else {
            #pragma omp for schedule(dynamic, 16)
            for (size_t p = 0; p < P; ++p) {
                const int32_t *ri = ai + p * Ka, *si = bi + p * Kb;
                const float *rv = av + p * Ka, *sv = bv + p * Kb;
                int bad = 0;
                for (size_t q = 0; q < Kb; ++q) {
                    if (sv[q] == 0.0f) continue;
                    if (si[q] < 0 || (size_t)si[q] >= N) { bad = 1; continue; }
                    buf[si[q]] = (double)sv[q];
                    hit[si[q]] = 1;
                }
                for (size_t c = 0; c < C; ++c) acc[c] = 0.0;
                for (size_t a = 0; a < Ka && !bad; ++a) {
                    if (rv[a] == 0.0f) continue;
                    if (ri[a] < 0 || (size_t)ri[a] >= N) { bad = 1; break; }
                    const double x = (double)rv[a];
                    const int64_t row = ri[a];
                    total += mp[row + 1] - mp[row];
                    for (int64_t e = mp[row]; e < mp[row + 1]; ++e) {
                        if (!hit[mi[e]]) continue;
                        const double w = buf[mi[e]] * x;
                        const double *m = md + (size_t)e * C;
                        for (size_t c = 0; c < C; ++c) acc[c] += w * m[c];
                    }
                }
                for (size_t q = 0; q < Kb; ++q) {
                    if (si[q] < 0 || (size_t)si[q] >= N) continue;
                    buf[si[q]] = 0.0;
                    hit[si[q]] = 0;
                }
                if (bad) {
                    #pragma omp atomic write
                    status = WT_ERR_BLOCK;
                }
                for (size_t c = 0; c < C; ++c) out[p * C + c] = acc[c];
            }
        }
        free(buf);
        free(acc);
        free(hit);
    }
    *scanned = total;
    return status;
}
