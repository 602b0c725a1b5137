"""Input checks shared by the public functions: each error names the argument and the fix."""
from __future__ import annotations

import numpy as np

__all__ = ["check_grid", "check_levels", "check_layout", "check_finite", "check_input_file",
           "log2_exact"]

LAYOUTS = ("nonstandard", "standard")


def log2_exact(n, what="n"):
    """log2 of a power of two n >= 2, or a ValueError that says how to fix it."""
    if isinstance(n, (bool, np.bool_)) or not isinstance(n, (int, np.integer)):
        raise TypeError(f"{what} must be an integer power of two, got {n!r}")
    n = int(n)
    if n < 2 or n & (n - 1):
        lower = 1 << max(1, n.bit_length() - 1) if n >= 2 else 2
        raise ValueError(f"{what} = {n} is not a power of two >= 2; resample or pad the signal "
                         f"to {lower} or {lower * 2} samples per axis")
    return n.bit_length() - 1


def check_grid(shape, what="shape"):
    """Normalise a grid shape to a tuple (n,), (n, n) or (6, n, n); return (shape, n, J)."""
    if isinstance(shape, (int, np.integer)) and not isinstance(shape, bool):
        shape = (int(shape),)
    try:
        entries = tuple(shape)
    except TypeError:
        raise TypeError(f"{what} must be an int or a tuple (n,), (n, n) or (6, n, n), "
                        f"got {shape!r}") from None
    for s in entries:
        if isinstance(s, (bool, np.bool_)) or not isinstance(s, (int, np.integer)):
            raise TypeError(f"{what} = {shape!r} must contain integers only, got {s!r}")
    shape = tuple(int(s) for s in entries)
    if len(shape) == 1:
        n = shape[0]
    elif len(shape) == 2:
        if shape[0] != shape[1]:
            raise ValueError(f"{what} = {shape}: 2-D grids must be square (n, n)")
        n = shape[0]
    elif len(shape) == 3:
        if shape[0] != 6 or shape[1] != shape[2]:
            raise ValueError(f"{what} = {shape}: a cube map has shape (6, n, n)")
        n = shape[1]
    else:
        raise ValueError(f"{what} = {shape}: expected (n,), (n, n) or a cube map (6, n, n)")
    J = log2_exact(n, f"{what} side")
    return shape, n, J


def check_levels(levels, J, what="levels"):
    if levels is None:
        return J
    if isinstance(levels, (bool, np.bool_)) or not isinstance(levels, (int, np.integer)):
        raise TypeError(f"{what} must be an integer between 0 and {J}, got {levels!r}")
    levels = int(levels)
    if not 0 <= levels <= J:
        raise ValueError(f"{what} = {levels} is out of range: a grid of side {1 << J} allows "
                         f"0 <= levels <= {J} (None means {J})")
    return levels


def check_layout(layout):
    if layout not in LAYOUTS:
        raise ValueError(f"layout = {layout!r} is unknown; use 'nonstandard' (Ng et al., default) "
                         f"or 'standard'")
    return layout


def check_finite(x, what="x"):
    if not np.all(np.isfinite(x)):
        bad = int(np.count_nonzero(~np.isfinite(x)))
        raise ValueError(f"{what} contains {bad} NaN or Inf value(s); replace them "
                         f"(e.g. numpy.nan_to_num) before transforming")


def check_input_file(path, extensions, kind, what):
    """An existing file with one of ``extensions``: returns (path, lower-case extension).

    ``kind`` names the file type in the error ("image", "mesh"), ``what`` the file itself
    ("environment map", "mesh file").
    """
    import os

    path = os.fspath(path)
    ext = os.path.splitext(path)[1].lower()
    if ext not in extensions:
        raise ValueError(f"{path!r}: unsupported {kind} type {ext or '(none)'}; "
                         f"use one of {', '.join(extensions)}")
    if not os.path.isfile(path):
        raise FileNotFoundError(f"{what} {path!r} does not exist")
    return path, ext
