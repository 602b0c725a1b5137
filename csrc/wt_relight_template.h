/* Type template of the "split" route's kernels (see wt_relight.h): instantiated for double
 * and float storage of the dense coarse block D and the pixel lighting by wt_instantiate.h.
 * Sums are in double. */
int SUFFIX(wt_coarse_block)(size_t n, size_t l0, const double *L, size_t ny, const double *Fy,
                            size_t nx, const double *Fx, size_t K2, const int64_t *iy,
                            const int64_t *ix, const double *scale, TYPE *D, int num_threads)
{
    if (n < 2 || (n & (n - 1)) != 0) return WT_ERR_SIZE;
    const size_t s = (size_t)1 << l0;
    if (l0 < 1 || s > n || K2 < 1 || ny < 1 || nx < 1) return WT_ERR_BLOCK;
    for (size_t j = 0; j < K2; ++j)
        if (iy[j] < 0 || (size_t)iy[j] >= ny || ix[j] < 0 || (size_t)ix[j] >= nx)
            return WT_ERR_BLOCK;
    const size_t w = n / s, R = s * s, m = n * n;
    int status = WT_OK;
    if (num_threads < 1) num_threads = 1;
    #pragma omp parallel num_threads(num_threads)
    {
        /* rx[a][y][X][c]: the x-factor a summed over each block column X of row y */
        double *rx = malloc(nx * n * s * 4 * sizeof(double));
        double *g = malloc(R * 4 * sizeof(double));
        if (!rx || !g) {
            #pragma omp atomic write
            status = WT_ERR_NOMEM;
        } else {
            #pragma omp for schedule(static, 1)
            for (long f = 0; f < 6; ++f) {
                const double *Lf = L + (size_t)f * m * 4;
                for (size_t a = 0; a < nx; ++a) {
                    const double *fx = Fx + a * n;
                    for (size_t y = 0; y < n; ++y)
                        for (size_t X = 0; X < s; ++X) {
                            double acc[4] = {0.0, 0.0, 0.0, 0.0};
                            /* L is blocked: block (Y, X) of w x w pixels is contiguous */
                            const size_t Y = y / w, yy = y % w;
                            const double *l = Lf + (((Y * s + X) * w + yy) * w) * 4;
                            for (size_t k = 0; k < w; ++k)
                                for (int c = 0; c < 4; ++c) acc[c] += fx[X * w + k] * l[k * 4 + c];
                            double *o = rx + ((a * n + y) * s + X) * 4;
                            for (int c = 0; c < 4; ++c) o[c] = acc[c];
                        }
                }
                TYPE *Df = D + (size_t)f * R * K2 * 4;
                for (size_t j = 0; j < K2; ++j) {
                    const double *fy = Fy + (size_t)iy[j] * n;
                    const double *ra = rx + (size_t)ix[j] * n * s * 4;
                    /* block sums of t_j L, as scaling coefficients of the 2^l0 grid */
                    const double k0 = scale[j] / (double)w;
                    for (size_t Y = 0; Y < s; ++Y)
                        for (size_t X = 0; X < s; ++X) {
                            double acc[4] = {0.0, 0.0, 0.0, 0.0};
                            for (size_t k = 0; k < w; ++k) {
                                const double u = fy[Y * w + k];
                                const double *r = ra + ((Y * w + k) * s + X) * 4;
                                for (int c = 0; c < 4; ++c) acc[c] += u * r[c];
                            }
                            for (int c = 0; c < 4; ++c) g[(Y * s + X) * 4 + c] = k0 * acc[c];
                        }
                    /* orthonormal 2-D Haar pyramid on the grid, nonstandard order:
                     * level log2(h) details at h^2 + i, 2 h^2 + i, 3 h^2 + i */
                    const size_t rs = K2 * 4;
                    TYPE *Dj = Df + j * 4;
                    for (size_t q = s; q > 1; q >>= 1) {
                        const size_t h = q >> 1, base = h * h;
                        for (size_t ky = 0; ky < h; ++ky)
                            for (size_t kx = 0; kx < h; ++kx) {
                                const double *a0 = g + ((2 * ky) * q + 2 * kx) * 4;
                                const double *b0 = a0 + 4, *c0 = a0 + q * 4, *d0 = c0 + 4;
                                const size_t il = ky * h + kx;
                                double sum[4];
                                for (int c = 0; c < 4; ++c) {
                                    const double s0 = a0[c] + b0[c], s1 = c0[c] + d0[c];
                                    const double e0 = a0[c] - b0[c], e1 = c0[c] - d0[c];
                                    Dj[(base + il) * rs + c] = (TYPE)(0.5 * (s0 - s1));
                                    Dj[(2 * base + il) * rs + c] = (TYPE)(0.5 * (e0 + e1));
                                    Dj[(3 * base + il) * rs + c] = (TYPE)(0.5 * (e0 - e1));
                                    sum[c] = 0.5 * (s0 + s1);
                                }
                                /* in place, in front of every later read of this level */
                                for (int c = 0; c < 4; ++c) g[il * 4 + c] = sum[c];
                            }
                    }
                    for (int c = 0; c < 4; ++c) Dj[c] = (TYPE)g[c];
                }
            }
        }
        free(rx);
        free(g);
    }
    return status;
}

/* sum_a vd[a] sum_q cd[q] rows[a][cj[q] * 4 + 0..3] for the nv visibility entries of a group
 * (row of D: vi[a] * K2 * 4) and its nt transport entries (face-local slots cj): four rows at
 * a time, so that each transport entry's slot and weight are loaded once per four lookups. */
#undef WT_GROUP_PAIRS_BODY
#define WT_GROUP_PAIRS_BODY                                                              \
    wt_v4d tot = {0.0, 0.0, 0.0, 0.0};                                                   \
    int64_t a = 0;                                                                       \
    for (; a + 3 < nv; a += 4) {                                                         \
        const TYPE *r0 = D + (size_t)vi[a] * K2 * 4, *r1 = D + (size_t)vi[a + 1] * K2 * 4; \
        const TYPE *r2 = D + (size_t)vi[a + 2] * K2 * 4, *r3 = D + (size_t)vi[a + 3] * K2 * 4; \
        wt_v4d s0 = {0.0, 0.0, 0.0, 0.0}, s1 = s0, s2 = s0, s3 = s0;                     \
        for (int64_t q = 0; q < nt; ++q) {                                               \
            const size_t j = (size_t)cj[q] * 4;                                          \
            const double w = cd[q];                                                      \
            wt_v4d x0, x1, x2, x3;                                                       \
            WT_LOAD4(x0, r0 + j);                                                        \
            WT_LOAD4(x1, r1 + j);                                                        \
            WT_LOAD4(x2, r2 + j);                                                        \
            WT_LOAD4(x3, r3 + j);                                                        \
            s0 += w * x0;                                                                \
            s1 += w * x1;                                                                \
            s2 += w * x2;                                                                \
            s3 += w * x3;                                                                \
        }                                                                                \
        tot += (vd[a] * s0 + vd[a + 1] * s1) + (vd[a + 2] * s2 + vd[a + 3] * s3);        \
    }                                                                                    \
    for (; a < nv; ++a) {                                                                \
        const TYPE *r0 = D + (size_t)vi[a] * K2 * 4;                                     \
        wt_v4d s0 = {0.0, 0.0, 0.0, 0.0}, s1 = s0;                                       \
        int64_t q = 0;                                                                   \
        for (; q + 1 < nt; q += 2) {                                                     \
            wt_v4d x0, x1;                                                               \
            WT_LOAD4(x0, r0 + (size_t)cj[q] * 4);                                        \
            WT_LOAD4(x1, r0 + (size_t)cj[q + 1] * 4);                                    \
            s0 += cd[q] * x0;                                                            \
            s1 += cd[q + 1] * x1;                                                        \
        }                                                                                \
        if (q < nt) {                                                                    \
            wt_v4d x0;                                                                   \
            WT_LOAD4(x0, r0 + (size_t)cj[q] * 4);                                        \
            s0 += cd[q] * x0;                                                            \
        }                                                                                \
        tot += vd[a] * (s0 + s1);                                                        \
    }                                                                                    \
    __builtin_memcpy(res, &tot, sizeof tot);

#if defined(__GNUC__) && (defined(__x86_64__) || defined(__i386__))
__attribute__((target("avx2,fma")))
static void SUFFIX(group_pairs_avx2)(const TYPE *D, size_t K2, const int32_t *vi,
                                     const double *vd, int64_t nv, const int32_t *cj,
                                     const double *cd, int64_t nt, double *res)
{
    WT_GROUP_PAIRS_BODY
}
#endif

static void SUFFIX(group_pairs_generic)(const TYPE *D, size_t K2, const int32_t *vi,
                                        const double *vd, int64_t nv, const int32_t *cj,
                                        const double *cd, int64_t nt, double *res)
{
    WT_GROUP_PAIRS_BODY
}

static inline void SUFFIX(group_pairs)(const TYPE *D, size_t K2, const int32_t *vi,
                                       const double *vd, int64_t nv, const int32_t *cj,
                                       const double *cd, int64_t nt, double *res)
{
#ifdef WT_HAVE_AVX2_PATH
    if (wt_use_avx2 > 0) {
        SUFFIX(group_pairs_avx2)(D, K2, vi, vd, nv, cj, cd, nt, res);
        return;
    }
#endif
    SUFFIX(group_pairs_generic)(D, K2, vi, vd, nv, cj, cd, nt, res);
}

/* sum over the runs r of sum_k pw[k] L4[(rs[r] + k) * 4 + 0..3] (k over the run's rl[r]
 * consecutive pixels; pw consecutive across runs): contiguous loads, no pixel indices. */
#undef WT_PIXEL_RUNS_BODY
#define WT_PIXEL_RUNS_BODY                                                               \
    wt_v4d s0 = {0.0, 0.0, 0.0, 0.0}, s1 = s0, s2 = s0, s3 = s0;                         \
    for (int64_t r = 0; r < nr; ++r) {                                                   \
        const TYPE *l = L4 + (size_t)rs[r] * 4;                                          \
        const int64_t len = rl[r];                                                       \
        int64_t k = 0;                                                                   \
        for (; k + 3 < len; k += 4) {                                                    \
            wt_v4d x0, x1, x2, x3;                                                       \
            WT_LOAD4(x0, l + 4 * k);                                                     \
            WT_LOAD4(x1, l + 4 * k + 4);                                                 \
            WT_LOAD4(x2, l + 4 * k + 8);                                                 \
            WT_LOAD4(x3, l + 4 * k + 12);                                                \
            s0 += pw[k] * x0;                                                            \
            s1 += pw[k + 1] * x1;                                                        \
            s2 += pw[k + 2] * x2;                                                        \
            s3 += pw[k + 3] * x3;                                                        \
        }                                                                                \
        for (; k < len; ++k) {                                                           \
            wt_v4d x0;                                                                   \
            WT_LOAD4(x0, l + 4 * k);                                                     \
            s0 += pw[k] * x0;                                                            \
        }                                                                                \
        pw += len;                                                                       \
    }                                                                                    \
    s0 += s1 + (s2 + s3);                                                                \
    __builtin_memcpy(res, &s0, sizeof s0);

#if defined(__GNUC__) && (defined(__x86_64__) || defined(__i386__))
__attribute__((target("avx2,fma")))
static void SUFFIX(pixel_runs_avx2)(const TYPE *L4, const int32_t *rs, const int32_t *rl,
                                    int64_t nr, const double *pw, double *res)
{
    WT_PIXEL_RUNS_BODY
}
#endif

static void SUFFIX(pixel_runs_generic)(const TYPE *L4, const int32_t *rs, const int32_t *rl,
                                       int64_t nr, const double *pw, double *res)
{
    WT_PIXEL_RUNS_BODY
}

static inline void SUFFIX(pixel_runs)(const TYPE *L4, const int32_t *rs, const int32_t *rl,
                                      int64_t nr, const double *pw, double *res)
{
#ifdef WT_HAVE_AVX2_PATH
    if (wt_use_avx2 > 0) {
        SUFFIX(pixel_runs_avx2)(L4, rs, rl, nr, pw, res);
        return;
    }
#endif
    SUFFIX(pixel_runs_generic)(L4, rs, rl, nr, pw, res);
}

int SUFFIX(wt_split_groups)(size_t G, size_t K2, const int64_t *gv,
                            const int64_t *gt, const int64_t *gr, const int32_t *vi,
                            const double *vd, const int32_t *cj, const double *cd,
                            const int32_t *rs, const int32_t *rl, const int64_t *rw,
                            const double *pw, const TYPE *D,
                            const TYPE *L4, double *res, int num_threads, int64_t *work)
{
    int64_t total = 0;
    if (K2 < 1) return WT_ERR_BLOCK;
    if (num_threads < 1) num_threads = 1;
    wt_detect_avx2();
    /* static chunks keep each thread on consecutive groups: one face's rows of D at a time */
    #pragma omp parallel for num_threads(num_threads) schedule(static, 256) reduction(+:total)
    for (size_t g = 0; g < G; ++g) {
        double acc[4] = {0.0, 0.0, 0.0, 0.0}, sv[4];
        const int64_t t0 = gt[2 * g], t1 = gt[2 * g + 1];
        const int64_t a0 = gv[2 * g], a1 = gv[2 * g + 1];
        if (t1 > t0 && a1 > a0) {
            SUFFIX(group_pairs)(D, K2, vi + a0, vd + a0, a1 - a0, cj + t0, cd + t0, t1 - t0, sv);
            for (int c = 0; c < 4; ++c) acc[c] += sv[c];
            total += (a1 - a0) * (t1 - t0);
        }
        const int64_t r0 = gr[2 * g], r1 = gr[2 * g + 1];
        if (r1 > r0) {
            SUFFIX(pixel_runs)(L4, rs + r0, rl + r0, r1 - r0, pw + rw[r0], sv);
            for (int c = 0; c < 4; ++c) acc[c] += sv[c];
            total += rw[r1] - rw[r0];
        }
        for (int c = 0; c < 4; ++c) res[g * 4 + c] = acc[c];
    }
    *work = total;
    return WT_OK;
}
