"""Relighting meshes under environment maps with wavelet triple products (docs/design.md §6).

The application built on the core: a scene (triangle mesh and camera), a BRDF and an
environment map resampled to a ``(6, n, n)`` cube map; per-vertex visibility (Embree ray
casting) and transport precomputed, each in its own wavelet basis and truncated to a budget;
frames relit by ``B_p = Σ C_ijk V_i T_j L_k`` through the binding tensors, the factored
contraction or Ng et al.'s Haar closed form, and compared with the pixel-domain ground truth.

This subpackage is imported on demand (``import wavetensor`` does not load it) and needs the
``app`` extras (PyVista, trimesh, embreex, OpenImageIO, scikit-image); :func:`view`, the
interactive browser viewer (:mod:`wavetensor.relight.viewer`), also needs the ``view`` extra
and is imported on first use.

Examples
--------
>>> from wavetensor.relight import (load_scene, load_envmap, make_brdf, precompute,
...                                 WaveletRelighter)
>>> scene = load_scene("knot", size=8)
>>> L = load_envmap("sky", 8)
>>> pre = precompute(scene, 8, make_brdf("lambert"), ("haar",), ("db3",), 32, 32,
...                  lights={"sky": L}, progress=False)
>>> rl = WaveletRelighter.from_coefficients(pre.Vc["haar"], pre.Tc["db3"], (6, 8, 8),
...                                         ("haar", "db3", "db3"), 32, 32)
>>> B = rl.relight(L, 64)
>>> B.shape == (scene.n_vertices, 3)
True
"""
from wavetensor.relight._brdf import Glossy, Lambert, make_brdf, transport
from wavetensor.relight._envmap import (
                                        CodecNoiseWarning,
                                        cube_directions,
                                        cube_solid_angles,
                                        cube_to_cross,
                                        load_envmap,
                                        read_cube_faces,
                                        read_envmap,
                                        resample_envmap,
                                        sky_envmap,
                                        sun_envmap,
                                        write_cube_faces,
                                        write_image,
)
from wavetensor.relight._metrics import image_metrics, relative_l2, vertex_metrics
from wavetensor.relight._pixel import ground_truth
from wavetensor.relight._precompute import Precomputed, precompute
from wavetensor.relight._relighter import WaveletRelighter, haar_triple_product
from wavetensor.relight._render import Imager
from wavetensor.relight._run_bench import bench
from wavetensor.relight._run_demo import demo
from wavetensor.relight._run_relight import relight, relight_adaptive
from wavetensor.relight._run_store import relight_store
from wavetensor.relight._scene import Camera, Scene, load_scene
from wavetensor.relight._store import Store, StoreDamageError, open_store, precompute_store, verify_store
from wavetensor.relight._view import CoarseMeshWarning, subdivide_scene
from wavetensor.relight._visibility import visibility

__all__ = [
    "Camera",
    "CoarseMeshWarning",
    "CodecNoiseWarning",
    "Glossy",
    "Imager",
    "Lambert",
    "Precomputed",
    "Scene",
    "Store",
    "StoreDamageError",
    "WaveletRelighter",
    "bench",
    "cube_directions",
    "cube_solid_angles",
    "cube_to_cross",
    "demo",
    "ground_truth",
    "haar_triple_product",
    "image_metrics",
    "load_envmap",
    "load_scene",
    "make_brdf",
    "open_store",
    "precompute",
    "read_cube_faces",
    "precompute_store",
    "read_envmap",
    "relative_l2",
    "relight",
    "relight_adaptive",
    "resample_envmap",
    "relight_store",
    "sky_envmap",
    "subdivide_scene",
    "sun_envmap",
    "transport",
    "verify_store",
    "vertex_metrics",
    "view",
    "visibility",
    "write_cube_faces",
    "write_image",
]


def __getattr__(name):
    # The viewer (wavetensor.relight.viewer, the `view` extra) is imported on first use only.
    if name == "view":
        from wavetensor.relight.viewer import view

        return view
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
