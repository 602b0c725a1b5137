/* Private to the C core: expansion of one block combination of a binding tensor, defined in
 * wt_binding.c and used by the emission there and by the sorted emission in wt_sort.c.
 * Not part of the interface the Cython bindings declare. */
#ifndef WT_COMBO_PRIVATE_H
#define WT_COMBO_PRIVATE_H

#include <stddef.h>
#include <stdint.h>

#include "wt_binding.h"

/* Expanded row and column parts of combination c (keys and values of the separable factors). */
size_t wt__combo_parts(const wt_branch_store *st, const wt_combos *cb, size_t c, int logN,
                       uint64_t *rk, double *rv, uint64_t *ck, double *cv, size_t *ncol);
/* Number of row / column parts of combination c. */
size_t wt__combo_rows(const wt_branch_store *st, const wt_combos *cb, size_t c);
size_t wt__combo_cols(const wt_branch_store *st, const wt_combos *cb, size_t c);
/* Adds the entries of combination c to hist[first coordinate] (n buckets). */
int wt__combo_first_counts(const wt_branch_store *st, const wt_combos *cb, size_t c, int logN,
                           size_t *hist, size_t *scratch, size_t n);
/* Row and column parts of combination c's entries with factor `axis` at face-local index k
 * (partial keys and values; NULL key/value buffers only count): *nr rows x *nc columns. */
void wt__fixed_parts(const wt_branch_store *st, const wt_combos *cb, size_t c, int logN,
                     int axis, int64_t k, const wt_residue_index *rix, size_t *nr, size_t *nc,
                     uint64_t *rk, double *rv, uint64_t *ck, double *cv);

#endif
