"""Supported orthogonal wavelet families, their aliases and (repaired) filters."""
from __future__ import annotations

import hashlib
import re
from dataclasses import dataclass
from functools import lru_cache

import numpy as np

from wavetensor._filter_data import FILTERS, PUBLISHED_DEFECT, REPAIRED_DEFECT, VANISHING_MOMENTS

__all__ = ["Family", "families", "canonical", "get_family", "filter_hash", "family_table",
           "measured_defect"]

#: Paper-style aliases (the number is the filter length, as in Michiels et al.).
ALIASES = {"H": "haar", "D4": "db2", "D6": "db3", "D8": "db4", "Coif5": "coif5", "Sym5": "sym5"}

_NON_ORTHOGONAL = re.compile(r"^(bior|rbio|dmey|gaus|mexh|morl|cgau|shan|fbsp|cmor)", re.I)


@dataclass(frozen=True)
class Family:
    """An orthogonal wavelet family with its analysis filters.

    Attributes
    ----------
    name : str
        Canonical (PyWavelets) name.
    dec_lo, dec_hi : numpy.ndarray
        Analysis low- and high-pass filters, float64, read-only.
    vanishing_moments : int
        Vanishing moments of the wavelet.
    """

    name: str
    dec_lo: np.ndarray
    dec_hi: np.ndarray
    vanishing_moments: int

    @property
    def filter_length(self) -> int:
        return int(self.dec_lo.size)

    @property
    def aliases(self) -> tuple[str, ...]:
        return tuple(a for a, c in ALIASES.items() if c == self.name)

    @property
    def published_defect(self) -> float:
        """max|W Wᵀ − I| (n = 64) with PyWavelets' published filter table."""
        return float(PUBLISHED_DEFECT[self.name])

    @property
    def repaired_defect(self) -> float:
        """max|W Wᵀ − I| (n = 64) with the filter shipped here."""
        return float(REPAIRED_DEFECT[self.name])


def families() -> list[str]:
    """Canonical names of all supported orthogonal wavelet families.

    Returns
    -------
    list of str
        Haar, then the Daubechies, Symlet and Coiflet families, in PyWavelets' names.

    Examples
    --------
    >>> import wavetensor as wt
    >>> "db3" in wt.families() and "sym5" in wt.families()
    True
    """
    order = {"haar": 0, "db": 1, "sym": 2, "coif": 3}

    def key(name):
        prefix = name.rstrip("0123456789")
        return order[prefix], int(name[len(prefix):] or 0)

    return sorted(FILTERS, key=key)


def canonical(name) -> str:
    """Canonical family name for a name or alias (``"D6"`` -> ``"db3"``).

    Raises
    ------
    ValueError
        For unknown or non-orthogonal wavelets; the message lists what is accepted.

    Parameters
    ----------
    name : str
        A canonical name (``"db3"``) or an alias of SPEC §2.1 (``"D6"``, ``"H"``, ...).

    Returns
    -------
    str
        The canonical (PyWavelets) name.

    Examples
    --------
    >>> import wavetensor as wt
    >>> wt.canonical("D6"), wt.canonical("Haar"), wt.canonical("sym5")
    ('db3', 'haar', 'sym5')
    """
    if isinstance(name, Family):
        return name.name
    if not isinstance(name, str):
        raise TypeError(f"family must be a string such as 'db3', got {type(name).__name__}")
    if name in ALIASES:
        return ALIASES[name]
    low = name.strip().lower()
    if low in FILTERS:
        return low
    if low == "db1":
        return "haar"
    accepted = ", ".join(families()) + "; aliases: " + ", ".join(f"{a}={c}" for a, c in ALIASES.items())
    if _NON_ORTHOGONAL.match(low):
        raise ValueError(f"family {name!r} is not an orthogonal wavelet with a finite filter; "
                         f"binding coefficients need an orthonormal basis. Accepted: {accepted}")
    raise ValueError(f"unknown wavelet family {name!r}. Accepted: {accepted}")


def get_family(name) -> Family:
    """The :class:`Family` for a name or alias.

    Parameters
    ----------
    name : str
        A canonical name or alias.

    Returns
    -------
    Family
        Filters (repaired where the published table is not orthonormal to 1e-15), aliases,
        vanishing moments and the recorded defects.

    Examples
    --------
    >>> import wavetensor as wt
    >>> wt.get_family("D4").filter_length
    4
    """
    return _family(canonical(name))


@lru_cache(maxsize=None)
def _family(cname: str) -> Family:
    lo = np.array(FILTERS[cname], dtype=np.float64)
    L = lo.size
    # Quadrature-mirror high-pass, with PyWavelets' sign convention.
    hi = np.array([(-1.0) ** (k + 1) * lo[L - 1 - k] for k in range(L)])
    lo.setflags(write=False)
    hi.setflags(write=False)
    return Family(cname, lo, hi, int(VANISHING_MOMENTS[cname]))


def filter_hash(names) -> str:
    """SHA-256 over the exact filter bytes of the given families (cache keys)."""
    digest = hashlib.sha256()
    for name in names:
        fam = get_family(name)
        digest.update(fam.name.encode())
        digest.update(fam.dec_lo.tobytes())
    return digest.hexdigest()


#: Grid size at which the published filters' defect was recorded.
PUBLISHED_N = 64


def measured_defect(name, n=PUBLISHED_N):
    """max|W Wᵀ − I| of the n × n full-depth basis matrix, measured now."""
    import numpy as np

    from wavetensor._transforms import basis_matrix

    W = basis_matrix(name, n)
    return float(np.abs(W @ W.T - np.eye(n)).max())


def family_table(names=(), n=PUBLISHED_N):
    """One dict per family: name, aliases, filter length, vanishing moments, measured and
    published orthonormality defects (what ``wavetensor families`` prints).

    Parameters
    ----------
    names : sequence of str
        Families or aliases to describe (default: every supported family).
    n : int
        Grid size at which the defect max|W W^T - I| is measured now.

    Returns
    -------
    list of dict
    """
    if names:
        selected = list(dict.fromkeys(canonical(name) for name in names))
    else:
        selected = families()
    out = []
    for name in selected:
        fam = get_family(name)
        out.append({
            "name": fam.name,
            "aliases": list(fam.aliases),
            "filter_length": fam.filter_length,
            "vanishing_moments": fam.vanishing_moments,
            "defect": measured_defect(fam.name, n),
            "published_defect": fam.published_defect,
        })
    return out
