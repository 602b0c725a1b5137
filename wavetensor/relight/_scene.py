"""Scenes for relighting: a triangle mesh with per-vertex normals and a camera.

World space is right-handed with +Y up (the cube-map convention of :mod:`wavetensor.relight._envmap`).
Meshes come from files (through trimesh: .obj, .ply, .stl, .off, .glb), from the meshes bundled
inside the PyVista wheel (no download), or from a procedural built-in that shadows itself (a
torus knot hovering just above a ground plane).  Every scene is normalised to a unit bounding
box (longest side 1, centred on the origin) unless asked otherwise.
"""
from __future__ import annotations

import os
from dataclasses import dataclass, field

import numpy as np

from wavetensor._validation import check_input_file
from wavetensor.relight._defaults import IMAGE_SIZE, MAX_KNOT_SIZE

__all__ = ["Camera", "Scene", "PYVISTA_MESHES", "load_scene", "procedural_scene",
           "default_camera"]

#: Meshes that ship inside the PyVista wheel (``pyvista.examples.load_<name>``): usable offline.
PYVISTA_MESHES = ("airplane", "ant", "nut", "sphere", "globe")

_MESH_EXT = (".obj", ".ply", ".stl", ".off", ".glb", ".gltf")
_UP_ROTATIONS = {
    "y": np.eye(3),
    "z": np.array([[1.0, 0, 0], [0, 0, 1], [0, -1, 0]]),     # +Z -> +Y, +Y -> -Z
    "x": np.array([[0.0, -1, 0], [1, 0, 0], [0, 0, 1]]),     # +X -> +Y
}


def _unit(v, axis=-1):
    v = np.asarray(v, dtype=np.float64)
    nrm = np.linalg.norm(v, axis=axis, keepdims=True)
    return v / np.where(nrm > 0, nrm, 1.0)


@dataclass
class Camera:
    """A pinhole camera.

    Attributes
    ----------
    position, focal_point : (3,) float
        Eye position and the point it looks at.
    up : (3,) float
        Up vector (orthogonalised against the view direction).
    view_angle : float
        Vertical field of view in degrees (VTK's ``view_angle``).
    image_size : (int, int)
        (width, height) in pixels.
    """

    position: np.ndarray
    focal_point: np.ndarray
    up: np.ndarray = field(default_factory=lambda: np.array([0.0, 1.0, 0.0]))
    view_angle: float = 30.0
    image_size: tuple = IMAGE_SIZE

    def __post_init__(self):
        self.position = np.asarray(self.position, dtype=np.float64).reshape(3)
        self.focal_point = np.asarray(self.focal_point, dtype=np.float64).reshape(3)
        self.up = np.asarray(self.up, dtype=np.float64).reshape(3)
        self.image_size = (int(self.image_size[0]), int(self.image_size[1]))
        if not 0 < self.view_angle < 180:
            raise ValueError(f"view_angle must be in (0, 180) degrees, got {self.view_angle}")
        if np.allclose(self.position, self.focal_point):
            raise ValueError("camera position and focal_point coincide")

    def frame(self):
        """(right, up, forward) unit vectors of the camera."""
        fwd = _unit(self.focal_point - self.position)
        right = np.cross(fwd, self.up)
        if np.linalg.norm(right) < 1e-12:
            raise ValueError("camera up vector is parallel to the view direction")
        right = _unit(right)
        return right, np.cross(right, fwd), fwd

    def view_directions(self, points):
        """Unit vectors omega_o from each point (..., 3) towards the camera."""
        return _unit(self.position - np.asarray(points, dtype=np.float64))

    def rays(self):
        """Primary rays through the pixel centres.

        Returns
        -------
        origins, directions : ndarray, shape (height * width, 3)
            Row-major, top row first (image order).
        """
        W, H = self.image_size
        right, up, fwd = self.frame()
        half = np.tan(np.radians(self.view_angle) / 2.0)
        y = (1.0 - 2.0 * (np.arange(H) + 0.5) / H) * half
        x = (2.0 * (np.arange(W) + 0.5) / W - 1.0) * half * W / H
        d = fwd + x[None, :, None] * right + y[:, None, None] * up
        d = _unit(d.reshape(-1, 3))
        return np.broadcast_to(self.position, d.shape).copy(), d

    def to_pyvista(self):
        """``plotter.camera_position`` value: [position, focal_point, up]."""
        return [tuple(self.position), tuple(self.focal_point), tuple(self.up)]


def default_camera(vertices, elevation=25.0, azimuth=35.0, view_angle=30.0,
                   image_size=IMAGE_SIZE, margin=0.92):
    """A camera looking at the bounding-box centre from (elevation, azimuth) degrees (azimuth
    from +Z towards +X), as close as it can be with every vertex inside ``margin`` of the
    frame."""
    v = np.asarray(vertices, dtype=np.float64)
    lo, hi = v.min(axis=0), v.max(axis=0)
    centre = (lo + hi) / 2.0
    radius = max(np.linalg.norm(hi - lo) / 2.0, 1e-12)
    e, a = np.radians(elevation), np.radians(azimuth)
    direction = np.array([np.sin(a) * np.cos(e), np.sin(e), np.cos(a) * np.cos(e)])
    W, H = image_size
    half = np.radians(view_angle) / 2.0
    half = min(half, np.arctan(np.tan(half) * W / H))       # the narrower of the two angles
    far = 1.05 * radius / np.sin(half)                       # the bounding sphere fits

    def fits(dist):
        cam = Camera(centre + dist * direction, centre, (0.0, 1.0, 0.0), view_angle, image_size)
        right, up, fwd = cam.frame()
        rel = v - cam.position
        z = rel @ fwd
        if np.any(z <= 1e-9):
            return False
        t = np.tan(np.radians(view_angle) / 2.0) * margin
        return bool(np.all(np.abs(rel @ up) < t * z) and np.all(np.abs(rel @ right) < t * z * W / H))

    # move in while every vertex still projects inside the frame (with a margin)
    lo_d, hi_d = 0.0, far
    for _ in range(30):
        mid = 0.5 * (lo_d + hi_d)
        lo_d, hi_d = (lo_d, mid) if fits(mid) else (mid, hi_d)
    return Camera(centre + hi_d * direction, centre, (0.0, 1.0, 0.0), view_angle, image_size)


@dataclass
class Scene:
    """A triangle mesh with unit per-vertex normals and a camera.

    Attributes
    ----------
    vertices : (P, 3) float64
    faces : (F, 3) int64
    normals : (P, 3) float64, unit length
    camera : Camera
    name : str
    """

    vertices: np.ndarray
    faces: np.ndarray
    normals: np.ndarray
    camera: Camera = None
    name: str = ""

    def __post_init__(self):
        self.vertices = np.ascontiguousarray(self.vertices, dtype=np.float64)
        self.faces = np.ascontiguousarray(self.faces, dtype=np.int64)
        if self.vertices.ndim != 2 or self.vertices.shape[1] != 3:
            raise ValueError(f"vertices must have shape (P, 3), got {self.vertices.shape}")
        if not np.all(np.isfinite(self.vertices)):
            bad = int(np.count_nonzero(~np.isfinite(self.vertices).all(axis=1)))
            raise ValueError(f"vertices: {bad} vertices have NaN or infinite coordinates; "
                             f"repair or remove them from the mesh")
        if self.faces.ndim != 2 or self.faces.shape[1] != 3:
            raise ValueError(f"faces must be triangles, shape (F, 3), got {self.faces.shape}")
        if len(self.faces) == 0:
            raise ValueError("faces: the mesh has no faces; give at least one triangle")
        normals = np.asarray(self.normals, dtype=np.float64)
        if normals.shape == self.vertices.shape and not np.all(np.isfinite(normals)):
            raise ValueError("normals hold NaN or infinite values; recompute them")
        self.normals = np.ascontiguousarray(_unit(self.normals), dtype=np.float64)
        if self.normals.shape != self.vertices.shape:
            raise ValueError(f"normals {self.normals.shape} must match vertices "
                             f"{self.vertices.shape}")
        if self.faces.size and (self.faces.min() < 0 or self.faces.max() >= len(self.vertices)):
            raise ValueError("faces refer to vertices that do not exist")
        # any triangle of nonzero area will do: blocks of faces, no (F, 3, 3) temporaries
        # (a 600 k-face mesh would hold several hundred MB of them at once)
        area = 0.0
        for s in range(0, len(self.faces), 1 << 16):
            tri = self.vertices[self.faces[s:s + (1 << 16)]]
            area += 0.5 * np.linalg.norm(np.cross(tri[:, 1] - tri[:, 0],
                                                  tri[:, 2] - tri[:, 0]), axis=1).sum()
            if area > 0:
                break
        if not area > 0:
            raise ValueError("faces: the mesh has zero total area (every triangle is "
                             "degenerate); give a mesh with non-degenerate triangles")
        if self.camera is None:
            self.camera = default_camera(self.vertices)

    # -- properties ----------------------------------------------------------------------------
    @property
    def n_vertices(self):
        return len(self.vertices)

    @property
    def n_faces(self):
        return len(self.faces)

    @property
    def bounds(self):
        """(min corner, max corner) of the bounding box."""
        return self.vertices.min(axis=0), self.vertices.max(axis=0)

    @property
    def scale(self):
        """Length of the bounding-box diagonal."""
        lo, hi = self.bounds
        return float(np.linalg.norm(hi - lo))

    def view_directions(self):
        """omega_o per vertex: unit vectors towards the camera, (P, 3)."""
        return self.camera.view_directions(self.vertices)

    def __repr__(self):
        return (f"Scene({self.name!r}, {self.n_vertices} vertices, {self.n_faces} faces)")

    # -- conversions ---------------------------------------------------------------------------
    def to_trimesh(self):
        import trimesh
        return trimesh.Trimesh(self.vertices, self.faces, vertex_normals=self.normals,
                               process=False)

    def to_pyvista(self):
        import pyvista as pv
        cells = np.hstack([np.full((self.n_faces, 1), 3, np.int64), self.faces]).ravel()
        mesh = pv.PolyData(self.vertices.copy(), cells)
        mesh.point_data["Normals"] = self.normals
        return mesh

    def normalized(self):
        """A copy scaled to a unit bounding box (longest side 1) centred on the origin, with a
        new default camera."""
        lo, hi = self.bounds
        ext = float((hi - lo).max())
        if ext <= 0:
            raise ValueError("cannot normalise a scene whose bounding box is a point")
        v = (self.vertices - (lo + hi) / 2.0) / ext
        return Scene(v, self.faces, self.normals, None, self.name)

    # -- constructors --------------------------------------------------------------------------
    @classmethod
    def from_arrays(cls, vertices, faces, normals=None, name="", normalize=True, up="y"):
        """Build from arrays; missing normals are the area-weighted face normals (trimesh)."""
        if up not in _UP_ROTATIONS:
            raise ValueError(f"up={up!r}: use 'y' (default), 'z' or 'x' for the file's up axis")
        R = _UP_ROTATIONS[up]
        vertices = np.asarray(vertices, dtype=np.float64) @ R.T
        if normals is None:
            import trimesh
            tm = trimesh.Trimesh(vertices, np.asarray(faces, np.int64), process=False)
            normals = np.asarray(tm.vertex_normals, dtype=np.float64)
        else:
            normals = np.asarray(normals, dtype=np.float64) @ R.T
        scene = cls(vertices, faces, normals, None, name)
        return scene.normalized() if normalize else scene

    @classmethod
    def from_trimesh(cls, mesh, name="", normalize=True, up="y"):
        import trimesh
        if not isinstance(mesh, trimesh.Trimesh):
            raise TypeError(f"expected a trimesh.Trimesh, got {type(mesh).__name__}")
        if len(mesh.faces) == 0:
            raise ValueError(f"mesh {name!r} has no triangles")
        mesh = mesh.copy()
        mesh.merge_vertices()
        mesh.remove_unreferenced_vertices()
        if mesh.is_watertight and mesh.volume < 0:
            mesh.invert()
        return cls.from_arrays(mesh.vertices, mesh.faces, np.asarray(mesh.vertex_normals),
                               name=name, normalize=normalize, up=up)

    @classmethod
    def from_file(cls, path, normalize=True, up="y"):
        """Load a mesh file through trimesh (.obj, .ply, .stl, .off, .glb/.gltf); only a regular
        file is opened (a FIFO or a device is refused before opening)."""
        path, ext = check_input_file(path, _MESH_EXT, "mesh", "mesh file")
        import trimesh
        try:
            mesh = trimesh.load_mesh(path)
        except Exception as exc:
            raise OSError(f"trimesh could not read {path!r}: {exc}") from exc
        if isinstance(mesh, trimesh.Scene):
            mesh = mesh.to_geometry() if hasattr(mesh, "to_geometry") else mesh.dump(concatenate=True)
        if not isinstance(mesh, trimesh.Trimesh):
            raise ValueError(f"{path!r} holds no triangle mesh (got {type(mesh).__name__})")
        return cls.from_trimesh(mesh, name=os.path.basename(path), normalize=normalize, up=up)

    @classmethod
    def from_pyvista(cls, name, normalize=True, up="y"):
        """Load one of the meshes bundled in the PyVista wheel (:data:`PYVISTA_MESHES`)."""
        if name not in PYVISTA_MESHES:
            raise ValueError(f"PyVista example {name!r} is not bundled (it would need a "
                             f"download); choose one of {', '.join(PYVISTA_MESHES)}")
        import trimesh
        from pyvista import examples
        pd = getattr(examples, "load_" + name)().triangulate()
        faces = np.asarray(pd.faces).reshape(-1, 4)[:, 1:]
        mesh = trimesh.Trimesh(np.asarray(pd.points, dtype=np.float64), faces, process=True)
        return cls.from_trimesh(mesh, name=name, normalize=normalize, up=up)


# ---------------------------------------------------------------------------------------------
# procedural scene
# ---------------------------------------------------------------------------------------------
def _grid_faces(rows, cols, wrap_rows, wrap_cols):
    """Two triangles per cell of a rows x cols vertex grid (counter-clockwise in (i, j))."""
    ri = np.arange(rows if wrap_rows else rows - 1)
    ci = np.arange(cols if wrap_cols else cols - 1)
    i, j = np.meshgrid(ri, ci, indexing="ij")
    i1, j1 = (i + 1) % rows, (j + 1) % cols
    a, b, c, d = i * cols + j, i1 * cols + j, i1 * cols + j1, i * cols + j1
    return np.concatenate([np.stack([a, b, c], -1).reshape(-1, 3),
                           np.stack([a, c, d], -1).reshape(-1, 3)])


def _torus_knot(segments, sides, p=2, q=3, tube=0.42):
    t = np.linspace(0.0, 2.0 * np.pi, segments, endpoint=False)
    r = 2.0 + np.cos(q * t)
    curve = np.stack([r * np.cos(p * t), np.sin(q * t), r * np.sin(p * t)], axis=-1)
    # analytic Frenet frame (the curvature of a torus knot never vanishes)
    dr = -q * np.sin(q * t)
    d1 = np.stack([dr * np.cos(p * t) - p * r * np.sin(p * t), q * np.cos(q * t),
                   dr * np.sin(p * t) + p * r * np.cos(p * t)], axis=-1)
    ddr = -q * q * np.cos(q * t)
    d2 = np.stack([ddr * np.cos(p * t) - 2 * p * dr * np.sin(p * t) - p * p * r * np.cos(p * t),
                   -q * q * np.sin(q * t),
                   ddr * np.sin(p * t) + 2 * p * dr * np.cos(p * t) - p * p * r * np.sin(p * t)],
                  axis=-1)
    T = _unit(d1)
    N = _unit(d2 - np.sum(d2 * T, axis=-1, keepdims=True) * T)
    B = np.cross(T, N)
    th = np.linspace(0.0, 2.0 * np.pi, sides, endpoint=False)
    nrm = np.cos(th)[None, :, None] * N[:, None, :] + np.sin(th)[None, :, None] * B[:, None, :]
    verts = curve[:, None, :] + tube * nrm
    faces = _grid_faces(segments, sides, True, True)
    # orient the triangles outwards (agree with the analytic normals)
    v = verts.reshape(-1, 3)
    nv = nrm.reshape(-1, 3)
    agree = 0.0
    for s in range(0, len(faces), 1 << 16):          # blocks: no (F, 3) temporaries
        f = faces[s:s + (1 << 16)]
        fn = np.cross(v[f[:, 1]] - v[f[:, 0]], v[f[:, 2]] - v[f[:, 0]])
        agree += np.sum(fn * nv[f[:, 0]])
    if agree < 0:
        faces = faces[:, ::-1]
    return v, nrm.reshape(-1, 3), faces


def procedural_scene(size=64):
    """A (2, 3) torus knot hovering just above a square ground plane: a scene that shadows
    itself (the knot's strands on each other, the knot on the ground).

    Parameters
    ----------
    size : int
        Resolution: the ground is a ``size`` x ``size`` grid of cells and the knot has
        ``4 size`` segments of ``max(6, size // 2)`` sides.  The default (64) gives 12,417
        vertices; tests use 8 (273 vertices).

    Returns
    -------
    Scene
        Normalised to a unit bounding box; vertices of the ground have normal +Y.
    """
    if isinstance(size, bool) or not isinstance(size, (int, np.integer)) or \
            not 2 <= size <= MAX_KNOT_SIZE:
        raise ValueError(f"size must be an integer between 2 and {MAX_KNOT_SIZE} (about "
                         f"{3 * MAX_KNOT_SIZE ** 2 / 1e6:.1f} million vertices), got {size!r}")
    size = int(size)
    kv, kn, kf = _torus_knot(4 * size, max(6, size // 2))
    kv[:, 1] -= kv[:, 1].min()
    kv[:, 1] += 0.15                                     # gap above the ground
    half = 4.6
    g = np.linspace(-half, half, size + 1)
    gx, gz = np.meshgrid(g, g, indexing="ij")
    gv = np.stack([gx.ravel(), np.zeros(gx.size), gz.ravel()], axis=-1)
    gn = np.tile([0.0, 1.0, 0.0], (len(gv), 1))
    gf = _grid_faces(size + 1, size + 1, False, False)
    fn = np.cross(gv[gf[:, 1]] - gv[gf[:, 0]], gv[gf[:, 2]] - gv[gf[:, 0]])
    if fn[0, 1] < 0:
        gf = gf[:, ::-1]
    verts = np.concatenate([kv, gv])
    normals = np.concatenate([kn, gn])
    faces = np.concatenate([kf, gf + len(kv)])
    del kv, kn, kf, gv, gn, gf, fn             # the parts: free before the two Scenes
    scene = Scene(verts, faces, normals, None, f"knot-{size}")
    del verts, normals, faces
    scene = scene.normalized()
    scene.camera = default_camera(scene.vertices, elevation=35.0, azimuth=30.0)
    return scene


def load_scene(spec="knot", size=64, up="y"):
    """A scene from a name or a path.

    ``"knot"`` (alias ``"procedural"``) is :func:`procedural_scene`; a name in
    :data:`PYVISTA_MESHES` loads PyVista's bundled mesh; anything else is a mesh file path.

    Parameters
    ----------
    spec : str
        ``"knot"``, a PyVista bundled mesh name or a mesh file (.obj .ply .stl .off .glb).
    size : int
        Resolution of the built-in knot (64: 12,417 vertices).
    up : {"y", "z", "x"}
        Up axis of a mesh file.

    Returns
    -------
    Scene
        Normalised mesh with per-vertex normals and a default camera.
    """
    if isinstance(spec, Scene):
        return spec
    if isinstance(spec, str) and not spec.strip():
        raise ValueError("scene '': the name is empty; give 'knot', a PyVista bundled mesh "
                         f"({', '.join(PYVISTA_MESHES)}) or a mesh file")
    if spec in ("knot", "procedural"):
        return procedural_scene(size)
    if isinstance(spec, str) and spec in PYVISTA_MESHES:
        return Scene.from_pyvista(spec, up=up)
    return Scene.from_file(spec, up=up)
