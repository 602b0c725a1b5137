/* Instantiates the interval-step template once per data type. */
#include <stdlib.h>
#include "wt_interval.h"
#include "wt_status.h"

/* The CSR description of an m x m step acting inside vectors of length n. */
static int wt__check_csr(size_t n, size_t m, const int64_t *indptr, const int64_t *indices)
{
    if (m < 2 || m > n || (m & 1))
        return WT_ERR_SIZE;
    if (indptr[0] != 0)
        return WT_ERR_BLOCK;
    for (size_t r = 0; r < m; ++r) {
        if (indptr[r + 1] < indptr[r])
            return WT_ERR_BLOCK;
        for (int64_t p = indptr[r]; p < indptr[r + 1]; ++p)
            if (indices[p] < 0 || (size_t)indices[p] >= m)
                return WT_ERR_BLOCK;
    }
    return WT_OK;
}

#define WT_TEMPLATE "wt_interval_template.h"
#include "wt_instantiate.h"
