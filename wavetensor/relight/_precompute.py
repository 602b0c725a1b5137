"""The relighting application shared by ``wavetensor relight``, ``demo`` and ``bench``.

Pipeline (docs/design.md §6):

1. :func:`precompute` ray-casts the visibility V_p and evaluates the transport T_p of every
   vertex in chunks of vertices, encodes them in the requested bases (truncated to per-vertex
   budgets: sparse rows), and on the way accumulates the pixel-domain ground truth
   ``B_p = sum_x V_p T_p L`` for every lighting, optionally the *lighting-only* results (V and T
   untruncated, only L truncated: ``sum_x V_p T_p L~`` with L~ the truncated lighting
   reconstructed in the pixel domain, which equals the wavelet sum exactly) and the
   reduced-resolution factors of the pixel-domain comparator.  Full pixel-domain arrays are
   never all held unless asked (``keep_pixels``).
2. :class:`WaveletRelighter` (``wavetensor.relight._relighter``) evaluates B_p per frame through the
   binding tensor (``"tensor"``), the factored contraction (``"basis"``) or Ng et al.'s Haar
   closed form (``"haar"``).
3. :class:`Imager` renders per-vertex radiance from the scene's camera by ray casting (the hits
   are cast once and reused for every image), :func:`image_record` measures an image against
   the ground truth, and :func:`speed_accuracy_chart` draws error against time per frame and
   against numbers stored per vertex, with the Pareto fronts marked.
"""
from __future__ import annotations

import math
import sys
import time
from dataclasses import dataclass, field

import numpy as np
import scipy.sparse as sp

from wavetensor._atomic import save_figure
from wavetensor._families import canonical
from wavetensor._interval import check_boundary
from wavetensor._transforms import forward, inverse
from wavetensor.relight._defaults import VERTEX_CHUNK
from wavetensor.relight._relighter import keep_largest, truncate_global
from wavetensor.relight._render import Imager  # noqa: F401  (re-exported for the jobs)

__all__ = ["basis_spec", "basis_key", "Precomputed", "precompute", "rotate_envmap",
           "image_record", "speed_accuracy_chart", "pareto_front", "lighting_pixels",
           "transport_importance", "lighting_diagnosis", "evaluate_wavelet", "evaluate_pixel",
           "crop_box", "truncate_fixed", "fixed_to_csr", "VertexBatch", "encode_batches",
           "batch_vertices", "BATCH_ELEMENTS"]

_CHUNK = VERTEX_CHUNK


def basis_spec(spec):
    """``"db3"`` -> ("db3", "periodic"); ``"D6:interval"`` -> ("db3", "interval").

    How :func:`precompute` and :func:`lighting_pixels` name a basis: a family, optionally
    followed by ``:interval`` for the boundary-adapted version on each cube face.  Returns
    the canonical family and the boundary; :func:`basis_key` spells it back canonically.
    """
    name, _, boundary = str(spec).partition(":")
    return canonical(name), check_boundary(boundary or "periodic")


def basis_key(spec):
    """The canonical spelling of a basis spec (``"db3"``, ``"db3:interval"``); Haar is the
    same basis either way and is always ``"haar"``."""
    fam, boundary = basis_spec(spec)
    return fam if boundary == "periodic" or fam == "haar" else f"{fam}:{boundary}"


def _bar(progress, **kw):
    from tqdm import tqdm
    return tqdm(file=sys.stderr, disable=not progress, leave=False, dynamic_ncols=True, **kw)


def lighting_pixels(L, family, budget, n, weights=None, levels=None):
    """The lighting truncated to ``budget`` coefficients in ``family``, back in the pixel
    domain: (6, n, n, C).

    Coefficients are ranked by their norm over the channels (what the relighter does) or, with
    ``weights`` (N,), by that norm times the weight (e.g. the transport-weighted ranking of
    :func:`transport_importance`); either way rounded to 2^-40 of the largest and ties kept by
    the lower index (:func:`~wavetensor.relight._relighter.keep_largest`).
    """
    fam, boundary = basis_spec(family)
    c = forward(np.moveaxis(np.asarray(L, np.float64), -1, 0), fam, shape=(6, n, n),
                levels=levels, boundary=boundary).T
    if weights is None:
        lt = truncate_global(c, budget)
    else:
        score = np.linalg.norm(c, axis=1) * np.asarray(weights, np.float64)
        keep = keep_largest(score, budget) if budget is not None else slice(None)
        lt = np.zeros_like(c)
        lt[keep] = c[keep]
    return np.moveaxis(inverse(lt.T, fam, shape=(6, n, n), levels=levels, boundary=boundary),
                       0, -1)


def transport_importance(scene, n, brdf, families, sample=512):
    """Per-coefficient importance of the lighting for this scene: the RMS over a strided sample
    of vertices of the coefficients of V_p T_p in each basis (the weight of L_k in
    B_p = sum_k (V_p T_p)_k L_k when V and T are exact)."""
    from wavetensor.relight._brdf import transport
    from wavetensor.relight._visibility import visibility
    P = scene.n_vertices
    idx = np.unique(np.linspace(0, P - 1, min(P, sample)).astype(np.int64))
    V = visibility(scene, n, vertices=idx, progress=False).astype(np.float64)
    T = transport(brdf, scene.normals, scene.view_directions(), n, vertices=idx)
    VT = V * T
    out = {}
    for f in families:
        fam, boundary = basis_spec(f)
        c = forward(VT, fam, shape=(6, n, n), boundary=boundary)
        out[basis_key(f)] = np.sqrt(np.mean(c ** 2, axis=0))
    return out


@dataclass
class Precomputed:
    """What :func:`precompute` returns.

    Attributes
    ----------
    Vc, Tc : dict family -> scipy.sparse.csr_array (P, N)
        Truncated coefficient rows of visibility and transport per basis.
    truth : dict light name -> (P, C) array
        Pixel-domain ground truth.
    lighting_only : dict key -> (P, C) array
        Exact sums for the extra lightings given to :func:`precompute`.
    pixels : dict resolution factor k -> (V, T) arrays at n / 2**k (only those kept)
    timing : dict
        ``visibility_s``, ``transport_s``, ``encode_s``, ``truth_s`` and the time of one
        full-resolution pixel-domain frame ``pixel_frame_s`` (the sum over chunks of
        ``(V * T) @ L`` for the first light).
    """

    n: int
    n_vertices: int
    v_budget: object
    t_budget: object
    Vc: dict = field(default_factory=dict)
    Tc: dict = field(default_factory=dict)
    truth: dict = field(default_factory=dict)
    lighting_only: dict = field(default_factory=dict)
    pixels: dict = field(default_factory=dict)
    timing: dict = field(default_factory=dict)

    @property
    def N(self):
        return 6 * self.n * self.n

    def stored_per_vertex(self, v_family, t_family):
        P = max(1, self.n_vertices)
        return (self.Vc[v_family].nnz + self.Tc[t_family].nnz) / P


def truncate_fixed(coeffs, budget):
    """The ``budget`` largest-magnitude entries of every row, at a fixed width.

    Parameters
    ----------
    coeffs : (P, N) array
    budget : int or None
        Entries kept per row (None or >= N: all N).

    Returns
    -------
    indices : (P, K) int32 array
        Column indices of the kept entries, increasing along each row (K = min(budget, N)).
    values : (P, K) float64 array
        The entries (zeros where a row has fewer than K nonzeros).

    Notes
    -----
    The same selection as ``truncate_rows`` (``wavetensor/relight/_relighter.py``, which
    returns the rows as CSR, zeros dropped): :func:`fixed_to_csr` of the result equals it.
    Magnitudes are compared rounded to 2^-40 of the row's largest and ties kept by the lower
    index (:func:`~wavetensor.relight._relighter.keep_largest`), so two computations of the
    same rows that differ in the last bits keep the same indices.
    """
    coeffs = np.asarray(coeffs, dtype=np.float64)
    P, N = coeffs.shape
    if budget is not None and (isinstance(budget, (bool, np.bool_))
                               or not isinstance(budget, (int, np.integer))):
        raise TypeError(f"budget must be a positive integer or None (keep all), got {budget!r}")
    if budget is None or budget >= N:
        keep = np.broadcast_to(np.arange(N, dtype=np.int32), (P, N))
        return np.ascontiguousarray(keep), coeffs.copy()
    if budget < 1:
        raise ValueError(f"budget = {budget}: keep at least one coefficient (None keeps all)")
    # the deterministic rule of truncate_rows: rounded magnitude, then the lower index, in C
    # (csrc/wt_select.c: one pass and a quickselect per row, no (P, N) temporaries); the
    # numpy version (_truncate_fixed_numpy) is its reference in the tests
    from wavetensor._ext._fixed_ext import keep_largest_rows

    keep = np.empty((P, budget), dtype=np.int32)
    vals = np.empty((P, budget), dtype=np.float64)
    keep_largest_rows(np.ascontiguousarray(coeffs), keep, vals)
    return keep, vals


def _truncate_fixed_numpy(coeffs, budget):
    """:func:`truncate_fixed` by numpy (:func:`keep_largest`): the independent reference of the
    C kernel (``1 <= budget < N``)."""
    coeffs = np.asarray(coeffs, dtype=np.float64)
    P = coeffs.shape[0]
    mask = keep_largest(np.abs(coeffs), budget)
    keep = np.nonzero(mask)[1].reshape(P, budget)     # row-major: increasing within rows
    return keep.astype(np.int32), np.take_along_axis(coeffs, keep, axis=1)


def fixed_to_csr(indices, values, N):
    """CSR (P, N) rows from fixed-width ``indices``/``values`` (P, K), zeros dropped."""
    indices = np.asarray(indices)
    P, K = indices.shape
    out = sp.csr_array((np.asarray(values, np.float64).ravel(), indices.ravel().astype(np.int64),
                        np.arange(0, P * K + 1, K, dtype=np.int64)), shape=(P, N))
    out.eliminate_zeros()
    return out


@dataclass
class VertexBatch:
    """One batch of vertices from :func:`encode_batches`.

    Attributes
    ----------
    idx : (b,) int64 array
        The vertex indices.
    V : (b, 6, n, n) uint8 array
        Visibility.
    T : (b, 6, n, n) float64 array
        Transport.
    Vrows, Trows : dict basis key -> (indices, values)
        The truncated coefficient rows of V and T per basis, fixed width (:func:`truncate_fixed`).
    timing : dict
        ``visibility_s``, ``transport_s``, ``encode_s`` of this batch; ``rays``: rays cast.
    """

    idx: np.ndarray
    V: np.ndarray
    T: np.ndarray
    Vrows: dict
    Trows: dict
    timing: dict


#: Elements (vertices x 6 n^2) per batch of :func:`encode_batches`: 16 MiB per float64 array.
BATCH_ELEMENTS = 1 << 21


def batch_vertices(n, batch_elements=BATCH_ELEMENTS):
    """Vertices per batch at face side ``n``: the working arrays hold ``batch_elements``."""
    return max(1, int(batch_elements) // (6 * n * n))


def encode_batches(scene, n, brdf, vertices, v_families, t_families, v_budget, t_budget, *,
                   epsilon=None, view=None, intersector=None, batch=None):
    """Ray-cast, evaluate the transport and encode the vertices ``vertices``, batch by batch.

    The per-chunk work of :func:`precompute` and of the zarr store
    (:func:`wavetensor.relight.precompute_store`): each batch of at most ``batch`` vertices is
    visibility (ray casting), transport, the forward transform in every basis and the
    truncation to the budget.  Memory is bounded by the batch (a few arrays of
    ``batch x 6 n^2`` numbers), whatever the number of vertices.

    Parameters
    ----------
    scene : Scene
    n : int
        Cube-map face side.
    brdf : BRDF object or str
    vertices : array_like of int
        Vertex indices, in order.
    v_families, t_families : sequences of str
        Basis keys (:func:`basis_key`) of visibility and transport.
    v_budget, t_budget : int or None
        Coefficients kept per vertex.
    epsilon : float, optional
        Ray offset (see :func:`wavetensor.relight._visibility.visibility`).
    view : (P, 3) array, optional
        ``scene.view_directions()`` if already computed.
    intersector : optional
        A ray intersector of ``scene`` (built once here if not given).
    batch : int, optional
        Vertices per batch (default :func:`batch_vertices`).

    Yields
    ------
    VertexBatch
    """
    from wavetensor.relight._brdf import transport
    from wavetensor.relight._visibility import DEFAULT_EPSILON, make_intersector, visibility

    eps = DEFAULT_EPSILON if epsilon is None else epsilon
    view = scene.view_directions() if view is None else view
    vertices = np.asarray(vertices, dtype=np.int64)
    batch = batch_vertices(n) if batch is None else max(1, int(batch))
    if len(vertices) and intersector is None:
        intersector = make_intersector(scene.to_trimesh())
    grid = (6, n, n)
    for s in range(0, len(vertices), batch):
        idx = vertices[s:s + batch]
        t0 = time.perf_counter()
        V = visibility(scene, n, epsilon=eps, vertices=idx, progress=False,
                       intersector=intersector)
        t1 = time.perf_counter()
        T = transport(brdf, scene.normals, view, n, vertices=idx)
        t2 = time.perf_counter()
        Vf = V.astype(np.float64)
        Vrows = {}
        for f in v_families:
            fam, bd = basis_spec(f)
            Vrows[f] = truncate_fixed(forward(Vf, fam, shape=grid, boundary=bd), v_budget)
        Trows = {}
        for f in t_families:
            fam, bd = basis_spec(f)
            Trows[f] = truncate_fixed(forward(T, fam, shape=grid, boundary=bd), t_budget)
        t3 = time.perf_counter()
        rays = int(np.count_nonzero(scene.normals[idx] @ _directions(n).T > 0))
        yield VertexBatch(idx, V, T, Vrows, Trows,
                          {"visibility_s": t1 - t0, "transport_s": t2 - t1,
                           "encode_s": t3 - t2, "rays": rays})


def _directions(n):
    from wavetensor.relight._envmap import cube_directions
    return cube_directions(n).reshape(-1, 3)


def precompute(scene, n, brdf, v_families=("haar",), t_families=("haar", "db3"),
               v_budget=None, t_budget=None, lights=None, lighting_only=None,
               keep_pixels=(), chunk=_CHUNK, progress=True, epsilon=None):
    """Visibility, transport, their truncated coefficients and the ground truth, in chunks.

    Parameters
    ----------
    scene : Scene
    n : int
        Cube-map face side.
    brdf : str or BRDF object
    v_families, t_families : sequences of str
        Bases in which V and T are encoded (each truncated to its budget per vertex); a
        name, or ``"name:interval"`` for the boundary-adapted basis (:func:`basis_spec`).
        The dictionaries of the result are keyed by :func:`basis_key`.
    v_budget, t_budget : int or None
    lights : dict name -> (6, n, n, C) array
        Environment maps whose ground truth is accumulated.
    lighting_only : dict key -> (6, n, n, C) array, optional
        Extra pixel-domain lightings L~ (e.g. truncated ones, from :func:`lighting_pixels`)
        whose exact sums ``sum_x V T L~`` (V and T not truncated) are accumulated under the
        same key.
    keep_pixels : sequence of int
        Resolution factors k whose pixel-domain factors are kept (0: full resolution,
        k: downsampled to n / 2**k, see ``downsample`` in ``wavetensor/relight/_pixel.py``).
    chunk : int or None
        At most this many vertices at a time; batches are further capped at
        ``BATCH_ELEMENTS`` numbers per working array (``batch_vertices``), which
        bounds the working memory whatever ``n`` (None: that cap alone).
    progress : bool
        tqdm progress bar on stderr.
    epsilon : float, optional
        Ray offset (see :func:`wavetensor.relight.visibility`).

    Returns
    -------
    Precomputed
        Truncated coefficient rows ``Vc``, ``Tc`` (dicts keyed by basis), the ground truth of
        every map in ``lights``, the lighting-only sums, kept pixel factors and timings.
    """
    from wavetensor.relight._pixel import downsample

    lights = dict(lights or {})
    N = 6 * n * n
    P = scene.n_vertices
    v_families = tuple(dict.fromkeys(basis_key(f) for f in v_families))
    t_families = tuple(dict.fromkeys(basis_key(f) for f in t_families))
    out = Precomputed(n=n, n_vertices=P, v_budget=v_budget, t_budget=t_budget)
    Lflat = {k: np.asarray(L, np.float64).reshape(N, -1) for k, L in lights.items()}
    out.truth = {k: np.zeros((P, L.shape[1])) for k, L in Lflat.items()}
    lo_pix = {key: np.asarray(Lp, np.float64).reshape(N, -1)
              for key, Lp in (lighting_only or {}).items()}
    out.lighting_only = {key: np.zeros((P, Lp.shape[1])) for key, Lp in lo_pix.items()}
    keep_pixels = tuple(sorted(set(int(k) for k in keep_pixels)))
    pix_parts = {k: ([], []) for k in keep_pixels}
    vparts = {f: [] for f in v_families}
    tparts = {f: [] for f in t_families}
    tim = dict(visibility_s=0.0, transport_s=0.0, encode_s=0.0, truth_s=0.0, pixel_frame_s=0.0)
    first = next(iter(Lflat), None)
    batch = batch_vertices(n) if chunk is None else min(int(chunk), batch_vertices(n))
    with _bar(progress, total=P, desc=f"precompute n={n}", unit="vtx") as bar:
        for b in encode_batches(scene, n, brdf, np.arange(P), v_families, t_families,
                                v_budget, t_budget, epsilon=epsilon, batch=batch):
            idx, V, T = b.idx, b.V, b.T
            t3 = time.perf_counter()
            for f in v_families:
                vparts[f].append(fixed_to_csr(*b.Vrows[f], N))
            for f in t_families:
                tparts[f].append(fixed_to_csr(*b.Trows[f], N))
            Vf = V.astype(np.float64)
            VT = (Vf * T).reshape(len(idx), N)
            for name, L in Lflat.items():
                if name == first:
                    ta = time.perf_counter()
                    out.truth[name][idx] = (Vf.reshape(len(idx), N) * T.reshape(len(idx), N)) @ L
                    tim["pixel_frame_s"] += time.perf_counter() - ta
                else:
                    out.truth[name][idx] = VT @ L
            for key, Lp in lo_pix.items():
                out.lighting_only[key][idx] = VT @ Lp
            for k in keep_pixels:
                if k == 0:
                    pix_parts[k][0].append(V)
                    pix_parts[k][1].append(T)
                else:
                    pix_parts[k][0].append(downsample(Vf, k, "density"))
                    pix_parts[k][1].append(downsample(T, k, "measure"))
            t4 = time.perf_counter()
            for key in ("visibility_s", "transport_s", "encode_s"):
                tim[key] += b.timing[key]
            tim["truth_s"] += t4 - t3
            bar.update(len(idx))
    stack = lambda parts: sp.csr_array(sp.vstack(parts, format="csr")) if parts else \
        sp.csr_array((0, N))  # noqa: E731
    out.Vc = {f: stack(p) for f, p in vparts.items()}
    out.Tc = {f: stack(p) for f, p in tparts.items()}
    out.pixels = {k: (np.concatenate(v), np.concatenate(t)) for k, (v, t) in pix_parts.items()}
    out.timing = tim
    return out


# ---------------------------------------------------------------------------------------------
# images
# ---------------------------------------------------------------------------------------------
def image_record(img, truth_img, mask, est=None, truth=None):
    """Metrics of one rendered image against the ground-truth image (``relative_l2``, PSNR and
    SSIM over the object's pixels; ``ssim_over`` says so, ``ssim_image`` is the whole-image
    SSIM) and, given per-vertex values, ``vertex_relative_l2``, the relative L2 over every
    vertex (``vertex_truth: "full"``).  One meaning per key in every command's JSON:
    ``relative_l2`` is always an image error, ``vertex_*`` always a vertex error."""
    from wavetensor.relight._metrics import image_metrics, relative_l2
    m = image_metrics(img, truth_img, mask=mask)
    rec = {"relative_l2": m["relative_l2"], "psnr": m["psnr"], "ssim": m["ssim"],
           "ssim_over": m["ssim_over"], "ssim_image": m["ssim_image"], "rmse": m["rmse"]}
    if est is not None:
        rec["vertex_relative_l2"] = relative_l2(est, truth)
        rec["vertex_truth"] = "full"
    return rec


def rotate_envmap(L, degrees):
    """The environment map turned by ``degrees`` about the +Y (up) axis (bilinear
    resampling): the lighting of the extra frames whose times are measured."""
    from wavetensor.relight._envmap import cube_directions, sample_cube
    if degrees == 0:
        return np.asarray(L, dtype=np.float64)
    n = L.shape[1]
    a = math.radians(degrees)
    R = np.array([[math.cos(a), 0.0, math.sin(a)], [0.0, 1.0, 0.0],
                  [-math.sin(a), 0.0, math.cos(a)]])
    d = cube_directions(n) @ R            # rows: R^T d, the source direction
    return sample_cube(L, d)


# ---------------------------------------------------------------------------------------------
# the D6 vs Haar investigation
# ---------------------------------------------------------------------------------------------
def _face_periodic_controls(n, budgets, families):
    """Lighting-only approximation errors of two synthetic smooth per-face signals: one
    periodic across each face's edges, one not (the control experiment for the periodized
    transform, see docs/relighting.md)."""
    t = (np.arange(n) + 0.5) / n
    u, v = np.meshgrid(t, t, indexing="ij")
    per = np.stack([2 + np.cos(2 * np.pi * (u + 0.1 * f)) * np.sin(2 * np.pi * v + f)
                    + 0.5 * np.sin(4 * np.pi * u) * np.cos(2 * np.pi * (u + v))
                    for f in range(6)])
    nonper = np.stack([2 + 3 * (u - 0.05 * f) ** 2 - u * v + 0.5 * np.sin(3 * v + f)
                       for f in range(6)])
    out = {}
    for name, X in (("face_periodic", per), ("not_periodic", nonper)):
        out[name] = {}
        for spec in families:
            fam, bd = basis_spec(spec)
            c = forward(X, fam, shape=(6, n, n), boundary=bd)
            out[name][basis_key(spec)] = {str(b): float(np.linalg.norm(
                inverse(truncate_global(c, b), fam, shape=(6, n, n), boundary=bd) - X)
                / np.linalg.norm(X)) for b in budgets}
    return out


def lighting_diagnosis(lights, n, budgets, families=("haar", "db3"), band=3):
    """How well each basis represents each lighting by itself: relative L2 of the truncated
    lighting, and the share of the squared error within ``band`` pixels of a face edge
    (against that band's share of the pixels); plus the synthetic periodic / non-periodic
    control."""
    edge = np.zeros((n, n), dtype=bool)
    edge[:band] = edge[-band:] = True
    edge[:, :band] = edge[:, -band:] = True
    res = {"edge_band_pixels": band, "edge_band_pixel_share": float(edge.mean()), "maps": {}}
    J = int(n).bit_length() - 1
    families = [basis_key(f) for f in families]
    variants = [(f, f, None) for f in families] + \
        [(f"{f}_levels{J - 2}", f, J - 2) for f in families
         if f != "haar" and ":" not in f and J > 2]
    for name, L in lights.items():
        res["maps"][name] = {}
        for key, fam, lev in variants:
            rec = {}
            for b in budgets:
                err = lighting_pixels(L, fam, b, n, levels=lev) - L
                e2 = (err ** 2).sum(axis=-1)
                rec[str(b)] = {"lighting_relative_l2": float(np.linalg.norm(err)
                                                             / np.linalg.norm(L)),
                               "edge_band_error_share": float(e2[:, edge].sum() / e2.sum())}
            res["maps"][name][key] = rec
    res["synthetic_controls"] = _face_periodic_controls(n, budgets, families)
    return res


# ---------------------------------------------------------------------------------------------
# the speed-versus-accuracy chart
# ---------------------------------------------------------------------------------------------
def pareto_front(x, y):
    """Indices of the points not dominated in (x, y), both to be minimised, sorted by x."""
    x = np.asarray(x, dtype=np.float64)
    y = np.asarray(y, dtype=np.float64)
    order = np.lexsort((y, x))
    front, best = [], math.inf
    for i in order:
        if y[i] < best:
            front.append(int(i))
            best = y[i]
    return front


_STYLE = {
    "pixel": ("#444444", "s"), "haar": ("#d62728", "o"), "d6": ("#1f77b4", "^"),
    "d6_basis": ("#17becf", "v"), "d6_interval": ("#e377c2", "*"), "mixed": ("#2ca02c", "D"),
    "mixed2": ("#9467bd", "P"),
    # the baselines of issue 22 (benchmarks/bench_baselines.py)
    "d6_split": ("#e377c2", "*"), "double_haar": ("#ff7f0e", "o"), "double_d6": ("#8c564b", "^"),
    "double_d6i": ("#bcbd22", "*"), "sh": ("#2ca02c", "D"), "pixel_stored": ("#999999", "s"),
    "sh_triple": ("#17becf", "P"),
}


def crop_box(mask, margin=0.04):
    """(r0, r1, c0, c1) of the mask's bounding box grown by ``margin`` of the image size."""
    rows = np.flatnonzero(mask.any(axis=1))
    cols = np.flatnonzero(mask.any(axis=0))
    H, W = mask.shape
    if rows.size == 0:
        return 0, H, 0, W
    m = int(round(margin * max(H, W)))
    return (max(0, rows[0] - m), min(H, rows[-1] + 1 + m),
            max(0, cols[0] - m), min(W, cols[-1] + 1 + m))


def speed_accuracy_chart(records, path, title=None, floor=None):
    """Error against time per relit frame and against numbers stored per vertex.

    Parameters
    ----------
    records : list of dict
        Each with ``map``, ``group`` (a key of the colour table: ``"pixel"``, ``"haar"``,
        ``"d6"``, ``"d6_basis"``, ``"mixed"``, ...), ``label`` (legend text of the group),
        ``point`` (text next to the marker, e.g. the budget), ``relative_l2``,
        ``time_per_frame_s`` and ``stored_per_vertex``.
    path : str or path-like
    floor : float, optional
        Errors below it (the exact ground truth) are drawn on the floor line, marked "exact"
        (default: a quarter of the smallest nonzero error).

    Returns
    -------
    list of dict
        The Pareto-optimal records of every panel: ``{"map", "axis", "points": [...]}``.
    """
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    maps = list(dict.fromkeys(r["map"] for r in records))
    if floor is None:
        nz = [r["relative_l2"] for r in records if r["relative_l2"] > 1e-9]
        floor = 10 ** math.floor(math.log10(min(nz) / 4.0)) if nz else 1e-6
    axes_spec = (("time_per_frame_s", "time per relit frame (s)"),
                 ("stored_per_vertex", "numbers stored per vertex"))
    fig = Figure(figsize=(11.5, 4.3 * len(maps)), dpi=130)
    FigureCanvasAgg(fig)
    axes = fig.subplots(len(maps), 2, squeeze=False)
    fronts = []
    for r, mp in enumerate(maps):
        recs = [x for x in records if x["map"] == mp]
        for c, (key, xlabel) in enumerate(axes_spec):
            ax = axes[r, c]
            xs = np.array([x[key] for x in recs], dtype=float)
            ys = np.array([max(x["relative_l2"], floor) for x in recs])
            groups = list(dict.fromkeys(x["group"] for x in recs))
            for g in groups:
                sel = [i for i, x in enumerate(recs) if x["group"] == g]
                col, mk = _STYLE.get(g, ("#8c564b", "x"))
                order = sorted(sel, key=lambda i: xs[i])
                ax.plot(xs[order], ys[order], color=col, marker=mk, linestyle="-",
                        linewidth=0.8, markersize=6, label=recs[sel[0]]["label"], alpha=0.9)
                for i in sel:
                    if sum(1 for j in sel if xs[j] == xs[i]) > 1 and c == 1:
                        continue              # same storage: the labels would overlap
                    ax.annotate(str(recs[i].get("point", "")), (xs[i], ys[i]), fontsize=6.5,
                                xytext=(3, 3), textcoords="offset points", color=col)
            front = pareto_front(xs, ys)
            ax.step(xs[front], ys[front], where="post", color="orange", linewidth=2.4,
                    alpha=0.45, zorder=0, label="Pareto front")
            ax.scatter(xs[front], ys[front], s=130, facecolors="none", edgecolors="orange",
                       linewidths=1.6, zorder=3)
            ax.set_xscale("log")
            ax.set_yscale("log")
            ax.axhline(floor, color="gray", linewidth=0.6, linestyle=":")
            ax.text(ax.get_xlim()[0], floor, " exact (error 0)", fontsize=7, va="bottom",
                    color="gray")
            ax.set_xlabel(xlabel)
            ax.set_ylabel("relative L2 image error")
            ax.set_title(f"{mp} map: error vs {xlabel.split(' (')[0]}", fontsize=10)
            ax.grid(True, which="both", alpha=0.25)
            fronts.append({"map": mp, "axis": key,
                           "points": [{k: recs[i][k] for k in ("group", "label", "point",
                                                               "relative_l2", key)}
                                      for i in front]})
    handles, labels = {}, []
    for ax in axes.ravel():
        for h, lab in zip(*ax.get_legend_handles_labels()):
            if lab not in handles:
                handles[lab] = h
                labels.append(lab)
    fig.legend([handles[k] for k in labels], labels, loc="lower center", fontsize=8,
               ncol=min(len(labels), 3), frameon=False)
    if title:
        fig.suptitle(title, fontsize=11)
    legend_h = 0.28 * math.ceil(len(labels) / 3) + 0.1          # inches
    fig.tight_layout(rect=(0, legend_h / fig.get_figheight(), 1, 1))
    save_figure(fig, path)
    return fronts


# ---------------------------------------------------------------------------------------------
# evaluating one configuration
# ---------------------------------------------------------------------------------------------
def evaluate_wavelet(rl, rotations, l_budget, method, frames, imager, truth_img, truth):
    """Relight ``frames`` frames (the first with the unrotated lighting, whose image is
    measured); returns (record, image, per-vertex result).  The first use of a relighter with
    a route is preceded by one untimed warm-up frame (tensor lookup, closed-form structure,
    sparse basis matrices, first-touch allocations)."""
    import statistics

    warm = rl.__dict__.setdefault("_warm_routes", set())
    if method not in warm:
        rl.relight(rotations[-1], l_budget, method=method)
        warm.add(method)
    times, B0, tim0 = [], None, None
    for k in range(frames):
        B = rl.relight(rotations[k % len(rotations)], l_budget, method=method)
        times.append(rl.last_timing["total_s"])
        if k == 0:
            B0, tim0 = B, dict(rl.last_timing)
    img = imager(B0)
    rec = image_record(img, truth_img, imager.mask, B0, truth)
    rec.update(time_per_frame_s=statistics.median(times), times_s=times,
               transform_s=tim0["transform_s"], contract_s=tim0["contract_s"],
               bilinear_s=tim0["bilinear_s"], nnz_M=tim0["nnz_M"],
               scanned_per_vertex=tim0["scanned_per_vertex"],
               stored_per_vertex=rl.stored_per_vertex, families=list(rl.families),
               boundary=rl.boundary, route=method, l_budget=l_budget)
    return rec, img, B0


def evaluate_pixel(V, T, k, rotations, frames, imager, truth_img, truth):
    """The pixel-domain sum on factors at n / 2**k (k = 0: the ground truth itself)."""
    import statistics

    from wavetensor.relight._pixel import downsample, ground_truth

    def frame(L):
        Lk = L if k == 0 else downsample(L, k, "density", channels_last=True)
        return ground_truth(V, T, Lk)

    times, B0 = [], None
    for f in range(frames):
        t0 = time.perf_counter()
        B = frame(rotations[f % len(rotations)])
        times.append(time.perf_counter() - t0)
        if f == 0:
            B0 = B
    img = imager(B0)
    rec = image_record(img, truth_img, imager.mask, B0, truth)
    m = V.shape[-1]
    rec.update(time_per_frame_s=statistics.median(times), times_s=times,
               stored_per_vertex=2 * 6 * m * m, resolution=m, route="pixel")
    return rec, img, B0
