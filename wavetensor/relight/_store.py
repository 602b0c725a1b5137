"""Precomputation at scale: vertex chunks on Dask into a resumable zarr store (docs/design.md §6, Scale).

A *store* is a folder holding a zarr group:

``V/<basis>/indices``, ``V/<basis>/values``, ``T/<basis>/indices``, ``T/<basis>/values``
    The truncated coefficient rows of visibility and transport, one row per vertex at a fixed
    budget K (shape (P, K); indices int32, increasing along a row; values float32 or float64,
    zero where a row has fewer than K nonzeros), chunked by vertex chunk.
``zarr.json`` attributes ``wavetensor``
    What makes the run reproducible and checkable: the scene (how to rebuild it and the
    SHA-256 of its geometry, normals and camera), the map-independent settings (n, BRDF,
    bases, boundary, budgets, ray offset, chunk size, dtype), the package version, and
    ``sha256``, the digest of that document (:func:`_meta_digest`): an edited setting is
    detected when the store is opened.
``chunks_done/<i>.json``
    One marker per finished chunk, written atomically *after* the chunk's arrays: a chunk
    is part of the store only when its marker exists.  It holds the SHA-256 of the chunk's
    rows of every stored array (:func:`_array_digest`), the chunk's digest over those in
    sorted order of the array names (:func:`_chunk_digest`) and the settings digest.

Format version 2 (docs/design.md §6, Scale: each chunk's digest is recorded with its marker
and verified when read; damage is an error).  Every chunk read for relighting is checked
against its marker (:meth:`Store.read_chunk`), :func:`verify_store` checks them all
(``wavetensor store verify``), and rerunning :func:`precompute_store` checks every marked
chunk and recomputes the damaged ones.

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

import contextlib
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

__all__ = ["FORMAT", "FORMAT_VERSION", "DEFAULT_CHUNK", "CODECS", "DEFAULT_CODEC", "Store",
           "StoreDamageError", "open_store", "precompute_store", "verify_store", "scene_digest",
           "family_triples"]

FORMAT = "wavetensor-store"
#: 3: the chunks' codec is a setting (``codec``, chosen by measurement: see :data:`CODECS` and
#: ``benchmarks/bench_codecs.py``), per-array chunk digests in the markers and a digest of the
#: settings document (since 2).  Stores of formats 1 and 2 are refused: precompute again.
FORMAT_VERSION = 3
#: What changed in each format version (the refusal of an old store names it).
_FORMAT_CHANGES = {1: "one digest per chunk, none of the settings",
                   2: "chunks compressed with zarr's default zstd, not recorded"}
#: Vertices per chunk (one Dask task, one zarr chunk, one marker).
DEFAULT_CHUNK = 2048
_DONE = "chunks_done"
_DTYPES = ("float32", "float64")


#: The chunk codecs a store can be written with (``codec=``); every one is lossless, and the
#: rows, digests and relit results do not depend on it.  Measured on the rows of the 12 k knot
#: store at n = 32 (benchmarks/results/codecs.json; sizes per vertex, reads per chunk of the
#: four arrays a Haar frame reads, decoded and digested):
#: plain ``lz4`` (numcodecs' LZ4, outside the zarr 3 specification: zarr warns on every open)
#: is measured there too but not offered: larger than blosc-lz4 and slower to read.
CODECS = ("blosc-lz4", "zstd", "none")
#: The default: the fastest to read among the compressed ones (docs/scale.md, "The store").
DEFAULT_CODEC = "blosc-lz4"


def _codec_kwargs(codec):
    """``create_array`` keyword arguments of a store codec (zarr 3 codecs)."""
    from zarr.codecs import BloscCodec, ZstdCodec

    if codec == "none":
        return {"compressors": None}
    if codec == "zstd":
        return {"compressors": ZstdCodec(level=0)}            # zarr's default, format 2's
    if codec == "blosc-lz4":
        # byte shuffle groups the bytes of equal significance of the int32 indices and
        # float32 values; lz4 decodes them at memory speed
        return {"compressors": BloscCodec(cname="lz4", clevel=5, shuffle="shuffle")}
    if codec == "lz4":                         # measured (benchmarks/bench_codecs.py) only
        import warnings

        from zarr.codecs.numcodecs import LZ4
        with warnings.catch_warnings():        # "not in the Zarr 3 specification"
            warnings.simplefilter("ignore")
            return {"compressors": LZ4()}
    raise ValueError(f"codec {codec!r}: use one of {', '.join(CODECS)}")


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
        h.update(a.reshape(-1).view(np.uint8))     # the bytes of a.tobytes(), not copied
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
# digests (format 2)
# ---------------------------------------------------------------------------------------------
class StoreDamageError(ValueError):
    """A store whose data or settings do not match the digests recorded with them: a chunk
    file deleted, changed or swapped, a marker missing or edited, the settings edited.  The
    fix is to rerun ``wavetensor precompute`` with the arguments the store was made with: it
    verifies every chunk and recomputes the damaged ones."""


_META_FIELDS = ("format", "format_version", "settings", "scene")


def _meta_digest(meta):
    """SHA-256 of the store's settings document: the canonical JSON (sorted keys, no spaces)
    of its ``format``, ``format_version``, ``settings`` and ``scene``."""
    doc = {k: meta.get(k) for k in _META_FIELDS}
    return hashlib.sha256(json.dumps(doc, sort_keys=True, separators=(",", ":"))
                          .encode()).hexdigest()


def _array_digest(name, s, e, a):
    """SHA-256 of the rows ``s:e`` of the stored array ``name``: the header line
    ``"<name> rows <s>:<e> <dtype> <shape>\\n"`` then the C-order bytes of the rows."""
    a = np.ascontiguousarray(a)
    h = hashlib.sha256(f"{name} rows {s}:{e} {a.dtype.str} {a.shape}\n".encode())
    h.update(a.reshape(-1).view(np.uint8))         # the bytes of a.tobytes(), not copied
    return h.hexdigest()


def _chunk_digest(i, s, e, array_digests):
    """SHA-256 of chunk ``i``: the line ``"wavetensor-store chunk <i> rows <s>:<e>\\n"`` then
    one line ``"<name> <array digest>\\n"`` per stored array, in sorted order of the names
    (``T/...`` before ``V/...``; ``indices`` before ``values``)."""
    h = hashlib.sha256(f"{FORMAT} chunk {i} rows {s}:{e}\n".encode())
    for name in sorted(array_digests):
        h.update(f"{name} {array_digests[name]}\n".encode())
    return h.hexdigest()


def _rerun_hint(path, what="recompute the damaged chunks"):
    return (f"rerun 'wavetensor precompute' with the arguments the store was made with (same "
            f"--store {path}) to {what}")


# ---------------------------------------------------------------------------------------------
# reading
# ---------------------------------------------------------------------------------------------
class Store:
    """A precomputed store, opened for reading (:func:`open_store`).

    Opening checks the settings document against its recorded digest
    (:class:`StoreDamageError` if it was edited); :meth:`read_chunk` checks every chunk it
    reads against the digests in the chunk's marker.

    Attributes
    ----------
    path : str
    meta : dict
        The ``wavetensor`` attributes (settings, scene, version, digest).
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
        meta = _check_meta(self.path, dict(self._group.attrs).get("wavetensor"))
        self.meta = meta
        self._markers = {}
        try:
            s = meta["settings"]
            self.n = int(s["n"])
            self.N = 6 * self.n * self.n
            self.n_vertices = int(meta["scene"]["n_vertices"])
            self.chunk = int(s["chunk"])
            self.n_chunks = -(-self.n_vertices // self.chunk)
        except (KeyError, TypeError, ValueError, ZeroDivisionError) as exc:
            raise StoreDamageError(f"store {self.path!r}: its settings document is not "
                                   f"readable ({type(exc).__name__}: {exc}); "
                                   f"{_rerun_hint(self.path, 'restore it')}") from None

    @property
    def settings(self):
        return self.meta["settings"]

    def done(self):
        """Indices of the chunks whose marker exists."""
        return {i for i in _done_chunks(self.path) if i < self.n_chunks}

    @property
    def complete(self):
        return len(self.done()) == self.n_chunks

    def check_complete(self):
        """Raise ``ValueError`` unless every chunk has its marker (:class:`StoreDamageError`
        when none has: every marker deleted)."""
        k = len(self.done())
        if k == 0 and self.n_chunks:
            raise StoreDamageError(
                f"store {self.path!r} has no chunk markers ({_DONE}/ is missing or empty): "
                f"none of its {self.n_chunks} chunks can be checked, so none is used; "
                f"{_rerun_hint(self.path, 'recompute them')}")
        if k != self.n_chunks:
            missing = sorted(set(range(self.n_chunks)) - self.done())
            raise ValueError(f"store {self.path!r} is incomplete: {k} of {self.n_chunks} chunks "
                             f"done (no marker for chunk{'s' if len(missing) > 1 else ''} "
                             f"{_list(missing)}); rerun the same 'wavetensor precompute' "
                             f"command to finish it")

    def chunk_range(self, i):
        return i * self.chunk, min(self.n_vertices, (i + 1) * self.chunk)

    def array(self, factor, key, what):
        """The zarr array ``factor/key/what`` (``what``: ``indices`` or ``values``), its
        shape, type and chunking checked against the settings."""
        name = f"{factor}/{_node(key)}/{what}"
        cache = self.__dict__.setdefault("_arrays", {})
        if name in cache:       # opening a node reads its metadata from disk: once per store
            return cache[name]
        have = self.settings["v_keys"] if factor == "V" else self.settings["t_keys"]
        if key not in have:
            raise ValueError(f"store {self.path!r} has no {factor} rows in {key!r} (it holds "
                             f"{', '.join(have)})")
        try:
            arr = self._group[name]
        except KeyError:
            raise StoreDamageError(f"store {self.path!r}: the array {name} its settings name "
                                   f"is missing; precompute the store again (delete the "
                                   f"folder first)") from None
        K = self.settings["v_budget" if factor == "V" else "t_budget"]
        want = ((self.n_vertices, K), np.dtype("int32" if what == "indices"
                                               else self.settings["dtype"]),
                (min(self.chunk, max(self.n_vertices, 1)), K))
        got = (tuple(arr.shape), np.dtype(arr.dtype), tuple(arr.chunks))
        if got != want:
            raise StoreDamageError(f"store {self.path!r}: array {name} has shape, type and "
                                   f"chunks {got[0]}, {got[1]}, {got[2]}, its settings say "
                                   f"{want[0]}, {want[1]}, {want[2]} (its metadata was "
                                   f"edited); precompute the store again (delete the folder "
                                   f"first)")
        cache[name] = arr
        return arr

    def _names(self):
        s = self.settings
        return [f"{f}/{_node(k)}/{w}" for f, keys in (("V", s["v_keys"]), ("T", s["t_keys"]))
                for k in keys for w in ("indices", "values")]

    def _array_of(self, name):
        factor, node, what = name.split("/")
        keys = self.settings["v_keys"] if factor == "V" else self.settings["t_keys"]
        return self.array(factor, next(k for k in keys if _node(k) == node), what)

    def marker_problem(self, i):
        """``(marker, None)`` for chunk ``i``'s marker if it is present and consistent (its
        chunk, vertex range, settings digest, arrays and digest), else ``(None, problem)``."""
        if i in self._markers:
            return self._markers[i], None
        where = os.path.relpath(_marker_path(self.path, i), self.path)
        try:
            m = _read_marker(self.path, i)
        except FileNotFoundError:
            return None, f"no marker ({where} is missing)"
        except (OSError, ValueError) as exc:
            return None, f"marker {where} is unreadable ({exc})"
        s, e = self.chunk_range(i)
        arrays = m.get("arrays") if isinstance(m, dict) else None
        if not isinstance(m, dict) or not isinstance(arrays, dict):
            return None, f"marker {where} is not a format-{FORMAT_VERSION} marker"
        if m.get("chunk") != i or m.get("start") != s or m.get("stop") != e:
            return None, (f"marker {where} is for chunk {m.get('chunk')!r} (vertices "
                          f"{m.get('start')!r}:{m.get('stop')!r}), not chunk {i} ({s}:{e})")
        if m.get("settings_sha256") != self.meta["sha256"]:
            return None, f"marker {where} was written with other settings"
        if sorted(arrays) != sorted(self._names()) or \
                m.get("sha256") != _chunk_digest(i, s, e, arrays):
            return None, f"marker {where} was edited (its digests do not add up)"
        self._markers[i] = m
        return m, None

    def _check_rows(self, i, names):
        """``(rows by name, problem or None)``: the rows of chunk ``i`` of the arrays
        ``names``, each checked against its digest in the chunk's marker."""
        m, problem = self.marker_problem(i)
        if problem is not None:
            return None, problem
        s, e = self.chunk_range(i)
        rows = {}
        for name in names:
            try:
                a = self._read_rows(name, i, s, e)
            except StoreDamageError:
                raise
            except Exception as exc:  # zarr/numcodecs: a corrupt or truncated chunk file
                return None, f"{name} cannot be read ({type(exc).__name__}: {exc})"
            if _array_digest(name, s, e, a) != m["arrays"][name]:
                return None, (f"{name} does not match its digest (a chunk file was "
                              f"deleted, changed or swapped)")
            rows[name] = a
        return rows, None

    def _read_rows(self, name, i, s, e):
        """Rows ``s:e`` (chunk ``i``) of the stored array ``name``.

        Where the array is laid out as this module writes it (zarr 3, the default chunk key
        encoding, one chunk per vertex chunk across the whole row, little-endian bytes then
        blosc, zstd or nothing) the chunk file is read and decoded directly: 4-5x faster than
        zarr's read of the same chunk (its async pipeline costs about 2-3 ms per array and
        call here), which bounds the streamed frame.  A missing file reads as the fill value
        (zeros), as zarr reads it; anything else goes through zarr.
        """
        fast = self.__dict__.setdefault("_direct", {})
        if name not in fast:
            fast[name] = _direct_decoder(self._array_of(name))
        how = fast[name]
        if how is None:
            return self._array_of(name)[s:e]
        decode, dtype, shape = how
        try:
            with open(os.path.join(self.path, *name.split("/"), "c", str(i), "0"), "rb") as fh:
                raw = fh.read()
        except FileNotFoundError:
            return np.zeros((e - s, shape[1]), dtype)
        buf = decode(raw)
        if len(buf) != shape[0] * shape[1] * dtype.itemsize:
            raise ValueError(f"chunk file of {len(buf)} bytes decoded, "
                             f"{shape[0] * shape[1] * dtype.itemsize} expected")
        return np.frombuffer(buf, dtype).reshape(shape)[:e - s]

    def _damaged(self, i, problem):
        s, e = self.chunk_range(i)
        return StoreDamageError(f"store {self.path!r}: chunk {i} (vertices {s}:{e}) is "
                                f"damaged: {problem}; {_rerun_hint(self.path)} "
                                f"('wavetensor store verify {self.path}' lists them)")

    def read_chunk(self, i, v_key, t_key):
        """``(start, stop, (V indices, V values), (T indices, T values))`` of chunk ``i``,
        checked against the digests of its marker (:class:`StoreDamageError` if they differ:
        damaged data is never returned)."""
        names = [f"{f}/{_node(k)}/{w}" for f, k in (("V", v_key), ("T", t_key))
                 for w in ("indices", "values")]
        for f, k in (("V", v_key), ("T", t_key)):
            self.array(f, k, "indices")                 # an unknown basis: a clear error
        rows, problem = self._check_rows(i, names)
        if problem is not None:
            raise self._damaged(i, problem)
        s, e = self.chunk_range(i)
        return s, e, (rows[names[0]], rows[names[1]]), (rows[names[2]], rows[names[3]])

    def check_chunk(self, i):
        """None if chunk ``i`` (every array, and its marker) matches its digests, else a
        sentence saying what is wrong."""
        return self._check_rows(i, self._names())[1]

    def chunk_digest(self, i):
        """SHA-256 of chunk ``i`` as stored (recomputed from the arrays, see
        :func:`_chunk_digest`)."""
        s, e = self.chunk_range(i)
        return _chunk_digest(i, s, e, {name: _array_digest(name, s, e, self._array_of(name)[s:e])
                                       for name in self._names()})

    def problems(self, progress=False):
        """``[(chunk, problem)]`` of every chunk that is missing its marker or does not match
        it (all chunks are read; ``progress``: a bar on stderr)."""
        from wavetensor.relight._precompute import _bar

        out = []
        with _bar(progress, total=self.n_chunks, unit="chunk", desc="verify store") as bar:
            for i in range(self.n_chunks):
                p = self.check_chunk(i)
                if p is not None:
                    out.append((i, p))
                bar.update(1)
        return out

    def verify(self):
        """Check every chunk against its marker; returns the number of chunks checked, raises
        :class:`StoreDamageError` naming the first bad or missing one."""
        self.check_complete()
        for i, p in self.problems():
            raise self._damaged(i, p)
        return self.n_chunks

    def digest(self):
        """SHA-256 of the settings (all but the codec) and of every chunk's digest, in order:
        equal digests mean equal rows, whatever the codec (see :meth:`verify` for the data
        against the markers)."""
        self.check_complete()
        # the codec only changes how the same rows are compressed: not part of the content
        content = {k: v for k, v in self.settings.items() if k != "codec"}
        h = hashlib.sha256(json.dumps(content, sort_keys=True).encode())
        h.update(self.meta["scene"]["sha256"].encode())
        for i in range(self.n_chunks):
            m, problem = self.marker_problem(i)
            if problem is not None:
                raise self._damaged(i, problem)
            h.update(m["sha256"].encode())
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


def _direct_decoder(arr):
    """``(decode, dtype, chunk shape)`` for reading the chunk files of the zarr array ``arr``
    directly, or None where its layout is not the one :func:`_create_or_check` writes (then
    zarr reads it)."""
    import numcodecs

    try:
        meta = arr.metadata.to_dict()
        codecs = [c["name"] for c in meta["codecs"]]
        first = meta["codecs"][0].get("configuration", {})
        key = meta["chunk_key_encoding"]
        shape = tuple(meta["chunk_grid"]["configuration"]["chunk_shape"])
    except (AttributeError, KeyError, IndexError, TypeError):
        return None
    dtype = np.dtype(arr.dtype).newbyteorder("<")
    if codecs[0] != "bytes" or first.get("endian", "little") != "little" \
            or key.get("name") != "default" \
            or key.get("configuration", {}).get("separator", "/") != "/" \
            or len(shape) != 2 or shape[1] != arr.shape[1] or dtype.kind not in "if":
        return None
    rest = codecs[1:]
    if rest == []:
        return (bytes, dtype, shape)
    if rest == ["blosc"]:
        return (numcodecs.Blosc().decode, dtype, shape)     # blosc frames describe themselves
    if rest == ["zstd"]:
        return (numcodecs.Zstd().decode, dtype, shape)
    return None


def _list(items, limit=8):
    items = list(items)
    text = ", ".join(map(str, items[:limit]))
    return text + (f", ... ({len(items)} in all)" if len(items) > limit else "")


def _old_format(path, version):
    was = _FORMAT_CHANGES.get(version)
    return (f"store {path!r} has format version {version!r}; this wavetensor reads format "
            f"{FORMAT_VERSION} (the chunk codec recorded in the settings since format 3, "
            f"per-array chunk digests and a settings digest since format 2"
            + (f"; format {version}: {was}" if was else "")
            + "): rerun 'wavetensor precompute' into a new --store folder (or delete this "
            "one first) to precompute it again")


def _check_meta(path, meta):
    """The store's ``wavetensor`` attributes, checked: the format, its version and the
    settings digest (:class:`StoreDamageError` if the document was edited)."""
    if not isinstance(meta, dict) or meta.get("format") != FORMAT:
        raise ValueError(f"store {path!r} holds no wavetensor precomputation")
    if meta.get("format_version") != FORMAT_VERSION:
        raise ValueError(_old_format(path, meta.get("format_version")))
    if meta.get("sha256") != _meta_digest(meta):
        raise StoreDamageError(
            f"store {path!r}: its settings were edited (the 'wavetensor' attributes in "
            f"{os.path.join(path, 'zarr.json')} no longer match the SHA-256 recorded with "
            f"them; a changed setting such as n would relight to a wrong result); "
            f"{_rerun_hint(path, 'restore them')}")
    return meta


def verify_store(path, progress=False):
    """Check a store: its settings against their digest, every chunk's arrays against the
    digests in its marker (every chunk is read).

    What ``wavetensor store verify DIR`` runs.

    Parameters
    ----------
    path : str or path-like
    progress : bool
        Progress bar (chunks) on stderr.

    Returns
    -------
    dict
        ``store``, ``ok`` (settings intact and every chunk present and matching),
        ``chunks``, ``verified`` (chunks that match), ``problems``: one
        ``{"chunk", "vertices", "problem"}`` per bad or missing chunk (``chunk`` None for
        the settings), and ``fix`` (what to run) when not ``ok``.

    Raises
    ------
    ValueError
        The folder is not a store, or a store of another format version.
    """
    path = os.fspath(path)
    try:
        st = Store(path)
        found = [(i, list(st.chunk_range(i)), p) for i, p in st.problems(progress)]
        n_chunks = st.n_chunks
    except StoreDamageError as exc:
        found, n_chunks = [(None, None, str(exc))], None
    problems = [{"chunk": i, "vertices": v, "problem": p} for i, v, p in found]
    ok = not problems
    doc = {"store": path, "ok": ok, "chunks": n_chunks,
           "verified": None if n_chunks is None else n_chunks - len(problems),
           "problems": problems}
    if not ok:
        doc["fix"] = _rerun_hint(path, "restore the settings" if n_chunks is None
                                 else "recompute the bad or missing chunks")
    return doc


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


class _SceneSpec:
    """A built-in scene as Dask workers receive it: its spec (``resolve_scene``'s arguments)
    and digest, a few bytes instead of the pickled arrays (27 MB at 300 k vertices, which the
    client held twice while scattering).  Each worker builds it once (:func:`_worker_scene`)
    and checks it against the digest."""

    def __init__(self, spec, digest):
        self.spec, self.digest = tuple(spec), digest


_WORKER_SCENE = {}


def _worker_scene(scene):
    """The scene itself, or the one a :class:`_SceneSpec` names, built once per process."""
    if not isinstance(scene, _SceneSpec):
        return scene
    key = (scene.spec, scene.digest)
    got = _WORKER_SCENE.get(key)
    if got is None:
        from wavetensor.relight._inputs import resolve_scene

        got = resolve_scene(*scene.spec)
        if scene_digest(got) != scene.digest:
            raise ValueError(f"scene {scene.spec!r} built on this worker differs from the "
                             f"client's (digest {scene.digest[:12]}): are the workers "
                             f"running the same wavetensor version?")
        _WORKER_SCENE.clear()
        _WORKER_SCENE[key] = got
    return got


def _chunk_task(scene, cfg, i):
    """Compute chunk ``i``: the fixed-width rows of every stored basis (``cfg`` from
    :func:`_config`); returns ``{"chunk", "start", "stop", "arrays", "timing"}``.  ``scene``
    is a Scene or a :class:`_SceneSpec`."""
    from wavetensor.relight._precompute import encode_batches

    t0, c0 = time.perf_counter(), time.process_time()
    scene = _worker_scene(scene)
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
    tim["cpu_s"] = time.process_time() - c0        # this process, all its threads
    tim["peak_rss_bytes"] = _peak_rss()
    tim["pid"] = os.getpid()
    return {"chunk": i, "start": s, "stop": e, "arrays": arrays, "timing": tim}


# ---------------------------------------------------------------------------------------------
# writing
# ---------------------------------------------------------------------------------------------
def _settings(scene, n, brdf, triples, boundary, v_budget, t_budget, epsilon, chunk, dtype,
              brdf_spec=None, codec=DEFAULT_CODEC):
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
        "chunk": int(chunk), "dtype": dtype, "codec": codec,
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
    precomputation (refusing one from other settings).  An edited settings document whose
    recorded digest is this command's is rewritten (repaired).  Returns (the zarr group, the
    settings digest, whether the settings were repaired)."""
    import zarr

    meta = {"format": FORMAT, "format_version": FORMAT_VERSION, "settings": settings,
            "scene": scene_meta}
    meta = json.loads(json.dumps(meta))                  # as it reads back
    meta["sha256"] = _meta_digest(meta)
    if os.path.isdir(path) and os.listdir(path):
        old = None
        if os.path.exists(os.path.join(path, "zarr.json")):
            try:
                old = dict(zarr.open_group(path, mode="r").attrs).get("wavetensor")
            except Exception:  # a half-created group: treated as absent below
                old = None
        if not isinstance(old, dict) or old.get("format") != FORMAT:
            if _done_chunks(path) or not os.path.exists(os.path.join(path, "zarr.json")):
                raise ValueError(f"store {path!r} exists and is not a wavetensor store: give "
                                 f"a new or empty folder")
        else:
            if old.get("format_version") != FORMAT_VERSION:
                raise ValueError(_old_format(path, old.get("format_version")))
            intact = old.get("sha256") == _meta_digest(old)
            if not intact and old.get("sha256") == meta["sha256"]:
                g = zarr.open_group(path, mode="r+")   # edited: this command's are the
                g.attrs["wavetensor"] = meta           # recorded settings, restore them
                os.makedirs(os.path.join(path, _DONE), exist_ok=True)
                return g, meta["sha256"], True
            diff = []
            if old.get("scene", {}).get("sha256") != meta["scene"]["sha256"]:
                sc = old.get("scene", {})
                diff.append(f"scene: {scene_meta['name']!r} ({scene_meta['n_vertices']} "
                            f"vertices) here, {sc.get('name')!r} "
                            f"({sc.get('n_vertices')} vertices) in the store")
            diff += _differences(meta["settings"], old.get("settings") or {})
            if not intact:
                raise StoreDamageError(
                    f"store {path!r}: its settings were edited (they no longer match the "
                    f"SHA-256 recorded with them), and this command's settings are not the "
                    f"recorded ones either ({'; '.join(diff) or 'the digest was edited'}): "
                    f"rerun with the arguments the store was made with, or delete the "
                    f"folder to start over")
            if diff:
                raise ValueError(f"store {path!r} holds a precomputation with other settings ("
                                 + "; ".join(diff) + "): give another --store folder, or "
                                 "delete this one to start over")
            os.makedirs(os.path.join(path, _DONE), exist_ok=True)   # markers deleted
            return zarr.open_group(path, mode="r+"), meta["sha256"], False
    os.makedirs(path, exist_ok=True)
    g = zarr.open_group(path, mode="w")
    P, chunk = scene_meta["n_vertices"], settings["chunk"]
    for factor, keys, K in (("V", settings["v_keys"], settings["v_budget"]),
                            ("T", settings["t_keys"], settings["t_budget"])):
        for k in keys:
            for what, dt in (("indices", "int32"), ("values", settings["dtype"])):
                g.create_array(f"{factor}/{_node(k)}/{what}", shape=(P, K), dtype=dt,
                               chunks=(min(chunk, max(P, 1)), K), fill_value=0,
                               **_codec_kwargs(settings["codec"]))
    os.makedirs(os.path.join(path, _DONE), exist_ok=True)
    g.attrs["wavetensor"] = meta            # last: the store exists from here on
    return g, meta["sha256"], False


def _write_chunk(group, path, result, settings_sha256, hook=None):
    """Write a chunk's arrays, then its marker (format 2): the chunk, its vertex range, the
    settings digest, the SHA-256 of each array's rows (:func:`_array_digest`) and of the
    chunk (:func:`_chunk_digest`), non-zero counts, rays and seconds."""
    i, s, e = result["chunk"], result["start"], result["stop"]
    arrays = result["arrays"]
    for name, a in arrays.items():
        group[name][s:e] = a
    if hook is not None:
        hook("written", i)
    tim = result["timing"]
    digests = {name: _array_digest(name, s, e, a) for name, a in sorted(arrays.items())}
    marker = {"format_version": FORMAT_VERSION, "chunk": i, "start": s, "stop": e,
              "settings_sha256": settings_sha256, "sha256": _chunk_digest(i, s, e, digests),
              "arrays": digests,
              "nnz": {k: int(np.count_nonzero(a)) for k, a in arrays.items()
                      if k.endswith("values")},
              "rays": int(tim["rays"]), "seconds": tim["seconds"],
              "cpu_seconds": tim.get("cpu_s")}
    write_json(_marker_path(path, i), marker)
    if hook is not None:
        hook("marked", i)


def precompute_store(store, scene="knot", *, n=32, families=(("haar", "db3", "db3"),),
                     boundary=DEFAULT_BOUNDARY, v_budget=128, t_budget=128, brdf="glossy",
                     exponent=32.0, size=64, up="y", chunk=None, scheduler=None, workers=None,
                     dtype="float32", codec=None, epsilon=None, progress=True, _hook=None):
    """Precompute a scene's truncated visibility and transport rows into a zarr store.

    Runs the chunks that the store does not hold yet (all of them for a new store), so
    rerunning the same call after a crash finishes the run; a store made with other settings
    is refused.  On an existing store every marked chunk is first checked against its marker
    and the damaged ones (a chunk file deleted, changed or swapped) are recomputed; an edited
    settings document whose recorded digest is this call's settings is restored.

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
    codec : {"blosc-lz4", "zstd", "lz4", "none"}, optional
        Compression of the chunks (default :data:`DEFAULT_CODEC`, chosen by measurement:
        docs/scale.md); part of the settings.  Lossless: the rows, the markers and
        :meth:`Store.digest` do not depend on it.
    epsilon : float, optional
        Ray offset (see :func:`~wavetensor.relight.visibility`).
    progress : bool
        Progress bar (chunks, with ETA) on stderr.

    Returns
    -------
    dict
        ``store``, ``scene``, ``vertices``, ``chunks``, ``computed_chunks``,
        ``resumed_chunks`` (already done and verified), ``repaired_chunks`` (marked but
        damaged, recomputed; ``damaged`` says what was wrong with each),
        ``settings_repaired`` (the settings document was restored), ``wall_s``,
        ``compute_s`` (sum over the computed chunks), ``compute_cpu_s`` (the CPU time of
        the processes that ran them, over those chunks), ``client_cpu_s`` (this process, over
        the run), ``cluster_start_s`` (starting or joining the cluster, within ``run_s``),
        ``rays``, ``rays_per_s`` (rays of this run per wall second after the start),
        ``rays_per_cpu_s`` (per CPU second of the chunks: what the load of other jobs on
        the machine changes least),
        ``store_bytes``, ``peak_rss_client_bytes``, ``peak_rss_worker_bytes`` (largest over
        the processes that ran chunks), ``workers``, ``scheduler`` and the store ``digest``.
    """
    from wavetensor.relight._inputs import resolve_brdf, resolve_scene

    t_start = time.perf_counter()
    if dtype not in _DTYPES:
        raise ValueError(f"dtype {dtype!r}: use 'float32' or 'float64'")
    codec = DEFAULT_CODEC if codec is None else codec
    if codec not in CODECS:
        raise ValueError(f"codec {codec!r}: use one of {', '.join(CODECS)}")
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
                         chunk, dtype, [brdf, float(exponent)] if isinstance(brdf, str) else None,
                         codec)
    scene_meta = _scene_meta(scene, spec)
    group, settings_sha256, settings_repaired = _create_or_check(path, settings, scene_meta)
    st = Store(path)
    done, damaged = _verify_done(st)
    todo = [i for i in range(st.n_chunks) if i not in done]
    cfg = dict(settings, n_vertices=scene.n_vertices, scene_sha256=scene_meta["sha256"],
               brdf_obj=brdf_obj)
    worker_peak, rays, compute_s, cpu_s, pids = {}, 0, 0.0, 0.0, set()

    def record(res):
        nonlocal rays, compute_s, cpu_s
        _write_chunk(group, path, res, settings_sha256, _hook)
        tim = res["timing"]
        rays += tim["rays"]
        compute_s += tim["seconds"]
        cpu_s += tim.get("cpu_s") or 0.0
        worker_peak[tim["pid"]] = max(worker_peak.get(tim["pid"], 0), tim["peak_rss_bytes"])
        pids.add(tim["pid"])

    from wavetensor.relight._precompute import _bar

    t_run, c_run = time.perf_counter(), time.process_time()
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
        # a built-in scene is rebuilt by each worker from its spec (and checked against its
        # digest); only a Scene object or a mesh file is scattered as arrays
        shipped = _SceneSpec(spec, scene_meta["sha256"]) if spec[0] in ("knot", "procedural") \
            else scene
        if isinstance(shipped, _SceneSpec):
            scene = None                    # the client no longer needs the geometry
        mode, n_workers, start_s = _run_dask(shipped, cfg, todo, record, scheduler, workers,
                                             progress, bar_kw)
    run_s = time.perf_counter() - t_run
    client_cpu_s = time.process_time() - c_run
    st = Store(path)
    return {
        "store": path, "scene": scene_meta["name"], "vertices": scene_meta["n_vertices"],
        "faces": scene_meta["n_faces"], "n": n, "families": [list(t) for t in triples],
        "boundary": boundary, "v_budget": settings["v_budget"], "t_budget": settings["t_budget"],
        "dtype": dtype, "codec": codec, "chunk": chunk, "chunks": st.n_chunks, "computed_chunks": len(todo),
        "resumed_chunks": len(done), "repaired_chunks": len(damaged),
        "damaged": [{"chunk": i, "problem": p} for i, p in sorted(damaged.items())],
        "settings_repaired": settings_repaired, "complete": st.complete, "scheduler": mode,
        "workers": n_workers, "processes_used": len(pids),
        "wall_s": time.perf_counter() - t_start, "run_s": run_s, "compute_s": compute_s,
        "cluster_start_s": start_s, "rays": rays,
        "rays_per_s": rays / (run_s - start_s) if run_s > start_s and rays else None,
        "compute_cpu_s": cpu_s, "client_cpu_s": client_cpu_s,
        "rays_per_cpu_s": rays / cpu_s if cpu_s > 0 and rays else None,
        "store_bytes": st.nbytes(), "peak_rss_client_bytes": _peak_rss(),
        "peak_rss_worker_bytes": max(worker_peak.values()) if worker_peak else None,
        "digest": st.digest() if st.complete else None,
        "wavetensor_version": __version__,
    }


def _verify_done(st):
    """Check every marked chunk of an existing store against its marker; remove the marker of
    each damaged one (so that it is recomputed, and a run killed meanwhile leaves it
    unmarked).  Returns (indices of the intact chunks, {damaged chunk: problem})."""
    done, damaged = set(), {}
    for i in sorted(st.done()):
        problem = st.check_chunk(i)
        if problem is None:
            done.add(i)
        else:
            damaged[i] = problem
            with contextlib.suppress(FileNotFoundError):
                os.remove(_marker_path(st.path, i))
    return done, damaged


def _run_dask(scene, cfg, todo, record, scheduler, workers, progress, bar_kw):
    """Run the chunks ``todo`` as Dask tasks; ``record`` each result on the client as it
    completes.  Returns (scheduler description, number of workers, seconds to start)."""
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
        scene_f = scene if isinstance(scene, _SceneSpec) else \
            client.scatter(scene, broadcast=True)
        tag = cfg["scene_sha256"][:12]
        futures = [client.submit(_chunk_task, scene_f, cfg, i, key=f"wt-chunk-{tag}-{i}",
                                 priority=-i, pure=False) for i in todo]
        with _bar(progress, **bar_kw) as bar:
            for fut, res in as_completed(futures, with_results=True):
                record(res)
                fut.release()
                bar.update(1)
        return mode, n_workers, start_s
