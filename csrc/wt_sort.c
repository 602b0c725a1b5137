/* LSD radix sort of (key, value) pairs and key decoding. */
#include <stdlib.h>
#include <string.h>
#include "wt_binding.h"
#include "wt_status.h"

#define RADIX_BITS 11
#define RADIX_SIZE (1u << RADIX_BITS)

int wt_sort_pairs(uint64_t *keys, double *vals, size_t count, int bits)
{
    if (count < 2 || bits <= 0) return WT_OK;
    uint64_t *k2 = malloc(count * sizeof(uint64_t));
    double *v2 = malloc(count * sizeof(double));
    size_t *hist = malloc(RADIX_SIZE * sizeof(size_t));
    if (!k2 || !v2 || !hist) { free(k2); free(v2); free(hist); return WT_ERR_NOMEM; }
    uint64_t *ks = keys, *kd = k2;
    double *vs = vals, *vd = v2;
    for (int shift = 0; shift < bits; shift += RADIX_BITS) {
        memset(hist, 0, RADIX_SIZE * sizeof(size_t));
        for (size_t i = 0; i < count; ++i) hist[(ks[i] >> shift) & (RADIX_SIZE - 1)]++;
        /* A digit shared by every key leaves the order unchanged: skip the pass. */
        if (hist[(ks[0] >> shift) & (RADIX_SIZE - 1)] == count) continue;
        size_t sum = 0;
        for (size_t b = 0; b < RADIX_SIZE; ++b) { size_t h = hist[b]; hist[b] = sum; sum += h; }
        for (size_t i = 0; i < count; ++i) {
            size_t o = hist[(ks[i] >> shift) & (RADIX_SIZE - 1)]++;
            kd[o] = ks[i];
            vd[o] = vs[i];
        }
        uint64_t *tk = ks; ks = kd; kd = tk;
        double *tv = vs; vs = vd; vd = tv;
    }
    if (ks != keys) {
        memcpy(keys, ks, count * sizeof(uint64_t));
        memcpy(vals, vs, count * sizeof(double));
    }
    free(k2); free(v2); free(hist);
    return WT_OK;
}

void wt_decode_keys(const uint64_t *keys, size_t count, int d, int logN, int64_t *coords)
{
    const uint64_t mask = (logN >= 64) ? ~(uint64_t)0 : (((uint64_t)1 << logN) - 1);
    for (int f = 0; f < d; ++f) {
        const int shift = logN * (d - 1 - f);
        int64_t *out = coords + (size_t)f * count;
        for (size_t i = 0; i < count; ++i) out[i] = (int64_t)((keys[i] >> shift) & mask);
    }
}
