"""1-D function blocks, their prototypes and supports, and the 2-D block lists.

A 1-D *item* is ``(family, kind, level)`` with kind 0 = scaling function φ and
1 = wavelet ψ; its translations t = 0 .. n/2^level − 1 are shifts of the
prototype (t = 0) by t·2^level samples.  The canonical 1-D basis with L levels
is [φ_L, ψ_L, ψ_{L−1}, …, ψ_1]; 2-D nonstandard blocks pair row and column
items of the same level (SPEC §2.1).
"""
from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache

import numpy as np

from wavetensor._transforms import inverse

__all__ = ["Block2D", "blocks_1d", "blocks_2d_nonstandard", "prototype", "support_arc"]

PHI, PSI = 0, 1


@lru_cache(maxsize=4096)
def prototype(family: str, kind: int, level: int, n: int) -> np.ndarray:
    """Samples of the 1-D function (kind, level) at translation 0 on the n-grid."""
    coeffs = np.zeros(n)
    # Level-l decomposition: [φ_l (n/2^l) | ψ_l (n/2^l) | finer details].
    coeffs[0 if kind == PHI else n >> level] = 1.0
    row = inverse(coeffs, family, shape=(n,), levels=level)
    row.setflags(write=False)
    return row


@lru_cache(maxsize=4096)
def support_arc(family: str, kind: int, level: int, n: int) -> tuple[int, int]:
    """Smallest circular arc [start, start + length) holding every nonzero sample."""
    nz = np.flatnonzero(prototype(family, kind, level, n))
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
