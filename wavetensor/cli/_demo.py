"""``wavetensor demo``: the paper's relighting comparison (Figures 8-10) on built-in defaults.

Parses the options, calls :func:`wavetensor.relight.demo` (which documents what is run and
written) and prints its summary.
"""
from __future__ import annotations

import os

from wavetensor.cli import _relight_checks as chk
from wavetensor.cli._common import add_json_flag, positive_int, print_json
from wavetensor.cli._scene_args import add_scene_arguments, budget_list, scene_kwargs

NAME = "demo"


def register(subparsers):
    parser = chk.track_given(subparsers.add_parser(
        NAME, help="the relighting demo: Haar vs D6 figures, metrics and speed chart",
        description="Reproduce the relighting comparison of Michiels et al. (Figures 8-10) on "
                    "built-in defaults: a 12,417-vertex self-shadowing scene, the smooth 'sky' "
                    "and sharp 'sun' maps on 6x32x32 cube maps; ground truth, Haar (Ng et al. "
                    "closed form, all factors Haar) and D6 lighting/transport with Haar "
                    "visibility (periodized faces: binding tensor; interval faces: factored "
                    "contraction) at 16, 64 and 128 lighting coefficients; "
                    "lighting in Haar / Coif5 / Sym5 with the rest fixed.  Writes figures, "
                    "metrics.json and the speed-versus-accuracy chart to --out.",
        epilog="example: wavetensor demo --out wavetensor-demo/"))
    add_scene_arguments(parser)
    parser.add_argument("--budgets", type=budget_list, default=[16, 64, 128], metavar="K,K,K",
                        help="lighting budgets, the columns of the figures (default 16,64,128)")
    parser.add_argument("--v-budget", type=positive_int, default=128, metavar="K",
                        help="visibility coefficients kept per vertex (default %(default)s)")
    parser.add_argument("--t-budget", type=positive_int, default=128, metavar="K",
                        help="transport coefficients kept per vertex (default %(default)s)")
    parser.add_argument("--mixed-budget", type=positive_int, default=64, metavar="K",
                        help="lighting budget of the mixed-bases figure (default %(default)s)")
    parser.add_argument("--frames", type=chk.frame_count, default=3, metavar="F",
                        help="frames timed per configuration, 1 to 1000 (the lighting turns 20 "
                             "degrees per frame; the median is reported; default %(default)s)")
    parser.add_argument("--orbit", type=chk.finite_float, default=30.0, metavar="DEG",
                        help="the orbit sequence: the camera turns DEG degrees per frame and "
                             "the sky map 15 (D6 through the view-dependent BRDF table); 0 "
                             "skips it (default %(default)s)")
    parser.add_argument("--orbit-frames", type=chk.frame_count, default=12, metavar="F",
                        help="frames of the orbit sequence (default %(default)s)")
    parser.add_argument("--out", "-o", type=chk.nonempty("output folder"), default="wavetensor-demo",
                        metavar="DIR",
                        help="output folder (default %(default)s)")
    add_json_flag(parser)
    parser.set_defaults(func=run)
    return parser


def run(args):
    from wavetensor.relight import demo

    chk.check_scene_options(args)
    summary = demo(budgets=args.budgets, v_budget=args.v_budget, t_budget=args.t_budget,
                   mixed_budget=args.mixed_budget, frames=args.frames, out=args.out,
                   orbit=args.orbit, orbit_frames=args.orbit_frames,
                   **scene_kwargs(args))
    if args.json:
        print_json(summary)
    else:
        _print_summary(summary, summary["settings"]["budgets"])
    return 0


def _print_summary(s, budgets):
    st = s["settings"]
    print(f"{st['scene']}: {st['vertices']} vertices, 6x{st['n']}x{st['n']} cube maps, "
          f"{st['brdf']}; V/T budgets {st['v_budget']}/{st['t_budget']}")
    for mp, res in s["maps"].items():
        print(f"\n{mp} map       budget   rel. L2   PSNR dB    SSIM   s/frame")
        for method, per_b in res["methods"].items():
            for b, r in per_b.items():
                ps = "inf" if r["psnr"] is None else f"{r['psnr']:.2f}"
                print(f"  {method:<14}{b:>6}  {r['relative_l2']:8.4f}  {ps:>8}  "
                      f"{r['ssim']:6.4f}  {r['time_per_frame_s']:8.3f}")
    if s.get("orbit"):
        o = s["orbit"]
        print(f"\norbit: {len(o['frames'])} frames, camera {o['orbit']:g} deg and light "
              f"{o['light_turn']:g} deg per frame: {o['time_per_frame_s']:.3f} s/frame, "
              f"vertex error {o['vertex_relative_l2']:.4f} (median; {o['sample']} vertices), "
              f"{o['contact_sheet']}")
    c = s["claim"]
    print(f"\nclaim: {c['statement']}: {'HOLDS' if c['holds'] else 'DOES NOT HOLD'} "
          f"(lighting-only truncation: " + ", ".join(
              f"{k.replace('_', '-')} ranking {'holds' if v else 'does not hold'}"
              for k, v in c["holds_lighting_only"].items()) + ")")
    print(f"  (D6 on the interval per face; periodized D6: "
          f"{'holds' if c['holds_periodized'] else 'does not hold'})")
    for mp in s["maps"]:
        print(f"  {mp}: Haar " + ", ".join(f"{b}: {v:.4f}"
                                           for b, v in c[mp]["haar_relative_l2"].items())
              + " | D6 interval " + ", ".join(f"{b}: {v:.4f}"
                                             for b, v in c[mp]["d6_relative_l2"].items())
              + " | D6 periodized " + ", ".join(
                  f"{b}: {v:.4f}" for b, v in c[mp]["d6_periodized_relative_l2"].items()))
    print(f"\nwrote {', '.join(s['figures'].values())} and metrics.json in "
          f"{os.path.dirname(s['metrics']) or '.'}/ "
          f"(wall {s['wall_s']:.0f} s)")
