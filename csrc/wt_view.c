/* Per-frame kernels of relighting with a changing view; see wt_view.h. */
#include "wt_view.h"

#include <stdlib.h>
#include <string.h>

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
        double acc[48];                 /* C * H <= 48 (3 components x 16 channels) */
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
            const size_t S = C * H;
            const double *g = G + (size_t)u * N * S;
            /* the C x H values of a coefficient are adjacent: one pass over V_p per entry */
            for (size_t s = 0; s < S; ++s) acc[s] = 0.0;
            for (int64_t q = vp[p]; q < vp[p + 1]; ++q) {
                const double x = vd[q];
                const double *gi = g + (size_t)vi[q] * S;
                for (size_t s = 0; s < S; ++s) acc[s] += x * gi[s];
            }
            for (size_t c = 0; c < C; ++c) {
                const double f = wk * a[p * C + c];
                for (size_t h = 0; h < H; ++h) res[h] += f * acc[c * H + h];
            }
        }
    }
    return status;
}

/* The nonstandard orthonormal Haar transform at full depth of one face holding S lanes per
 * pixel (y[(r * n + c) * S + s], row-major), in place, written to out[idx * S + s] in the
 * canonical order [cA, (cH, cV, cD) of level L, ..., of level 1] (docs/design.md §2.1; the
 * signs are pywt's: cH = (s00 + s01 - s10 - s11) / 2).  Lanes innermost so that the S
 * products of a pixel (components x channels) are transformed together. */
static void wt_haar_face_lanes(size_t n, size_t S, double *y, double *out)
{
    for (size_t m = n; m > 1; m >>= 1) {
        const size_t s = m >> 1;                 /* the level's block side */
        double *h = out + s * s * S, *v = out + 2 * s * s * S, *d = out + 3 * s * s * S;
        for (size_t r = 0; r < s; ++r) {
            for (size_t c = 0; c < s; ++c) {
                const double *p00 = y + ((2 * r) * n + 2 * c) * S, *p01 = p00 + S;
                const double *p10 = y + ((2 * r + 1) * n + 2 * c) * S, *p11 = p10 + S;
                const size_t o = (r * s + c) * S;
                double *a = y + (r * n + c) * S;  /* the approximation, packed top-left */
                for (size_t k = 0; k < S; ++k) {
                    const double s00 = p00[k], s01 = p01[k], s10 = p10[k], s11 = p11[k];
                    const double ab = s00 + s01, cd = s10 + s11, pq = s00 - s01, rs = s10 - s11;
                    h[o + k] = 0.5 * (ab - cd);
                    v[o + k] = 0.5 * (pq + rs);
                    d[o + k] = 0.5 * (pq - rs);
                    a[k] = 0.5 * (ab + cd);      /* a aliases p00 (r, c <= 2r, 2c): read first */
                }
            }
        }
    }
    for (size_t k = 0; k < S; ++k) out[k] = y[k];
}

/* wt_haar_face_lanes writing only the coefficients marked in need (F bytes, canonical order
 * within the face): the grouped route reads an entry's products only where the vertices that
 * use it keep visibility coefficients, so the others are neither stored nor (for the detail
 * coefficients) computed.  The approximations are always formed: the coarser levels need them. */
static inline __attribute__((always_inline)) void
wt_haar_face_lanes_need(size_t n, size_t S, double *y, double *out, const unsigned char *need)
{
    for (size_t m = n; m > 1; m >>= 1) {
        const size_t s = m >> 1;
        const size_t oh = s * s, ov = 2 * s * s, od = 3 * s * s;
        for (size_t r = 0; r < s; ++r) {
            for (size_t c = 0; c < s; ++c) {
                const double *p00 = y + ((2 * r) * n + 2 * c) * S, *p01 = p00 + S;
                const double *p10 = y + ((2 * r + 1) * n + 2 * c) * S, *p11 = p10 + S;
                const size_t i = r * s + c;
                double *a = y + (r * n + c) * S;
                if (need[oh + i] | need[ov + i] | need[od + i]) {
                    double *h = out + (oh + i) * S, *v = out + (ov + i) * S;
                    double *d = out + (od + i) * S;
                    for (size_t k = 0; k < S; ++k) {
                        const double s00 = p00[k], s01 = p01[k], s10 = p10[k], s11 = p11[k];
                        const double ab = s00 + s01, cd = s10 + s11, pq = s00 - s01;
                        const double rs = s10 - s11;
                        h[k] = 0.5 * (ab - cd);
                        v[k] = 0.5 * (pq + rs);
                        d[k] = 0.5 * (pq - rs);
                        a[k] = 0.5 * (ab + cd);
                    }
                } else {
                    for (size_t k = 0; k < S; ++k)
                        a[k] = 0.5 * ((p00[k] + p01[k]) + (p10[k] + p11[k]));
                }
            }
        }
    }
    if (need[0])
        for (size_t k = 0; k < S; ++k) out[k] = y[k];
}

/* One face of an entry's products: y[x, c, h] = e[c, x] l[h, x] (e with row stride N), then
 * the masked pyramid into out. */
static inline __attribute__((always_inline)) void
wt_face_products(size_t n, size_t C, size_t H, size_t N, const double *e, const double *l,
                 double *y, double *out, const unsigned char *need)
{
    const size_t F = n * n, S = C * H;
    for (size_t x = 0; x < F; ++x)
        for (size_t c = 0; c < C; ++c)
            for (size_t h = 0; h < H; ++h)
                y[x * S + c * H + h] = e[c * N + x] * l[h * N + x];
    wt_haar_face_lanes_need(n, S, y, out, need);
}

/* 3 components x 3 colour channels, every colour frame: constant lane counts let the
 * compiler unroll and vectorise the lane loops (13 % of the route's time measured at n = 64) */
static void wt_face_products_3x3(size_t n, size_t N, const double *e, const double *l,
                                 double *y, double *out, const unsigned char *need)
{
    wt_face_products(n, 3, 3, N, e, l, y, out, need);
}

static void wt_face_products_any(size_t n, size_t C, size_t H, size_t N, const double *e,
                                 const double *l, double *y, double *out,
                                 const unsigned char *need)
{
    if (C == 3 && H == 3)
        wt_face_products_3x3(n, N, e, l, y, out, need);
    else
        wt_face_products(n, C, H, N, e, l, y, out, need);
}

int wt_entry_products_haar(size_t U, size_t C, size_t H, size_t n, const double *E,
                           const double *L, double *G, int num_threads)
{
    int status = WT_OK;
    const size_t F = n * n, N = 6 * F, S = C * H;
    if (n < 2 || (n & (n - 1))) return WT_ERR_SIZE;
    if (num_threads < 1) num_threads = 1;
    #pragma omp parallel num_threads(num_threads)
    {
        double *y = malloc(F * S * sizeof(double));
        if (!y) {
            #pragma omp atomic write
            status = WT_ERR_NOMEM;
        } else {
            #pragma omp for schedule(dynamic, 1)
            for (size_t uf = 0; uf < U * 6; ++uf) {
                const size_t u = uf / 6, f = uf % 6;
                const double *e = E + u * C * N + f * F;
                const double *l = L + f * F;
                for (size_t x = 0; x < F; ++x)
                    for (size_t c = 0; c < C; ++c)
                        for (size_t h = 0; h < H; ++h)
                            y[x * S + c * H + h] = e[c * N + x] * l[h * N + x];
                wt_haar_face_lanes(n, S, y, G + (u * N + f * F) * S);
            }
        }
        free(y);
    }
    return status;
}

/* The vertex slots t0 .. t1 of one entry: slot_out[pk, h] = w[pk] sum_c a[p, c]
 * sum_{i in V_p} V_p[i] g[i, c, h]. */
static inline __attribute__((always_inline)) void
wt_gather_slots(int64_t t0, int64_t t1, const int64_t *slist, size_t K, size_t C, size_t H,
                const int64_t *vp, const int64_t *vi, const double *vd, const double *w,
                const double *a, const double *g, double *slot_out)
{
    const size_t S = C * H;
    for (int64_t t = t0; t < t1; ++t) {
        const size_t pk = (size_t)slist[t], p = pk / K;
        double acc[48];
        for (size_t s = 0; s < S; ++s) acc[s] = 0.0;
        for (int64_t r = vp[p]; r < vp[p + 1]; ++r) {
            const double x = vd[r];
            const double *gi = g + (size_t)vi[r] * S;
            for (size_t s = 0; s < S; ++s) acc[s] += x * gi[s];
        }
        for (size_t c = 0; c < C; ++c) {
            const double fct = w[pk] * a[p * C + c];
            for (size_t h = 0; h < H; ++h) slot_out[pk * H + h] += fct * acc[c * H + h];
        }
    }
}

static void wt_gather_slots_3x3(int64_t t0, int64_t t1, const int64_t *slist, size_t K,
                                const int64_t *vp, const int64_t *vi, const double *vd,
                                const double *w, const double *a, const double *g,
                                double *slot_out)
{
    wt_gather_slots(t0, t1, slist, K, 3, 3, vp, vi, vd, w, a, g, slot_out);
}

int wt_entry_route_haar(size_t P, size_t K, size_t C, size_t H, size_t n, size_t U,
                        size_t Q, const int64_t *ent, const uint8_t *faces, const double *E,
                        const double *L,
                        const int64_t *sptr, const int64_t *slist, const int64_t *vp,
                        const int64_t *vi, const double *vd, const double *w,
                        const double *a, double *out, int num_threads)
{
    int status = WT_OK;
    const size_t F = n * n, N = 6 * F, S = C * H;
    if (n < 2 || (n & (n - 1))) return WT_ERR_SIZE;
    if (S > 48) return WT_ERR_BLOCK;
    if (num_threads < 1) num_threads = 1;
    /* each vertex slot (p, k) is written by the one entry it uses, and the K slots of a
     * vertex are summed in k order afterwards: the result does not depend on the thread
     * count or the schedule */
    double *slot_out = calloc(P * K * H + 1, sizeof(double));
    if (!slot_out) return WT_ERR_NOMEM;
    #pragma omp parallel num_threads(num_threads)
    {
        /* per thread: one face's lanes and one entry's products G_u (N x S: stays in L2
         * while the vertices that use it are gathered) */
        double *y = malloc(F * S * sizeof(double));
        double *g = malloc(N * S * sizeof(double));
        unsigned char *need = calloc(N, 1);
        if (!y || !g || !need) {
            #pragma omp atomic write
            status = WT_ERR_NOMEM;
        } else {
            #pragma omp for schedule(dynamic, 1)
            for (size_t u = 0; u < U; ++u) {
                const int64_t q = ent[u];
                if (q < 0 || (size_t)q >= Q) {
                    #pragma omp atomic write
                    status = WT_ERR_BLOCK;
                    continue;
                }
                /* the visibility coefficients the entry's vertices keep: the products needed */
                for (int64_t t = sptr[u]; t < sptr[u + 1]; ++t) {
                    const size_t p = (size_t)slist[t] / K;
                    for (int64_t r = vp[p]; r < vp[p + 1]; ++r) need[vi[r]] = 1;
                }
                const double *e = E + (size_t)q * C * N;
                for (size_t f = 0; f < 6; ++f) {
                    double *gf = g + f * F * S;
                    const unsigned char *nf = need + f * F;
                    if (!faces[u * 6 + f]) {
                        /* no kept coefficient on this face: the entry is zero there */
                        for (size_t x = 0; x < F; ++x)
                            if (nf[x])
                                for (size_t k = 0; k < S; ++k) gf[x * S + k] = 0.0;
                        continue;
                    }
                    wt_face_products_any(n, C, H, N, e + f * F, L + f * F, y, gf, nf);
                }
                if (C == 3 && H == 3)
                    wt_gather_slots_3x3(sptr[u], sptr[u + 1], slist, K, vp, vi, vd, w, a, g,
                                        slot_out);
                else
                    wt_gather_slots(sptr[u], sptr[u + 1], slist, K, C, H, vp, vi, vd, w, a, g,
                                    slot_out);
                for (int64_t t = sptr[u]; t < sptr[u + 1]; ++t) {
                    const size_t p = (size_t)slist[t] / K;
                    for (int64_t r = vp[p]; r < vp[p + 1]; ++r) need[vi[r]] = 0;
                }
            }
        }
        free(need);
        free(y);
        free(g);
    }
    for (size_t p = 0; p < P; ++p)
        for (size_t h = 0; h < H; ++h) {
            double v = 0.0;
            for (size_t k = 0; k < K; ++k) v += slot_out[(p * K + k) * H + h];
            out[p * H + h] = v;
        }
    free(slot_out);
    return status;
}
