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
  - ``model="blinn"``: rho_s = specular (s + 8) / (8 pi) max(0, n . h)^s, h = (omega_x + omega_o)/|.|.
"""
from __future__ import annotations

import numpy as np

from wavetensor.relight._defaults import CHUNK_ELEMENTS
from wavetensor.relight._envmap import cube_directions, cube_solid_angles

__all__ = ["Lambert", "Glossy", "transport", "make_brdf"]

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
            lobe = (s + 8.0) / (8.0 * np.pi) * c ** s
        return kd / np.pi + ks * lobe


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
