/* Explicit (interval) branches assembled from the branch kernel's parts
 * (wavetensor/_interval_slide.py): the sliding part is slid over its anchor's interior
 * translations, a held part's held factors take their function's translation, every entry
 * with an unheld factor that is not interior is left out (another part holds it), the rest is
 * pruned at drop, and each key's kept entries are sorted lexicographically.  One key per task;
 * a key's parts are contiguous.  Doing this in numpy cost ten times the kernel itself at
 * 1-D n = 1024 with long filters (12 M raw entries, a dozen passes over them). */
#ifdef _OPENMP
#include <omp.h>
#endif
#include <math.h>
#include <stdlib.h>
#include <string.h>
#include "wt_binding.h"
#include "wt_status.h"
#include "wt_threads.h"

typedef struct { uint64_t code; double v; } coded;

/* Stable LSD radix sort of a[0..m) by code (8 bits per pass, `bits` bits). */
static void sort_coded(coded *a, coded *tmp, size_t m, int bits)
{
    coded *src = a, *dst = tmp;
    size_t h[256];
    for (int sh = 0; sh < bits; sh += 8) {
        memset(h, 0, sizeof h);
        for (size_t i = 0; i < m; ++i) h[(src[i].code >> sh) & 255]++;
        if (m == 0 || h[(src[0].code >> sh) & 255] == m) continue;
        size_t sum = 0;
        for (int b = 0; b < 256; ++b) { const size_t c = h[b]; h[b] = sum; sum += c; }
        for (size_t i = 0; i < m; ++i) dst[h[(src[i].code >> sh) & 255]++] = src[i];
        coded *t = src; src = dst; dst = t;
    }
    if (src != a) memcpy(a, src, m * sizeof(coded));
}

int wt_held_assemble(const wt_held_parts *p, size_t nkeys, const int64_t *key_part,
                     const int64_t *key_room, int64_t *key_kept, int64_t *key_cand,
                     double *key_max, double *key_sumsq, int32_t *out_trans, double *out_vals)
{
    const int d = p->d;
    const int64_t n = p->n;
    if (d < 2 || d > WT_MAX_ORDER || n < 2 || (n & (n - 1))) return WT_ERR_SIZE;
    int logn = 0;
    while (((int64_t)1 << logn) < n) ++logn;
    if (logn * d > 63) return WT_ERR_OVERFLOW;
    size_t room = 1;                                 /* the largest key's upper bound */
    for (size_t k = 0; k < nkeys; ++k)
        if ((size_t)(key_room[k + 1] - key_room[k]) > room)
            room = (size_t)(key_room[k + 1] - key_room[k]);
    int status = WT_OK;
    const int nt = nkeys > 1 ? wt_get_threads() : 1;
    #pragma omp parallel num_threads(nt)
    {
        coded *buf = malloc(2 * room * sizeof(coded));
        if (!buf) {
            #pragma omp atomic write
            status = WT_ERR_NOMEM;
        } else {
            #pragma omp for schedule(dynamic, 1)
            for (size_t k = 0; k < nkeys; ++k) {
                const size_t cap = (size_t)(key_room[k + 1] - key_room[k]);
                size_t kept = 0, cand = 0;
                double worst = 0.0, sumsq = 0.0;
                int full = 0;
                for (int64_t b = key_part[k]; b < key_part[k + 1] && !full; ++b) {
                    const int32_t *sc = p->scale + b * d;
                    const int64_t *fx = p->fixed + b * d, *it = p->item + b * d;
                    const int a = p->anchor[b];
                    /* a sliding part goes over its anchor's interior translations; a held
                     * part is its own single copy */
                    const int slides = p->held[b] == 0;
                    const int64_t m0 = slides ? p->inner_off[it[a]] : 0;
                    const int64_t m1 = slides ? p->inner_off[it[a] + 1] : 1;
                    for (int64_t e = p->start[b]; e < p->start[b + 1] && !full; ++e) {
                        const int32_t *t = p->trans + e * d;
                        const double v = p->vals[e];
                        for (int64_t s = m0; s < m1; ++s) {
                            uint64_t code = 0;
                            int ok = 1;
                            for (int q = 0; q < d; ++q) {
                                int64_t tq;
                                if (fx[q] >= 0) {
                                    tq = fx[q];
                                } else {
                                    tq = t[q];
                                    if (slides)
                                        tq = (tq + (p->inner_all[s] << (sc[a] - sc[q])))
                                             & ((n >> sc[q]) - 1);
                                    ok &= p->mask_all[p->mask_off[it[q]] + tq] != 0;
                                }
                                code = (code << logn) | (uint64_t)tq;
                            }
                            if (!ok) continue;
                            ++cand;
                            if (fabs(v) > p->drop) {
                                if (kept == cap) { full = 1; break; }
                                buf[kept].code = code;
                                buf[kept++].v = v;
                            } else {
                                if (fabs(v) > worst) worst = fabs(v);
                                sumsq += v * v;
                            }
                        }
                    }
                }
                if (full) {                  /* the caller's room was not an upper bound */
                    #pragma omp atomic write
                    status = WT_ERR_BLOCK;
                    continue;
                }
                sort_coded(buf, buf + room, kept, logn * d);
                int32_t *ot = out_trans + key_room[k] * d;
                double *ov = out_vals + key_room[k];
                const uint64_t mask = ((uint64_t)1 << logn) - 1;
                for (size_t i = 0; i < kept; ++i) {
                    uint64_t c = buf[i].code;
                    for (int q = d - 1; q >= 0; --q) {
                        ot[i * d + q] = (int32_t)(c & mask);
                        c >>= logn;
                    }
                    ov[i] = buf[i].v;
                }
                key_kept[k] = (int64_t)kept;
                key_cand[k] = (int64_t)cand;
                key_max[k] = worst;
                key_sumsq[k] = sumsq;
            }
        }
        free(buf);
    }
    return status;
}
