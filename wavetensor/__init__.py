"""wavetensor: product-integral binding coefficients for any mix of orthogonal wavelet bases.

The core: families and filters, periodized and interval transforms, binding tensors (discrete
and continuous), the tensor cache and the sampled-quadrature comparator.  The relighting
application is :mod:`wavetensor.relight` (imported on demand); the command line is
:mod:`wavetensor.cli`.  See docs/design.md §3 for the public API contract.
"""
# first: the OpenMP settings must be in the environment before libgomp is loaded
from wavetensor import _openmp  # noqa: F401, I001
from wavetensor._cache import CacheWarning
from wavetensor._config import (
                                MemoryBudgetError,
                                apply_threads,
                                get_memory_budget,
                                get_threads,
                                set_memory_budget,
                                set_threads,
)
from wavetensor._families import Family, canonical, families, get_family
from wavetensor._quadrature import quadrature_tensor
from wavetensor._tensor import BindingTensor, binding_tensor, product_integral
from wavetensor._transforms import basis_matrix, forward, inverse
from wavetensor._version import __version__

__all__ = [
    "__version__",
    "BindingTensor",
    "CacheWarning",
    "Family",
    "MemoryBudgetError",
    "basis_matrix",
    "binding_tensor",
    "canonical",
    "families",
    "forward",
    "get_family",
    "get_memory_budget",
    "get_threads",
    "inverse",
    "product_integral",
    "quadrature_tensor",
    "set_memory_budget",
    "set_threads",
]

apply_threads()
del apply_threads
