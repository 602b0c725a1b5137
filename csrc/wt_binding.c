/* Branch computation (hierarchy + sliding + stencil) and tensor emission. */
#include <math.h>
#include <stdlib.h>
#include <string.h>
#include "wt_binding.h"
#include "wt_combo_private.h"
#include "wt_status.h"
#include "wt_threads.h"

/* Every modulus here is the grid size or a block size and every divisor a translation step:
 * powers of two, so the residue is a mask and the floor division an arithmetic shift (the
 * 64-bit divisions they replace were most of the overlap walk's time). */
/* Prototype row q of a branch: a row of protos, or rows[q] when the caller passes pointers. */
static inline const double *proto_row(const wt_branch_spec *s, int q)
{
    return s->rows ? s->rows[q] : s->protos + (size_t)q * s->n;
}

static inline int64_t posmod(int64_t a, int64_t m) { return a & (m - 1); }
static inline int64_t floorshift(int64_t a, int sh) { return a >> sh; }

/* Arc [start, start + len) on the circle of n points (len <= n). */
typedef struct { int64_t start, len; } arc;

static int arcs_meet(arc a, arc b, int64_t n)
{
    if (a.len + b.len > n) return 1;
    int64_t d = posmod(b.start - a.start, n);
    return d < a.len || d > n - b.len;
}

typedef struct {
    size_t count, cap;
    int32_t *trans;
    double *vals;
    int d;
} growbuf;

static int grow_push(growbuf *g, const int64_t *t, double v)
{
    if (g->count == g->cap) {
        size_t cap = g->cap ? 2 * g->cap : 16;    /* most held interval branches keep a few */
        int32_t *nt = realloc(g->trans, cap * (size_t)g->d * sizeof(int32_t));
        if (!nt) return WT_ERR_NOMEM;
        g->trans = nt;
        double *nv = realloc(g->vals, cap * sizeof(double));
        if (!nv) return WT_ERR_NOMEM;
        g->vals = nv;
        g->cap = cap;
    }
    for (int q = 0; q < g->d; ++q) g->trans[g->count * (size_t)g->d + q] = (int32_t)t[q];
    g->vals[g->count++] = v;
    return WT_OK;
}

/* The integral for one configuration of translations t[]. */
static double branch_value(const wt_branch_spec *s, const int64_t *t, uint64_t *ops)
{
    const int d = s->d;
    const int64_t n = (int64_t)s->n, mask = n - 1;
    int nar = 0;
    for (int q = 1; q < d; ++q)
        if (s->sup_len[q] < s->sup_len[nar]) nar = q;
    const int64_t y0 = s->sup_lo[nar] + (t[nar] << s->scale[nar]);
    const int64_t ylen = s->sup_len[nar];
    const double *g[WT_MAX_ORDER];
    int64_t base[WT_MAX_ORDER];
    double total = 0.0;
    for (int q = 0; q < d; ++q) g[q] = proto_row(s, q);
    for (size_t k = 0; k < s->nstencil; ++k) {
        const int64_t *off = s->st_off + k * (size_t)(d - 1);
        const int64_t lnar = nar == 0 ? 0 : off[nar - 1];
        for (int q = 0; q < d; ++q) {
            const int64_t lq = q == 0 ? 0 : off[q - 1];
            /* g_q evaluated at p + l_q with p = y - l_nar:  proto_q[y + l_q - l_nar - t_q step_q] */
            base[q] = lq - lnar - (t[q] << s->scale[q]);
        }
        double acc = 0.0;
        /* The sum runs over y in order, in segments between the points where one factor's
         * samples wrap around the period (at most one per factor, as ylen <= n), each read
         * through plain pointers: the same products added in the same order as a masked
         * index per sample (bit-identical), at half the cost. */
        int64_t cut[WT_MAX_ORDER + 2];
        int ncut = 0;
        cut[ncut++] = 0;
        for (int q = 0; q < d; ++q) {
            const int64_t w = n - ((y0 + base[q]) & mask);
            if (w < ylen) cut[ncut++] = w;
        }
        cut[ncut++] = ylen;
        for (int a = 1; a < ncut; ++a)         /* insertion sort of <= 6 cut points */
            for (int b = a; b > 0 && cut[b - 1] > cut[b]; --b) {
                const int64_t tmp = cut[b]; cut[b] = cut[b - 1]; cut[b - 1] = tmp;
            }
        for (int c = 0; c + 1 < ncut; ++c) {
            const int64_t a0 = cut[c], len = cut[c + 1] - a0;
            if (len <= 0) continue;
            const double *p[WT_MAX_ORDER];
            for (int q = 0; q < d; ++q) p[q] = g[q] + ((y0 + a0 + base[q]) & mask);
            switch (d) {
            case 2:
                for (int64_t y = 0; y < len; ++y) acc += p[0][y] * p[1][y];
                break;
            case 3:
                for (int64_t y = 0; y < len; ++y) acc += p[0][y] * p[1][y] * p[2][y];
                break;
            default:
                for (int64_t y = 0; y < len; ++y) acc += p[0][y] * p[1][y] * p[2][y] * p[3][y];
                break;
            }
        }
        total += s->st_w[k] * acc;
    }
    *ops += (uint64_t)s->nstencil * (uint64_t)ylen * (uint64_t)(d - 1);
    return s->factor * total;
}

static arc placed_arc(const wt_branch_spec *s, int q, int64_t t, int64_t n)
{
    arc a;
    a.len = s->sup_len[q] + 2 * s->st_radius;
    if (a.len > n) a.len = n;
    a.start = posmod(s->sup_lo[q] + (t << s->scale[q]) - s->st_radius, n);
    return a;
}

/* Discrete-mode configurations are evaluated BATCH at a time: the products of each are
 * formed first (no dependency between samples, so they vectorise), then the BATCH sums are
 * accumulated interleaved, each in its own accumulator in sample order.  Every value is the
 * same sum of the same products in the same order as branch_value's (bit-identical), but
 * the additions of BATCH independent chains overlap instead of each waiting for the last
 * (the latency of one chain of additions bounded most of a 1-D build). */
#define BATCH 4

typedef struct {
    const wt_branch_spec *s;
    growbuf *out;
    wt_branch_result *res;
    int order[WT_MAX_ORDER];   /* functions in placement order; order[0] = anchor */
    int64_t t[WT_MAX_ORDER];
    arc arcs[WT_MAX_ORDER];
    int nbatch;                /* configurations waiting in bt (discrete mode only) */
    int64_t bt[BATCH][WT_MAX_ORDER];
    double *prod;              /* BATCH x ylen products, or NULL: evaluate one at a time */
    int nar;                   /* the narrowest function: every sum runs over its support */
} walker;

static int keep_value(walker *w, const int64_t *t, double v)
{
    const wt_branch_spec *s = w->s;
    w->res->computed++;
    double a = fabs(v);
    if (a > s->drop) return grow_push(w->out, t, v);
    if (a > w->res->max_dropped) w->res->max_dropped = a;
    w->res->sumsq_dropped += v * v;
    return WT_OK;
}

/* Products of configuration t over the narrowest support, in sample order, into out. */
static void batch_products(const wt_branch_spec *s, int nar, const int64_t *t, double *out)
{
    const int d = s->d;
    const int64_t n = (int64_t)s->n, mask = n - 1;
    const int64_t y0 = s->sup_lo[nar] + (t[nar] << s->scale[nar]), ylen = s->sup_len[nar];
    int64_t base[WT_MAX_ORDER], cut[WT_MAX_ORDER + 2];
    int ncut = 0;
    for (int q = 0; q < d; ++q) base[q] = -(t[q] << s->scale[q]);
    cut[ncut++] = 0;
    for (int q = 0; q < d; ++q) {
        const int64_t wq = n - ((y0 + base[q]) & mask);
        if (wq < ylen) cut[ncut++] = wq;
    }
    cut[ncut++] = ylen;
    for (int a = 1; a < ncut; ++a)
        for (int b = a; b > 0 && cut[b - 1] > cut[b]; --b) {
            const int64_t tmp = cut[b]; cut[b] = cut[b - 1]; cut[b - 1] = tmp;
        }
    for (int c = 0; c + 1 < ncut; ++c) {
        const int64_t a0 = cut[c], len = cut[c + 1] - a0;
        if (len <= 0) continue;
        const double *p[WT_MAX_ORDER];
        for (int q = 0; q < d; ++q) p[q] = proto_row(s, q) + ((y0 + a0 + base[q]) & mask);
        double *o = out + a0;
        switch (d) {
        case 2: for (int64_t y = 0; y < len; ++y) o[y] = p[0][y] * p[1][y]; break;
        case 3: for (int64_t y = 0; y < len; ++y) o[y] = p[0][y] * p[1][y] * p[2][y]; break;
        default:
            for (int64_t y = 0; y < len; ++y) o[y] = p[0][y] * p[1][y] * p[2][y] * p[3][y];
            break;
        }
    }
}

static int flush_batch(walker *w)
{
    const wt_branch_spec *s = w->s;
    const int64_t ylen = s->sup_len[w->nar];
    const int m = w->nbatch;
    for (int k = 0; k < m; ++k) batch_products(s, w->nar, w->bt[k], w->prod + (size_t)k * ylen);
    for (int k = m; k < BATCH; ++k) memset(w->prod + (size_t)k * ylen, 0, ylen * sizeof(double));
    const double *p0 = w->prod, *p1 = p0 + ylen, *p2 = p1 + ylen, *p3 = p2 + ylen;
    double a0 = 0.0, a1 = 0.0, a2 = 0.0, a3 = 0.0;
    for (int64_t y = 0; y < ylen; ++y) {
        a0 += p0[y];
        a1 += p1[y];
        a2 += p2[y];
        a3 += p3[y];
    }
    const double acc[BATCH] = {a0, a1, a2, a3};
    w->nbatch = 0;
    for (int k = 0; k < m; ++k) {
        /* as branch_value: factor * (0 + w_0 * acc) */
        w->res->ops += (uint64_t)ylen * (uint64_t)(s->d - 1);
        double total = 0.0;
        total += s->st_w[0] * acc[k];
        const int st = keep_value(w, w->bt[k], s->factor * total);
        if (st != WT_OK) return st;
    }
    return WT_OK;
}

static int walk(walker *w, int depth)
{
    const wt_branch_spec *s = w->s;
    const int64_t n = (int64_t)s->n;
    if (depth == s->d) {
        if (w->prod) {
            memcpy(w->bt[w->nbatch++], w->t, sizeof w->t);
            return w->nbatch == BATCH ? flush_batch(w) : WT_OK;
        }
        return keep_value(w, w->t, branch_value(s, w->t, &w->res->ops));
    }
    const int q = w->order[depth];
    const int64_t nq = n >> s->scale[q];
    /* Enumerate translations of q whose arc meets the narrowest placed arc. */
    int ref = w->order[0];
    for (int k = 1; k < depth; ++k)
        if (w->arcs[w->order[k]].len < w->arcs[ref].len) ref = w->order[k];
    arc P = w->arcs[ref];
    int64_t qlen = s->sup_len[q] + 2 * s->st_radius;
    if (qlen > n) qlen = n;
    const int64_t qoff = s->sup_lo[q] - s->st_radius;
    int64_t tmin = floorshift(P.start - qlen - qoff, s->scale[q]) + 1;
    int64_t tmax = -floorshift(-(P.start + P.len - qoff), s->scale[q]) - 1;  /* ceil(...) - 1 */
    if (tmax - tmin + 1 >= nq) { tmin = 0; tmax = nq - 1; }
    for (int64_t tt = tmin; tt <= tmax; ++tt) {
        const int64_t tq = posmod(tt, nq);
        arc A = placed_arc(s, q, tq, n);
        int ok = 1;
        for (int k = 0; k < depth && ok; ++k)
            ok = arcs_meet(A, w->arcs[w->order[k]], n);
        if (!ok) continue;
        w->t[q] = tq;
        w->arcs[q] = A;
        int st = walk(w, depth + 1);
        if (st != WT_OK) return st;
    }
    return WT_OK;
}

int wt_branch_compute(const wt_branch_spec *s, wt_branch_result *res)
{
    memset(res, 0, sizeof(*res));
    if (s->d < 2 || s->d > WT_MAX_ORDER) return WT_ERR_ORDER;
    if (s->n < 2 || (s->n & (s->n - 1))) return WT_ERR_SIZE;
    if (s->anchor < 0 || s->anchor >= s->d) return WT_ERR_BLOCK;
    for (int q = 0; q < s->d; ++q) {
        if (s->scale[q] < 0 || ((size_t)1 << s->scale[q]) > s->n) return WT_ERR_BLOCK;
        if (s->sup_len[q] < 1 || s->sup_len[q] > (int64_t)s->n) return WT_ERR_BLOCK;
        if (s->scale[q] > s->scale[s->anchor]) return WT_ERR_BLOCK;
    }
    if (s->nstencil < 1 || s->st_radius < 0) return WT_ERR_STENCIL;
    growbuf out = {0, 0, NULL, NULL, s->d};
    walker w;
    memset(&w, 0, sizeof(w));
    w.s = s;
    w.out = &out;
    w.res = res;
    w.order[0] = s->anchor;
    for (int q = 0, k = 1; q < s->d; ++q)
        if (q != s->anchor) w.order[k++] = q;
    w.t[s->anchor] = 0;
    w.arcs[s->anchor] = placed_arc(s, s->anchor, 0, (int64_t)s->n);
    /* Batches where every sum is one stencil term with no offsets (discrete mode). */
    int nar = 0;
    for (int q = 1; q < s->d; ++q)
        if (s->sup_len[q] < s->sup_len[nar]) nar = q;
    w.nar = nar;
    int plain = s->nstencil == 1;
    for (int q = 0; q + 1 < s->d && plain; ++q) plain = s->st_off[q] == 0;
    w.prod = plain ? malloc((size_t)BATCH * (size_t)s->sup_len[nar] * sizeof(double)) : NULL;
    int st = walk(&w, 1);
    if (st == WT_OK && w.nbatch) st = flush_batch(&w);
    free(w.prod);
    if (st != WT_OK) {
        free(out.trans);
        free(out.vals);
        return st;
    }
    /* Hand back exactly what was kept: many small branches (the held interval ones) would
     * otherwise keep their buffers' slack alive together until the caller frees them. */
    if (out.count && out.count < out.cap) {
        int32_t *nt = realloc(out.trans, out.count * (size_t)s->d * sizeof(int32_t));
        double *nv = realloc(out.vals, out.count * sizeof(double));
        if (nt) out.trans = nt;
        if (nv) out.vals = nv;
    }
    res->count = out.count;
    res->trans = out.trans;
    res->vals = out.vals;
    return WT_OK;
}

int wt_branch_compute_many(size_t nb, int d, size_t n, const double *item_protos,
                           const int64_t *item_lo, const int64_t *item_len,
                           const int64_t *key_items, const int *key_scale, const int *anchors,
                           double factor, double drop, wt_branch_result *res)
{
    if (d < 2 || d > WT_MAX_ORDER) return WT_ERR_ORDER;
    for (size_t b = 0; b < nb; ++b) memset(res + b, 0, sizeof(*res));
    int status = WT_OK;
    /* One branch per task: their costs differ by orders of magnitude (a coarse anchor
     * overlaps every fine translation), so threads take them one at a time. */
    #pragma omp parallel for num_threads(nb > 8 ? wt_get_threads() : 1) schedule(dynamic, 1)
    for (size_t b = 0; b < nb; ++b) {
        int64_t lo[WT_MAX_ORDER], len[WT_MAX_ORDER], off[WT_MAX_ORDER] = {0, 0, 0, 0};
        const double *rows[WT_MAX_ORDER];
        const double one = 1.0;
        for (int q = 0; q < d; ++q) {
            const int64_t it = key_items[b * (size_t)d + q];
            rows[q] = item_protos + (size_t)it * n;      /* read in place: no copy per branch */
            lo[q] = item_lo[it];
            len[q] = item_len[it];
        }
        wt_branch_spec sp;
        sp.d = d;
        sp.n = n;
        sp.protos = NULL;
        sp.rows = rows;
        sp.scale = key_scale + b * (size_t)d;
        sp.sup_lo = lo;
        sp.sup_len = len;
        sp.anchor = anchors[b];
        sp.nstencil = 1;              /* discrete mode: one term, no offsets */
        sp.st_off = off;
        sp.st_w = &one;
        sp.st_radius = 0;
        sp.factor = factor;
        sp.drop = drop;
        const int st = wt_branch_compute(&sp, res + b);
        if (st != WT_OK) {
            #pragma omp atomic write
            status = st;
        }
    }
    if (status != WT_OK)
        for (size_t b = 0; b < nb; ++b) wt_branch_free(res + b);
    return status;
}

void wt_branch_free(wt_branch_result *res)
{
    free(res->trans);
    free(res->vals);
    res->trans = NULL;
    res->vals = NULL;
}

/* ------------------------------------------------------------------ emission */

/* Scale of branch b's sliding step: its anchor's level, or log2n for an explicit
 * branch (banchor < 0: every entry tabulated with all its translations, one copy;
 * interval bases, whose boundary functions are not translates of one another). */
static int slide_scale(const wt_branch_store *st, int64_t b)
{
    const int32_t a = st->banchor[b];
    return a < 0 ? st->log2n : st->bscale[b * st->d + a];
}

static uint64_t branch_size(const wt_branch_store *st, int64_t b)
{
    const int sA = slide_scale(st, b);
    return (uint64_t)st->bcount[b] << (st->log2n - sA);
}

int wt_emit_count(const wt_branch_store *st, const wt_combos *cb, uint64_t *total)
{
    uint64_t sum = 0;
    for (size_t c = 0; c < cb->ncombo; ++c) {
        uint64_t r = branch_size(st, cb->rbranch[c]);
        uint64_t k = cb->cbranch[c] >= 0 ? branch_size(st, cb->cbranch[c]) : 1;
        if (r && k > UINT64_MAX / r) return WT_ERR_OVERFLOW;
        if (sum > UINT64_MAX - r * k) return WT_ERR_OVERFLOW;
        sum += r * k;
    }
    *total = sum;
    return WT_OK;
}

/* Per-factor constants for sliding branch b under perm: where each factor's
 * translation sits in an entry, its lift (translation steps per anchor step),
 * its mask (translations mod the block size) and its key shift. */
typedef struct {
    int cpos[WT_MAX_ORDER], shift[WT_MAX_ORDER];
    int64_t lift[WT_MAX_ORDER], mask[WT_MAX_ORDER];
    int64_t nA;                   /* translations of the anchor */
} slide_plan;

static void plan_slide(const wt_branch_store *st, int64_t b, const int32_t *perm, int logN,
                       slide_plan *p)
{
    const int d = st->d;
    const int32_t *sc = st->bscale + b * d;
    const int sA = slide_scale(st, b);
    p->nA = 1L << (st->log2n - sA);
    for (int f = 0; f < d; ++f) {
        p->cpos[f] = perm[f];
        p->shift[f] = logN * (d - 1 - f);
        p->lift[f] = 1L << (sA - sc[perm[f]]);
        p->mask[f] = (1L << (st->log2n - sc[perm[f]])) - 1;
    }
}

static inline uint64_t slide_key(const slide_plan *p, int d, const int32_t *entry, int64_t u,
                          const int64_t *start, const int64_t *mult)
{
    uint64_t key = 0;
    for (int f = 0; f < d; ++f) {
        const int64_t t = (entry[p->cpos[f]] + u * p->lift[f]) & p->mask[f];
        key += (uint64_t)((start[f] + t) * mult[f]) << p->shift[f];
    }
    return key;
}

/* Expand branch b under permutation perm into partial keys and values:
 * pkey = sum_f ((start_f + t_f) * mult_f) << shift_f. */
static size_t expand(const wt_branch_store *st, int64_t b, const int32_t *perm,
                     const int64_t *start, const int64_t *mult, int logN,
                     uint64_t *pkey, double *pval)
{
    const int d = st->d;
    const int32_t *tr = st->trans + st->bstart[b] * d;
    const double *v = st->vals + st->bstart[b];
    const int64_t cnt = st->bcount[b];
    slide_plan p;
    plan_slide(st, b, perm, logN, &p);
    size_t o = 0;
    for (int64_t u = 0; u < p.nA; ++u)
        for (int64_t e = 0; e < cnt; ++e) {
            pkey[o] = slide_key(&p, d, tr + e * d, u, start, mult);
            pval[o++] = v[e];
        }
    return o;
}

static int emit_one(const wt_branch_store *st, const wt_combos *cb, size_t c, int logN,
                    uint64_t *keys, double *vals, uint64_t **ck, double **cv, size_t *colcap)
{
    const int d = st->d;
    static const int64_t ones[WT_MAX_ORDER] = {1, 1, 1, 1};
    const size_t nr = expand(st, cb->rbranch[c], cb->rperm + c * d, cb->rstart + c * d,
                             cb->mult + c * d, logN, keys, vals);
    if (cb->cbranch[c] < 0) return WT_OK;
    /* Column part: expand once, then take the outer sum of keys and the outer
     * product of values (separability). */
    const size_t nc = branch_size(st, cb->cbranch[c]);
    if (nc > *colcap) {
        free(*ck); free(*cv);
        *ck = malloc(nc * sizeof(uint64_t));
        *cv = malloc(nc * sizeof(double));
        *colcap = nc;
        if (!*ck || !*cv) { *colcap = 0; return WT_ERR_NOMEM; }
    }
    expand(st, cb->cbranch[c], cb->cperm + c * d, cb->cstart + c * d, ones, logN, *ck, *cv);
    /* Back to front, so each row entry is read before its slot is overwritten. */
    for (size_t r = nr; r-- > 0;) {
        const uint64_t rk = keys[r];
        const double rv = vals[r];
        uint64_t *kd = keys + r * nc;
        double *vd = vals + r * nc;
        const uint64_t *cks = *ck;
        const double *cvs = *cv;
        for (size_t k = 0; k < nc; ++k) {
            kd[k] = rk + cks[k];
            vd[k] = rv * cvs[k];
        }
    }
    return WT_OK;
}

int wt_emit(const wt_branch_store *st, const wt_combos *cb, int logN, uint64_t *keys, double *vals)
{
    const size_t nc = cb->ncombo;
    uint64_t *offs = malloc((nc + 1) * sizeof(uint64_t));
    if (!offs) return WT_ERR_NOMEM;
    offs[0] = 0;
    for (size_t c = 0; c < nc; ++c) {
        uint64_t r = branch_size(st, cb->rbranch[c]);
        uint64_t k = cb->cbranch[c] >= 0 ? branch_size(st, cb->cbranch[c]) : 1;
        offs[c + 1] = offs[c] + r * k;
    }
    int status = WT_OK;
    /* Threads only pay off on large emissions. */
    #pragma omp parallel if (offs[nc] > WT_PARALLEL_MIN)
    {
        uint64_t *ck = NULL;
        double *cv = NULL;
        size_t colcap = 0;
        #pragma omp for schedule(dynamic, 4)
        for (size_t c = 0; c < nc; ++c) {
            /* Empty combinations have no room reserved: skip them. */
            if (offs[c + 1] == offs[c]) continue;
            int s2 = emit_one(st, cb, c, logN, keys + offs[c], vals + offs[c], &ck, &cv, &colcap);
            if (s2 != WT_OK) {
                #pragma omp atomic write
                status = s2;
            }
        }
        free(ck);
        free(cv);
    }
    free(offs);
    return status;
}

size_t wt__combo_rows(const wt_branch_store *st, const wt_combos *cb, size_t c)
{
    return branch_size(st, cb->rbranch[c]);
}

size_t wt__combo_cols(const wt_branch_store *st, const wt_combos *cb, size_t c)
{
    return cb->cbranch[c] >= 0 ? branch_size(st, cb->cbranch[c]) : 1;
}

/* Row and column expansions of combination c; a combination without a column
 * part gets a single column entry (key 0, value 1).  Returns the row count
 * and sets *ncol (0 rows when the column part is empty). */
size_t wt__combo_parts(const wt_branch_store *st, const wt_combos *cb, size_t c, int logN,
                       uint64_t *rk, double *rv, uint64_t *ck, double *cv, size_t *ncol)
{
    static const int64_t ones[WT_MAX_ORDER] = {1, 1, 1, 1};
    const int d = st->d;
    if (cb->cbranch[c] >= 0) {
        *ncol = expand(st, cb->cbranch[c], cb->cperm + c * d, cb->cstart + c * d, ones, logN, ck, cv);
        if (*ncol == 0) return 0;
    } else {
        *ncol = 1;
        ck[0] = 0;
        cv[0] = 1.0;
    }
    return expand(st, cb->rbranch[c], cb->rperm + c * d, cb->rstart + c * d, cb->mult + c * d,
                  logN, rk, rv);
}

/* Histogram of factor 0's index over the entries of combination c, added to
 * hist, without expanding the entries: sliding by u * lift visits every
 * translation t = t_e (mod lift) of the block exactly once, so the count of t
 * is the number of branch entries with that residue; rows and columns are
 * independent, so the 2-D count is an outer product. */
static void part_counts(const wt_branch_store *st, int64_t b, int c0, size_t *cnt, size_t *res)
{
    const int d = st->d;
    const int32_t *sc = st->bscale + b * d;
    const int sA = slide_scale(st, b);
    const size_t lift = (size_t)1 << (sA - sc[c0]);
    const size_t nt = (size_t)1 << (st->log2n - sc[c0]);
    const int32_t *tr = st->trans + st->bstart[b] * d;
    memset(res, 0, lift * sizeof(size_t));
    for (int64_t e = 0; e < st->bcount[b]; ++e) res[(size_t)tr[e * d + c0] & (lift - 1)]++;
    for (size_t t = 0; t < nt; ++t) cnt[t] = res[t & (lift - 1)];
}

int wt__combo_first_counts(const wt_branch_store *st, const wt_combos *cb, size_t c, int logN,
                           size_t *hist, size_t *scratch, size_t n)
{
    const int d = st->d;
    const int shift = logN * (d - 1);
    size_t *rc = scratch, *cc = scratch + n, *res = scratch + 2 * n;
    const int64_t rb = cb->rbranch[c], kb = cb->cbranch[c];
    const int r0 = cb->rperm[c * d], k0 = cb->cperm[c * d];
    const size_t nr = (size_t)1 << (st->log2n - st->bscale[rb * d + r0]);
    size_t nk = 1;
    part_counts(st, rb, r0, rc, res);
    if (kb >= 0) {
        nk = (size_t)1 << (st->log2n - st->bscale[kb * d + k0]);
        part_counts(st, kb, k0, cc, res);
    } else {
        cc[0] = 1;
    }
    const int64_t rs = cb->rstart[c * d], mu = cb->mult[c * d], cs = kb >= 0 ? cb->cstart[c * d] : 0;
    for (size_t t = 0; t < nr; ++t) {
        if (!rc[t]) continue;
        const size_t base = (size_t)((rs + (int64_t)t) * mu + cs);
        for (size_t k = 0; k < nk; ++k) hist[base + k] += rc[t] * cc[k];
    }
    (void)shift;
    return WT_OK;
}

/* ----------------------------------------------------- one index held fixed */

/* Entries of branch b (under perm) whose factor `axis` sits at translation t:
 * for each branch entry at most one slide u qualifies, u = ((t - t_e) mod n_c) / lift
 * when lift divides it.  Writes partial keys and values; returns the count. */
static size_t expand_fixed(const wt_branch_store *st, int64_t b, const int32_t *perm,
                           const int64_t *start, const int64_t *mult, int logN, int axis,
                           int64_t t, const wt_residue_index *rix, uint64_t *pkey, double *pval)
{
    const int d = st->d;
    const int32_t *tr = st->trans + st->bstart[b] * d;
    const double *v = st->vals + st->bstart[b];
    slide_plan p;
    plan_slide(st, b, perm, logN, &p);
    const int ca = perm[axis];
    const int64_t lift_a = p.lift[axis], n_a = p.mask[axis] + 1;
    /* Only entries with t_e = t (mod lift_a) can slide onto t: read them from
     * the residue index of canonical position ca. */
    const wt_residue_index *ri = rix + ca;
    const int64_t slot = ri->rbase[b] + (t & (lift_a - 1));
    const int64_t q0 = ri->rptr[slot], q1 = ri->rptr[slot + 1];
    if (!pkey) return (size_t)(q1 - q0);            /* counting only */
    const int lshift = __builtin_ctzll((unsigned long long)lift_a);   /* lifts are powers of 2 */
    size_t o = 0;
    /* Orders 2..4 get their own unrolled copy of the key computation. */
#define WT_EXPAND_FIXED_LOOP(D)                                                        \
    for (int64_t q = q0; q < q1; ++q) {                                                \
        const int64_t e = ri->rorder[q];                                               \
        const int64_t u = ((t - tr[e * (D) + ca]) & (n_a - 1)) >> lshift;              \
        pkey[o] = slide_key(&p, (D), tr + e * (D), u, start, mult);                    \
        pval[o++] = v[e];                                                              \
    }
    switch (d) {
    case 2: WT_EXPAND_FIXED_LOOP(2) break;
    case 3: WT_EXPAND_FIXED_LOOP(3) break;
    default: WT_EXPAND_FIXED_LOOP(d) break;
    }
#undef WT_EXPAND_FIXED_LOOP
    return o;
}

void wt__fixed_parts(const wt_branch_store *st, const wt_combos *cb, size_t c, int logN,
                     int axis, int64_t k, const wt_residue_index *rix, size_t *nr, size_t *nc,
                     uint64_t *rk, double *rv, uint64_t *ck, double *cv)
{
    static const int64_t ones[WT_MAX_ORDER] = {1, 1, 1, 1};
    const int d = st->d;
    const int64_t rs = cb->rstart[c * d + axis], mu = cb->mult[c * d + axis];
    const int64_t cs = cb->cbranch[c] >= 0 ? cb->cstart[c * d + axis] : 0;
    const int64_t trow = (int64_t)((k - cs) / mu - rs), tcol = (int64_t)((k - cs) % mu);
    *nr = expand_fixed(st, cb->rbranch[c], cb->rperm + c * d, cb->rstart + c * d,
                       cb->mult + c * d, logN, axis, trow, rix, rk, rv);
    if (cb->cbranch[c] >= 0) {
        *nc = expand_fixed(st, cb->cbranch[c], cb->cperm + c * d, cb->cstart + c * d, ones,
                           logN, axis, tcol, rix, ck, cv);
    } else {
        *nc = 1;
        if (ck) { ck[0] = 0; cv[0] = 1.0; }
    }
}

/* Scratch for the row and column parts of any of the pairs: sized by a counting pass (no
 * part expanded), so each pair's expansion fits.  Frees everything on failure. */
typedef struct { uint64_t *rk, *ck; double *rv, *cv; } fixed_scratch;

static void free_scratch(fixed_scratch *s)
{
    free(s->rk); free(s->ck); free(s->rv); free(s->cv);
    s->rk = s->ck = NULL; s->rv = s->cv = NULL;
}

static int alloc_scratch(const wt_branch_store *st, const wt_combos *cb, int logN, int axis,
                         const wt_residue_index *rix, size_t npairs, const int64_t *pair_combo,
                         const int64_t *pair_index, fixed_scratch *s)
{
    size_t maxr = 1, maxc = 1;
    for (size_t p = 0; p < npairs; ++p) {
        size_t r = 0, k = 0;
        wt__fixed_parts(st, cb, (size_t)pair_combo[p], logN, axis, pair_index[p], rix, &r, &k,
                    NULL, NULL, NULL, NULL);
        if (r > maxr) maxr = r;
        if (k > maxc) maxc = k;
    }
    s->rk = malloc(maxr * sizeof(uint64_t)); s->ck = malloc(maxc * sizeof(uint64_t));
    s->rv = malloc(maxr * sizeof(double)); s->cv = malloc(maxc * sizeof(double));
    if (!s->rk || !s->ck || !s->rv || !s->cv) { free_scratch(s); return WT_ERR_NOMEM; }
    return WT_OK;
}

int wt_emit_fixed(const wt_branch_store *st, const wt_combos *cb, int logN, int axis,
                  const wt_residue_index *rix, size_t npairs, const int64_t *pair_combo, const int64_t *pair_index,
                  const double *pair_weight, size_t limit, uint64_t **keys_out,
                  double **vals_out, size_t *count_out)
{
    *keys_out = NULL; *vals_out = NULL; *count_out = 0;
    if (axis < 0 || axis >= st->d) return WT_ERR_BLOCK;
    size_t *offs = malloc((npairs + 1) * sizeof(size_t));
    if (!offs) return WT_ERR_NOMEM;
    size_t maxr = 1, maxc = 1;
    for (size_t p = 0; p < npairs; ++p) {
        size_t r = 0, k = 0;
        wt__fixed_parts(st, cb, (size_t)pair_combo[p], logN, axis, pair_index[p], rix, &r, &k,
                    NULL, NULL, NULL, NULL);
        offs[p + 1] = r * k;
        if (r > maxr) maxr = r;
        if (k > maxc) maxc = k;
    }
    offs[0] = 0;
    for (size_t p = 0; p < npairs; ++p) offs[p + 1] += offs[p];
    const size_t total = offs[npairs];
    /* Counted before anything large is allocated, so an oversized request costs nothing. */
    if (total > limit) { free(offs); *count_out = total; return WT_ERR_BUDGET; }
    uint64_t *keys = malloc((total ? total : 1) * sizeof(uint64_t));
    double *vals = malloc((total ? total : 1) * sizeof(double));
    if (!keys || !vals) { free(offs); free(keys); free(vals); return WT_ERR_NOMEM; }
    int status = WT_OK;
    #pragma omp parallel if (total > WT_PARALLEL_MIN)
    {
        uint64_t *rk = malloc(maxr * sizeof(uint64_t)), *ck = malloc(maxc * sizeof(uint64_t));
        double *rv = malloc(maxr * sizeof(double)), *cv = malloc(maxc * sizeof(double));
        if (!rk || !ck || !rv || !cv) {
            #pragma omp atomic write
            status = WT_ERR_NOMEM;
        } else {
            #pragma omp for schedule(dynamic, 8)
            for (size_t p = 0; p < npairs; ++p) {
                size_t nr = 0, nc = 0;
                wt__fixed_parts(st, cb, (size_t)pair_combo[p], logN, axis, pair_index[p], rix, &nr,
                            &nc, rk, rv, ck, cv);
                const double w = pair_weight[p];
                uint64_t *kd = keys + offs[p];
                double *vd = vals + offs[p];
                for (size_t r = 0; r < nr; ++r)
                    for (size_t q = 0; q < nc; ++q) {
                        kd[r * nc + q] = rk[r] + ck[q];
                        vd[r * nc + q] = w * rv[r] * cv[q];
                    }
            }
        }
        free(rk); free(ck); free(rv); free(cv);
    }
    free(offs);
    if (status != WT_OK) { free(keys); free(vals); return status; }
    *keys_out = keys; *vals_out = vals; *count_out = total;
    return WT_OK;
}

void wt_free(void *p) { free(p); }

/* Order-3 contraction of several weight vectors at once, summed straight into
 * dense (C x F x F) accumulators for the two remaining axes (one face): no
 * per-entry storage, no sort, one pass for every channel. */
int wt_contract_dense(const wt_branch_store *st, const wt_combos *cb, int logN, int axis,
                      const wt_residue_index *rix, size_t npairs, const int64_t *pair_combo,
                      const int64_t *pair_index, const double *pair_weight, size_t C,
                      double *dense)
{
    const int d = st->d;
    if (d != 3 || axis < 0 || axis > 2) return WT_ERR_ORDER;
    const int a0 = axis == 0 ? 1 : 0, a1 = axis == 2 ? 1 : 2;
    const int s0 = logN * (d - 1 - a0), s1 = logN * (d - 1 - a1);
    const uint64_t mask = ((uint64_t)1 << logN) - 1;
    const size_t F = (size_t)1 << logN, FF = F * F;
    fixed_scratch sc;
    if (alloc_scratch(st, cb, logN, axis, rix, npairs, pair_combo, pair_index, &sc) != WT_OK)
        return WT_ERR_NOMEM;
    uint64_t *rk = sc.rk, *ck = sc.ck;
    double *rv = sc.rv, *cv = sc.cv;
    for (size_t p = 0; p < npairs; ++p) {
        size_t nr = 0, nc = 0;
        wt__fixed_parts(st, cb, (size_t)pair_combo[p], logN, axis, pair_index[p], rix, &nr, &nc,
                    rk, rv, ck, cv);
        const double *w = pair_weight + p * C;
        for (size_t r = 0; r < nr; ++r)
            for (size_t q = 0; q < nc; ++q) {
                const uint64_t key = rk[r] + ck[q];
                const size_t at = (size_t)((key >> s0) & mask) * F + (size_t)((key >> s1) & mask);
                const double v = rv[r] * cv[q];
                for (size_t c = 0; c < C; ++c) dense[c * FF + at] += v * w[c];
            }
    }
    free_scratch(&sc);
    return WT_OK;
}

/* Product integral over the entries with factor `axis` held at the pair indices:
 * sum_p w_p sum_{entries e of pair p} C_e prod_{f != axis} vecs[f][index_f(e)]
 * for one face (vecs[f] has F = 2^logN entries; vecs[axis] is not read).  Nothing
 * is stored: the cost is the expansion of those entries, no sort, no list. */
int wt_product_fixed(const wt_branch_store *st, const wt_combos *cb, int logN, int axis,
                     const wt_residue_index *rix, size_t npairs, const int64_t *pair_combo,
                     const int64_t *pair_index, const double *pair_weight,
                     const double *const *vecs, double *out)
{
    const int d = st->d;
    *out = 0.0;
    if (axis < 0 || axis >= d) return WT_ERR_BLOCK;
    const uint64_t mask = ((uint64_t)1 << logN) - 1;
    fixed_scratch sc;
    if (alloc_scratch(st, cb, logN, axis, rix, npairs, pair_combo, pair_index, &sc) != WT_OK)
        return WT_ERR_NOMEM;
    uint64_t *rk = sc.rk, *ck = sc.ck;
    double *rv = sc.rv, *cv = sc.cv;
    int others[WT_MAX_ORDER], shifts[WT_MAX_ORDER], no = 0;
    for (int f = 0; f < d; ++f)
        if (f != axis) { others[no] = f; shifts[no] = logN * (d - 1 - f); ++no; }
    double total = 0.0;
    for (size_t p = 0; p < npairs; ++p) {
        size_t nr = 0, nc = 0;
        wt__fixed_parts(st, cb, (size_t)pair_combo[p], logN, axis, pair_index[p], rix, &nr, &nc,
                    rk, rv, ck, cv);
        double acc = 0.0;
        for (size_t r = 0; r < nr; ++r) {
            double racc = 0.0;
            for (size_t q = 0; q < nc; ++q) {
                const uint64_t key = rk[r] + ck[q];
                double v = cv[q];
                for (int o = 0; o < no; ++o)
                    v *= vecs[others[o]][(key >> shifts[o]) & mask];
                racc += v;
            }
            acc += rv[r] * racc;
        }
        total += pair_weight[p] * acc;
    }
    free_scratch(&sc);
    *out = total;
    return WT_OK;
}
