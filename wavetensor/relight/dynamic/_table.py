"""View-dependent BRDF tables in the global frame (Ng et al. 2004 §6; docs/design.md §6).

The transport of vertex p seen from omega_o is T_p(omega) = rho(omega, omega_o; n_p)
max(0, n_p . omega) d omega.  Visibility is computed with the directions below the tangent
plane culled (V_p(omega) = 0 where n_p . omega <= 0, ``visibility(cull_below=True)``), so in
every product V_p T_p the clamp can be dropped and the cosine is *linear in the normal*:

    V_p T_p = V_p sum_c n_p,c F_c(omega; omega_o, n_p),   F_c = rho(omega, ...) omega_c d omega.

For the two BRDFs of the tables rho does not depend on n_p once its lobe axis is fixed:

* Lambert: rho = albedo / pi, so F_c = albedo / pi omega_c d omega: **one** entry of three
  components, exact for every normal and view (no quantisation at all).
* Phong (normalised, :class:`~wavetensor.relight.Glossy` ``model="phong"``): rho =
  diffuse / pi + specular (s + 2) / (2 pi) max(0, r . omega)^s with r = 2 (n . omega_o) n -
  omega_o, the mirror direction: F_c depends on r alone.  The table holds F_c for the
  6 x m x m pixel-centre directions r_q of a cube map of side m (``resolution``), and a
  vertex interpolates between the entries around its r (``"nearest"`` or ``"smooth"``:
  bilinear on the face grid, 4 entries), or, ``"exact"``, gets entries made at its own r
  (the table at full resolution: the exactness check of the routes).

The diffuse term is the same function for every lobe axis, so it is one entry of its own (the
last, with a zero axis) that every vertex adds with weight 1; a specular entry holds the lobe
alone, which is confined to the faces around its axis (the grouped route skips a face without
coefficients).  Each entry keeps ``budget`` coefficients (the largest by their norm over the 3 components,
one index set per entry; the deterministic rule of
:func:`~wavetensor.relight._relighter.keep_largest`) in the transport basis.  Blinn-Phong's
lobe depends on n and omega_o jointly (its half vector), which this parameterisation does not
cover: its tables are refused with a message (use Phong, or the fixed-view relighting).
"""
from __future__ import annotations

import time
from dataclasses import dataclass, field

import numpy as np

from wavetensor._families import canonical
from wavetensor._interval import basis_fingerprint, check_boundary
from wavetensor._transforms import forward, inverse
from wavetensor.relight._brdf import Glossy, Lambert, make_brdf
from wavetensor.relight._envmap import cube_directions, cube_solid_angles, direction_to_cube
from wavetensor.relight._relighter import keep_largest

__all__ = ["BRDFTable", "build_table", "table_params", "LOOKUPS", "TABLE_VERSION",
           "DEFAULT_RESOLUTION", "reflect"]

#: Format/definition version of the tables (part of every cache key).
TABLE_VERSION = 2

#: Interpolation between table directions.
LOOKUPS = ("nearest", "smooth", "exact")

#: Cube side m of the table's direction grid (6 m^2 Phong entries), chosen in
#: docs/dynamic.md by measured table error against the exact per-view transport.
DEFAULT_RESOLUTION = 16

_ENTRY_ELEMENTS = 1 << 22      # numbers per working array while building entries


def reflect(normals, views):
    """Mirror directions r = 2 (n . omega_o) n - omega_o, shape (P, 3)."""
    normals = np.asarray(normals, dtype=np.float64)
    views = np.broadcast_to(np.asarray(views, dtype=np.float64), normals.shape)
    return 2.0 * np.sum(normals * views, axis=1, keepdims=True) * normals - views


def _scalar(value, what):
    a = np.asarray(value, dtype=np.float64)
    if a.ndim:
        raise ValueError(f"{what}: a BRDF table needs one value for every vertex, got an "
                         f"array {a.shape}; give a scalar (per-vertex materials: "
                         f"relight with the fixed view)")
    if not np.isfinite(a) or a < 0:
        raise ValueError(f"{what} = {float(a)!r}: give a finite non-negative number")
    return float(a)


def table_params(brdf):
    """The BRDF as table parameters: ``{"model", "diffuse", "specular", "exponent"}``.

    Lambert is ``model="lambert"`` (``diffuse`` = albedo), Phong ``"phong"``; Blinn and
    per-vertex parameters are refused with a ValueError that says what to do instead.
    """
    brdf = make_brdf(brdf)
    if isinstance(brdf, Lambert):
        return {"model": "lambert", "diffuse": _scalar(brdf.albedo, "albedo"),
                "specular": 0.0, "exponent": 0.0}
    if isinstance(brdf, Glossy):
        if brdf.model != "phong":
            raise ValueError("view-dependent tables cover Lambert and Phong, whose lobe "
                             "depends on the mirror direction alone; Blinn-Phong's half "
                             "vector ties the normal and the view together: use "
                             "brdf='phong' (glossy), or relight Blinn with the fixed view")
        return {"model": "phong", "diffuse": _scalar(brdf.diffuse, "diffuse"),
                "specular": _scalar(brdf.specular, "specular"),
                "exponent": float(brdf.exponent)}
    raise TypeError(f"brdf {brdf!r}: tables are made for Lambert and Glossy (phong) BRDFs")


def _lobe_functions(params, axes, n):
    """F_c(omega) = rho(omega) omega_c d omega for the entries' ``axes`` (q, 3): (q, 3, N).

    A unit axis r is a specular entry (the lobe alone, specular (s + 2) / (2 pi)
    max(0, r . omega)^s); the zero axis is the shared diffuse entry (diffuse / pi)."""
    axes = np.asarray(axes, dtype=np.float64)
    dirs = cube_directions(n).reshape(-1, 3)
    dw = cube_solid_angles(n).reshape(-1)
    diffuse = ~np.any(axes != 0, axis=1)
    rho = np.where(diffuse[:, None], params["diffuse"] / np.pi, 0.0) * np.ones(dirs.shape[0])
    if params["specular"] > 0 and not diffuse.all():
        s = params["exponent"]
        c = np.maximum(axes[~diffuse] @ dirs.T, 0.0)
        rho[~diffuse] = params["specular"] * (s + 2.0) / (2.0 * np.pi) * c ** s
    return rho[:, None, :] * (dirs.T * dw)[None, :, :]


@dataclass
class BRDFTable:
    """Wavelet coefficients of a BRDF's transport functions at quantised directions.

    Attributes
    ----------
    params : dict
        :func:`table_params` of the BRDF.
    family, boundary : str
        The transport basis on each cube face.
    n : int
        Cube-map face side of the transport (N = 6 n^2 coefficients).
    resolution : int
        Side m of the direction grid (0 for Lambert: one entry).
    budget : int or None
        Coefficients kept per entry (None: all N).
    axes : (Q, 3) array
        The entries' lobe axes (mirror directions r_q), then a zero row: the shared diffuse
        entry (Lambert: that row alone).
    indices : (Q, B) int32
        Kept coefficient indices per entry, ascending.
    values : (Q, B, 3) float64
        Their values, one per component c of F_c.
    build_s : float
        Seconds the entries took to make.
    """

    params: dict
    family: str
    boundary: str
    n: int
    resolution: int
    budget: int | None
    levels: int | None
    layout: str
    axes: np.ndarray
    indices: np.ndarray
    values: np.ndarray
    build_s: float = 0.0
    _pixels: dict = field(default_factory=dict, repr=False, compare=False)

    @property
    def n_entries(self):
        return int(self.indices.shape[0])

    @property
    def shared(self):
        """Index of the diffuse entry every vertex adds (the last; zero axis)."""
        return self.n_entries - 1

    def face_mask(self, entries):
        """(len(entries), 6) uint8: which cube faces hold kept coefficients of each entry
        (a face without any is zero in pixels: the grouped route skips it)."""
        faces = self.indices[np.asarray(entries, dtype=np.int64)] // (self.n * self.n)
        mask = np.zeros((len(faces), 6), dtype=np.uint8)
        np.put_along_axis(mask, faces.astype(np.int64), 1, axis=1)
        return mask

    @property
    def nbytes(self):
        """Bytes of the stored entries (indices and values)."""
        return int(self.indices.nbytes + self.values.nbytes)

    @property
    def view_dependent(self):
        return self.params["model"] != "lambert"

    def key(self):
        """What identifies the table: BRDF, basis (with its fingerprint), sizes, version."""
        fam = self.family
        return {"kind": "brdf-table", "version": TABLE_VERSION, "brdf": dict(self.params),
                "family": fam, "boundary": self.boundary, "n": self.n,
                "resolution": self.resolution, "budget": self.budget, "levels": self.levels,
                "layout": self.layout,
                "basis": basis_fingerprint([fam], self.boundary, self.n)}

    # -- lookup -----------------------------------------------------------------------------
    def lookup(self, normals, views, mode="smooth"):
        """Entries, weights and component factors of each vertex.

        Parameters
        ----------
        normals, views : (P, 3) arrays
            Unit normals and unit directions towards the camera.
        mode : {"nearest", "smooth", "exact"}
            ``"exact"`` returns a new table made at each vertex's own mirror direction
            (entries 0..P-1), the table at full resolution.

        Returns
        -------
        table : BRDFTable
            ``self``, or the per-vertex table of ``"exact"``.
        entries : (P, K) int64
        weights : (P, K) float64
        factors : (P, 3) float64
            The normals (the components' coefficients).
        """
        if mode not in LOOKUPS:
            raise ValueError(f"lookup={mode!r}: use 'nearest', 'smooth' or 'exact'")
        normals = np.ascontiguousarray(normals, dtype=np.float64)
        P = len(normals)
        if not self.view_dependent:
            return self, np.full((P, 1), self.shared, np.int64), np.ones((P, 1)), normals
        r = reflect(normals, views)
        shared = np.full((P, 1), self.shared, dtype=np.int64)
        one = np.ones((P, 1))
        if mode == "exact":
            axes = np.vstack([r / np.linalg.norm(r, axis=1, keepdims=True), np.zeros((1, 3))])
            table = _make(self.params, axes, self.family, self.boundary, self.n, 0, self.budget,
                          self.levels, self.layout)
            return (table, np.hstack([np.arange(P, dtype=np.int64)[:, None], shared + P - self.shared]),
                    np.hstack([one, one]), normals)
        m = self.resolution
        face, u, v = direction_to_cube(r)
        if mode == "nearest":
            col = np.clip(np.floor((u + 1.0) * 0.5 * m), 0, m - 1).astype(np.int64)
            row = np.clip(np.floor((v + 1.0) * 0.5 * m), 0, m - 1).astype(np.int64)
            return (self, np.hstack([((face * m + row) * m + col)[:, None], shared]),
                    np.hstack([one, one]), normals)
        x = (u + 1.0) * 0.5 * m - 0.5
        y = (v + 1.0) * 0.5 * m - 0.5
        x0, y0 = np.floor(x), np.floor(y)
        tx, ty = x - x0, y - y0
        x0, y0 = x0.astype(np.int64), y0.astype(np.int64)
        cols = np.clip(np.stack([x0, x0 + 1, x0, x0 + 1], axis=1), 0, m - 1)
        rows = np.clip(np.stack([y0, y0, y0 + 1, y0 + 1], axis=1), 0, m - 1)
        w = np.stack([(1 - tx) * (1 - ty), tx * (1 - ty), (1 - tx) * ty, tx * ty], axis=1)
        return (self, np.hstack([(face[:, None] * m + rows) * m + cols, shared]),
                np.hstack([w, one]), normals)

    # -- pixel values of the entries (the grouped route) ------------------------------------
    def entry_pixels(self, entries):
        """The entries' truncated functions back in pixels: (len(entries), 3, N)."""
        entries = np.asarray(entries, dtype=np.int64)
        N = 6 * self.n * self.n
        coef = np.zeros((len(entries), 3, N))
        rows = np.arange(len(entries))[:, None]
        coef[rows, :, self.indices[entries]] = self.values[entries]   # (U, B, 3) -> (U, 3, N)
        pix = inverse(coef.reshape(-1, N), self.family, (6, self.n, self.n), levels=self.levels,
                      layout=self.layout, boundary=self.boundary)
        return pix.reshape(len(entries), 3, N)


def _make(params, axes, family, boundary, n, resolution, budget, levels, layout,
          progress=False):
    t0 = time.perf_counter()
    N = 6 * n * n
    B = N if budget is None else min(int(budget), N)
    Q = len(axes)
    indices = np.empty((Q, B), dtype=np.int32)
    values = np.empty((Q, B, 3), dtype=np.float64)
    step = max(1, _ENTRY_ELEMENTS // (3 * N))
    import sys

    from tqdm import tqdm
    bar = tqdm(total=Q, desc="BRDF table", unit="entry", file=sys.stderr,
               disable=not progress or Q < 2 * step, leave=False)
    for s in range(0, Q, step):
        F = _lobe_functions(params, axes[s:s + step], n)              # (q, 3, N)
        q = len(F)
        c = forward(F.reshape(q * 3, 6, n, n), family, shape=(6, n, n), levels=levels,
                    layout=layout, boundary=boundary).reshape(q, 3, N)
        if B < N:
            keep = keep_largest(np.sqrt(np.sum(c * c, axis=1)), B)    # (q, N), B per row
            idx = np.nonzero(keep)[1].reshape(q, B)
        else:
            idx = np.broadcast_to(np.arange(N), (q, N))
        indices[s:s + q] = idx
        values[s:s + q] = np.take_along_axis(c, idx[:, None, :], axis=2).transpose(0, 2, 1)
        bar.update(q)
    bar.close()
    return BRDFTable(dict(params), family, boundary, n, resolution, budget if B < N else None,
                     levels, layout, np.ascontiguousarray(axes, dtype=np.float64), indices,
                     values, time.perf_counter() - t0)


def build_table(brdf, family="db3", n=32, resolution=DEFAULT_RESOLUTION, budget=128,
                boundary="periodic", levels=None, layout="nonstandard", progress=True):
    """Make the view-dependent table of ``brdf`` in the transport basis ``family``.

    Parameters
    ----------
    brdf : str or BRDF
        Lambert or Phong (``"glossy"``) with scalar parameters.
    family : str
        Transport basis (``"haar"``, ``"db3"`` ...).
    n : int
        Cube-map face side.
    resolution : int
        Side m of the cube grid of mirror directions (a power of two; ignored for Lambert).
    budget : int or None
        Coefficients kept per entry (None: all).
    boundary : {"periodic", "interval"}
    levels, layout
        As for :func:`wavetensor.forward`.
    progress : bool
        A progress bar on stderr for large tables.

    Returns
    -------
    BRDFTable

    Examples
    --------
    >>> from wavetensor.relight.dynamic import build_table
    >>> t = build_table("glossy", "haar", n=4, resolution=2, budget=8, progress=False)
    >>> t.n_entries, t.indices.shape, t.values.shape     # 6 x 2 x 2 lobes + the diffuse entry
    (25, (25, 8), (25, 8, 3))
    """
    params = table_params(brdf)
    family = canonical(family)
    boundary = "periodic" if family == "haar" else check_boundary(boundary)
    from wavetensor._validation import log2_exact

    log2_exact(n, "n")
    if params["model"] == "lambert":
        axes, resolution = np.zeros((1, 3)), 0
    else:
        log2_exact(resolution, "resolution")
        # the specular lobes at the grid's mirror directions, then the shared diffuse entry
        axes = np.vstack([cube_directions(resolution).reshape(-1, 3), np.zeros((1, 3))])
    if budget is not None:
        if isinstance(budget, bool) or not isinstance(budget, (int, np.integer)) or budget < 1:
            raise ValueError(f"budget = {budget!r}: keep at least one coefficient per entry "
                             f"(None keeps all)")
    return _make(params, axes, family, boundary, int(n), int(resolution), budget, levels,
                 layout, progress)
