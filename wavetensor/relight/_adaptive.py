"""Scene-adaptive modelling: the cheapest relighting model that meets an error target.

Given a scene, a lighting and a target relative L2 error on the relit vertex radiance, choose
the cube-map resolution n, the decomposition levels, the basis per factor (V, T, L) and the
coefficient budget per factor, so that the measured error meets the target at the least time
per frame (then memory).

How it stays cheap:

* The search runs on a fixed random sample of vertices against the pixel-domain ground truth at
  the reference resolution.  Discrete binding coefficients make the wavelet triple product
  *exactly* the pixel sum of the truncated signals reconstructed in the pixel domain, so each
  candidate's error is measured with a few batched transforms and no tensor at all.
* Budgets are found by a descent over powers of two, spending the error target in stages: the
  lighting may use 60 % of it, then transport up to 80 %, then visibility the rest.
* Only candidates that no other candidate of the same kind beats on every cost coordinate
  (resolution, stored numbers, lighting budget, filter lengths) are timed, on the sample, with
  lazy binding tensors that compute only the branches the retained lighting coefficients
  touch; the per-vertex part of the time is scaled to the whole scene.

Three kinds of candidate (issue #11: "model no more than the scene needs"):

* ``"periodic"``: periodized wavelets (docs/design.md §2.1), relit through the binding tensor;
* ``"interval"``: boundary-adapted wavelets on each face, relit by the factored contraction
  (the same numbers as their binding tensor, faster);
* ``"pixel"``: no wavelets at all, the pixel-domain sum Σ_x V T L at n, n/2 and n/4 (V, T and L
  block-averaged from the reference): it is exact at n, and it may well be the cheapest
  model that meets a loose target.

and the fixed-view baselines of issue 22 (``baselines=``, :mod:`wavetensor.relight.baselines`):
``"double"`` (V·T per vertex in Haar or D6, Ng et al. 2003), ``"sh"`` (spherical harmonics,
Sloan et al. 2002) and ``"pixel_stored"`` (the pixel domain with V·T stored once).

The reference (the pixel sum at ``reference_n``) is itself a quadrature; its own error is
measured against 2 × ``reference_n`` on the sample, and a target the reference cannot resolve
(below :data:`RESOLVE_FACTOR` times that error) is refused with :class:`ReferenceTooCoarse`
(:func:`adapt` then doubles the reference resolution once).
"""
from __future__ import annotations

import math
import time
from dataclasses import asdict, dataclass, field

import numpy as np

from wavetensor._families import canonical
from wavetensor._transforms import forward, inverse
from wavetensor._validation import log2_exact
from wavetensor.relight._inputs import route_for
from wavetensor.relight._metrics import doubling_budgets, relative_error
from wavetensor.relight._pixel import downsample, ground_truth
from wavetensor.relight._relighter import WaveletRelighter, truncate_global, truncate_rows
from wavetensor.relight.baselines._search import (
    BASELINE_KINDS,
    baseline_candidates,
    chunk_rows,
    evaluate_baseline,
)
from wavetensor.relight.baselines._search import describe as _describe_baseline

__all__ = ["Model", "AdaptiveResult", "choose_model", "DEFAULT_FAMILY_SETS", "KINDS",
           "RESOLVE_FACTOR", "ReferenceTooCoarse"]

#: Kinds of model the search considers.
KINDS = ("periodic", "interval", "pixel")
#: A target is resolvable when the reference's own error is at most target / RESOLVE_FACTOR.
RESOLVE_FACTOR = 3.0
#: Vertices (of the search sample) on which the reference's own error is measured.
REFERENCE_SAMPLE = 192
#: Pixel-domain candidates at the largest resolution n and at n / 2**s for these s.
PIXEL_STEPS = (0, 1, 2)


class ReferenceTooCoarse(ValueError):
    """The reference's own error is too large to judge the requested target."""

    def __init__(self, message, reference):
        super().__init__(message)
        self.reference = reference

#: Basis mixes (V, T, L) the search considers: Haar visibility with smooth or Haar T and L.
DEFAULT_FAMILY_SETS = (("haar", "haar", "haar"), ("haar", "db2", "db2"), ("haar", "db3", "db3"),
                       ("haar", "db3", "coif1"))


@dataclass
class Model:
    """One relighting model and what it was measured to cost."""

    n: int
    levels: int
    families: tuple
    v_budget: int
    t_budget: int
    l_budget: int
    boundary: str = "periodic"
    kind: str = ""
    sample_error: float = math.nan
    error: float = math.nan
    time_per_frame_s: float = math.nan
    search_time_per_frame_s: float = math.nan   # the search's estimate (sample, scaled)
    stored_per_vertex: float = math.nan
    memory_bytes: float = math.nan
    branches_computed: int | None = None
    branches_registered: int | None = None
    notes: list = field(default_factory=list)

    def __post_init__(self):
        if not self.kind:
            self.kind = self.boundary

    def describe(self):
        if self.kind in BASELINE_KINDS:
            return _describe_baseline(self)
        if self.kind == "pixel":
            return f"pixel domain, n={self.n} (no wavelets: Σ_x V T L on 6x{self.n}x{self.n})"
        return (f"n={self.n} levels={self.levels} bases(V,T,L)={'/'.join(self.families)} "
                f"({self.boundary}) budgets(V,T,L)=({self.v_budget},{self.t_budget},"
                f"{self.l_budget})")

    @property
    def route(self):
        """How this model relights: ``pixel``, or the contraction route."""
        if self.kind in ("pixel",) + BASELINE_KINDS:
            return self.kind
        return "tensor" if self.boundary == "periodic" else route_for(self.families, "auto",
                                                                       self.boundary)

    def to_json(self):
        """A strict-JSON dict: quantities never measured (NaN) become None."""
        out = asdict(self)
        out["families"] = list(self.families)
        out["route"] = self.route
        for key, value in out.items():
            if isinstance(value, float) and not math.isfinite(value):
                out[key] = None
        return out


@dataclass
class AdaptiveResult:
    target_error: float
    chosen: Model | None
    candidates: list
    reference_n: int
    sample_size: int
    search_s: float
    reference: dict | None = None

    def to_json(self):
        kinds = {k: sum(c.kind == k for c in self.candidates) for k in KINDS + BASELINE_KINDS}
        return {"target_error": self.target_error, "reference_n": self.reference_n,
                "reference": self.reference, "sample_size": self.sample_size,
                "search_s": self.search_s, "candidates_by_kind": kinds,
                "chosen": self.chosen.to_json() if self.chosen else None,
                "candidates": [c.to_json() for c in self.candidates]}


class _Evaluator:
    """Errors of truncated models on the sample, measured in the pixel domain."""

    def __init__(self, V, T, L, families, shape, levels, reference, boundary="periodic"):
        self.shape, self.levels, self.families = shape, levels, families
        self.boundary = boundary
        kw = {"shape": shape, "levels": levels, "boundary": boundary}
        self.N = int(np.prod(shape))
        self.Vc = forward(V, families[0], **kw)
        self.Tc = forward(T, families[1], **kw)
        self.Lc = forward(np.moveaxis(L, -1, 0), families[2], **kw).T
        self.reference = reference
        self._cache = {}

    def _inverse(self, coeffs, family):
        return inverse(coeffs, family, shape=self.shape, levels=self.levels,
                       boundary=self.boundary)

    def _rows(self, coeffs, family, budget):
        kept = truncate_rows(coeffs, budget).toarray() if budget < self.N else coeffs
        return self._inverse(kept, family)

    def error(self, bv, bt, bl):
        key = (bv, bt, bl)
        if key not in self._cache:
            V = self._rows(self.Vc, self.families[0], bv)
            T = self._rows(self.Tc, self.families[1], bt)
            Lk = truncate_global(self.Lc, bl) if bl < self.N else self.Lc
            L = np.moveaxis(self._inverse(Lk.T, self.families[2]), 0, -1)
            self._cache[key] = relative_error(ground_truth(V, T, L), self.reference)
        return self._cache[key]

    def smallest(self, target, fixed, which):
        """Smallest power-of-two budget for factor `which` with error <= target."""
        best = None
        for b in reversed(doubling_budgets(self.N)):
            trial = list(fixed)
            trial[which] = b
            if self.error(*trial) <= target:
                best = b
            else:
                break
        return best


def _down(x, k, kind, channels_last=False):
    return downsample(x, k, kind, channels_last=channels_last) if k else x


def choose_model(scene, envmap, target_error, brdf="lambert", reference_n=32, resolutions=None,
                 family_sets=DEFAULT_FAMILY_SETS, level_options=(0, 2), sample=768, seed=0,
                 progress=True, boundaries=("periodic", "interval"), pixel_steps=PIXEL_STEPS,
                 check_reference=True, baselines=BASELINE_KINDS):
    """Search resolutions, levels, bases and budgets for the cheapest model meeting a target.

    Parameters
    ----------
    scene : wavetensor.relight._scene.Scene
    envmap : callable or str
        ``envmap(n) -> (6, n, n, 3)`` radiance cube map, or a name for
        :func:`wavetensor.relight._envmap.load_envmap` (``"sky"``, ``"sun"``, a file).
    target_error : float
        Target relative L2 error of the relit vertex radiance against the pixel-domain
        ground truth at ``reference_n``.
    resolutions : sequence of int, optional
        Cube-map sides to try (default: 8, 16, ..., reference_n).
    level_options : sequence of int
        Levels below full depth to try (0 = full decomposition).
    sample : int
        Vertices in the search sample.
    boundaries : sequence of str
        Wavelet kinds: ``"periodic"`` and/or ``"interval"`` (all-Haar mixes are searched
        once: Haar is the same basis either way).
    pixel_steps : sequence of int
        Pixel-domain candidates at ``max(resolutions) >> s`` (no wavelets); ``()`` for none.
    check_reference : bool
        Measure the reference's own error against 2 × ``reference_n`` on the sample and
        refuse (:class:`ReferenceTooCoarse`) a target below ``RESOLVE_FACTOR`` times it.
    baselines : sequence of str
        Fixed-view baseline kinds also considered (``"double"``, ``"sh"``,
        ``"pixel_stored"``; ``()`` for none), measured and timed on the sample by
        :func:`wavetensor.relight.baselines._search.baseline_candidates`.

    Returns
    -------
    AdaptiveResult
        ``chosen`` is None when no candidate meets the target (then raise the resolution);
        ``reference`` holds the reference's own error.
    """
    from tqdm.auto import tqdm

    from wavetensor.relight._brdf import transport
    from wavetensor.relight._envmap import load_envmap
    from wavetensor.relight._visibility import visibility

    if not (isinstance(target_error, (int, float)) and 0 < target_error < 1):
        raise ValueError(f"target_error = {target_error!r} must be a relative error in (0, 1)")
    Jref = log2_exact(reference_n, "reference_n")
    resolutions = sorted(resolutions or [1 << j for j in range(3, Jref + 1)])
    for n in resolutions:
        if log2_exact(n, "resolution") > Jref:
            raise ValueError(f"resolution {n} exceeds reference_n = {reference_n}")
    for b in boundaries:
        if b not in ("periodic", "interval"):
            raise ValueError(f"boundaries: {b!r} is neither 'periodic' nor 'interval'")
    light = envmap if callable(envmap) else (lambda n: load_envmap(envmap, n))
    t0 = time.perf_counter()
    rng = np.random.default_rng(seed)
    P = scene.n_vertices
    idx = np.sort(rng.choice(P, size=min(sample, P), replace=False))
    view = scene.view_directions()
    V_ref = visibility(scene, reference_n, vertices=idx, progress=False).astype(np.float64)
    T_ref = transport(brdf, scene.normals, view, reference_n, vertices=idx)
    L_ref = np.asarray(light(reference_n), dtype=np.float64)
    B_ref = ground_truth(V_ref, T_ref, L_ref)
    reference = {"n": reference_n, "sample": int(idx.size), "against_n": None,
                 "vertex_relative_l2": None, "vertex_truth": "sampled"}
    if check_reference:
        m = 2 * reference_n
        sub = np.sort(rng.choice(idx.size, size=min(REFERENCE_SAMPLE, idx.size), replace=False))
        V2 = visibility(scene, m, vertices=idx[sub], progress=False).astype(np.float64)
        B2 = ground_truth(V2, transport(brdf, scene.normals, view, m, vertices=idx[sub]),
                          np.asarray(light(m), dtype=np.float64))
        del V2
        ref_err = relative_error(B_ref[sub], B2)
        reference.update(against_n=m, vertex_relative_l2=ref_err, reference_sample=int(sub.size),
                         resolvable_target=RESOLVE_FACTOR * ref_err)
        if target_error < RESOLVE_FACTOR * ref_err:
            raise ReferenceTooCoarse(
                f"target_error {target_error:g} is below what the reference can resolve: the "
                f"ground truth at n = {reference_n} is itself off by {ref_err:.3g} (against "
                f"n = {m} on {sub.size} vertices); give a target of at least "
                f"{RESOLVE_FACTOR * ref_err:.3g} or a larger n", reference)
    candidates = []
    jobs = [(n, lv, fams, b) for n in resolutions for lv in level_options
            for fams in family_sets for b in boundaries]
    seen = set()
    for n, drop_levels, fams, bnd in tqdm(jobs, desc="model search", disable=not progress,
                                          leave=False):
        fams = tuple(canonical(f) for f in fams)
        if fams == ("haar",) * 3:
            bnd = "periodic"                      # the same basis on the interval
        J = n.bit_length() - 1
        levels = J - drop_levels
        if levels < 1 or (n, levels, fams, bnd) in seen:
            continue
        seen.add((n, levels, fams, bnd))
        k = Jref - J
        V = _down(V_ref, k, "density")
        T = _down(T_ref, k, "measure")
        L = _down(L_ref, k, "density", channels_last=True)
        ev = _Evaluator(V, T, L, fams, (6, n, n), levels, B_ref, boundary=bnd)
        N = ev.N
        if ev.error(N, N, N) > target_error:
            continue                              # resolution alone misses the target
        bl = ev.smallest(0.6 * target_error, (N, N, N), 2)
        bt = ev.smallest(0.8 * target_error, (N, N, bl), 1) if bl else None
        bv = ev.smallest(target_error, (N, bt, bl), 0) if bt else None
        if bv is None:
            continue
        candidates.append(Model(n, levels, fams, bv, bt, bl, boundary=bnd,
                                sample_error=ev.error(bv, bt, bl)))
    top = max(resolutions)
    for s in sorted(set(pixel_steps)):
        n = top >> s
        if n < 2:
            continue
        m = _pixel_model(n, V_ref, T_ref, L_ref, B_ref, Jref, P, len(idx))
        if m.sample_error <= target_error:
            candidates.append(m)
    candidates += baseline_candidates(Model, V_ref, T_ref, L_ref, B_ref, Jref, resolutions,
                                      pixel_steps, target_error, P, tuple(baselines))
    for m in _undominated([c for c in candidates if c.kind in ("periodic", "interval")]):
        _time_on_sample(m, scene, idx, V_ref, T_ref, L_ref, Jref, P)
    feasible = [m for m in candidates
                if m.sample_error <= target_error and math.isfinite(m.time_per_frame_s)]
    chosen = min(feasible, key=lambda m: (m.search_time_per_frame_s, m.memory_bytes)) \
        if feasible else None
    return AdaptiveResult(target_error, chosen, candidates, reference_n, len(idx),
                          time.perf_counter() - t0, reference)


def _pixel_bytes(P, n):
    """Per-vertex V (one byte) and T (float64) on 6 n² directions, plus the lighting."""
    return float(P * 6 * n * n * (1 + 8) + 6 * n * n * 3 * 8)


def _pixel_model(n, V_ref, T_ref, L_ref, B_ref, Jref, P, sample, frames=3):
    """The pixel-domain model at face size n: error and (scaled) time on the sample."""
    k = Jref - (n.bit_length() - 1)
    V = _down(V_ref, k, "density")
    T = _down(T_ref, k, "measure")
    L = _down(L_ref, k, "density", channels_last=True)
    N = 6 * n * n
    m = Model(n, 0, (), N, N, N, boundary="none", kind="pixel")
    times = []
    B = None
    for _ in range(frames):
        t = time.perf_counter()
        B = ground_truth(V, T, L)
        times.append(time.perf_counter() - t)
    m.sample_error = relative_error(B, B_ref)
    m.time_per_frame_s = float(np.median(times)) * P / max(1, sample)
    m.search_time_per_frame_s = m.time_per_frame_s
    m.stored_per_vertex = float(2 * N)
    m.memory_bytes = _pixel_bytes(P, n)
    m.notes.append("time scaled from the sample to the whole scene")
    return m


def _cost_key(m):
    """What makes a model slower, each monotone: resolution, stored numbers, lighting
    budget, and the filter length of each basis (longer filters give denser tensors)."""
    from wavetensor._families import get_family
    return (m.n, m.v_budget + m.t_budget, m.l_budget,
            *(get_family(f).filter_length for f in m.families))


def _undominated(candidates):
    """Candidates that no other candidate of the same kind beats or ties on every cost
    coordinate.

    A dominated model cannot be faster than the one dominating it (same kind, same route),
    so only the rest are timed (timing is the expensive part of the search); dominated ones
    are noted.  Periodic and interval models relight by different routes, so they are
    never compared this way: both are timed.
    """
    keys = [_cost_key(m) for m in candidates]
    kinds = [m.kind for m in candidates]
    keep = []
    for i, (m, k) in enumerate(zip(candidates, keys)):
        dominated = any(j != i and kinds[j] == kinds[i]
                        and all(a <= b for a, b in zip(keys[j], k)) and
                        (keys[j] != k or j < i) for j in range(len(candidates)))
        if dominated:
            m.notes.append("not timed: another candidate is no costlier in every respect")
        else:
            keep.append(m)
    return keep


def _time_on_sample(model, scene, idx, V_ref, T_ref, L_ref, Jref, P, frames=2):
    """Time per frame on the sample (contraction + per-vertex part scaled to P vertices)."""
    n = model.n
    k = Jref - (n.bit_length() - 1)
    V = _down(V_ref, k, "density")
    T = _down(T_ref, k, "measure")
    L = _down(L_ref, k, "density", channels_last=True)
    tensor = _lazy_tensor(model)
    rl = WaveletRelighter(V, T, model.families, v_budget=model.v_budget, t_budget=model.t_budget,
                          levels=model.levels, tensor=tensor, boundary=model.boundary)
    contract, bilinear = [], []
    route = model.route
    rl.relight(L, l_budget=model.l_budget, method=route)   # warm-up: the touched branches
    for _ in range(frames):
        rl.relight(L, l_budget=model.l_budget, method=route)
        contract.append(rl.last_timing["contract_s"])
        bilinear.append(rl.last_timing["bilinear_s"])
    scale = P / max(1, len(idx))
    model.time_per_frame_s = float(np.median(contract) + np.median(bilinear) * scale)
    model.search_time_per_frame_s = model.time_per_frame_s
    model.stored_per_vertex = float(rl.stored_per_vertex)
    _memory(model, P, tensor)


def _lazy_tensor(model):
    """The lazy binding tensor a tensor-route model uses (None for the factored route)."""
    import wavetensor as wt

    if model.route != "tensor":
        return None
    return wt.binding_tensor(model.families, (6, model.n, model.n), levels=model.levels,
                             lazy=True, boundary=model.boundary)


def _memory(model, P, tensor):
    """V and T per vertex as (index int32 + value float64), the lighting, computed branches."""
    entries = tensor.stats["entries"] if tensor is not None else 0
    model.memory_bytes = float(P * model.stored_per_vertex * 12 + model.l_budget * 3 * 12
                               + entries * (4 * 3 + 8))
    if tensor is not None:
        st = tensor.stats
        model.branches_computed = st["branches"]
        model.branches_registered = st["branches_registered"]


def precompute_models(models, scene, envmap, brdf="lambert", reference_n=32, chunk=1024,
                      progress=True):
    """Visibility and transport ray-cast once at ``reference_n`` for every vertex, then, per
    model, block-averaged to its resolution (as in the search), encoded and truncated.

    Returns (ground truth (P, 3) at ``reference_n``, {id(model): (Vc, Tc)}).  Precomputing
    at the reference resolution and downsampling supersamples V and T, and it is exactly what
    the search measured, so the verified error is the deployed model's error.  A pixel-domain
    model gets (B, seconds) instead: its relit radiance, computed chunk by chunk (its V and T
    rows are never all held), and the time that took.
    """
    import scipy.sparse as sp
    from tqdm.auto import tqdm

    from wavetensor.relight._brdf import transport
    from wavetensor.relight._envmap import load_envmap
    from wavetensor.relight._visibility import visibility

    light = envmap if callable(envmap) else (lambda n: load_envmap(envmap, n))
    Jref = log2_exact(reference_n, "reference_n")
    L_ref = np.asarray(light(reference_n), dtype=np.float64)
    view = scene.view_directions()
    truth, parts = [], {id(m): ([], []) for m in models}
    for s in tqdm(range(0, scene.n_vertices, chunk), desc="precompute", disable=not progress,
                  leave=False):
        idx = np.arange(s, min(scene.n_vertices, s + chunk))
        V = visibility(scene, reference_n, vertices=idx, progress=False).astype(np.float64)
        T = transport(brdf, scene.normals, view, reference_n, vertices=idx)
        truth.append(ground_truth(V, T, L_ref))
        for m in models:
            k = Jref - (m.n.bit_length() - 1)
            if m.kind in BASELINE_KINDS:
                parts[id(m)][0].append(chunk_rows(m, V * T, k))
                continue
            Vn = _down(V, k, "density")
            Tn = _down(T, k, "measure")
            if m.kind == "pixel":
                Ln = _down(L_ref, k, "density", channels_last=True)
                t = time.perf_counter()
                parts[id(m)][0].append(ground_truth(Vn, Tn, Ln))
                parts[id(m)][1].append(time.perf_counter() - t)
                continue
            grid = (6, m.n, m.n)
            kw = {"shape": grid, "levels": m.levels, "boundary": m.boundary}
            vc = forward(Vn, m.families[0], **kw)
            tc = forward(Tn, m.families[1], **kw)
            parts[id(m)][0].append(truncate_rows(vc, m.v_budget))
            parts[id(m)][1].append(truncate_rows(tc, m.t_budget))
    coeffs = {}
    for m in models:
        v, t = parts[id(m)]
        if m.kind in BASELINE_KINDS:
            data = [d for d, _ in v]
            coeffs[id(m)] = (sp.csr_array(sp.vstack(data, format="csr")) if sp.issparse(data[0])
                             else np.concatenate(data), v[0][1])
        elif m.kind == "pixel":
            coeffs[id(m)] = (np.concatenate(v), float(sum(t)))
        else:
            coeffs[id(m)] = (sp.csr_array(sp.vstack(v, format="csr")),
                             sp.csr_array(sp.vstack(t, format="csr")))
    return np.concatenate(truth), coeffs


def evaluate_model(model, scene, envmap, brdf="lambert", reference_n=32, frames=3,
                   progress=True, reference=None, coefficients=None):
    """Build ``model`` on the whole scene, relight, and measure its error and time per frame.

    ``reference`` and ``coefficients`` (from :func:`precompute_models`) are computed when not
    given.  Returns (model, ground_truth, estimate); the model's fields are filled in.
    """
    from wavetensor.relight._envmap import load_envmap

    light = envmap if callable(envmap) else (lambda n: load_envmap(envmap, n))
    if reference is None or coefficients is None:
        reference, coeffs = precompute_models([model], scene, light, brdf=brdf,
                                              reference_n=reference_n, progress=progress)
        coefficients = coeffs[id(model)]
    if model.kind in BASELINE_KINDS:
        k = log2_exact(reference_n, "reference_n") - (model.n.bit_length() - 1)
        return evaluate_baseline(model, coefficients, reference,
                                 np.asarray(light(reference_n), dtype=np.float64), k, frames)
    if model.kind == "pixel":
        est, seconds = coefficients
        model.error = relative_error(est, reference)
        model.time_per_frame_s = seconds
        model.stored_per_vertex = float(2 * 6 * model.n ** 2)
        model.memory_bytes = _pixel_bytes(len(est), model.n)
        model.notes.append("verified on every vertex; time of that pass (chunked)")
        return model, reference, est
    Vc, Tc = coefficients
    tensor = _lazy_tensor(model)
    rl = WaveletRelighter.from_coefficients(Vc, Tc, (6, model.n, model.n), model.families,
                                            model.v_budget, model.t_budget, levels=model.levels,
                                            tensor=tensor, boundary=model.boundary)
    k = log2_exact(reference_n, "reference_n") - (model.n.bit_length() - 1)
    L_ref = np.asarray(light(reference_n), dtype=np.float64)
    L = _down(L_ref, k, "density", channels_last=True)
    times, est = [], None
    route = model.route
    rl.relight(L, l_budget=model.l_budget, method=route)   # warm-up: the touched branches
    for _ in range(frames):
        est = rl.relight(L, l_budget=model.l_budget, method=route)
        times.append(rl.last_timing["total_s"])
    model.error = relative_error(est, reference)
    model.time_per_frame_s = float(np.median(times))
    model.stored_per_vertex = float(rl.stored_per_vertex)
    _memory(model, rl.n_vertices, tensor)
    return model, reference, est


def adapt(scene, envmap, target_error, brdf="lambert", reference_n=32, rounds=3, progress=True,
          fixed=None, max_reference_n=None, **search):
    """Choose a model (:func:`choose_model`), verify it on the whole scene, and tighten.

    The search measures errors on a vertex sample; if the chosen model misses the target on
    the whole scene, the search is repeated with a target scaled by the observed overshoot
    (at most ``rounds`` times).  ``fixed`` (a :class:`Model`) is evaluated on the same
    precomputation for comparison.  Returns (model, result, reference ground truth, fixed);
    ``model.error`` is the whole-scene error against the ground truth at
    ``result.reference_n`` (whose own error is ``result.reference``), which meets
    ``target_error`` unless no candidate could.

    If the reference cannot resolve the target (:class:`ReferenceTooCoarse`), the reference
    resolution is doubled, up to ``max_reference_n`` (default: 2 × ``reference_n``; the
    candidates stay at the original resolutions), and the error raised again if that is
    not enough.
    """
    goal = target_error
    reference = None
    result = model = None
    limit = max_reference_n or 2 * reference_n
    if "resolutions" not in search or search["resolutions"] is None:
        top = log2_exact(reference_n, "reference_n")
        search["resolutions"] = [1 << j for j in range(3, top + 1)]
    while True:
        try:
            result = choose_model(scene, envmap, goal, brdf=brdf, reference_n=reference_n,
                                  progress=progress, **search)
            break
        except ReferenceTooCoarse:
            if 2 * reference_n > limit:
                raise
            reference_n *= 2
    checked = result.reference
    for r in range(rounds):
        if r:
            result = choose_model(scene, envmap, goal, brdf=brdf, reference_n=reference_n,
                                  progress=progress, check_reference=False, **search)
            result.reference = checked
        if result.chosen is None:
            break
        todo = [result.chosen] + ([fixed] if fixed is not None and reference is None else [])
        reference, coeffs = precompute_models(todo, scene, envmap, brdf=brdf,
                                              reference_n=reference_n, progress=progress)
        if fixed is not None and id(fixed) in coeffs:
            evaluate_model(fixed, scene, envmap, brdf=brdf, reference_n=reference_n,
                           progress=progress, reference=reference, coefficients=coeffs[id(fixed)])
        model, _, _ = evaluate_model(result.chosen, scene, envmap, brdf=brdf,
                                     reference_n=reference_n, progress=progress,
                                     reference=reference, coefficients=coeffs[id(result.chosen)])
        if model.error <= target_error:
            break
        model.notes.append(f"missed {target_error:g} on the whole scene ({model.error:.4g}); "
                           f"searching again")
        # below the chosen model's own sample error, so that the next search cannot pick it
        # again (its sample error may be far below the goal that chose it)
        goal = min(goal, model.sample_error) * 0.9 * target_error / model.error
    return model, result, reference, fixed


__all__ += ["evaluate_model", "adapt", "precompute_models"]
