"""The baselines as candidates of the model search (``wavetensor relight --target-error``).

Three kinds beside the search's own (:mod:`wavetensor.relight._adaptive`), all fixed-view:

* ``"double"``: V·T per vertex in Haar, D6 periodized or D6 on the interval (full levels),
  the per-vertex budget and the lighting budget found by the search's descent over powers of
  two (the lighting may spend 60 % of the target, then the product the rest);
* ``"sh"``: spherical harmonics, the least degree that meets the target (degrees while
  (D + 1)^2 <= 6 n^2 / 4, so the least-squares projection stays well posed);
* ``"pixel_stored"``: the pixel domain with V·T stored once per vertex, at n, n/2, n/4.

At a resolution n below the reference's, the product is the block sum of V·T at the reference
(exact) and the lighting its solid-angle-weighted block mean, so the sample error is exact
(orthonormal bases: the coefficient sum is the pixel sum of the truncated signals) and is
what the deployed model gives (:func:`chunk_rows` builds the same rows on the whole scene).
"""
from __future__ import annotations

import math
import time

import numpy as np

from wavetensor._transforms import forward
from wavetensor.relight._metrics import doubling_budgets, relative_error
from wavetensor.relight._pixel import downsample
from wavetensor.relight._relighter import truncate_global, truncate_rows

__all__ = ["BASELINE_KINDS", "DOUBLE_BASES", "baseline_candidates", "chunk_rows",
           "evaluate_baseline", "describe"]

#: Kinds of baseline model the search considers.
BASELINE_KINDS = ("double", "sh", "pixel_stored")
#: Bases of the double product the search tries.
DOUBLE_BASES = ("haar", "db3", "db3:interval")
#: The search's seconds per frame are the median of this many frames on the sample.
FRAMES = 3


def _product(VT_ref, k):
    return downsample(VT_ref, k, "measure") if k else VT_ref


def _light(L_ref, k):
    return downsample(L_ref, k, "density", channels_last=True) if k else L_ref


def describe(model):
    """One line for a baseline :class:`~wavetensor.relight._adaptive.Model`."""
    if model.kind == "double":
        return (f"double product (Ng 2003, fixed view), n={model.n}, V·T in "
                f"{model.families[0]} ({model.boundary}), budgets(V·T,L)=({model.t_budget},"
                f"{model.l_budget})")
    if model.kind == "sh":
        return (f"spherical harmonics (Sloan 2002, fixed view), n={model.n}, degree "
                f"{model.levels} ({model.l_budget} coefficients)")
    return f"pixel domain, V·T stored (fixed view), n={model.n} (6x{model.n}x{model.n})"


def _timed(fn):
    times = []
    for _ in range(FRAMES + 1):
        t = time.perf_counter()
        out = fn()
        times.append(time.perf_counter() - t)
    return out, float(np.median(times[1:]))


def baseline_candidates(Model, V_ref, T_ref, L_ref, B_ref, Jref, resolutions, pixel_steps,
                        target, P, kinds=BASELINE_KINDS):
    """The baseline models that meet ``target`` on the sample, measured and timed.

    Parameters
    ----------
    Model : class
        :class:`wavetensor.relight._adaptive.Model`.
    V_ref, T_ref, L_ref, B_ref : arrays
        The sample's visibility, transport, lighting and ground truth at the reference.
    Jref : int
        log2 of the reference face side.
    resolutions : sequence of int
        Face sides tried (double, SH).
    pixel_steps : sequence of int
        Stored pixel products at ``max(resolutions) >> s``.
    target : float
    P : int
        Vertices of the whole scene (the per-vertex time is scaled to it).
    kinds : sequence of str
        Which of :data:`BASELINE_KINDS`.

    Returns
    -------
    list of Model
    """
    from wavetensor.relight._precompute import basis_spec
    from wavetensor.relight.baselines._double import DoubleRelighter
    from wavetensor.relight.baselines._pixel import StoredPixelRelighter
    from wavetensor.relight.baselines._sh import SHRelighter, cube_sh_basis, sh_count

    for k in kinds:
        if k not in BASELINE_KINDS:
            raise ValueError(f"baseline kind {k!r}: choose from {', '.join(BASELINE_KINDS)}")
    VT_ref = V_ref * T_ref
    S = len(VT_ref)
    scale = P / max(1, S)
    out = []
    for n in sorted(resolutions):
        J = n.bit_length() - 1
        k = Jref - J
        VT, L = _product(VT_ref, k), _light(L_ref, k)
        N = 6 * n * n
        if "double" in kinds:
            for basis in DOUBLE_BASES:
                fam, bd = basis_spec(basis)
                vtc = forward(VT, fam, shape=(6, n, n), boundary=bd)
                lc = forward(np.moveaxis(L, -1, 0), fam, shape=(6, n, n), boundary=bd).T
                cache = {}

                def err(bt, bl, vtc=vtc, lc=lc, cache=cache):
                    if (bt, bl) not in cache:
                        rows = truncate_rows(vtc, bt) if bt < N else vtc
                        cache[bt, bl] = relative_error(rows @ truncate_global(lc, bl), B_ref)
                    return cache[bt, bl]
                if err(N, N) > target:
                    continue
                bl = _smallest(lambda b, err=err: err(N, b), 0.6 * target, N)
                bt = _smallest(lambda b, err=err, bl=bl: err(b, bl), target, N) if bl else None
                if bt is None:
                    continue
                m = Model(n, J, (fam, fam, fam), 0, bt, bl, boundary=bd, kind="double",
                          sample_error=err(bt, bl))
                rl = DoubleRelighter.from_coefficients(truncate_rows(vtc, bt), n, basis, bt)
                _, t = _timed(lambda rl=rl, bl=bl: rl.relight(L, bl))
                tim = rl.last_timing
                m.time_per_frame_s = float(tim["transform_s"] + (t - tim["transform_s"])
                                           * scale)
                m.search_time_per_frame_s = m.time_per_frame_s
                m.stored_per_vertex = float(rl.stored_per_vertex)
                m.memory_bytes = float(P * m.stored_per_vertex * 12 + bl * 3 * 12)
                m.notes.append("fixed view; v_budget does not apply (V·T stored alone)")
                out.append(m)
        if "sh" in kinds:
            D = 0
            while sh_count(D) <= N // 4:
                sh = SHRelighter(VT.reshape(S, -1) @ cube_sh_basis(n, D), n, D)
                B, t = _timed(lambda sh=sh: sh.relight(L))
                e = relative_error(B, B_ref)
                if e <= target:
                    K = sh_count(D)
                    m = Model(n, D, (), 0, K, K, boundary="sphere", kind="sh", sample_error=e)
                    tim = sh.last_timing
                    m.time_per_frame_s = float(tim["transform_s"] + (t - tim["transform_s"])
                                               * scale)
                    m.search_time_per_frame_s = m.time_per_frame_s
                    m.stored_per_vertex = float(K)
                    m.memory_bytes = float(P * K * 8 + K * 3 * 8)
                    m.notes.append("fixed view; levels holds the SH degree")
                    out.append(m)
                    break
                D += 1
    if "pixel_stored" in kinds:
        top = max(resolutions)
        for s in sorted(set(pixel_steps)):
            n = top >> s
            if n < 2:
                continue
            k = Jref - (n.bit_length() - 1)
            rl = StoredPixelRelighter(_product(VT_ref, k), k, downsampled=True)
            B, t = _timed(lambda rl=rl: rl.relight(L_ref))
            e = relative_error(B, B_ref)
            if e > target:
                continue
            N = 6 * n * n
            m = Model(n, 0, (), 0, N, N, boundary="none", kind="pixel_stored", sample_error=e)
            m.time_per_frame_s = m.search_time_per_frame_s = t * scale
            m.stored_per_vertex = float(N)
            m.memory_bytes = float(P * N * 8 + N * 3 * 8)
            m.notes.append("fixed view; time scaled from the sample to the whole scene")
            out.append(m)
    return out


def _smallest(err, target, N):
    best = None
    for b in reversed(doubling_budgets(N)):
        if err(b) <= target:
            best = b
        else:
            break
    return best


def chunk_rows(model, VT_ref_chunk, k):
    """The per-vertex data of a baseline model for one chunk of vertices (the product V·T at
    the reference resolution, block-summed by ``2**k``)."""
    from wavetensor.relight._precompute import basis_key
    from wavetensor.relight.baselines._sh import cube_sh_basis

    VT = _product(VT_ref_chunk, k)
    if model.kind == "double":
        fam = model.families[0]
        return truncate_rows(forward(VT, fam, shape=(6, model.n, model.n),
                                     boundary=model.boundary), model.t_budget), \
            basis_key(fam if model.boundary == "periodic" else f"{fam}:interval")
    if model.kind == "sh":
        return VT.reshape(len(VT), -1) @ cube_sh_basis(model.n, model.levels), None
    return VT, None


def evaluate_baseline(model, rows, reference, L_ref, k, frames=3):
    """Relight the whole scene with a baseline model (rows from :func:`chunk_rows`, stacked)
    and fill in its error, time per frame, storage and memory."""
    from wavetensor.relight.baselines._double import DoubleRelighter
    from wavetensor.relight.baselines._pixel import StoredPixelRelighter
    from wavetensor.relight.baselines._sh import SHRelighter

    data, basis = rows
    L = _light(L_ref, k)
    if model.kind == "double":
        rl = DoubleRelighter.from_coefficients(data, model.n, basis, model.t_budget)
        run = lambda: rl.relight(L, model.l_budget)  # noqa: E731
    elif model.kind == "sh":
        rl = SHRelighter(data, model.n, model.levels)
        run = lambda: rl.relight(L)  # noqa: E731
    else:
        rl = StoredPixelRelighter(data, k, downsampled=True)
        run = lambda: rl.relight(L_ref)  # noqa: E731
    run()                                                     # warm-up
    times, est = [], None
    for _ in range(frames):
        t = time.perf_counter()
        est = run()
        times.append(time.perf_counter() - t)
    model.error = relative_error(est, reference)
    model.time_per_frame_s = float(np.median(times))
    model.stored_per_vertex = float(rl.stored_per_vertex)
    per = 12 if model.kind == "double" else 8
    model.memory_bytes = float(rl.n_vertices * model.stored_per_vertex * per
                               + (model.l_budget if math.isfinite(model.l_budget) else 0) * 24)
    model.notes.append("verified on every vertex")
    return model, reference, est
