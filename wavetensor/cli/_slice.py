"""``wavetensor slice``: a picture of a binding-tensor slice (or of the whole tensor)."""
from __future__ import annotations

import argparse

from wavetensor.cli._common import CommandError, add_json_flag, path_arg, print_json
from wavetensor.cli._tensor_args import add_tensor_arguments, build

NAME = "slice"


def _window(text):
    try:
        w, h = (int(v) for v in str(text).lower().split("x"))
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not a window size such as 900x900") \
            from None
    if not (64 <= w <= 8192 and 64 <= h <= 8192):
        raise argparse.ArgumentTypeError(f"window {w}x{h} must be between 64 and 8192 pixels")
    return w, h


def register(subparsers):
    parser = subparsers.add_parser(
        NAME, help="draw a tensor slice (or the whole tensor in 3-D) to a PNG",
        description="Render the slice C[..., K, ...] of an order-3 binding tensor (the whole "
                    "matrix for order 2) like Figures 2 and 5 of Michiels et al.: positive "
                    "entries red, negative blue (shade: log10 magnitude), zeros blank, block "
                    "boundaries between levels drawn as lines.  --3d draws every nonzero of "
                    "the tensor as a point cloud instead.  Rendered off-screen with PyVista.",
        epilog="example: wavetensor slice --families haar,haar,haar --shape 32 --axis 2 "
               "--index 20 --out slice.png")
    add_tensor_arguments(parser)
    parser.add_argument("--axis", type=int, default=2, help="axis to fix (default 2)")
    parser.add_argument("--index", "-k", type=int, default=None, metavar="K",
                        help="index on that axis (default: the middle of the second-finest "
                             "level's block)")
    parser.add_argument("--out", "-o", type=path_arg, default="slice.png", metavar="PNG",
                        help="output image (default slice.png)")
    parser.add_argument("--3d", dest="three_d", action="store_true",
                        help="render the whole tensor's nonzeros as a 3-D point cloud")
    parser.add_argument("--scale", choices=("log", "linear", "sign"), default="log",
                        help="colour shade: log magnitude (default), linear, or sign only")
    parser.add_argument("--window", type=_window, default=None, metavar="WxH",
                        help="image size in pixels (default 1000x820 for slices, 900x900 for --3d)")
    parser.add_argument("--max-points", type=int, default=2_000_000, metavar="M",
                        help="--3d: draw a random subset above M nonzeros (default 2000000)")
    parser.add_argument("--title", default=None, help="title text (default: describe it)")
    add_json_flag(parser)
    parser.set_defaults(func=run)
    return parser


def run(args):
    from wavetensor import _slice_plot

    _slice_plot.check_output_path(args.out)
    T, seconds = build(args, progress=not args.json)
    if T.order not in (2, 3):
        raise CommandError(f"pictures need 2 or 3 families, got {T.order}")
    if args.three_d:
        if T.order != 3:
            raise CommandError("--3d needs three families")
        out = _slice_plot.render_cloud(T, args.out, window=args.window or (900, 900), scale=args.scale,
                                       max_points=args.max_points, title=args.title)
    else:
        axis = T._check_axis(args.axis) if T.order == 3 else 0
        index = _slice_plot.default_index(T) if args.index is None else args.index
        if T.order == 3:
            try:
                index = T._check_index(index)
            except IndexError as exc:
                raise CommandError(f"--index: {exc}") from None
        out = _slice_plot.render_slice(T, axis, index, args.out, window=args.window or (1000, 820),
                                       scale=args.scale, title=args.title)
        out.update(axis=axis, index=index)
    out.update(families=list(T.families), shape=list(T.grid), build_seconds=seconds,
               cache=(T.cache_info or {}).get("status"))
    if args.json:
        print_json(out)
    else:
        print(f"wrote {out['path']}")
    return 0
