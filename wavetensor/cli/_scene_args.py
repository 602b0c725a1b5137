"""Argument types and options shared by ``relight``, ``demo`` and ``bench``."""
from __future__ import annotations

import argparse

from wavetensor.cli._common import power_of_two
from wavetensor.cli._relight_checks import finite_float, knot_size, nonempty

__all__ = ["MAX_N", "add_scene_arguments", "angle_pair", "budget", "budget_list", "family_triple",
           "image_size", "scene_kwargs"]

MAX_N = 128
#: A cube-map face side: a power of two between 2 and MAX_N (argparse type).
cube_side = power_of_two(MAX_N)


def budget(text):
    """A coefficient budget: a positive integer, or ``all`` (keep every coefficient)."""
    t = str(text).strip().lower()
    if t in ("all", "none", "full"):
        return None
    try:
        b = int(t)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not a budget (a positive integer or "
                                         f"'all')") from None
    if b < 1:
        raise argparse.ArgumentTypeError(f"budget {b}: keep at least one coefficient "
                                         f"('all' keeps every one)")
    return b


def budget_list(text):
    """Comma-separated budgets, e.g. ``16,64,128`` (``all`` allowed)."""
    parts = [p for p in str(text).split(",") if p.strip()]
    if not parts:
        raise argparse.ArgumentTypeError("give at least one budget, e.g. 16,64,128")
    return [budget(p) for p in parts]


def family_triple(text):
    """``haar,db3,db3`` -> the canonical (V, T, L) families."""
    from wavetensor._families import canonical

    names = [p.strip() for p in str(text).split(",") if p.strip()]
    if len(names) != 3:
        raise argparse.ArgumentTypeError(f"{text!r}: give three families, for visibility, "
                                         f"transport and lighting (e.g. haar,db3,db3)")
    try:
        return tuple(canonical(x) for x in names)
    except (TypeError, ValueError) as exc:
        raise argparse.ArgumentTypeError(str(exc)) from None


def angle_pair(text):
    """``25,35`` -> (25.0, 35.0): elevation and azimuth in degrees."""
    try:
        elevation, azimuth = (float(v) for v in str(text).split(","))
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not ELEVATION,AZIMUTH in degrees, e.g. "
                                         f"25,35") from None
    if not -90 < elevation < 90:
        raise argparse.ArgumentTypeError(f"elevation {elevation:g} must lie in (-90, 90)")
    return elevation, azimuth


def image_size(text):
    """``480x360`` -> (480, 360), each side between 16 and 4096."""
    try:
        w, h = (int(v) for v in str(text).lower().split("x"))
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not an image size such as 480x360") \
            from None
    if not (16 <= w <= 4096 and 16 <= h <= 4096):
        raise argparse.ArgumentTypeError(f"image size {w}x{h} must be between 16 and 4096")
    return w, h


def exponent_list(text):
    """``8,32,128`` -> [8.0, 32.0, 128.0]: one or more positive lobe exponents."""
    from wavetensor.cli._relight_checks import finite_float

    out = []
    for part in str(text).split(","):
        v = finite_float(part)
        if not (v > 0 and v < 1e6):
            raise argparse.ArgumentTypeError(f"exponent must be positive and below 1e6, "
                                             f"got {part!r}")
        out.append(v)
    if len(out) > 16:
        raise argparse.ArgumentTypeError(f"{len(out)} exponents: give at most 16")
    return out


def add_scene_arguments(parser, default_scene="knot", default_brdf="glossy",
                        exponents=False):
    """Scene, BRDF, resolution and progress options (``exponents``: --exponent takes a
    comma-separated list)."""
    from wavetensor.relight._inputs import BRDFS

    parser.add_argument("--scene", type=nonempty("scene"), default=default_scene, metavar="SCENE",
                        help="'knot' (built-in procedural torus knot over a ground plane), a "
                             "PyVista bundled mesh (airplane, ant, nut, sphere, globe) or a "
                             "mesh file (.obj .ply .stl .off .glb) (default %(default)s)")
    parser.add_argument("--size", type=knot_size, default=64, metavar="S",
                        help="resolution of the 'knot' scene, 2 to 2048 (64: 12,417 vertices; "
                             "default %(default)s)")
    parser.add_argument("--up", choices=("y", "z", "x"), default="y",
                        help="up axis of a mesh file or PyVista mesh (default y)")
    parser.add_argument("--brdf", choices=BRDFS, default=default_brdf,
                        help="lambert, glossy (Phong lobe + diffuse) or blinn (default "
                             "%(default)s)")
    if exponents:
        parser.add_argument("--exponent", type=exponent_list, default=[32.0],
                            metavar="S[,S...]",
                            help="glossy lobe exponent; several (8,32,128) relight every "
                                 "material from one visibility precomputation through the "
                                 "view-dependent BRDF tables (default 32)")
    else:
        parser.add_argument("--exponent", type=finite_float, default=32.0, metavar="S",
                            help="glossy lobe exponent (default %(default)s)")
    parser.add_argument("--n", type=cube_side, default=32, metavar="N",
                        help="cube-map face side, a power of two (default %(default)s)")
    parser.add_argument("--image-size", type=image_size, default=None, metavar="WxH",
                        help="size of the rendered views (default 480x360)")
    parser.add_argument("--no-progress", action="store_true",
                        help="no progress bars (they go to stderr)")


def scene_kwargs(args):
    """The library keyword arguments of the options :func:`add_scene_arguments` adds."""
    return {"scene": args.scene, "size": args.size, "up": args.up, "brdf": args.brdf,
            "exponent": args.exponent, "n": args.n, "image_size": args.image_size,
            "progress": not args.no_progress}
