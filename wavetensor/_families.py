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
    """Canonical family name for a name, alias or ``pywt.Wavelet`` (``"D6"`` -> ``"db3"``).

    Names and aliases are case-insensitive (``"d6"``, ``"SYM5"``, ``"Haar"``).  An orthogonal
    ``pywt.Wavelet`` is accepted by its name when its filter is this family's (to 1e-10:
    the shipped filters are PyWavelets' tables repaired to 1e-15, see ``docs/filters.md``).

    Raises
    ------
    ValueError
        For unknown or non-orthogonal wavelets; the message lists what is accepted.

    Parameters
    ----------
    name : str or pywt.Wavelet
        A canonical name (``"db3"``), an alias of docs/design.md §2.1 (``"D6"``, ``"H"``, ...), in any
        case, or an orthogonal ``pywt.Wavelet``.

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
    if _is_pywt_wavelet(name):
        return _from_pywt(name)
    if not isinstance(name, str):
        raise TypeError(f"family must be a string such as 'db3' or a pywt.Wavelet, got "
                        f"{type(name).__name__}")
    if name in ALIASES:
        return ALIASES[name]
    low = name.strip().lower()
    if low in FILTERS:
        return low
    if low in _ALIASES_LOWER:
        return _ALIASES_LOWER[low]
    if low == "db1":
        return "haar"
    accepted = ", ".join(families()) + "; aliases: " + ", ".join(f"{a}={c}" for a, c in ALIASES.items())
    if _NON_ORTHOGONAL.match(low):
        raise ValueError(f"family {name!r} is not an orthogonal wavelet with a finite filter; "
                         f"binding coefficients need an orthonormal basis. Accepted: {accepted}")
    raise ValueError(f"unknown wavelet family {name!r}. Accepted: {accepted}")


_ALIASES_LOWER = {a.lower(): c for a, c in ALIASES.items()}


def _is_pywt_wavelet(obj):
    return (type(obj).__name__ == "Wavelet" and hasattr(obj, "dec_lo")
            and hasattr(obj, "orthogonal") and hasattr(obj, "name"))


def _from_pywt(w):
    """Canonical name of a pywt.Wavelet; refused unless orthogonal with a known filter."""
    label = getattr(w, "name", "") or "(unnamed)"
    name = canonical(str(getattr(w, "name", "")))      # refuses non-orthogonal families
    ours = np.array(FILTERS[name], dtype=np.float64)
    theirs = np.asarray(w.dec_lo, dtype=np.float64)
    if theirs.shape != ours.shape or np.abs(theirs - ours).max() > 1e-10:
        raise ValueError(f"pywt.Wavelet {label!r} has a filter that is not PyWavelets' {name} "
                         f"(custom filter banks are not supported); pass the family name")
    if not w.orthogonal:
        raise ValueError(f"pywt.Wavelet {label!r} is not marked orthogonal; binding "
                         f"coefficients need an orthonormal basis (pass the family name)")
    return name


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
