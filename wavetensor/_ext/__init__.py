"""Compiled Cython bindings of the C kernels in ``csrc/`` (private).

Every ``cdef extern`` declaration is in ``_ckernels.pxd``; ``_status`` maps C status codes to
Python exceptions.  Importing this package from a source checkout that was never built fails
with a one-line instruction instead of a circular-import error.
"""
import os as _os

try:
    from wavetensor._ext import _status  # noqa: F401  (probe: are the extensions built?)
except ImportError as _exc:  # pragma: no cover - depends on how the package was installed
    _here = _os.path.dirname(_os.path.dirname(_os.path.abspath(__file__)))
    raise ImportError(
        f"wavetensor is imported from its source tree ({_here}) whose compiled extensions "
        f"are not built: run from another folder, or install it editable with "
        f"'pip install --no-build-isolation -e .' (see CONTRIBUTING.md)") from _exc
