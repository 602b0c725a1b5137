/* Sorted emission: the tensor's entries straight into lexicographic COO order.
 *
 * Keys are index_0 << (logN (d-1)) | ... | index_{d-1}.  A counting pass
 * histograms index_0 (one bucket per first index); the emission pass then
 * scatters each entry's low key bits and value into its bucket; finally each
 * bucket (small enough for cache) is LSD-radix sorted on the low bits and
 * decoded into coords and data.  Both passes split the combinations the same
 * way between threads, so each thread owns a fixed sub-range of every bucket.
 */
#ifdef _OPENMP
#include <omp.h>
#endif
#include <stdlib.h>
#include <string.h>
#include "wt_binding.h"
#include "wt_combo_private.h"
#include "wt_status.h"
#include "wt_threads.h"

#define RADIX_BITS 11
#define RADIX_SIZE (1u << RADIX_BITS)

/* LSD radix sort of n pairs on the low `bits` bits; result ends in (k, v). */
static void lsd_sort(uint64_t *k, double *v, uint64_t *k2, double *v2, size_t n, int bits,
                     size_t *hist)
{
    if (n < 2) return;
    if (n <= 32) {             /* insertion sort for tiny buckets */
        for (size_t i = 1; i < n; ++i) {
            uint64_t key = k[i];
            double val = v[i];
            size_t j = i;
            while (j > 0 && k[j - 1] > key) { k[j] = k[j - 1]; v[j] = v[j - 1]; --j; }
            k[j] = key;
            v[j] = val;
        }
        return;
    }
    uint64_t *ks = k, *kd = k2;
    double *vs = v, *vd = v2;
    for (int shift = 0; shift < bits; shift += RADIX_BITS) {
        const uint64_t mask = RADIX_SIZE - 1;
        memset(hist, 0, RADIX_SIZE * sizeof(size_t));
        for (size_t i = 0; i < n; ++i) hist[(ks[i] >> shift) & mask]++;
        if (hist[(ks[0] >> shift) & mask] == n) continue;
        size_t sum = 0;
        for (size_t b = 0; b < RADIX_SIZE; ++b) { size_t h = hist[b]; hist[b] = sum; sum += h; }
        for (size_t i = 0; i < n; ++i) {
            size_t o = hist[(ks[i] >> shift) & mask]++;
            kd[o] = ks[i];
            vd[o] = vs[i];
        }
        uint64_t *tk = ks; ks = kd; kd = tk;
        double *tv = vs; vs = vd; vd = tv;
    }
    if (ks != k) {
        memcpy(k, ks, n * sizeof(uint64_t));
        memcpy(v, vs, n * sizeof(double));
    }
}

static int nthreads(void)
{
    return wt_get_threads();
}

static int thread_id(void)
{
#ifdef _OPENMP
    return omp_get_thread_num();
#else
    return 0;
#endif
}

int wt_emit_sorted(const wt_branch_store *st, const wt_combos *cb, int logN, size_t count,
                   int64_t *coords, double *data)
{
    /* The first coordinate row doubles as the key buffer and data as the value
     * buffer: each bucket's keys are decoded in place, so no scratch copy of
     * the tensor is ever allocated. */
    uint64_t *keys = (uint64_t *)coords;
    double *vals = data;
    const int d = st->d;
    const int low_bits = logN * (d - 1);
    const size_t nbucket = (size_t)1 << logN;
    const uint64_t low_mask = low_bits >= 64 ? ~(uint64_t)0 : (((uint64_t)1 << low_bits) - 1);
    const uint64_t idx_mask = ((uint64_t)1 << logN) - 1;
    /* Threads only pay off on large emissions. */
    const int nt = count > WT_PARALLEL_MIN ? nthreads() : 1;
    const size_t ncombo = cb->ncombo;
    const size_t n1d = (size_t)1 << st->log2n;
    size_t maxr = 1, maxc = 1;
    for (size_t c = 0; c < ncombo; ++c) {
        size_t r = wt__combo_rows(st, cb, c), k = wt__combo_cols(st, cb, c);
        if (r > maxr) maxr = r;
        if (k > maxc) maxc = k;
    }
    size_t *hist = calloc((size_t)nt * nbucket, sizeof(size_t));   /* per-thread counts -> cursors */
    size_t *start = calloc(nbucket + 1, sizeof(size_t));
    if (!hist || !start) { free(hist); free(start); return WT_ERR_NOMEM; }
    int status = WT_OK;
    for (int pass = 0; pass < 2; ++pass) {
        #pragma omp parallel num_threads(nt)
        {
            const int me = thread_id();
            size_t *h = hist + (size_t)me * nbucket;
            uint64_t *rk = malloc(maxr * sizeof(uint64_t)), *ck = malloc(maxc * sizeof(uint64_t));
            double *rv = malloc(maxr * sizeof(double)), *cv = malloc(maxc * sizeof(double));
            size_t *scratch = malloc(3 * n1d * sizeof(size_t));
            if (!rk || !ck || !rv || !cv || !scratch) {
                #pragma omp atomic write
                status = WT_ERR_NOMEM;
            } else {
                #pragma omp for schedule(static)
                for (size_t c = 0; c < ncombo; ++c) {
                    if (pass == 0) {
                        wt__combo_first_counts(st, cb, c, logN, h, scratch, n1d);
                        continue;
                    }
                    size_t nc = 0;
                    const size_t nr = wt__combo_parts(st, cb, c, logN, rk, rv, ck, cv, &nc);
                    for (size_t r = 0; r < nr; ++r) {
                        const uint64_t a = rk[r];
                        const double av = rv[r];
                        for (size_t k = 0; k < nc; ++k) {
                            const uint64_t key = a + ck[k];
                            const size_t o = h[key >> low_bits]++;
                            keys[o] = key & low_mask;
                            vals[o] = av * cv[k];
                        }
                    }
                }
            }
            free(rk); free(ck); free(rv); free(cv); free(scratch);
        }
        if (status != WT_OK) break;
        if (pass == 0) {
            /* Bucket b, thread t starts at start[b] + sum_{t' < t} count[t'][b]. */
            size_t pos = 0;
            for (size_t b = 0; b < nbucket; ++b) {
                start[b] = pos;
                for (int t = 0; t < nt; ++t) {
                    size_t cnt = hist[(size_t)t * nbucket + b];
                    hist[(size_t)t * nbucket + b] = pos;
                    pos += cnt;
                }
            }
            start[nbucket] = pos;
            if (pos != count) { status = WT_ERR_BLOCK; break; }
        }
    }
    free(hist);
    if (status != WT_OK) { free(start); return status; }
    size_t maxb = 1;
    for (size_t b = 0; b < nbucket; ++b)
        if (start[b + 1] - start[b] > maxb) maxb = start[b + 1] - start[b];
    #pragma omp parallel num_threads(nt)
    {
        size_t *rh = malloc(RADIX_SIZE * sizeof(size_t));
        uint64_t *sk = malloc(maxb * sizeof(uint64_t));
        double *sv = malloc(maxb * sizeof(double));
        if (!rh || !sk || !sv) {
            #pragma omp atomic write
            status = WT_ERR_NOMEM;
        } else {
            #pragma omp for schedule(dynamic, 16)
            for (size_t b = 0; b < nbucket; ++b) {
                const size_t s0 = start[b], n = start[b + 1] - s0;
                if (n == 0) continue;
                lsd_sort(keys + s0, vals + s0, sk, sv, n, low_bits, rh);
                for (size_t i = 0; i < n; ++i) {
                    const uint64_t key = keys[s0 + i];
                    for (int f = 1; f < d; ++f)
                        coords[(size_t)f * count + s0 + i] =
                            (int64_t)((key >> (logN * (d - 1 - f))) & idx_mask);
                    coords[s0 + i] = (int64_t)b;
                }
            }
        }
        free(rh); free(sk); free(sv);
    }
    free(start);
    return status;
}

/* Sorted emission by first index (issue 24): every first index i is one independent task.
 * Its entries are expanded from the branches with the residue index (only the branch
 * entries that slide onto i are visited: csrc/wt_binding.c wt__fixed_parts) into a
 * cache-resident buffer and LSD-sorted by counting passes over the indices d-1 .. 1 (N bins
 * each), then written sequentially, with streaming stores, into the final coords and data.  The
 * tensor is written once, at its final place: no global scatter, no scratch copy of it. */
#if defined(__SSE2__) && defined(__x86_64__)
#include <emmintrin.h>
static inline void stream64(void *p, int64_t v) { _mm_stream_si64((long long *)p, (long long)v); }
static inline void stream_fence(void) { _mm_sfence(); }
#else
static inline void stream64(void *p, int64_t v) { memcpy(p, &v, sizeof v); }
static inline void stream_fence(void) {}
#endif
int wt_emit_sorted_first(const wt_branch_store *st, const wt_combos *cb, int logN,
                         const wt_residue_index *rix, const int64_t *pptr,
                         const int64_t *pair_combo, size_t count, int64_t *coords, double *data)
{
    const int d = st->d;
    if (d < 2 || d > WT_MAX_ORDER) return WT_ERR_ORDER;
    const size_t N = (size_t)1 << logN;
    const int low_bits = logN * (d - 1);           /* key bits below the first index */
    const uint64_t low_mask = ((uint64_t)1 << low_bits) - 1;
    const uint64_t idx_mask = (uint64_t)N - 1;
    size_t *start = malloc((N + 1) * sizeof(size_t));
    if (!start) return WT_ERR_NOMEM;
    /* Counting: entries of each first index and the largest part of any combination. */
    size_t maxpart = 1;
    for (size_t c = 0; c < cb->ncombo; ++c) {
        size_t r = (size_t)st->bcount[cb->rbranch[c]];
        size_t k = cb->cbranch[c] >= 0 ? (size_t)st->bcount[cb->cbranch[c]] : 1;
        if (r > maxpart) maxpart = r;
        if (k > maxpart) maxpart = k;
    }
    const int nt = count > WT_PARALLEL_MIN ? nthreads() : 1;
    #pragma omp parallel for num_threads(nt) schedule(static)
    for (size_t i = 0; i < N; ++i) {
        size_t s = 0;
        for (int64_t p = pptr[i]; p < pptr[i + 1]; ++p) {
            size_t nr = 0, nc = 0;
            wt__fixed_parts(st, cb, (size_t)pair_combo[p], logN, 0, (int64_t)i, rix, &nr, &nc,
                            NULL, NULL, NULL, NULL);
            s += nr * nc;
        }
        start[i + 1] = s;
    }
    start[0] = 0;
    size_t maxb = 1;
    for (size_t i = 0; i < N; ++i) {
        if (start[i + 1] > maxb) maxb = start[i + 1];
        start[i + 1] += start[i];
    }
    if (start[N] != count) { free(start); return WT_ERR_BLOCK; }
    int status = WT_OK;
    #pragma omp parallel num_threads(nt)
    {
        uint64_t *bk = malloc(maxb * sizeof(uint64_t)), *sk = malloc(maxb * sizeof(uint64_t));
        double *bv = malloc(maxb * sizeof(double)), *sv = malloc(maxb * sizeof(double));
        uint64_t *rk = malloc(maxpart * sizeof(uint64_t)), *ck = malloc(maxpart * sizeof(uint64_t));
        double *rv = malloc(maxpart * sizeof(double)), *cv = malloc(maxpart * sizeof(double));
        size_t *jh = malloc((size_t)(d - 1) * (N + 1) * sizeof(size_t));
        size_t *rh = malloc(RADIX_SIZE * sizeof(size_t));
        if (!bk || !sk || !bv || !sv || !rk || !ck || !rv || !cv || !jh || !rh) {
            #pragma omp atomic write
            status = WT_ERR_NOMEM;
        } else {
            #pragma omp for schedule(dynamic, 4)
            for (size_t i = 0; i < N; ++i) {
                const size_t s0 = start[i], n = start[i + 1] - s0;
                if (n == 0) continue;
                size_t o = 0;
                for (int64_t p = pptr[i]; p < pptr[i + 1]; ++p) {
                    size_t nr = 0, nc = 0;
                    if (cb->cbranch[pair_combo[p]] < 0) {
                        /* No column part (1-D): the row keys are the entries' keys. */
                        wt__fixed_parts(st, cb, (size_t)pair_combo[p], logN, 0, (int64_t)i, rix,
                                        &nr, &nc, bk + o, bv + o, ck, cv);
                        o += nr;
                        continue;
                    }
                    wt__fixed_parts(st, cb, (size_t)pair_combo[p], logN, 0, (int64_t)i, rix, &nr,
                                    &nc, rk, rv, ck, cv);
                    for (size_t r = 0; r < nr; ++r) {
                        const uint64_t a = rk[r];
                        const double av = rv[r];
                        for (size_t q = 0; q < nc; ++q) {
                            bk[o] = a + ck[q];
                            bv[o] = av * cv[q];
                            ++o;
                        }
                    }
                }
                int64_t *c0 = coords + s0;
                double *dv = data + s0;
                if (o != n) {
                    #pragma omp atomic write
                    status = WT_ERR_BLOCK;
                    continue;
                }
                for (size_t e = 0; e < n; ++e) bk[e] &= low_mask;
                if (logN > 12 || n < N / 8) {
                    for (size_t e = 0; e < n; ++e) c0[e] = (int64_t)i;
                    /* Few entries for N bins (or wide indices): 11-bit radix passes, then
                     * decode. */
                    lsd_sort(bk, bv, sk, sv, n, low_bits, rh);
                    memcpy(dv, bv, n * sizeof(double));
                    for (int f = 1; f < d; ++f) {
                        int64_t *cf = coords + (size_t)f * count + s0;
                        const int sh = logN * (d - 1 - f);
                        for (size_t e = 0; e < n; ++e) cf[e] = (int64_t)((bk[e] >> sh) & idx_mask);
                    }
                    continue;
                }
                /* LSD over the indices d-1 .. 1, one stable counting pass of N bins each (all
                 * histograms from one read), alternating between the cache-resident buffers;
                 * then one sequential pass writes the final coords and data with streaming
                 * (non-temporal) stores: each output line is written once, never read. */
                memset(jh, 0, (size_t)(d - 1) * (N + 1) * sizeof(size_t));
                for (size_t e = 0; e < n; ++e) {
                    const uint64_t key = bk[e];
                    for (int f = 1; f < d; ++f)
                        jh[(size_t)(f - 1) * (N + 1) + ((key >> (logN * (d - 1 - f))) & idx_mask) + 1]++;
                }
                for (int f = 1; f < d; ++f) {
                    size_t *h = jh + (size_t)(f - 1) * (N + 1);
                    for (size_t j = 0; j < N; ++j) h[j + 1] += h[j];
                }
                uint64_t *ks = bk, *kd = sk;
                double *vs = bv, *vd = sv;
                for (int f = d - 1; f >= 1; --f) {
                    const int sh = logN * (d - 1 - f);
                    size_t *h = jh + (size_t)(f - 1) * (N + 1);
                    for (size_t e = 0; e < n; ++e) {
                        const size_t t = h[(ks[e] >> sh) & idx_mask]++;
                        kd[t] = ks[e];
                        vd[t] = vs[e];
                    }
                    uint64_t *tk = ks; ks = kd; kd = tk;
                    double *tv = vs; vs = vd; vd = tv;
                }
                for (size_t e = 0; e < n; ++e) stream64(c0 + e, (int64_t)i);
                for (size_t e = 0; e < n; ++e) {
                    int64_t bits;
                    memcpy(&bits, vs + e, sizeof bits);
                    stream64(dv + e, bits);
                }
                for (int f = 1; f < d; ++f) {
                    int64_t *cf = coords + (size_t)f * count + s0;
                    const int sh = logN * (d - 1 - f);
                    for (size_t e = 0; e < n; ++e)
                        stream64(cf + e, (int64_t)((ks[e] >> sh) & idx_mask));
                }
            }
        }
        stream_fence();
        free(bk); free(sk); free(bv); free(sv); free(rk); free(ck); free(rv); free(cv);
        free(jh); free(rh);
    }
    free(start);
    return status;
}
