"""Light and camera changing every frame: view-dependent BRDF tables (docs/design.md §6).

Visibility is precomputed once per vertex, independent of the view; the transport of every
frame comes from a table of the BRDF's wavelet coefficients at quantised mirror directions,
so a frame at a new camera, or a new material, casts no ray.

Imported on demand with :mod:`wavetensor.relight`.
"""
from wavetensor.relight.dynamic._relighter import VIEW_METHODS, ViewRelighter, view_directions
from wavetensor.relight.dynamic._table import (
    DEFAULT_RESOLUTION,
    LOOKUPS,
    TABLE_VERSION,
    BRDFTable,
    build_table,
    reflect,
    table_params,
)
from wavetensor.relight.dynamic._truth import encode_visibility, table_truth, view_truth

__all__ = [
    "BRDFTable",
    "DEFAULT_RESOLUTION",
    "LOOKUPS",
    "TABLE_VERSION",
    "VIEW_METHODS",
    "ViewRelighter",
    "build_table",
    "encode_visibility",
    "reflect",
    "table_params",
    "table_truth",
    "view_directions",
    "view_truth",
]
