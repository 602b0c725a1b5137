"""``build --spec``: the spec's ``[[brdf_table]]`` groups (view-dependent BRDF tables of the
relighting application, docs/dynamic.md)."""
from __future__ import annotations

import sys

from wavetensor.cli._common import CommandError, print_json


def spec_tables(args):
    """Build the spec's [[brdf_table]] groups (the relighting application's tables) first:
    ``(rows or None, whether the spec names tensors too)``; a spec of tables only is
    reported here."""
    from wavetensor._database import read_spec_document

    doc = read_spec_document(args.spec)
    if not doc.get("brdf_table"):
        return None, True
    rows = _tables(args, doc)
    if not doc.get("group") and args.json:
        print_json({"spec": str(args.spec), "brdf_tables": rows})
    return rows, bool(doc.get("group"))


def _tables(args, doc):
    try:
        from wavetensor.relight.dynamic._spec import build_spec_tables
        from wavetensor.relight.dynamic._spec import spec_tables as planned
    except ImportError as exc:
        raise CommandError(f"[[brdf_table]] needs the relighting extras (pip install "
                           f"'wavetensor[app]'): {exc}") from None
    if args.dry_run:
        return [{"table": repr(kw["brdf"]), "family": kw["family"], "n": kw["n"],
                 "status": "planned"} for kw in planned(doc)]

    def report(done, total, row):
        if not args.json:
            print(f"[{done}/{total}] {row['status']:8s} {row['bytes'] / 2**20:7.2f} MiB  "
                  f"{row['file']}", file=sys.stderr, flush=True)
    return build_spec_tables(doc, args.out, cache_dir=args.cache_dir, progress=report)
