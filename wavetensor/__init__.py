"""wavetensor: product-integral binding coefficients for any mix of orthogonal wavelet bases.

See ``SPEC.md`` (section 3) for the public API contract.
"""
from wavetensor._version import __version__
from wavetensor._families import Family, canonical, families, get_family
from wavetensor._transforms import basis_matrix, forward, inverse

__all__ = [
    "__version__",
    "Family",
    "basis_matrix",
    "canonical",
    "families",
    "forward",
    "get_family",
    "inverse",
]
