"""The one place where C status codes become Python exceptions; the kernels' thread setting."""
from wavetensor._ext._ckernels cimport (
    WT_OK, WT_ERR_NOMEM, WT_ERR_SIZE, WT_ERR_LEVELS, WT_ERR_FILTER, WT_ERR_LAYOUT,
    WT_ERR_BLOCK, WT_ERR_OVERFLOW, WT_ERR_ORDER, WT_ERR_STENCIL, WT_ERR_BUDGET,
    WT_ERR_NONFINITE, WT_ERR_KEEP,
    wt_get_threads, wt_set_threads)

_MESSAGES = {
    WT_ERR_NOMEM: (MemoryError, "the C kernel could not allocate its work memory"),
    WT_ERR_SIZE: (ValueError, "grid size must be a power of two >= 2"),
    WT_ERR_LEVELS: (ValueError, "levels must lie between 0 and log2(n)"),
    WT_ERR_FILTER: (ValueError, "filter length must be even and >= 2"),
    WT_ERR_LAYOUT: (ValueError, "layout must be 'nonstandard' or 'standard'"),
    WT_ERR_BLOCK: (ValueError, "inconsistent block description passed to the C kernel"),
    WT_ERR_OVERFLOW: (OverflowError, "tensor index does not fit in 64 bits; use slice/contract"),
    WT_ERR_ORDER: (ValueError, "product order must be 2, 3 or 4"),
    WT_ERR_STENCIL: (ValueError, "connection-coefficient stencil is malformed"),
    WT_ERR_BUDGET: (MemoryError, "the result would exceed the memory budget"),
    WT_ERR_NONFINITE: (ValueError, "the input holds NaN or infinite values"),
    WT_ERR_KEEP: (ValueError, "entries kept per row must lie between 1 and the row length"),
}


cdef int check_status(int status, str context) except -1:
    if status == WT_OK:
        return 0
    exc, message = _MESSAGES.get(status, (RuntimeError, f"unknown C status code {status}"))
    raise exc(f"{context}: {message}")


def raise_for_status(int status, str context="wavetensor kernel"):
    """Raise the Python exception that corresponds to a C status code."""
    check_status(status, context)


def set_kernel_threads(int n):
    """Threads every C kernel uses from now on (see :func:`wavetensor.set_threads`)."""
    wt_set_threads(n)


def kernel_threads():
    """Threads the C kernels use now."""
    return wt_get_threads()
