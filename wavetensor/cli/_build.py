"""``wavetensor build``: compute a binding tensor's branches and store them in the cache, or
build every entry of a spec file into a database (``--spec``)."""
from __future__ import annotations

import sys
import time

from wavetensor._database import MAX_SPEC_ENTRIES
from wavetensor._engine import DEFAULT_TOL
from wavetensor.cli._build_tables import spec_tables
from wavetensor.cli._common import (
    CommandError,
    add_json_flag,
    path_arg,
    positive_int,
    print_json,
    refuse_unless,
)
from wavetensor.cli._tensor_args import add_tensor_arguments, build

NAME = "build"


def register(subparsers):
    parser = subparsers.add_parser(
        NAME, help="compute a binding tensor (or a spec file's tensors) and store it",
        description="Compute the binding coefficients of a mix of wavelet families (their "
                    "1-D branches and block combinations) and store them in the tensor "
                    "cache, or load them from it.  With --spec FILE.toml, build every entry "
                    "the spec names into a database folder (--out) on Dask, skipping valid "
                    "entries.  A spec build is resumable, not all-or-nothing: manifest.json "
                    "is rewritten as entries land and when the build stops (failed or "
                    "interrupted included), so the folder always lists what is built and a "
                    "rerun builds only the rest; temporary files of killed builds are swept.",
        epilog="example: wavetensor build --families haar,db3,db3 --shape 32x32")
    add_tensor_arguments(parser, required=False)
    parser.add_argument("--materialise", action="store_true",
                        help="also materialise the sorted COO arrays and time that step")
    parser.add_argument("--spec", type=path_arg, default=None, metavar="FILE.toml",
                        help="build every entry this spec names (see docs/cache.md)")
    parser.add_argument("--out", type=path_arg, default=None, metavar="DIR",
                        help="--spec: database folder (default: the user cache)")
    parser.add_argument("--scheduler", default=None, metavar="ADDRESS",
                        help="--spec: existing Dask scheduler (default: a local cluster)")
    parser.add_argument("--workers", type=positive_int, default=None, metavar="N",
                        help="--spec: local-cluster workers (default 2)")
    parser.add_argument("--serial", action="store_true",
                        help="--spec: build in this process, without Dask")
    parser.add_argument("--dry-run", action="store_true",
                        help="--spec: print the count at once, then the plan (sizes, times); "
                             "build nothing")
    parser.add_argument("--max-entries", type=positive_int, default=None, metavar="N",
                        help=f"--spec: refuse a spec naming more entries (default "
                             f"{MAX_SPEC_ENTRIES:,}; counted before anything is expanded)")
    add_json_flag(parser)
    parser.set_defaults(func=run)
    return parser


def _check_options(args):
    spec = args.spec is not None
    refuse_unless(spec, {"--out": args.out is not None,
                               "--scheduler": args.scheduler is not None,
                               "--workers": args.workers is not None, "--serial": args.serial,
                               "--dry-run": args.dry_run,
                               "--max-entries": args.max_entries is not None},
                  "with --spec FILE.toml")
    refuse_unless(not spec, {
        "--families": args.families is not None, "--shape": args.shape is not None,
        "--order": args.order is not None, "--levels": args.levels is not None,
        "--layout": args.layout != "nonstandard", "--boundary": args.boundary != "periodic",
        "--mode": args.mode != "discrete", "--tol": args.tol != DEFAULT_TOL,
        "--no-cache": args.no_cache, "--database": args.database is not None,
        "--materialise": args.materialise}, "without --spec (the spec names the tensors)")
    if spec and args.serial and (args.workers is not None or args.scheduler is not None):
        raise CommandError("--serial builds in this process: --workers and --scheduler do "
                           "not apply with it")
    if spec and args.out is not None and args.cache_dir is not None:
        raise CommandError("--spec builds into --out DIR or into the user cache --cache-dir "
                           "DIR, not both")


def run_spec(args):
    from wavetensor._database import build_from_spec

    tables, tensors = spec_tables(args)
    if not tensors:
        return 0

    def report(done, total, row):
        if args.json:
            return
        if row is None:
            if args.dry_run:
                print(f"spec names {total:,} entries; planning", file=sys.stderr, flush=True)
        else:
            print(f"[{done}/{total}] {row['bytes'] / 1024:8.1f} KiB  {row['file']}",
                  file=sys.stderr, flush=True)
    res = build_from_spec(args.spec, args.out, scheduler=args.scheduler,
                          workers=0 if args.serial else (args.workers or 2),
                          dry_run=args.dry_run, progress=report, cache_dir=args.cache_dir,
                          max_entries=args.max_entries or MAX_SPEC_ENTRIES)
    if tables is not None:
        res["brdf_tables"] = tables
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
    _check_options(args)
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
