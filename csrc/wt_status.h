/* Status codes returned by every wavetensor C kernel.  The Cython layer maps
 * each code to a specific Python exception (wavetensor/_status.pyx). */
#ifndef WT_STATUS_H
#define WT_STATUS_H

enum wt_status {
    WT_OK = 0,
    WT_ERR_NOMEM = 1,          /* allocation failed */
    WT_ERR_SIZE = 2,           /* grid size is not a power of two >= 2 */
    WT_ERR_LEVELS = 3,         /* levels outside 0..log2(n) */
    WT_ERR_FILTER = 4,         /* filter length is zero or odd */
    WT_ERR_LAYOUT = 5,         /* unknown 2-D layout code */
    WT_ERR_BLOCK = 6,          /* inconsistent block description */
    WT_ERR_OVERFLOW = 7,       /* index or count does not fit */
    WT_ERR_ORDER = 8,          /* product order outside the supported range */
    WT_ERR_STENCIL = 9,        /* connection-coefficient stencil is malformed */
    WT_ERR_BUDGET = 10,        /* the result would exceed the caller's entry limit */
    WT_ERR_NONFINITE = 11,     /* the input holds a NaN or an infinity */
    WT_ERR_KEEP = 12           /* entries to keep per row outside 1 .. the row length */
};

#endif
