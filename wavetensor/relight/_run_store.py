"""The ``relight --store`` job: relight a precomputed store, streaming its vertex chunks.

:func:`relight_store` is what ``wavetensor relight --store DIR`` runs; it returns the document
the command prints with ``--json`` (and writes as ``metrics.json`` when given a folder).
"""
from __future__ import annotations

import os
import statistics
import sys
import time
from concurrent.futures import ThreadPoolExecutor

import numpy as np

__all__ = ["relight_store", "DEFAULT_TRUTH_SAMPLE"]

#: Vertices on which the pixel-domain ground truth is evaluated when the scene is larger.
DEFAULT_TRUTH_SAMPLE = 1024


#: Chunks read ahead by a background thread while the current chunk is relit (a second
#: reader did not help: zarr's reads and decodes run on its one event loop).
_READERS = 1


def _chunk_rows(ind, val):
    """int64 CSR arrays (indptr, indices, data) of a chunk's fixed-width rows, the bilinear
    kernel's input, without the padding (a padded entry holds index 0 and value 0: it adds
    nothing, but the kernel would scan the row of M that index 0 picks, the densest one)."""
    keep = np.asarray(val) != 0
    ptr = np.zeros(ind.shape[0] + 1, dtype=np.int64)
    np.cumsum(np.count_nonzero(keep, axis=1), out=ptr[1:])
    return (ptr, np.ascontiguousarray(ind[keep], dtype=np.int64),
            np.ascontiguousarray(np.asarray(val)[keep], dtype=np.float64))


def relight_store(store, envmap="sky", *, families=None, l_budget=(16, 64, 128),
                  method="auto", frames=1, truth_sample=DEFAULT_TRUTH_SAMPLE, seed=0,
                  scene=None, brdf=None, keep_rows=False, out=None, progress=True,
                  orbit=None, rotate_env=0.0, camera=None, lookup="smooth",
                  table_resolution=None):
    """Relight every vertex of a precomputed store under ``envmap``, chunk by chunk.

    Per frame (median over ``frames``, after one untimed warm-up contraction) the lighting is
    transformed and truncated and the contracted lighting matrix M is formed once
    (:class:`~wavetensor.relight.WaveletRelighter`), then the store's vertex chunks are read
    in order, the next one by a background thread while the current one is relit by the
    bilinear kernel, so memory holds two chunks of rows, M and the (P, 3) result, whatever
    the vertex count.

    Parameters
    ----------
    store : str or path-like
        A complete store from :func:`~wavetensor.relight.precompute_store`.
    envmap : ndarray or str
        A (6, n, n, 3) cube map, a built-in name (``sky``, ``sun``, ``constant``,
        ``skimage:<name>``) or an image file.
    families : (str, str, str) or sequence of them, optional
        Bases of (V, T, L); their V and T rows must be in the store (default: the store's
        first triple).  With several triples every one is relit (the ground truth is shared).
    l_budget : sequence of int or None
        Lighting budgets, one frame each.
    method : {"auto", "tensor", "basis", "haar", "split"}
        Contraction route (see :func:`~wavetensor.relight.relight`).  Streaming, ``"auto"``
        uses ``"basis"`` for Haar visibility with smooth bases; with ``keep_rows`` it uses
        ``"split"`` (per-vertex tables over the whole scene).
    keep_rows : bool
        Keep the rows read in the first frame in memory (as the kernel's int64 / float64
        arrays) for the later frames of the same bases, instead of streaming them from the
        store every frame: what an interactive viewer would do, at 16 bytes per stored
        coefficient (memory then grows with the vertex count), and for Haar visibility with
        smooth bases the split route's tables (8 bytes per tabulated pixel).  Same results.
    frames : int
        Frames timed per budget (the median is reported).
    truth_sample : int
        The pixel-domain ground truth is evaluated on all vertices when the scene has at most
        this many, else on this many vertices drawn at random (``seed``); the document says
        which (``truth``).
    seed : int
        Seed of the vertex sample.
    scene : Scene, optional
        The scene, if the store was computed from a Scene object (else it is rebuilt from
        the store's record and checked against its digest).
    brdf : BRDF, optional
        The BRDF, if the store was computed with a BRDF object (else rebuilt from the record).
    out : str, optional
        Folder for ``metrics.json`` and ``relit_l<budget>.npy`` (the (P, 3) radiance).
    progress : bool
        Progress bars on stderr.

    Returns
    -------
    dict
        Settings, ``truth`` (``{"vertices": "full" | "sampled", "count", "seed", "seconds",
        "note"}``), and per budget: ``vertex_relative_l2`` and ``vertex_max_abs_error``, the
        errors of the per-vertex radiance on the truth vertices (``vertex_truth``: ``"full"``
        or ``"sampled"``; there is no image, so no ``relative_l2``, which is always an image
        error), median ``time_per_frame_s`` with its parts (``transform_s``, ``contract_s``,
        ``read_s``, ``bilinear_s``) and ``cpu_per_frame_s`` (this process's CPU seconds in that
        frame, every thread; streamed and Haar rows kept), ``nnz_M``, ``setup_s`` (the untimed
        warm-up contraction that builds the route's cached structure), and the peak RSS of this process.

    orbit, rotate_env, camera, lookup, table_resolution
        With ``orbit`` (degrees per frame): the changing view of docs/dynamic.md (the
        store's visibility rows, the transport from the BRDF table at each frame's camera;
        needs ``keep_rows``).

    Raises
    ------
    StoreDamageError
        A chunk that does not match the digests of its marker (checked as each chunk is
        read: damaged rows are never relit), edited settings, or no markers at all.
    """
    from tqdm import tqdm

    from wavetensor.relight._inputs import budget_label, resolve_brdf, resolve_envmap, route_for
    from wavetensor.relight._metrics import relative_l2
    from wavetensor.relight._outputs import write_json
    from wavetensor.relight._precompute import encode_batches
    from wavetensor.relight._relighter import WaveletRelighter, bilinear_channels
    from wavetensor.relight._store import _keys, _peak_rss, family_triples, open_store

    if orbit is None and method == "entry":
        raise ValueError("method 'entry' is the route of a changing view: give orbit (--orbit "
                         "DEG with --keep-rows), or use 'auto', 'haar', 'split' or 'basis'")
    if orbit is not None:
        from wavetensor.relight.dynamic._run import relight_store_orbit

        if scene is not None or brdf is not None:
            raise ValueError("orbit: the store's own scene and BRDF are used")
        return relight_store_orbit(store, envmap, families=families,
                                   l_budget=tuple(l_budget), method=method, frames=frames,
                                   truth_sample=truth_sample, seed=seed, orbit=orbit,
                                   rotate_env=rotate_env, camera=camera, lookup=lookup,
                                   resolution=table_resolution, keep_rows=keep_rows, out=out,
                                   progress=progress)
    t_start = time.perf_counter()
    st = open_store(store)
    s = st.settings
    triples = family_triples(families) if families is not None else \
        (tuple(s["families"][0]),)
    boundary = s["boundary"]
    models = []
    for triple in triples:
        vk, tk = _keys(triple, boundary)
        st.array("V", vk, "indices")
        st.array("T", tk, "indices")              # clear errors before any work
        route = route_for(triple, method, boundary)
        if route == "split" and not keep_rows:
            if method != "auto":
                raise ValueError(f"method {method!r} tabulates per-vertex products over all "
                                 f"vertices; a store relights chunk by chunk: use 'basis' "
                                 f"(the same numbers), 'auto', or keep_rows=True")
            route = "basis"         # streaming: M is formed once per frame, then chunks
        models.append((triple, vk, tk, route))
    if isinstance(frames, bool) or not isinstance(frames, int) or frames < 1:
        raise ValueError(f"frames = {frames!r}: give a positive number of frames")
    if isinstance(truth_sample, bool) or not isinstance(truth_sample, int) or truth_sample < 1:
        raise ValueError(f"truth_sample = {truth_sample!r}: give a positive number of vertices")
    n, N, P = st.n, st.N, st.n_vertices
    L = resolve_envmap(envmap, n)
    if scene is None:
        scene = st.rebuild_scene()
    else:
        st.check_scene(scene)

    # ground truth on all vertices or a sample (the pixel sum per vertex costs 6 n^2 rays)
    t0 = time.perf_counter()
    if P <= truth_sample:
        sample, kind = np.arange(P), "full"
    else:
        sample = np.sort(np.random.default_rng(seed).choice(P, truth_sample, replace=False))
        kind = "sampled"
    brdf = _store_brdf(s, brdf, resolve_brdf)
    Lflat = np.asarray(L, np.float64).reshape(N, -1)
    truth = np.zeros((len(sample), Lflat.shape[1]))
    pos = 0
    for b in encode_batches(scene, n, brdf, sample, (), (), None, None, epsilon=s["epsilon"]):
        k = len(b.idx)
        truth[pos:pos + k] = (b.V.reshape(k, N) * b.T.reshape(k, N)) @ Lflat
        pos += k
    truth_s = time.perf_counter() - t0
    # the geometry is needed for the truth's rays only: drop this function's references
    # before the chunks stream (the memory a frame holds does not grow with the scene)
    scene = b = None

    import scipy.sparse as sp
    empty = sp.csr_array((0, N))
    results = []
    stored = {}
    rows_cache = {}
    jobs = [(m, lb) for m in models for lb in l_budget]
    for (triple, vk, tk, route), lb in tqdm(jobs, desc="relight (store)", unit="budget",
                                            file=sys.stderr, disable=not progress, leave=False):
        # Haar is the same basis on periodic and interval faces: its periodic transform is
        # the fast one (and the one its rows were encoded with, see basis_key)
        bd = "periodic" if triple == ("haar", "haar", "haar") else boundary
        rl = WaveletRelighter.from_coefficients(empty, empty, (6, n, n), triple, s["v_budget"],
                                                s["t_budget"], boundary=bd)
        ta = time.perf_counter()               # untimed warm-up: the route's structure
        if route == "split":                   # all rows in memory: one relighter, its plan
            rl = _whole_relighter(st, rl, vk, tk, rows_cache)
            rl.relight(L, lb, method="split")
        else:
            Lc = rl.lighting_coefficients(L, lb)   # (Haar closed form, factored-contraction
            rl.contract_channels(Lc[:, None] if Lc.ndim == 1 else Lc, route)  # tensor, ...)
        setup_s = time.perf_counter() - ta
        times, parts = [], []
        for f in range(frames):
            if route == "split":
                B, tim = _split_frame(rl, L, lb)
            else:
                B, tim = _frame(st, rl, L, lb, route, vk, tk, bilinear_channels,
                                rows_cache.setdefault((vk, tk), {}) if keep_rows else None)
            times.append(tim["total_s"])
            parts.append(tim)
            if f == 0:
                B0 = B
                stored[triple] = tim["stored_per_vertex"]
        med = parts[times.index(statistics.median_low(times))]
        rec = {"families": list(triple), "method": route, "l_budget": lb,
               "time_per_frame_s": med["total_s"], "times_s": times, "setup_s": setup_s,
               "transform_s": med["transform_s"], "contract_s": med["contract_s"],
               "read_s": med["read_s"], "bilinear_s": med["bilinear_s"],
               "cpu_per_frame_s": med.get("cpu_s"),
               "nnz_M": med["nnz_M"], "orientation": med["orientation"],
               "stored_per_vertex": med["stored_per_vertex"],
               "vertex_relative_l2": relative_l2(B0[sample], truth), "vertex_truth": kind,
               "vertex_max_abs_error": float(np.max(np.abs(B0[sample] - truth)))
               if len(sample) else 0.0}
        if out is not None:
            os.makedirs(out, exist_ok=True)
            tag = "" if len(models) == 1 else "_" + "-".join(triple)
            rec["radiance"] = f"relit{tag}_l{budget_label(lb)}.npy"
            _save_npy(os.path.join(out, rec["radiance"]), B0)
        results.append(rec)
    triple, route = models[0][0], models[0][3]
    summary = {
        "store": st.path, "scene": st.meta["scene"]["name"], "vertices": P, "n": n,
        "envmap": envmap if isinstance(envmap, str) else "array", "brdf": s["brdf"],
        "families": list(triple), "method": route, "boundary": boundary,
        "models": [{"families": list(m[0]), "method": m[3]} for m in models],
        "v_budget": s["v_budget"], "t_budget": s["t_budget"], "dtype": s["dtype"],
        "stored_per_vertex": stored[triple], "chunk": st.chunk, "chunks": st.n_chunks,
        "truth": {"vertices": kind, "count": int(len(sample)), "seed": seed if kind == "sampled"
                  else None, "seconds": truth_s,
                  "note": "pixel-domain ground truth on every vertex" if kind == "full" else
                  f"pixel-domain ground truth on {len(sample)} random vertices of {P} (the "
                  f"full pixel sum would cast {P * 3 * n * n:,} rays); errors are over them"},
        "results": results, "peak_rss_bytes": _peak_rss(),
        "wall_s": time.perf_counter() - t_start,
    }
    if out is not None:
        summary["metrics"] = write_json(os.path.join(out, "metrics.json"), summary)
    return summary


def _fixed_bilinear(A, B, M):
    """``out[p, c] = A[p] M_c B[p]^T`` on fixed-width float32 rows as the store holds them
    (csrc/wt_fixed.c: padding skipped, no CSR conversion; the same sums, in the same order,
    as ``bilinear_channels`` on the rows converted by :func:`_chunk_rows`)."""
    from wavetensor._ext._fixed_ext import bilinear_fixed
    from wavetensor.relight._relighter import _threads

    out = np.empty((A[0].shape[0], M.channels))
    bilinear_fixed(A[0], A[1], B[0], B[1], M.indptr, M.indices32(), M.data, out, _threads())
    return out


def _frame(st, rl, L, lb, route, vk, tk, bilinear_channels, cache=None):
    """One frame over every chunk of the store: (B (P, C), timing); ``cache`` (a dict)
    keeps the rows of every chunk once read (as read: int32 indices and float32 values,
    8 bytes per stored coefficient, relit by :func:`_fixed_bilinear`; float64 stores as the
    CSR arrays of :func:`_chunk_rows`)."""
    t0, c0 = time.perf_counter(), time.process_time()
    Lc = rl.lighting_coefficients(L, lb)
    Lc = Lc[:, None] if Lc.ndim == 1 else Lc
    t1 = time.perf_counter()
    M = rl.contract_channels(Lc, route)
    t2 = time.perf_counter()
    B = np.empty((st.n_vertices, M.channels))
    read_s = bil_s = 0.0
    nnz = 0
    orientation, Mt = None, None

    def read(i):
        got = None if cache is None else cache.get(i)
        if got is None:
            s, e, (vi, vv), (ti, tv) = st.read_chunk(i, vk, tk)
            nz = int(np.count_nonzero(vv)) + int(np.count_nonzero(tv))
            if vv.dtype == np.float32 and tv.dtype == np.float32:
                got = (s, e, (vi, vv), (ti, tv), nz, True)
            else:
                got = (s, e, _chunk_rows(vi, vv), _chunk_rows(ti, tv), nz, False)
            if cache is not None:
                cache[i] = got
        return got

    def columns(R, fixed):
        return R[0][R[1] != 0] if fixed else R[1]

    # the next chunk is read by a background thread while this one is relit: a frame costs
    # about the larger of reading and relighting
    with ThreadPoolExecutor(_READERS) as pool:
        pending = [pool.submit(read, i) for i in range(min(_READERS, st.n_chunks))]
        for i in range(st.n_chunks):
            ta = time.perf_counter()
            got = pending.pop(0).result()
            if i + _READERS < st.n_chunks:
                pending.append(pool.submit(read, i + _READERS))
            s, e, V, T, nz, fixed = got
            nnz += nz
            tb = time.perf_counter()
            if orientation is None:
                # Scan M's rows (picked by V's nonzeros) or its columns (by T's), whichever
                # the first chunk says is cheaper (bilinear_channels' rule), for every chunk:
                # M is transposed at most once per frame, not once per chunk.
                cost_v = float(np.bincount(columns(V, fixed), minlength=M.N) @ M.row_nnz())
                cost_t = float(np.bincount(columns(T, fixed), minlength=M.N)
                               @ np.bincount(M.indices, minlength=M.N))
                orientation = "T" if cost_t < 0.7 * cost_v else "V"
                Mt = M.transpose() if orientation == "T" else None
            A, Bt, MM = (V, T, M) if orientation == "V" else (T, V, Mt)  # v^T M t = t^T M^T v
            if fixed:
                B[s:e] = _fixed_bilinear(A, Bt, MM)
            else:
                B[s:e] = bilinear_channels(A, Bt, MM, orientation="V")
            read_s += tb - ta                         # waiting for the read, not overlapped
            bil_s += time.perf_counter() - tb
    t3 = time.perf_counter()
    return B, {"transform_s": t1 - t0, "contract_s": t2 - t1, "read_s": read_s,
               "bilinear_s": bil_s, "total_s": t3 - t0, "nnz_M": M.nnz,
               "cpu_s": time.process_time() - c0,
               "orientation": orientation,
               "stored_per_vertex": nnz / max(1, st.n_vertices)}


def _whole_relighter(st, rl, vk, tk, rows_cache):
    """A relighter holding every row of the store (read once, cached per basis pair)."""
    import scipy.sparse as sp

    from wavetensor.relight._relighter import WaveletRelighter

    key = ("whole", vk, tk)
    if key not in rows_cache:
        vs, ts = [], []
        for i in range(st.n_chunks):
            _, _, (vi, vv), (ti, tv) = st.read_chunk(i, vk, tk)
            for (ind, val), acc in (((vi, vv), vs), ((ti, tv), ts)):
                acc.append(sp.csr_array(_chunk_rows(ind, val)[::-1],
                                        shape=(ind.shape[0], st.N)))
        rows_cache[key] = (sp.csr_array(sp.vstack(vs)), sp.csr_array(sp.vstack(ts)))
    Vc, Tc = rows_cache[key]
    return WaveletRelighter.from_coefficients(Vc, Tc, rl.shape, rl.families, rl.v_budget,
                                              rl.t_budget, boundary=rl.boundary)


def _split_frame(rl, L, lb):
    """One frame of the split route over the whole relighter: (B, timing as _frame's)."""
    B = rl.relight(L, lb, method="split")
    t = rl.last_timing
    return B, {"transform_s": t["transform_s"], "contract_s": t["contract_s"], "read_s": 0.0,
               "bilinear_s": t["bilinear_s"], "total_s": t["total_s"], "nnz_M": t["nnz_M"],
               "orientation": "pairs",
               "stored_per_vertex": rl.stored_per_vertex + t["stored_pixels_per_vertex"]}


def _store_brdf(settings, brdf, resolve_brdf):
    """The store's BRDF: rebuilt from its recorded name and exponent (or the given object),
    checked against the recorded ``repr``."""
    if brdf is None:
        if settings.get("brdf_spec") is None:
            raise ValueError(f"the store was computed with a BRDF object ({settings['brdf']}): "
                             f"pass brdf= to relight it")
        brdf = resolve_brdf(*settings["brdf_spec"])
    else:
        brdf = resolve_brdf(brdf)
    if repr(brdf) != settings["brdf"]:
        raise ValueError(f"brdf {brdf!r} differs from the store's {settings['brdf']}")
    return brdf


def _save_npy(path, arr):
    from wavetensor._atomic import atomic_write

    with atomic_write(path) as fh:
        np.save(fh, arr)
