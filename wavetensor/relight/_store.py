"""Precomputation at scale: vertex chunks on Dask into a resumable zarr store (docs/design.md §6, Scale).

A *store* is a folder holding a zarr group:

``V/<basis>/indices``, ``V/<basis>/values``, ``T/<basis>/indices``, ``T/<basis>/values``
    The truncated coefficient rows of visibility and transport, one row per vertex at a fixed
    budget K (shape (P, K); indices int32, increasing along a row; values float32 or float64,
    zero where a row has fewer than K nonzeros), chunked by vertex chunk.
``zarr.json`` attributes ``wavetensor``
    What makes the run reproducible and checkable: the scene (how to rebuild it and the
    SHA-256 of its geometry, normals and camera), the map-independent settings (n, BRDF,
    bases, boundary, budgets, ray offset, chunk size, dtype) and the package version.
``chunks_done/<i>.json``
    One marker per finished chunk, written atomically *after* the chunk's arrays: a chunk
    is part of the store only when its marker exists (with the SHA-256 of its arrays).

:func:`precompute_store` computes the missing chunks (all of them for a new store) with
:func:`wavetensor.relight._precompute.encode_batches`, serially or as Dask tasks (a
``LocalCluster`` sized to the machine, or an existing cluster by scheduler address); the
client writes each result as it arrives, so a killed run loses only the chunks in flight
and rerunning the same call finishes the rest.  The results do not depend on where a chunk
ran: serial and distributed stores are bit for bit the same (:meth:`Store.digest`).
Memory is bounded by the chunk (a worker holds one chunk's rows and one batch's pixel arrays),
never by the scene's vertex count.
"""
from __future__ import annotations

import hashlib
import json
import os
import resource
import sys
import time

import numpy as np

from wavetensor._atomic import write_json
from wavetensor._version import __version__
from wavetensor.relight._defaults import DEFAULT_BOUNDARY

__all__ = ["FORMAT", "FORMAT_VERSION", "DEFAULT_CHUNK", "Store", "open_store",
           "precompute_store", "scene_digest", "family_triples"]

FORMAT = "wavetensor-store"
FORMAT_VERSION = 1
#: Vertices per chunk (one Dask task, one zarr chunk, one marker).
DEFAULT_CHUNK = 2048
_DONE = "chunks_done"
_DTYPES = ("float32", "float64")


def _peak_rss():
    """Peak resident set size of this process, bytes: ``VmHWM`` where /proc has it (it can be
    reset, see ``/proc/self/clear_refs``), else ``ru_maxrss``."""
    try:
        with open("/proc/self/status", encoding="ascii") as fh:
            for line in fh:
                if line.startswith("VmHWM:"):
                    return int(line.split()[1]) * 1024
    except OSError:
        pass
    kib = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
    return int(kib) * (1 if sys.platform == "darwin" else 1024)


def scene_digest(scene):
    """SHA-256 of what the precomputation reads from a scene: vertices, faces, normals and the
    camera (the transport depends on the view directions)."""
    h = hashlib.sha256()
    for a in (scene.vertices, scene.faces, scene.normals):
        a = np.ascontiguousarray(a)
        h.update(f"{a.dtype.str}{a.shape}".encode())
        h.update(a.tobytes())
    cam = scene.camera
    for a in (cam.position, cam.focal_point, cam.up):
        h.update(np.ascontiguousarray(a, dtype=np.float64).tobytes())
    h.update(repr(float(cam.view_angle)).encode())
    return h.hexdigest()


def family_triples(families):
    """``("haar", "db3", "db3")`` or a sequence of such triples -> a tuple of canonical
    triples (V, T, L)."""
    from wavetensor._families import canonical

    if not families:
        raise ValueError("families: give at least one (V, T, L) triple, e.g. haar,db3,db3")
    triples = [families] if isinstance(families[0], str) else list(families)
    out = []
    for t in triples:
        t = tuple(t)
        if len(t) != 3:
            raise ValueError(f"families {t!r}: give three bases (V, T, L), e.g. haar,db3,db3")
        out.append(tuple(canonical(f) for f in t))
    return tuple(dict.fromkeys(out))


def _keys(triple, boundary):
    """Store keys (basis keys) of the V and T bases of a triple."""
    from wavetensor.relight._precompute import basis_key

    spec = (lambda f: f) if boundary == "periodic" else (lambda f: f"{f}:interval")
    return basis_key(spec(triple[0])), basis_key(spec(triple[1]))


def _node(key):
    return key.replace(":", "-")


def _check_budget(budget, N, what):
    if budget is None:
        return N
    if isinstance(budget, bool) or not isinstance(budget, (int, np.integer)) or budget < 1:
        raise ValueError(f"{what} = {budget!r}: give a positive number of coefficients per "
                         f"vertex (e.g. 128); None keeps all {N}")
    return min(int(budget), N)


# ---------------------------------------------------------------------------------------------
# reading
# ---------------------------------------------------------------------------------------------
class Store:
    """A precomputed store, opened for reading (:func:`open_store`).

    Attributes
    ----------
    path : str
    meta : dict
        The ``wavetensor`` attributes (settings, scene, version).
    n, N, n_vertices, chunk, n_chunks : int
    """

    def __init__(self, path):
        import zarr

        self.path = os.fspath(path)
        if not os.path.isdir(self.path):
            raise ValueError(f"store {self.path!r} does not exist: run 'wavetensor precompute "
                             f"--store {self.path}' first")
        try:
            self._group = zarr.open_group(self.path, mode="r")
        except Exception as exc:  # zarr raises several types for a folder that is not a store
            raise ValueError(f"store {self.path!r} is not a zarr store ({exc})") from None
        meta = dict(self._group.attrs).get("wavetensor")
        if not meta or meta.get("format") != FORMAT:
            raise ValueError(f"store {self.path!r} holds no wavetensor precomputation")
        if meta.get("format_version") != FORMAT_VERSION:
            raise ValueError(f"store {self.path!r} has format version "
                             f"{meta.get('format_version')}, this wavetensor reads "
                             f"{FORMAT_VERSION}: precompute it again")
        self.meta = meta
        s = meta["settings"]
        self.n = int(s["n"])
        self.N = 6 * self.n * self.n
        self.n_vertices = int(meta["scene"]["n_vertices"])
        self.chunk = int(s["chunk"])
        self.n_chunks = -(-self.n_vertices // self.chunk)

    @property
    def settings(self):
        return self.meta["settings"]

    def done(self):
        """Indices of the chunks whose marker exists."""
        return _done_chunks(self.path)

    @property
    def complete(self):
        return len(self.done()) == self.n_chunks

    def check_complete(self):
        """Raise ``ValueError`` unless every chunk is done."""
        k = len(self.done())
        if k != self.n_chunks:
            raise ValueError(f"store {self.path!r} is incomplete: {k} of {self.n_chunks} chunks "
                             f"done; rerun the same 'wavetensor precompute' command to finish "
                             f"it")

    def chunk_range(self, i):
        return i * self.chunk, min(self.n_vertices, (i + 1) * self.chunk)

    def array(self, factor, key, what):
        """The zarr array ``factor/key/what`` (``what``: ``indices`` or ``values``)."""
        name = f"{factor}/{_node(key)}/{what}"
        cache = self.__dict__.setdefault("_arrays", {})
        if name in cache:       # opening a node reads its metadata from disk: once per store
            return cache[name]
        try:
            arr = cache[name] = self._group[name]
            return arr
        except KeyError:
            have = self.settings["v_keys"] if factor == "V" else self.settings["t_keys"]
            raise ValueError(f"store {self.path!r} has no {factor} rows in {key!r} (it holds "
                             f"{', '.join(have)})") from None

    def read_chunk(self, i, v_key, t_key):
        """``(start, stop, (V indices, V values), (T indices, T values))`` of chunk ``i``."""
        s, e = self.chunk_range(i)
        rows = []
        for factor, key in (("V", v_key), ("T", t_key)):
            rows.append((self.array(factor, key, "indices")[s:e],
                         self.array(factor, key, "values")[s:e]))
        return s, e, rows[0], rows[1]

    def chunk_digest(self, i):
        """SHA-256 of chunk ``i`` as stored (recomputed from the arrays)."""
        s, e = self.chunk_range(i)
        return _digest_arrays({name: self._group[name][s:e] for name in self._names()})

    def _names(self):
        s = self.settings
        return [f"{f}/{_node(k)}/{w}" for f, keys in (("V", s["v_keys"]), ("T", s["t_keys"]))
                for k in keys for w in ("indices", "values")]

    def verify(self):
        """Recompute every done chunk's digest and compare it with its marker; returns the
        number of chunks checked, raises ``ValueError`` on a mismatch."""
        done = self.done()
        for i in sorted(done):
            want = _read_marker(self.path, i)["sha256"]
            if self.chunk_digest(i) != want:
                raise ValueError(f"store {self.path!r}: chunk {i} does not match its marker "
                                 f"(the data was changed or half-written); delete "
                                 f"{_marker_path(self.path, i)} and rerun precompute")
        return len(done)

    def digest(self):
        """SHA-256 of the settings and of every chunk's digest, in order: equal digests mean
        equal stores (see :meth:`verify` for the data against the markers)."""
        self.check_complete()
        h = hashlib.sha256(json.dumps(self.settings, sort_keys=True).encode())
        h.update(self.meta["scene"]["sha256"].encode())
        for i in range(self.n_chunks):
            h.update(_read_marker(self.path, i)["sha256"].encode())
        return h.hexdigest()

    def nbytes(self):
        """Bytes on disk of the whole folder."""
        total = 0
        for root, _, files in os.walk(self.path):
            for f in files:
                total += os.path.getsize(os.path.join(root, f))
        return total

    def rebuild_scene(self):
        """The scene the store was computed from, rebuilt from its recorded spec and checked
        against the recorded digest."""
        from wavetensor.relight._inputs import resolve_scene

        sc = self.meta["scene"]
        if sc.get("spec") is None:
            raise ValueError(f"store {self.path!r} was computed from a Scene object: pass "
                             f"scene= to rebuild it")
        scene = resolve_scene(sc["spec"], sc["size"], sc["up"])
        self.check_scene(scene)
        return scene

    def check_scene(self, scene):
        if scene_digest(scene) != self.meta["scene"]["sha256"]:
            raise ValueError(f"scene {scene.name!r} differs from the one store {self.path!r} "
                             f"was computed from ({self.meta['scene']['name']!r}, "
                             f"{self.n_vertices} vertices)")

    def __repr__(self):
        return (f"Store({self.path!r}, {self.n_vertices} vertices, n={self.n}, "
                f"{len(self.done())}/{self.n_chunks} chunks)")


def open_store(path, complete=True):
    """Open a store for reading.

    Parameters
    ----------
    path : str or path-like
    complete : bool
        Refuse a store with chunks still missing (default).

    Returns
    -------
    Store
    """
    st = Store(path)
    if complete:
        st.check_complete()
    return st


def _marker_path(path, i):
    return os.path.join(path, _DONE, f"{i:06d}.json")


def _read_marker(path, i):
    with open(_marker_path(path, i), encoding="utf-8") as fh:
        return json.load(fh)


def _done_chunks(path):
    folder = os.path.join(path, _DONE)
    if not os.path.isdir(folder):
        return set()
    return {int(f[:-5]) for f in os.listdir(folder)
            if f.endswith(".json") and f[:-5].isdigit()}


def _digest_arrays(arrays):
    h = hashlib.sha256()
    for name in sorted(arrays):
        a = np.ascontiguousarray(arrays[name])
        h.update(f"{name}:{a.dtype.str}{a.shape}".encode())
        h.update(a.tobytes())
    return h.hexdigest()


# ---------------------------------------------------------------------------------------------
# one chunk (runs on a worker, or in this process)
# ---------------------------------------------------------------------------------------------
_INTERSECTOR = {}


def _intersector(scene, digest):
    """One ray intersector per scene per process (building the BVH once per worker)."""
    from wavetensor.relight._visibility import make_intersector

    got = _INTERSECTOR.get(digest)
    if got is None:
        _INTERSECTOR.clear()
        got = _INTERSECTOR[digest] = make_intersector(scene.to_trimesh())
    return got


def _chunk_task(scene, cfg, i):
    """Compute chunk ``i``: the fixed-width rows of every stored basis (``cfg`` from
    :func:`_config`); returns ``{"chunk", "start", "stop", "arrays", "timing"}``."""
    from wavetensor.relight._precompute import encode_batches

    t0 = time.perf_counter()
    P, chunk = cfg["n_vertices"], cfg["chunk"]
    s, e = i * chunk, min(P, (i + 1) * chunk)
    dtype = np.dtype(cfg["dtype"])
    arrays = {}
    for factor, keys, K in (("V", cfg["v_keys"], cfg["v_budget"]),
                            ("T", cfg["t_keys"], cfg["t_budget"])):
        for k in keys:
            arrays[f"{factor}/{_node(k)}/indices"] = np.empty((e - s, K), np.int32)
            arrays[f"{factor}/{_node(k)}/values"] = np.empty((e - s, K), dtype)
    tim = {"visibility_s": 0.0, "transport_s": 0.0, "encode_s": 0.0, "rays": 0}
    isect = _intersector(scene, cfg["scene_sha256"])
    for b in encode_batches(scene, cfg["n"], cfg["brdf_obj"], np.arange(s, e), cfg["v_keys"],
                            cfg["t_keys"], cfg["v_budget"], cfg["t_budget"],
                            epsilon=cfg["epsilon"], intersector=isect, batch=cfg["batch"]):
        r = slice(int(b.idx[0]) - s, int(b.idx[-1]) + 1 - s)
        for factor, rows in (("V", b.Vrows), ("T", b.Trows)):
            for k, (ind, val) in rows.items():
                arrays[f"{factor}/{_node(k)}/indices"][r] = ind
                arrays[f"{factor}/{_node(k)}/values"][r] = val
        for key in tim:
            tim[key] += b.timing[key]
    tim["seconds"] = time.perf_counter() - t0
    tim["peak_rss_bytes"] = _peak_rss()
    tim["pid"] = os.getpid()
    return {"chunk": i, "start": s, "stop": e, "arrays": arrays, "timing": tim}


# ---------------------------------------------------------------------------------------------
# writing
# ---------------------------------------------------------------------------------------------
def _settings(scene, n, brdf, triples, boundary, v_budget, t_budget, epsilon, chunk, dtype,
              brdf_spec=None):
    from wavetensor.relight._precompute import BATCH_ELEMENTS, batch_vertices
    from wavetensor.relight._visibility import DEFAULT_EPSILON

    N = 6 * n * n
    keys = [_keys(t, boundary) for t in triples]
    return {
        "n": int(n), "brdf": repr(brdf), "brdf_spec": brdf_spec, "families": [list(t) for t in triples],
        "boundary": boundary,
        "v_keys": list(dict.fromkeys(k[0] for k in keys)),
        "t_keys": list(dict.fromkeys(k[1] for k in keys)),
        "v_budget": _check_budget(v_budget, N, "v_budget"),
        "t_budget": _check_budget(t_budget, N, "t_budget"),
        "epsilon": float(DEFAULT_EPSILON if epsilon is None else epsilon),
        "chunk": int(chunk), "dtype": dtype,
        "batch": batch_vertices(n), "batch_elements": BATCH_ELEMENTS,
        "wavetensor_version": __version__,
    }


def _scene_meta(scene, spec):
    return {"name": scene.name, "n_vertices": scene.n_vertices, "n_faces": scene.n_faces,
            "sha256": scene_digest(scene), "spec": spec[0], "size": spec[1], "up": spec[2]}


def _differences(a, b):
    return [f"{k}: {a.get(k)!r} here, {b.get(k)!r} in the store"
            for k in sorted(set(a) | set(b)) if a.get(k) != b.get(k)]


def _create_or_check(path, settings, scene_meta):
    """Open the store at ``path`` for writing: create it, or check that it holds the same
    precomputation (refusing one from other settings).  Returns the zarr group."""
    import zarr

    meta = {"format": FORMAT, "format_version": FORMAT_VERSION, "settings": settings,
            "scene": scene_meta}
    meta = json.loads(json.dumps(meta))                  # as it reads back
    if os.path.isdir(path) and os.listdir(path):
        old = None
        if os.path.exists(os.path.join(path, "zarr.json")):
            try:
                old = dict(zarr.open_group(path, mode="r").attrs).get("wavetensor")
            except Exception:  # a half-created group: treated as absent below
                old = None
        if old is None:
            if _done_chunks(path) or not os.path.exists(os.path.join(path, "zarr.json")):
                raise ValueError(f"store {path!r} exists and is not a wavetensor store: give "
                                 f"a new or empty folder")
        else:
            diff = []
            if old.get("format_version") != FORMAT_VERSION:
                diff.append(f"format_version: {FORMAT_VERSION} here, "
                            f"{old.get('format_version')!r} in the store")
            if old["scene"]["sha256"] != meta["scene"]["sha256"]:
                diff.append(f"scene: {scene_meta['name']!r} ({scene_meta['n_vertices']} "
                            f"vertices) here, {old['scene']['name']!r} "
                            f"({old['scene']['n_vertices']} vertices) in the store")
            diff += _differences(meta["settings"], old["settings"])
            if diff:
                raise ValueError(f"store {path!r} holds a precomputation with other settings ("
                                 + "; ".join(diff) + "): give another --store folder, or "
                                 "delete this one to start over")
            return zarr.open_group(path, mode="r+")
    os.makedirs(path, exist_ok=True)
    g = zarr.open_group(path, mode="w")
    P, chunk = scene_meta["n_vertices"], settings["chunk"]
    for factor, keys, K in (("V", settings["v_keys"], settings["v_budget"]),
                            ("T", settings["t_keys"], settings["t_budget"])):
        for k in keys:
            for what, dt in (("indices", "int32"), ("values", settings["dtype"])):
                g.create_array(f"{factor}/{_node(k)}/{what}", shape=(P, K), dtype=dt,
                               chunks=(min(chunk, max(P, 1)), K), fill_value=0)
    os.makedirs(os.path.join(path, _DONE), exist_ok=True)
    g.attrs["wavetensor"] = meta            # last: the store exists from here on
    return g


def _write_chunk(group, path, result, hook=None):
    s, e = result["start"], result["stop"]
    arrays = result["arrays"]
    for name, a in arrays.items():
        group[name][s:e] = a
    if hook is not None:
        hook("written", result["chunk"])
    tim = result["timing"]
    marker = {"chunk": result["chunk"], "start": s, "stop": e, "sha256": _digest_arrays(arrays),
              "nnz": {k: int(np.count_nonzero(a)) for k, a in arrays.items()
                      if k.endswith("values")},
              "rays": int(tim["rays"]), "seconds": tim["seconds"]}
    write_json(_marker_path(path, result["chunk"]), marker)
    if hook is not None:
        hook("marked", result["chunk"])


def precompute_store(store, scene="knot", *, n=32, families=(("haar", "db3", "db3"),),
                     boundary=DEFAULT_BOUNDARY, v_budget=128, t_budget=128, brdf="glossy",
                     exponent=32.0, size=64, up="y", chunk=None, scheduler=None, workers=None,
                     dtype="float32", epsilon=None, progress=True, _hook=None):
    """Precompute a scene's truncated visibility and transport rows into a zarr store.

    Runs the chunks that the store does not hold yet (all of them for a new store), so
    rerunning the same call after a crash finishes the run; a store made with other settings
    is refused.

    Parameters
    ----------
    store : str or path-like
        The store folder (created if missing).
    scene : Scene or str
        A :class:`~wavetensor.relight.Scene`, ``"knot"`` (built-in, resolution ``size``), a
        PyVista bundled mesh name or a mesh file (``up`` is its up axis).  Names are recorded
        so that :func:`~wavetensor.relight.relight_store` can rebuild the scene.
    n : int
        Cube-map face side, a power of two.
    families : (str, str, str) or sequence of them
        Bases of (V, T, L); with several triples, the rows of every V and T basis named are
        stored (ray casting is shared), e.g. ``[("haar",) * 3, ("haar", "db3", "db3")]``.
    boundary : {"interval", "periodic"}
        Wavelets on each cube face (default: boundary-adapted, as ``wavetensor relight``:
        periodized smooth wavelets lose on smooth maps, docs/interval.md).
    v_budget, t_budget : int or None
        Coefficients kept per vertex (None: all 6 n^2).
    brdf : str or BRDF
        ``lambert``, ``glossy`` or ``blinn`` (with lobe ``exponent``), or a BRDF object.
    exponent : float
        Glossy lobe exponent.
    size : int
        Resolution of the built-in ``knot`` scene.
    up : {"y", "z", "x"}
        Up axis of a mesh file.
    chunk : int, optional
        Vertices per chunk (default :data:`DEFAULT_CHUNK`); part of the settings.
    scheduler : str, optional
        Address of a running Dask scheduler (``tcp://host:8786``); without it a
        ``LocalCluster`` is started.
    workers : int, optional
        Workers of the local cluster (default: the machine's cores, one thread each); 0 runs
        the chunks serially in this process, without Dask.
    dtype : {"float32", "float64"}
        Type of the stored values.
    epsilon : float, optional
        Ray offset (see :func:`~wavetensor.relight.visibility`).
    progress : bool
        Progress bar (chunks, with ETA) on stderr.

    Returns
    -------
    dict
        ``store``, ``scene``, ``vertices``, ``chunks``, ``computed_chunks``,
        ``resumed_chunks`` (already done), ``wall_s``, ``compute_s`` (sum over the computed
        chunks), ``cluster_start_s`` (starting or joining the cluster, within ``run_s``),
        ``rays``, ``rays_per_s`` (rays of this run per wall second after the start),
        ``store_bytes``, ``peak_rss_client_bytes``, ``peak_rss_worker_bytes`` (largest over
        the processes that ran chunks), ``workers``, ``scheduler`` and the store ``digest``.
    """
    from wavetensor.relight._inputs import resolve_brdf, resolve_scene

    t_start = time.perf_counter()
    if dtype not in _DTYPES:
        raise ValueError(f"dtype {dtype!r}: use 'float32' or 'float64'")
    if boundary not in ("periodic", "interval"):
        raise ValueError(f"boundary {boundary!r}: use 'periodic' or 'interval'")
    if isinstance(n, bool) or not isinstance(n, (int, np.integer)) or n < 2 or n & (n - 1):
        raise ValueError(f"n = {n!r}: the cube-map face side must be a power of two >= 2")
    chunk = DEFAULT_CHUNK if chunk is None else chunk
    if isinstance(chunk, bool) or not isinstance(chunk, (int, np.integer)) or chunk < 1:
        raise ValueError(f"chunk = {chunk!r}: give a positive number of vertices per chunk")
    if workers is not None and (isinstance(workers, bool) or not isinstance(workers, int)
                                or workers < 0):
        raise ValueError(f"workers = {workers!r}: give 0 (serial) or a positive count")
    if scheduler is not None and workers is not None:
        raise ValueError("give either scheduler (an existing cluster) or workers (a local "
                         "cluster), not both")
    triples = family_triples(families)
    spec = (scene, int(size) if scene in ("knot", "procedural") else None, up) \
        if isinstance(scene, str) else (None, None, None)
    scene = resolve_scene(scene, size, up)
    brdf_obj = resolve_brdf(brdf, exponent)
    path = os.fspath(store)
    settings = _settings(scene, n, brdf_obj, triples, boundary, v_budget, t_budget, epsilon,
                         chunk, dtype, [brdf, float(exponent)] if isinstance(brdf, str) else None)
    scene_meta = _scene_meta(scene, spec)
    group = _create_or_check(path, settings, scene_meta)
    st = Store(path)
    done = st.done()
    todo = [i for i in range(st.n_chunks) if i not in done]
    cfg = dict(settings, n_vertices=scene.n_vertices, scene_sha256=scene_meta["sha256"],
               brdf_obj=brdf_obj)
    worker_peak, rays, compute_s, pids = {}, 0, 0.0, set()

    def record(res):
        nonlocal rays, compute_s
        _write_chunk(group, path, res, _hook)
        tim = res["timing"]
        rays += tim["rays"]
        compute_s += tim["seconds"]
        worker_peak[tim["pid"]] = max(worker_peak.get(tim["pid"], 0), tim["peak_rss_bytes"])
        pids.add(tim["pid"])

    from wavetensor.relight._precompute import _bar

    t_run = time.perf_counter()
    bar_kw = dict(total=st.n_chunks, initial=len(done), unit="chunk",
                  desc=f"precompute {scene.n_vertices} vtx n={n}")
    start_s = 0.0
    if workers == 0 or not todo:
        mode, n_workers = "serial", 1 if todo else 0
        with _bar(progress, **bar_kw) as bar:
            for i in todo:
                record(_chunk_task(scene, cfg, i))
                bar.update(1)
    else:
        mode, n_workers, start_s = _run_dask(scene, cfg, todo, record, scheduler, workers,
                                             progress, bar_kw)
    run_s = time.perf_counter() - t_run
    st = Store(path)
    return {
        "store": path, "scene": scene.name, "vertices": scene.n_vertices,
        "faces": scene.n_faces, "n": n, "families": [list(t) for t in triples],
        "boundary": boundary, "v_budget": settings["v_budget"], "t_budget": settings["t_budget"],
        "dtype": dtype, "chunk": chunk, "chunks": st.n_chunks, "computed_chunks": len(todo),
        "resumed_chunks": len(done), "complete": st.complete, "scheduler": mode,
        "workers": n_workers, "processes_used": len(pids),
        "wall_s": time.perf_counter() - t_start, "run_s": run_s, "compute_s": compute_s,
        "cluster_start_s": start_s, "rays": rays,
        "rays_per_s": rays / (run_s - start_s) if run_s > start_s and rays else None,
        "store_bytes": st.nbytes(), "peak_rss_client_bytes": _peak_rss(),
        "peak_rss_worker_bytes": max(worker_peak.values()) if worker_peak else None,
        "digest": st.digest() if st.complete else None,
        "wavetensor_version": __version__,
    }


def _run_dask(scene, cfg, todo, record, scheduler, workers, progress, bar_kw):
    """Run the chunks ``todo`` as Dask tasks; ``record`` each result on the client as it
    completes.  Returns (scheduler description, number of workers, seconds to start)."""
    import contextlib
    import logging

    from distributed import Client, LocalCluster, as_completed

    from wavetensor.relight._precompute import _bar

    t0 = time.perf_counter()
    with contextlib.ExitStack() as stack:
        if scheduler is None:
            n_workers = workers or max(1, os.cpu_count() or 1)
            cluster = stack.enter_context(LocalCluster(
                n_workers=n_workers, threads_per_worker=1, processes=True,
                dashboard_address=":0", silence_logs=logging.ERROR))
            client = stack.enter_context(Client(cluster))
            mode = "local"
        else:
            try:
                client = stack.enter_context(Client(scheduler, timeout="20s"))
            except OSError as exc:
                raise ValueError(f"scheduler {scheduler!r}: cannot connect ({exc}); start one "
                                 f"with 'dask scheduler' or leave --scheduler out for a local "
                                 f"cluster") from None
            mode = str(scheduler)
            n_workers = len(client.scheduler_info().get("workers", {}))
        start_s = time.perf_counter() - t0
        scene_f = client.scatter(scene, broadcast=True)
        tag = cfg["scene_sha256"][:12]
        futures = [client.submit(_chunk_task, scene_f, cfg, i, key=f"wt-chunk-{tag}-{i}",
                                 priority=-i, pure=False) for i in todo]
        with _bar(progress, **bar_kw) as bar:
            for fut, res in as_completed(futures, with_results=True):
                record(res)
                fut.release()
                bar.update(1)
        return mode, n_workers, start_s
