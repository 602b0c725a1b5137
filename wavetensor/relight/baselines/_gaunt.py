"""The SH triple product: real Gaunt coefficients and a relighter with V and T apart.

``Γ[i, j, k] = ∫_S² Z_i Z_j Z_k dω`` for the real harmonics of :mod:`._sh` (index
``l^2 + l + m``).  The product of three harmonics of degree <= D is a polynomial of degree
<= 3D on the sphere, so a Gauss-Legendre rule in cos θ with ``ceil((3D + 1) / 2)`` nodes and
``3D + 1`` equally spaced azimuths integrates it exactly: Γ is exact to round-off.  In the
notation of ``sympy.physics.wigner.real_gaunt`` (whose real harmonics differ from ours by
(-1)^m for m != 0, no Condon-Shortley phase here), ``Γ = (-1)^(m1 + m2 + m3) real_gaunt``.

With V and T apart (the triple product of the SH literature), the transport can change with
the view without re-projecting the visibility: a frame is ``B_p = V_p^T M(L) T_p`` with
``M(L)[i, j] = Σ_k Γ[i, j, k] L_k``.  Unlike the double product, this is the integral of the
three *truncated* expansions, not of the truncated product V·T.
"""
from __future__ import annotations

import functools
import time

import numpy as np

__all__ = ["sh_gaunt", "SHTripleRelighter"]


@functools.lru_cache(maxsize=4)
def _gaunt(D):
    from wavetensor.relight.baselines._sh import real_sh

    nt = (3 * D + 2) // 2 + 1
    nphi = 3 * D + 2
    x, wx = np.polynomial.legendre.leggauss(nt)
    phi = 2 * np.pi * np.arange(nphi) / nphi
    st = np.sqrt(1 - x * x)
    d = np.stack([np.outer(st, np.cos(phi)), np.outer(st, np.sin(phi)),
                  np.outer(x, np.ones(nphi))], axis=-1).reshape(-1, 3)
    w = np.outer(wx, np.full(nphi, 2 * np.pi / nphi)).reshape(-1)
    Z = real_sh(D, d)
    G = np.einsum("q,qi,qj,qk->ijk", w, Z, Z, Z, optimize=True)
    G[np.abs(G) < 64 * np.finfo(np.float64).eps * np.abs(G).max()] = 0.0
    G.setflags(write=False)
    return G


def sh_gaunt(degree):
    """The real Gaunt tensor of degree <= ``degree``.

    Parameters
    ----------
    degree : int
        Highest degree D (each factor).

    Returns
    -------
    ndarray, shape (K, K, K), K = (D + 1)^2, read-only
        ``Γ[i, j, k] = ∫ Z_i Z_j Z_k dω``, exact to round-off (entries at round-off are 0).
    """
    from wavetensor.relight.baselines._sh import _check_degree

    return _gaunt(_check_degree(degree))


class SHTripleRelighter:
    """SH triple product: V_p and T_p each in real SH of degree <= D, lighting too.

    Parameters
    ----------
    V, T : (P, 6, n, n) arrays
        Visibility and transport (T carries dω) on the cube map.
    degree : int
        Highest degree D of all three factors.

    Attributes
    ----------
    Vs, Ts : (P, (D + 1)^2) arrays
        The projections (visibility with the exact solid angles; transport divided by dω
        first, so both are densities on the sphere).
    """

    def __init__(self, V, T, degree):
        from wavetensor.relight._envmap import cube_solid_angles
        from wavetensor.relight.baselines._sh import SHRelighter, cube_sh_basis

        V, T = np.asarray(V), np.asarray(T)
        if V.shape != T.shape or V.ndim != 4:
            raise ValueError(f"V {V.shape} and T {T.shape} must both be (P, 6, n, n)")
        self.n, self.degree = V.shape[-1], int(degree)
        P = len(V)
        Y = cube_sh_basis(self.n, self.degree)
        w = cube_solid_angles(self.n).reshape(-1)
        self._light = SHRelighter(np.zeros((0, Y.shape[1])), self.n, self.degree)
        Yw, YG = w[:, None] * Y @ self._light._Ginv, Y @ self._light._Ginv
        self.Vs, self.Ts = np.empty((P, Y.shape[1])), np.empty((P, Y.shape[1]))
        step = max(1, (1 << 22) // Y.shape[0])              # bounded working memory
        for s in range(0, P, step):
            self.Vs[s:s + step] = V[s:s + step].reshape(-1, Y.shape[0]).astype(np.float64) @ Yw
            self.Ts[s:s + step] = T[s:s + step].reshape(-1, Y.shape[0]) @ YG
        self.gaunt = sh_gaunt(self.degree)
        self.last_timing = {}

    @property
    def stored_per_vertex(self):
        """2 (D + 1)^2 numbers per vertex."""
        return float(2 * self.Vs.shape[1])

    def relight(self, L):
        """Relit radiance (P, C) under L (6, n, n, C)."""
        t0 = time.perf_counter()
        c = self._light.lighting_coefficients(L)
        c = c[:, None] if c.ndim == 1 else c
        M = np.einsum("ijk,kc->cij", self.gaunt, c)
        t1 = time.perf_counter()
        out = np.stack([np.einsum("pi,ij,pj->p", self.Vs, M[ch], self.Ts, optimize=True)
                        for ch in range(M.shape[0])], axis=1)
        t2 = time.perf_counter()
        self.last_timing = {"transform_s": t1 - t0, "bilinear_s": t2 - t1, "total_s": t2 - t0,
                            "method": "sh_triple", "degree": self.degree}
        return out[:, 0] if np.ndim(L) == 3 else out

