"""Baselines beside the triple products (issue 22): the double product and spherical harmonics.

* :class:`DoubleRelighter` — Ng, Ramamoorthi, Hanrahan 2003: the per-vertex product V_p T_p in
  one orthonormal basis (Haar, or a smooth family periodized or on the interval), truncated per
  vertex; a frame is B_p = sum_k (V T)_pk L_k, exact with nothing truncated.  Fixed view.
* :class:`SHRelighter` — Sloan, Kautz, Snyder 2002: real spherical harmonics of degree <= D
  projected on the cube map with exact solid angles.  Fixed view.
* :class:`SHTripleRelighter` — the SH triple product (real Gaunt coefficients,
  :func:`sh_gaunt`): V and T projected apart, so the transport may change with the view.
* :class:`StoredPixelRelighter` — the pixel-domain comparator at its strongest for a fixed
  view: V_p T_p stored once per vertex (block sums at n / 2**k).

:func:`precompute_products` casts the rays once and returns all of them with the ground truth.
"""
from wavetensor.relight.baselines._double import DoubleRelighter
from wavetensor.relight.baselines._gaunt import SHTripleRelighter, sh_gaunt
from wavetensor.relight.baselines._pixel import StoredPixelRelighter
from wavetensor.relight.baselines._products import Products, precompute_products
from wavetensor.relight.baselines._sh import (
    SH_BACKENDS,
    SHRelighter,
    cube_sh_basis,
    real_sh,
    sh_count,
    sh_degree_for,
    sh_gram,
    sh_index,
)

__all__ = ["DoubleRelighter", "Products", "SHRelighter", "SHTripleRelighter", "SH_BACKENDS",
           "StoredPixelRelighter", "cube_sh_basis", "precompute_products", "real_sh", "sh_count",
           "sh_degree_for", "sh_gaunt", "sh_gram", "sh_index"]
