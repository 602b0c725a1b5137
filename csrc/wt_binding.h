/* Branch computation and tensor emission for n-product binding coefficients.
 *
 * A *branch* is the set of nonzero products  sum_x prod_q g_q[x - t_q 2^{s_q}]
 * (or, in continuous mode, the same sum weighted by a connection-coefficient
 * stencil) of d 1-D prototype functions, with the coarsest one (the anchor)
 * held at translation 0.  Every other entry of the tensor is a periodic shift
 * of a branch entry by a multiple of the anchor's step (wavelet sliding).
 *
 * An *emission* expands branches into tensor entries for a list of block
 * combinations.  Each factor's global index is
 *     index_f = (rstart_f + t_row) * mult_f + cstart_f + t_col
 * which covers 1-D (no column part), 2-D nonstandard and 2-D standard layouts.
 * Keys are  sum_f index_f << (logN * (d-1-f)), so sorting keys sorts the
 * entries lexicographically.
 */
#ifndef WT_BINDING_H
#define WT_BINDING_H

#include <stddef.h>
#include <stdint.h>

#define WT_MAX_ORDER 4
/* Emissions smaller than this run on one thread (thread start-up dominates). */
#define WT_PARALLEL_MIN ((size_t)1 << 16)

typedef struct {
    int d;                     /* number of functions, 2..WT_MAX_ORDER */
    size_t n;                  /* grid size, a power of two */
    const double *protos;      /* d x n prototype rows (translation 0) ... */
    const double *const *rows; /* ... or, when not NULL, row q at rows[q] (no copy) */
    const int *scale;          /* translation step of function q is 2^scale[q] */
    const int64_t *sup_lo;        /* support of prototype q: [sup_lo, sup_lo + sup_len) mod n */
    const int64_t *sup_len;
    int anchor;                /* the coarsest function, held at translation 0 */
    size_t nstencil;           /* number of stencil terms (1 in discrete mode) */
    const int64_t *st_off;        /* nstencil x (d-1) offsets of functions 1..d-1 w.r.t. 0 */
    const double *st_w;        /* nstencil weights */
    int64_t st_radius;          /* max |offset| in the stencil */
    double factor;             /* overall factor applied to every entry */
    double drop;               /* entries with |value| <= drop are not kept */
} wt_branch_spec;

typedef struct {
    size_t count;              /* entries kept */
    int32_t *trans;            /* count x d translations (anchor's is 0) */
    double *vals;              /* count values */
    size_t computed;           /* candidate entries evaluated */
    double max_dropped;        /* largest |value| not kept */
    double sumsq_dropped;      /* sum of squares of values not kept */
    uint64_t ops;              /* multiply-adds performed */
} wt_branch_result;

int wt_branch_compute(const wt_branch_spec *spec, wt_branch_result *res);
void wt_branch_free(wt_branch_result *res);
/* Discrete-mode branches b = 0 .. nb-1 at once (threads over branches): function q of branch b
 * is item key_items[b d + q], a row of item_protos (items x n) with support
 * [item_lo, item_lo + item_len); scales key_scale (nb x d), anchors.  res[b] as from
 * wt_branch_compute (free each with wt_branch_free); on failure all are freed. */
int wt_branch_compute_many(size_t nb, int d, size_t n, const double *item_protos,
                           const int64_t *item_lo, const int64_t *item_len,
                           const int64_t *key_items, const int *key_scale, const int *anchors,
                           double factor, double drop, wt_branch_result *res);

/* The parts of explicit (interval) branches as the branch kernel returned them
 * (wavetensor/_interval_slide.py): part b has raw entries [start[b], start[b + 1]) of trans
 * (raw x d) and vals; held[b] is the bit mask of its held factors (0: the sliding part),
 * anchor[b] its anchor, scale/fixed/item (parts x d) each factor's scale, held translation
 * (-1 if not held) and item; mask_all[mask_off[i] + t] says whether translation t of item i
 * is interior, inner_all[inner_off[i] .. inner_off[i + 1]) lists them. */
typedef struct {
    int d;
    int64_t n;
    const int64_t *start;
    const int32_t *trans;
    const double *vals;
    const int64_t *held;
    const int32_t *anchor;
    const int32_t *scale;
    const int64_t *fixed;
    const int64_t *item;
    const uint8_t *mask_all;
    const int64_t *mask_off;
    const int64_t *inner_all;
    const int64_t *inner_off;
    double drop;               /* entries with |value| <= drop are not kept */
} wt_held_parts;

/* Key k owns parts [key_part[k], key_part[k + 1]) and output rows [key_room[k],
 * key_room[k + 1]) (an upper bound on what it keeps; WT_ERR_BLOCK if not one).  Writes each
 * key's kept entries there, sorted lexicographically, and per key the count kept, the
 * candidates (kept + pruned), the largest |value| pruned and the pruned sum of squares. */
int wt_held_assemble(const wt_held_parts *p, size_t nkeys, const int64_t *key_part,
                     const int64_t *key_room, int64_t *key_kept, int64_t *key_cand,
                     double *key_max, double *key_sumsq, int32_t *out_trans, double *out_vals);

/* Branch store: branch b has entries [bstart[b], bstart[b] + bcount[b]) in
 * trans (entries x d) and vals; bscale[b*d + c] is the scale of canonical
 * function c and banchor[b] its anchor; banchor[b] < 0 marks an explicit branch
 * (all translations tabulated, no sliding: interval bases). */
typedef struct {
    int d;
    int log2n;                 /* grid size n = 2^log2n (1-D) */
    const int64_t *bstart;
    const int64_t *bcount;
    const int32_t *bscale;
    const int32_t *banchor;
    const int32_t *trans;
    const double *vals;
} wt_branch_store;

/* Combination c: row branch rbranch[c] with factor->canonical map rperm[c*d+f];
 * column branch cbranch[c] (-1: none) with cperm; per factor rstart, mult,
 * cstart (c*d + f). */
typedef struct {
    size_t ncombo;
    const int64_t *rbranch;
    const int32_t *rperm;
    const int64_t *cbranch;
    const int32_t *cperm;
    const int64_t *rstart;
    const int64_t *mult;
    const int64_t *cstart;
} wt_combos;

/* Number of tensor entries the combinations expand to. */
int wt_emit_count(const wt_branch_store *store, const wt_combos *combos, uint64_t *total);
/* Expand into keys/vals (room for the count above); logN = log2 of the axis size. */
int wt_emit(const wt_branch_store *store, const wt_combos *combos, int logN,
            uint64_t *keys, double *vals);

/* Expand the combinations straight into lexicographically sorted COO
 * (coords d x count int64, data); count must equal wt_emit_count's total. */
int wt_emit_sorted(const wt_branch_store *st, const wt_combos *cb, int logN, size_t count,
                   int64_t *coords, double *data);

/* Entries with factor `axis` held at given indices: pair p asks for
 * combination pair_combo[p] with the (face-local) index pair_index[p] on
 * `axis`, scaled by pair_weight[p].  Returns malloc'd keys/vals (free with
 * wt_free); keys encode all d indices. */
/* Residue index for canonical position c: branch b's entries whose
 * translation at c is congruent to r modulo its lift are
 * rorder[rptr[rbase[b] + r] .. rptr[rbase[b] + r + 1]) (entry offsets within b). */
typedef struct {
    const int64_t *rbase;      /* per branch, offset into rptr */
    const int64_t *rptr;
    const int32_t *rorder;
} wt_residue_index;

/* Sorted COO (coords d x count int64, data) one first index at a time: the combinations
 * whose first factor can reach face-local index i are pair_combo[pptr[i] .. pptr[i+1])
 * (i = 0 .. 2^logN - 1); count must equal wt_emit_count's total. */
int wt_emit_sorted_first(const wt_branch_store *st, const wt_combos *cb, int logN,
                         const wt_residue_index *rix, const int64_t *pptr,
                         const int64_t *pair_combo, size_t count, int64_t *coords, double *data);

/* Sorted COO without sorting (csrc/wt_runs.c), for d = 2, 3 and layouts whose blocks are
 * contiguous index ranges (1-D, 2-D nonstandard): block blk covers face-local indices
 * [bfirst[blk], bfirst[blk + 1]) (bfirst[nblocks] = 2^logN); the combinations whose first
 * factor lies in it are bcombo[bptr[blk] .. bptr[blk + 1]), in increasing block of the last
 * factor.  count is one face's wt_emit_count total; coords (d x nfaces*count) and data get
 * nfaces faces, face f's indices offset by f 2^logN. */
int wt_emit_runs(const wt_branch_store *st, const wt_combos *cb, int logN, size_t nblocks,
                 const int64_t *bfirst, const int64_t *bptr, const int64_t *bcombo, int nfaces,
                 size_t count, int64_t *coords, double *data);

int wt_emit_fixed(const wt_branch_store *st, const wt_combos *cb, int logN, int axis,
                  const wt_residue_index *rix, size_t npairs, const int64_t *pair_combo, const int64_t *pair_index,
                  const double *pair_weight, size_t limit, uint64_t **keys_out,
                  double **vals_out, size_t *count_out);
void wt_free(void *p);

/* Order 3: sum over the pairs (as in wt_emit_fixed) with C weights per pair
 * (pair_weight is npairs x C), accumulated into dense (C x F x F) arrays over
 * the two remaining axes, F = 2^logN (one face); dense must be zeroed. */
int wt_contract_dense(const wt_branch_store *st, const wt_combos *cb, int logN, int axis,
                      const wt_residue_index *rix, size_t npairs, const int64_t *pair_combo,
                      const int64_t *pair_index, const double *pair_weight, size_t C,
                      double *dense);

/* Sum over the pairs (as in wt_emit_fixed) of w_p C_e prod_{f != axis} vecs[f][i_f]
 * (one face, vecs[f] of length 2^logN), accumulated without storing entries. */
int wt_product_fixed(const wt_branch_store *st, const wt_combos *cb, int logN, int axis,
                     const wt_residue_index *rix, size_t npairs, const int64_t *pair_combo,
                     const int64_t *pair_index, const double *pair_weight,
                     const double *const *vecs, double *out);

#endif
