"""``wavetensor precompute``: visibility and transport rows of a scene into a resumable store.

Parses the options, calls :func:`wavetensor.relight.precompute_store` and prints its summary.
"""
from __future__ import annotations

import argparse

from wavetensor.cli import _relight_checks as chk
from wavetensor.cli._common import add_json_flag, print_json
from wavetensor.cli._scene_args import add_scene_arguments, budget, family_triple

NAME = "precompute"


def _dtype(text):
    if text not in ("float32", "float64"):
        raise argparse.ArgumentTypeError(f"{text!r}: use float32 or float64")
    return text


def register(subparsers):
    from wavetensor.cli._common import positive_int
    from wavetensor.relight._store import CODECS, DEFAULT_CODEC

    parser = chk.track_given(subparsers.add_parser(
        NAME, help="precompute a scene's truncated visibility and transport into a store "
                   "(zarr, resumable, on Dask)",
        description="Ray-cast visibility and evaluate transport for every vertex, in vertex "
                    "chunks run on Dask (a local cluster, or an existing one with "
                    "--scheduler), and write each chunk's truncated wavelet rows to a zarr "
                    "store as it finishes.  A killed run resumes: rerun the same command.  "
                    "Rerunning it on a finished store verifies every chunk and recomputes the "
                    "damaged ones.  A store made with other settings is refused.  Relight it with "
                    "'wavetensor relight --store DIR'.",
        epilog="example: wavetensor precompute --scene knot --size 316 --n 64 "
               "--families haar,db3,db3 --boundary interval --store knot316.zarr"))
    add_scene_arguments(parser)
    parser.add_argument("--store", type=chk.nonempty("store folder"), required=True, metavar="DIR",
                        help="store folder (created, or resumed if it holds the same run)")
    parser.add_argument("--families", "-f", type=family_triple, action="append",
                        metavar="V,T,L",
                        help="bases of visibility, transport and lighting (default "
                             "haar,db3,db3); repeat to store the rows of several (the rays "
                             "are cast once)")
    parser.add_argument("--boundary", choices=("periodic", "interval"), default="interval",
                        help="wavelets on each cube face (default %(default)s)")
    parser.add_argument("--v-budget", type=budget, default=128, metavar="K",
                        help="visibility coefficients kept per vertex (default %(default)s)")
    parser.add_argument("--t-budget", type=budget, default=128, metavar="K",
                        help="transport coefficients kept per vertex (default %(default)s)")
    parser.add_argument("--chunk", type=positive_int, default=None, metavar="K",
                        help="vertices per chunk (one task, one marker; default 2048)")
    parser.add_argument("--scheduler", default=None, metavar="ADDRESS",
                        help="address of a running Dask scheduler (tcp://host:8786); "
                             "default: a local cluster sized to the machine")
    parser.add_argument("--workers", type=int, default=None, metavar="K",
                        help="workers of the local cluster (default: the cores); 0 runs "
                             "serially in this process, without Dask")
    parser.add_argument("--dtype", type=_dtype, default="float32",
                        help="type of the stored values: float32 or float64 (default "
                             "%(default)s)")
    parser.add_argument("--codec", choices=CODECS, default=None,
                        help=f"compression of the store's chunks (default {DEFAULT_CODEC}, "
                             f"the fastest to read of the compressed ones; see docs/scale.md)")
    add_json_flag(parser)
    parser.set_defaults(func=run)
    return parser


def run(args):
    from wavetensor.relight import precompute_store

    if args.image_size is not None:
        raise ValueError("--image-size: precompute renders no views (give it to relight)")
    chk.check_scene_options(args)
    doc = precompute_store(
        args.store, args.scene, n=args.n, families=args.families or [("haar", "db3", "db3")],
        boundary=args.boundary, v_budget=args.v_budget, t_budget=args.t_budget,
        brdf=args.brdf, exponent=args.exponent, size=args.size, up=args.up, chunk=args.chunk,
        scheduler=args.scheduler, workers=args.workers, dtype=args.dtype, codec=args.codec,
        progress=not args.no_progress)
    if args.json:
        print_json(doc)
        return 0
    rays = "" if not doc["rays_per_s"] else f", {doc['rays_per_s'] / 1e6:.2f} M rays/s"
    repaired = "" if not doc["repaired_chunks"] else \
        f", {doc['repaired_chunks']} of them damaged and recomputed"
    print(f"{doc['scene']}: {doc['vertices']} vertices, n = {doc['n']}, {doc['chunks']} chunks "
          f"({doc['computed_chunks']} computed{repaired}, {doc['resumed_chunks']} already done "
          f"and verified) on {doc['scheduler']} ({doc['workers']} workers) in "
          f"{doc['wall_s']:.1f} s{rays}")
    for d in doc["damaged"]:
        print(f"repaired chunk {d['chunk']}: {d['problem']}")
    if doc["settings_repaired"]:
        print("repaired the settings document (it had been edited; restored from this command)")
    print(f"store {doc['store']}: {doc['store_bytes'] / 2**20:.1f} MiB, digest "
          f"{(doc['digest'] or 'incomplete')[:16]}")
    return 0
