"""Option checks of ``relight``, ``demo``, ``bench`` and ``precompute`` (issue 20).

Bounded counts, non-empty paths, and options that do not apply: each command records which
options were given on the command line (:func:`track_given`), and refuses one that would be
silently ignored in the mode it runs in (:func:`refuse_given`, exit 2).
"""
from __future__ import annotations

import argparse
import math

from wavetensor.cli._common import CommandError

__all__ = ["frame_count", "knot_size", "subdivide_levels", "finite_float", "nonempty", "track_given", "given",
           "refuse_given", "check_scene_options"]


def _bounded_int(text, lo, hi, what):
    try:
        v = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not an integer") from None
    if not lo <= v <= hi:
        raise argparse.ArgumentTypeError(f"{what} {v}: give {lo} to {hi}")
    return v


def frame_count(text):
    """Frames to time: 1 to MAX_FRAMES."""
    from wavetensor.relight._defaults import MAX_FRAMES

    return _bounded_int(text, 1, MAX_FRAMES, "frames")


def knot_size(text):
    """Resolution of the built-in knot: 2 to MAX_KNOT_SIZE."""
    from wavetensor.relight._defaults import MAX_KNOT_SIZE

    return _bounded_int(text, 2, MAX_KNOT_SIZE, "knot size")


def subdivide_levels(text):
    """Levels of triangle subdivision: 0 to MAX_SUBDIVIDE."""
    from wavetensor.relight._defaults import MAX_SUBDIVIDE

    return _bounded_int(text, 0, MAX_SUBDIVIDE, "subdivide levels")


def finite_float(text):
    """A finite number (no nan, no inf)."""
    try:
        v = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not a number") from None
    if not math.isfinite(v):
        raise argparse.ArgumentTypeError(f"{text!r}: give a finite number")
    return v


def nonempty(what):
    """An argparse type refusing an empty (or blank) name: ``--out ""`` would write into the
    working directory, ``--envmap ""`` or ``--scene ""`` name nothing."""
    def parse(text):
        if not str(text).strip():
            raise argparse.ArgumentTypeError(f"empty {what}; give a name")
        return str(text)
    parse.__name__ = what.replace(" ", "_")
    return parse


class _GivenStore(argparse._StoreAction):
    def __call__(self, parser, namespace, values, option_string=None):
        super().__call__(parser, namespace, values, option_string)
        _mark(namespace, self.dest, option_string)


class _GivenTrue(argparse._StoreTrueAction):
    def __call__(self, parser, namespace, values, option_string=None):
        super().__call__(parser, namespace, values, option_string)
        _mark(namespace, self.dest, option_string)


def _mark(namespace, dest, option_string):
    marks = dict(getattr(namespace, "given_options", None) or {})
    marks[dest] = option_string
    namespace.given_options = marks


def track_given(parser):
    """Make ``parser``'s store and store_true options record that they were given (call it
    before adding the options)."""
    for name in (None, "store"):
        parser.register("action", name, _GivenStore)
    parser.register("action", "store_true", _GivenTrue)
    return parser


def given(args):
    """dest -> the option string used, for every tracked option given on the command line."""
    return dict(getattr(args, "given_options", None) or {})


def refuse_given(args, dests, why):
    """CommandError (exit 2) naming the first of ``dests`` that was given: it ``why``."""
    marks = given(args)
    used = [marks[d] for d in dests if d in marks]
    if used:
        raise CommandError(f"{', '.join(used)} {'does' if len(used) == 1 else 'do'} not apply "
                           f"{why}; drop {'it' if len(used) == 1 else 'them'}")


def check_scene_options(args):
    """Refuse scene options that the chosen scene or BRDF ignores."""
    from wavetensor.relight._scene import PYVISTA_MESHES

    knot = args.scene in ("knot", "procedural")
    if not knot:
        refuse_given(args, ["size"], f"to scene {args.scene!r} (it sets the resolution of the "
                                     f"built-in 'knot' only)")
    if knot:
        refuse_given(args, ["up"], "to the built-in 'knot' (it is made +Y up; --up turns "
                                   f"mesh files and PyVista meshes ({', '.join(PYVISTA_MESHES)}))")
    if getattr(args, "brdf", None) == "lambert":
        refuse_given(args, ["exponent"], "to --brdf lambert (it has no lobe)")


#: ``relight`` options that only the scene mode uses (with --store the store holds the scene,
#: n, BRDF and budgets, and no views are rendered).
_SCENE_ONLY = ["scene", "size", "up", "brdf", "exponent", "n", "image_size", "v_budget",
               "t_budget", "boundary", "exposure", "subdivide"]
#: ``relight`` options the model search of --target-error does not use.
_NOT_ADAPTIVE = ["method", "image_size", "frames", "camera", "rotate_env", "exposure",
                 "subdivide", "orbit", "lookup", "table_resolution"]


def check_relight_modes(args):
    """Refuse ``relight`` options that the mode chosen (scene, --store, --target-error)
    would silently ignore."""
    if args.store is not None:
        if args.target_error is not None:
            raise CommandError("--target-error searches models on a scene; it does not "
                               "apply to --store (drop one of them)")
        refuse_given(args, _SCENE_ONLY, "to --store (the store holds the scene, n, BRDF and "
                                        "V/T budgets, and no views are rendered)")
        return
    refuse_given(args, ["keep_rows", "truth_sample"], "without --store")
    if args.target_error is not None:
        refuse_given(args, _NOT_ADAPTIVE, "to --target-error (the model search times "
                                          "vertex radiance and renders no views)")
    check_scene_options(args)
