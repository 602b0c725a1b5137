#include "wt_threads.h"
#ifdef _OPENMP
#include <omp.h>
#endif

static int wt_threads_setting = 0;     /* 0: never set */

void wt_set_threads(int n)
{
    wt_threads_setting = n < 1 ? 1 : n;
}

int wt_get_threads(void)
{
#ifdef _OPENMP
    return wt_threads_setting > 0 ? wt_threads_setting : omp_get_max_threads();
#else
    return 1;
#endif
}
