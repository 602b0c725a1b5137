"""1-D function blocks, their prototypes and supports, and the 2-D block lists.

A 1-D *item* is ``(family, kind, level)`` with kind 0 = scaling function φ and
1 = wavelet ψ; its translations t = 0 .. n/2^level − 1 are shifts of the
prototype (t = 0) by t·2^level samples.  The canonical 1-D basis with L levels
is [φ_L, ψ_L, ψ_{L−1}, …, ψ_1]; 2-D nonstandard blocks pair row and column
items of the same level (docs/design.md §2.1).
"""
from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache

import numpy as np

from wavetensor._transforms import inverse

__all__ = ["Block2D", "blocks_1d", "blocks_2d_nonstandard", "prototype", "support_arc",
           "vector_arc", "item_family", "split_item_family", "is_explicit", "item_rows",
           "INTERVAL_TAG"]

PHI, PSI = 0, 1

#: Suffix of an item family on the interval (docs/design.md §2.1 writes a basis ``family:interval``).
INTERVAL_TAG = ":interval"


def item_family(family: str, boundary: str) -> str:
    """The family string of a 1-D item: ``family`` or ``family:interval``.

    Haar on the interval is the periodized Haar basis bit for bit (it never wraps), so its
    items stay ``"haar"`` and keep sliding; every other family on the interval is tagged.
    """
    if boundary == "periodic" or family == "haar":
        return family
    return family + INTERVAL_TAG


def split_item_family(spec: str) -> tuple[str, str]:
    """``"db3:interval"`` -> ``("db3", "interval")``; ``"db3"`` -> ``("db3", "periodic")``."""
    if spec.endswith(INTERVAL_TAG):
        return spec[: -len(INTERVAL_TAG)], "interval"
    return spec, "periodic"


def is_explicit(key) -> bool:
    """Whether a branch key holds an interval item: such branches are tabulated explicitly
    (boundary functions are not translates of one another, so nothing slides)."""
    return any(f.endswith(INTERVAL_TAG) for f, _, _ in key)


@lru_cache(maxsize=1024)
def item_rows(spec: str, kind: int, level: int, n: int):
    """All n >> level functions of a 1-D item, transposed: a CSR (n, n >> level) matrix.

    Row x lists the functions nonzero at sample x (column = translation, i.e. position
    within the item's canonical block) with their values: the rows of
    ``basis_matrix(family, n, levels=level, boundary=...)`` that make up the block.  The
    level-l functions do not depend on how many coarser levels follow, so one matrix per
    (item, n) serves every ``levels``.
    """
    import scipy.sparse as sp

    family, boundary = split_item_family(spec)
    m = n >> level
    lo = 0 if kind == PHI else m
    # Only the block's rows of W: the synthesis of its m unit coefficient vectors.
    unit = np.zeros((m, n))
    unit[np.arange(m), lo + np.arange(m)] = 1.0
    rows = inverse(unit, family, shape=(n,), levels=level, boundary=boundary)
    out = sp.csr_matrix(np.ascontiguousarray(rows.T))
    out.sort_indices()
    return out


@lru_cache(maxsize=4096)
def prototype(family: str, kind: int, level: int, n: int) -> np.ndarray:
    """Samples of the 1-D function (kind, level) at translation 0 on the n-grid.

    ``family`` may be an interval item family (``"db3:interval"``): its translation 0 is
    the first function of the block (a boundary function).
    """
    if family.endswith(INTERVAL_TAG):
        row = np.asarray(item_rows(family, kind, level, n)[:, 0].toarray()).ravel()
        row.setflags(write=False)
        return row
    coeffs = np.zeros(n)
    # Level-l decomposition: [φ_l (n/2^l) | ψ_l (n/2^l) | finer details].
    coeffs[0 if kind == PHI else n >> level] = 1.0
    row = inverse(coeffs, family, shape=(n,), levels=level)
    row.setflags(write=False)
    return row


@lru_cache(maxsize=4096)
def support_arc(family: str, kind: int, level: int, n: int) -> tuple[int, int]:
    """Smallest circular arc [start, start + length) holding every nonzero sample."""
    return vector_arc(prototype(family, kind, level, n))


def vector_arc(samples) -> tuple[int, int]:
    """Smallest circular arc [start, start + length) holding every nonzero of ``samples``."""
    n = samples.size
    nz = np.flatnonzero(samples)
    if nz.size == 0:
        raise ArithmeticError("empty prototype")
    if nz.size == n:
        return 0, n
    gaps = np.diff(np.concatenate([nz, [nz[0] + n]]))
    g = int(np.argmax(gaps))
    start = int(nz[(g + 1) % nz.size])
    length = n - (int(gaps[g]) - 1)
    return start, length


def blocks_1d(levels: int, n: int):
    """Canonical 1-D blocks: list of (kind, level, start, count)."""
    out = [(PHI, levels, 0, n >> levels)]
    for lev in range(levels, 0, -1):
        out.append((PSI, lev, n >> lev, n >> lev))
    return out


@dataclass(frozen=True)
class Block2D:
    """A nonstandard 2-D block: row and column kinds at one level, side h = n >> level."""

    row_kind: int
    col_kind: int
    level: int
    start: int
    side: int


def blocks_2d_nonstandard(levels: int, n: int):
    """Canonical nonstandard blocks [A_L, H_L, V_L, D_L, …, H_1, V_1, D_1]."""
    h = n >> levels
    out = [Block2D(PHI, PHI, levels, 0, h)]
    pos = h * h
    for lev in range(levels, 0, -1):
        h = n >> lev
        # cH: detail along axis 0 (rows), cV: along axis 1, cD: both.
        for rk, ck in ((PSI, PHI), (PHI, PSI), (PSI, PSI)):
            out.append(Block2D(rk, ck, lev, pos, h))
            pos += h * h
    return out
