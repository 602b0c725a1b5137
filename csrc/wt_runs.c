/* Sorted COO by construction (issue 24): no sort of the tensor's entries at all.
 *
 * Why it works.  Hold factor 0 at translation t = r + m * lift_a of a sliding branch (r the
 * residue, m the anchor step).  A branch entry e with t_e[ca] = r + q_e * lift_a slides onto t
 * by u = (m - q_e) mod nA, and every other factor f moves to
 *     t_f = (t_e[f] + u lift_f) mod n_f = (c_f + m lift_f) mod n_f,
 *     c_f = (t_e[f] - q_e lift_f) mod n_f          (n_f = nA lift_f),
 * so c_f depends on the entry only: the whole residue class moves by the same shift m lift_f.
 * Sorting each class once by (c_j, c_k) (the *run index* below, per branch entry, not per
 * tensor entry) therefore gives, for any t: one *group* per second index j, and within it the
 * third indices in sorted order up to one rotation (the entries with c_k >= n_k - shift come
 * first).  Explicit (interval) branches are the case nA = 1, m = 0: no rotation.
 *
 * Emission of the entries of one first index i (one task; threads take them in turn):
 *   1. over the combinations whose first block holds i: add each group's length to cnt[j]
 *      and mark j in a bitmap (2-D: a group is a row group times a column group);
 *   2. walk the bitmap in increasing j: j's entries go to [off[j], off[j] + cnt[j]) of i's
 *      output range, and the first two coordinate rows are written there sequentially;
 *   3. over the same combinations, in increasing block of the third factor (their k ranges
 *      are disjoint and increasing: 1-D and 2-D nonstandard blocks are contiguous), copy
 *      each group's run (rotated; 2-D: the outer product of a row and a column run, which is
 *      k-sorted because k = start + t_row side + t_col) to off[j] and advance it, in a
 *      per-thread buffer of i's range that is then copied out in one sequential pass.
 * Nothing is sorted or moved after it is placed.  Values
 * are the branch values (1-D) or the same row x column products as wt_emit_sorted_first,
 * so the result is bit-identical to it.
 */
#ifdef _OPENMP
#include <omp.h>
#endif
#include <stdlib.h>
#include <string.h>
#include "wt_binding.h"
#include "wt_status.h"
#include "wt_threads.h"
#ifdef __SSE2__
#include <emmintrin.h>
#endif

/* ek2 is read eight lanes at a time (run_rotated): room past its last run */
#define RUN_PAD 8

/* The run index of one (branch, held canonical position ca, second canonical position cj). */
typedef struct {
    int la;                    /* log2 lift of ca: residue classes 0 .. 2^la - 1 */
    int lj, lk;                /* log2 lift of cj, ck (ck unused for d = 2) */
    int64_t mj, mk;            /* n_j - 1, n_k - 1 */
    int64_t *sptr;             /* groups of class r: [sptr[r], sptr[r + 1]) */
    int32_t *gj;               /* group -> c_j */
    int64_t *gptr;             /* group -> entries [gptr[g], gptr[g + 1]) */
    /* Entries twice over, group by group: group g holds [2 gptr[g], 2 gptr[g + 1]), its run
     * followed by the same run with c_k + n_k.  A rotated run is then one contiguous slice,
     * [2 gptr[g] + s, + len) with k = ek2 + sk - n_k throughout (s: the entries that do not
     * wrap), so the emission copies each group in one straight loop: the groups hold ~5
     * entries on average (1-D n = 1024 db3^3), and two half-loops per group cost more in
     * mispredicted loop exits than the copying itself. */
    int32_t *ek2;              /* entry -> c_k (d = 3), doubled */
    double *ev2;               /* entry -> value, doubled */
} run_index;

static void run_free(run_index *x)
{
    free(x->sptr); free(x->gj); free(x->gptr); free(x->ek2); free(x->ev2);
}

static int slide_log(const wt_branch_store *st, int64_t b)
{
    const int32_t a = st->banchor[b];
    return a < 0 ? st->log2n : st->bscale[b * st->d + a];
}

typedef struct { uint64_t key; int64_t e; } keyed;

/* Sorts a[0..n) by key (stable LSD radix on the low `bits` bits, 8 per pass; insertion sort
 * for short arrays): a branch's entries, so this runs once per branch and ordering, and must
 * stay cheap next to the tensor's emission (qsort here cost as much as the emission). */
static void sort_keyed(keyed *a, keyed *tmp, size_t n, int bits)
{
    if (n <= 48) {
        for (size_t i = 1; i < n; ++i) {
            keyed x = a[i];
            size_t j = i;
            while (j > 0 && a[j - 1].key > x.key) { a[j] = a[j - 1]; --j; }
            a[j] = x;
        }
        return;
    }
    size_t run = 1;            /* already in order (a branch whose held factor is its anchor,
                                * in canonical order: the branch's own order): nothing to do */
    while (run < n && a[run - 1].key <= a[run].key) ++run;
    if (run == n) return;
    keyed *src = a, *dst = tmp;
    size_t h[256];
    for (int sh = 0; sh < bits; sh += 8) {
        memset(h, 0, sizeof h);
        for (size_t i = 0; i < n; ++i) h[(src[i].key >> sh) & 255]++;
        if (h[(src[0].key >> sh) & 255] == n) continue;      /* one bucket: nothing moves */
        size_t sum = 0;
        for (int b = 0; b < 256; ++b) { size_t c = h[b]; h[b] = sum; sum += c; }
        for (size_t i = 0; i < n; ++i) dst[h[(src[i].key >> sh) & 255]++] = src[i];
        keyed *t = src; src = dst; dst = t;
    }
    if (src != a) memcpy(a, src, n * sizeof(keyed));
}

static int run_build(const wt_branch_store *st, int64_t b, int ca, int cj, run_index *x)
{
    const int d = st->d, J = st->log2n;
    const int ck = d == 3 ? 3 - ca - cj : cj;
    const int32_t *sc = st->bscale + b * d;
    const int sA = slide_log(st, b);
    memset(x, 0, sizeof(*x));
    x->la = sA - sc[ca];
    x->lj = sA - sc[cj];
    x->lk = sA - sc[ck];
    x->mj = ((int64_t)1 << (J - sc[cj])) - 1;
    x->mk = ((int64_t)1 << (J - sc[ck])) - 1;
    const int bj = J - sc[cj], bk = d == 3 ? J - sc[ck] : 0;
    const int64_t E = st->bcount[b], nres = (int64_t)1 << x->la;
    const int32_t *tr = st->trans + st->bstart[b] * d;
    const double *v = st->vals + st->bstart[b];
    keyed *ke = malloc((size_t)(E ? 2 * E : 1) * sizeof(keyed));
    x->sptr = malloc((size_t)(nres + 1) * sizeof(int64_t));
    x->gj = malloc((size_t)(E ? E : 1) * sizeof(int32_t));
    x->gptr = malloc((size_t)(E + 1) * sizeof(int64_t));
    x->ek2 = malloc((size_t)(2 * E + RUN_PAD) * sizeof(int32_t));
    x->ev2 = malloc((size_t)(E ? 2 * E : 1) * sizeof(double));
    if (!ke || !x->sptr || !x->gj || !x->gptr || !x->ek2 || !x->ev2) {
        free(ke); run_free(x); return WT_ERR_NOMEM;
    }
    /* the runs below fill [0, 2E); only the padding the eight-lane compare reads past them
     * needs a value */
    memset(x->ek2 + 2 * E, 0, RUN_PAD * sizeof(int32_t));
    for (int64_t e = 0; e < E; ++e) {
        const int32_t *t = tr + e * d;
        const int64_t r = t[ca] & (nres - 1), q = t[ca] >> x->la;
        const uint64_t vj = (uint64_t)((t[cj] - (q << x->lj)) & x->mj);
        const uint64_t vk = d == 3 ? (uint64_t)((t[ck] - (q << x->lk)) & x->mk) : 0;
        ke[e].key = ((uint64_t)r << (bj + bk)) | (vj << bk) | vk;
        ke[e].e = e;
    }
    sort_keyed(ke, ke + E, (size_t)E, x->la + bj + bk);
    int64_t ng = 0, r = 0;
    x->sptr[0] = 0;
    for (int64_t e = 0; e < E; ++e) {
        const uint64_t key = ke[e].key;
        const int64_t re = (int64_t)(key >> (bj + bk));
        const int32_t vj = (int32_t)((key >> bk) & (uint64_t)x->mj);
        while (r < re) x->sptr[++r] = ng;
        if (e == 0 || ng == x->sptr[r] || x->gj[ng - 1] != vj) {
            x->gj[ng] = vj;
            x->gptr[ng++] = e;
        }
    }
    while (r < nres) x->sptr[++r] = ng;
    x->gptr[ng] = E;
    for (int64_t g = 0; g < ng; ++g) {
        const int64_t a0 = x->gptr[g], len = x->gptr[g + 1] - a0;
        int32_t *k2 = x->ek2 + 2 * a0;
        double *v2 = x->ev2 + 2 * a0;
        for (int64_t t = 0; t < len; ++t) {
            const int32_t k = (int32_t)(ke[a0 + t].key & (uint64_t)x->mk);
            const double val = v[ke[a0 + t].e];
            k2[t] = k;
            k2[len + t] = k + (int32_t)(x->mk + 1);
            v2[t] = v2[len + t] = val;
        }
    }
    free(ke);
    return WT_OK;
}

/* One part (row or column) of a combination with its held factor at translation t. */
typedef struct {
    const run_index *x;
    int64_t r;                 /* t's residue class */
    int64_t g0, g1;            /* its groups */
    int64_t sj, sk;            /* shifts of c_j, c_k */
} part;

/* The class and shifts of t (no read of the run index's arrays). */
static inline void part_shift(const run_index *x, int64_t t, part *p)
{
    const int64_t m = t >> x->la;
    p->x = x;
    p->r = t & (((int64_t)1 << x->la) - 1);
    p->sj = (m << x->lj) & x->mj;
    p->sk = (m << x->lk) & x->mk;
}

static inline void part_groups(part *p)
{
    p->g0 = p->x->sptr[p->r];
    p->g1 = p->x->sptr[p->r + 1];
}

static inline void part_at(const run_index *x, int64_t t, part *p)
{
    part_shift(x, t, p);
    part_groups(p);
}

static inline int64_t part_count(const part *p)
{
    return p->x->gptr[p->g1] - p->x->gptr[p->g0];
}

/* Start, in the doubled arrays, of group g's run rotated by sk: past its entries that do not
 * wrap (c_k + sk <= n_k - 1), counted without a data-dependent exit. */
static inline int64_t run_rotated(const run_index *x, int64_t g, int64_t sk)
{
    const int64_t a0 = x->gptr[g], len = x->gptr[g + 1] - a0, lim = x->mk + 1 - sk;
    const int32_t *k = x->ek2 + 2 * a0;
#ifdef __SSE2__
    if (len < 8) {
        /* the run is sorted, so its entries below lim are a prefix: one compare of eight
         * lanes (ek2 is padded by RUN_PAD; lanes past the run are masked off) */
        const __m128i l4 = _mm_set1_epi32((int32_t)lim);
        const __m128i lo = _mm_cmplt_epi32(_mm_loadu_si128((const __m128i *)k), l4);
        const __m128i hi = _mm_cmplt_epi32(_mm_loadu_si128((const __m128i *)(k + 4)), l4);
        const unsigned below = ((unsigned)_mm_movemask_ps(_mm_castsi128_ps(lo))
                                | ((unsigned)_mm_movemask_ps(_mm_castsi128_ps(hi)) << 4))
                               & ((1u << len) - 1);
        return 2 * a0 + __builtin_ctz(~below);
    }
#endif
    int64_t s = 0;
    for (int64_t t = 0; t < len; ++t) s += k[t] < lim;
    return 2 * a0 + s;
}

typedef struct {
    int64_t r1, m1, c1;        /* factor 1: rstart, mult, cstart */
    int64_t r2, m2, c2;        /* factor 2 */
    part row, col;
    int has_col;
} combo_at;

static inline int64_t group_j(const combo_at *z, int64_t gr, int64_t gc)
{
    const int64_t tr = (z->row.x->gj[gr] + z->row.sj) & z->row.x->mj;
    const int64_t tc = z->has_col ? ((z->col.x->gj[gc] + z->col.sj) & z->col.x->mj) : 0;
    return (z->r1 + tr) * z->m1 + z->c1 + tc;
}

int wt_emit_runs(const wt_branch_store *st, const wt_combos *cb, int logN, size_t nblocks,
                 const int64_t *bfirst, const int64_t *bptr, const int64_t *bcombo, int nfaces,
                 size_t count, int64_t *coords, double *data)
{
    const int d = st->d;
    if (d != 2 && d != 3) return WT_ERR_ORDER;
    if (nfaces < 1) return WT_ERR_BLOCK;
    const size_t N = (size_t)1 << logN, nc = cb->ncombo, total = count * (size_t)nfaces;
    if (bfirst[0] != 0 || (size_t)bfirst[nblocks] != N || (size_t)bptr[nblocks] > nc)
        return WT_ERR_BLOCK;
    /* Run indices: one per (branch, ca, cj) that a row or column part uses. */
    int64_t nbr = 0;
    for (size_t c = 0; c < nc; ++c) {
        if (cb->rbranch[c] + 1 > nbr) nbr = cb->rbranch[c] + 1;
        if (cb->cbranch[c] + 1 > nbr) nbr = cb->cbranch[c] + 1;
    }
    int64_t *slot = malloc((size_t)(nbr * d * d + 1) * sizeof(int64_t));
    int64_t *rx = malloc(2 * (nc ? nc : 1) * sizeof(int64_t));   /* combo -> row, col index */
    if (!slot || !rx) { free(slot); free(rx); return WT_ERR_NOMEM; }
    for (int64_t s = 0; s < nbr * d * d; ++s) slot[s] = -1;
    int64_t nx = 0;
    for (size_t c = 0; c < nc; ++c) {
        for (int part_no = 0; part_no < 2; ++part_no) {
            const int64_t b = part_no ? cb->cbranch[c] : cb->rbranch[c];
            const int32_t *pm = (part_no ? cb->cperm : cb->rperm) + c * d;
            if (b < 0) { rx[2 * c + 1] = -1; continue; }
            int64_t *s = slot + (b * d + pm[0]) * d + pm[1];
            if (*s < 0) *s = nx++;
            rx[2 * c + part_no] = *s;
        }
    }
    run_index *xs = calloc((size_t)(nx ? nx : 1), sizeof(run_index));
    int64_t *which = malloc((size_t)(nx ? nx : 1) * 3 * sizeof(int64_t));
    size_t *start = malloc((N + 1) * sizeof(size_t));
    int64_t *order = malloc(N * sizeof(int64_t));
    int64_t *blk_of = malloc(N * sizeof(int64_t));          /* first index -> its block */
    if (!xs || !which || !start || !order || !blk_of) {
        free(slot); free(rx); free(xs); free(which); free(start); free(order); free(blk_of);
        return WT_ERR_NOMEM;
    }
    for (int64_t b = 0; b < nbr; ++b)
        for (int a = 0; a < d; ++a)
            for (int j = 0; j < d; ++j) {
                const int64_t s = slot[(b * d + a) * d + j];
                if (s >= 0) { which[3 * s] = b; which[3 * s + 1] = a; which[3 * s + 2] = j; }
            }
    free(slot);
    const int nt = total > WT_PARALLEL_MIN ? wt_get_threads() : 1;
    int status = WT_OK;
    /* a few dozen run indices of very different sizes: one per task */
    #pragma omp parallel for num_threads(nt) schedule(dynamic, 1)
    for (int64_t s = 0; s < nx; ++s) {
        int s2 = run_build(st, which[3 * s], (int)which[3 * s + 1], (int)which[3 * s + 2], xs + s);
        if (s2 != WT_OK) {
            #pragma omp atomic write
            status = s2;
        }
    }
    free(which);
    if (status != WT_OK) goto done;
    /* Entries of each first index: sum over its combinations of |row class| x |column class|.
     * By first index, not by block: the blocks' sizes grow by powers of two, so a static
     * split of the blocks left one thread with nearly all the indices. */
    for (size_t blk = 0; blk < nblocks; ++blk)
        for (int64_t i = bfirst[blk]; i < bfirst[blk + 1]; ++i) blk_of[i] = (int64_t)blk;
    #pragma omp parallel for num_threads(nt) schedule(dynamic, 64)
    for (int64_t i = 0; i < (int64_t)N; ++i) {
        const size_t blk = (size_t)blk_of[i];
        size_t n = 0;
        for (int64_t p = bptr[blk]; p < bptr[blk + 1]; ++p) {
            const size_t c = (size_t)bcombo[p];
            const int has_col = cb->cbranch[c] >= 0;
            const int64_t rs = cb->rstart[c * d], mu = cb->mult[c * d];
            const int64_t cs = has_col ? cb->cstart[c * d] : 0;
            part pr, pc;
            part_at(xs + rx[2 * c], (i - cs) / mu - rs, &pr);
            size_t k = (size_t)part_count(&pr);
            if (has_col) {
                part_at(xs + rx[2 * c + 1], (i - cs) % mu, &pc);
                k *= (size_t)part_count(&pc);
            }
            n += k;
        }
        start[i + 1] = n;
    }
    start[0] = 0;
    for (size_t i = 0; i < N; ++i) start[i + 1] += start[i];
    if (start[N] != count) { status = WT_ERR_BLOCK; goto done; }
    /* Task order: within each block, translations in bit-reversed order (separately for the
     * row and the column translation in 2-D), so that consecutive tasks hold t in the same
     * residue class modulo every lift and read the same part of the run indices, which do
     * not fit in cache (1-D n = 1024: ~17 MB). */
    for (size_t blk = 0; blk < nblocks; ++blk) {
        const int64_t f0 = bfirst[blk], nb = bfirst[blk + 1] - f0;
        const int64_t side = bptr[blk + 1] > bptr[blk] ? cb->mult[(size_t)bcombo[bptr[blk]] * d] : 1;
        int ls = 0, lb = 0;
        while (((int64_t)1 << ls) < side) ++ls;
        while (((int64_t)1 << lb) < nb) ++lb;
        const int lr = lb - ls;
        for (int64_t q = 0; q < nb; ++q) {
            const int64_t a = q >> ls, b = q & (((int64_t)1 << ls) - 1);
            int64_t ra = 0, rb = 0;
            for (int k = 0; k < lr; ++k) ra |= ((a >> k) & 1) << (lr - 1 - k);
            for (int k = 0; k < ls; ++k) rb |= ((b >> k) & 1) << (ls - 1 - k);
            order[f0 + q] = f0 + ((ra << ls) | rb);
        }
    }
    size_t most = 1;                       /* the largest first index's entry count */
    for (size_t i = 0; i < N; ++i)
        if (start[i + 1] - start[i] > most) most = start[i + 1] - start[i];
    #pragma omp parallel num_threads(nt)
    {
        size_t *cnt = calloc(N, sizeof(size_t)), *off = malloc(N * sizeof(size_t));
        uint64_t *bits = calloc(N / 64 + 1, sizeof(uint64_t));
        combo_at *zs = malloc((size_t)(bptr[nblocks] > 0 ? bptr[nblocks] : 1) * sizeof(combo_at));
        /* Step 3 scatters each group's run to its j's place: into these per-thread buffers
         * (a first index's entries: at most ~0.4 MB, cache-resident and reused from task to
         * task), copied out sequentially afterwards.  Scattered stores straight into the
         * output missed the cache on every group (~5 entries each) and stalled on them. */
        int64_t *kst = d == 3 ? malloc(most * sizeof(int64_t)) : NULL;
        double *vst = malloc(most * sizeof(double));
        if (!cnt || !off || !bits || !zs || (d == 3 && !kst) || !vst) {
            #pragma omp atomic write
            status = WT_ERR_NOMEM;
        } else {
            #pragma omp for schedule(dynamic, 4)
            for (size_t task = 0; task < N; ++task) {
                const size_t i = (size_t)order[task];
                const size_t s0 = start[i], n = start[i + 1] - s0;
                if (n == 0) continue;
                const size_t blk = (size_t)blk_of[i];
                const int64_t p0 = bptr[blk], p1 = bptr[blk + 1];
                /* 1. group sizes per second index.  Every combination reads its own run
                 * index at a place that changes from task to task, and these first reads
                 * missed the cache and stalled in turn; so all are found first, with each
                 * next level of the index requested ahead (class -> groups -> runs). */
                for (int64_t p = p0; p < p1; ++p) {
                    const size_t c = (size_t)bcombo[p];
                    combo_at *z = zs + (p - p0);
                    const int64_t *rs = cb->rstart + c * d, *mu = cb->mult + c * d;
                    const int64_t *cs = cb->cstart + c * d;
                    z->has_col = cb->cbranch[c] >= 0;
                    const int64_t c0 = z->has_col ? cs[0] : 0;
                    z->r1 = rs[1]; z->m1 = mu[1]; z->c1 = z->has_col ? cs[1] : 0;
                    if (d == 3) { z->r2 = rs[2]; z->m2 = mu[2]; z->c2 = z->has_col ? cs[2] : 0; }
                    part_shift(xs + rx[2 * c], ((int64_t)i - c0) / mu[0] - rs[0], &z->row);
                    __builtin_prefetch(z->row.x->sptr + z->row.r);
                    if (z->has_col) {
                        part_shift(xs + rx[2 * c + 1], ((int64_t)i - c0) % mu[0], &z->col);
                        __builtin_prefetch(z->col.x->sptr + z->col.r);
                    }
                }
                for (int64_t p = p0; p < p1; ++p) {
                    combo_at *z = zs + (p - p0);
                    part_groups(&z->row);
                    __builtin_prefetch(z->row.x->gptr + z->row.g0);
                    __builtin_prefetch(z->row.x->gj + z->row.g0);
                    if (z->has_col) {
                        part_groups(&z->col);
                        __builtin_prefetch(z->col.x->gptr + z->col.g0);
                        __builtin_prefetch(z->col.x->gj + z->col.g0);
                    }
                }
                for (int64_t p = p0; p < p1; ++p) {
                    const combo_at *z = zs + (p - p0);
                    const run_index *X = z->row.x;
                    if (z->row.g0 < z->row.g1) {
                        __builtin_prefetch(X->ek2 + 2 * X->gptr[z->row.g0]);
                        __builtin_prefetch(X->ev2 + 2 * X->gptr[z->row.g0]);
                    }
                    for (int64_t gr = z->row.g0; gr < z->row.g1; ++gr) {
                        const size_t lr = (size_t)(X->gptr[gr + 1] - X->gptr[gr]);
                        if (!z->has_col) {
                            const int64_t j = group_j(z, gr, 0);
                            cnt[j] += lr;
                            bits[j >> 6] |= (uint64_t)1 << (j & 63);
                            continue;
                        }
                        const run_index *Y = z->col.x;
                        for (int64_t gc = z->col.g0; gc < z->col.g1; ++gc) {
                            const int64_t j = group_j(z, gr, gc);
                            cnt[j] += lr * (size_t)(Y->gptr[gc + 1] - Y->gptr[gc]);
                            bits[j >> 6] |= (uint64_t)1 << (j & 63);
                        }
                    }
                }
                /* 2. ranges in increasing j; the first two coordinate rows */
                int64_t *c0 = coords + s0, *c1 = coords + total + s0;
                for (size_t e = 0; e < n; ++e) c0[e] = (int64_t)i;
                size_t pos = 0;
                for (size_t w = 0; w <= (N - 1) / 64; ++w) {
                    uint64_t word = bits[w];
                    bits[w] = 0;
                    while (word) {
                        const size_t j = w * 64 + (size_t)__builtin_ctzll(word);
                        word &= word - 1;
                        const size_t m = cnt[j];
                        off[j] = pos;
                        for (size_t e = 0; e < m; ++e) c1[pos + e] = (int64_t)j;
                        pos += m;
                        cnt[j] = 0;
                    }
                }
                if (pos != n) {
                    #pragma omp atomic write
                    status = WT_ERR_BLOCK;
                    continue;
                }
                /* 3. the runs, in increasing block of the last factor for each j */
                int64_t *ck_out = kst;
                double *vals_out = vst;
                for (int64_t p = p0; p < p1; ++p) {
                    const combo_at *z = zs + (p - p0);
                    const run_index *X = z->row.x;
                    /* k = (r2 + c_k) m2 + c2, c_k = ek2 + sk - n_k on a rotated slice */
                    const int64_t kbase = (z->r2 + z->row.sk - (X->mk + 1)) * z->m2 + z->c2;
                    for (int64_t gr = z->row.g0; gr < z->row.g1; ++gr) {
                        const int64_t a0 = X->gptr[gr], la = X->gptr[gr + 1] - a0;
                        if (!z->has_col) {
                            const int64_t j = group_j(z, gr, 0);
                            const size_t o = off[j];
                            if (d == 2) { vals_out[o] = X->ev2[2 * a0]; off[j] = o + 1; continue; }
                            const int64_t S = run_rotated(X, gr, z->row.sk);
                            const int32_t *restrict kk = X->ek2 + S;
                            const double *restrict vv = X->ev2 + S;
                            int64_t *restrict kout = ck_out + o;
                            double *restrict vout = vals_out + o;
                            if (z->m2 == 1)         /* 1-D: k = start + c_k */
                                for (int64_t t = 0; t < la; ++t) {
                                    kout[t] = kbase + kk[t];
                                    vout[t] = vv[t];
                                }
                            else
                                for (int64_t t = 0; t < la; ++t) {
                                    kout[t] = kbase + (int64_t)kk[t] * z->m2;
                                    vout[t] = vv[t];
                                }
                            off[j] = o + (size_t)la;
                            continue;
                        }
                        const run_index *Y = z->col.x;
                        const int64_t Sa = d == 3 ? run_rotated(X, gr, z->row.sk) : 2 * a0;
                        for (int64_t gc = z->col.g0; gc < z->col.g1; ++gc) {
                            const int64_t j = group_j(z, gr, gc);
                            const int64_t b0 = Y->gptr[gc], lb = Y->gptr[gc + 1] - b0;
                            size_t o = off[j];
                            if (d == 2) {
                                vals_out[o] = X->ev2[2 * a0] * Y->ev2[2 * b0];
                                off[j] = o + 1;
                                continue;
                            }
                            const int64_t Sb = run_rotated(Y, gc, z->col.sk);
                            const int32_t *restrict kb = Y->ek2 + Sb;
                            const double *restrict vb = Y->ev2 + Sb;
                            const int64_t cbase = z->col.sk - (Y->mk + 1);
                            for (int64_t e = 0; e < la; ++e) {
                                const int64_t krow = kbase + (int64_t)X->ek2[Sa + e] * z->m2 + cbase;
                                const double av = X->ev2[Sa + e];
                                int64_t *restrict kout = ck_out + o;
                                double *restrict vout = vals_out + o;
                                for (int64_t f = 0; f < lb; ++f) {
                                    kout[f] = krow + kb[f];
                                    vout[f] = av * vb[f];
                                }
                                o += (size_t)lb;
                            }
                            off[j] = o;
                        }
                    }
                }
                if (d == 3) memcpy(coords + 2 * total + s0, kst, n * sizeof(int64_t));
                memcpy(data + s0, vst, n * sizeof(double));
                /* Other cube faces: the same entries, indices offset by face * N. */
                for (int f = 1; f < nfaces; ++f) {
                    const size_t fo = (size_t)f * count;
                    const int64_t add = (int64_t)((size_t)f * N);
                    for (int q = 0; q < d; ++q) {
                        const int64_t *src = coords + (size_t)q * total + s0;
                        int64_t *dst = coords + (size_t)q * total + fo + s0;
                        for (size_t e = 0; e < n; ++e) dst[e] = src[e] + add;
                    }
                    memcpy(data + fo + s0, data + s0, n * sizeof(double));
                }
            }
        }
        free(cnt); free(off); free(bits); free(zs); free(kst); free(vst);
    }
done:
    for (int64_t s = 0; s < nx; ++s) run_free(xs + s);
    free(xs); free(rx); free(start); free(order); free(blk_of);
    return status;
}
