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

#define TYPE double
#define SUFFIX(name) name##_d
#include "wt_dwt_template.h"
#undef TYPE
#undef SUFFIX

#define TYPE float
#define SUFFIX(name) name##_f
#include "wt_dwt_template.h"
#undef TYPE
#undef SUFFIX
