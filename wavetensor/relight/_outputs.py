"""Files the relighting jobs write: views as EXR (linear) and tone-mapped PNG, JSON documents."""
from __future__ import annotations

import contextlib
import os
import shutil
import tempfile

from wavetensor._atomic import write_json

__all__ = ["write_view", "write_json", "staged_folder"]


@contextlib.contextmanager
def staged_folder(out):
    """Yield a temporary folder beside ``out``; on success its files move into ``out``.

    A job writes everything into the temporary folder; only when it finishes is that folder
    renamed to ``out`` (or, if ``out`` exists, its files moved in one by one with
    ``os.replace``).  A failed run removes the temporary folder and leaves ``out`` as it was.
    """
    final = os.path.abspath(os.fspath(out))
    if os.path.exists(final) and not os.path.isdir(final):
        raise ValueError(f"out = {os.fspath(out)!r} is a file; give a folder name")
    parent = os.path.dirname(final)
    os.makedirs(parent, exist_ok=True)
    tmp = tempfile.mkdtemp(prefix=f".{os.path.basename(final)}.", suffix=".partial", dir=parent)
    try:
        yield tmp
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        raise
    if not os.path.exists(final):
        os.rename(tmp, final)
        return
    for root, _, files in os.walk(tmp):
        dest = os.path.join(final, os.path.relpath(root, tmp))
        os.makedirs(dest, exist_ok=True)
        for name in files:
            os.replace(os.path.join(root, name), os.path.join(dest, name))
    shutil.rmtree(tmp, ignore_errors=True)


def write_view(folder, stem, img, rel_to=None, exposure=0.0):
    """``stem.exr`` (linear) and ``stem.png`` (tone-mapped, ``exposure`` stops) in ``folder``;
    returns the paths (relative to ``rel_to`` if given, e.g. the folder of metrics.json)."""
    from wavetensor.relight._envmap import write_image

    exr = os.path.join(folder, stem + ".exr")
    png = os.path.join(folder, stem + ".png")
    write_image(exr, img)
    write_image(png, img, exposure=exposure)
    if rel_to is not None:
        exr, png = os.path.relpath(exr, rel_to), os.path.relpath(png, rel_to)
    return {"exr": exr, "png": png}
