"""Cython bindings of the periodized DWT kernels (csrc/wt_dwt_template.h).

Python callers (wavetensor._transforms) have already validated sizes, levels
and dtypes and made the arrays C-contiguous; these functions only dispatch on
the dtype and release the GIL around the C call.
"""
cimport cython
from libc.math cimport round, sqrt
from libc.stdint cimport int64_t
from wavetensor._ext cimport _ckernels as ck
from wavetensor._ext._status cimport check_status

ctypedef fused real:
    float
    double


@cython.boundscheck(False)
def dwt1(const real[:, ::1] x, real[:, ::1] out, const double[::1] lo, const double[::1] hi,
         int levels, bint inverse):
    """Batched 1-D periodized (inverse) DWT of the rows of ``x`` into ``out``."""
    cdef size_t batch = x.shape[0], n = x.shape[1], flen = lo.shape[0]
    cdef int st
    if batch == 0:
        return
    with nogil:
        if real is double:
            if inverse:
                st = ck.wt_idwt1_d(&x[0, 0], &out[0, 0], batch, n, &lo[0], &hi[0], flen, levels)
            else:
                st = ck.wt_dwt1_d(&x[0, 0], &out[0, 0], batch, n, &lo[0], &hi[0], flen, levels)
        else:
            if inverse:
                st = ck.wt_idwt1_f(&x[0, 0], &out[0, 0], batch, n, &lo[0], &hi[0], flen, levels)
            else:
                st = ck.wt_dwt1_f(&x[0, 0], &out[0, 0], batch, n, &lo[0], &hi[0], flen, levels)
    check_status(st, "1-D transform")


@cython.boundscheck(False)
def dwt2(const real[:, :, ::1] x, real[:, ::1] out, const double[::1] lo, const double[::1] hi,
         int levels, int layout, bint inverse):
    """Batched 2-D periodized (inverse) DWT of ``x`` (batch, n, n) into ``out`` (batch, n*n)."""
    cdef size_t batch = x.shape[0], n = x.shape[1], flen = lo.shape[0]
    cdef int st
    if batch == 0:
        return
    with nogil:
        if real is double:
            if inverse:
                st = ck.wt_idwt2_d(&x[0, 0, 0], &out[0, 0], batch, n, &lo[0], &hi[0], flen, levels, layout)
            else:
                st = ck.wt_dwt2_d(&x[0, 0, 0], &out[0, 0], batch, n, &lo[0], &hi[0], flen, levels, layout)
        else:
            if inverse:
                st = ck.wt_idwt2_f(&x[0, 0, 0], &out[0, 0], batch, n, &lo[0], &hi[0], flen, levels, layout)
            else:
                st = ck.wt_dwt2_f(&x[0, 0, 0], &out[0, 0], batch, n, &lo[0], &hi[0], flen, levels, layout)
    check_status(st, "2-D transform")


@cython.boundscheck(False)
def interval_step(real[:, ::1] a, size_t m, const int64_t[::1] indptr, const int64_t[::1] indices,
                  const double[::1] vals, bint two_d, bint inverse):
    """One interval-wavelet step (wavetensor/_interval.py) in place.

    ``a`` is (batch, n) for 1-D (the step acts on the first ``m`` entries of each row) or
    (batch, n*n) for 2-D faces (the step acts on the leading m x m block along both axes).
    """
    cdef size_t batch = a.shape[0], n
    cdef int st
    if batch == 0:
        return
    if indptr.shape[0] != m + 1 or indices.shape[0] != vals.shape[0] or \
            <size_t>indptr[m] > <size_t>indices.shape[0]:
        raise ValueError("interval step: inconsistent CSR arrays")
    if two_d:
        n = <size_t>(round(sqrt(a.shape[1])))
        if n * n != <size_t>a.shape[1]:
            raise ValueError("interval step: faces must be n*n long")
    else:
        n = a.shape[1]
    with nogil:
        if real is double:
            if two_d:
                st = ck.wt_istep2_d(&a[0, 0], batch, n, m, &indptr[0], &indices[0], &vals[0], inverse)
            else:
                st = ck.wt_istep1_d(&a[0, 0], batch, n, m, &indptr[0], &indices[0], &vals[0], inverse)
        else:
            if two_d:
                st = ck.wt_istep2_f(&a[0, 0], batch, n, m, &indptr[0], &indices[0], &vals[0], inverse)
            else:
                st = ck.wt_istep1_f(&a[0, 0], batch, n, m, &indptr[0], &indices[0], &vals[0], inverse)
    check_status(st, "interval transform step")
