/* See wt_relight.h. */
#include <stdlib.h>
#include "wt_relight.h"
#include "wt_status.h"

int wt_bilinear(size_t P, size_t C, size_t N, const int64_t *vp, const int64_t *vi,
                const double *vd, const int64_t *tp, const int64_t *ti, const double *td,
                const int64_t *mp, const int32_t *mi, const double *md, double *out,
                int num_threads, int64_t *scanned)
{
    int status = WT_OK;
    int64_t total = 0;
    if (num_threads < 1) num_threads = 1;
    #pragma omp parallel num_threads(num_threads) reduction(+:total)
    {
        double *buf = calloc(N + 1, sizeof(double));
        double *acc = calloc(C + 1, sizeof(double));
        unsigned char *hit = calloc(N + 1, 1);   /* a byte map stays in L1 for large N */
        if (!buf || !acc || !hit) {
            #pragma omp atomic write
            status = WT_ERR_NOMEM;
        } else {
            #pragma omp for schedule(dynamic, 16)
            for (size_t p = 0; p < P; ++p) {
                for (int64_t q = tp[p]; q < tp[p + 1]; ++q) {
                    buf[ti[q]] += td[q];   /* += : rows formed from a table repeat indices */
                    hit[ti[q]] = 1;
                }
                for (size_t c = 0; c < C; ++c) acc[c] = 0.0;
                for (int64_t a = vp[p]; a < vp[p + 1]; ++a) {
                    const double x = vd[a];
                    const int64_t row = vi[a];
                    total += mp[row + 1] - mp[row];
                    for (int64_t e = mp[row]; e < mp[row + 1]; ++e) {
                        if (!hit[mi[e]]) continue;
                        const double w = buf[mi[e]] * x;
                        const double *m = md + (size_t)e * C;
                        for (size_t c = 0; c < C; ++c) acc[c] += w * m[c];
                    }
                }
                for (int64_t q = tp[p]; q < tp[p + 1]; ++q) {
                    buf[ti[q]] = 0.0;
                    hit[ti[q]] = 0;
                }
                for (size_t c = 0; c < C; ++c) out[p * C + c] = acc[c];
            }
        }
        free(buf);
        free(acc);
        free(hit);
    }
    *scanned = total;
    return status;
}

/* ------------------------------------------------------------------------------------------ */
/* The "split" route: the dense coarse block through a Haar pyramid, and the split bilinear.  */
/* ------------------------------------------------------------------------------------------ */
#define WT_SPLIT_GROUP 8            /* transport functions per pyramid pass */

typedef double wt_v4d __attribute__((vector_size(32)));
typedef float wt_v4f __attribute__((vector_size(16)));

/* Load 4 consecutive values of the template's TYPE as 4 doubles. */
#define WT_LOAD4(dst, ptr)                                                               \
    do {                                                                                 \
        if (sizeof(*(ptr)) == sizeof(double)) {                                          \
            __builtin_memcpy(&(dst), (ptr), sizeof(wt_v4d));                             \
        } else {                                                                         \
            wt_v4f f_;                                                                   \
            __builtin_memcpy(&f_, (ptr), sizeof f_);                                     \
            (dst) = __builtin_convertvector(f_, wt_v4d);                                 \
        }                                                                                \
    } while (0)

#if defined(__GNUC__) && (defined(__x86_64__) || defined(__i386__))
#define WT_HAVE_AVX2_PATH 1
#endif

static int wt_use_avx2 = -1;

static void wt_detect_avx2(void)
{
#ifdef WT_HAVE_AVX2_PATH
    if (wt_use_avx2 < 0) {
        __builtin_cpu_init();
        wt_use_avx2 = __builtin_cpu_supports("avx2") && __builtin_cpu_supports("fma");
    }
#else
    wt_use_avx2 = 0;
#endif
}

#define WT_TEMPLATE "wt_relight_template.h"
#include "wt_instantiate.h"
