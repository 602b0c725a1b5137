"""``wavetensor families``: the supported wavelet families and how orthonormal they are."""
from __future__ import annotations

from wavetensor._families import PUBLISHED_N, family_table
from wavetensor.cli._common import CommandError, add_json_flag, power_of_two, print_json

NAME = "families"
DEFAULT_N = PUBLISHED_N
MAX_N = 2048


def register(subparsers):
    parser = subparsers.add_parser(
        NAME, help="list the supported wavelet families",
        description="List the supported orthogonal wavelet families with their aliases, filter "
                    "length, vanishing moments and orthonormality defect max|W W^T - I| of "
                    "the periodized DWT matrix: measured now on the shipped (repaired) filters, "
                    "and as recorded for PyWavelets' published filter table (n = 64).")
    parser.add_argument("names", nargs="*", metavar="FAMILY",
                        help="families or aliases to show (default: all)")
    parser.add_argument("--n", type=power_of_two(MAX_N), default=DEFAULT_N, metavar="N",
                        help=f"grid size of the measured defect (power of two, default "
                             f"{DEFAULT_N})")
    add_json_flag(parser)
    parser.set_defaults(func=run)
    return parser


def run(args):
    try:
        table = family_table(args.names, args.n)
    except (ValueError, TypeError) as exc:
        raise CommandError(str(exc)) from None
    if args.json:
        print_json({"n": args.n, "published_n": PUBLISHED_N, "families": table})
        return 0
    header = ("family", "aliases", "length", "vanishing", f"defect (n={args.n})",
              f"published (n={PUBLISHED_N})")
    body = [(r["name"], ",".join(r["aliases"]) or "-", str(r["filter_length"]),
             str(r["vanishing_moments"]), f"{r['defect']:.1e}", f"{r['published_defect']:.1e}")
            for r in table]
    widths = [max(len(row[i]) for row in [header, *body]) for i in range(len(header))]
    for k, row in enumerate([header, *body]):
        print("  ".join(cell.ljust(w) if i < 2 else cell.rjust(w)
                        for i, (cell, w) in enumerate(zip(row, widths))).rstrip())
        if k == 0:
            print("  ".join("-" * w for w in widths))
    return 0
