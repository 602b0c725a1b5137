"""``wavetensor relight``: relight a mesh under an environment map with wavelet triple products.

Parses the options, calls :func:`wavetensor.relight.relight` (or
:func:`wavetensor.relight.relight_adaptive` with ``--target-error``) and prints its summary.
"""
from __future__ import annotations

from wavetensor.cli import _relight_checks as chk
from wavetensor.cli import _relight_dynamic as dyn
from wavetensor.cli._common import add_json_flag, positive_int, print_json
from wavetensor.cli._relight_report import print_adaptive, print_relight, print_store
from wavetensor.cli._scene_args import add_scene_arguments, angle_pair, budget, budget_list, family_triple

NAME = "relight"


def register(subparsers):
    from wavetensor.relight._inputs import MAP_NAMES, ROUTES

    parser = chk.track_given(subparsers.add_parser(
        NAME, help="relight a mesh under an environment map (wavelet triple products)",
        description="Relight a mesh under an environment map: per-vertex visibility (Embree "
                    "ray casting) and transport (BRDF x cosine x solid angle) on a 6xNxN cube "
                    "map, each factor in its own wavelet basis truncated to a budget, relit by "
                    "B = sum C_ijk V_i T_j L_k.  Writes EXR and tone-mapped PNG views, and "
                    "metrics.json (relative L2, PSNR, SSIM against the pixel-domain ground "
                    "truth; time per frame).",
        epilog="example: wavetensor relight --envmap sky --families haar,db3,db3 "
               "--l-budget 16,64,128 --out relit/"))
    add_scene_arguments(parser, exponents=True)
    parser.add_argument("--envmap", type=chk.nonempty("map name"), default="sky", metavar="MAP",
                        help=f"'sky' (smooth), 'sun' (sharp), 'constant', a shipped real HDR "
                             f"map ({', '.join(MAP_NAMES[3:])}; CC0), 'skimage:<name>' or an "
                             f"image file (.exr .hdr .png .jpg; lat-long 2:1 or cube cross 4:3) "
                             f"(default %(default)s)")
    parser.add_argument("--families", "-f", type=family_triple, default=None,
                        metavar="V,T,L",
                        help="bases of visibility, transport and lighting (default "
                             "haar,db3,db3, with --store the store's first; aliases: H, D4, "
                             "D6, Coif5, Sym5, ...)")
    parser.add_argument("--v-budget", type=budget, default=128, metavar="K",
                        help="visibility coefficients kept per vertex ('all': every one; "
                             "default %(default)s)")
    parser.add_argument("--t-budget", type=budget, default=128, metavar="K",
                        help="transport coefficients kept per vertex (default %(default)s)")
    parser.add_argument("--l-budget", type=budget_list, default=[16, 64, 128],
                        metavar="K[,K...]",
                        help="lighting coefficients kept (one image per value; default "
                             "16,64,128)")
    parser.add_argument("--boundary", choices=("interval", "periodic"), default="interval",
                        help="wavelets on each cube face: interval (boundary-adapted, no "
                             "wrap; the default because a smooth map is not periodic across "
                             "a face, and periodized smooth wavelets pay for that jump: on "
                             "the sky D6 errs 0.08 at 16 coefficients on the interval, 0.22 "
                             "periodized) or periodic (docs/design.md §2.1's periodized bases). Haar "
                             "is the same either way (default %(default)s)")
    parser.add_argument("--method", choices=ROUTES, default="auto",
                        help="contraction: tensor (binding tensor), basis (factored, "
                             "tensor-free), haar (Ng et al. closed form); auto: haar for "
                             "haar,haar,haar, else tensor; on interval faces split for Haar "
                             "visibility, else basis (same numbers). Baselines, fixed view "
                             "only: double (V*T per vertex in the lighting's basis, "
                             "--t-budget; Ng et al. 2003), sh (spherical harmonics, "
                             "--sh-degree; Sloan et al. 2002)")
    parser.add_argument("--sh-degree", type=budget_list, default=None, metavar="D[,D...]",
                        help="with --method sh: SH degrees, (D+1)^2 coefficients, one image "
                             "each (default: nearest each --l-budget)")
    parser.add_argument("--frames", type=chk.frame_count, default=3, metavar="F",
                        help="frames timed per lighting budget after one untimed warm-up, 1 "
                             "to 1000 (the median is reported; default 3)")
    parser.add_argument("--camera", type=angle_pair, default=None, metavar="ELEV,AZIM",
                        help="view from (elevation, azimuth) degrees around the scene")
    parser.add_argument("--rotate-env", type=chk.finite_float, default=0.0, metavar="DEG",
                        help="turn the map about the up axis (degrees)")
    parser.add_argument("--exposure", type=chk.finite_float, default=0.0, metavar="STOPS",
                        help="exposure of the PNG views in stops (EXR stays linear)")
    parser.add_argument("--subdivide", type=chk.subdivide_levels, default=0, metavar="K",
                        help="split every triangle into 4, K times (0 to 12), before precomputing "
                             "(for meshes whose edges are long compared with the shadows)")
    parser.add_argument("--out", "-o", type=chk.nonempty("output folder"), default="wavetensor-relight",
                        metavar="DIR",
                        help="output folder (default %(default)s)")
    parser.add_argument("--target-error", type=float, default=None, metavar="E",
                        help="scene-adaptive mode: choose the cube-map resolution (up to --n), "
                             "levels, bases and budgets that reach this relative L2 error of "
                             "the relit vertex radiance at the least time per frame, verify it "
                             "on the whole scene and compare it with the fixed model given by "
                             "the other options (writes adaptive.json)")
    parser.add_argument("--store", type=chk.nonempty("store folder"), default=None, metavar="DIR",
                        help="relight a store from 'wavetensor precompute' (streaming its "
                             "vertex chunks; the scene, n and budgets are the store's); the "
                             "ground truth is evaluated on --truth-sample vertices")
    parser.add_argument("--keep-rows", action="store_true",
                        help="with --store: keep the rows in memory after the first frame "
                             "(faster frames, D6 by the split route; memory grows with the "
                             "scene)")
    dyn.add_dynamic_arguments(parser)
    parser.add_argument("--truth-sample", type=positive_int, default=1024, metavar="K",
                        help="with --store: vertices of the ground truth when the scene has "
                             "more (default %(default)s)")
    add_json_flag(parser)
    parser.set_defaults(func=run)
    return parser


def run(args):
    from wavetensor.relight import relight, relight_adaptive

    chk.check_relight_modes(args)
    if args.store is not None:
        return _run_store(args) or 0
    kwargs = {"envmap": args.envmap, "families": args.families or ("haar", "db3", "db3"),
              "v_budget": args.v_budget, "t_budget": args.t_budget, "l_budget": args.l_budget,
              "boundary": args.boundary, "out": args.out}
    scene_kw = {"scene": args.scene, "size": args.size, "up": args.up, "brdf": args.brdf,
                "exponent": args.exponent, "n": args.n, "progress": not args.no_progress}
    if args.target_error is not None:
        scene_kw["exponent"] = dyn.single_exponent(args)
        doc = relight_adaptive(target_error=args.target_error, **scene_kw, **kwargs)
        if args.json:
            print_json(doc)
        else:
            print_adaptive(doc)
        return 0
    doc = relight(method=args.method, image_size=args.image_size, frames=args.frames,
                  camera=args.camera, rotate_env=args.rotate_env, exposure=args.exposure,
                  subdivide=args.subdivide, sh_degree=args.sh_degree,
                  **dyn.dynamic_kwargs(args, scene_kw), **scene_kw, **kwargs)
    if args.json:
        print_json(doc)
    else:
        print_relight(doc)
    return 0


def _run_store(args):
    from wavetensor.relight import relight_store

    dyn.check_store_orbit(args)
    doc = relight_store(args.store, args.envmap, families=args.families,
                        l_budget=args.l_budget, method=args.method, frames=args.frames,
                        truth_sample=args.truth_sample, keep_rows=args.keep_rows,
                        out=args.out, progress=not args.no_progress,
                        **dyn.store_orbit_kwargs(args))
    if args.json:
        print_json(doc)
    else:
        print_store(doc)
    return 0
