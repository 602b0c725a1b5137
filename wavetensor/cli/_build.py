"""``wavetensor build``: compute a binding tensor's branches and store them in the cache, or
build every entry of a spec file into a database (``--spec``)."""
from __future__ import annotations

import sys
import time

from wavetensor.cli._common import CommandError, add_json_flag, positive_int, print_json
from wavetensor.cli._tensor_args import add_tensor_arguments, build

NAME = "build"


def register(subparsers):
    parser = subparsers.add_parser(
        NAME, help="compute a binding tensor (or a spec file's tensors) and store it",
        description="Compute the binding coefficients of a mix of wavelet families (their "
                    "1-D branches and block combinations) and store them in the tensor "
                    "cache, or load them from it.  With --spec FILE.toml, build every entry "
                    "the spec names into a database folder (--out) on Dask, skipping valid "
                    "entries and updating its manifest.json.",
        epilog="example: wavetensor build --families haar,db3,db3 --shape 32x32")
    add_tensor_arguments(parser, required=False)
    parser.add_argument("--materialise", action="store_true",
                        help="also materialise the sorted COO arrays and time that step")
    parser.add_argument("--spec", default=None, metavar="FILE.toml",
                        help="build every entry this spec names (see docs/cache.md)")
    parser.add_argument("--out", default=None, metavar="DIR",
                        help="--spec: database folder (default: the user cache)")
    parser.add_argument("--scheduler", default=None, metavar="ADDRESS",
                        help="--spec: existing Dask scheduler (default: a local cluster)")
    parser.add_argument("--workers", type=positive_int, default=2, metavar="N",
                        help="--spec: local-cluster workers (default 2)")
    parser.add_argument("--serial", action="store_true",
                        help="--spec: build in this process, without Dask")
    parser.add_argument("--dry-run", action="store_true",
                        help="--spec: print the plan (sizes, times) and build nothing")
    add_json_flag(parser)
    parser.set_defaults(func=run)
    return parser


def run_spec(args):
    from wavetensor._database import build_from_spec

    def report(done, total, row):
        if not args.json:
            print(f"[{done}/{total}] {row['bytes'] / 1024:8.1f} KiB  {row['file']}",
                  file=sys.stderr, flush=True)
    res = build_from_spec(args.spec, args.out, scheduler=args.scheduler,
                          workers=0 if args.serial else args.workers, dry_run=args.dry_run,
                          progress=report)
    if args.json:
        print_json(res)
        return 0
    for r in res["plan"] if args.dry_run else []:
        print(f"{'skip' if r['present'] else 'build'}  ~{r['est_bytes'] / 1024:8.1f} KiB  "
              f"~{r['est_seconds']:7.2f} s  {r['file']}")
    todo = [r for r in res["plan"] if not r["present"]]
    print(f"{res['entries']} entries: {len(todo)} to build (~"
          f"{sum(r['est_seconds'] for r in todo):.1f} s, ~"
          f"{sum(r['est_bytes'] for r in todo) / 2**20:.1f} MiB), {res['skipped']} present"
          if args.dry_run else
          f"{res['entries']} entries: {res['built']} built, {res['skipped']} skipped, "
          f"{res['bytes'] / 2**20:.2f} MiB in {res['folder']}, {res['seconds']:.1f} s")
    return 0


def run(args):
    if args.spec is not None:
        return run_spec(args)
    if args.families is None or args.shape is None:
        raise CommandError("give --families and --shape (or --spec FILE.toml)")
    T, seconds = build(args, progress=not args.json)
    out = T.summary(seconds)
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
