"""``wavetensor bench``: speed versus accuracy of the relighting methods.

Parses the options, calls :func:`wavetensor.relight.bench` (which documents what is run and
written) and prints its summary.
"""
from __future__ import annotations

from wavetensor.cli import _relight_checks as chk
from wavetensor.cli._common import add_json_flag, positive_int, print_json
from wavetensor.cli._scene_args import add_scene_arguments, budget_list, scene_kwargs

NAME = "bench"


def register(subparsers):
    from wavetensor.relight._inputs import MAP_NAMES

    parser = chk.track_given(subparsers.add_parser(
        NAME, help="speed versus accuracy of the relighting methods (JSON + chart)",
        description="Time every relighting method (pixel domain at n, n/2, n/4; Haar triple "
                    "product of Ng et al.; D6 triple product through the binding tensor and "
                    "through the factored contraction; mixed bases) at several budgets on the "
                    "smooth and the sharp map, and chart relative L2 image error against time "
                    "per relit frame and against numbers stored per vertex, with the Pareto "
                    "fronts.  Writes relight.json and speed_accuracy.png.",
        epilog="example: wavetensor bench --out bench/ (benchmarks/bench_relight.py writes "
               "benchmarks/results/relight.json and docs/figures/speed_accuracy.png)"))
    add_scene_arguments(parser)
    parser.add_argument("--budgets", type=budget_list, default=[32, 64, 128, 256],
                        metavar="K,K,...",
                        help="budgets, the same for V and T (per vertex) and L (default "
                             "32,64,128,256)")
    parser.add_argument("--maps", type=chk.nonempty("map list"), default="sky,sun", metavar="MAP,MAP",
                        help=f"maps by name: {', '.join(MAP_NAMES)} (default sky,sun)")
    parser.add_argument("--frames", type=chk.frame_count, default=5, metavar="F",
                        help="frames timed per configuration, 1 to 1000 (default %(default)s)")
    parser.add_argument("--tensor-frames", type=chk.frame_count, default=3, metavar="F",
                        help="frames for the (slow) binding-tensor route, 1 to 1000 (default "
                             "%(default)s)")
    parser.add_argument("--tensor-max-budget", type=positive_int, default=128,
                        metavar="K", help="largest budget timed through the binding tensor "
                                          "(default %(default)s)")
    parser.add_argument("--out", "-o", type=chk.nonempty("output folder"), default="wavetensor-bench",
                        metavar="DIR",
                        help="output folder for relight.json and speed_accuracy.png (default "
                             "%(default)s)")
    parser.add_argument("--json-path", type=chk.nonempty("JSON path"), default=None, metavar="PATH",
                        help="where to write the JSON (default DIR/relight.json)")
    parser.add_argument("--figure", type=chk.nonempty("figure path"), default=None, metavar="PNG",
                        help="where to write the chart (default DIR/speed_accuracy.png)")
    add_json_flag(parser)
    parser.set_defaults(func=run)
    return parser


def run(args):
    from wavetensor.relight import bench

    chk.check_scene_options(args)
    if args.json_path is not None and args.figure is not None:
        chk.refuse_given(args, ["out"], "with both --json-path and --figure (nothing is written to it)")
    doc = bench(budgets=args.budgets, maps=args.maps, frames=args.frames,
                tensor_frames=args.tensor_frames, tensor_max_budget=args.tensor_max_budget,
                out=args.out, json_path=args.json_path, figure=args.figure,
                **scene_kwargs(args))
    if args.json:
        print_json(doc)
    else:
        _print(doc)
    return 0


def _print(doc):
    st = doc["settings"]
    print(f"{st['scene']}: {st['vertices']} vertices, n = {st['n']}, {st['brdf']}, "
          f"{st['threads']} thread(s); precompute {doc['precompute']['seconds']:.0f} s")
    print(f"{'map':<5}{'method':<13}{'budget':>7}{'rel. L2':>10}{'s/frame':>10}"
          f"{'stored/vtx':>11}{'nnz(M)':>10}")
    for r in doc["records"]:
        b = r["point"]
        print(f"{r['map']:<5}{r['method']:<13}{b:>7}{r['relative_l2']:10.4g}"
              f"{r['time_per_frame_s']:10.4f}{r['stored_per_vertex']:11.0f}"
              f"{r.get('nnz_M', 0):>10}")
    c = doc["d6_vs_haar"]
    print(f"\n{c['question']} factored: {'yes' if c['within_3x_basis'] else 'no'} (ratio "
          f"{c['ratio_range_basis'][0]:.1f}-{c['ratio_range_basis'][1]:.1f}x); tensor: "
          f"{'yes' if c['within_3x_tensor'] else 'no'}"
          + (f" ({c['ratio_range_tensor'][0]:.1f}-{c['ratio_range_tensor'][1]:.1f}x)"
             if c["ratio_range_tensor"] else "")
          + (f"; interval (factored): {c['ratio_range_interval'][0]:.1f}-"
             f"{c['ratio_range_interval'][1]:.1f}x" if c["ratio_range_interval"] else ""))
    print(f"wrote {doc['json']} and {doc['figure']} (wall {doc['wall_s']:.0f} s)")
