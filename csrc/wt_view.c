/* Per-frame kernels of relighting with a changing view; see wt_view.h. */
#include "wt_view.h"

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
                const double *g = G + ((size_t)u * C + c) * H * N;
                /* H <= 16 lanes accumulated over V_p's nonzeros, one pass per (k, c) */
                for (size_t h = 0; h < H; ++h) acc[h] = 0.0;
                for (int64_t q = vp[p]; q < vp[p + 1]; ++q) {
                    const double x = vd[q];
                    const int64_t i = vi[q];
                    for (size_t h = 0; h < H; ++h) acc[h] += x * g[h * N + i];
                }
                for (size_t h = 0; h < H; ++h) res[h] += f * acc[h];
            }
        }
    }
    return status;
}
