/* Interval wavelet steps, written once and included per data type (TYPE, SUFFIX).
 * Accumulation is in double whatever TYPE is: the steps are stored in double and a float
 * signal then loses nothing beyond its own rounding. */
#include <stdlib.h>
#include <string.h>

/* y = S x (forward) or y = S^T x (inverse) for one strided vector x of length m. */
static void SUFFIX(wt__istep_vec)(TYPE *x, ptrdiff_t stride, size_t m, const int64_t *indptr,
                                  const int64_t *indices, const double *vals, int inverse,
                                  double *work)
{
    if (!inverse) {
        for (size_t r = 0; r < m; ++r) {
            double acc = 0.0;
            for (int64_t p = indptr[r]; p < indptr[r + 1]; ++p)
                acc += vals[p] * (double)x[indices[p] * stride];
            work[r] = acc;
        }
    } else {
        memset(work, 0, m * sizeof(double));
        for (size_t r = 0; r < m; ++r) {
            const double xr = (double)x[(ptrdiff_t)r * stride];
            for (int64_t p = indptr[r]; p < indptr[r + 1]; ++p)
                work[indices[p]] += vals[p] * xr;
        }
    }
    for (size_t r = 0; r < m; ++r)
        x[(ptrdiff_t)r * stride] = (TYPE)work[r];
}

int SUFFIX(wt_istep1)(TYPE *a, size_t batch, size_t n, size_t m, const int64_t *indptr,
                      const int64_t *indices, const double *vals, int inverse)
{
    int st = wt__check_csr(n, m, indptr, indices);
    if (st != WT_OK)
        return st;
    double *work = malloc(m * sizeof(double));
    if (!work)
        return WT_ERR_NOMEM;
    for (size_t b = 0; b < batch; ++b)
        SUFFIX(wt__istep_vec)(a + b * n, 1, m, indptr, indices, vals, inverse, work);
    free(work);
    return WT_OK;
}

/* The step along the columns of the leading m x m block of one face, done row-wise so that
 * every inner loop runs over contiguous memory: forward Y[r, :] = sum_p S[r, c_p] X[c_p, :],
 * inverse X[c_p, :] += S[r, c_p] Y[r, :].  work: m * m doubles. */
static void SUFFIX(wt__istep_cols)(TYPE *face, size_t n, size_t m, const int64_t *indptr,
                                   const int64_t *indices, const double *vals, int inverse,
                                   double *work)
{
    if (!inverse) {
        for (size_t r = 0; r < m; ++r) {
            double *out = work + r * m;
            memset(out, 0, m * sizeof(double));
            for (int64_t p = indptr[r]; p < indptr[r + 1]; ++p) {
                const double v = vals[p];
                const TYPE *src = face + (size_t)indices[p] * n;
                for (size_t j = 0; j < m; ++j)
                    out[j] += v * (double)src[j];
            }
        }
    } else {
        memset(work, 0, m * m * sizeof(double));
        for (size_t r = 0; r < m; ++r) {
            const TYPE *src = face + r * n;
            for (int64_t p = indptr[r]; p < indptr[r + 1]; ++p) {
                const double v = vals[p];
                double *out = work + (size_t)indices[p] * m;
                for (size_t j = 0; j < m; ++j)
                    out[j] += v * (double)src[j];
            }
        }
    }
    for (size_t r = 0; r < m; ++r)
        for (size_t j = 0; j < m; ++j)
            face[r * n + j] = (TYPE)work[r * m + j];
}

int SUFFIX(wt_istep2)(TYPE *a, size_t batch, size_t n, size_t m, const int64_t *indptr,
                      const int64_t *indices, const double *vals, int inverse)
{
    int st = wt__check_csr(n, m, indptr, indices);
    if (st != WT_OK)
        return st;
    int failed = 0;
#ifdef _OPENMP
#pragma omp parallel if (batch > 8) reduction(|:failed)
#endif
    {
        double *work = malloc(m * (m + 1) * sizeof(double));
        if (!work) {
            failed = 1;
        } else {
#ifdef _OPENMP
#pragma omp for schedule(static)
#endif
            for (ptrdiff_t b = 0; b < (ptrdiff_t)batch; ++b) {
                TYPE *face = a + (size_t)b * n * n;
                /* The nonstandard step is S X S^T; both orders of the two passes give it,
                 * and the inverse S^T Y S is the same two passes with the transpose. */
                for (size_t i = 0; i < m; ++i)           /* along each row */
                    SUFFIX(wt__istep_vec)(face + i * n, 1, m, indptr, indices, vals, inverse,
                                          work);
                SUFFIX(wt__istep_cols)(face, n, m, indptr, indices, vals, inverse, work);
            }
            free(work);
        }
    }
    return failed ? WT_ERR_NOMEM : WT_OK;
}
