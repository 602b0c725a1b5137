"""Per-vertex binary visibility over the cube-map directions, by ray casting.

``V[p, f, r, c] = 1`` when the ray from vertex p (offset along its normal by a small epsilon)
in the direction of cube-map pixel (f, r, c) (see :mod:`wavetensor.relight._envmap`) escapes the
scene, else 0.  Rays are cast with Embree through trimesh's intersector
(``trimesh.ray.ray_pyembree.RayMeshIntersector``, embreex), by its occlusion query on float32
arrays prepared once per call (:func:`_occluded`); without embreex trimesh's pure
Python/numpy intersector is used, with a warning (it is orders of magnitude slower).
"""
from __future__ import annotations

import warnings

import numpy as np

from wavetensor.relight._envmap import cube_directions

__all__ = ["visibility", "make_intersector", "SlowRayCastingWarning", "DEFAULT_EPSILON"]

#: Ray-origin offset along the normal, as a fraction of the scene's bounding-box diagonal.
DEFAULT_EPSILON = 1e-4

#: Rays per Embree call (memory ~ 100 bytes per ray).
_CHUNK_RAYS = 1 << 20


class SlowRayCastingWarning(RuntimeWarning):
    """embreex is missing: visibility falls back to trimesh's slow ray-triangle intersector."""


def _embree_available():
    try:
        import embreex  # noqa: F401
        from trimesh.ray import ray_pyembree  # noqa: F401
    except ImportError:
        return False
    return True


def make_intersector(mesh, backend="auto"):
    """A trimesh ray intersector for ``mesh`` (a trimesh.Trimesh).

    Parameters
    ----------
    backend : {"auto", "embree", "triangle"}
        ``"auto"``: Embree if embreex imports, else the pure-trimesh intersector with a
        :class:`SlowRayCastingWarning`.
    """
    if backend not in ("auto", "embree", "triangle"):
        raise ValueError(f"backend={backend!r}: use 'auto', 'embree' or 'triangle'")
    if backend in ("auto", "embree"):
        if _embree_available():
            from trimesh.ray.ray_pyembree import RayMeshIntersector
            return RayMeshIntersector(mesh)
        if backend == "embree":
            raise ImportError("backend='embree' needs embreex (pip install embreex)")
        warnings.warn("embreex is not installed: ray casting falls back to trimesh's pure "
                      "numpy intersector, which is very slow (pip install embreex)",
                      SlowRayCastingWarning, stacklevel=3)
    try:
        import rtree  # noqa: F401  (trimesh's ray_triangle needs an R-tree)
    except ImportError:
        raise ImportError("ray casting needs embreex (pip install embreex), or rtree for "
                          "trimesh's slow fallback intersector (pip install rtree)") from None
    from trimesh.ray.ray_triangle import RayMeshIntersector
    return RayMeshIntersector(mesh)


def visibility(scene, n, epsilon=DEFAULT_EPSILON, cull_below=True, backend="auto",
               progress=True, chunk_rays=_CHUNK_RAYS, vertices=None, intersector=None):
    """Binary visibility of every cube-map direction from every vertex.

    Parameters
    ----------
    scene : Scene
        The occluding geometry and the vertices (with normals) to test from.
    n : int
        Cube-map face side (power of two).
    epsilon : float
        Offset of the ray origins along the vertex normal, as a fraction of the scene's
        bounding-box diagonal (avoids self-hits on the vertex's own triangles).
    cull_below : bool
        Directions below the vertex's tangent plane (n_p . omega <= 0) are marked 0 without
        casting a ray: the surface itself blocks them for closed meshes, and the transport is 0
        there anyway.  Set False to cast every ray (e.g. for open, one-sided geometry).
    backend : {"auto", "embree", "triangle"}
        See :func:`make_intersector`.
    progress : bool
        Show a tqdm progress bar.
    chunk_rays : int
        Rays per intersector call.
    vertices : array_like of int, optional
        Only these vertex indices (default: all).
    intersector : optional
        A ray intersector of ``scene`` from :func:`make_intersector`, reused across calls
        (building one costs a BVH construction per call otherwise); ``backend`` is then
        ignored.

    Returns
    -------
    ndarray, shape (P, 6, n, n), uint8
    """
    from tqdm.auto import tqdm

    dirs = cube_directions(n).reshape(-1, 3)
    N = len(dirs)
    idx = np.arange(scene.n_vertices) if vertices is None else np.asarray(vertices, np.int64)
    P = len(idx)
    out = np.zeros((P, N), dtype=np.uint8)
    if P == 0:
        return out.reshape(P, 6, n, n)
    eps = float(epsilon) * scene.scale
    isect = intersector if intersector is not None else \
        make_intersector(scene.to_trimesh(), backend)
    origins = scene.vertices[idx] + eps * scene.normals[idx]
    normals = scene.normals[idx]
    fast = _occluded(isect)
    if fast is not None:
        origins32 = np.ascontiguousarray(origins, dtype=np.float32)
        dirs32 = _embree_directions(n)
    per_chunk = max(1, int(chunk_rays) // N)
    with tqdm(total=P, desc=f"visibility n={n}", unit="vtx", disable=not progress,
              leave=False) as bar:
        for s in range(0, P, per_chunk):
            e = min(P, s + per_chunk)
            if cull_below:
                up = normals[s:e] @ dirs.T > 0                   # (chunk, N)
            else:
                up = np.ones((e - s, N), dtype=bool)
            pi, di = np.nonzero(up)
            if len(pi):
                if fast is not None:
                    hit = fast(origins32[s:e][pi], dirs32[di])
                else:
                    hit = isect.intersects_any(origins[s:e][pi], dirs[di])
                out[s + pi, di] = ~hit
            bar.update(e - s)
    return out.reshape(P, 6, n, n)


def _occluded(isect):
    """``hit(origins, directions)`` by Embree's occlusion query (any hit, no closest-hit
    search) on contiguous float32 arrays, for an Embree intersector of trimesh; None for
    another intersector.

    trimesh's ``intersects_any`` asks for the *first* hit of every ray (``rtcIntersect1``),
    converting and normalising the arrays on every call; a ray is blocked when any triangle
    hits it within [0, inf), which ``rtcOccluded1`` answers from the same ray-triangle
    test, stopping at the first hit found: the same answer, about 1.5x faster.  The
    arrays are what trimesh would pass (float32 origins, directions normalised by
    ``trimesh.util.unitize`` of their float32 values), see :func:`_embree_directions`.
    """
    run = getattr(getattr(isect, "_scene", None), "run", None)
    if run is None or type(isect).__module__ != "trimesh.ray.ray_pyembree":
        return None

    def hit(o, d):
        return run(o, d, query="OCCLUDED") != -1
    return hit


_EMBREE_DIRS = {}


def _embree_directions(n):
    """The cube-map directions as trimesh hands them to Embree: ``unitize`` of their float32
    values, as contiguous float32 (cached per n)."""
    got = _EMBREE_DIRS.get(n)
    if got is None:
        from trimesh import util
        d = util.unitize(np.array(cube_directions(n).reshape(-1, 3), dtype=np.float32))
        got = _EMBREE_DIRS[n] = np.ascontiguousarray(d, dtype=np.float32)
    return got
