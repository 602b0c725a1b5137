"""Pictures of binding tensors through PyVista, off-screen (no display needed).

* :func:`render_slice`: one slice C[..., k, ...] of an order-3 tensor (or the whole
  matrix of an order-2 tensor) as an image, like Figures 2 and 5 of Michiels et al.:
  positive and negative entries in two colours (red / blue, shade = log magnitude),
  zeros blank, and lines at the block boundaries (thick between levels, thin between
  the φ/ψ or H/V/D blocks of one level, thickest between cube-map faces).
* :func:`render_cloud`: the whole tensor's nonzero pattern as a 3-D point cloud
  coloured by value, with a scalar bar (subsampled above ``max_points``).
"""
from __future__ import annotations

import contextlib
import os
import tempfile
from pathlib import Path

import numpy as np

from wavetensor._blocks import blocks_1d, blocks_2d_nonstandard

__all__ = ["block_boundaries", "signed_log", "slice_matrix", "render_slice", "render_cloud",
           "check_output_path"]

MAX_SIDE = 4096          # largest slice side rendered (16 M cells)
DECADES = 6              # magnitudes below max * 10^-DECADES share the palest shade


def _pyvista():
    os.environ.setdefault("PYVISTA_OFF_SCREEN", "true")
    try:
        import pyvista as pv
    except ImportError as exc:  # pragma: no cover - depends on the environment
        raise ImportError("pictures need PyVista: pip install 'wavetensor[app]'") from exc
    pv.OFF_SCREEN = True
    try:                  # VTK logs "bad X server connection" before falling back; quiet it
        import vtk

        vtk.vtkLogger.SetStderrVerbosity(vtk.vtkLogger.VERBOSITY_OFF)
    except Exception:  # noqa: BLE001 - cosmetic only
        pass
    return pv


def block_boundaries(T):
    """Index positions of block boundaries along one axis: (levels, blocks, faces).

    ``levels``: where one level's blocks end and the next (finer) level begins;
    ``blocks``: boundaries between the blocks of one level (φ/ψ, or H/V/D in 2-D);
    ``faces``: cube-map face boundaries.  The outer edges 0 and N are not included.
    """
    grid = T.grid
    n = grid[-1]
    major, minor = [], []
    if len(grid) == 1 or T.layout == "standard":
        blocks = blocks_1d(T.levels, n)
        scale = n if len(grid) > 1 else 1
        for _kind, lev, start, _ in blocks[1:]:
            (minor if lev == T.levels else major).append(start * scale)
        face = n * scale if len(grid) > 1 else n
    else:
        blocks = blocks_2d_nonstandard(T.levels, n)
        prev = blocks[0].level
        for b in blocks[1:]:
            (minor if b.level == prev else major).append(b.start)
            prev = b.level
        face = n * n
    faces = [f * face for f in range(1, T.shape[0] // face)]
    if faces:
        major = sorted(f * face + p for f in range(T.shape[0] // face) for p in major)
        minor = sorted(f * face + p for f in range(T.shape[0] // face) for p in minor)
    return major, minor, faces


def block_labels(T):
    """(centre index, text) of each block along an axis: AL (φ_L), DL, DL-1, ... (ψ_l) in
    1-D, or one label per level in 2-D (nonstandard: level L holds A/H/V/D, then H/V/D)."""
    grid, n = T.grid, T.grid[-1]
    if T.shape[0] > 1024 or len(grid) == 3:
        return []
    if len(grid) == 1:
        out = []
        for kind, lev, start, count in blocks_1d(T.levels, n):
            out.append((start + count / 2, ("A" if kind == 0 else "D") + str(lev)))
        return out
    if T.layout == "standard":
        return []
    groups = {}
    for b in blocks_2d_nonstandard(T.levels, n):
        lo, hi = groups.get(b.level, (b.start, b.start))
        groups[b.level] = (min(lo, b.start), max(hi, b.start + b.side * b.side))
    return [((lo + hi) / 2, f"L{lev}") for lev, (lo, hi) in groups.items()]


def signed_log(values, vmax=None, decades=DECADES):
    """Map values to ±[0.25, 1]: the sign, and log10 |v| over ``decades`` below ``vmax``."""
    v = np.asarray(values, dtype=np.float64)
    vmax = float(np.abs(v).max()) if vmax is None and v.size else (vmax or 1.0)
    mag = np.abs(v) / vmax
    with np.errstate(divide="ignore"):
        t = np.clip(1.0 + np.log10(np.maximum(mag, 1e-300)) / decades, 0.0, 1.0)
    return np.sign(v) * (0.25 + 0.75 * t)


def slice_matrix(T, axis, index):
    """Dense slice of an order-3 tensor (order 2: the whole matrix); zeros are exact 0."""
    N = T.shape[0]
    if N > MAX_SIDE:
        raise ValueError(f"the slice would be {N} x {N}; pictures are limited to "
                         f"{MAX_SIDE} x {MAX_SIDE} (use a smaller shape)")
    if T.order == 2:
        coords, data = T.coords, T.data
        out = np.zeros((N, N))
        out[coords[0], coords[1]] = data
        return out
    if T.order != 3:
        raise ValueError(f"slice pictures need an order-2 or order-3 tensor, not order {T.order}")
    return T.slice(axis, index).toarray()


def _lines(pv, positions, N, z=0.01):
    """Vertical and horizontal segments across an N x N image at the given indices."""
    pts, cells = [], []
    for p in positions:
        x = float(p)
        y = float(N - p)
        for a, b in (((x, 0.0, z), (x, float(N), z)), ((0.0, y, z), (float(N), y, z))):
            cells.append([2, len(pts), len(pts) + 1])
            pts.extend([a, b])
    if not pts:
        return None
    return pv.PolyData(np.array(pts), lines=np.array(cells).ravel())


def _bar_title(scale, decades):
    return {"log": f"C (log, {decades} dec.)", "linear": "C", "sign": "sign C"}[scale]


def _annotations(vmax, decades, scale):
    if scale == "linear":
        return {1.0: f"+{vmax:.2g}", -1.0: f"-{vmax:.2g}", 0.0: "0"}
    lo = vmax * 10.0 ** -decades
    return {1.0: f"+{vmax:.2g}", 0.25: f"+{lo:.0e}", -0.25: f"-{lo:.0e}", -1.0: f"-{vmax:.2g}"}


def _colormap(scale, name):
    """Diverging map for the mapped values in [-1, 1]; for ``log`` the unused middle band
    (|t| < 0.25, magnitudes below the last decade) is white, so the bar does not suggest
    values that cannot occur."""
    import matplotlib
    from matplotlib.colors import ListedColormap

    base = matplotlib.colormaps[name]
    if scale != "log":
        return base
    t = np.linspace(-1.0, 1.0, 512)
    mag = np.clip((np.abs(t) - 0.25) / 0.75, 0.0, 1.0)
    pos = 0.5 + np.sign(t) * (0.12 + 0.38 * mag)
    colors = base(pos)
    colors[np.abs(t) < 0.25] = (1.0, 1.0, 1.0, 1.0)
    return ListedColormap(colors, name=f"{name}_signed_log")


def _mapped(values, scale, decades):
    vmax = float(np.abs(values).max()) if values.size else 1.0
    vmax = vmax or 1.0
    if scale == "linear":
        return values / vmax, vmax
    if scale == "sign":
        return np.sign(values), vmax
    return signed_log(values, vmax, decades), vmax


def _frame_camera(p, N, window, apply=True):
    """Fit x in [-0.09 N, 1.30 N] (labels, matrix, scalar bar) and y in [-0.03 N, 1.12 N]
    (matrix, labels, title) into the window; return the scalar bar's x (0..1)."""
    W, H = window
    x0, x1, y0, y1 = -0.09 * N, 1.30 * N, -0.03 * N, 1.12 * N
    ps = max((y1 - y0) / 2, (x1 - x0) / 2 * H / W)
    cx, cy = (x0 + x1) / 2, (y0 + y1) / 2
    left = cx - ps * W / H
    if apply:
        p.view_xy()
        p.enable_parallel_projection()
        p.camera.focal_point = (cx, cy, 0.0)
        p.camera.position = (cx, cy, 10.0 * N)
        p.camera.up = (0.0, 1.0, 0.0)
        p.camera.parallel_scale = ps
    return (1.15 * N - left) / (2 * ps * W / H)


def check_output_path(out):
    """Check an image path before any work: a ``.png`` file name in an existing folder.

    Parameters
    ----------
    out : str or path-like
        Where the picture goes.

    Returns
    -------
    pathlib.Path
        The path.  ValueError naming the problem and the fix otherwise.
    """
    path = Path(out)
    if path.is_dir():
        raise ValueError(f"out = {str(out)!r} is a folder; give a file name such as "
                         f"{str(path / 'slice.png')!r}")
    if path.suffix.lower() != ".png":
        raise ValueError(f"out = {str(out)!r} must end in .png")
    if not path.parent.is_dir():
        raise ValueError(f"out = {str(out)!r}: folder {str(path.parent)!r} does not exist; "
                         f"create it first")
    return path


def _screenshot(p, out):
    """Render to a temporary file beside ``out`` and rename it: never a half-written PNG."""
    path = check_output_path(out)
    from wavetensor._atomic import file_mode

    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".png", dir=path.parent)
    os.close(fd)
    try:
        p.screenshot(tmp)
        os.chmod(tmp, file_mode())
        os.replace(tmp, path)
    except BaseException:
        with contextlib.suppress(OSError):
            os.unlink(tmp)
        raise


def render_slice(T, axis, index, out, *, window=(1000, 820), scale="log", decades=DECADES,
                 title=None, cmap="RdBu_r"):
    """Write a PNG of the slice ``axis = index`` of ``T`` (order 3) or of ``T`` (order 2).

    Returns a dict: path, side, nnz of the slice, min and max value.
    """
    pv = _pyvista()
    S = slice_matrix(T, axis, index)
    N = S.shape[0]
    nz = S != 0
    mapped, vmax = _mapped(S[nz], scale, decades)
    img = np.full(S.shape, np.nan)
    img[nz] = mapped
    grid = pv.ImageData(dimensions=(N + 1, N + 1, 1), spacing=(1.0, 1.0, 1.0))
    grid.cell_data["C"] = np.flipud(img).ravel()       # row i of the slice drawn at the top
    if title is None:
        fam = " × ".join(T.families)
        shape = "x".join(map(str, T.grid))
        if T.order == 3:
            idx = [":"] * 3
            idx[axis] = str(index)
            what = f"C[{', '.join(idx)}]"
        else:
            what = "C"
        title = f"{fam}  ({shape})   {what}   nnz {int(nz.sum())}"
    p = pv.Plotter(off_screen=True, window_size=tuple(window))
    try:
        p.set_background("white")
        bar_x = _frame_camera(p, N, window, apply=False)
        p.add_mesh(grid, scalars="C", cmap=_colormap(scale, cmap), clim=(-1.0, 1.0), nan_color="white",
                   nan_opacity=1.0, show_edges=False, lighting=False,
                   annotations=_annotations(vmax, decades, scale),
                   scalar_bar_args={"title": _bar_title(scale, decades), "n_labels": 0,
                                    "vertical": True,
                                    "position_x": bar_x, "position_y": 0.12, "height": 0.7,
                                    "width": 0.045, "color": "black", "label_font_size": 14,
                                    "title_font_size": 16})
        major, minor, faces = block_boundaries(T)
        for positions, color, width in ((minor, "#9a9a9a", 1.0), (major, "#333333", 2.0),
                                        (faces, "black", 3.0)):
            lines = _lines(pv, positions, N)
            if lines is not None:
                p.add_mesh(lines, color=color, line_width=width, lighting=False)
        frame = _lines(pv, [0, N], N)
        p.add_mesh(frame, color="black", line_width=2.0, lighting=False)
        p.add_text(title, position="upper_edge", font_size=11, color="black")
        labels = block_labels(T)
        if labels:
            pos, text = zip(*labels)
            top = np.array([[c, N + 0.025 * N, 0.02] for c in pos])
            left = np.array([[-0.035 * N, N - c, 0.02] for c in pos])
            for pts in (top, left):
                p.add_point_labels(pts, list(text), font_size=13, text_color="#222222",
                                   shape_opacity=0.0, show_points=False, always_visible=True,
                                   justification_horizontal="center",
                                   justification_vertical="center")
        _frame_camera(p, N, window)
        _screenshot(p, out)
    finally:
        p.close()
    vals = S[nz]
    return {"path": str(out), "side": N, "nnz": int(nz.sum()),
            "min": float(vals.min()) if vals.size else 0.0,
            "max": float(vals.max()) if vals.size else 0.0}


def render_cloud(T, out, *, window=(900, 900), scale="log", decades=DECADES,
                 max_points=2_000_000, seed=0, title=None, cmap="RdBu_r"):
    """Write a PNG of the whole tensor's nonzeros as a 3-D point cloud (order 3).

    Above ``max_points`` nonzeros a uniform random subset (fixed ``seed``) is drawn.
    Returns a dict: path, nnz, points drawn.
    """
    if T.order != 3:
        raise ValueError(f"the 3-D picture needs an order-3 tensor, not order {T.order}")
    pv = _pyvista()
    coords, data = T.coords, T.data
    nnz = data.size
    if nnz > max_points:
        keep = np.sort(np.random.default_rng(seed).choice(nnz, size=max_points, replace=False))
        coords, data = coords[:, keep], data[keep]
    mapped, vmax = _mapped(data, scale, decades)
    N = T.shape[0]
    pts = np.column_stack([coords[1], N - 1 - coords[0], N - 1 - coords[2]]).astype(np.float64)
    cloud = pv.PolyData(pts)
    cloud["C"] = mapped
    if title is None:
        title = (f"{' × '.join(T.families)}  ({'x'.join(map(str, T.grid))})   nnz {nnz}"
                 + (f"  ({data.size} drawn)" if data.size < nnz else ""))
    p = pv.Plotter(off_screen=True, window_size=tuple(window))
    try:
        p.set_background("white")
        size = max(1.0, min(6.0, 300.0 / N))
        p.add_mesh(cloud, scalars="C", cmap=_colormap(scale, cmap), clim=(-1.0, 1.0), point_size=size,
                   render_points_as_spheres=False, lighting=False,
                   annotations=_annotations(vmax, decades, scale),
                   scalar_bar_args={"title": _bar_title(scale, decades), "n_labels": 0,
                                    "color": "black",
                                    "vertical": True, "position_x": 0.86, "position_y": 0.15,
                                    "height": 0.7, "width": 0.045})
        p.add_mesh(pv.Box(bounds=(0, N - 1, 0, N - 1, 0, N - 1)).outline(), color="#555555",
                   line_width=1.0)
        p.add_axes(xlabel="j", ylabel="i", zlabel="k", color="black")
        p.add_text(title, position="upper_edge", font_size=11, color="black")
        p.view_isometric()
        p.camera.zoom(0.85)
        _screenshot(p, out)
    finally:
        p.close()
    return {"path": str(out), "nnz": int(nnz), "points": int(data.size)}


def default_index(T):
    """A mid index that shows structure: the middle of the second-finest level's block."""
    major, _, _ = block_boundaries(T)
    if len(major) >= 2:
        return (major[-2] + major[-1]) // 2
    return T.shape[0] // 2
