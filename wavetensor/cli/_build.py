"""``wavetensor build``: compute a binding tensor's branches and store them in the cache."""
from __future__ import annotations

import argparse
import sys
import time

from wavetensor._engine import DEFAULT_TOL
from wavetensor._tensor import MODES
from wavetensor._validation import LAYOUTS, check_grid
from wavetensor.cli._common import CommandError, add_json_flag, print_json

NAME = "build"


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


def add_tensor_arguments(parser, default_order=None):
    """Options that select a tensor (shared by ``build`` and ``slice``)."""
    parser.add_argument("--families", "-f", type=parse_families, required=True,
                        metavar="F1,F2,...",
                        help="comma-separated families, one per factor (aliases allowed: "
                             "H, D4, D6, ...); a single family with --order repeats it")
    parser.add_argument("--shape", "-s", type=parse_shape, required=True, metavar="SHAPE",
                        help="grid: N (1-D), NxN (2-D) or 6xNxN (cube map); N a power of two")
    parser.add_argument("--order", type=int, default=default_order, metavar="D",
                        help="number of factors (2, 3 or 4); with one family, repeat it")
    parser.add_argument("--layout", choices=LAYOUTS, default="nonstandard",
                        help="2-D basis layout (default: nonstandard)")
    parser.add_argument("--levels", type=int, default=None, metavar="L",
                        help="decomposition levels (default: log2 N)")
    parser.add_argument("--mode", choices=MODES, default="discrete",
                        help="discrete (pixel-exact sums, default) or continuous integrals")
    parser.add_argument("--tol", type=float, default=DEFAULT_TOL, metavar="TOL",
                        help=f"relative pruning tolerance (default {DEFAULT_TOL:.3g})")
    parser.add_argument("--cache-dir", default=None, metavar="DIR",
                        help="user cache directory (default: $WAVETENSOR_CACHE or the "
                             "platform cache folder)")
    parser.add_argument("--no-cache", action="store_true",
                        help="compute in memory only: neither read nor write the cache")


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
                              progress=report)
    finally:
        if bar is not None:
            bar.close()
    return T, time.perf_counter() - t0


def register(subparsers):
    parser = subparsers.add_parser(
        NAME, help="compute a binding tensor and store it in the cache",
        description="Compute the binding coefficients of a mix of wavelet families (their "
                    "1-D branches and block combinations) and store them in the tensor "
                    "cache, or load them from it.  Prints nonzeros, branches, branch "
                    "entries, multiply-adds, time and the cache file.",
        epilog="example: wavetensor build --families haar,db3,db3 --shape 32x32")
    add_tensor_arguments(parser)
    parser.add_argument("--materialise", action="store_true",
                        help="also materialise the sorted COO arrays and time that step")
    add_json_flag(parser)
    parser.set_defaults(func=run)
    return parser


def summary(T, seconds):
    st = T.stats
    info = T.cache_info or {}
    return {
        "families": list(T.families), "shape": list(T.grid), "layout": T.layout,
        "levels": T.levels, "mode": T.mode, "tol": T.tol, "order": T.order,
        "size": T.shape[0], "nnz": int(T.nnz), "branches": int(st["branches"]),
        "entries": int(st["entries"]), "candidates": int(st["candidates"]),
        "ops": int(st["ops"]), "combinations": int(st["combinations"]),
        "pruned_max": st["pruned_max"], "seconds": seconds,
        "cache": {"status": info.get("status"), "path": info.get("path"),
                  "location": info.get("location"), "computed": info.get("computed", 0),
                  "problems": list(info.get("problems", []))},
    }


def run(args):
    T, seconds = build(args, progress=not args.json)
    out = summary(T, seconds)
    if args.materialise:
        t0 = time.perf_counter()
        T.coords  # noqa: B018 - materialise
        out["materialise_seconds"] = time.perf_counter() - t0
    if args.json:
        print_json(out)
        return 0
    c = out["cache"]
    print(f"tensor       {' x '.join(T.families)} on {'x'.join(map(str, T.grid))} "
          f"({T.layout if len(T.grid) > 1 else '1-D'}, levels {T.levels}, {T.mode})")
    print(f"size         {out['size']}^{T.order}")
    print(f"nnz          {out['nnz']}")
    print(f"branches     {out['branches']} ({c['computed']} computed now)")
    print(f"entries      {out['entries']} unique branch entries, "
          f"{out['combinations']} block combinations")
    print(f"ops          {out['ops']} multiply-adds")
    print(f"time         {seconds:.4f} s" + (f" (+ {out['materialise_seconds']:.4f} s "
                                             f"materialising)" if args.materialise else ""))
    print(f"cache        {c['status']}" + (f" ({c['location']})" if c["location"] else ""))
    if c["path"]:
        print(f"cache file   {c['path']}")
    return 0
