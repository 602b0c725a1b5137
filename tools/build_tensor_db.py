#!/usr/bin/env python
"""Regenerate the shipped tensor database ``tensors/`` from ``tools/tensor_db.toml``.

The maintainers' way is the users' way: this is ``wavetensor build --spec
tools/tensor_db.toml --out tensors`` (the library function
``wavetensor._database.build_from_spec``), built serially here.  Entries are built from
scratch and written deflated with fixed zip timestamps, so an unchanged engine gives
byte-identical files; entries already present and valid are skipped.  Files no longer named
by the spec are deleted.  Bump ``wavetensor._cache.SCHEMA_VERSION`` when the engine's output
or the file layout changes, then rerun this script.

Run:  python tools/build_tensor_db.py            # update tensors/
      python tools/build_tensor_db.py --check    # exit 1 if tensors/ differs from a rebuild
"""
from __future__ import annotations

import argparse
import json
import os
import sys
import tempfile

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
DB = os.path.join(ROOT, "tensors")
SPEC = os.path.join(ROOT, "tools", "tensor_db.toml")
LIMIT_BYTES = 20 * 2**20


def build(folder, workers=0):
    from wavetensor._database import build_from_spec, load_spec, read_manifest, write_manifest

    res = build_from_spec(SPEC, folder, workers=workers)
    keep = {_name(p) for p in load_spec(SPEC)}
    stale = [n for n in sorted(os.listdir(folder)) if n.endswith(".npz") and n not in keep]
    for name in stale:
        os.unlink(os.path.join(folder, name))
        print(f"removed stale {name}")
    if stale:
        manifest = read_manifest(folder)
        write_manifest(folder, [e for e in manifest["entries"] if e["file"] in keep],
                       manifest.get("generator", "wavetensor build --spec tensor_db.toml"))
    print(f"{res['entries']} entries ({res['built']} built, {res['skipped']} skipped), "
          f"{res['bytes'] / 2**20:.2f} MiB, {res['seconds']:.1f} s")
    if res["bytes"] > LIMIT_BYTES:
        raise SystemExit(f"database is {res['bytes'] / 2**20:.1f} MiB, above the "
                         f"{LIMIT_BYTES / 2**20:.0f} MiB limit")
    return res


def _name(params):
    from wavetensor import _cache

    return _cache.entry_name(params)


def check():
    """Rebuild into a temporary folder and compare with tensors/ byte for byte."""
    with open(os.path.join(DB, "manifest.json"), encoding="utf-8") as fh:
        shipped = {e["file"]: e["sha256"] for e in json.load(fh)["entries"]}
    with tempfile.TemporaryDirectory() as tmp:
        build(tmp)
        with open(os.path.join(tmp, "manifest.json"), encoding="utf-8") as fh:
            fresh = {e["file"]: e["sha256"] for e in json.load(fh)["entries"]}
    if fresh != shipped:
        diff = sorted(set(fresh.items()) ^ set(shipped.items()))
        print(f"tensors/ is stale: {len(diff)} differing entries; rerun "
              f"tools/build_tensor_db.py", file=sys.stderr)
        return 1
    print("tensors/ matches a fresh build")
    return 0


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--check", action="store_true", help="compare tensors/ with a rebuild")
    args = ap.parse_args(argv)
    if args.check:
        return check()
    build(DB)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
