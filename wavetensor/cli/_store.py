"""``wavetensor store verify DIR``: check a precomputed store against its digests.

Parses the options, calls :func:`wavetensor.relight.verify_store` and prints one line per bad
or missing chunk (exit code 1 if there is any, 0 when every chunk verifies).
"""
from __future__ import annotations

from wavetensor.cli._common import add_json_flag, print_json

NAME = "store"


def register(subparsers):
    parser = subparsers.add_parser(
        NAME, help="verify a precomputed store (chunk and settings digests)",
        description="Check a store from 'wavetensor precompute': its settings against the "
                    "digest recorded with them, and every chunk's rows against the digests "
                    "in the chunk's marker (every chunk is read).  Prints one line per bad or "
                    "missing chunk and exits with code 1 if there is any; rerunning the same "
                    "'wavetensor precompute' command recomputes them.",
        epilog="example: wavetensor store verify knot316.zarr")
    parser.add_argument("action", choices=("verify",), help="what to do")
    parser.add_argument("store", metavar="DIR", help="the store folder")
    parser.add_argument("--no-progress", action="store_true", help="no progress bar")
    add_json_flag(parser)
    parser.set_defaults(func=run)
    return parser


def run(args):
    from wavetensor.relight import verify_store

    doc = verify_store(args.store, progress=not args.no_progress)
    if args.json:
        print_json(doc)
        return 0 if doc["ok"] else 1
    if doc["ok"]:
        print(f"store {doc['store']}: settings and all {doc['chunks']} chunks verified")
        return 0
    for p in doc["problems"]:
        where = "settings" if p["chunk"] is None else \
            f"chunk {p['chunk']} (vertices {p['vertices'][0]}:{p['vertices'][1]})"
        print(f"bad {where}: {p['problem']}")
    if doc["chunks"] is not None:
        print(f"{doc['verified']} of {doc['chunks']} chunks verified, "
              f"{len(doc['problems'])} bad or missing; fix: {doc['fix']}")
    return 1
