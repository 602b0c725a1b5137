"""``relight`` options of the changing view: --orbit, --lookup, --table-resolution (and
several --exponent values), their checks and the library keyword arguments they become."""
from __future__ import annotations

import argparse

from wavetensor.cli._common import CommandError
from wavetensor.cli._relight_checks import _bounded_int, finite_float, refuse_given

#: ``relight --store`` options that apply only with --orbit (the store's T rows hold one view).
_STORE_ORBIT = ["camera", "rotate_env", "lookup", "table_resolution"]


def table_resolution(text):
    """Side of a BRDF table's grid of mirror directions: a power of two, 2 to 64."""
    v = _bounded_int(text, 2, 64, "table resolution")
    if v & (v - 1):
        raise argparse.ArgumentTypeError(f"table resolution {v}: give a power of two (2, 4, "
                                         f"8, 16, 32 or 64)")
    return v


def add_dynamic_arguments(parser):
    parser.add_argument("--orbit", type=finite_float, default=None, metavar="DEG",
                        help="turn the camera DEG degrees per frame about the up axis (from "
                             "--camera, default 25,35), with --rotate-env the map's turn per "
                             "frame: light and camera change every frame, visibility is cast "
                             "once and the transport comes from the BRDF's view-dependent "
                             "table (routes haar, entry, basis, tensor)")
    parser.add_argument("--lookup", choices=("smooth", "nearest", "exact"), default=None,
                        help="with --orbit or several exponents: interpolation between the "
                             "table's directions (default smooth)")
    parser.add_argument("--table-resolution", type=table_resolution, default=None,
                        metavar="M",
                        help="with --orbit or several exponents: side of the table's grid of "
                             "mirror directions, a power of two 2..64 (default 16)")


def dynamic_kwargs(args, scene_kw):
    """The changing-view keyword arguments of :func:`wavetensor.relight.relight` (empty for
    the fixed view, whose one exponent goes into ``scene_kw``)."""
    if args.orbit is not None or len(args.exponent) > 1 or args.method == "entry":
        return {"orbit": args.orbit, "lookup": args.lookup or "smooth",
                "table_resolution": args.table_resolution}
    refuse_given(args, ["lookup", "table_resolution"],
                 "without --orbit, several --exponent values or --method entry (the fixed view "
                 "uses no BRDF table)")
    scene_kw["exponent"] = args.exponent[0]
    return {}


def single_exponent(args):
    """The one --exponent of a mode that relights one material (--target-error)."""
    if len(args.exponent) > 1:
        raise CommandError("--target-error searches models for one material: give one "
                           "--exponent")
    return args.exponent[0]


def check_store_orbit(args):
    """With --store: no fixed-view baseline, the changing-view options need --orbit, and
    --orbit needs --keep-rows."""
    if args.method in ("double", "sh"):
        raise CommandError(f"--method {args.method} (a fixed-view baseline) precomputes its "
                           f"own V·T; it does not apply to --store")
    if getattr(args, "orbit", None) is None:
        refuse_given(args, _STORE_ORBIT, "to --store without --orbit (the store's transport "
                                         "rows hold one view)")
    elif not args.keep_rows:
        raise CommandError("--orbit with --store needs --keep-rows (every visibility row in "
                           "memory: the grouped route's per-frame products would be repeated "
                           "per chunk)")


def store_orbit_kwargs(args):
    """The keyword arguments of ``relight_store`` for --store --orbit (empty without)."""
    if args.orbit is None:
        return {}
    return {"orbit": args.orbit, "rotate_env": args.rotate_env, "camera": args.camera,
            "lookup": args.lookup or "smooth", "table_resolution": args.table_resolution}
