"""What the viewer computes: one relit frame per set of parameters, framework-free.

:class:`ViewerModel` holds a scene's per-vertex data once (rays cast once) and relights a frame
for a :class:`FrameParams` — the map's rotation, the method, the bases and their boundary, the
three budgets, the exposure — returning a :class:`Frame`: linear radiance per vertex, display
colours, the relighting time alone, the error against the pixel-domain truth on a vertex sample
and the coefficients used.

**The view.**  With per-vertex pixels (:class:`PixelSource`) and a BRDF that has
view-dependent tables (Lambert, Phong), :attr:`ViewerModel.view_dependent` is True: each
frame's camera (``FrameParams.orbit`` degrees about the up axis, when not 0, or a ``camera``
given to :meth:`ViewerModel.frame`) sets the transport of the triple-product methods through
the BRDF table (:mod:`wavetensor.relight.dynamic`; ``split`` becomes the grouped ``entry`` route), and
the error is measured against the exact per-view pixel sum at that camera.  Otherwise (a store,
Blinn, the pixel and baseline methods) the transport is the scene camera's, and every frame
says so (``Frame.view``).

Row sources: :class:`PixelSource` (ray-cast V and T kept in pixels; every basis and baseline is
encoded from them on demand, cached), :class:`StoreSource` (the rows of a store of
``wavetensor precompute``: its bases, its budgets or lower) and :class:`ExpandedSource` (a
finer mesh whose vertices take the rows of a parent vertex: used to time large meshes without
precomputing them).
"""
from __future__ import annotations

import math
import time
from collections import OrderedDict
from dataclasses import dataclass, field, replace

import numpy as np

__all__ = ["FrameParams", "Frame", "ViewerModel", "PixelSource", "ExpandedSource", "StoreSource",
           "METHODS", "display_colours", "retruncate_rows"]

#: The methods offered, and what each is.
METHODS = {
    "haar": "Haar triple product, closed form (Ng et al. 2004); families haar,haar,haar",
    "split": "triple product, split route (Haar visibility, smooth T and L, e.g. D6 = db3)",
    "basis": "triple product, factored contraction (any bases)",
    "pixel": "pixel domain: V·T per vertex stored, one matrix product (the truth itself)",
    "double": "double product V·T in the lighting's basis (Ng et al. 2003; fixed view)",
    "sh": "spherical harmonics of V·T, degree from the lighting budget (Sloan et al. 2002)",
}
_CACHE_ITEMS = 8


@dataclass(frozen=True)
class FrameParams:
    """The parameters of one frame (every field has a page control).

    Attributes
    ----------
    rotate_env : float
        Degrees the environment map is turned about the up axis.
    method : str
        One of :data:`METHODS`.
    families : tuple of str
        Bases of visibility, transport and lighting (``haar``, ``db3`` = D6, ...).
    boundary : {"interval", "periodic"}
        Wavelets on each cube face.
    v_budget, t_budget, l_budget : int
        Coefficients kept per vertex (V, T) and of the lighting.
    exposure : float
        Stops applied before tone mapping (display only).
    orbit : float
        Degrees the camera is turned about the up axis from the scene's camera (a changing
        view: the triple-product methods take the transport from the BRDF's view-dependent
        table at that camera, docs/dynamic.md).
    """

    rotate_env: float = 0.0
    method: str = "haar"
    families: tuple = ("haar", "haar", "haar")
    boundary: str = "interval"
    v_budget: int = 64
    t_budget: int = 64
    l_budget: int = 64
    exposure: float = 0.0
    orbit: float = 0.0

    def checked(self, N):
        """These parameters, validated against N = 6 n^2 coefficients (ValueError naming the
        control and the fix)."""
        from wavetensor._families import canonical as canonical_family

        if self.method not in METHODS:
            raise ValueError(f"method {self.method!r}: choose one of {', '.join(METHODS)}")
        if self.boundary not in ("interval", "periodic"):
            raise ValueError(f"boundary {self.boundary!r}: choose 'interval' or 'periodic'")
        fams = tuple(str(f).strip().lower() for f in self.families)
        if len(fams) != 3 or not all(fams):
            raise ValueError(f"families {','.join(self.families)!r}: give three bases V,T,L, "
                             f"e.g. haar,db3,db3")
        try:
            fams = tuple(canonical_family(f) for f in fams)
        except (ValueError, KeyError) as exc:
            raise ValueError(f"families {','.join(self.families)}: {exc}") from None
        for name in ("v_budget", "t_budget", "l_budget"):
            b = getattr(self, name)
            if isinstance(b, bool) or not isinstance(b, (int, np.integer)) or not 1 <= b <= N:
                raise ValueError(f"{name} = {b!r}: give a whole number from 1 to {N} "
                                 f"(6 n^2 coefficients at this map size)")
        for name in ("rotate_env", "exposure", "orbit"):
            if not math.isfinite(float(getattr(self, name))):
                raise ValueError(f"{name} = {getattr(self, name)!r}: give a finite number")
        if abs(float(self.exposure)) > 20:
            raise ValueError(f"exposure = {self.exposure}: give a number of stops in [-20, 20]")
        from wavetensor.relight._inputs import route_for
        if self.method in ("haar", "split", "basis"):
            route_for(fams, self.method, self.boundary)     # the route's own clear errors
        return replace(self, families=fams, v_budget=int(self.v_budget),
                       t_budget=int(self.t_budget), l_budget=int(self.l_budget),
                       rotate_env=float(self.rotate_env), exposure=float(self.exposure),
                       orbit=float(self.orbit))


@dataclass
class Frame:
    """One relit frame.

    Attributes
    ----------
    params : FrameParams
        What was asked (checked).
    radiance : (P, 3) array
        Linear radiance per vertex.
    colours : (P, 3) uint8 array
        Display values (:func:`display_colours`).
    relight_s : float
        The relighting alone (lighting transform, contraction, per-vertex products).
    error : float
        Relative L2 error of the radiance against the pixel-domain truth on ``truth_count``
        vertices (``truth_kind``: ``"full"`` or ``"sampled"``).
    coefficients : dict
        ``stored_per_vertex`` (V and T, or V·T, numbers per vertex), ``lighting`` (lighting
        coefficients used) and ``nnz_M`` where the route forms the lighting matrix.
    view : str
        ``"precomputed"`` (the scene camera's view, fixed) or ``"camera"``.
    timing : dict
        ``relight_s``, ``truth_s`` (the sample's truth), ``colour_s``.
    """

    params: FrameParams
    radiance: np.ndarray
    colours: np.ndarray
    relight_s: float
    error: float
    truth_kind: str
    truth_count: int
    coefficients: dict
    view: str
    timing: dict = field(default_factory=dict)

    def readout(self):
        """The page's readout: a JSON-ready dict."""
        return {"method": self.params.method, "families": list(self.params.families),
                "relight_ms": 1e3 * self.relight_s, "error": self.error,
                "truth": f"{self.truth_kind} ({self.truth_count} vertices)",
                "coefficients": self.coefficients, "view": self.view}


def display_colours(radiance, exposure=0.0):
    """Linear radiance to 8-bit sRGB display values, as the PNG views are made: Reinhard
    ``x / (1 + x)`` after ``2**exposure``, then the sRGB curve (vtk.js shows direct colour
    scalars as they are).

    Parameters
    ----------
    radiance : (P, C) array
    exposure : float
        Stops.

    Returns
    -------
    (P, 3) uint8 array
    """
    from wavetensor.relight._envmap import tonemap

    x = tonemap(radiance, "reinhard", exposure)
    if x.ndim == 1:
        x = x[:, None]
    if x.shape[1] == 1:
        x = np.repeat(x, 3, axis=1)
    return np.clip(x[:, :3] * 255.0 + 0.5, 0, 255).astype(np.uint8)


def _spec(family, boundary):
    return family if boundary == "periodic" or family == "haar" else f"{family}:interval"


class PixelSource:
    """Per-vertex data from ray casting, kept in pixels; rows encoded on demand.

    Parameters
    ----------
    scene : Scene
    n : int
        Cube-map face side.
    brdf : BRDF
    truth_sample : int
        Vertices of the truth sample (all when the scene has fewer).
    seed : int
        Seed of the sample.
    progress : bool
        Progress bar on stderr while the rays are cast.
    """

    def __init__(self, scene, n, brdf, truth_sample=1024, seed=0, progress=False):
        from wavetensor._config import MemoryBudgetError, get_memory_budget
        from wavetensor.relight.baselines._products import precompute_products

        self.scene, self.n, self.brdf = scene, int(n), brdf
        self.N = 6 * self.n * self.n
        self.P = scene.n_vertices
        need = self.P * self.N * (8 + 8 + 1)
        if need > get_memory_budget():
            raise MemoryBudgetError(
                f"the viewer keeps V, T and V·T in pixels: {self.P} vertices x {self.N} "
                f"pixels need {need / 2**30:.1f} GiB, over the memory budget; use a smaller n "
                f"(--n), fewer vertices (--size) or a store (--store)")
        t0 = time.perf_counter()
        pre = precompute_products(scene, self.n, brdf, {}, v_families=(), t_families=(),
                                  double_bases=(), budget=None, pixel_steps=(0,),
                                  factor_steps=(0,), progress=progress)
        self.V, self.T = pre.pixel_factors[0]
        self.VT = pre.pixel_products[0].reshape(self.P, self.N)
        self.precompute_s = time.perf_counter() - t0
        self.sample = _sample(self.P, truth_sample, seed)
        self.truth_kind = "full" if len(self.sample) == self.P else "sampled"
        self.VT_sample = self.VT[self.sample]
        self._cache = OrderedDict()

    def _cached(self, key, make):
        if key in self._cache:
            self._cache.move_to_end(key)
            return self._cache[key]
        val = make()
        self._cache[key] = val
        while len(self._cache) > _CACHE_ITEMS:
            self._cache.popitem(last=False)
        return val

    def _coeffs(self, what, spec):
        from wavetensor._transforms import forward
        from wavetensor.relight._precompute import basis_spec

        def make():
            fam, bd = basis_spec(spec)
            X = {"V": self.V, "T": self.T, "VT": self.VT}[what]
            X = np.asarray(X, np.float64).reshape(self.P, 6, self.n, self.n)
            return forward(X, fam, shape=(6, self.n, self.n), boundary=bd).reshape(self.P, -1)
        return self._cached(("coeffs", what, spec), make)

    def rows(self, what, spec, budget):
        """Truncated CSR rows (P, N) of ``what`` (``"V"``, ``"T"`` or ``"VT"``) in basis
        ``spec`` (``"db3:interval"``, ...), ``budget`` largest per vertex."""
        from wavetensor.relight._precompute import fixed_to_csr, truncate_fixed

        def make():
            return fixed_to_csr(*truncate_fixed(self._coeffs(what, spec), budget), self.N)
        return self._cached(("rows", what, spec, budget), make)

    def sh_transport(self, degree):
        """V·T projected on real SH up to ``degree``: (P, (degree + 1)^2)."""
        from wavetensor.relight.baselines._sh import cube_sh_basis

        return self._cached(("sh", degree),
                            lambda: self.VT @ cube_sh_basis(self.n, degree))

    def pixel_products(self):
        """V·T in pixels, (P, N)."""
        return self.VT

    def truth(self, L):
        """The pixel-domain truth on :attr:`sample` under ``L`` (6, n, n, C)."""
        return self.VT_sample @ np.asarray(L, np.float64).reshape(self.N, -1)


class ExpandedSource:
    """A finer mesh whose vertex ``i`` takes every row of ``source``'s vertex ``parent[i]``.

    Synthesised data for timing: the frame's work is that of ``len(parent)`` vertices with the
    source's row sparsity; the shading is the coarse mesh's.  The truth sample is the parent's
    truth on the sampled vertices' parents.
    """

    def __init__(self, source, parent, truth_sample=1024, seed=0):
        self.source = source
        self.parent = np.asarray(parent, dtype=np.int64)
        self.n, self.N, self.P = source.n, source.N, len(self.parent)
        self.sample = _sample(self.P, truth_sample, seed)
        self.truth_kind = "full" if len(self.sample) == self.P else "sampled"
        self._VT_sample = source.VT[self.parent[self.sample]]
        self.precompute_s = source.precompute_s
        self._cache = OrderedDict()

    def _cached(self, key, make):
        return PixelSource._cached(self, key, make)

    def rows(self, what, spec, budget):
        import scipy.sparse as sp
        return self._cached(("rows", what, spec, budget),
                            lambda: sp.csr_array(self.source.rows(what, spec, budget)[self.parent]))

    def sh_transport(self, degree):
        return self._cached(("sh", degree), lambda: self.source.sh_transport(degree)[self.parent])

    def pixel_products(self):
        return self._cached(("pixel",), lambda: self.source.VT[self.parent])

    def truth(self, L):
        return self._VT_sample @ np.asarray(L, np.float64).reshape(self.N, -1)


def retruncate_rows(rows, budget):
    """CSR rows cut to their ``budget`` largest magnitudes each, for budgets below what a
    store kept: the rule of :func:`~wavetensor.relight._relighter.keep_largest` (magnitudes
    rounded to 2^-40 of the row's largest, ties to the lower index), so a store's rows cut to
    k are the rows truncated to k directly.

    Parameters
    ----------
    rows : scipy.sparse CSR array (P, N)
    budget : int

    Returns
    -------
    scipy.sparse.csr_array
    """
    import scipy.sparse as sp

    rows = sp.csr_array(rows)
    counts = np.diff(rows.indptr)
    if not len(counts) or counts.max() <= budget:
        return rows
    from wavetensor.relight._relighter import TIE_PRECISION

    rows.sort_indices()
    owner = np.repeat(np.arange(rows.shape[0]), counts)
    mag = np.abs(rows.data.astype(np.float64))
    peak = np.zeros(rows.shape[0])
    np.maximum.at(peak, owner, mag)
    key = np.rint(mag / np.where(peak > 0, peak, 1.0)[owner] / TIE_PRECISION)
    order = np.lexsort((rows.indices, -key, owner))
    rank = np.arange(len(order)) - np.repeat(rows.indptr[:-1], counts)
    keep = np.sort(order[rank < budget])
    ptr = np.zeros(rows.shape[0] + 1, dtype=np.int64)
    np.cumsum(np.minimum(counts, budget), out=ptr[1:])
    return sp.csr_array((rows.data[keep], rows.indices[keep], ptr), shape=rows.shape)


class StoreSource:
    """Rows read from a store of ``wavetensor precompute`` (all chunks, checked as read).

    A store holds V and T rows in its own bases and budgets only: the triple-product methods
    (``haar``, ``split``, ``basis``) run on those bases at those budgets or lower (re-cut per
    row); the pixel domain and the baselines, which need V·T per vertex, are refused with a
    message.  The truth on the sample is the pixel sum, its rays cast once here.

    Parameters
    ----------
    store : str
        The store's folder.
    truth_sample : int
        Vertices of the truth sample.
    seed : int
        Seed of the sample.
    brdf : BRDF or str, optional
        The store's BRDF when it was made with an object (checked against its record).
    """

    def __init__(self, store, truth_sample=1024, seed=0, brdf=None):
        from wavetensor.relight._inputs import resolve_brdf
        from wavetensor.relight._precompute import encode_batches
        from wavetensor.relight._run_store import _store_brdf
        from wavetensor.relight._store import _keys, open_store

        st = open_store(store)
        st.check_complete()
        s = st.settings
        self.store, self.settings = st, s
        self.n, self.N, self.P = st.n, st.N, st.n_vertices
        self.boundary = s["boundary"]
        self.triples = [tuple(t) for t in s["families"]]
        self.keys = {t: _keys(t, self.boundary) for t in self.triples}
        self.v_budget, self.t_budget = s["v_budget"], s["t_budget"]
        self.scene = st.rebuild_scene()
        t0 = time.perf_counter()
        self.sample = _sample(self.P, truth_sample, seed)
        self.truth_kind = "full" if len(self.sample) == self.P else "sampled"
        brdf = _store_brdf(s, brdf, resolve_brdf)
        VT = np.zeros((len(self.sample), self.N))
        pos = 0
        for b in encode_batches(self.scene, self.n, brdf, self.sample, (), (), None, None,
                                epsilon=s["epsilon"]):
            k = len(b.idx)
            VT[pos:pos + k] = (b.V.reshape(k, self.N) * b.T.reshape(k, self.N))
            pos += k
        self.VT_sample = VT
        self.precompute_s = time.perf_counter() - t0
        self._rows = {}
        self._cache = OrderedDict()

    def _cached(self, key, make):
        return PixelSource._cached(self, key, make)

    def check(self, params):
        """ValueError unless ``params`` is something the store holds."""
        if params.method not in ("haar", "split", "basis"):
            raise ValueError(f"method {params.method!r} needs V·T per vertex, which a store "
                             f"does not keep (it holds V and T rows apart): use haar, split or "
                             f"basis, or view the scene itself")
        if tuple(params.families) not in self.triples:
            raise ValueError(f"families {','.join(params.families)}: the store holds "
                             f"{'; '.join(','.join(t) for t in self.triples)}")
        if params.boundary != self.boundary:
            raise ValueError(f"boundary {params.boundary!r}: the store's rows are on "
                             f"{self.boundary!r} faces")
        for what, b, have in (("v_budget", params.v_budget, self.v_budget),
                              ("t_budget", params.t_budget, self.t_budget)):
            if have is not None and b > have:
                raise ValueError(f"{what} = {b}: the store keeps {have} per vertex; give "
                                 f"{have} or fewer")

    def _whole(self, vk, tk):
        import scipy.sparse as sp

        from wavetensor.relight._run_store import _chunk_rows

        if (vk, tk) not in self._rows:
            vs, ts = [], []
            for i in range(self.store.n_chunks):
                _, _, (vi, vv), (ti, tv) = self.store.read_chunk(i, vk, tk)
                for (ind, val), acc in (((vi, vv), vs), ((ti, tv), ts)):
                    acc.append(sp.csr_array(_chunk_rows(ind, val)[::-1],
                                            shape=(ind.shape[0], self.N)))
            self._rows[vk, tk] = (sp.csr_array(sp.vstack(vs)), sp.csr_array(sp.vstack(ts)))
        return self._rows[vk, tk]

    def rows(self, what, spec, budget):
        from wavetensor.relight._precompute import basis_key

        key = basis_key(spec)
        for vk, tk in self.keys.values():
            if (what == "V" and vk == key) or (what == "T" and tk == key):
                V, T = self._whole(vk, tk)
                return self._cached(("rows", what, key, budget),
                                    lambda: retruncate_rows(V if what == "V" else T, budget))
        raise ValueError(f"the store holds no {what} rows in {key!r}")

    def sh_transport(self, degree):
        raise ValueError("method 'sh' needs V·T per vertex, which a store does not keep")

    def pixel_products(self):
        raise ValueError("method 'pixel' needs V·T per vertex, which a store does not keep")

    def truth(self, L):
        return self.VT_sample @ np.asarray(L, np.float64).reshape(self.N, -1)


def _sample(P, k, seed):
    if isinstance(k, bool) or not isinstance(k, (int, np.integer)) or k < 1:
        raise ValueError(f"truth_sample = {k!r}: give a positive number of vertices")
    if P <= k:
        return np.arange(P)
    return np.sort(np.random.default_rng(seed).choice(P, int(k), replace=False))


class ViewerModel:
    """A scene's per-vertex data and the relighting of frames from it.

    Parameters
    ----------
    source : PixelSource or ExpandedSource
        The per-vertex data.
    envmap : (6, n, n, 3) array
        The environment map at the source's face side.
    vertices, faces : arrays
        The mesh shown (``len(vertices)`` equals the source's vertex count).
    name : str
        The scene's name, for the page.
    camera : Camera, optional
        The first view (the scene's camera).

    Notes
    -----
    Thread use: the viewer calls :meth:`frame` from one worker thread at a time; the caches
    are not shared with other threads.
    """

    #: The transport is the scene camera's view (a store, or a BRDF without tables); set per
    #: model in ``__init__``.
    view_dependent = False
    VIEW_NOTE = ("view: the precomputed one. The BRDF's view dependence is baked for the scene "
                 "camera (view-dependent tables: issue 21); orbiting moves the camera, not the "
                 "shading.")

    #: With per-vertex pixels and a BRDF that has view-dependent tables (Lambert, Phong).
    VIEW_NOTE_DYNAMIC = ("view: at camera 0° the precomputed one. The camera slider turns the "
                         "view about the up axis; haar, split (then the grouped entry route) "
                         "and basis take the transport from the BRDF's view-dependent table "
                         "at that camera; pixel, double and sh stay at the precomputed view.")
    #: The methods that follow the camera (their changing-view route).
    DYNAMIC_ROUTES = {"haar": "haar", "split": "entry", "basis": "basis"}

    def __init__(self, source, envmap, vertices, faces, name="scene", camera=None):
        from wavetensor.relight._inputs import check_envmap

        self.source = source
        self.n, self.N, self.P = source.n, source.N, source.P
        self.L = check_envmap(envmap, self.n)
        self.vertices = np.asarray(vertices, np.float64)
        self.faces = np.asarray(faces, np.int64)
        if len(self.vertices) != self.P:
            raise ValueError(f"the mesh has {len(self.vertices)} vertices, the data {self.P}")
        self.name = name
        self.camera = camera
        self._relighters = OrderedDict()
        self.view_dependent = False
        if isinstance(source, PixelSource):
            from wavetensor.relight.dynamic import table_params
            try:
                table_params(source.brdf)
                self.view_dependent = True
            except (ValueError, TypeError):
                pass            # Blinn or per-vertex parameters: no table, the fixed view

    def camera_for(self, orbit):
        """The camera turned ``orbit`` degrees about the up axis from the scene's."""
        from wavetensor.relight._view import set_camera

        if not float(orbit) % 360.0:
            return self.camera
        return set_camera(self.source.scene, (25.0, 35.0 + float(orbit))).camera

    def _view_relighter(self, p):
        from wavetensor.relight.dynamic import DEFAULT_RESOLUTION, ViewRelighter
        from wavetensor.relight.dynamic._table_cache import load_or_build_table

        key = ("view", p.method, p.families, p.boundary, p.v_budget, p.t_budget)
        if key in self._relighters:
            self._relighters.move_to_end(key)
            return self._relighters[key]
        fv, ft, _ = p.families
        bd = "periodic" if p.families == ("haar", "haar", "haar") else p.boundary
        table, _ = load_or_build_table(self.source.brdf, ft, self.n,
                                       min(DEFAULT_RESOLUTION, max(2, self.n)), p.t_budget, bd,
                                       progress=False)
        sc = self.source.scene
        rl = ViewRelighter(self.source.rows("V", _spec(fv, bd), p.v_budget), table, sc.normals,
                           sc.vertices, p.families, p.v_budget, boundary=bd)
        self._relighters[key] = rl
        while len(self._relighters) > _CACHE_ITEMS:
            self._relighters.popitem(last=False)
        return rl

    def view_truth(self, L, camera):
        """The exact per-view pixel sum on the truth sample at ``camera``."""
        from wavetensor.relight.dynamic import view_directions, view_truth

        src, idx = self.source, self.source.sample
        V = np.asarray(src.V).reshape(src.P, 6, self.n, self.n)[idx]
        views = view_directions(src.scene.vertices[idx], camera)
        return view_truth(V, src.scene.normals[idx], views, src.brdf, L)

    @classmethod
    def from_scene(cls, scene="knot", envmap="sky", *, n=8, brdf="glossy", exponent=32.0,
                   size=64, up="y", subdivide=0, truth_sample=1024, progress=False):
        """Cast the rays of ``scene`` once (at face side ``n``) and hold what every method needs.

        Parameters
        ----------
        scene, envmap, brdf, exponent, size, up, subdivide
            As for :func:`wavetensor.relight.relight`.
        n : int
            Cube-map face side (a power of two).
        truth_sample : int
            Vertices of the pixel-domain truth the error is measured on (all, when fewer).
        progress : bool
            A progress bar while the rays are cast.

        Returns
        -------
        ViewerModel
        """
        from wavetensor.relight._inputs import resolve_brdf, resolve_envmap, resolve_scene
        from wavetensor.relight._view import subdivide_scene

        if isinstance(n, bool) or not isinstance(n, (int, np.integer)) or n < 2 or n & (n - 1):
            raise ValueError(f"n = {n!r}: give a power of two >= 2 (the cube map's face side)")
        scene = subdivide_scene(resolve_scene(scene, size, up), subdivide)
        L = resolve_envmap(envmap, int(n))
        src = PixelSource(scene, int(n), resolve_brdf(brdf, exponent), truth_sample,
                          progress=progress)
        return cls(src, L, scene.vertices, scene.faces, name=scene.name, camera=scene.camera)

    @classmethod
    def from_store(cls, store, envmap="sky", *, truth_sample=1024, brdf=None):
        """The rows of a store (``wavetensor precompute``), its scene rebuilt.

        Parameters
        ----------
        store : str
            The store's folder.
        envmap : str or ndarray
            The map (resampled to the store's n).
        truth_sample : int
            Vertices of the pixel-domain truth (its rays are cast here).
        brdf : BRDF or str, optional
            Only for a store made with a BRDF object.

        Returns
        -------
        ViewerModel
        """
        from wavetensor.relight._inputs import resolve_envmap

        src = StoreSource(store, truth_sample, brdf=brdf)
        sc = src.scene
        return cls(src, resolve_envmap(envmap, src.n), sc.vertices, sc.faces,
                   name=f"{sc.name} (store)", camera=sc.camera)

    def first_params(self, params):
        """``params`` adapted to what the source holds (a store's bases, boundary, budgets)."""
        st = getattr(self.source, "triples", None)
        if st is None:
            return params
        fams = params.families if tuple(params.families) in st else st[0]
        method = params.method if params.method in ("haar", "split", "basis") else "basis"
        if method == "haar" and fams != ("haar", "haar", "haar"):
            method = "split" if fams[0] == "haar" else "basis"
        vb = min(params.v_budget, self.source.v_budget or params.v_budget)
        tb = min(params.t_budget, self.source.t_budget or params.t_budget)
        return replace(params, families=tuple(fams), method=method,
                       boundary=self.source.boundary, v_budget=vb, t_budget=tb)

    def envmap(self, rotate_env=0.0):
        """The map turned by ``rotate_env`` degrees about the up axis."""
        from wavetensor.relight._view import rotated_envmap
        return rotated_envmap(self.L, float(rotate_env))

    def _relighter(self, p):
        from wavetensor.relight._relighter import WaveletRelighter

        key = (p.method, p.families, p.boundary, p.v_budget, p.t_budget)
        if key in self._relighters:
            self._relighters.move_to_end(key)
            return self._relighters[key]
        fv, ft, fl = p.families
        src, n = self.source, self.n
        if p.method == "pixel":
            from wavetensor.relight.baselines._pixel import StoredPixelRelighter
            rl = StoredPixelRelighter(src.pixel_products().reshape(self.P, 6, n, n))
        elif p.method == "double":
            from wavetensor.relight._precompute import basis_key
            from wavetensor.relight.baselines._double import DoubleRelighter
            basis = basis_key(_spec(fl, p.boundary))
            rl = DoubleRelighter.from_coefficients(src.rows("VT", basis, p.t_budget), n, basis,
                                                   p.t_budget)
        elif p.method == "sh":
            rl = None                      # per degree, see _sh
        else:
            bd = "periodic" if p.families == ("haar", "haar", "haar") else p.boundary
            rl = WaveletRelighter.from_coefficients(
                src.rows("V", _spec(fv, bd), p.v_budget), src.rows("T", _spec(ft, bd), p.t_budget),
                (6, n, n), p.families, p.v_budget, p.t_budget, boundary=bd)
        self._relighters[key] = rl
        while len(self._relighters) > _CACHE_ITEMS:
            self._relighters.popitem(last=False)
        return rl

    def radiance(self, params, L, camera=None):
        """Relit radiance (P, 3) under the (turned) map ``L`` and the coefficients used, for
        checked ``params``.

        ``camera`` is the hook of a per-frame view (issue 21); it is not used while
        :attr:`view_dependent` is False.

        Returns
        -------
        (ndarray, dict, float)
            Radiance, the coefficients record and the relighting time in seconds.
        """
        p = params
        if camera is not None and p.method in self.DYNAMIC_ROUTES:
            rl = self._view_relighter(p)
            t0 = time.perf_counter()
            B = rl.relight(L, p.l_budget, camera=camera, method=self.DYNAMIC_ROUTES[p.method])
            dt = time.perf_counter() - t0
            return B, {"stored_per_vertex": float(rl.rl.Vc.nnz / max(1, self.P)),
                       "lighting": p.l_budget,
                       "table_entries": int(rl.table.n_entries)}, dt
        rl = self._relighter(p)
        if p.method == "sh":
            from wavetensor.relight.baselines._sh import SHRelighter, sh_count, sh_degree_for
            d = sh_degree_for(p.l_budget)
            sh = SHRelighter(self.source.sh_transport(d), self.n, d)
            t0 = time.perf_counter()
            B = sh.relight(L)
            dt = time.perf_counter() - t0
            return B, {"stored_per_vertex": float(sh_count(d)), "lighting": sh_count(d),
                       "sh_degree": d}, dt
        t0 = time.perf_counter()
        if p.method == "pixel":
            B = rl.relight(L)
        elif p.method == "double":
            B = rl.relight(L, p.l_budget)
        else:
            B = rl.relight(L, p.l_budget, method=p.method)
        dt = time.perf_counter() - t0
        coeffs = {"stored_per_vertex": float(rl.stored_per_vertex),
                  "lighting": self.N if p.method == "pixel" else p.l_budget}
        nnz = getattr(rl, "last_timing", {}).get("nnz_M")
        if nnz is not None:
            coeffs["nnz_M"] = int(nnz)
        return B, coeffs, dt

    def frame(self, params, camera=None):
        """Relight one frame.

        Parameters
        ----------
        params : FrameParams
            The frame's parameters (checked here: ValueError naming the control).
        camera : Camera, optional
            The page's camera (see the module's *view hook*).

        Returns
        -------
        Frame
        """
        from wavetensor.relight._metrics import relative_l2

        p = params.checked(self.N)
        check = getattr(self.source, "check", None)
        if check is not None:
            check(p)
        L = self.envmap(p.rotate_env)
        if camera is None and self.view_dependent and p.orbit % 360.0:
            camera = self.camera_for(p.orbit)       # at 0 the precomputed (exact) transport
        dynamic = self.view_dependent and camera is not None and p.method in self.DYNAMIC_ROUTES
        B, coeffs, dt = self.radiance(p, L, camera if dynamic else None)
        B = np.asarray(B, np.float64)
        t0 = time.perf_counter()
        truth = self.view_truth(L, camera) if dynamic else self.source.truth(L)
        t1 = time.perf_counter()
        err = relative_l2(B[self.source.sample], truth)
        colours = display_colours(B, p.exposure)
        t2 = time.perf_counter()
        return Frame(p, B, colours, dt, err, self.source.truth_kind, len(self.source.sample),
                     coeffs, "camera" if dynamic else "precomputed",
                     {"relight_s": dt, "truth_s": t1 - t0, "colour_s": t2 - t1})
