/* Per-frame kernels of relighting with a changing view (wavetensor/relight/dynamic/).
 *
 * A view-dependent BRDF table holds Q entries of B wavelet coefficients each (common index
 * set per entry, int32 tidx[q * B + s]) with C component values (tval[(q * B + s) * C + c]);
 * a vertex p looks up K entries e[p * K + k] with weights w[p * K + k] and has C component
 * factors a[p * C + c] (the normal's coordinates, docs/design.md §6), so that its
 * transport coefficients are
 *
 *     T_p = sum_k w[p, k] sum_c a[p, c] E[e[p, k], c].
 *
 * wt_table_rows writes these rows as K * B (index, value) pairs per vertex, duplicates left
 * in place (wt_bilinear sums them), into out_idx/out_val[(p * K + k) * B + s]; an entry of
 * index < 0 is skipped (written as index 0, value 0).
 *
 * wt_entry_gather is the grouped route: given, for the U entries in use, the lighting-bound
 * products G[((u * N + i) * C + c) * H + h] = <psi_i, E~_{u,c} L~_h> in the visibility basis,
 *
 *     out[p * H + h] += sum_k w[p, k] sum_c a[p, c] sum_{i in V_p} V_p[i] G[slot[p, k], i, c, h]
 *
 * (slot < 0: skipped; out is added to, so the entries can be passed in groups).  Both split vertices over OpenMP threads and return a wt_status. */
#ifndef WT_VIEW_H
#define WT_VIEW_H

#include <stddef.h>
#include <stdint.h>

int wt_table_rows(size_t P, size_t K, size_t B, size_t C, size_t Q, const int64_t *e,
                  const double *w, const double *a, const int32_t *tidx, const double *tval,
                  int64_t *out_idx, double *out_val, int num_threads);

int wt_entry_gather(size_t P, size_t K, size_t C, size_t H, size_t N, size_t U,
                    const int64_t *vp, const int64_t *vi, const double *vd, const int64_t *slot,
                    const double *w, const double *a, const double *G, double *out,
                    int num_threads);

/* wt_entry_products_haar forms those products for Haar visibility (nonstandard layout, full
 * depth): G[u, :, c, h] = Haar(E[u, c] * L[h]) on each of the 6 faces of side n,
 * the pixel product and the transform in one pass per face (E: U * C rows of N = 6 n^2
 * pixels, L: H rows). */
int wt_entry_products_haar(size_t U, size_t C, size_t H, size_t n, const double *E,
                           const double *L, double *G, int num_threads);

/* wt_entry_route_haar is the whole grouped route for Haar visibility without forming G for all
 * entries: for each entry in use u (table row ent[u] of E, Q rows of C x N pixels), its products
 * G_u = Haar(E[ent[u], c] L[h]) are made in a per-thread buffer (N x C x H, small enough to
 * stay in cache; a face whose faces[u * 6 + f] is 0 holds no coefficient of the entry and is
 * zero) and at once gathered by the vertex slots that use it, slist[sptr[u] ..
 * sptr[u + 1]] (each p * K + k): out[p, h] = sum_k w[p k] sum_c a[p, c] <V_p, G_u[:, c, h]>.
 * out is overwritten; each slot is summed by one thread and a vertex's K slots in k order, so
 * the numbers do not depend on the thread count. */
int wt_entry_route_haar(size_t P, size_t K, size_t C, size_t H, size_t n, size_t U,
                        size_t Q, const int64_t *ent, const uint8_t *faces, const double *E,
                        const double *L,
                        const int64_t *sptr, const int64_t *slist, const int64_t *vp,
                        const int64_t *vi, const double *vd, const double *w,
                        const double *a, double *out, int num_threads);

#endif
