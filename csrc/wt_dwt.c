/* Instantiates the transform template once per data type. */
#include <stdlib.h>
#include "wt_dwt.h"
#include "wt_status.h"

int wt_log2_exact(size_t n)
{
    int j = 0;
    if (n < 2 || (n & (n - 1)) != 0)
        return -1;
    while (((size_t)1 << j) < n)
        ++j;
    return j;
}

#define WT_TEMPLATE "wt_dwt_template.h"
#include "wt_instantiate.h"
