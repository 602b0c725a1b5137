"""``wavetensor cache list|verify|clear``: inspect and maintain the tensor cache."""
from __future__ import annotations

from wavetensor import _cache
from wavetensor.cli._common import add_json_flag, path_arg, print_json, refuse_unless
from wavetensor.cli._tensor_args import add_database_argument

NAME = "cache"


def register(subparsers):
    parser = subparsers.add_parser(
        NAME, help="list, verify or clear the tensor cache",
        description="Inspect the tensor cache: the user directory ($WAVETENSOR_CACHE or the "
                    "platform cache folder) and the read-only database shipped with the "
                    "package.  'verify' checks schema version, filter hash, parameters and "
                    "checksums (exit code 1 if any file is bad); 'clear' deletes the user "
                    "entries (never the shipped ones).")
    parser.add_argument("action", choices=("list", "verify", "clear"), help="what to do")
    parser.add_argument("--cache-dir", type=path_arg, default=None, metavar="DIR",
                        help="user cache directory (default: $WAVETENSOR_CACHE or the "
                             "platform cache folder)")
    parser.add_argument("--no-shipped", action="store_true",
                        help="leave out the shipped database (list, verify)")
    add_database_argument(parser)
    add_json_flag(parser)
    parser.set_defaults(func=run)
    return parser


def _describe(params):
    if not params:
        return "?"
    shape = "x".join(map(str, params.get("shape", [])))
    return (f"{','.join(params.get('families', []))} {shape} {params.get('layout')} "
            f"L{params.get('levels')} {params.get('mode')}")


def run(args):
    refuse_unless(args.action != "clear", {"--no-shipped": args.no_shipped,
                                           "--database": args.database is not None},
                  "with 'list' or 'verify' ('clear' only deletes the user cache's entries)")
    user = _cache._user_dir(args.cache_dir)
    shipped = None if args.no_shipped else _cache.shipped_dir()
    from wavetensor._database import database_dirs

    dbs = [str(d) for d in database_dirs(args.database) if shipped is None or d != shipped]
    where = {"user_dir": str(user), "databases": dbs,
             "shipped_dir": str(shipped) if shipped else None}
    if args.action == "list":
        rows = _cache.list_entries(args.cache_dir, shipped=not args.no_shipped,
                                   databases=args.database)
        if args.json:
            print_json({**where, "entries": rows})
            return 0
        print(f"user cache:  {user}")
        for d in dbs:
            print(f"database:    {d}")
        print(f"shipped:     {shipped or '(none)'}")
        for r in rows:
            what = _describe(r["params"]) if r.get("error") is None else r["error"]
            tag = r["location"] if r.get("kind", "entry") == "entry" else "orphan"
            print(f"{tag:8s} {r['bytes'] / 1024:9.1f} KiB  {r['branches']:6d} br  "
                  f"{what}  {r['name']}")
        entries = [r for r in rows if r.get("kind", "entry") == "entry"]
        total = sum(r["bytes"] for r in entries)
        bad = sum(1 for r in entries if r.get("error"))
        orphans = len(rows) - len(entries)
        print(f"{len(entries)} entries, {total / 2**20:.2f} MiB"
              + (f", {bad} unreadable" if bad else "")
              + (f"; {orphans} orphaned temporary files ('cache clear' removes them)"
                 if orphans else ""))
        return 0
    if args.action == "verify":
        rows = _cache.verify(args.cache_dir, shipped=not args.no_shipped,
                             databases=args.database)
        bad = [r for r in rows if r["status"] == "bad"]
        if args.json:
            print_json({**where, "ok": not bad, "files": rows})
        else:
            for r in rows:
                loc = r["location"] if r["location"] != "database" else r["folder"]
                print(f"{r['status']:3s} {loc:8s} {r['name']}"
                      + (f": {r['message']}" if r["message"] else ""))
            orphans = sum(1 for r in rows if r["status"] == "orphan")
            print(f"{len(rows) - len(bad) - orphans} ok, {len(bad)} bad"
                  + (f", {orphans} orphaned temporary files" if orphans else ""))
        return 1 if bad else 0
    removed = _cache.clear(args.cache_dir)
    if args.json:
        print_json({**where, "removed": removed})
    else:
        print(f"removed {len(removed)} files from {user}")
    return 0
