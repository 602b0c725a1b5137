/* Periodized orthonormal DWT, written once and included per data type.
 * Before inclusion define TYPE (float or double) and SUFFIX(name).
 *
 * With F the filter length, s = F/2 - 1 and the reversed filters
 * rlo[j] = dec_lo[F-1-j], rhi[j] = dec_hi[F-1-j], one analysis step on a
 * periodic signal x of even length m is
 *     a[o] = sum_j rlo[j] x[(2o + j - s) mod m],  d[o] = sum_j rhi[j] x[...],
 * which is PyWavelets' periodization convolution rewritten as a forward dot
 * product.  The synthesis step is its adjoint (the transform is orthogonal).
 */
#include <stdlib.h>
#include <string.h>

/* Private helpers get a per-type name. */
#define STEP_FWD SUFFIX(wt__step_fwd)
#define STEP_INV SUFFIX(wt__step_inv)
#define COLS_FWD SUFFIX(wt__cols_fwd)
#define COLS_INV SUFFIX(wt__cols_inv)
#define FILTERS SUFFIX(wt__filters)

static long SUFFIX(wt__mod)(long v, long m) { long r = v % m; return r < 0 ? r + m : r; }

/* Reversed filters rounded to TYPE (computed in double, rounded once). */
static void FILTERS(const double *lo, const double *hi, size_t F, TYPE *rlo, TYPE *rhi)
{
    for (size_t j = 0; j < F; ++j) {
        rlo[j] = (TYPE)lo[F - 1 - j];
        rhi[j] = (TYPE)hi[F - 1 - j];
    }
}

/* One analysis step on x[0..m): writes a into x[0..m/2) and d into x[m/2..m).
 * ext has room for m + F entries. */
static void STEP_FWD(TYPE *x, size_t m, const TYPE *rlo, const TYPE *rhi, size_t F, TYPE *ext)
{
    const long s = (long)F / 2 - 1;
    const size_t half = m / 2, next = m + F - 2;
    if ((size_t)s <= m && next - (size_t)s - m <= m) {
        /* ext = [last s samples | x | first F-2-s samples]: copies, no modulo. */
        memcpy(ext, x + m - (size_t)s, (size_t)s * sizeof(TYPE));
        memcpy(ext + s, x, m * sizeof(TYPE));
        memcpy(ext + s + m, x, (next - (size_t)s - m) * sizeof(TYPE));
    } else {
        /* Filters longer than the signal wrap several times. */
        for (size_t t = 0; t < next; ++t)
            ext[t] = x[SUFFIX(wt__mod)((long)t - s, (long)m)];
    }
    for (size_t o = 0; o < half; ++o) {
        const TYPE *e = ext + 2 * o;
        TYPE a = 0, d = 0;
        for (size_t j = 0; j < F; ++j) {
            a += rlo[j] * e[j];
            d += rhi[j] * e[j];
        }
        x[o] = a;
        x[half + o] = d;
    }
}

/* Adjoint of STEP_FWD: x[0..m/2) holds a, x[m/2..m) holds d; x becomes the
 * reconstructed signal.  ext has room for m + F entries. */
static void STEP_INV(TYPE *x, size_t m, const TYPE *rlo, const TYPE *rhi, size_t F, TYPE *ext)
{
    const long s = (long)F / 2 - 1;
    const size_t half = m / 2, next = m + F - 2;
    memset(ext, 0, next * sizeof(TYPE));
    for (size_t o = 0; o < half; ++o) {
        const TYPE a = x[o], d = x[half + o];
        TYPE *e = ext + 2 * o;
        for (size_t j = 0; j < F; ++j)
            e[j] += rlo[j] * a + rhi[j] * d;
    }
    if ((size_t)s <= m && next - (size_t)s - m <= m) {
        /* Fold the wrapped ends back: x = body + head + tail, no modulo. */
        const size_t tail = next - (size_t)s - m;
        memcpy(x, ext + s, m * sizeof(TYPE));
        for (size_t t = 0; t < (size_t)s; ++t) x[m - (size_t)s + t] += ext[t];
        for (size_t t = 0; t < tail; ++t) x[t] += ext[(size_t)s + m + t];
    } else {
        memset(x, 0, m * sizeof(TYPE));
        for (size_t t = 0; t < next; ++t)
            x[SUFFIX(wt__mod)((long)t - s, (long)m)] += ext[t];
    }
}

/* Analysis step along axis 0 of the block X[0..m) x [0..ncols) (row stride ld),
 * all columns at once so that the inner loop runs over contiguous memory.
 * tmp has room for m * ncols entries. */
static void COLS_FWD(TYPE *X, size_t ld, size_t m, size_t ncols, const TYPE *rlo,
                     const TYPE *rhi, size_t F, TYPE *tmp)
{
    const long s = (long)F / 2 - 1;
    const size_t half = m / 2;
    memset(tmp, 0, m * ncols * sizeof(TYPE));
    for (size_t o = 0; o < half; ++o) {
        TYPE *A = tmp + o * ncols, *D = tmp + (half + o) * ncols;
        for (size_t j = 0; j < F; ++j) {
            const TYPE *row = X + (size_t)SUFFIX(wt__mod)((long)(2 * o + j) - s, (long)m) * ld;
            const TYPE cl = rlo[j], ch = rhi[j];
            for (size_t c = 0; c < ncols; ++c) {
                A[c] += cl * row[c];
                D[c] += ch * row[c];
            }
        }
    }
    for (size_t r = 0; r < m; ++r)
        memcpy(X + r * ld, tmp + r * ncols, ncols * sizeof(TYPE));
}

/* Adjoint of COLS_FWD. */
static void COLS_INV(TYPE *X, size_t ld, size_t m, size_t ncols, const TYPE *rlo,
                     const TYPE *rhi, size_t F, TYPE *tmp)
{
    const long s = (long)F / 2 - 1;
    const size_t half = m / 2;
    memset(tmp, 0, m * ncols * sizeof(TYPE));
    for (size_t o = 0; o < half; ++o) {
        const TYPE *A = X + o * ld, *D = X + (half + o) * ld;
        for (size_t j = 0; j < F; ++j) {
            TYPE *row = tmp + (size_t)SUFFIX(wt__mod)((long)(2 * o + j) - s, (long)m) * ncols;
            const TYPE cl = rlo[j], ch = rhi[j];
            for (size_t c = 0; c < ncols; ++c)
                row[c] += cl * A[c] + ch * D[c];
        }
    }
    for (size_t r = 0; r < m; ++r)
        memcpy(X + r * ld, tmp + r * ncols, ncols * sizeof(TYPE));
}

static int SUFFIX(wt__check)(size_t n, size_t flen, int levels)
{
    int J = wt_log2_exact(n);
    if (J < 0) return WT_ERR_SIZE;
    if (flen < 2 || (flen & 1)) return WT_ERR_FILTER;
    if (levels < 0 || levels > J) return WT_ERR_LEVELS;
    return WT_OK;
}

/* Batched 1-D analysis (inverse = 0) or synthesis (inverse = 1). */
static int SUFFIX(wt__run1)(const TYPE *in, TYPE *out, size_t batch, size_t n, const double *dec_lo,
                            const double *dec_hi, size_t flen, int levels, int inverse)
{
    int st = SUFFIX(wt__check)(n, flen, levels);
    if (st != WT_OK) return st;
    TYPE *buf = malloc((2 * flen + n + flen) * sizeof(TYPE));
    if (!buf) return WT_ERR_NOMEM;
    TYPE *rlo = buf, *rhi = buf + flen, *ext = buf + 2 * flen;
    FILTERS(dec_lo, dec_hi, flen, rlo, rhi);
    for (size_t b = 0; b < batch; ++b) {
        TYPE *x = out + b * n;
        if (x != in + b * n) memcpy(x, in + b * n, n * sizeof(TYPE));
        if (inverse) {
            for (int l = levels; l >= 1; --l)
                STEP_INV(x, n >> (l - 1), rlo, rhi, flen, ext);
        } else {
            size_t m = n;
            for (int l = 0; l < levels; ++l, m /= 2)
                STEP_FWD(x, m, rlo, rhi, flen, ext);
        }
    }
    free(buf);
    return WT_OK;
}

int SUFFIX(wt_dwt1)(const TYPE *in, TYPE *out, size_t batch, size_t n,
                    const double *dec_lo, const double *dec_hi, size_t flen, int levels)
{
    return SUFFIX(wt__run1)(in, out, batch, n, dec_lo, dec_hi, flen, levels, 0);
}

int SUFFIX(wt_idwt1)(const TYPE *in, TYPE *out, size_t batch, size_t n,
                     const double *dec_lo, const double *dec_hi, size_t flen, int levels)
{
    return SUFFIX(wt__run1)(in, out, batch, n, dec_lo, dec_hi, flen, levels, 1);
}

/* Canonical nonstandard order <-> Mallat pyramid layout of an n x n image. */
static void SUFFIX(wt__pyramid_to_canonical)(const TYPE *X, TYPE *out, size_t n, int levels, int inverse)
{
    size_t pos = 0, mL = n >> levels;
    for (size_t r = 0; r < mL; ++r, pos += mL) {
        if (inverse) memcpy((TYPE *)X + r * n, out + pos, mL * sizeof(TYPE));
        else memcpy(out + pos, X + r * n, mL * sizeof(TYPE));
    }
    for (int l = levels; l >= 1; --l) {
        const size_t h = n >> l;
        /* cH = detail along axis 0 (bottom-left), cV = detail along axis 1
         * (top-right), cD = detail along both (bottom-right). */
        const size_t r0[3] = {h, 0, h}, c0[3] = {0, h, h};
        for (int q = 0; q < 3; ++q)
            for (size_t r = 0; r < h; ++r, pos += h) {
                TYPE *row = (TYPE *)X + (r0[q] + r) * n + c0[q];
                if (inverse) memcpy(row, out + pos, h * sizeof(TYPE));
                else memcpy(out + pos, row, h * sizeof(TYPE));
            }
    }
}

/* One image: analysis in the chosen layout, into canonical order. */
static void SUFFIX(wt__fwd2)(const TYPE *src, TYPE *dst, size_t n, const TYPE *rlo, const TYPE *rhi,
                             size_t flen, int levels, int layout, TYPE *ext, TYPE *X, TYPE *tmp)
{
    const size_t nn = n * n;
    if (layout == WT_LAYOUT_NONSTANDARD) {
        memcpy(X, src, nn * sizeof(TYPE));
        size_t m = n;
        for (int l = 0; l < levels; ++l, m /= 2) {
            for (size_t r = 0; r < m; ++r)
                STEP_FWD(X + r * n, m, rlo, rhi, flen, ext);
            COLS_FWD(X, n, m, m, rlo, rhi, flen, tmp);
        }
        SUFFIX(wt__pyramid_to_canonical)(X, dst, n, levels, 0);
    } else {
        if (dst != src) memcpy(dst, src, nn * sizeof(TYPE));
        for (size_t r = 0; r < n; ++r) {
            size_t m = n;
            for (int l = 0; l < levels; ++l, m /= 2)
                STEP_FWD(dst + r * n, m, rlo, rhi, flen, ext);
        }
        size_t m = n;
        for (int l = 0; l < levels; ++l, m /= 2)
            COLS_FWD(dst, n, m, n, rlo, rhi, flen, tmp);
    }
}

/* One image: synthesis from canonical order (the adjoint of wt__fwd2). */
static void SUFFIX(wt__inv2)(const TYPE *src, TYPE *dst, size_t n, const TYPE *rlo, const TYPE *rhi,
                             size_t flen, int levels, int layout, TYPE *ext, TYPE *X, TYPE *tmp)
{
    const size_t nn = n * n;
    if (layout == WT_LAYOUT_NONSTANDARD) {
        SUFFIX(wt__pyramid_to_canonical)(X, (TYPE *)src, n, levels, 1);
        for (int l = levels; l >= 1; --l) {
            const size_t m = n >> (l - 1);
            COLS_INV(X, n, m, m, rlo, rhi, flen, tmp);
            for (size_t r = 0; r < m; ++r)
                STEP_INV(X + r * n, m, rlo, rhi, flen, ext);
        }
        memcpy(dst, X, nn * sizeof(TYPE));
    } else {
        if (dst != src) memcpy(dst, src, nn * sizeof(TYPE));
        for (int l = levels; l >= 1; --l)
            COLS_INV(dst, n, n >> (l - 1), n, rlo, rhi, flen, tmp);
        for (size_t r = 0; r < n; ++r)
            for (int l = levels; l >= 1; --l)
                STEP_INV(dst + r * n, n >> (l - 1), rlo, rhi, flen, ext);
    }
}

static int SUFFIX(wt__run2)(const TYPE *in, TYPE *out, size_t batch, size_t n, const double *dec_lo,
                            const double *dec_hi, size_t flen, int levels, int layout, int inverse)
{
    int st = SUFFIX(wt__check)(n, flen, levels);
    if (st != WT_OK) return st;
    if (layout != WT_LAYOUT_NONSTANDARD && layout != WT_LAYOUT_STANDARD) return WT_ERR_LAYOUT;
    const size_t nn = n * n;
    TYPE *buf = malloc((2 * flen + n + flen + 2 * nn) * sizeof(TYPE));
    if (!buf) return WT_ERR_NOMEM;
    TYPE *rlo = buf, *rhi = buf + flen, *ext = buf + 2 * flen;
    TYPE *X = ext + n + flen, *tmp = X + nn;
    FILTERS(dec_lo, dec_hi, flen, rlo, rhi);
    for (size_t b = 0; b < batch; ++b) {
        if (inverse)
            SUFFIX(wt__inv2)(in + b * nn, out + b * nn, n, rlo, rhi, flen, levels, layout, ext, X, tmp);
        else
            SUFFIX(wt__fwd2)(in + b * nn, out + b * nn, n, rlo, rhi, flen, levels, layout, ext, X, tmp);
    }
    free(buf);
    return WT_OK;
}

int SUFFIX(wt_dwt2)(const TYPE *in, TYPE *out, size_t batch, size_t n,
                    const double *dec_lo, const double *dec_hi, size_t flen, int levels, int layout)
{
    return SUFFIX(wt__run2)(in, out, batch, n, dec_lo, dec_hi, flen, levels, layout, 0);
}

int SUFFIX(wt_idwt2)(const TYPE *in, TYPE *out, size_t batch, size_t n,
                     const double *dec_lo, const double *dec_hi, size_t flen, int levels, int layout)
{
    return SUFFIX(wt__run2)(in, out, batch, n, dec_lo, dec_hi, flen, levels, layout, 1);
}

#undef STEP_FWD
#undef STEP_INV
#undef COLS_FWD
#undef COLS_INV
#undef FILTERS
