"""Images of relit meshes and the side-by-side comparison figures (paper, Figures 8-9).

Two renderers draw a :class:`~wavetensor.relight._scene.Scene` whose vertices carry linear RGB radiance
(P, 3), from the scene's camera, with no lighting of their own (the colours are the radiance):

* ``method="pyvista"``: PyVista/VTK off-screen (``rgb=True``, ``lighting=False``, no
  anti-aliasing).  The framebuffer has 8 bits per channel, so colours are divided by ``scale``
  and sRGB-encoded on the way in and decoded on the way out: the returned float image is
  linear, quantised to about 1/255 of ``scale`` in sRGB steps.
* ``method="raycast"``: primary rays through the pixel centres with Embree (trimesh) and
  barycentric interpolation of the vertex colours in float64: no quantisation, the reference
  for image metrics.

Both return ``(image, mask)``: a float64 (H, W, 3) linear image (background = ``background``)
and the (H, W) bool mask of pixels covered by the mesh.
"""
from __future__ import annotations

import numpy as np

from wavetensor._atomic import save_figure
from wavetensor.relight._envmap import linear_to_srgb, srgb_to_linear, tonemap, write_image

__all__ = ["Imager", "render", "render_pyvista", "render_raycast", "comparison_figure",
           "save_render"]


def _colors(scene, colors):
    c = np.asarray(colors, dtype=np.float64)
    if c.ndim == 1:
        c = np.repeat(c[:, None], 3, axis=1)
    if c.shape != (scene.n_vertices, 3):
        raise ValueError(f"colors must have shape (P, 3) = ({scene.n_vertices}, 3) (linear RGB "
                         f"per vertex), got {c.shape}")
    if not np.all(np.isfinite(c)):
        raise ValueError("colors contain NaN or Inf")
    return np.maximum(c, 0.0)


def _window(scene, window_size):
    if window_size is None:
        return scene.camera.image_size
    W, H = (int(window_size[0]), int(window_size[1]))
    if W < 1 or H < 1:
        raise ValueError(f"window_size must be positive (width, height), got {window_size}")
    return W, H


def render_pyvista(scene, colors, scale=None, window_size=None, background=0.0):
    """Render with PyVista off-screen; see the module docstring.

    Parameters
    ----------
    scene : Scene
    colors : (P, 3) array
        Linear radiance per vertex.
    scale : float, optional
        Radiance mapped to the top of the 8-bit range (default: the largest colour).  Use the
        same scale for images that are compared.
    window_size : (int, int), optional
        (width, height); default ``scene.camera.image_size``.
    background : float or (3,)
        Linear value of uncovered pixels in the returned image.

    Returns
    -------
    image : (H, W, 3) float64
    mask : (H, W) bool
    """
    import pyvista as pv

    c = _colors(scene, colors)
    scale = float(c.max()) if scale is None else float(scale)
    if not scale > 0:
        scale = 1.0
    enc = np.round(linear_to_srgb(c / scale) * 255.0).astype(np.uint8)
    W, H = _window(scene, window_size)
    mesh = scene.to_pyvista()
    mesh.point_data["rgb"] = enc
    plotter = pv.Plotter(off_screen=True, window_size=(W, H))
    try:
        plotter.add_mesh(mesh, scalars="rgb", rgb=True, lighting=False, show_scalar_bar=False,
                         interpolate_before_map=False)
        plotter.disable_anti_aliasing()
        plotter.set_background("black")
        plotter.camera_position = scene.camera.to_pyvista()
        plotter.camera.view_angle = scene.camera.view_angle
        plotter.camera.clipping_range = _clipping_range(scene)
        img = plotter.screenshot(return_img=True)
        depth = plotter.get_image_depth(fill_value=np.nan)
    finally:
        plotter.close()
    img = np.asarray(img[..., :3], dtype=np.float64)
    mask = ~np.isnan(np.asarray(depth))
    out = srgb_to_linear(img / 255.0) * scale
    out[~mask] = background
    return out, mask


def _clipping_range(scene):
    d = np.linalg.norm(scene.vertices - scene.camera.position, axis=1)
    return (max(d.min() * 0.5, 1e-6), d.max() * 1.5)


class Imager:
    """Ray-cast the scene's camera once; :meth:`__call__` turns per-vertex radiance into an
    image by barycentric interpolation (float64, no quantisation).

    The primary rays go through the pixel centres (Embree through trimesh); the hit triangles
    and barycentric weights are kept, so every later image costs one gather.

    Parameters
    ----------
    scene : Scene
        The scene, drawn from its camera.
    image_size : tuple of int, optional
        (width, height) instead of the camera's.
    """

    def __init__(self, scene, image_size=None):
        from dataclasses import replace

        import trimesh

        from wavetensor.relight._visibility import make_intersector

        cam = scene.camera
        if image_size is not None:
            cam = replace(cam, image_size=(int(image_size[0]), int(image_size[1])))
        self.width, self.height = cam.image_size
        self.n_vertices = scene.n_vertices
        origins, dirs = cam.rays()
        isect = make_intersector(scene.to_trimesh())
        tri, ray, loc = isect.intersects_id(origins, dirs, multiple_hits=False,
                                            return_locations=True)
        self.faces = scene.faces[tri]
        bary = trimesh.triangles.points_to_barycentric(scene.vertices[self.faces], loc) \
            if len(tri) else np.zeros((0, 3))
        bary = np.clip(bary, 0.0, 1.0)
        self.bary = bary / np.maximum(bary.sum(axis=1, keepdims=True), 1e-300)
        self.ray = ray
        mask = np.zeros(self.width * self.height, dtype=bool)
        mask[ray] = True
        self.mask = mask.reshape(self.height, self.width)

    def __call__(self, colors, background=0.0):
        """The (H, W, 3) linear image of per-vertex radiance ``colors`` ((P,) or (P, 3))."""
        c = np.asarray(colors, dtype=np.float64)
        if c.ndim == 1:
            c = np.repeat(c[:, None], 3, axis=1)
        if c.shape != (self.n_vertices, 3):
            raise ValueError(f"colors must be (P, 3) = ({self.n_vertices}, 3), got {c.shape}")
        c = np.maximum(c, 0.0)
        out = np.empty((self.width * self.height, 3))
        out[:] = background
        out[self.ray] = np.einsum("rk,rkc->rc", self.bary, c[self.faces])
        return out.reshape(self.height, self.width, 3)



def render_raycast(scene, colors, window_size=None, background=0.0):
    """Render by ray casting with barycentric interpolation (float64, no quantisation): one
    :class:`Imager` call.  Parameters and returns as :func:`render_pyvista` (no ``scale``)."""
    c = _colors(scene, colors)
    imager = Imager(scene, _window(scene, window_size))
    return imager(c, background), imager.mask


def render(scene, colors, method="pyvista", **kwargs):
    """Render per-vertex linear radiance; ``method`` is ``"pyvista"`` or ``"raycast"``."""
    if method == "pyvista":
        return render_pyvista(scene, colors, **kwargs)
    if method == "raycast":
        return render_raycast(scene, colors, **kwargs)
    raise ValueError(f"method={method!r}: use 'pyvista' (off-screen VTK) or 'raycast' (Embree)")


def save_render(path, image, tonemap_method="reinhard", exposure=0.0):
    """Write a rendered image: EXR/HDR linear, PNG/JPEG tone-mapped (see ``write_image``)."""
    return write_image(path, image, tonemap_method=tonemap_method, exposure=exposure)


# ---------------------------------------------------------------------------------------------
# comparison figure
# ---------------------------------------------------------------------------------------------
def _zoom_box(ground_truth, images, frac):
    """A window (r0, r1, c0, c1) of side frac * min(H, W) centred on the largest error."""
    H, W = ground_truth.shape[:2]
    err = np.zeros((H, W))
    for img in images:
        err = np.maximum(err, np.abs(img - ground_truth).sum(axis=-1))
    side = max(4, int(frac * min(H, W)))
    # box-filter the error so that the window lands on a region, not a single pixel
    from scipy.ndimage import uniform_filter
    r, c = np.unravel_index(np.argmax(uniform_filter(err, size=side)), err.shape)
    r0 = int(np.clip(r - side // 2, 0, H - side))
    c0 = int(np.clip(c - side // 2, 0, W - side))
    return r0, r0 + side, c0, c0 + side


def comparison_figure(ground_truth, rows, columns, path=None, errors=None, mask=None,
                      tonemap_method="reinhard", exposure=0.0, zoom=0.3, title=None,
                      panel_width=2.4, dpi=150):
    """Side-by-side comparison like the paper's Figures 8 and 9.

    Each row (e.g. ``"Haar"``, ``"D6"``) shows the ground truth in its first column and then the
    renderings at increasing budgets (e.g. 16, 64, 128 lighting coefficients), each labelled with
    its relative L2 error against the ground truth.

    Parameters
    ----------
    ground_truth : (H, W, 3) array
        Linear ground-truth image.
    rows : dict mapping row label -> sequence of (H, W, 3) images
        One image per entry of ``columns``.
    columns : sequence of str or int
        Column labels (budgets); ints are shown as "<k> coefficients".
    path : str or os.PathLike, optional
        Where to save the figure (format from the extension: png, pdf, svg).
    errors : dict mapping row label -> sequence of float, optional
        Errors to print on the panels; default: relative L2 of each image over ``mask``.
    mask : (H, W) bool array, optional
        Pixels that count for the default errors (e.g. the object's coverage).
    tonemap_method, exposure
        Display mapping (see :func:`wavetensor.relight._envmap.tonemap`), the same for every panel.
    zoom : float or None
        Side of a zoom inset (fraction of the image), placed on the region with the largest
        differences, as in the paper; ``None`` or 0 for no insets.
    title : str, optional
    panel_width : float
        Width of one panel in inches.
    dpi : int

    Returns
    -------
    matplotlib.figure.Figure
    """
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure
    from matplotlib.patches import Rectangle

    from wavetensor.relight._metrics import relative_l2

    gt = np.asarray(ground_truth, dtype=np.float64)
    if gt.ndim != 3 or gt.shape[2] != 3:
        raise ValueError(f"ground_truth must be an (H, W, 3) image, got {gt.shape}")
    columns = list(columns)
    if not rows:
        raise ValueError("rows is empty: give at least one row of images")
    rows = {str(k): [np.asarray(i, dtype=np.float64) for i in v] for k, v in rows.items()}
    for label, imgs in rows.items():
        if len(imgs) != len(columns):
            raise ValueError(f"row {label!r} has {len(imgs)} images for {len(columns)} columns")
        for img in imgs:
            if img.shape != gt.shape:
                raise ValueError(f"row {label!r}: image {img.shape} differs from the ground "
                                 f"truth {gt.shape}")
    if errors is None:
        errors = {k: [relative_l2(i, gt, mask) for i in v] for k, v in rows.items()}
    H, W = gt.shape[:2]
    ncol = len(columns) + 1
    nrow = len(rows)
    panel_h = panel_width * H / W
    fig = Figure(figsize=(panel_width * ncol, (panel_h + 0.55) * nrow + (0.4 if title else 0.1)),
                 dpi=dpi)
    FigureCanvasAgg(fig)
    axes = fig.subplots(nrow, ncol, squeeze=False)
    all_imgs = [i for v in rows.values() for i in v]
    box = _zoom_box(gt, all_imgs, zoom) if zoom else None
    disp = lambda x: np.clip(tonemap(x, tonemap_method, exposure), 0, 1)  # noqa: E731

    def panel(ax, img, heading, foot):
        ax.imshow(disp(img), interpolation="nearest")
        ax.set_xticks([])
        ax.set_yticks([])
        ax.set_title(heading, fontsize=9)
        ax.set_xlabel(foot, fontsize=8)
        if box is not None:
            r0, r1, c0, c1 = box
            ax.add_patch(Rectangle((c0 - 0.5, r0 - 0.5), c1 - c0, r1 - r0, fill=False,
                                   edgecolor="yellow", linewidth=0.8))
            ins = ax.inset_axes([0.64, 0.0, 0.36, 0.36 * W / H])
            ins.imshow(disp(img[r0:r1, c0:c1]), interpolation="nearest")
            ins.set_xticks([])
            ins.set_yticks([])
            for s in ins.spines.values():
                s.set_edgecolor("yellow")

    for r, (label, imgs) in enumerate(rows.items()):
        panel(axes[r, 0], gt, "ground truth", "")
        axes[r, 0].set_ylabel(label, fontsize=10)
        for c, (col, img) in enumerate(zip(columns, imgs), start=1):
            heading = f"{col} coefficients" if isinstance(col, (int, np.integer)) else str(col)
            e = errors[label][c - 1]
            panel(axes[r, c], img, heading, f"L2 = {e:.4g}")
    if title:
        fig.suptitle(title, fontsize=11)
    fig.tight_layout()
    if path is not None:
        save_figure(fig, path, dpi=dpi)
    return fig
