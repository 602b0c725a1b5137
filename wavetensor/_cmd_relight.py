"""``wavetensor relight``: relight a mesh under an environment map with wavelet triple products.

Precomputes per-vertex visibility (Embree) and transport, encodes them in the chosen bases
truncated to their budgets, relights with the lighting truncated to each requested budget, and
writes the images (EXR linear + tone-mapped PNG through OpenImageIO), ``metrics.json`` (relative
L2, PSNR, SSIM against the pixel-domain ground truth, time per frame) and, with ``--json``, the
same summary on stdout.
"""
from __future__ import annotations

import argparse
import json
import os
import sys
import time

from wavetensor._cli import CommandError, add_json_flag, power_of_two, print_json

NAME = "relight"
BRDFS = ("lambert", "glossy", "blinn")
ROUTES = ("auto", "tensor", "basis", "haar")
MAX_N = 128


# ---------------------------------------------------------------------------------------------
# argument types shared with ``demo`` and ``bench``
# ---------------------------------------------------------------------------------------------
#: A cube-map face side: a power of two between 2 and MAX_N (argparse type).
cube_side = power_of_two(MAX_N)


def budget(text):
    """A coefficient budget: a positive integer, or ``all`` (keep every coefficient)."""
    t = str(text).strip().lower()
    if t in ("all", "none", "full"):
        return None
    try:
        b = int(t)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not a budget (a positive integer or "
                                         f"'all')") from None
    if b < 1:
        raise argparse.ArgumentTypeError(f"budget {b}: keep at least one coefficient "
                                         f"('all' keeps every one)")
    return b


def budget_list(text):
    """Comma-separated budgets, e.g. ``16,64,128`` (``all`` allowed)."""
    parts = [p for p in str(text).split(",") if p.strip()]
    if not parts:
        raise argparse.ArgumentTypeError("give at least one budget, e.g. 16,64,128")
    return [budget(p) for p in parts]


def family_triple(text):
    """``haar,db3,db3`` -> the canonical (V, T, L) families."""
    from wavetensor._families import canonical
    names = [p.strip() for p in str(text).split(",") if p.strip()]
    if len(names) != 3:
        raise argparse.ArgumentTypeError(f"{text!r}: give three families, for visibility, "
                                         f"transport and lighting (e.g. haar,db3,db3)")
    try:
        return tuple(canonical(x) for x in names)
    except (TypeError, ValueError) as exc:
        raise argparse.ArgumentTypeError(str(exc)) from None


def image_size(text):
    try:
        w, h = (int(v) for v in str(text).lower().split("x"))
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not an image size such as 480x360") \
            from None
    if not (16 <= w <= 4096 and 16 <= h <= 4096):
        raise argparse.ArgumentTypeError(f"image size {w}x{h} must be between 16 and 4096")
    return w, h


def positive_int(text):
    try:
        v = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not an integer") from None
    if v < 1:
        raise argparse.ArgumentTypeError(f"{v} must be at least 1")
    return v


def add_scene_arguments(parser, default_scene="knot", default_brdf="glossy"):
    parser.add_argument("--scene", default=default_scene, metavar="SCENE",
                        help="'knot' (built-in procedural torus knot over a ground plane), a "
                             "PyVista bundled mesh (airplane, ant, nut, sphere, globe) or a "
                             "mesh file (.obj .ply .stl .off .glb) (default %(default)s)")
    parser.add_argument("--size", type=positive_int, default=64, metavar="S",
                        help="resolution of the 'knot' scene (64: 12,417 vertices; default "
                             "%(default)s)")
    parser.add_argument("--up", choices=("y", "z", "x"), default="y",
                        help="up axis of a mesh file (default y)")
    parser.add_argument("--brdf", choices=BRDFS, default=default_brdf,
                        help="lambert, glossy (Phong lobe + diffuse) or blinn (default "
                             "%(default)s)")
    parser.add_argument("--exponent", type=float, default=32.0, metavar="S",
                        help="glossy lobe exponent (default %(default)s)")
    parser.add_argument("--n", type=cube_side, default=32, metavar="N",
                        help="cube-map face side, a power of two (default %(default)s)")
    parser.add_argument("--image-size", type=image_size, default=None, metavar="WxH",
                        help="size of the rendered views (default 480x360)")
    parser.add_argument("--no-progress", action="store_true",
                        help="no progress bars (they go to stderr)")
    parser.add_argument("--chunk", type=positive_int, default=1024, help=argparse.SUPPRESS)


def load_scene_arg(args):
    from wavetensor._scene import load_scene
    try:
        return load_scene(args.scene, size=args.size, up=args.up)
    except ImportError as exc:
        raise CommandError(f"--scene {args.scene}: {exc}") from None


def make_brdf_arg(args):
    from wavetensor._brdf import make_brdf
    if not args.exponent > 0:
        raise CommandError(f"--exponent {args.exponent}: the lobe exponent must be positive")
    if args.brdf == "lambert":
        return make_brdf("lambert")
    return make_brdf(args.brdf, exponent=args.exponent)


def load_envmap_arg(spec, n):
    from wavetensor._envmap import load_envmap
    spec = str(spec)
    if (spec not in ("sky", "sun", "constant") and not spec.startswith("skimage:")
            and not os.path.splitext(spec)[1] and not os.path.exists(spec)):
        raise CommandError(f"--envmap {spec!r}: no such built-in (use 'sky', 'sun', "
                           f"'constant', 'skimage:<name>') and no such file")
    try:
        return load_envmap(spec, n)
    except FileNotFoundError:
        if os.path.splitext(str(spec))[1] or os.sep in str(spec):
            raise CommandError(f"--envmap {spec!r}: the file does not exist") from None
        raise CommandError(f"--envmap {spec!r}: no such built-in ('sky', 'sun', 'constant', "
                           f"'skimage:<name>') and no such file") from None


def route_for(families, route, boundary="periodic"):
    all_haar = tuple(families) == ("haar", "haar", "haar")
    if route != "auto":
        if route == "haar" and not all_haar:
            raise CommandError(f"--method haar (Ng et al.'s closed form) needs "
                               f"--families haar,haar,haar, got {','.join(families)}")
        if route == "tensor" and boundary != "periodic" and not all_haar:
            raise CommandError("--method tensor: binding tensors are built for the periodized "
                               "bases; with --boundary interval use --method basis (or auto)")
        return route
    if all_haar:
        return "haar"
    return "tensor" if boundary == "periodic" else "basis"


def check_memory(P, N, v_budget, t_budget):
    """Refuse, with a clear message, coefficient rows that would not fit the memory budget."""
    from wavetensor._config import get_memory_budget
    per_row = (N if v_budget is None else min(v_budget, N)) + \
        (N if t_budget is None else min(t_budget, N))
    need = P * per_row * 12
    if need > get_memory_budget():
        raise CommandError(f"storing {per_row} coefficients per vertex for {P} vertices needs "
                           f"{need / 2**30:.1f} GiB, over the memory budget "
                           f"({get_memory_budget() / 2**30:.1f} GiB); give --v-budget / "
                           f"--t-budget (e.g. 128) or raise WAVETENSOR_MEMORY_BUDGET")


def write_view(folder, stem, img, rel_to=None):
    """``stem.exr`` (linear) and ``stem.png`` (tone-mapped) in ``folder``; returns the paths
    (relative to ``rel_to`` if given, e.g. the folder that holds metrics.json)."""
    from wavetensor._envmap import write_image
    exr = os.path.join(folder, stem + ".exr")
    png = os.path.join(folder, stem + ".png")
    write_image(exr, img)
    write_image(png, img)
    if rel_to is not None:
        exr, png = os.path.relpath(exr, rel_to), os.path.relpath(png, rel_to)
    return {"exr": exr, "png": png}


def write_json(path, obj):
    from wavetensor._cli import _json_default
    tmp = path + ".tmp"
    with open(tmp, "w") as fh:
        json.dump(obj, fh, indent=2, default=_json_default, allow_nan=False)
        fh.write("\n")
    os.replace(tmp, path)
    return path


def _label(b):
    return "all" if b is None else str(b)


# ---------------------------------------------------------------------------------------------
# the command
# ---------------------------------------------------------------------------------------------
def register(subparsers):
    parser = subparsers.add_parser(
        NAME, help="relight a mesh under an environment map (wavelet triple products)",
        description="Relight a mesh under an environment map: per-vertex visibility (Embree "
                    "ray casting) and transport (BRDF x cosine x solid angle) on a 6xNxN cube "
                    "map, each factor in its own wavelet basis truncated to a budget, relit by "
                    "B = sum C_ijk V_i T_j L_k.  Writes EXR and tone-mapped PNG views, and "
                    "metrics.json (relative L2, PSNR, SSIM against the pixel-domain ground "
                    "truth; time per frame).",
        epilog="example: wavetensor relight --envmap sky --families haar,db3,db3 "
               "--l-budget 16,64,128 --out relit/")
    add_scene_arguments(parser)
    parser.add_argument("--envmap", default="sky", metavar="MAP",
                        help="'sky' (smooth), 'sun' (sharp), 'constant', 'skimage:<name>' or "
                             "an image file (.exr .hdr .png .jpg; lat-long 2:1 or cube cross "
                             "4:3) (default %(default)s)")
    parser.add_argument("--families", "-f", type=family_triple, default=("haar", "db3", "db3"),
                        metavar="V,T,L",
                        help="bases of visibility, transport and lighting (default "
                             "haar,db3,db3; aliases: H, D4, D6, Coif5, Sym5, ...)")
    parser.add_argument("--v-budget", type=budget, default=128, metavar="K",
                        help="visibility coefficients kept per vertex ('all': every one; "
                             "default %(default)s)")
    parser.add_argument("--t-budget", type=budget, default=128, metavar="K",
                        help="transport coefficients kept per vertex (default %(default)s)")
    parser.add_argument("--l-budget", type=budget_list, default=[16, 64, 128],
                        metavar="K[,K...]",
                        help="lighting coefficients kept (one image per value; default "
                             "16,64,128)")
    parser.add_argument("--boundary", choices=("periodic", "interval"), default="periodic",
                        help="wavelets on each cube face: periodic (SPEC, wrap at the face "
                             "edges) or interval (boundary-adapted, no wrap: what smooth maps "
                             "need; Haar is the same either way) (default %(default)s)")
    parser.add_argument("--method", choices=ROUTES, default="auto",
                        help="contraction: tensor (binding tensor), basis (factored, "
                             "tensor-free), haar (Ng et al. closed form); auto: haar for "
                             "haar,haar,haar, else tensor (basis with --boundary interval)")
    parser.add_argument("--out", "-o", default="wavetensor-relight", metavar="DIR",
                        help="output folder (default %(default)s)")
    parser.add_argument("--target-error", type=float, default=None, metavar="E",
                        help="scene-adaptive mode: choose the cube-map resolution (up to --n), "
                             "levels, bases and budgets that reach this relative L2 error of "
                             "the relit vertex radiance at the least time per frame, verify it "
                             "on the whole scene and compare it with the fixed model given by "
                             "the other options (writes adaptive.json)")
    add_json_flag(parser)
    parser.set_defaults(func=run)
    return parser


def run_adaptive(args):
    """`--target-error`: search, verify, and compare with the fixed model of the options."""
    from wavetensor._adaptive import Model, adapt

    if args.boundary != "periodic":
        raise CommandError("--target-error searches the periodized bases only; drop "
                           "--boundary (or relight with --boundary interval without "
                           "--target-error)")
    if not 0 < args.target_error < 1:
        raise CommandError(f"--target-error {args.target_error}: give a relative error in (0, 1), "
                           f"e.g. 0.01")
    progress = not args.no_progress
    scene = load_scene_arg(args)
    brdf = make_brdf_arg(args)
    n = args.n

    def light(m):
        return load_envmap_arg(args.envmap, m)
    J = n.bit_length() - 1
    fixed = Model(n, J, tuple(args.families), args.v_budget or 6 * n * n,
                  args.t_budget or 6 * n * n, max(b or 6 * n * n for b in args.l_budget))
    t0 = time.perf_counter()
    model, result, reference, fixed = adapt(scene, light, args.target_error, brdf=brdf,
                                            reference_n=n, progress=progress, fixed=fixed)
    search_s = time.perf_counter() - t0
    if model is None:
        raise CommandError(f"no model reaches {args.target_error:g} at n <= {n}: raise --n or "
                           f"relax --target-error")
    summary = {"scene": scene.name, "vertices": scene.n_vertices, "envmap": args.envmap,
               "target_error": args.target_error, "search_s": search_s,
               "chosen": model.to_json(), "fixed_default": fixed.to_json(),
               "meets_target": bool(model.error <= args.target_error),
               "faster_than_default": bool(model.time_per_frame_s < fixed.time_per_frame_s),
               "less_memory_than_default": bool(model.memory_bytes < fixed.memory_bytes),
               "tensor_fraction_computed": (model.branches_computed / model.branches_registered
                                            if model.branches_registered else None),
               "search": result.to_json()}
    os.makedirs(args.out, exist_ok=True)
    write_json(os.path.join(args.out, "adaptive.json"), summary)
    if args.json:
        print_json(summary)
    else:
        for label, m in (("chosen", model), ("fixed ", fixed)):
            print(f"{label}: {m.describe()}")
            print(f"        error {m.error:.4g} (target {args.target_error:g}), "
                  f"{m.time_per_frame_s * 1e3:.1f} ms/frame, {m.stored_per_vertex:.0f} numbers "
                  f"per vertex, {m.memory_bytes / 2**20:.1f} MiB, tensor branches computed "
                  f"{m.branches_computed}/{m.branches_registered}")
        print(f"wrote {args.out}/adaptive.json")
    return 0


def run(args):
    if args.target_error is not None:
        return run_adaptive(args)
    from wavetensor._relight import WaveletRelighter
    from wavetensor._relight_app import Imager, image_record, precompute

    t_start = time.perf_counter()
    progress = not args.no_progress
    route = route_for(args.families, args.method, args.boundary)
    spec = (lambda f: f) if args.boundary == "periodic" else (lambda f: f"{f}:interval")
    fv, ft, fl = args.families
    scene = load_scene_arg(args)
    brdf = make_brdf_arg(args)
    n = args.n
    N = 6 * n * n
    check_memory(scene.n_vertices, N, args.v_budget, args.t_budget)
    L = load_envmap_arg(args.envmap, n)
    os.makedirs(args.out, exist_ok=True)
    from wavetensor._relight_app import basis_key
    kv, kt = basis_key(spec(fv)), basis_key(spec(ft))
    pre = precompute(scene, n, brdf, (kv,), (kt,), args.v_budget, args.t_budget,
                     lights={"env": L}, chunk=args.chunk, progress=progress)
    imager = Imager(scene, args.image_size)
    truth_img = imager(pre.truth["env"])
    views = {"ground_truth": write_view(args.out, "ground_truth", truth_img, args.out)}
    rl = WaveletRelighter.from_coefficients(pre.Vc[kv], pre.Tc[kt], (6, n, n), args.families,
                                            args.v_budget, args.t_budget,
                                            boundary=args.boundary)
    results = []
    from tqdm import tqdm
    for b in tqdm(args.l_budget, desc="relight", unit="frame", file=sys.stderr,
                  disable=not progress, leave=False):
        B = rl.relight(L, b, method=route)
        tim = dict(rl.last_timing)
        img = imager(B)
        stem = f"relit_l{_label(b)}"
        rec = {"l_budget": b, "time_per_frame_s": tim["total_s"],
               "contract_s": tim["contract_s"], "bilinear_s": tim["bilinear_s"],
               "nnz_M": tim["nnz_M"]}
        rec.update(image_record(img, truth_img, imager.mask, B, pre.truth["env"]))
        rec["files"] = write_view(args.out, stem, img, args.out)
        results.append(rec)
    summary = {
        "scene": scene.name, "vertices": scene.n_vertices, "n": n,
        "envmap": args.envmap, "brdf": repr(brdf), "families": list(args.families),
        "method": route, "boundary": args.boundary, "v_budget": args.v_budget,
        "t_budget": args.t_budget, "stored_per_vertex": rl.stored_per_vertex,
        "precompute_s": sum(pre.timing[k] for k in ("visibility_s", "transport_s", "encode_s",
                                                     "truth_s")),
        "ground_truth_frame_s": pre.timing["pixel_frame_s"],
        "image_size": [imager.width, imager.height],
        "views": views, "results": results,
        "paths": "relative to the folder of metrics.json",
        "wall_s": time.perf_counter() - t_start,
    }
    summary["metrics"] = write_json(os.path.join(args.out, "metrics.json"), summary)
    if args.json:
        print_json(summary)
    else:
        print(f"{scene.name}: {scene.n_vertices} vertices, n = {n}, {args.envmap} map, "
              f"families {','.join(args.families)} ({route}, {args.boundary}), "
              f"{rl.stored_per_vertex:.0f} numbers stored per vertex")
        print(f"{'l-budget':>9}  {'rel. L2':>9}  {'PSNR dB':>8}  {'SSIM':>6}  {'s/frame':>8}")
        for r in results:
            ps = "inf" if r["psnr"] is None else f"{r['psnr']:.2f}"
            print(f"{_label(r['l_budget']):>9}  {r['relative_l2']:9.4g}  {ps:>8}  "
                  f"{r['ssim']:6.4f}  {r['time_per_frame_s']:8.3f}")
        print(f"wrote {args.out}/ (ground_truth and relit_l* .exr/.png, metrics.json)")
    return 0
