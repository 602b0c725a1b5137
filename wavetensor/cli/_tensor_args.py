"""Options that select a binding tensor, shared by ``wavetensor build`` and ``wavetensor slice``,
and the one call that builds (or loads) it."""
from __future__ import annotations

import argparse
import sys
import time

from wavetensor._engine import DEFAULT_TOL
from wavetensor._tensor import MODES
from wavetensor._validation import LAYOUTS, check_grid
from wavetensor.cli._common import CommandError, path_arg

__all__ = ["parse_shape", "parse_families", "add_tensor_arguments", "families_arg", "build"]


def parse_shape(text):
    """``"32"``, ``"32x32"`` or ``"6x8x8"`` -> tuple of ints (argparse type)."""
    try:
        shape = tuple(int(part) for part in str(text).lower().replace("*", "x").split("x"))
    except ValueError:
        raise argparse.ArgumentTypeError(
            f"{text!r} is not a grid shape such as 64, 32x32 or 6x16x16") from None
    try:
        check_grid(shape)
    except (TypeError, ValueError) as exc:
        raise argparse.ArgumentTypeError(str(exc)) from None
    return shape


def parse_families(text):
    """``"haar,db3,db3"`` -> list of names (checked later, with the order)."""
    parts = [part.strip() for part in str(text).split(",")]
    if not any(parts):
        raise argparse.ArgumentTypeError("give at least one family, e.g. haar,db3,db3")
    if not all(parts):
        raise argparse.ArgumentTypeError(f"{text!r} has an empty family name; give one name "
                                         f"per factor, e.g. haar,db3,db3")
    return parts


def add_tensor_arguments(parser, default_order=None, required=True):
    """Options that select a tensor (shared by ``build`` and ``slice``)."""
    parser.add_argument("--families", "-f", type=parse_families, required=required,
                        metavar="F1,F2,...",
                        help="comma-separated families, one per factor (aliases allowed: "
                             "H, D4, D6, ...); a single family with --order repeats it")
    parser.add_argument("--shape", "-s", type=parse_shape, required=required, metavar="SHAPE",
                        help="grid: N (1-D), NxN (2-D) or 6xNxN (cube map); N a power of two")
    parser.add_argument("--order", type=int, default=default_order, metavar="D",
                        help="number of factors (2, 3 or 4); with one family, repeat it")
    parser.add_argument("--layout", choices=LAYOUTS, default="nonstandard",
                        help="2-D basis layout (default: nonstandard)")
    parser.add_argument("--boundary", choices=("periodic", "interval"), default="periodic",
                        help="periodized wavelets (default) or boundary-adapted ones on the "
                             "interval (docs/design.md §2.1; Haar is the same either way)")
    parser.add_argument("--levels", type=int, default=None, metavar="L",
                        help="decomposition levels (default: log2 N)")
    parser.add_argument("--mode", choices=MODES, default="discrete",
                        help="discrete (pixel-exact sums, default) or continuous integrals")
    parser.add_argument("--tol", type=float, default=DEFAULT_TOL, metavar="TOL",
                        help=f"pruning tolerance: 1-D branch entries with |c| <= TOL * S are "
                             f"dropped, S >= max|C| (1 in discrete mode; docs/engine.md) "
                             f"(default {DEFAULT_TOL:.3g})")
    parser.add_argument("--cache-dir", type=path_arg, default=None, metavar="DIR",
                        help="user cache directory (default: $WAVETENSOR_CACHE or the "
                             "platform cache folder)")
    parser.add_argument("--no-cache", action="store_true",
                        help="compute in memory only: neither read nor write the cache")
    add_database_argument(parser)


def add_database_argument(parser):
    """The repeated ``--database DIR`` option (read-only databases searched first)."""
    parser.add_argument("--database", action="append", type=path_arg, default=None,
                        metavar="DIR",
                        help="read-only tensor database searched after the user cache "
                             "(repeatable; then $WAVETENSOR_DATABASES, then the shipped one)")


def families_arg(args):
    """The families of ``--families`` with ``--order`` applied (one family repeated)."""
    names = list(args.families)
    if args.order is not None:
        if len(names) == 1:
            names = names * args.order
        elif len(names) != args.order:
            raise CommandError(f"--order {args.order} does not match the {len(names)} "
                               f"families given")
    return names


def build(args, progress=True):
    """Build (or load) the tensor the arguments describe; return (tensor, seconds)."""
    import wavetensor as wt

    bar = None

    def report(done, total):
        nonlocal bar
        if bar is None and progress:
            from tqdm import tqdm

            bar = tqdm(total=total, desc="branches", unit="br", file=sys.stderr,
                       disable=None, leave=False)
        if bar is not None:
            bar.n = done
            bar.refresh()

    t0 = time.perf_counter()
    try:
        T = wt.binding_tensor(families_arg(args), args.shape, layout=args.layout,
                              levels=args.levels, mode=args.mode, tol=args.tol,
                              cache=not args.no_cache, cache_dir=args.cache_dir,
                              progress=report, databases=args.database,
                              boundary=args.boundary)
    finally:
        if bar is not None:
            bar.close()
    return T, time.perf_counter() - t0
