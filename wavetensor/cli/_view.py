"""``wavetensor view``: the interactive relighting viewer in the browser.

Parses the options, calls :func:`wavetensor.relight.view` (which serves the page until Ctrl-C)
and prints where the page is.
"""
from __future__ import annotations

import signal
import sys

from wavetensor.cli import _relight_checks as chk
from wavetensor.cli._common import positive_int
from wavetensor.cli._scene_args import add_scene_arguments, budget, family_triple

NAME = "view"


def _port(text):
    import argparse

    try:
        p = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not a port number") from None
    if not 0 <= p <= 65535:
        raise argparse.ArgumentTypeError(f"port {p}: give 1 to 65535 (0: any free port)")
    return p


def register(subparsers):
    from wavetensor.relight._inputs import MAP_NAMES
    from wavetensor.relight.viewer._model import METHODS

    parser = chk.track_given(subparsers.add_parser(
        NAME, help="interactive relighting viewer in the browser (needs the 'view' extra)",
        description="Serve a local web page showing the relit mesh: drag the environment map "
                    "to turn the light, orbit the camera, switch the method (Haar closed form, "
                    "D6 split route, factored contraction, pixel domain, double product, SH), "
                    "the bases, the boundary, the three budgets and the exposure, and compare "
                    "two methods side by side; the page reads out the time per frame, the error "
                    "against the pixel-domain truth on a vertex sample and the coefficients "
                    "used.  The rays are cast once, at --n (default 8: interactive on a "
                    "laptop).  Needs pip install \".[view]\".",
        epilog="example: wavetensor view --envmap sun --size 32 --n 8"))
    add_scene_arguments(parser)
    parser.set_defaults(n=8)
    parser.add_argument("--envmap", type=chk.nonempty("map name"), default="sky", metavar="MAP",
                        help=f"'sky', 'sun', 'constant', a shipped map ({', '.join(MAP_NAMES[3:])}),"
                             f" 'skimage:<name>' or an image file (default %(default)s)")
    parser.add_argument("--method", choices=tuple(METHODS), default="haar",
                        help="the first frame's method (default %(default)s)")
    parser.add_argument("--families", "-f", type=family_triple, default=None, metavar="V,T,L",
                        help="the first frame's bases (default: haar,haar,haar for haar, "
                             "else haar,db3,db3)")
    parser.add_argument("--boundary", choices=("interval", "periodic"), default="interval",
                        help="wavelets on each cube face (default %(default)s)")
    for flag, what in (("--v-budget", "visibility"), ("--t-budget", "transport"),
                       ("--l-budget", "lighting")):
        parser.add_argument(flag, type=budget, default=64, metavar="K",
                            help=f"the first frame's {what} coefficients (default 64)")
    parser.add_argument("--exposure", type=chk.finite_float, default=0.0, metavar="STOPS",
                        help="the first frame's exposure in stops (default 0)")
    parser.add_argument("--subdivide", type=chk.subdivide_levels, default=0, metavar="K",
                        help="split every triangle into 4, K times, before casting rays")
    parser.add_argument("--truth-sample", type=positive_int, default=1024, metavar="K",
                        help="vertices of the pixel-domain truth the error is measured on "
                             "(default %(default)s)")
    parser.add_argument("--store", type=chk.nonempty("store folder"), default=None,
                        metavar="DIR", help="view a store from 'wavetensor precompute' (its "
                                            "scene, n, bases and budgets; haar/split/basis)")
    parser.add_argument("--host", default="127.0.0.1",
                        help="address to bind (default %(default)s: this machine only)")
    parser.add_argument("--port", type=_port, default=8080, metavar="P",
                        help="port (default %(default)s; 0: any free port)")
    parser.add_argument("--no-browser", action="store_true",
                        help="do not open the page in the default browser")
    parser.set_defaults(func=run)
    return parser


def run(args):
    from wavetensor.relight.viewer import require_view_deps, view

    chk.check_scene_options(args)
    chk.refuse_given(args, ["image_size"], "to view (the page renders the mesh itself)")
    if args.store is not None:
        chk.refuse_given(args, ["scene", "size", "up", "brdf", "exponent", "n", "subdivide"],
                         "with --store (the store holds the scene, n and BRDF)")
    require_view_deps()
    if any(b is None for b in (args.v_budget, args.t_budget, args.l_budget)):
        raise ValueError("--v-budget/--t-budget/--l-budget 'all': give a number (the page's "
                         "sliders go up to 6 n^2)")

    # The page says Ctrl-C stops it.  A process inherits SIGINT ignored (a background job, a
    # parent that ignores it: Python then keeps the ignore) or blocked (the parent's signal
    # mask: the full test suite's pytest process passed one on), and Ctrl-C would do nothing.
    signal.signal(signal.SIGINT, signal.default_int_handler)
    signal.pthread_sigmask(signal.SIG_UNBLOCK, {signal.SIGINT})

    def announce(url):
        print(f"wavetensor view: serving {url} (Ctrl-C to stop)", flush=True)

    view(args.scene, args.envmap, n=args.n, brdf=args.brdf, exponent=args.exponent,
         size=args.size, up=args.up, subdivide=args.subdivide, store=args.store,
         families=args.families, method=args.method, boundary=args.boundary,
         v_budget=args.v_budget, t_budget=args.t_budget, l_budget=args.l_budget,
         exposure=args.exposure, truth_sample=args.truth_sample, host=args.host,
         port=args.port, open_browser=not args.no_browser, progress=not args.no_progress,
         announce=announce)
    print("wavetensor view: stopped", file=sys.stderr)
    return 0
