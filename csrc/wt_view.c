/* Per-frame kernels of relighting with a changing view; see wt_view.h. */
#include "wt_view.h"

#include <stdlib.h>

#include "wt_status.h"

int wt_table_rows(size_t P, size_t K, size_t B, size_t C, size_t Q, const int64_t *e,
                  const double *w, const double *a, const int32_t *tidx, const double *tval,
                  int64_t *out_idx, double *out_val, int num_threads)
{
    int status = WT_OK;
    if (num_threads < 1) num_threads = 1;
    #pragma omp parallel for num_threads(num_threads) schedule(static)
    for (size_t p = 0; p < P; ++p) {
        const double *ap = a + p * C;
        for (size_t k = 0; k < K; ++k) {
            const int64_t q = e[p * K + k];
            int64_t *oi = out_idx + (p * K + k) * B;
            double *ov = out_val + (p * K + k) * B;
            if (q < 0 || (size_t)q >= Q) {
                /* an entry outside the table would read past it: mark and write zeros */
                if (q >= 0) {
                    #pragma omp atomic write
                    status = WT_ERR_BLOCK;
                }
                for (size_t s = 0; s < B; ++s) { oi[s] = 0; ov[s] = 0.0; }
                continue;
            }
            const double wk = w[p * K + k];
            const int32_t *ti = tidx + (size_t)q * B;
            const double *tv = tval + (size_t)q * B * C;
            for (size_t s = 0; s < B; ++s) {
                double v = 0.0;
                for (size_t c = 0; c < C; ++c) v += ap[c] * tv[s * C + c];
                oi[s] = ti[s];
                ov[s] = wk * v;
            }
        }
    }
    return status;
}

int wt_entry_gather(size_t P, size_t K, size_t C, size_t H, size_t N, size_t U,
                    const int64_t *vp, const int64_t *vi, const double *vd, const int64_t *slot,
                    const double *w, const double *a, const double *G, double *out,
                    int num_threads)
{
    int status = WT_OK;
    if (num_threads < 1) num_threads = 1;
    #pragma omp parallel for num_threads(num_threads) schedule(dynamic, 64)
    for (size_t p = 0; p < P; ++p) {
        double acc[16];
        double *res = out + p * H;      /* accumulated: the caller passes entries in groups */
        for (size_t k = 0; k < K; ++k) {
            const int64_t u = slot[p * K + k];
            if (u < 0) continue;
            if ((size_t)u >= U) {
                #pragma omp atomic write
                status = WT_ERR_BLOCK;
                continue;
            }
            const double wk = w[p * K + k];
            for (size_t c = 0; c < C; ++c) {
                const double f = wk * a[p * C + c];
                if (f == 0.0) continue;
                const double *g = G + ((size_t)u * C + c) * N * H;
                /* H <= 16 lanes accumulated over V_p's nonzeros, one pass per (k, c) */
                for (size_t h = 0; h < H; ++h) acc[h] = 0.0;
                for (int64_t q = vp[p]; q < vp[p + 1]; ++q) {
                    const double x = vd[q];
                    const int64_t i = vi[q];
                    const double *gi = g + (size_t)i * H;
                    for (size_t h = 0; h < H; ++h) acc[h] += x * gi[h];
                }
                for (size_t h = 0; h < H; ++h) res[h] += f * acc[h];
            }
        }
    }
    return status;
}

/* One face's nonstandard orthonormal Haar transform at full depth, in place in y (n x n,
 * row-major), written to out in the canonical order [cA, (cH, cV, cD) of level L, ..., of
 * level 1] (docs/design.md §2.1; the signs are pywt's: cH = (s00 + s01 - s10 - s11) / 2). */
static void wt_haar_face(size_t n, double *y, double *out)
{
    for (size_t m = n; m > 1; m >>= 1) {
        const size_t s = m >> 1;                 /* the level's block side */
        double *h = out + s * s, *v = out + 2 * s * s, *d = out + 3 * s * s;
        for (size_t r = 0; r < s; ++r) {
            const double *row0 = y + (2 * r) * n, *row1 = y + (2 * r + 1) * n;
            for (size_t c = 0; c < s; ++c) {
                const double s00 = row0[2 * c], s01 = row0[2 * c + 1];
                const double s10 = row1[2 * c], s11 = row1[2 * c + 1];
                const double a = s00 + s01, b = s10 + s11, p = s00 - s01, q = s10 - s11;
                h[r * s + c] = 0.5 * (a - b);
                v[r * s + c] = 0.5 * (p + q);
                d[r * s + c] = 0.5 * (p - q);
                y[r * n + c] = 0.5 * (a + b);    /* the approximation, packed top-left */
            }
        }
    }
    out[0] = y[0];
}

int wt_entry_products_haar(size_t U, size_t C, size_t H, size_t n, const double *E,
                           const double *L, double *G, int num_threads)
{
    int status = WT_OK;
    const size_t F = n * n, N = 6 * F;
    if (n < 2 || (n & (n - 1))) return WT_ERR_SIZE;
    if (num_threads < 1) num_threads = 1;
    #pragma omp parallel num_threads(num_threads)
    {
        double *y = malloc(F * sizeof(double));
        double *t = malloc(F * sizeof(double));
        if (!y || !t) {
            #pragma omp atomic write
            status = WT_ERR_NOMEM;
        } else {
            #pragma omp for schedule(dynamic, 4)
            for (size_t uc = 0; uc < U * C; ++uc) {
                const double *e = E + uc * N;
                double *g = G + uc * N * H;
                for (size_t h = 0; h < H; ++h) {
                    const double *l = L + h * N;
                    for (size_t f = 0; f < 6; ++f) {
                        for (size_t x = 0; x < F; ++x) y[x] = e[f * F + x] * l[f * F + x];
                        wt_haar_face(n, y, t);
                        /* channels innermost: the gather reads all H of a coefficient at once */
                        for (size_t x = 0; x < F; ++x) g[(f * F + x) * H + h] = t[x];
                    }
                }
            }
        }
        free(y);
        free(t);
    }
    return status;
}
