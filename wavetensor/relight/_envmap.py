"""Environment maps: cube-map convention, solid angles, image I/O and procedural built-ins.

Cube-map convention (used by every relighting module)
-----------------------------------------------------
World space is right-handed with **+Y up**.  A cube map is an array of shape
``(6, n, n)`` (or ``(6, n, n, C)`` for C colour channels) indexed ``[f, r, c]``:

* ``f`` is the face, in the order ``+X, -X, +Y, -Y, +Z, -Z`` (:data:`FACE_NAMES`);
* ``r`` is the row (top to bottom) and ``c`` the column (left to right) of the face image
  as seen **from the centre of the cube** looking along the face axis, not mirrored.

Pixel centres sit at the face coordinates

    u = 2 (c + 0.5) / n - 1,     v = 2 (r + 0.5) / n - 1       (both in (-1, 1))

and the (unnormalised) direction of pixel ``(f, r, c)`` is ``forward_f + u right_f + v down_f``:

====  ==============  =================
face  direction       seen from inside
====  ==============  =================
+X    ( 1, -v,  u)    right = +Z
-X    (-1, -v, -u)    right = -Z
+Y    (-u,  1,  v)    right = -X, down = +Z
-Y    (-u, -1, -v)    right = -X, down = -Z
+Z    (-u, -v,  1)    right = -X
-Z    ( u, -v, -1)    right = +X
====  ==============  =================

Each face's (right, down, forward) is a right-handed frame, so every face image looks like
a photograph taken from the centre.  :func:`cube_directions` returns these directions
normalised.

The horizontal **cube cross** (4:3, face side s) unfolds the cube seamlessly in the same
sense::

          [+Y]
    [+X] [+Z] [-X] [-Z]
          [-Y]

The **lat-long** (equirectangular, 2:1) convention is OpenEXR's: with
``s = (col + 0.5) / W`` and ``t = (row + 0.5) / H``, longitude ``phi = pi (1 - 2 s)``,
latitude ``theta = pi (0.5 - t)`` and direction
``(sin phi cos theta, sin theta, cos phi cos theta)``: the centre column looks along +Z, the
top row is +Y, and left-to-right runs +X, +Z, -X, as in the cross.  A panorama read as a
lat-long map and the same panorama read as a cross therefore give the same cube map.

Radiance is linear (scene-referred).  8-bit inputs (PNG, JPEG) are decoded from sRGB.
"""
from __future__ import annotations

import contextlib
import math
import os
import tempfile
import warnings

import numpy as np

from wavetensor._atomic import file_mode
from wavetensor._validation import check_input_file, log2_exact

__all__ = [
    "FACE_NAMES",
    "cube_directions",
    "cube_solid_angles",
    "direction_to_cube",
    "sample_cube",
    "resample_envmap",
    "latlong_solid_angles",
    "read_envmap",
    "read_image",
    "write_image",
    "write_latlong",
    "cube_to_latlong",
    "cube_to_cross",
    "read_cube_faces",
    "write_cube_faces",
    "latlong_directions",
    "sky_envmap",
    "sun_envmap",
    "constant_envmap",
    "skimage_envmap",
    "load_envmap",
    "envmap_source",
    "shipped_map_path",
    "SHIPPED_MAPS",
    "CODEC_NOISE_BOUND",
    "CodecNoiseWarning",
    "clamp_codec_noise",
    "srgb_to_linear",
    "linear_to_srgb",
    "tonemap",
]

FACE_NAMES = ("+X", "-X", "+Y", "-Y", "+Z", "-Z")

# (forward, right, down) of every face, see the module docstring.
_FORWARD = np.array([[1, 0, 0], [-1, 0, 0], [0, 1, 0], [0, -1, 0], [0, 0, 1], [0, 0, -1]], float)
_RIGHT = np.array([[0, 0, 1], [0, 0, -1], [-1, 0, 0], [-1, 0, 0], [-1, 0, 0], [1, 0, 0]], float)
_DOWN = np.array([[0, -1, 0], [0, -1, 0], [0, 0, 1], [0, 0, -1], [0, -1, 0], [0, -1, 0]], float)

# Position (block row, block column) of every face in the 4x3 horizontal cross.
_CROSS_BLOCKS = ((1, 0), (1, 2), (0, 1), (2, 1), (1, 1), (1, 3))
#: Vertical cross (3 wide, 4 tall): -Z hangs below -Y, turned 180 degrees.
_VCROSS_BLOCKS = ((1, 0), (1, 2), (0, 1), (2, 1), (1, 1), (3, 1))

_LDR_EXT = (".png", ".jpg", ".jpeg")
_HDR_EXT = (".exr", ".hdr")
_READ_EXT = _HDR_EXT + _LDR_EXT
_MAX_SUPERSAMPLE = 8


# ---------------------------------------------------------------------------------------------
# geometry
# ---------------------------------------------------------------------------------------------
def _check_n(n, what="n"):
    log2_exact(n, what)
    return int(n)


def _pixel_coords(n, ss=1):
    """Face coordinates of the ss x ss sub-pixel sample centres, shape (n*ss,)."""
    return 2.0 * (np.arange(n * ss) + 0.5) / (n * ss) - 1.0


def _face_dirs(f, u, v):
    """Unnormalised directions of face f at face coordinates u (cols) and v (rows)."""
    return (_FORWARD[f] + u[..., None] * _RIGHT[f] + v[..., None] * _DOWN[f])


def cube_directions(n):
    """Unit direction of every cube-map pixel centre.

    Parameters
    ----------
    n : int
        Face side, a power of two >= 2.

    Returns
    -------
    ndarray, shape (6, n, n, 3), float64
        ``d[f, r, c]`` is the direction of pixel ``(f, r, c)`` (see the module docstring).
    """
    n = _check_n(n)
    t = _pixel_coords(n)
    v, u = np.meshgrid(t, t, indexing="ij")
    d = np.stack([_face_dirs(f, u, v) for f in range(6)])
    return d / np.linalg.norm(d, axis=-1, keepdims=True)


def _corner_area(x, y):
    return np.arctan2(x * y, np.sqrt(x * x + y * y + 1.0))


def cube_solid_angles(n):
    """Exact solid angle of every cube-map pixel, shape (6, n, n); the total is 4 pi.

    Uses the closed form for the solid angle subtended by the rectangle [0, x] x [0, y] on the
    plane at unit distance, ``atan2(x y, sqrt(x^2 + y^2 + 1))``, combined over the four corners.

    Parameters
    ----------
    n : int
        Face side.

    Returns
    -------
    ndarray, shape (6, n, n)
        Solid angle of each pixel in steradians.
    """
    n = _check_n(n)
    e = 2.0 * np.arange(n + 1) / n - 1.0
    A = _corner_area(e[:, None], e[None, :])
    face = A[1:, 1:] - A[:-1, 1:] - A[1:, :-1] + A[:-1, :-1]
    return np.broadcast_to(face, (6, n, n)).copy()


def direction_to_cube(d):
    """Face index and face coordinates (u, v) in [-1, 1] of directions d (..., 3)."""
    d = np.asarray(d, dtype=np.float64)
    a = np.abs(d)
    axis = np.argmax(a, axis=-1)
    comp = np.take_along_axis(d, axis[..., None], axis=-1)[..., 0]
    face = 2 * axis + (comp < 0)
    fwd = np.abs(comp)
    fwd = np.where(fwd > 0, fwd, 1.0)
    u = np.einsum("...k,...k->...", d, _RIGHT[face]) / fwd
    v = np.einsum("...k,...k->...", d, _DOWN[face]) / fwd
    return face, np.clip(u, -1.0, 1.0), np.clip(v, -1.0, 1.0)


def latlong_directions(height):
    """Unit directions of the pixel centres of a (height, 2*height) lat-long image."""
    H, W = int(height), 2 * int(height)
    s = (np.arange(W) + 0.5) / W
    t = (np.arange(H) + 0.5) / H
    phi = np.pi * (1.0 - 2.0 * s)[None, :]
    theta = np.pi * (0.5 - t)[:, None]
    return np.stack(np.broadcast_arrays(np.sin(phi) * np.cos(theta), np.sin(theta),
                                        np.cos(phi) * np.cos(theta)), axis=-1)


# ---------------------------------------------------------------------------------------------
# bilinear lookups
# ---------------------------------------------------------------------------------------------
def _bilinear(img, row, col, wrap_cols=False):
    """Bilinear lookup in img (H, W, C) at continuous pixel coordinates (centres at integers)."""
    H, W = img.shape[:2]
    row = np.clip(row, 0.0, H - 1.0)
    r0 = np.clip(np.floor(row).astype(np.int64), 0, max(H - 2, 0))
    fr = (row - r0)[..., None]
    r1 = np.minimum(r0 + 1, H - 1)
    if wrap_cols:
        c0f = np.floor(col)
        fc = (col - c0f)[..., None]
        c0 = c0f.astype(np.int64) % W
        c1 = (c0 + 1) % W
    else:
        col = np.clip(col, 0.0, W - 1.0)
        c0 = np.clip(np.floor(col).astype(np.int64), 0, max(W - 2, 0))
        fc = (col - c0)[..., None]
        c1 = np.minimum(c0 + 1, W - 1)
    top = img[r0, c0] * (1 - fc) + img[r0, c1] * fc
    bot = img[r1, c0] * (1 - fc) + img[r1, c1] * fc
    return top * (1 - fr) + bot * fr


def _lookup_latlong(img, d):
    H, W = img.shape[:2]
    phi = np.arctan2(d[..., 0], d[..., 2])
    theta = np.arcsin(np.clip(d[..., 1] / np.linalg.norm(d, axis=-1), -1.0, 1.0))
    col = (1.0 - phi / np.pi) / 2.0 * W - 0.5
    row = (0.5 - theta / np.pi) * H - 0.5
    return _bilinear(img, row, col, wrap_cols=True)


def _cross_faces(img, layout="cross"):
    """Split a 4:3 horizontal cross (3s, 4s, C) or a 3:4 vertical cross (4s, 3s, C) into a
    face stack (6, s, s, C)."""
    if layout == "vcross":
        s = img.shape[1] // 3
        faces = [img[br * s:(br + 1) * s, bc * s:(bc + 1) * s] for br, bc in _VCROSS_BLOCKS]
        faces[5] = faces[5][::-1, ::-1]
        return np.stack(faces)
    s = img.shape[0] // 3
    return np.stack([img[br * s:(br + 1) * s, bc * s:(bc + 1) * s] for br, bc in _CROSS_BLOCKS])


def _lookup_faces(faces, d):
    """Bilinear lookup in a face stack (6, s, s, C) (clamped inside each face)."""
    s = faces.shape[1]
    face, u, v = direction_to_cube(d)
    col = (u + 1.0) * s / 2.0 - 0.5
    row = (v + 1.0) * s / 2.0 - 0.5
    out = np.empty(face.shape + faces.shape[3:], dtype=np.float64)
    for f in range(6):
        m = face == f
        if np.any(m):
            out[m] = _bilinear(faces[f], row[m], col[m])
    return out


def _padded_cube(cube):
    """Cube map (6, n, n, C) padded by one pixel per side with values from the adjacent faces."""
    n = cube.shape[1]
    pad = np.empty((6, n + 2, n + 2) + cube.shape[3:], dtype=np.float64)
    pad[:, 1:-1, 1:-1] = cube
    t = 2.0 * (np.arange(-1, n + 1) + 0.5) / n - 1.0
    v, u = np.meshgrid(t, t, indexing="ij")
    border = np.ones((n + 2, n + 2), bool)
    border[1:-1, 1:-1] = False
    for f in range(6):
        d = _face_dirs(f, u[border], v[border])
        pad[f][border] = _lookup_faces(cube, d)
    return pad


def sample_cube(cube, d):
    """Bilinear (seamless across face edges) lookup of a cube map at directions d (..., 3).

    Parameters
    ----------
    cube : array_like, shape (6, n, n) or (6, n, n, C)
    d : array_like, shape (..., 3)
        Directions (need not be normalised).

    Returns
    -------
    ndarray, shape d.shape[:-1] (+ (C,))
    """
    cube = np.asarray(cube, dtype=np.float64)
    scalar = cube.ndim == 3
    if scalar:
        cube = cube[..., None]
    if cube.ndim != 4 or cube.shape[0] != 6 or cube.shape[1] != cube.shape[2]:
        raise ValueError(f"cube must have shape (6, n, n) or (6, n, n, C), got {cube.shape}")
    n = cube.shape[1]
    pad = _padded_cube(cube)
    face, u, v = direction_to_cube(np.asarray(d, dtype=np.float64))
    col = (u + 1.0) * n / 2.0 + 0.5      # padded coordinates
    row = (v + 1.0) * n / 2.0 + 0.5
    out = np.empty(face.shape + cube.shape[3:], dtype=np.float64)
    for f in range(6):
        m = face == f
        if np.any(m):
            out[m] = _bilinear(pad[f], row[m], col[m])
    return out[..., 0] if scalar else out


def _integrate_cube(fn, n, ss, channels):
    """Solid-angle-weighted average of fn(directions) over ss x ss sub-samples of every pixel."""
    t = _pixel_coords(n, ss)
    v, u = np.meshgrid(t, t, indexing="ij")
    w = (1.0 + u * u + v * v) ** -1.5                       # d(omega) / (du dv)
    wsum = w.reshape(n, ss, n, ss).sum(axis=(1, 3))
    out = np.empty((6, n, n, channels), dtype=np.float64)
    for f in range(6):
        d = _face_dirs(f, u, v)
        d /= np.linalg.norm(d, axis=-1, keepdims=True)
        val = np.asarray(fn(d), dtype=np.float64).reshape(n * ss, n * ss, channels)
        acc = (val * w[..., None]).reshape(n, ss, n, ss, channels).sum(axis=(1, 3))
        out[f] = acc / wsum[..., None]
    return out


# ---------------------------------------------------------------------------------------------
# colour
# ---------------------------------------------------------------------------------------------
def srgb_to_linear(x):
    """Decode sRGB-encoded values in [0, 1] to linear (IEC 61966-2-1)."""
    x = np.asarray(x, dtype=np.float64)
    return np.where(x <= 0.04045, x / 12.92, ((x + 0.055) / 1.055) ** 2.4)


def linear_to_srgb(x):
    """Encode linear values to sRGB in [0, 1] (values are clipped to [0, 1] first)."""
    x = np.clip(np.asarray(x, dtype=np.float64), 0.0, 1.0)
    return np.where(x <= 0.0031308, 12.92 * x, 1.055 * x ** (1.0 / 2.4) - 0.055)


def tonemap(rgb, method="reinhard", exposure=0.0):
    """Map linear radiance to display values in [0, 1] (sRGB-encoded).

    Parameters
    ----------
    rgb : array_like
        Linear radiance.
    method : {"reinhard", "exposure", "linear"}
        ``"reinhard"``: x / (1 + x) after exposure; ``"exposure"``: clip(x); ``"linear"``: clip(x)
        without the sRGB curve (for data, not display).
    exposure : float
        Stops: the radiance is multiplied by ``2**exposure`` first.
    """
    x = np.maximum(np.asarray(rgb, dtype=np.float64), 0.0) * 2.0 ** float(exposure)
    x = np.nan_to_num(x, nan=0.0, posinf=1e30)
    if method == "reinhard":
        return linear_to_srgb(x / (1.0 + x))
    if method == "exposure":
        return linear_to_srgb(x)
    if method == "linear":
        return np.clip(x, 0.0, 1.0)
    raise ValueError(f"tonemap method {method!r} is unknown; use 'reinhard', 'exposure' or 'linear'")


# ---------------------------------------------------------------------------------------------
# image I/O through OpenImageIO
# ---------------------------------------------------------------------------------------------
def _oiio():
    try:
        import OpenImageIO as oiio
    except ImportError as exc:  # pragma: no cover - depends on the environment
        raise ImportError("reading and writing images needs OpenImageIO "
                          "(pip install 'wavetensor[app]' or pip install OpenImageIO)") from exc
    return oiio


def read_image(path, linear=None):
    """Read an image through OpenImageIO as float64 (H, W, 3) linear RGB.

    Parameters
    ----------
    path : str or os.PathLike
    linear : bool, optional
        Whether the stored values are linear.  Default: float formats (EXR, HDR) are linear,
        integer formats (PNG, JPEG) are sRGB and are decoded.
    """
    path, ext = check_input_file(path, _READ_EXT, "image", "environment map")
    oiio = _oiio()
    inp = oiio.ImageInput.open(path)
    if inp is None:
        raise OSError(f"OpenImageIO could not open {path!r}: {oiio.geterror()}")
    try:
        spec = inp.spec()
        fmt = str(spec.format)
        pix = inp.read_image("float")
    finally:
        inp.close()
    if pix is None:
        raise OSError(f"OpenImageIO could not read {path!r}: {oiio.geterror()}")
    pix = np.asarray(pix, dtype=np.float64)
    if pix.ndim == 2:
        pix = pix[..., None]
    nch = pix.shape[2]
    if nch in (1, 2):
        pix = np.repeat(pix[..., :1], 3, axis=2)
    else:
        pix = pix[..., :3]
    if linear is None:
        linear = fmt in ("half", "float", "double")
    if not linear:
        pix = srgb_to_linear(np.clip(pix, 0.0, 1.0))
    return np.ascontiguousarray(pix)


def write_image(path, rgb, tonemap_method="reinhard", exposure=0.0):
    """Write an image through OpenImageIO.

    ``.exr`` and ``.hdr`` store the linear float values unchanged; ``.png`` and ``.jpg`` store
    8-bit display values made by :func:`tonemap` (``tonemap_method``, ``exposure``).

    Parameters
    ----------
    path : str or os.PathLike
    rgb : array_like, shape (H, W), (H, W, 3) or (H, W, 4)
    tonemap_method : {"reinhard", "exposure", "linear"}
    exposure : float
        Stops applied before tone mapping (8-bit outputs only).

    Returns
    -------
    str
        The path written.
    """
    path = os.fspath(path)
    ext = os.path.splitext(path)[1].lower()
    rgb = np.asarray(rgb, dtype=np.float64)
    if rgb.ndim == 2:
        rgb = rgb[..., None]
    if rgb.ndim != 3 or rgb.shape[2] not in (1, 3, 4):
        raise ValueError(f"image must have shape (H, W), (H, W, 3) or (H, W, 4), got {rgb.shape}")
    oiio = _oiio()
    H, W, C = rgb.shape
    if ext in _HDR_EXT:
        data, fmt = np.ascontiguousarray(rgb, dtype=np.float32), "float"
    elif ext in _LDR_EXT:
        disp = tonemap(rgb[..., :3], tonemap_method, exposure) if C >= 3 else \
            tonemap(rgb, tonemap_method, exposure)
        if C == 4:
            disp = np.concatenate([disp, np.clip(rgb[..., 3:], 0, 1)], axis=2)
        data, fmt = np.ascontiguousarray(np.round(disp * 255.0).astype(np.uint8)), "uint8"
    else:
        raise ValueError(f"{path!r}: unsupported output type {ext or '(none)'}; "
                         f"use .exr or .hdr (linear float) or .png or .jpg (tone-mapped 8-bit)")
    # written beside the target under a temporary name, then renamed: never half-written
    folder, name = os.path.split(os.path.abspath(path))
    fd, tmp = tempfile.mkstemp(prefix=f".{name}.", suffix=ext, dir=folder)
    os.close(fd)
    os.chmod(tmp, file_mode())      # the umask's permissions, not mkstemp's 0600
    try:
        out = oiio.ImageOutput.create(tmp)
        if out is None:
            raise OSError(f"OpenImageIO cannot write {path!r}: {oiio.geterror()}")
        spec = oiio.ImageSpec(W, H, C, fmt)
        if not out.open(tmp, spec):
            raise OSError(f"OpenImageIO could not create {path!r}: {out.geterror()}")
        try:
            if not out.write_image(data):
                raise OSError(f"OpenImageIO could not write {path!r}: {out.geterror()}")
        finally:
            out.close()
        os.replace(tmp, path)
    except BaseException:
        with contextlib.suppress(OSError):
            os.unlink(tmp)
        raise
    return path


# ---------------------------------------------------------------------------------------------
# resampling
# ---------------------------------------------------------------------------------------------
def _detect_layout(shape, what="image"):
    H, W = shape[:2]
    if W == 2 * H:
        return "latlong"
    if 3 * W == 4 * H:
        return "cross"
    if 4 * W == 3 * H:
        return "vcross"
    raise ValueError(f"{what} is {W}x{H} (aspect {W / H:.4g}:1); supported environment maps are "
                     f"lat-long (width = 2 x height), a horizontal cube cross (4:3), a vertical "
                     f"cube cross (3:4) or six face files")


def resample_envmap(image, n, layout=None, supersample=None, method="area"):
    """Resample a lat-long or cube-cross image to a radiance cube map (6, n, n, C).

    ``method="area"`` (default) conserves every source texel's energy (radiance times
    its exact solid angle): the cube map's energy Σ_x L_x dω_x equals the source's to
    round-off, and a small bright light (a sun) lands with its energy wherever it is.

    * Cube crosses: exact area weighting.  Source texels and cube pixels are rectangles in
      the same face coordinates; each output pixel is the solid-angle-weighted mean of the
      texels it overlaps, with the overlaps' exact solid angles (a cross of face side n
      gives the cube back unchanged).
    * Lat-long, texels at most a quarter of the smallest cube pixel (the default then uses
      ``supersample=1``): each texel's energy (radiance times its exact solid angle,
      between two parallels and two meridians) is split among the cube pixels of the face
      its centre lies on, with weights that sum to 1 (the bilinear tent of each pixel
      centre averaged over the texel's extent on the face); each pixel's energy is divided
      by its exact solid angle.  Every texel's energy is kept exactly.  A constant map
      comes out constant to about 1e-3 inside the faces (tent against box: second order
      in the pixel size) and to about 1 % in the pixels along face edges (first order
      there, and texels straddling two faces go to one).
    * Lat-long sources coarser than that use the bilinear gather below, which then visits
      every texel (a light cannot be smaller than a texel; constant maps stay constant).
      An explicit ``supersample`` > 1 instead cuts each texel into that many cells per
      axis, carrying the bilinear reconstruction, each pixel the mean over the area it
      received.

    ``method="bilinear"`` is the former gather: the solid-angle-weighted mean of
    ``supersample``\\ :sup:`2` bilinear lookups per cube pixel (at most 8 by default),
    which misses texels and so does not conserve a small light's energy.

    Parameters
    ----------
    image : array_like, shape (H, W) or (H, W, C)
        Linear radiance, lat-long (W = 2H) or horizontal cross (3W = 4H).
    n : int
        Face side of the output, a power of two.
    layout : {"latlong", "cross", "vcross"}, optional
        Lat-long, horizontal cross (4:3) or vertical cross (3:4, -Z below -Y turned 180
        degrees); detected from the aspect ratio when omitted.
    supersample : int, optional
        Cells per texel axis (``"area"``, lat-long) or lookups per pixel axis
        (``"bilinear"``); ignored for an area-weighted cross.
    method : {"area", "bilinear"}
        Energy-conserving (default) or the bilinear gather.

    Returns
    -------
    ndarray, shape (6, n, n, C) or (6, n, n)
        Radiance per cube-map pixel.
    """
    n = _check_n(n)
    img = np.asarray(image, dtype=np.float64)
    scalar = img.ndim == 2
    if scalar:
        img = img[..., None]
    if img.ndim != 3:
        raise ValueError(f"image must have shape (H, W) or (H, W, C), got {np.shape(image)}")
    check_radiance(img, "image")
    if method not in ("area", "bilinear"):
        raise ValueError(f"method {method!r} is unknown; use 'area' (energy-conserving) or "
                         f"'bilinear'")
    detected = _detect_layout(img.shape)
    layout = detected if layout is None else layout
    if layout not in ("latlong", "cross", "vcross"):
        raise ValueError(f"layout {layout!r} is unknown; use 'latlong', 'cross' or 'vcross'")
    if layout != detected:
        raise ValueError(f"layout={layout!r} does not match the {img.shape[1]}x{img.shape[0]} image "
                         f"(its aspect ratio means {detected!r})")
    if supersample is not None:
        supersample = int(supersample)
        if supersample < 1:
            raise ValueError(f"supersample must be >= 1, got {supersample}")
    if method == "area":
        if layout in ("cross", "vcross"):
            out = _faces_to_cube_area(_cross_faces(img, layout), n)
            return out[..., 0] if scalar else out
        if supersample is not None or _latlong_cells_per_texel(img.shape[0], n) == 1:
            out = _latlong_to_cube_area(img, n, supersample)
            return out[..., 0] if scalar else out
        # texels larger than a quarter of a cube pixel: the well-sampled gather below
    src_face = img.shape[1] / 4.0 if layout == "latlong" else min(img.shape[:2]) / 3.0
    if supersample is None:
        supersample = int(min(_MAX_SUPERSAMPLE, max(2, math.ceil(src_face / n))))
    if layout == "latlong":
        fn = lambda d: _lookup_latlong(img, d)  # noqa: E731
    else:
        faces = _cross_faces(img, layout)
        fn = lambda d: _lookup_faces(faces, d)  # noqa: E731
    out = _integrate_cube(fn, n, supersample, img.shape[2])
    return out[..., 0] if scalar else out


def latlong_solid_angles(height):
    """Exact solid angle of every texel of a (height, 2*height) lat-long image.

    Parameters
    ----------
    height : int
        Rows of the image.

    Returns
    -------
    ndarray, shape (height, 2*height)
        ``(sin θ_top - sin θ_bottom) Δφ`` per texel (θ the elevation); the total is 4π.
    """
    H = int(height)
    theta = np.pi * (0.5 - np.arange(H + 1) / H)
    band = np.sin(theta[:-1]) - np.sin(theta[1:])
    return np.broadcast_to((band * (np.pi / H))[:, None], (H, 2 * H)).copy()


def _tent_cdf(x):
    """Antiderivative of the tent max(0, 1 - |x|) (0 below -1, 1 above 1)."""
    x = np.clip(x, -1.0, 1.0)
    return np.where(x < 0, 0.5 * (x + 1.0) ** 2, 1.0 - 0.5 * (1.0 - x) ** 2)


def _box_tent_weights(lo, hi, n):
    """1-D weights of an interval [lo, hi] (pixel coordinates, centres at integers): the
    tent of every pixel centre averaged over the interval, folded into 0..n-1 at the face
    edges.  Returns (index (M, 4), weight (M, 4)); each row sums to 1."""
    width = np.maximum(hi - lo, 1e-12)
    k0 = np.floor(lo).astype(np.int64)
    idx = np.empty((lo.size, 4), dtype=np.int64)
    w = np.empty((lo.size, 4))
    for j in range(4):
        k = k0 - 1 + j
        w[:, j] = (_tent_cdf(hi - k) - _tent_cdf(lo - k)) / width
        idx[:, j] = np.clip(k, 0, n - 1)
    w /= w.sum(axis=1, keepdims=True)
    return idx, w


def _splat_cells(E, centre, corners, energy, n):
    """Add each cell's energy (M, C) to the cube pixels, spread over the cell's extent on
    its face (tent filter averaged over the cell): weights per cell sum to 1."""
    face, _, _ = direction_to_cube(centre)
    fwd, right, down = _FORWARD[face], _RIGHT[face], _DOWN[face]
    us, vs = [], []
    for c in corners:                                   # project the corners on that face
        z = np.maximum(np.einsum("mk,mk->m", c, fwd), 1e-12)
        us.append(np.einsum("mk,mk->m", c, right) / z)
        vs.append(np.einsum("mk,mk->m", c, down) / z)
    to_pix = lambda t: (t + 1.0) * n / 2.0 - 0.5          # noqa: E731
    ci, cw = _box_tent_weights(to_pix(np.minimum.reduce(us)), to_pix(np.maximum.reduce(us)), n)
    ri, rw = _box_tent_weights(to_pix(np.minimum.reduce(vs)), to_pix(np.maximum.reduce(vs)), n)
    base = face.astype(np.int64) * n * n
    size = 6 * n * n
    for a in range(4):
        for b in range(4):
            idx = base + ri[:, a] * n + ci[:, b]
            w = rw[:, a] * cw[:, b]
            for ch in range(energy.shape[1]):
                E[:, ch] += np.bincount(idx, weights=w * energy[:, ch], minlength=size)


def _latlong_dirs(ye, xe, H, W):
    """Unit directions at image coordinates (rows ye, cols xe; edges at integers)."""
    theta = np.pi * (0.5 - ye / H)
    phi = np.pi * (1.0 - 2.0 * xe / W)
    ct = np.cos(theta)
    return np.stack(np.broadcast_arrays(ct[:, None] * np.sin(phi)[None, :],
                                        np.sin(theta)[:, None],
                                        ct[:, None] * np.cos(phi)[None, :]), axis=-1)


def _latlong_cells_per_texel(H, n):
    """Cells per texel axis that make cells at most a quarter of the smallest cube pixel
    (about 0.94 / n rad, at a face corner)."""
    return max(1, math.ceil(4.0 * (np.pi / H) / (0.94 / n)))


def _latlong_to_cube_area(img, n, supersample=None):
    H, W, C = img.shape
    s = int(_latlong_cells_per_texel(H, n) if supersample is None else supersample)
    E = np.zeros((6 * n * n, C + (s > 1)))
    xe = np.arange(W * s + 1) / s                       # cell edges, image coordinates
    xc = (np.arange(W * s) + 0.5) / s
    rows_per_chunk = max(1, (1 << 20) // (W * s * s))
    for r0 in range(0, H, rows_per_chunk):
        r1 = min(H, r0 + rows_per_chunk)
        ye = np.arange(r0 * s, r1 * s + 1) / s
        yc = (np.arange(r0 * s, r1 * s) + 0.5) / s
        band = (np.sin(np.pi * (0.5 - ye[:-1] / H)) - np.sin(np.pi * (0.5 - ye[1:] / H)))
        band *= 2.0 * np.pi / (W * s)                   # exact solid angle of each cell
        centre = _latlong_dirs(yc, xc, H, W).reshape(-1, 3)
        edge = _latlong_dirs(ye, xe, H, W)
        corners = [edge[:-1, :-1].reshape(-1, 3), edge[:-1, 1:].reshape(-1, 3),
                   edge[1:, :-1].reshape(-1, 3), edge[1:, 1:].reshape(-1, 3)]
        if s == 1:                  # cells are texels: each texel's energy exactly
            rad = img[r0:r1].reshape(-1, C)
        else:                       # a coarse source: its bilinear reconstruction
            rad = _lookup_latlong(img, centre)
        area = np.repeat(band, W * s)[:, None]
        if s > 1:                   # last channel: the area each pixel receives
            rad = np.concatenate([rad, np.ones((rad.shape[0], 1))], axis=1)
        _splat_cells(E, centre, corners, rad * area, n)
    if s == 1:                      # energy-exact: each pixel's energy over its solid angle
        dw = cube_solid_angles(n).reshape(-1, 1)
        return (E / dw).reshape(6, n, n, C)
    # a coarse source: the mean of the reconstruction over the area each pixel received
    return (E[:, :C] / E[:, C:]).reshape(6, n, n, C)


def _faces_to_cube_area(faces, n):
    """Exact area-weighted resampling of a face stack (6, S, S, C) to (6, n, n, C)."""
    S, C = faces.shape[1], faces.shape[3]
    es = 2.0 * np.arange(S + 1) / S - 1.0
    ed = 2.0 * np.arange(n + 1) / n - 1.0
    if S == n:
        return np.array(faces, dtype=np.float64)
    edges = np.unique(np.concatenate([es, ed]))
    mid = 0.5 * (edges[:-1] + edges[1:])
    si = np.clip(np.searchsorted(es, mid, side="right") - 1, 0, S - 1)
    di = np.clip(np.searchsorted(ed, mid, side="right") - 1, 0, n - 1)
    A = _corner_area(edges[:, None], edges[None, :])
    fine = A[1:, 1:] - A[:-1, 1:] - A[1:, :-1] + A[:-1, :-1]          # (m, m) solid angles
    target = (di[:, None] * n + di[None, :]).ravel()
    dw = np.bincount(target, weights=fine.ravel(), minlength=n * n).reshape(n, n)
    out = np.empty((6, n, n, C))
    for f in range(6):
        vals = faces[f][si[:, None], si[None, :]]                        # (m, m, C)
        for ch in range(C):
            e = np.bincount(target, weights=(vals[..., ch] * fine).ravel(), minlength=n * n)
            out[f, ..., ch] = e.reshape(n, n) / dw
    return out


def read_envmap(path, n, layout=None, supersample=None, linear=None):
    """Read an environment map (.exr, .hdr, .png, .jpg) and resample it to a cube map.

    Negative values small against the map's peak (a lossy codec's noise, see
    :func:`clamp_codec_noise`) are clamped to 0 with one :class:`CodecNoiseWarning`; NaN,
    infinite and larger negative values are refused (ValueError).  Only regular files are
    opened (a FIFO or a device is refused before opening).

    Parameters
    ----------
    path : str or os.PathLike
        A lat-long (2:1), horizontal cube-cross (4:3) or vertical cube-cross (3:4) image (the
        layout is detected from the aspect ratio), or six face files: a name containing
        ``{face}`` (see :func:`read_cube_faces`).
    n : int
        Face side of the cube map, a power of two.
    layout, supersample
        See :func:`resample_envmap`.
    linear : bool, optional
        See :func:`read_image` (8-bit files are decoded from sRGB by default).

    Returns
    -------
    ndarray, shape (6, n, n, 3), float64 linear radiance
    """
    n = _check_n(n)
    return _read_source(path, linear)(n, layout=layout, supersample=supersample)


def _read_source(path, linear=None, name=None):
    """Read an image file (or six face files) once, checked and with codec noise clamped;
    returns ``at(n, layout=None, supersample=None)`` that resamples it to (6, n, n, 3)."""
    what = repr(name if name is not None else os.fspath(path))
    if "{face}" in os.fspath(path):
        faces = np.stack(_read_faces(path, linear))
        faces = clamp_codec_noise(faces, what)

        def at_faces(n, layout=None, supersample=None):
            return _faces_to_cube_area(faces, _check_n(n))
        return at_faces
    img = read_image(path, linear=linear)
    _detect_layout(img.shape, what=what)
    img = clamp_codec_noise(img, what)

    def at(n, layout=None, supersample=None):
        return resample_envmap(img, n, layout=layout, supersample=supersample)
    return at


#: Negative values down to this fraction of the map's peak are a lossy codec's noise and are
#: clamped to 0 (:func:`clamp_codec_noise`).
CODEC_NOISE_BOUND = 1e-4


class CodecNoiseWarning(UserWarning):
    """An environment map's small negative values (codec noise) were clamped to 0."""


def clamp_codec_noise(img, what="image"):
    """Clamp a lossy codec's negative noise to 0; refuse NaN, infinities and real negatives.

    Lossy EXR codecs (DWAA/DWAB, B44, PXR24) quantise blocks in a transformed domain, so pixels
    whose true radiance is 0 or tiny come back slightly negative.  Such values are accepted
    and set to 0 when ``|v| <= CODEC_NOISE_BOUND * peak`` (1e-4 of the largest value of the
    map): that is a fifth of a half float's relative step at the peak (2^-11 = 4.9e-4, the
    precision these codecs quantise to), far below anything the map can express beside its
    brightest light, and 35 times the worst seen in the five shipped DWAB maps
    (courtyard: -1.6e-4 against a peak of 54.8, 2.8e-6 of it; forest: -2.2e-3 against
    1437).  The clamp changes the map's energy by less than ``1e-4 * peak`` per clamped
    value.  One :class:`CodecNoiseWarning` says how many values were clamped and how large
    the worst was.  Anything more negative is real negative radiance: ValueError.

    Parameters
    ----------
    img : array_like
        Linear radiance (any shape).
    what : str
        The map's name in the messages.

    Returns
    -------
    ndarray, float64
        ``img`` with the codec noise set to 0 (``img`` itself, as float64, when nothing is
        negative).
    """
    img = np.asarray(img, dtype=np.float64)
    finite = np.isfinite(img)
    if not finite.all():
        raise ValueError(f"envmap {what}: {int((~finite).sum())} values are NaN or "
                         f"infinite; clip or repair the image (radiance must be finite)")
    neg = img < 0
    count = int(neg.sum())
    if count == 0:
        return img
    lowest = float(img.min())
    peak = float(img.max())
    bound = CODEC_NOISE_BOUND * peak
    if peak <= 0 or -lowest > bound:
        beyond = count if peak <= 0 else int((img < -bound).sum())
        raise ValueError(f"envmap {what}: {count} values are negative (min {lowest:.3g}), "
                         f"{beyond} of them beyond the codec-noise bound of "
                         f"{CODEC_NOISE_BOUND:g} x the peak ({peak:.3g}); radiance must "
                         f"be >= 0")
    warnings.warn(f"envmap {what}: clamped {count} negative values (codec noise) to 0; the "
                  f"most negative was {lowest:.3g}, {-lowest / peak:.2g} of the peak "
                  f"{peak:.4g} (at most {CODEC_NOISE_BOUND:g} x the peak is clamped)",
                  CodecNoiseWarning, stacklevel=3)
    return np.where(neg, 0.0, img)


def check_radiance(img, what):
    """Every pixel finite and non-negative, checked on the full image (before resampling
    could average an inf or NaN away or spread it)."""
    img = np.asarray(img)
    finite = np.isfinite(img)
    if not finite.all():
        raise ValueError(f"envmap {what}: {int((~finite).sum())} values are NaN or "
                         f"infinite; clip or repair the image (radiance must be finite)")
    if (img < 0).any():
        raise ValueError(f"envmap {what}: {int((img < 0).sum())} values are negative "
                         f"(min {float(img.min()):.3g}); radiance must be >= 0")


def cube_to_latlong(cube, height=None):
    """Resample a cube map (6, n, n[, C]) to a lat-long image (height, 2*height[, C])."""
    cube = np.asarray(cube, dtype=np.float64)
    if cube.ndim not in (3, 4) or cube.shape[0] != 6:
        raise ValueError(f"cube must have shape (6, n, n) or (6, n, n, C), got {cube.shape}")
    height = 2 * cube.shape[1] if height is None else int(height)
    return sample_cube(cube, latlong_directions(height))


def cube_to_cross(cube, fill=0.0, vertical=False):
    """Unfold a cube map (6, n, n[, C]) into a cross image.

    Parameters
    ----------
    cube : array_like, shape (6, n, n) or (6, n, n, C)
    fill : float
        Value of the pixels outside the faces.
    vertical : bool
        A vertical cross (4n, 3n[, C]) with -Z below -Y turned 180 degrees, instead of the
        horizontal cross (3n, 4n[, C]).

    Returns
    -------
    ndarray
    """
    cube = np.asarray(cube, dtype=np.float64)
    n = cube.shape[1]
    shape = (4 * n, 3 * n) if vertical else (3 * n, 4 * n)
    out = np.full(shape + cube.shape[3:], fill, dtype=np.float64)
    for f, (br, bc) in enumerate(_VCROSS_BLOCKS if vertical else _CROSS_BLOCKS):
        face = cube[f][::-1, ::-1] if vertical and f == 5 else cube[f]
        out[br * n:(br + 1) * n, bc * n:(bc + 1) * n] = face
    return out


def _face_paths(pattern):
    pattern = os.fspath(pattern)
    if "{face}" not in pattern:
        raise ValueError(f"{pattern!r}: a six-face pattern must contain '{{face}}' (replaced by "
                         f"px, nx, py, ny, pz, nz)")
    return [pattern.format(face=f) for f in FACE_FILE_TAGS]


#: File-name tags of the faces, in the order of :data:`FACE_NAMES`.
FACE_FILE_TAGS = ("px", "nx", "py", "ny", "pz", "nz")


def read_cube_faces(pattern, n, linear=None):
    """Read six face images (one per cube face) and resample them to a cube map (6, n, n, 3).

    Parameters
    ----------
    pattern : str or os.PathLike
        File name with ``{face}``, replaced by ``px, nx, py, ny, pz, nz`` (+X … -Z, each face
        as seen from the centre of the cube, see the module docstring).
    n : int
        Face side of the result (area-weighted, energy-conserving resampling).
    linear : bool, optional
        See :func:`read_image`.

    Returns
    -------
    ndarray, shape (6, n, n, 3)
        Codec noise clamped as in :func:`read_envmap`.
    """
    n = _check_n(n)
    _face_paths(pattern)                     # a pattern with '{face}', or ValueError
    return _read_source(pattern, linear)(n)


def _read_faces(pattern, linear=None):
    faces = [read_image(p, linear=linear) for p in _face_paths(pattern)]
    shapes = {f.shape for f in faces}
    if len(shapes) != 1 or faces[0].shape[0] != faces[0].shape[1]:
        raise ValueError(f"the six faces of {os.fspath(pattern)!r} must be square images of one "
                         f"size, got {sorted(shapes)}")
    return faces


def write_cube_faces(pattern, cube, tonemap_method="reinhard", exposure=0.0):
    """Write a cube map (6, n, n, C) as six face images (``{face}`` -> px, nx, …, nz).

    Parameters
    ----------
    pattern : str or os.PathLike
        File name with ``{face}``; EXR/HDR are written linear, PNG/JPEG tone-mapped.
    cube : array_like, shape (6, n, n, C)
    tonemap_method, exposure
        See :func:`write_image`.

    Returns
    -------
    list of str
        The six paths written.
    """
    cube = np.asarray(cube, dtype=np.float64)
    if cube.ndim != 4 or cube.shape[0] != 6:
        raise ValueError(f"cube must have shape (6, n, n, C), got {cube.shape}")
    return [write_image(p, cube[f], tonemap_method, exposure)
            for f, p in enumerate(_face_paths(pattern))]


def write_latlong(path, cube, height=None, tonemap_method="reinhard", exposure=0.0):
    """Write a lat-long preview of a cube map (EXR/HDR linear, PNG/JPEG tone-mapped)."""
    return write_image(path, cube_to_latlong(cube, height), tonemap_method, exposure)


# ---------------------------------------------------------------------------------------------
# procedural environment maps
# ---------------------------------------------------------------------------------------------
def _unit(v):
    v = np.asarray(v, dtype=np.float64)
    return v / np.linalg.norm(v)


def _dir_from_angles(elevation_deg, azimuth_deg):
    """Direction at an elevation above the horizon and an azimuth from +Z towards +X."""
    e, a = np.radians(elevation_deg), np.radians(azimuth_deg)
    return np.array([np.sin(a) * np.cos(e), np.sin(e), np.cos(a) * np.cos(e)])


def _sky_gradient(d):
    y = d[..., 1:2]
    zenith = np.array([0.25, 0.42, 0.95])
    horizon = np.array([1.00, 0.92, 0.80])
    ground = np.array([0.22, 0.19, 0.16])
    a = 0.5 * (1.0 + np.tanh(3.0 * (y - 0.35)))           # horizon -> zenith
    sky = horizon + (zenith - horizon) * a
    g = 0.5 * (1.0 + np.tanh(y / 0.12))                    # ground -> sky
    return ground + (sky - ground) * g


def sky_envmap(n, supersample=4):
    """Smooth procedural sky: zenith-to-horizon gradient, dim ground and two broad soft lobes.

    Returns a (6, n, n, 3) linear radiance cube map (every pixel is the solid-angle mean over
    ``supersample``\\ :sup:`2` samples).  Band-limited: suited to smooth wavelets.

    Parameters
    ----------
    n : int
        Face side.
    supersample : int
        Samples per pixel side.

    Returns
    -------
    ndarray, shape (6, n, n, 3)
        Linear radiance.
    """
    n = _check_n(n)
    warm, cool = _dir_from_angles(35.0, 40.0), _dir_from_angles(15.0, -120.0)

    def fn(d):
        out = _sky_gradient(d)
        out = out + np.array([3.0, 2.4, 1.6]) * np.exp(8.0 * (d @ warm - 1.0))[..., None]
        out = out + np.array([0.6, 0.8, 1.2]) * np.exp(4.0 * (d @ cool - 1.0))[..., None]
        return out

    return _integrate_cube(fn, n, int(supersample), 3)


def sun_envmap(n, supersample=8, sun_radius_deg=3.0, sun_radiance=300.0):
    """Sharp procedural lighting: a small bright sun disc and a hard-edged rectangular softbox
    over a dim sky.

    Returns a (6, n, n, 3) linear radiance cube map; pixels on the disc or softbox edges hold
    the exact-ish covered fraction (``supersample``\\ :sup:`2` solid-angle weighted samples).

    Parameters
    ----------
    n : int
        Face side.
    supersample : int
        Samples per pixel side.
    sun_radius_deg : float
        Angular radius of the sun disc.
    sun_radiance : float
        Radiance of the disc.

    Returns
    -------
    ndarray, shape (6, n, n, 3)
        Linear radiance.
    """
    n = _check_n(n)
    sun = _dir_from_angles(40.0, 30.0)
    box_c = _dir_from_angles(20.0, -70.0)
    e1 = _unit(np.cross([0.0, 1.0, 0.0], box_c))
    e2 = np.cross(box_c, e1)
    cos_r = np.cos(np.radians(sun_radius_deg))

    def fn(d):
        out = 0.08 * _sky_gradient(d)
        disc = (d @ sun) >= cos_r
        out = out + sun_radiance * np.array([1.0, 0.95, 0.85]) * disc[..., None]
        z = d @ box_c
        zs = np.where(z > 0, z, 1.0)
        x, y = (d @ e1) / zs, (d @ e2) / zs
        box = (z > 0) & (np.abs(x) < 0.35) & (np.abs(y) < 0.22)
        out = out + np.array([2.0, 2.0, 2.1]) * box[..., None]
        return out

    return _integrate_cube(fn, n, int(supersample), 3)


def constant_envmap(n, value=1.0):
    """Uniform environment (6, n, n, 3) of the given radiance (scalar or RGB)."""
    n = _check_n(n)
    return np.broadcast_to(np.asarray(value, dtype=np.float64) * np.ones(3), (6, n, n, 3)).copy()


def skimage_envmap(name, n, supersample=None):
    """An image bundled with scikit-image (``"coffee"``, ``"astronaut"``, ``"chelsea"``,
    ``"camera"``, ...) used as an LDR lat-long panorama: centre-cropped to 2:1, decoded from
    sRGB, resampled to a (6, n, n, 3) cube map."""
    n = _check_n(n)
    try:
        from skimage import data
    except ImportError as exc:  # pragma: no cover - depends on the environment
        raise ImportError("skimage_envmap needs scikit-image") from exc
    loader = getattr(data, str(name), None)
    if not callable(loader) or str(name).startswith("_"):
        raise ValueError(f"scikit-image has no bundled image {name!r} (try 'coffee', "
                         f"'astronaut', 'chelsea' or 'camera')")
    img = np.asarray(loader())
    if img.ndim == 2:
        img = np.repeat(img[..., None], 3, axis=2)
    if img.ndim != 3 or img.dtype != np.uint8:
        raise ValueError(f"scikit-image image {name!r} is not an 8-bit picture")
    img = img[..., :3]
    H, W = img.shape[:2]
    if W >= 2 * H:
        c0 = (W - 2 * H) // 2
        img = img[:, c0:c0 + 2 * H]
    else:
        h = W // 2
        r0 = (H - h) // 2
        img = img[r0:r0 + h, : 2 * h]
    return resample_envmap(srgb_to_linear(img / 255.0), n, "latlong", supersample)


_BUILTINS = {"sky": sky_envmap, "sun": sun_envmap, "constant": constant_envmap}

#: Real HDR maps shipped with the package (CC0, Poly Haven via Blender; lat-long 1024x512,
#: DWAB-compressed OpenEXR; ``data/hdri/LICENSE.txt`` beside them): usable by name.
SHIPPED_MAPS = ("courtyard", "forest", "interior", "studio", "sunset")
_HDRI_DIR = os.path.join(os.path.dirname(os.path.abspath(__file__)), "data", "hdri")


def shipped_map_path(name):
    """The file of a shipped map (:data:`SHIPPED_MAPS`), e.g. ``shipped_map_path("forest")``."""
    if name not in SHIPPED_MAPS:
        raise ValueError(f"{name!r} is not a shipped map; choose one of {', '.join(SHIPPED_MAPS)}")
    path = os.path.join(_HDRI_DIR, f"{name}.exr")
    if not os.path.isfile(path):
        raise FileNotFoundError(f"shipped map {name!r} is missing from this installation "
                                f"({path}); reinstall wavetensor")
    return path


def envmap_source(spec):
    """A map read once, resampled at any face side: returns ``at(n) -> (6, n, n, 3)``.

    Accepts what :func:`load_envmap` accepts.  A file (or a shipped map) is read, checked and
    clamped (one :class:`CodecNoiseWarning` at most) when this is called, not at every
    ``at(n)``: jobs that need the map at several face sizes read it once.
    """
    if isinstance(spec, str) and spec in _BUILTINS:
        return _BUILTINS[spec]
    if isinstance(spec, str) and spec.startswith("skimage:"):
        name = spec.split(":", 1)[1]
        return lambda n: skimage_envmap(name, n)
    if isinstance(spec, str) and spec in SHIPPED_MAPS:
        return _read_source(shipped_map_path(spec), name=spec)
    if isinstance(spec, str) and "{face}" not in spec and not os.path.splitext(spec)[1]:
        raise ValueError(f"envmap {spec!r}: no such map; use a built-in "
                         f"({', '.join(_BUILTINS)}), a shipped map ({', '.join(SHIPPED_MAPS)}), "
                         f"'skimage:<name>' or an image file ({' '.join(_READ_EXT)})")
    return _read_source(spec)


def load_envmap(spec, n):
    """A (6, n, n, 3) environment map from a name or a path.

    ``"sky"``, ``"sun"``, ``"constant"``: procedural built-ins; ``"courtyard"``,
    ``"forest"``, ``"interior"``, ``"studio"``, ``"sunset"``: the real HDR maps shipped with
    the package (:data:`SHIPPED_MAPS`, CC0); ``"skimage:<name>"``: a scikit-image picture as
    a panorama (:func:`skimage_envmap`); anything else: a file read by :func:`read_envmap`
    (a lossy codec's small negative noise clamped to 0 with one :class:`CodecNoiseWarning`).

    Parameters
    ----------
    spec : str
        A built-in or shipped name, ``"skimage:<name>"`` or an image path (lat-long 2:1 or
        cube cross 4:3).
    n : int
        Face side of the cube map, a power of two.

    Returns
    -------
    ndarray, shape (6, n, n, 3)
        Linear radiance.
    """
    n = _check_n(n)
    return envmap_source(spec)(n)
