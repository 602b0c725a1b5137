"""Real spherical harmonics on the cube map, and SH relighting (Sloan, Kautz, Snyder 2002).

Real orthonormal spherical harmonics Z_lm, 0 <= l <= D, -l <= m <= l, index ``k = l^2 + l + m``
((D + 1)^2 functions), in the graphics convention (no Condon-Shortley phase: Z_1,-1, Z_10,
Z_11 are proportional to y, z, x)::

    Z_lm = sqrt(2) (-1)^m Re Y_l^m   (m > 0),   Y_l^0   (m = 0),   sqrt(2) (-1)^m Im Y_l^|m|   (m < 0)

with Y_l^m the complex harmonics (Condon-Shortley phase included, as in scipy).  A direction
d = (x, y, z) has polar angle ``arccos z`` and azimuth ``atan2(y, x)``.

Evaluation (``backend=``): ``"scipy"`` (``scipy.special.sph_harm_y_all``, all degrees in one
call; the default, chosen by ``benchmarks/bench_sh_library.py``: see ``docs/baselines.md``),
``"ducc0"`` (``ducc0.sht.synthesis_general``, one call per function) and ``"pyshtools"``
(``pyshtools.expand.LSQ_G``, orthonormal, no Condon-Shortley phase).  All three give the same
matrix to round-off.

Projection on the cube map.  The quadrature is the cube map's own: pixel centres with their
exact solid angles dω_x (:func:`wavetensor.relight.cube_solid_angles`).  On it the sampled
harmonics are orthonormal only up to the quadrature error, ``G = Y^T diag(dω) Y = I + O(h^2)``
(:func:`sh_gram`); the lighting is therefore projected by discrete least squares,
``l = G^{-1} Y^T diag(dω) L`` (``projection="least_squares"``, the dω-weighted orthogonal
projection onto the sampled harmonics; ``"quadrature"`` takes ``l = Y^T diag(dω) L``, Sloan
et al.'s plain projection).  The per-vertex transport vector of the fixed view is
``t_p = Y^T (V_p T_p)`` (T already carries dω), and a frame is ``B_p = t_p . l``: with least
squares this is exactly ``sum_x V_p T_p (P_D L)(x)``, the pixel sum under the lighting's
projection onto degree <= D, so it equals the pixel truth when L lies in that span and
converges to it as D grows.
"""
from __future__ import annotations

import functools
import math
import time

import numpy as np

__all__ = ["SH_BACKENDS", "sh_count", "sh_index", "sh_degree_for", "real_sh", "cube_sh_basis",
           "sh_gram", "SHRelighter"]

#: Libraries that evaluate the harmonics (see the module docstring).
SH_BACKENDS = ("scipy", "ducc0", "pyshtools")
#: The default backend (measured: ``benchmarks/results/sh_library.json``).
DEFAULT_BACKEND = "scipy"


def sh_count(degree):
    """Number of real harmonics of degree <= ``degree``.

    Parameters
    ----------
    degree : int
        Highest degree D.

    Returns
    -------
    int
        (D + 1)^2.
    """
    return (int(degree) + 1) ** 2


def sh_index(l, m):
    """Index of Z_lm in the order of :func:`real_sh`.

    Parameters
    ----------
    l, m : int
        Degree and order, -l <= m <= l.

    Returns
    -------
    int
        l^2 + l + m.
    """
    return l * l + l + m


def sh_degree_for(count):
    """The SH degree whose coefficient count is nearest a wavelet budget.

    Parameters
    ----------
    count : int
        A number of coefficients (>= 1).

    Returns
    -------
    int
        The degree D whose (D + 1)^2 is nearest to ``count`` (the lower one on a tie):
        64 -> 7, 128 -> 10 (121), 256 -> 15.
    """
    count = int(count)
    if count < 1:
        raise ValueError(f"count {count}: at least one coefficient")
    lo = max(0, math.isqrt(count) - 1)
    return min((lo, lo + 1), key=lambda d: (abs(sh_count(d) - count), d))


def _check_degree(degree):
    if isinstance(degree, (bool, np.bool_)) or not isinstance(degree, (int, np.integer)):
        raise TypeError(f"degree must be a non-negative integer, got {degree!r}")
    if degree < 0:
        raise ValueError(f"degree {degree}: must be >= 0")
    return int(degree)


def _angles(directions):
    d = np.asarray(directions, dtype=np.float64)
    if d.shape[-1] != 3:
        raise ValueError(f"directions must end with an axis of 3, got shape {d.shape}")
    d = d.reshape(-1, 3)
    r = np.linalg.norm(d, axis=1)
    if not np.all(r > 0):
        raise ValueError("directions must be non-zero")
    theta = np.arccos(np.clip(d[:, 2] / r, -1.0, 1.0))
    phi = np.mod(np.arctan2(d[:, 1], d[:, 0]), 2 * np.pi)
    return theta, phi


def _scipy(D, theta, phi):
    from scipy.special import sph_harm_y_all

    Y = sph_harm_y_all(D, D, theta, phi)              # (D+1, 2D+1, P), m index mod 2D+1
    out = np.empty((theta.size, sh_count(D)))
    r2 = math.sqrt(2.0)
    for l in range(D + 1):
        out[:, sh_index(l, 0)] = Y[l, 0].real
        for m in range(1, l + 1):
            s = r2 * (-1.0) ** m
            out[:, sh_index(l, m)] = s * Y[l, m].real
            out[:, sh_index(l, -m)] = s * Y[l, m].imag
    return out


def _ducc0(D, theta, phi):
    import ducc0

    loc = np.ascontiguousarray(np.stack([theta, phi], axis=1))
    nalm = (D + 1) * (D + 2) // 2
    out = np.empty((theta.size, sh_count(D)))
    r2 = 1.0 / math.sqrt(2.0)
    alm = np.zeros((1, nalm), dtype=np.complex128)
    for m in range(D + 1):
        for l in range(m, D + 1):
            slot = m * (2 * D + 1 - m) // 2 + l          # healpy order
            for sign in ((1,) if m == 0 else (1, -1)):
                # real map = sum a_l0 Y_l0 + 2 Re(a_lm Y_lm), m > 0
                alm[0, slot] = 1.0 if m == 0 else (r2 * (-1) ** m if sign > 0
                                                   else -1j * r2 * (-1) ** m)
                f = ducc0.sht.synthesis_general(alm=alm, spin=0, lmax=D, loc=loc,
                                                epsilon=1e-13)
                out[:, sh_index(l, sign * m)] = f[0]
                alm[0, slot] = 0.0
    return out


def _pyshtools(D, theta, phi):
    import pyshtools

    G = pyshtools.expand.LSQ_G(90.0 - np.degrees(theta), np.degrees(phi), D, norm=4,
                               csphase=1)
    out = np.empty((theta.size, sh_count(D)))
    for l in range(D + 1):
        base = l * l                                      # cos m = 0..l, then sin m = 1..l
        for m in range(l + 1):
            out[:, sh_index(l, m)] = G[:, base + m]
        for m in range(1, l + 1):
            out[:, sh_index(l, -m)] = G[:, base + l + m]
    return out


def real_sh(degree, directions, backend=DEFAULT_BACKEND):
    """Real orthonormal spherical harmonics of degree <= ``degree`` at ``directions``.

    Parameters
    ----------
    degree : int
        Highest degree D >= 0.
    directions : (..., 3) array
        Directions (need not be unit).
    backend : {"scipy", "ducc0", "pyshtools"}
        Library that evaluates them (same values to round-off).

    Returns
    -------
    ndarray, shape (M, (D + 1)^2)
        Row per direction (flattened), column ``l^2 + l + m``.
    """
    D = _check_degree(degree)
    if backend not in SH_BACKENDS:
        raise ValueError(f"backend {backend!r}: choose from {', '.join(SH_BACKENDS)}")
    theta, phi = _angles(directions)
    return {"scipy": _scipy, "ducc0": _ducc0, "pyshtools": _pyshtools}[backend](D, theta, phi)


@functools.lru_cache(maxsize=8)
def _cube_basis(n, D, backend):
    from wavetensor.relight._envmap import cube_directions

    Y = real_sh(D, cube_directions(n), backend)
    Y.setflags(write=False)
    return Y


def cube_sh_basis(n, degree, backend=DEFAULT_BACKEND):
    """The harmonics at the 6 n^2 cube-map pixel centres (cached).

    Parameters
    ----------
    n : int
        Cube-map face side.
    degree : int
        Highest degree D.
    backend : {"scipy", "ducc0", "pyshtools"}
        Library that evaluates them.

    Returns
    -------
    ndarray, shape (6 n^2, (D + 1)^2), read-only
        Rows in the order of ``cube_directions(n).reshape(-1, 3)``.
    """
    return _cube_basis(int(n), _check_degree(degree), backend)


def sh_gram(n, degree, backend=DEFAULT_BACKEND):
    """The Gram matrix of the sampled harmonics on the cube quadrature.

    Parameters
    ----------
    n : int
        Cube-map face side.
    degree : int
        Highest degree D.
    backend : str
        As for :func:`cube_sh_basis`.

    Returns
    -------
    ndarray, shape ((D + 1)^2, (D + 1)^2)
        ``G = Y^T diag(dω) Y`` with the exact per-texel solid angles: the identity up to the
        quadrature error (second order in the pixel size).
    """
    from wavetensor.relight._envmap import cube_solid_angles

    Y = cube_sh_basis(n, degree, backend)
    w = cube_solid_angles(n).reshape(-1)
    return Y.T @ (w[:, None] * Y)


class SHRelighter:
    """Diffuse/glossy PRT with real spherical harmonics for a fixed view (Sloan et al. 2002).

    Parameters
    ----------
    transport : (P, (D + 1)^2) array
        Per-vertex transport vectors ``t_p = Y^T (V_p T_p)`` (see :meth:`from_pixels`).
    n : int
        Cube-map face side.
    degree : int
        Highest degree D.
    projection : {"least_squares", "quadrature"}
        How the lighting is projected (module docstring).
    backend : str
        SH library (module docstring).

    Notes
    -----
    Fixed view only: ``t_p`` bakes the BRDF for the scene's view direction at each vertex.
    """

    def __init__(self, transport, n, degree, projection="least_squares",
                 backend=DEFAULT_BACKEND):
        self.n, self.degree = int(n), _check_degree(degree)
        self.K = sh_count(self.degree)
        t = np.ascontiguousarray(transport, dtype=np.float64)
        if t.ndim != 2 or t.shape[1] != self.K:
            raise ValueError(f"transport must be (P, {self.K}), got {t.shape}")
        if projection not in ("least_squares", "quadrature"):
            raise ValueError(f"projection {projection!r}: use 'least_squares' or 'quadrature'")
        self.transport, self.projection, self.backend = t, projection, backend
        from wavetensor.relight._envmap import cube_solid_angles

        self._w = cube_solid_angles(self.n).reshape(-1)
        Y = cube_sh_basis(self.n, self.degree, backend)
        self._Yw = np.ascontiguousarray((Y * self._w[:, None]).T)        # (K, N)
        G = self._Yw @ Y
        self.gram_defect = float(np.abs(G - np.eye(self.K)).max())
        self._Ginv = np.linalg.inv(G) if projection == "least_squares" else None
        self.last_timing = {}

    @classmethod
    def from_pixels(cls, VT, n, degree, **kw):
        """From pixel-domain products V_p T_p, shape (P, 6, n, n) or (P, 6 n^2)."""
        VT = np.asarray(VT, dtype=np.float64).reshape(len(VT), -1)
        Y = cube_sh_basis(n, degree, kw.get("backend", DEFAULT_BACKEND))
        return cls(VT @ Y, n, degree, **kw)

    @property
    def n_vertices(self):
        return self.transport.shape[0]

    @property
    def stored_per_vertex(self):
        """(D + 1)^2 numbers per vertex (dense, no indices)."""
        return float(self.K)

    def lighting_coefficients(self, L):
        """(K, C) coefficients of a (6, n, n, C) or (6, n, n) lighting."""
        L = np.asarray(L, dtype=np.float64)
        if L.shape[:3] != (6, self.n, self.n) or L.ndim not in (3, 4):
            raise ValueError(f"lighting must have shape (6, {self.n}, {self.n}[, C]), "
                             f"got {L.shape}")
        Lf = L.reshape(6 * self.n * self.n, -1)
        c = self._Yw @ Lf
        return self._Ginv @ c if self._Ginv is not None else c

    def relight(self, L):
        """Relit radiance (P, C) (or (P,) for scalar lighting): ``t_p . l``."""
        t0 = time.perf_counter()
        c = self.lighting_coefficients(L)
        t1 = time.perf_counter()
        out = self.transport @ c
        t2 = time.perf_counter()
        self.last_timing = {"transform_s": t1 - t0, "contract_s": 0.0, "bilinear_s": t2 - t1,
                            "total_s": t2 - t0, "method": "sh", "degree": self.degree,
                            "coefficients": self.K}
        return out[:, 0] if np.ndim(L) == 3 else out
