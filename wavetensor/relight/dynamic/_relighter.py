"""Relighting with the light *and* the camera changing every frame (docs/design.md §6).

Visibility is precomputed once per vertex (view-independent, in its own basis, truncated to
``v_budget``); the transport is looked up per frame in a :class:`~._table.BRDFTable` at each
vertex's view, so that B_p = sum_ijk C_ijk V_p,i T_p,j(omega_o) L_k is evaluated at any view
without casting a ray.  Routes (``method=``):

* ``"haar"`` (Ng et al. 2004; all three bases Haar), ``"basis"`` and ``"tensor"`` (any mix):
  the transport rows of the frame (``sum_k w_k sum_c n_c E[e_k, c]``, written by a C kernel,
  K x B numbers per vertex) in the bilinear kernel with the frame's contracted lighting M,
  exactly as the fixed-view relighter does;
* ``"entry"`` (the grouped triple product; any bases, the route that replaces the split
  route when T changes every frame): vertices share table entries, so C is contracted with
  each *entry* and the lighting once per frame, G[e, c] = W_V(E~_e,c L~) (E~ and L~ the
  truncated functions in pixels), and each vertex takes K x 3 sparse dot products with its
  visibility row.  Its per-frame cost is the entries in use (at most the table's size) plus
  K x 3 x v_budget per vertex, whatever the transport basis.

Every route gives sum_x V~_p T~_p L~ with T~_p the interpolated truncated entries; with
nothing truncated and ``lookup="exact"`` that is the exact per-view pixel sum (tests check
1e-10).
"""
from __future__ import annotations

import time

import numpy as np
import scipy.sparse as sp

from wavetensor._families import canonical
from wavetensor._transforms import forward, inverse
from wavetensor.relight._relighter import WaveletRelighter, _csr64, _threads, bilinear_channels

__all__ = ["ViewRelighter", "VIEW_METHODS", "view_directions"]

#: Routes at changing view (see the module docstring).
VIEW_METHODS = ("entry", "haar", "basis", "tensor")

_PRODUCT_BYTES = 64 << 20      # working products G of the grouped route, per pass
#: The table's entries in pixels are kept (they do not change between frames) up to this
#: size: 6 m^2 x 3 x 6 n^2 doubles, 0.23 GB at m = 16, n = 32 and 0.9 GB at n = 64.
PIXEL_CACHE_BYTES = 1536 << 20


def view_directions(points, camera):
    """Unit vectors from each point towards ``camera`` (a Camera, or a (3,) position)."""
    pos = np.asarray(getattr(camera, "position", camera), dtype=np.float64)
    if pos.shape != (3,) or not np.all(np.isfinite(pos)):
        raise ValueError(f"camera position must be 3 finite numbers, got {pos!r}")
    d = pos[None, :] - np.asarray(points, dtype=np.float64)
    norm = np.linalg.norm(d, axis=1, keepdims=True)
    if np.any(norm == 0):
        raise ValueError("the camera sits on a vertex: move it off the mesh")
    return d / norm


class ViewRelighter:
    """Per-vertex visibility precomputed once; transport from a BRDF table at every frame's view.

    Parameters
    ----------
    Vc : (P, N) sparse array
        Truncated visibility coefficients in ``families[0]``.
    table : BRDFTable
        The BRDF's table in ``families[1]`` (same n, boundary, levels and layout).
    normals, points : (P, 3) arrays
        Unit vertex normals and positions (the view of each vertex is towards the camera).
    families : (str, str, str)
        Bases of V, T and L.
    v_budget : int or None
        Recorded (``Vc`` is already truncated).
    boundary : {"periodic", "interval"}
    lookup : {"smooth", "nearest", "exact"}
        Interpolation between the table's directions (see :meth:`BRDFTable.lookup`).
    tensor : BindingTensor, optional
        For ``method="tensor"``.

    Examples
    --------
    >>> import numpy as np, scipy.sparse as sp
    >>> from wavetensor.relight import load_scene, load_envmap, visibility, sky_envmap
    >>> from wavetensor.relight.dynamic import build_table, ViewRelighter, encode_visibility
    >>> scene = load_scene("knot", size=8)
    >>> Vc = encode_visibility(visibility(scene, 4, progress=False), "haar", 24)
    >>> table = build_table("glossy", "haar", n=4, resolution=4, budget=24, progress=False)
    >>> rl = ViewRelighter(Vc, table, scene.normals, scene.vertices, ("haar",) * 3)
    >>> B = rl.relight(load_envmap("sky", 4), 32, camera=scene.camera)
    >>> B.shape == (scene.n_vertices, 3)
    True
    """

    def __init__(self, Vc, table, normals, points, families, v_budget=None,
                 boundary="periodic", lookup="smooth", levels=None, layout="nonstandard",
                 tensor=None):
        families = tuple(canonical(f) for f in families)
        if len(families) != 3:
            raise ValueError(f"families must name three bases (V, T, L), got {families!r}")
        if canonical(table.family) != families[1]:
            raise ValueError(f"the table is in {table.family!r} but the transport basis is "
                             f"{families[1]!r}: build the table in families[1]")
        n = table.n
        tb = table.boundary
        if families[1] != "haar" and tb != boundary:
            raise ValueError(f"the table's boundary {tb!r} differs from boundary={boundary!r}")
        if table.levels != levels or table.layout != layout:
            raise ValueError(f"the table has levels={table.levels}, layout={table.layout!r}; "
                             f"the relighter levels={levels}, layout={layout!r}")
        Vc = sp.csr_array(Vc)
        P = Vc.shape[0]
        normals = np.ascontiguousarray(normals, dtype=np.float64)
        points = np.ascontiguousarray(points, dtype=np.float64)
        if normals.shape != (P, 3) or points.shape != (P, 3):
            raise ValueError(f"normals {normals.shape} and points {points.shape} must be "
                             f"({P}, 3), one per visibility row")
        if lookup not in ("smooth", "nearest", "exact"):
            raise ValueError(f"lookup={lookup!r}: use 'smooth', 'nearest' or 'exact'")
        self.table, self.lookup = table, lookup
        self.normals, self.points = normals, points
        self.rl = WaveletRelighter.from_coefficients(
            Vc, sp.csr_array(Vc.shape), (6, n, n), families, v_budget, table.budget,
            levels=levels, layout=layout, tensor=tensor, boundary=boundary)
        self.families, self.n, self.N = families, n, 6 * n * n
        self.boundary, self.levels, self.layout = boundary, levels, layout
        self._vrows = _csr64(Vc)
        self.last_timing = {}

    @property
    def n_vertices(self):
        return self.normals.shape[0]

    def __repr__(self):
        return (f"ViewRelighter(families={self.families}, n={self.n}, "
                f"vertices={self.n_vertices}, table={self.table.n_entries} entries x "
                f"{self.table.indices.shape[1]}, lookup={self.lookup!r})")

    # -- per frame ------------------------------------------------------------------------
    def _views(self, camera, views):
        if (camera is None) == (views is None):
            raise ValueError("give the frame's camera (a Camera or a position) or per-vertex "
                             "views (P, 3), one of the two")
        if views is None:
            return view_directions(self.points, camera)
        views = np.asarray(views, dtype=np.float64)
        if views.shape == (3,):
            views = np.broadcast_to(views, self.normals.shape)
        if views.shape != self.normals.shape or not np.all(np.isfinite(views)):
            raise ValueError(f"views must be finite (P, 3) or (3,) unit vectors, got "
                             f"{views.shape}")
        return views

    def transport_rows(self, table, entries, weights, factors):
        """The frame's transport rows as int64 CSR (indptr, indices, data), K x B per vertex
        with repeated indices (summed by the bilinear kernel)."""
        from wavetensor._ext import _relight_ext

        P, K = entries.shape
        B = table.indices.shape[1]
        # reused between frames: first-touching ~100 MB of fresh pages each frame would cost
        # as much as writing the rows
        buf = self.__dict__.get("_row_buffers")
        if buf is None or buf[0].size != P * K * B:
            buf = self._row_buffers = (np.empty(P * K * B, dtype=np.int64),
                                       np.empty(P * K * B, dtype=np.float64),
                                       np.arange(0, P * K * B + 1, K * B, dtype=np.int64))
        idx, val, indptr = buf
        _relight_ext.table_rows(np.ascontiguousarray(entries, np.int64),
                                np.ascontiguousarray(weights, np.float64),
                                np.ascontiguousarray(factors, np.float64),
                                np.ascontiguousarray(table.indices, np.int32),
                                np.ascontiguousarray(table.values, np.float64),
                                idx, val, _threads())
        return indptr, idx, val

    def relight(self, L, l_budget=None, camera=None, views=None, method="auto"):
        """Relit radiance per vertex for lighting ``L`` seen from ``camera`` (or ``views``).

        Parameters
        ----------
        L : (6, n, n, C) or (6, n, n) array
            The frame's lighting in pixels.
        l_budget : int or None
            Lighting coefficients kept.
        camera : Camera or (3,) array, optional
            The frame's camera; each vertex looks towards its position.
        views : (P, 3) or (3,) array, optional
            Per-vertex unit view directions instead.
        method : {"auto", "entry", "haar", "basis", "tensor"}
            ``"auto"``: ``"haar"`` for three Haar bases, else ``"entry"``.  ``"split"``
            tabulates V T for one view and is refused here.

        Returns
        -------
        (P, C) array (or (P,) for scalar lighting); ``last_timing`` holds the split of the
        frame's time (``lookup_s``, ``rows_s`` or ``products_s``, ``contract_s``,
        ``bilinear_s`` or ``gather_s``, ``total_s``).
        """
        if method == "auto":
            method = "haar" if self.families == ("haar",) * 3 else "entry"
        if method == "split":
            raise ValueError("method='split' tabulates V T for the view it was precomputed "
                             "at; with a changing view use 'entry' (the grouped route) or "
                             "'basis'")
        if method not in VIEW_METHODS:
            raise ValueError(f"method={method!r}: use one of {', '.join(VIEW_METHODS)}")
        t0 = time.perf_counter()
        views = self._views(camera, views)
        table, entries, weights, factors = self.table.lookup(self.normals, views, self.lookup)
        Lc = self.rl.lighting_coefficients(L, l_budget)
        scalar = Lc.ndim == 1
        Lc = Lc[:, None] if scalar else Lc
        t1 = time.perf_counter()
        timing = {"lookup_s": t1 - t0, "method": method, "lookup": self.lookup,
                  "l_budget": l_budget}
        if method == "entry":
            out = self._entry(table, entries, weights, factors, Lc, timing)
        else:
            rows = self.transport_rows(table, entries, weights, factors)
            t2 = time.perf_counter()
            M = self.rl.contract_channels(Lc, method)
            t3 = time.perf_counter()
            out = bilinear_channels(self._vrows, rows, M, orientation="V")
            t4 = time.perf_counter()
            timing.update(rows_s=t2 - t1, contract_s=t3 - t2, bilinear_s=t4 - t3, nnz_M=M.nnz)
        timing["total_s"] = time.perf_counter() - t0
        self.last_timing = timing
        return out[:, 0] if scalar else out

    def _entry(self, table, entries, weights, factors, Lc, timing):
        """The grouped route: G[u, c, h] = W_V(E~_u,c L~_h) for the entries in use."""
        from wavetensor._ext import _relight_ext

        t0 = time.perf_counter()
        fv, _, fl = self.families
        shape = (6, self.n, self.n)
        H = Lc.shape[1]
        Lpix = inverse(np.ascontiguousarray(Lc.T), fl, shape, levels=self.levels,
                       layout=self.layout, boundary=self.boundary).reshape(H, self.N)
        used, slots = np.unique(entries, return_inverse=True)
        slots = slots.reshape(entries.shape)
        out = np.zeros((self.n_vertices, H))
        step = max(1, _PRODUCT_BYTES // (3 * H * self.N * 8))
        products_s = gather_s = 0.0
        pixels = self._pixels(table)
        Lpix = np.ascontiguousarray(Lpix)
        allpix = table._pixels.get("all") if table is self.table else None
        if (fv == "haar" and self.layout == "nonstandard" and allpix is not None
                and self.levels in (None, self.n.bit_length() - 1)):
            # Haar visibility at full depth, the table's pixels at hand: one C pass per entry
            # in use, its products made and gathered while they are in cache (G is never
            # formed for all entries)
            order = np.argsort(slots.ravel(), kind="stable").astype(np.int64)
            sptr = np.zeros(len(used) + 1, dtype=np.int64)
            np.cumsum(np.bincount(slots.ravel(), minlength=len(used)), out=sptr[1:])
            ta = time.perf_counter()
            _relight_ext.entry_route_haar(used.astype(np.int64), table.face_mask(used), allpix,
                                          Lpix, self.n, sptr,
                                          order, *self._vrows,
                                          np.ascontiguousarray(weights, np.float64),
                                          np.ascontiguousarray(factors, np.float64), out,
                                          _threads())
            timing.update(transform_s=ta - t0, products_s=time.perf_counter() - ta,
                          gather_s=0.0, entries_used=int(len(used)))
            return out
        fast_haar = fv == "haar" and self.layout == "nonstandard" and self.levels in (
            None, self.n.bit_length() - 1)
        for s in range(0, len(used), step):
            ta = time.perf_counter()
            E = np.ascontiguousarray(pixels(used[s:s + step]))             # (u, 3, N)
            if fast_haar:
                G = np.empty((len(E), self.N, 3, H))
                _relight_ext.entry_products_haar(E, Lpix, self.n, G, _threads())
            else:
                Y = E[:, :, None, :] * Lpix[None, None, :, :]              # (u, 3, H, N)
                G = forward(Y.reshape(-1, *shape), fv, shape=shape, levels=self.levels,
                            layout=self.layout, boundary=self.boundary)
                G = np.ascontiguousarray(G.reshape(len(E), 3, H, self.N).transpose(0, 3, 1, 2))
            local = np.where((slots >= s) & (slots < s + step), slots - s, -1)
            tb = time.perf_counter()
            _relight_ext.entry_gather(*self._vrows, np.ascontiguousarray(local, np.int64),
                                      np.ascontiguousarray(weights, np.float64),
                                      np.ascontiguousarray(factors, np.float64), G, out,
                                      _threads())
            products_s += tb - ta
            gather_s += time.perf_counter() - tb
        timing.update(transform_s=time.perf_counter() - t0 - products_s - gather_s,
                      products_s=products_s, gather_s=gather_s, entries_used=int(len(used)))
        return out

    def _pixels(self, table):
        """Pixel values of table entries, kept for the whole table when it is small enough
        (they do not change between frames), else made for the entries in use."""
        if table is not self.table:
            return table.entry_pixels
        cache = table._pixels
        key = "all"
        if key not in cache and table.n_entries * 3 * self.N * 8 <= PIXEL_CACHE_BYTES:
            cache[key] = table.entry_pixels(np.arange(table.n_entries))
        if key in cache:
            allpix = cache[key]
            return lambda e: allpix[e]
        return table.entry_pixels
