"""Files the relighting jobs write: views as EXR (linear) and tone-mapped PNG, JSON documents."""
from __future__ import annotations

import os

from wavetensor._atomic import write_json

__all__ = ["write_view", "write_json"]


def write_view(folder, stem, img, rel_to=None):
    """``stem.exr`` (linear) and ``stem.png`` (tone-mapped) in ``folder``; returns the paths
    (relative to ``rel_to`` if given, e.g. the folder that holds metrics.json)."""
    from wavetensor.relight._envmap import write_image

    exr = os.path.join(folder, stem + ".exr")
    png = os.path.join(folder, stem + ".png")
    write_image(exr, img)
    write_image(png, img)
    if rel_to is not None:
        exr, png = os.path.relpath(exr, rel_to), os.path.relpath(png, rel_to)
    return {"exr": exr, "png": png}
