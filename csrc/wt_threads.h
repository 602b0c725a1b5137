/* The one thread setting of every C kernel (OpenMP regions), set from Python
 * (wavetensor.set_threads, or WAVETENSOR_THREADS at import). */
#ifndef WT_THREADS_H
#define WT_THREADS_H

/* Set the number of threads kernels use (values < 1 mean one thread). */
void wt_set_threads(int n);
/* Threads a kernel should use: the setting, or OpenMP's default if never set (1 without
 * OpenMP). */
int wt_get_threads(void);

#endif
