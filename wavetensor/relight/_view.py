"""View and mesh options of the relighting jobs: camera, map rotation, exposure, subdivision.

Per-vertex relighting interpolates radiance across each triangle, so a shadow narrower than
the mesh's edges cannot appear (an 8-vertex ground box shows no contact shadow at all).
:func:`check_mesh_detail` warns when the longest edges exceed what the cube map resolves,
and :func:`subdivide_scene` splits every triangle into four, ``levels`` times (trimesh).
"""
from __future__ import annotations

import math
import warnings

import numpy as np

from wavetensor.relight._defaults import MAX_SUBDIVIDE

__all__ = ["CoarseMeshWarning", "check_mesh_detail", "subdivide_scene", "set_camera",
           "rotated_envmap", "SHADOW_PIXELS"]

#: An edge longer than this many cube-map pixels (at the scene's scale) blurs shadows.
SHADOW_PIXELS = 2.0


class CoarseMeshWarning(UserWarning):
    """The mesh's edges are long compared with the shadow detail the cube map resolves."""


def _edges(scene):
    v, f = scene.vertices, scene.faces
    return np.concatenate([np.linalg.norm(v[f[:, i]] - v[f[:, (i + 1) % 3]], axis=1)
                           for i in range(3)])


def shadow_detail(scene, n):
    """The length one shadow feature of the cube map spans at the scene's scale:
    :data:`SHADOW_PIXELS` pixels of angle (π/2)/n each, at the scene's bounding diagonal."""
    diag = float(np.linalg.norm(scene.vertices.max(axis=0) - scene.vertices.min(axis=0)))
    return SHADOW_PIXELS * (math.pi / 2.0) / n * diag


def check_mesh_detail(scene, n, subdivide=0):
    """Warn (:class:`CoarseMeshWarning`) when the longest edges exceed the shadow detail.

    Parameters
    ----------
    scene : Scene
        The (possibly subdivided) scene.
    n : int
        Cube-map face side.
    subdivide : int
        Subdivision levels already applied (named in the message).

    Returns
    -------
    dict
        ``max_edge``, ``shadow_detail`` and ``coarse`` (whether it warned), for the JSON.
    """
    longest = float(_edges(scene).max()) if len(scene.faces) else 0.0
    detail = shadow_detail(scene, n)
    coarse = longest > detail
    if coarse:
        need = max(1, math.ceil(math.log2(longest / detail)))
        warnings.warn(
            f"mesh edges up to {longest:.3g} are long compared with the shadow detail of a "
            f"6x{n}x{n} map ({detail:.3g} at this scene's scale): per-vertex shading will "
            f"blur or miss shadows; subdivide the mesh (subdivide={subdivide + need}, "
            f"--subdivide {subdivide + need})", CoarseMeshWarning, stacklevel=3)
    return {"max_edge": longest, "shadow_detail": detail, "coarse": bool(coarse),
            "subdivide": int(subdivide)}


def subdivide_scene(scene, levels):
    """The scene with every triangle split into four, ``levels`` times (trimesh), same camera.

    Parameters
    ----------
    scene : Scene
        The scene.
    levels : int
        Subdivision levels (0: the scene itself); each multiplies the faces by 4 (at most
        ``MAX_SUBDIVIDE`` = 12 levels and 50 million faces).

    Returns
    -------
    Scene
    """
    from dataclasses import replace

    if isinstance(levels, bool) or not isinstance(levels, (int, np.integer)) or levels < 0:
        raise ValueError(f"subdivide = {levels!r}: give a number of levels >= 0")
    if levels == 0:
        return scene
    if levels > MAX_SUBDIVIDE or len(scene.faces) * 4 ** int(levels) > 50_000_000:
        raise ValueError(f"subdivide = {levels}: {len(scene.faces)} faces would become "
                         f"{len(scene.faces)} x 4^{int(levels)}, over 50,000,000; use fewer "
                         f"levels")
    import trimesh

    v, f = scene.vertices, scene.faces
    for _ in range(int(levels)):
        v, f = trimesh.remesh.subdivide(v, f)
    tm = trimesh.Trimesh(v, f, process=False)
    normals = np.asarray(tm.vertex_normals, dtype=np.float64)
    return replace(scene, vertices=v, faces=f, normals=normals,
                   name=f"{scene.name}+subdivide{int(levels)}")


def set_camera(scene, camera):
    """The scene seen from ``camera``: ``None`` (its own), a :class:`Camera`, or
    ``(elevation, azimuth)`` in degrees around the bounding-box centre (the default camera
    moved there).

    Parameters
    ----------
    scene : Scene
        The scene.
    camera : None, Camera or (float, float)
        The view.

    Returns
    -------
    Scene
    """
    from dataclasses import replace

    from wavetensor.relight._scene import Camera, default_camera

    if camera is None:
        return scene
    if isinstance(camera, Camera):
        return replace(scene, camera=camera)
    try:
        elevation, azimuth = (float(c) for c in camera)
    except (TypeError, ValueError):
        raise ValueError(f"camera = {camera!r}: give (elevation, azimuth) in degrees or a "
                         f"Camera") from None
    if not (math.isfinite(elevation) and math.isfinite(azimuth) and -90 < elevation < 90):
        raise ValueError(f"camera = {camera!r}: elevation must lie in (-90, 90) degrees and "
                         f"both angles be finite")
    cam = default_camera(scene.vertices, elevation=elevation, azimuth=azimuth,
                         image_size=scene.camera.image_size)
    return replace(scene, camera=cam)


def rotated_envmap(L, degrees):
    """The cube map turned by ``degrees`` about the up axis (0: unchanged).

    Parameters
    ----------
    L : ndarray, shape (6, n, n, C)
        The map.
    degrees : float
        Rotation about +Y.

    Returns
    -------
    ndarray
    """
    if not math.isfinite(degrees):
        raise ValueError(f"rotate_env = {degrees!r}: give a finite angle in degrees")
    if degrees % 360 == 0:
        return L
    from wavetensor.relight._precompute import rotate_envmap

    return rotate_envmap(L, degrees)
