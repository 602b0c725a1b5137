/* Type template of the "split" route's kernels (see wt_relight.h): instantiated for double
 * and float storage of the dense coarse block D by wt_instantiate.h.  Sums are in double. */
int SUFFIX(wt_haar_coarse_block)(size_t n, size_t C, size_t K2, const double *L,
                                 const double *uy, const double *ux, TYPE *D, int num_threads)
{
    if (n < 1 || (n & (n - 1)) != 0) return WT_ERR_SIZE;
    if (C < 1 || K2 < 1) return WT_ERR_BLOCK;
    const size_t m = n * n;
    const size_t ngroups = (K2 + WT_SPLIT_GROUP - 1) / WT_SPLIT_GROUP;
    const long ntasks = (long)(6 * ngroups);
    int status = WT_OK;
    if (num_threads < 1) num_threads = 1;
    #pragma omp parallel num_threads(num_threads)
    {
        double *buf = malloc(m * WT_SPLIT_GROUP * C * sizeof(double));
        if (!buf) {
            #pragma omp atomic write
            status = WT_ERR_NOMEM;
        } else {
            #pragma omp for schedule(dynamic, 1)
            for (long t = 0; t < ntasks; ++t) {
                const size_t f = (size_t)t / ngroups, g = (size_t)t % ngroups;
                const size_t j0 = g * WT_SPLIT_GROUP;
                const size_t q = (K2 - j0 < WT_SPLIT_GROUP) ? K2 - j0 : WT_SPLIT_GROUP;
                const size_t W = q * C;
                const double *Lf = L + f * m * C;
                for (size_t y = 0; y < n; ++y)
                    for (size_t x = 0; x < n; ++x) {
                        const double *l = Lf + (y * n + x) * C;
                        double *b = buf + (y * n + x) * W;
                        for (size_t k = 0; k < q; ++k) {
                            const double u = uy[(j0 + k) * n + y] * ux[(j0 + k) * n + x];
                            for (size_t c = 0; c < C; ++c) b[k * C + c] = u * l[c];
                        }
                    }
                TYPE *Df = D + f * m * K2 * C + j0 * C;
                const size_t rs = K2 * C;             /* stride between Haar functions in D */
                for (size_t s = n; s > 1; s >>= 1) {
                    const size_t h = s >> 1, base = h * h;
                    for (size_t ky = 0; ky < h; ++ky)
                        for (size_t kx = 0; kx < h; ++kx) {
                            const double *a = buf + ((2 * ky) * s + 2 * kx) * W;
                            const double *b = a + W, *cc = a + s * W, *d = cc + W;
                            const size_t il = ky * h + kx;
                            TYPE *oh = Df + (base + il) * rs;
                            TYPE *ov = Df + (2 * base + il) * rs;
                            TYPE *od = Df + (3 * base + il) * rs;
                            double *ap = buf + il * W;   /* in place: never ahead of a read */
                            for (size_t w = 0; w < W; ++w) {
                                const double s0 = a[w] + b[w], s1 = cc[w] + d[w];
                                const double d0 = a[w] - b[w], d1 = cc[w] - d[w];
                                oh[w] = (TYPE)(0.5 * (s0 - s1));
                                ov[w] = (TYPE)(0.5 * (d0 + d1));
                                od[w] = (TYPE)(0.5 * (d0 - d1));
                                ap[w] = 0.5 * (s0 + s1);
                            }
                        }
                }
                for (size_t w = 0; w < W; ++w) Df[w] = (TYPE)buf[w];
            }
        }
        free(buf);
    }
    return status;
}

/* sum_q w[q] * row[(j[q] - off) * 4 + 0..3]: one 4-lane load and multiply-add per pair
 * (AVX2 where the CPU has it, chosen at run time; SSE2 pairs otherwise). */

#undef WT_COARSE_ROW4_BODY
#define WT_COARSE_ROW4_BODY                                                              \
    wt_v4d s0 = {0.0, 0.0, 0.0, 0.0}, s1 = s0, s2 = s0, s3 = s0;                         \
    int64_t q = 0;                                                                       \
    for (; q + 3 < len; q += 4) {                                                        \
        wt_v4d r0, r1, r2, r3;                                                           \
        WT_LOAD4(r0, row + (size_t)(j[q] - off) * 4);                \
        WT_LOAD4(r1, row + (size_t)(j[q + 1] - off) * 4);            \
        WT_LOAD4(r2, row + (size_t)(j[q + 2] - off) * 4);            \
        WT_LOAD4(r3, row + (size_t)(j[q + 3] - off) * 4);            \
        s0 += w[q] * r0;                                                                 \
        s1 += w[q + 1] * r1;                                                             \
        s2 += w[q + 2] * r2;                                                             \
        s3 += w[q + 3] * r3;                                                             \
    }                                                                                    \
    for (; q < len; ++q) {                                                               \
        wt_v4d r0;                                                                       \
        WT_LOAD4(r0, row + (size_t)(j[q] - off) * 4);                \
        s0 += w[q] * r0;                                                                 \
    }                                                                                    \
    s0 += s1 + (s2 + s3);                                                                \
    __builtin_memcpy(res, &s0, sizeof s0);

#if defined(__GNUC__) && (defined(__x86_64__) || defined(__i386__))
__attribute__((target("avx2,fma")))
static void SUFFIX(coarse_row4_avx2)(const TYPE *row, const int32_t *j, const double *w,
                             int64_t len, int64_t off, double *res)
{
    WT_COARSE_ROW4_BODY
}
#endif

static void SUFFIX(coarse_row4_generic)(const TYPE *row, const int32_t *j, const double *w,
                                int64_t len, int64_t off, double *res)
{
    WT_COARSE_ROW4_BODY
}


/* (vectors cross the dispatch only through memory: the two paths' ABIs differ) */
static inline void SUFFIX(coarse_row4)(const TYPE *row, const int32_t *j, const double *w,
                               int64_t len, int64_t off, double *res)
{
#ifdef WT_HAVE_AVX2_PATH
    if (wt_use_avx2 > 0) {
        SUFFIX(coarse_row4_avx2)(row, j, w, len, off, res);
        return;
    }
#endif
    SUFFIX(coarse_row4_generic)(row, j, w, len, off, res);
}

int SUFFIX(wt_bilinear_split)(size_t P, size_t C, size_t CD, size_t N, size_t m, size_t K2,
                      const int64_t *vp, const int64_t *vi, const double *vd,
                      const int64_t *cp, const int32_t *cj, const double *cd,
                      const TYPE *D,
                      const int64_t *fp, const int64_t *fq, const double *fdv,
                      const int64_t *qp, const int32_t *qi, const double *qd,
                      double *out, int num_threads, int64_t *pairs)
{
    int status = WT_OK;
    int64_t total = 0;
    if (C < 1 || CD < C || m < 1 || K2 < 1) return WT_ERR_BLOCK;
    if (num_threads < 1) num_threads = 1;
    wt_detect_avx2();
    #pragma omp parallel num_threads(num_threads) reduction(+:total)
    {
        double *buf = calloc(N + 1, sizeof(double));
        double *acc = calloc(2 * C + 2, sizeof(double));
        unsigned char *hit = calloc(N + 1, 1);
        if (!buf || !acc || !hit) {
            #pragma omp atomic write
            status = WT_ERR_NOMEM;
        } else {
            double *ai = acc + C + 1;
            #pragma omp for schedule(dynamic, 32)
            for (size_t p = 0; p < P; ++p) {
                for (size_t c = 0; c < C; ++c) acc[c] = 0.0;
                /* coarse columns: one lookup in D per (i, j) pair on the same face */
                int64_t t0 = cp[p], t1 = cp[p], tend = cp[p + 1];
                int64_t face = -1;
                for (int64_t a = vp[p]; a < vp[p + 1]; ++a) {
                    const int64_t f = vi[a] / (int64_t)m;
                    if (f != face) {
                        face = f;
                        t0 = t1;
                        while (t0 < tend && cj[t0] / (int64_t)K2 < f) ++t0;
                        t1 = t0;
                        while (t1 < tend && cj[t1] / (int64_t)K2 == f) ++t1;
                    }
                    if (t1 == t0) continue;
                    total += t1 - t0;
                    const TYPE *row = D + (size_t)vi[a] * K2 * CD;
                    const int64_t off = f * (int64_t)K2;
                    if (CD == 4) {
                        double sv[4];
                        SUFFIX(coarse_row4)(row, cj + t0, cd + t0, t1 - t0, off, sv);
                        for (size_t c = 0; c < C; ++c) acc[c] += vd[a] * sv[c];
                    } else {
                        for (size_t c = 0; c < C; ++c) ai[c] = 0.0;
                        for (int64_t q = t0; q < t1; ++q) {
                            const TYPE *r = row + (size_t)(cj[q] - off) * CD;
                            const double w = cd[q];
                            for (size_t c = 0; c < C; ++c) ai[c] += w * r[c];
                        }
                        for (size_t c = 0; c < C; ++c) acc[c] += vd[a] * ai[c];
                    }
                }
                /* fine columns: scan each column of the sparse part, V_p scattered */
                if (fp[p + 1] > fp[p]) {
                    for (int64_t a = vp[p]; a < vp[p + 1]; ++a) {
                        buf[vi[a]] = vd[a];
                        hit[vi[a]] = 1;
                    }
                    for (int64_t q = fp[p]; q < fp[p + 1]; ++q) {
                        const double t = fdv[q];
                        const int64_t col = fq[q];
                        total += qp[col + 1] - qp[col];
                        for (int64_t e = qp[col]; e < qp[col + 1]; ++e) {
                            if (!hit[qi[e]]) continue;
                            const double w = t * buf[qi[e]];
                            const double *r = qd + (size_t)e * C;
                            for (size_t c = 0; c < C; ++c) acc[c] += w * r[c];
                        }
                    }
                    for (int64_t a = vp[p]; a < vp[p + 1]; ++a) {
                        buf[vi[a]] = 0.0;
                        hit[vi[a]] = 0;
                    }
                }
                for (size_t c = 0; c < C; ++c) out[p * C + c] = acc[c];
            }
        }
        free(buf);
        free(acc);
        free(hit);
    }
    *pairs = total;
    return status;
}

int SUFFIX(wt_bilinear_split_rows)(size_t P, size_t C, size_t CD, size_t N, size_t m,
                                   size_t K2, const int64_t *ip, const int32_t *iv,
                                   const double *ivd, const int64_t *tfs, const int32_t *cj,
                                   const double *cd, const TYPE *D, double *out,
                                   int num_threads, int64_t *pairs)
{
    int status = WT_OK;
    int64_t total = 0;
    if (C < 1 || CD < C || CD != 4 || m < 1 || K2 < 1) return WT_ERR_BLOCK;
    if (num_threads < 1) num_threads = 1;
    wt_detect_avx2();
    for (size_t k = 0; k < P * C; ++k) out[k] = 0.0;
    #pragma omp parallel num_threads(num_threads) reduction(+:total)
    {
        double *mine = calloc(P * C + 1, sizeof(double));
        if (!mine) {
            #pragma omp atomic write
            status = WT_ERR_NOMEM;
        } else {
            #pragma omp for schedule(dynamic, 64)
            for (size_t i = 0; i < N; ++i) {
                if (ip[i + 1] == ip[i]) continue;
                const size_t f = i / m;
                const TYPE *row = D + i * K2 * CD;     /* stays in L1 for all its vertices */
                const int64_t off = (int64_t)(f * K2);
                for (int64_t a = ip[i]; a < ip[i + 1]; ++a) {
                    const size_t p = (size_t)iv[a];
                    const int64_t t0 = tfs[p * 7 + f], t1 = tfs[p * 7 + f + 1];
                    if (t1 == t0) continue;
                    total += t1 - t0;
                    double sv[4];
                    SUFFIX(coarse_row4)(row, cj + t0, cd + t0, t1 - t0, off, sv);
                    for (size_t c = 0; c < C; ++c) mine[p * C + c] += ivd[a] * sv[c];
                }
            }
            #pragma omp critical
            for (size_t k = 0; k < P * C; ++k) out[k] += mine[k];
        }
        free(mine);
    }
    *pairs = total;
    return status;
}
