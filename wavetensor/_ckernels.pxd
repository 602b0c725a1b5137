# All C declarations of the wavetensor core, in one place.
# Every kernel is pure C: it never touches Python objects and never raises,
# so all are declared noexcept nogil and called inside `with nogil:` blocks.

cdef extern from "wt_status.h" nogil:
    cdef enum wt_status:
        WT_OK
        WT_ERR_NOMEM
        WT_ERR_SIZE
        WT_ERR_LEVELS
        WT_ERR_FILTER
        WT_ERR_LAYOUT
        WT_ERR_BLOCK
        WT_ERR_OVERFLOW
        WT_ERR_ORDER
        WT_ERR_STENCIL

cdef extern from "wt_dwt.h" nogil:
    int WT_LAYOUT_NONSTANDARD
    int WT_LAYOUT_STANDARD
    int wt_log2_exact(size_t n) noexcept
    int wt_dwt1_d(const double *inp, double *out, size_t batch, size_t n, const double *lo, const double *hi, size_t flen, int levels) noexcept
    int wt_idwt1_d(const double *inp, double *out, size_t batch, size_t n, const double *lo, const double *hi, size_t flen, int levels) noexcept
    int wt_dwt2_d(const double *inp, double *out, size_t batch, size_t n, const double *lo, const double *hi, size_t flen, int levels, int layout) noexcept
    int wt_idwt2_d(const double *inp, double *out, size_t batch, size_t n, const double *lo, const double *hi, size_t flen, int levels, int layout) noexcept
    int wt_dwt1_f(const float *inp, float *out, size_t batch, size_t n, const double *lo, const double *hi, size_t flen, int levels) noexcept
    int wt_idwt1_f(const float *inp, float *out, size_t batch, size_t n, const double *lo, const double *hi, size_t flen, int levels) noexcept
    int wt_dwt2_f(const float *inp, float *out, size_t batch, size_t n, const double *lo, const double *hi, size_t flen, int levels, int layout) noexcept
    int wt_idwt2_f(const float *inp, float *out, size_t batch, size_t n, const double *lo, const double *hi, size_t flen, int levels, int layout) noexcept
