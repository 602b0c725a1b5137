# All C declarations of the wavetensor core, in one place.
# Every kernel is pure C: it never touches Python objects and never raises,
# so all are declared noexcept nogil and called inside `with nogil:` blocks.

cdef extern from "wt_status.h" nogil:
    cdef enum wt_status:
        WT_OK
        WT_ERR_NOMEM
        WT_ERR_SIZE
        WT_ERR_LEVELS
        WT_ERR_FILTER
        WT_ERR_LAYOUT
        WT_ERR_BLOCK
        WT_ERR_OVERFLOW
        WT_ERR_ORDER
        WT_ERR_STENCIL
        WT_ERR_BUDGET
        WT_ERR_NONFINITE
        WT_ERR_KEEP

cdef extern from "wt_dwt.h" nogil:
    int WT_LAYOUT_NONSTANDARD
    int WT_LAYOUT_STANDARD
    int wt_log2_exact(size_t n) noexcept
    int wt_dwt1_d(const double *inp, double *out, size_t batch, size_t n, const double *lo, const double *hi, size_t flen, int levels) noexcept
    int wt_idwt1_d(const double *inp, double *out, size_t batch, size_t n, const double *lo, const double *hi, size_t flen, int levels) noexcept
    int wt_dwt2_d(const double *inp, double *out, size_t batch, size_t n, const double *lo, const double *hi, size_t flen, int levels, int layout) noexcept
    int wt_idwt2_d(const double *inp, double *out, size_t batch, size_t n, const double *lo, const double *hi, size_t flen, int levels, int layout) noexcept
    int wt_dwt1_f(const float *inp, float *out, size_t batch, size_t n, const double *lo, const double *hi, size_t flen, int levels) noexcept
    int wt_idwt1_f(const float *inp, float *out, size_t batch, size_t n, const double *lo, const double *hi, size_t flen, int levels) noexcept
    int wt_dwt2_f(const float *inp, float *out, size_t batch, size_t n, const double *lo, const double *hi, size_t flen, int levels, int layout) noexcept
    int wt_idwt2_f(const float *inp, float *out, size_t batch, size_t n, const double *lo, const double *hi, size_t flen, int levels, int layout) noexcept

from libc.stdint cimport int32_t, int64_t, uint8_t, uint64_t

cdef extern from "wt_interval.h" nogil:
    int wt_istep1_d(double *a, size_t batch, size_t n, size_t m, const int64_t *indptr, const int64_t *indices, const double *vals, int inverse) noexcept
    int wt_istep2_d(double *a, size_t batch, size_t n, size_t m, const int64_t *indptr, const int64_t *indices, const double *vals, int inverse) noexcept
    int wt_istep1_f(float *a, size_t batch, size_t n, size_t m, const int64_t *indptr, const int64_t *indices, const double *vals, int inverse) noexcept
    int wt_istep2_f(float *a, size_t batch, size_t n, size_t m, const int64_t *indptr, const int64_t *indices, const double *vals, int inverse) noexcept

cdef extern from "wt_binding.h" nogil:
    int WT_MAX_ORDER
    ctypedef struct wt_branch_spec:
        int d
        size_t n
        const double *protos
        const double **rows
        const int *scale
        const int64_t *sup_lo
        const int64_t *sup_len
        int anchor
        size_t nstencil
        const int64_t *st_off
        const double *st_w
        int64_t st_radius
        double factor
        double drop
    ctypedef struct wt_held_parts:
        int d
        int64_t n
        const int64_t *start
        const int32_t *trans
        const double *vals
        const int64_t *held
        const int32_t *anchor
        const int32_t *scale
        const int64_t *fixed
        const int64_t *item
        const uint8_t *mask_all
        const int64_t *mask_off
        const int64_t *inner_all
        const int64_t *inner_off
        double drop
    int wt_held_assemble(const wt_held_parts *p, size_t nkeys, const int64_t *key_part, const int64_t *key_room, int64_t *key_kept, int64_t *key_cand, double *key_max, double *key_sumsq, int32_t *out_trans, double *out_vals) noexcept
    ctypedef struct wt_branch_result:
        size_t count
        int32_t *trans
        double *vals
        size_t computed
        double max_dropped
        double sumsq_dropped
        uint64_t ops
    ctypedef struct wt_branch_store:
        int d
        int log2n
        const int64_t *bstart
        const int64_t *bcount
        const int32_t *bscale
        const int32_t *banchor
        const int32_t *trans
        const double *vals
    ctypedef struct wt_combos:
        size_t ncombo
        const int64_t *rbranch
        const int32_t *rperm
        const int64_t *cbranch
        const int32_t *cperm
        const int64_t *rstart
        const int64_t *mult
        const int64_t *cstart
    int wt_branch_compute(const wt_branch_spec *spec, wt_branch_result *res) noexcept
    void wt_branch_free(wt_branch_result *res) noexcept
    int wt_branch_compute_many(size_t nb, int d, size_t n, const double *item_protos, const int64_t *item_lo, const int64_t *item_len, const int64_t *key_items, const int *key_scale, const int *anchors, double factor, double drop, wt_branch_result *res) noexcept
    int wt_emit_count(const wt_branch_store *store, const wt_combos *combos, uint64_t *total) noexcept
    int wt_emit(const wt_branch_store *store, const wt_combos *combos, int logN, uint64_t *keys, double *vals) noexcept
    int wt_emit_sorted(const wt_branch_store *st, const wt_combos *cb, int logN, size_t count, int64_t *coords, double *data) noexcept
    ctypedef struct wt_residue_index:
        const int64_t *rbase
        const int64_t *rptr
        const int32_t *rorder
    int wt_emit_fixed(const wt_branch_store *st, const wt_combos *cb, int logN, int axis, const wt_residue_index *rix, size_t npairs, const int64_t *pair_combo, const int64_t *pair_index, const double *pair_weight, size_t limit, uint64_t **keys_out, double **vals_out, size_t *count_out) noexcept
    int wt_emit_sorted_first(const wt_branch_store *st, const wt_combos *cb, int logN, const wt_residue_index *rix, const int64_t *pptr, const int64_t *pair_combo, size_t count, int64_t *coords, double *data) noexcept
    int wt_emit_runs(const wt_branch_store *st, const wt_combos *cb, int logN, size_t nblocks, const int64_t *bfirst, const int64_t *bptr, const int64_t *bcombo, int nfaces, size_t count, int64_t *coords, double *data) noexcept
    void wt_free(void *p) noexcept
    int wt_contract_dense(const wt_branch_store *st, const wt_combos *cb, int logN, int axis, const wt_residue_index *rix, size_t npairs, const int64_t *pair_combo, const int64_t *pair_index, const double *pair_weight, size_t C, double *dense) noexcept
    int wt_product_fixed(const wt_branch_store *st, const wt_combos *cb, int logN, int axis, const wt_residue_index *rix, size_t npairs, const int64_t *pair_combo, const int64_t *pair_index, const double *pair_weight, const double *const *vecs, double *out) noexcept

cdef extern from "wt_relight.h" nogil:
    int wt_bilinear(size_t P, size_t C, size_t N, const int64_t *vp, const int64_t *vi, const double *vd, const int64_t *tp, const int64_t *ti, const double *td, const int64_t *mp, const int32_t *mi, const double *md, double *out, int num_threads, int64_t *scanned) noexcept
    int wt_coarse_block_d(size_t n, size_t l0, const double *L, size_t ny, const double *Fy, size_t nx, const double *Fx, size_t K2, const int64_t *iy, const int64_t *ix, const double *scale, double *D, int num_threads) noexcept
    int wt_coarse_block_f(size_t n, size_t l0, const double *L, size_t ny, const double *Fy, size_t nx, const double *Fx, size_t K2, const int64_t *iy, const int64_t *ix, const double *scale, float *D, int num_threads) noexcept
    int wt_split_groups_d(size_t G, size_t K2, const int64_t *gv, const int64_t *gt, const int64_t *gr, const int32_t *vi, const double *vd, const int32_t *cj, const double *cd, const int32_t *rs, const int32_t *rl, const int64_t *rw, const double *pw, const double *D, const double *L4, double *res, int num_threads, int64_t *work) noexcept
    int wt_split_groups_f(size_t G, size_t K2, const int64_t *gv, const int64_t *gt, const int64_t *gr, const int32_t *vi, const double *vd, const int32_t *cj, const double *cd, const int32_t *rs, const int32_t *rl, const int64_t *rw, const double *pw, const float *D, const float *L4, double *res, int num_threads, int64_t *work) noexcept

cdef extern from "wt_view.h" nogil:
    int wt_table_rows(size_t P, size_t K, size_t B, size_t C, size_t Q, const int64_t *e, const double *w, const double *a, const int32_t *tidx, const double *tval, int64_t *out_idx, double *out_val, int num_threads) noexcept
    int wt_entry_products_haar(size_t U, size_t C, size_t H, size_t n, const double *E, const double *L, double *G, int num_threads) noexcept
    int wt_entry_route_haar(size_t P, size_t K, size_t C, size_t H, size_t n, size_t U, size_t Q, const int64_t *ent, const uint8_t *faces, const double *E, const double *L, const int64_t *sptr, const int64_t *slist, const int64_t *vp, const int64_t *vi, const double *vd, const double *w, const double *a, double *out, int num_threads) noexcept
    int wt_entry_gather(size_t P, size_t K, size_t C, size_t H, size_t N, size_t U, const int64_t *vp, const int64_t *vi, const double *vd, const int64_t *slot, const double *w, const double *a, const double *G, double *out, int num_threads) noexcept

cdef extern from "wt_threads.h" nogil:
    void wt_set_threads(int n) noexcept
    int wt_get_threads() noexcept

cdef extern from "wt_fixed.h" nogil:
    int wt_keep_largest_d(size_t P, size_t N, size_t K, const double *c, int32_t *ind, double *val, int num_threads) noexcept
    int wt_bilinear_fixed_f(size_t P, size_t C, size_t N, size_t Ka, const int32_t *ai, const float *av, size_t Kb, const int32_t *bi, const float *bv, const int64_t *mp, const int32_t *mi, const double *md, double *out, int num_threads, int64_t *scanned) noexcept
