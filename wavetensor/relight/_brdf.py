"""BRDFs and the per-vertex transport T_p[x] = rho(omega_x, omega_o, n_p) max(0, n_p . omega_x) d omega_x.

Directions omega_x are the cube-map pixel centres of :mod:`wavetensor.relight._envmap` and d omega_x
their exact solid angles, so that for any lighting L the reflected radiance is
``B_p = sum_x V_p[x] T_p[x] L[x]``.  omega_o is the unit vector from the vertex to the camera.

Two models, vectorised over vertices and directions:

* :class:`Lambert`: rho = albedo / pi.
* :class:`Glossy`: a diffuse part plus a normalised lobe,

  - ``model="phong"``: rho_s = specular (s + 2) / (2 pi) max(0, r . omega_x)^s around the mirror
    direction r = 2 (n . omega_o) n - omega_o (energy-normalised: with omega_o = n the lobe
    reflects exactly ``specular`` of a uniform environment);
  - ``model="blinn"``: rho_s = specular c(s) max(0, n . h)^s, h = (omega_x + omega_o)/|.|, with
    c(s) = 1 / max over view angles of the lobe's directional albedo (:func:`blinn_normalisation`,
    computed by quadrature, not the usual (s + 8) / (8 pi) approximation, which reflects up to
    7.5 % more than ``specular``), so the furnace gives at most ``specular``.
"""
from __future__ import annotations

from functools import lru_cache

import numpy as np

from wavetensor.relight._defaults import CHUNK_ELEMENTS
from wavetensor.relight._envmap import cube_directions, cube_solid_angles

__all__ = ["Lambert", "Glossy", "transport", "make_brdf", "blinn_albedo", "blinn_normalisation"]

_CHUNK_ELEMENTS = CHUNK_ELEMENTS


def _as_albedo(value, P, what):
    a = np.asarray(value, dtype=np.float64)
    if a.ndim == 0:
        a = np.full(P, float(a))
    if a.shape != (P,):
        raise ValueError(f"{what} must be a scalar or one value per vertex ({P},), got {a.shape}")
    if np.any(a < 0):
        raise ValueError(f"{what} must be non-negative")
    return a


class Lambert:
    """Diffuse reflection, rho = albedo / pi.

    Parameters
    ----------
    albedo : float or (P,) array
        Fraction of the irradiance reflected (0..1 for physical materials).
    """

    name = "lambert"

    def __init__(self, albedo=0.8):
        self.albedo = albedo

    def __repr__(self):
        return f"Lambert(albedo={self.albedo!r})"

    def evaluate(self, normals, view, dirs):
        """rho for every (vertex, direction): array (P, D)."""
        P = len(normals)
        return np.broadcast_to(_as_albedo(self.albedo, P, "albedo")[:, None] / np.pi,
                               (P, len(dirs)))


class Glossy:
    """A diffuse term plus a normalised Phong or Blinn-Phong lobe.

    Parameters
    ----------
    exponent : float
        Lobe sharpness s (> 0).
    specular : float or (P,) array
        Weight of the lobe.
    diffuse : float or (P,) array
        Lambertian albedo added to the lobe.
    model : {"phong", "blinn"}
    """

    name = "glossy"

    def __init__(self, exponent=32.0, specular=0.6, diffuse=0.2, model="phong"):
        if not np.isfinite(exponent) or exponent <= 0:
            raise ValueError(f"exponent must be positive, got {exponent!r}")
        if model not in ("phong", "blinn"):
            raise ValueError(f"model={model!r}: use 'phong' or 'blinn'")
        self.exponent = float(exponent)
        self.specular = specular
        self.diffuse = diffuse
        self.model = model

    def __repr__(self):
        return (f"Glossy(exponent={self.exponent!r}, specular={self.specular!r}, "
                f"diffuse={self.diffuse!r}, model={self.model!r})")

    def evaluate(self, normals, view, dirs):
        P = len(normals)
        ks = _as_albedo(self.specular, P, "specular")[:, None]
        kd = _as_albedo(self.diffuse, P, "diffuse")[:, None]
        s = self.exponent
        if self.model == "phong":
            r = 2.0 * np.sum(normals * view, axis=1, keepdims=True) * normals - view
            c = np.maximum(r @ dirs.T, 0.0)
            lobe = (s + 2.0) / (2.0 * np.pi) * c ** s
        else:
            h = dirs[None, :, :] + view[:, None, :]
            h /= np.maximum(np.linalg.norm(h, axis=-1, keepdims=True), 1e-300)
            c = np.maximum(np.einsum("pk,pdk->pd", normals, h), 0.0)
            lobe = blinn_normalisation(s) * c ** s
        return kd / np.pi + ks * lobe


def _gauss(m):
    x, w = np.polynomial.legendre.leggauss(m)
    return 0.5 * (x + 1.0), 0.5 * w


def blinn_albedo(exponent, view_angle, nodes=(256, 256)):
    """Directional albedo of the unnormalised Blinn lobe, ∫ (n·h)^s max(0, n·ω_i) dω_i.

    Integrated over the half vector h (dω_i = 4 (ω_o·h) dω_h) with u = cos θ_h mapped to
    t = u^(s+1) (so the lobe's peak is smooth in t) and Gauss-Legendre nodes in t and in
    the azimuth.

    Parameters
    ----------
    exponent : float
        Lobe exponent s > 0.
    view_angle : float or array_like
        Angle between the normal and ω_o, radians, in [0, π/2].
    nodes : (int, int)
        Quadrature nodes in t and in the azimuth.

    Returns
    -------
    ndarray
        The albedo per view angle (multiply by the normalisation for the BRDF's).
    """
    s = float(exponent)
    theta = np.atleast_1d(np.asarray(view_angle, dtype=np.float64))
    t, wt = _gauss(nodes[0])
    p, wp = _gauss(nodes[1])
    phi = 2.0 * np.pi * p
    wp = 2.0 * np.pi * wp
    u = t ** (1.0 / (s + 1.0))                           # cos θ_h; u^s du = dt / (s + 1)
    sin_h = np.sqrt(np.maximum(0.0, 1.0 - u * u))
    hx = sin_h[:, None] * np.cos(phi)[None, :]
    hz = np.broadcast_to(u[:, None], hx.shape)
    out = np.empty(theta.shape)
    for i, th in enumerate(theta):
        ox, oz = np.sin(th), np.cos(th)                  # ω_o in the x-z plane, n = z
        oh = ox * hx + oz * hz
        wi_z = 2.0 * oh * hz - oz                        # n · ω_i
        f = np.where(oh > 0, np.maximum(wi_z, 0.0) * 4.0 * oh, 0.0)
        out[i] = (wt[:, None] * wp[None, :] * f).sum() / (s + 1.0)
    return out


@lru_cache(maxsize=256)
def blinn_normalisation(exponent):
    """c(s) making the Blinn lobe c (n·h)^s reflect at most all of a uniform environment.

    The lobe's directional albedo is largest at normal incidence (ω_o = n; it falls
    monotonically with the view angle, checked by :func:`blinn_albedo` in the tests for
    s from 0.5 to 1000), where it has the closed form

        A(s) = 8π [2 (1 - a^(s+4)) / (s + 4) - (1 - a^(s+2)) / (s + 2)],  a = 2^(-1/2)

    (h at half the angle of ω_i, n·ω_i = 2 (n·h)^2 - 1 > 0).  c(s) = 1 / A(s), so the furnace
    gives exactly ``specular`` at normal incidence and less elsewhere; the usual
    (s + 8) / (8π) overshoots it by 7.5 % at s = 8 and 4.6 % at s = 32.

    Parameters
    ----------
    exponent : float
        Lobe exponent s > 0.

    Returns
    -------
    float
        The normalisation constant c(s).
    """
    s = float(exponent)
    a = 2.0 ** -0.5
    area = 8.0 * np.pi * (2.0 * (1.0 - a ** (s + 4.0)) / (s + 4.0)
                          - (1.0 - a ** (s + 2.0)) / (s + 2.0))
    return float(1.0 / area)


def make_brdf(spec="lambert", **params):
    """A BRDF from a name (``"lambert"``, ``"glossy"``/``"phong"``, ``"blinn"``) or an object.

    Parameters
    ----------
    spec : str or BRDF
        ``"lambert"``, ``"glossy"`` (alias ``"phong"``), ``"blinn"``, or a BRDF object
        (returned as is).
    **params
        Passed to the BRDF (e.g. ``exponent``, ``specular``, ``diffuse``, ``albedo``).

    Returns
    -------
    Lambert or Glossy
        The BRDF.
    """
    if not isinstance(spec, str):
        return spec
    if spec == "lambert":
        return Lambert(**params)
    if spec in ("glossy", "phong"):
        return Glossy(**params)
    if spec == "blinn":
        return Glossy(model="blinn", **params)
    raise ValueError(f"brdf {spec!r} is unknown; use 'lambert', 'glossy' (phong) or 'blinn'")


def transport(brdf, normals, view, n, vertices=None):
    """Transport T_p[x] = rho(omega_x, omega_o, n_p) max(0, n_p . omega_x) d omega_x.

    Parameters
    ----------
    brdf : Lambert, Glossy or str
    normals : (P, 3) array
        Unit vertex normals.
    view : (P, 3) or (3,) array
        Unit vectors omega_o from each vertex towards the camera.
    n : int
        Cube-map face side.
    vertices : array_like of int, optional
        Only these rows of ``normals``/``view`` (per-vertex BRDF parameters are indexed the
        same way).

    Returns
    -------
    ndarray, shape (P, 6, n, n), float64
    """
    brdf = make_brdf(brdf)
    normals = np.asarray(normals, dtype=np.float64)
    if normals.ndim != 2 or normals.shape[1] != 3:
        raise ValueError(f"normals must have shape (P, 3), got {normals.shape}")
    view = np.broadcast_to(np.asarray(view, dtype=np.float64), normals.shape)
    dirs = cube_directions(n).reshape(-1, 3)
    dw = cube_solid_angles(n).reshape(-1)
    D = len(dirs)
    P = len(normals)
    idx = np.arange(P) if vertices is None else np.asarray(vertices, dtype=np.int64)
    out = np.empty((len(idx), D), dtype=np.float64)
    step = max(1, _CHUNK_ELEMENTS // D)
    for s in range(0, len(idx), step):
        rows = idx[s:s + step]
        sub = _subset(brdf, rows, P)
        nr = normals[rows]
        cos = np.maximum(nr @ dirs.T, 0.0)
        out[s:s + len(rows)] = sub.evaluate(nr, view[rows], dirs) * cos * dw
    return out.reshape(len(idx), 6, n, n)


def _subset(brdf, rows, P):
    """The BRDF with per-vertex parameter arrays restricted to ``rows``."""
    import copy
    sub = copy.copy(brdf)
    for attr in ("albedo", "specular", "diffuse"):
        if hasattr(sub, attr):
            val = np.asarray(getattr(sub, attr))
            if val.ndim:
                setattr(sub, attr, _as_albedo(val, P, attr)[rows])
    return sub
