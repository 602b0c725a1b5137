"""Try bad inputs on the command line, the API, the relighting inputs and the cache; write the
table ``docs/bad_inputs.md`` of what each gets (issue 12).

    python tools/bad_inputs.py            # writes docs/bad_inputs.md
    python tools/bad_inputs.py --check    # exit 1 if any input is not refused cleanly

Command-line cases run through ``wavetensor.cli.main`` in this process (exit code and the
error line); API cases record the exception type and message; the forged cache entries run
in the child process of ``tests/test_cache_forged.py`` (so a crash shows as a crash).
"""
from __future__ import annotations

import argparse
import contextlib
import io
import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
OUT = ROOT / "docs" / "bad_inputs.md"


def _cli_cases(tmp):
    existing = tmp / "existing_dir"
    existing.mkdir()
    base = ["-f", "haar,haar,haar", "-s", "8"]
    return [
        ["build", "-f", "haar,haar,haar", "-s", "8", "--tol", "nan"],
        ["build", "-f", "haar,haar,haar", "-s", "8", "--tol", "inf"],
        ["build", "-f", "haar,haar,haar", "-s", "8", "--tol", "-1"],
        ["build", "-f", "haar,,db3", "-s", "8"],
        ["build", "-f", ",", "-s", "8"],
        ["build", "-f", "haar,nosuch,db3", "-s", "8"],
        ["build", "-f", "haar", "-s", "8"],
        ["build", "-f", "haar,haar,haar,haar,haar", "-s", "8"],
        ["build", "-f", "haar,haar,haar", "-s", "12"],
        ["build", "-f", "haar,haar,haar", "-s", "8x16"],
        ["build", "-f", "haar,haar,haar", "-s", "5x8x8"],
        ["build", "-f", "haar,haar,haar", "-s", "0"],
        ["build", "-f", "haar,haar,haar", "-s", "8", "--levels", "9"],
        ["build", "-f", "haar,haar,haar", "-s", "8", "--levels", "-1"],
        ["build", "-f", "haar,db3", "-s", "8", "--order", "3"],
        ["build", "-f", "haar,haar,haar", "-s", "67108864"],
        ["build", "-f", "db3,db3,db3", "-s", "8192x8192", "--layout", "standard"],
        ["build", "-f", "haar,haar,haar", "-s", "8", "--cache-dir", "/dev/null/x"],
        ["build", "-f", "haar,haar,haar", "-s", "8", "--tol", "abc"],
        ["build", "-f", "haar,haar,haar", "-s", "8", "--layout", "diagonal"],
        ["slice", *base, "--index", "-1", "-o", str(tmp / "s.png")],
        ["slice", *base, "--index", "8", "-o", str(tmp / "s.png")],
        ["slice", *base, "--axis", "3", "-o", str(tmp / "s.png")],
        ["slice", *base, "-o", str(existing)],
        ["slice", *base, "-o", str(tmp / "missing" / "s.png")],
        ["slice", *base, "-o", str(tmp / "s.txt")],
        ["cache", "list", "--cache-dir", str(tmp / "junk-cache")],
        ["cache", "verify", "--cache-dir", str(tmp / "junk-cache")],
    ]


def _core_file_cases(tmp):
    """Issue 20, core side: manifests and specs that are not regular files or are malformed,
    oversized spec expansions, empty paths, options that do not apply."""
    spec = tmp / "two.toml"
    spec.write_text('[[group]]\nfamilies = [["haar", "haar"], ["haar", "db2"]]\nshapes = [8]\n')
    dbs = {}
    for name, content in (("fifo-db", None), ("zero-db", "/dev/zero"),
                          ("entries5-db", '{"entries": 5}'),
                          ("badrows-db", '{"entries": [5, {"file": 7}]}')):
        folder = tmp / name
        folder.mkdir()
        manifest = folder / "manifest.json"
        if content is None:
            if not hasattr(os, "mkfifo"):
                continue
            os.mkfifo(manifest)
        elif content.startswith("/"):
            if not os.path.exists(content):
                continue
            manifest.symlink_to(content)
        else:
            manifest.write_text(content)
        dbs[name] = str(folder)
    fifo_spec = tmp / "fifo.toml"
    if hasattr(os, "mkfifo"):
        os.mkfifo(fifo_spec)
    big = tmp / "big.toml"
    big.write_text('[[group]]\nmixes_of = ["haar", "db2", "db3", "db4", "db5", "db6", "db7", '
                   '"db8", "coif1", "sym2"]\norders = [4]\nshapes = '
                   + str([2 ** k for k in range(1, 16)] * 10) + "\n")
    orders14 = tmp / "orders14.toml"
    orders14.write_text('[[group]]\nmixes_of = ["haar", "db2"]\norders = [14]\nshapes = [8]\n')
    cases = [["cache", "verify", "--no-shipped", "--database", d] for d in dbs.values()]
    cases += [["build", "--spec", str(spec), "--out", d, "--serial"]
              for k, d in dbs.items() if k in ("fifo-db", "zero-db")]
    cases += [
        ["build", "--spec", "/dev/zero", "--dry-run"],
        ["build", "--spec", str(fifo_spec), "--dry-run"],
        ["build", "--spec", str(big), "--dry-run"],
        ["build", "--spec", str(orders14), "--dry-run"],
        ["build", "--spec", str(spec), "--out", ""],
        ["build", "--spec", ""],
        ["build", "--spec", str(spec), "--cache-dir", ""],
        ["build", "-f", "haar,haar", "-s", "8", "--cache-dir", ""],
        ["build", "-f", "haar,haar", "-s", "8", "--database", ""],
        ["cache", "verify", "--cache-dir", ""],
        ["slice", "-f", "haar,haar,haar", "-s", "8", "-o", ""],
        ["build", "-f", "haar,haar", "-s", "8", "--workers", "3"],
        ["build", "-f", "haar,haar", "-s", "8", "--scheduler", "tcp://127.0.0.1:1"],
        ["build", "-f", "haar,haar", "-s", "8", "--dry-run"],
        ["build", "-f", "haar,haar", "-s", "8", "--out", str(tmp / "db")],
        ["build", "--spec", str(spec), "-f", "haar,haar"],
        ["build", "--spec", str(spec), "--serial", "--workers", "2"],
        ["cache", "clear", "--cache-dir", str(tmp / "junk-cache"), "--database", str(tmp)],
    ]
    return [c for c in cases if not (c[-1] == str(fifo_spec) and not fifo_spec.exists())]


def _relight_cli_cases(tmp):
    """Issue 20, the relighting side: unbounded counts, empty paths, options that do not apply
    in the mode chosen, and maps or meshes that are not regular files (each exits 2 before
    any work)."""
    tiny = ["--size", "4", "--n", "8", "--no-progress"]
    pipes = []
    if hasattr(os, "mkfifo"):
        for name in ("pipe.exr", "pipe.obj"):
            os.mkfifo(tmp / name)
        pipes = [["relight", *tiny, "--envmap", str(tmp / "pipe.exr")],
                 ["relight", "--scene", str(tmp / "pipe.obj")]]
    (tmp / "folder.exr").mkdir()
    pipes.append(["relight", *tiny, "--envmap", str(tmp / "folder.exr")])
    return pipes + [
        ["relight", "--frames", "99999999999999999999"],
        ["demo", "--frames", "0"],
        ["bench", "--tensor-frames", "100000"],
        ["relight", "--size", "1000000"],
        ["relight", "--subdivide", "99999999999"],
        ["relight", "--rotate-env", "nan"],
        ["relight", "--out", ""],
        ["demo", "--out", ""],
        ["bench", "--json-path", ""],
        ["relight", "--envmap", ""],
        ["relight", "--scene", ""],
        ["precompute", "--store", ""],
        ["relight", "--store", ""],
        ["bench", "--figure", ""],
        ["relight", "--keep-rows"],
        ["relight", "--truth-sample", "64"],
        ["relight", "--store", str(tmp / "s.zarr"), "--n", "16"],
        ["relight", "--target-error", "0.02", "--frames", "5"],
        ["relight", "--scene", "ant", "--size", "8"],
        ["demo", "--up", "z"],
        ["precompute", "--store", str(tmp / "s.zarr"), "--brdf", "lambert", "--exponent", "8"],
        ["bench", "--out", "o", "--json-path", "a.json", "--figure", "b.png"],
        ["relight", *tiny, "--envmap", "moon"],
    ]


def _relight_api_cases(tmp):
    """Issue 20: radiance a codec cannot explain, read from EXR files (codec noise, |v| <=
    1e-4 x the peak, is clamped with a CodecNoiseWarning instead)."""
    from wavetensor.relight import load_envmap, write_image

    def exr(name, value):
        img = np.full((16, 32, 3), 0.5)
        img[2, 3] = 100.0
        img[5, 7, 1] = value
        return write_image(str(tmp / name), img)

    return [
        ("load_envmap(EXR with -0.02 against a peak of 100, 8)",
         lambda: load_envmap(exr("neg.exr", -0.02), 8)),
        ("load_envmap(EXR with a NaN, 8)", lambda: load_envmap(exr("nan.exr", np.nan), 8)),
        ("load_envmap('moon', 8)", lambda: load_envmap("moon", 8)),
    ]


def _run_cli(argv):
    from wavetensor.cli import main

    err, out = io.StringIO(), io.StringIO()
    t0 = time.perf_counter()
    with contextlib.redirect_stderr(err), contextlib.redirect_stdout(out):
        try:
            code = main(argv)
        except BaseException as exc:  # noqa: BLE001 - a table row, not a crash of the tool
            code = f"raised {type(exc).__name__}"
    lines = [ln for ln in err.getvalue().splitlines() if ln and not ln.startswith(("usage:", " "))]
    stdout = [ln for ln in out.getvalue().splitlines() if ln]
    bad = [ln for ln in stdout if ln.startswith("bad ")]       # 'cache verify': the reason
    lines = lines or [f"(stdout) {ln}" for ln in (bad[:1] or stdout)]
    return code, (lines[-1] if lines else ""), time.perf_counter() - t0


def _api_cases():
    import wavetensor as wt
    from wavetensor.relight import Scene
    from wavetensor.relight._envmap import resample_envmap
    from wavetensor.relight._inputs import check_envmap

    def scene(v, f=((0, 1, 2),)):
        v = np.asarray(v, dtype=np.float64)
        return Scene(v, np.asarray(f, dtype=np.int64).reshape(-1, 3), np.tile([0, 0, 1.0],
                                                                            (len(v), 1)))

    def img(value):
        a = np.ones((16, 32, 3))
        a[3, 5, 1] = value
        return a

    def cube(value):
        a = np.ones((6, 8, 8, 3))
        a[0, 1, 2, 0] = value
        return a

    from wavetensor._database import build_from_spec
    from wavetensor._validation import read_regular_file

    return [
        ("binding_tensor(('haar','haar'), 8, cache_dir='')",
         lambda: wt.binding_tensor(("haar", "haar"), 8, cache_dir="")),
        ("binding_tensor(('haar','haar'), 8, databases=[''])",
         lambda: wt.binding_tensor(("haar", "haar"), 8, databases=[""])),
        ("build_from_spec('', 'db')", lambda: build_from_spec("", "db")),
        ("read_regular_file('/dev/zero', 2**20, 'spec')",
         lambda: read_regular_file("/dev/zero", 2**20, "spec")),
        ("binding_tensor(('haar','db3'), 12)", lambda: wt.binding_tensor(("haar", "db3"), 12)),
        ("binding_tensor('haar', 8)", lambda: wt.binding_tensor("haar", 8)),
        ("binding_tensor(('haar',)*3, 8, tol=nan)",
         lambda: wt.binding_tensor(("haar",) * 3, 8, tol=float("nan"))),
        ("binding_tensor(('haar',)*3, 8, levels=4)",
         lambda: wt.binding_tensor(("haar",) * 3, 8, levels=4)),
        ("binding_tensor(('haar',)*3, 8, mode='exact')",
         lambda: wt.binding_tensor(("haar",) * 3, 8, mode="exact")),
        ("binding_tensor(('haar','db3','db3'), 2**20)",
         lambda: wt.binding_tensor(("haar", "db3", "db3"), 2**20, cache=False)),
        ("basis_matrix('db3', 2**15)", lambda: wt.basis_matrix("db3", 2**15)),
        ("T.slice(0, -1)", lambda: wt.binding_tensor(("haar",) * 3, 8).slice(0, -1)),
        ("T.contract([nan]*8)", lambda: wt.binding_tensor(("haar",) * 3, 8).contract(
            [float("nan")] * 8)),
        ("Scene with a NaN vertex", lambda: scene([[0, 0, 0], [1, 0, 0], [np.nan, 1, 0]])),
        ("Scene with an inf vertex", lambda: scene([[0, 0, 0], [1, 0, 0], [np.inf, 1, 0]])),
        ("Scene of collinear vertices (zero area)",
         lambda: scene([[0, 0, 0], [1, 0, 0], [2, 0, 0]])),
        ("Scene with no faces", lambda: scene([[0, 0, 0], [1, 0, 0], [0, 1, 0]], np.zeros(0))),
        ("lat-long image with one inf pixel, n = 8", lambda: resample_envmap(img(np.inf), 8)),
        ("lat-long image with one NaN pixel, n = 8", lambda: resample_envmap(img(np.nan), 8)),
        ("lat-long image with one negative pixel", lambda: resample_envmap(img(-1.0), 8)),
        ("cube map with an inf value", lambda: check_envmap(cube(np.inf), 8)),
        ("cube map with a negative value", lambda: check_envmap(cube(-0.5), 8)),
    ]


def _run_api(fn):
    t0 = time.perf_counter()
    try:
        fn()
        result = "accepted"
    except Exception as exc:  # noqa: BLE001 - recorded in the table
        result = f"{type(exc).__name__}: {exc}"
    return result, time.perf_counter() - t0


def _forged():
    script = ROOT / "tests" / "test_cache_forged.py"
    with tempfile.TemporaryDirectory() as work:
        proc = subprocess.run([sys.executable, str(script), work], capture_output=True,
                              text=True, timeout=900)
    rows = [json.loads(line) for line in proc.stdout.splitlines() if line.startswith("{")]
    return proc.returncode, rows


def _forged_counts(rows):
    """Per boundary: variants, silently used (not reported, or a wrong result), signals (a
    crashed child), and reported (flagged, warned, rebuilt, never used)."""
    out = {}
    for r in rows:
        c = out.setdefault(r.get("boundary", "periodic"),
                           {"variants": 0, "silently used": 0, "signals": 0, "reported": 0})
        c["variants"] += 1
        if r.get("signal"):
            c["signals"] += 1
        elif not (r["verify"] == "bad" and r["warned"] and r["correct"]):
            c["silently used"] += 1
        elif r["rebuilt"]:
            c["reported"] += 1
    return out


def _store_cases(tmp):
    """Tampered zarr stores (issue 20): each damage, what ``relight --store`` and
    ``store verify`` say, and whether a ``precompute`` rerun repairs it to the identical
    relit radiance.  Returns (all detected and repaired, table rows)."""
    import shutil

    from wavetensor.relight import precompute_store, relight_store

    kw = dict(scene="knot", size=4, n=8, families=[["haar", "db3", "db3"]], v_budget=16,
              t_budget=16, chunk=40, workers=0, progress=False)

    def relit(path, out):
        doc = relight_store(path, "sky", l_budget=[8], out=str(out), progress=False)
        return np.load(out / doc["results"][0]["radiance"])

    def chunk_file(path, factor, node, what, i):
        return path / factor / node / what / "c" / str(i) / "0"

    def swap(a, b):
        os.rename(a, str(a) + ".x")
        os.rename(b, a)
        os.rename(str(a) + ".x", b)

    def flip(path):
        f = chunk_file(path, "V", "haar", "values", 1)
        data = bytearray(f.read_bytes())
        data[len(data) // 2] ^= 0x01
        f.write_bytes(bytes(data))

    def edit_n(path):
        doc = json.loads((path / "zarr.json").read_text())
        doc["attributes"]["wavetensor"]["settings"]["n"] = 16
        (path / "zarr.json").write_text(json.dumps(doc))

    cases = [
        ("a deleted chunk file (T values, chunk 2)",
         lambda p: os.remove(chunk_file(p, "T", "db3-interval", "values", 2))),
        ("one flipped byte in a V chunk (chunk 1)", flip),
        ("two swapped chunk files (V indices, chunks 0 and 1)",
         lambda p: swap(*(chunk_file(p, "V", "haar", "indices", i) for i in (0, 1)))),
        ("two swapped markers (chunks 1 and 2)",
         lambda p: swap(*(p / "chunks_done" / f"{i:06d}.json" for i in (1, 2)))),
        ("an edited settings.n (8 -> 16)", edit_n),
        ("every marker deleted", lambda p: shutil.rmtree(p / "chunks_done")),
    ]
    pristine = tmp / "store-pristine"
    precompute_store(str(pristine), **kw)
    want = relit(pristine, tmp / "store-pristine-out")
    ok, rows = True, []
    for k, (label, damage) in enumerate(cases):
        path = tmp / f"store-{k}"
        shutil.copytree(pristine, path)
        damage(path)
        code_r, msg_r, _ = _run_cli(["relight", "--store", str(path), "--l-budget", "8",
                                     "--no-progress", "--out", str(tmp / f"store-{k}-bad")])
        code_v, msg_v, _ = _run_cli(["store", "verify", "--no-progress", str(path)])
        t0 = time.perf_counter()
        doc = precompute_store(str(path), **kw)
        equal = bool(np.array_equal(relit(path, tmp / f"store-{k}-out"), want))
        sec = time.perf_counter() - t0
        fixed = ("settings restored" if doc["settings_repaired"] else
                 f"{doc['computed_chunks']} chunks recomputed ({doc['repaired_chunks']} "
                 f"marked but damaged)")
        ok &= code_r == 2 and code_v == 1 and equal and bool(msg_r)
        rows.append(f"| {label} | {code_r}: {_cell(msg_r.split(': error: ', 1)[-1], 150)} | "
                    f"{code_v}: {_cell(msg_v, 90)} | {fixed}; relit radiance "
                    f"{'identical' if equal else 'DIFFERENT'} | {sec:.2f} |")
    return ok, rows


_TMP = []


def _cell(text, limit=170):
    text = " ".join(str(text).split()).replace("|", "\\|")
    for t in _TMP:
        text = text.replace(t, "$TMP")
    text = text.replace(str(ROOT) + os.sep, "")
    return text if len(text) <= limit else text[: limit - 1] + "…"


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--check", action="store_true", help="exit 1 if any input gets through")
    args = ap.parse_args(argv)
    ok = True
    lines = ["# Bad inputs and what they get", "",
             "Generated by `python tools/bad_inputs.py` (issue 12); do not edit by hand. Every "
             "command-line error exits with code 2 and one line naming the argument; every API "
             "error is a `ValueError`/`TypeError`/`IndexError` or `MemoryBudgetError` raised "
             "before any work; every forged cache entry is reported, rebuilt and never used.", ""]
    with tempfile.TemporaryDirectory() as tmpdir:
        tmp = Path(tmpdir)
        _TMP[:] = [str(tmp), str(tmp.resolve())]
        junk = tmp / "junk-cache"
        junk.mkdir()
        (junk / "empty.npz").write_bytes(b"")
        (junk / "garbage.npz").write_bytes(b"PK\x03\x04" + b"\0" * 64)
        (junk / "folder.npz").mkdir()
        if hasattr(os, "mkfifo"):
            os.mkfifo(junk / "fifo.npz")
        (junk / ".discrete-1d-x.npz.abc.tmp").write_bytes(b"partial")
        old = os.environ.get("WAVETENSOR_CACHE")
        os.environ["WAVETENSOR_CACHE"] = str(tmp / "cache")
        try:
            lines += ["## Command line", "", "| command | exit | message | seconds |",
                      "| --- | --- | --- | --- |"]
            for argv in _cli_cases(tmp) + _core_file_cases(tmp) + _relight_cli_cases(tmp):
                code, msg, sec = _run_cli(argv)
                # listing a damaged cache succeeds; an unusable cache folder degrades to
                # computing in memory, with a warning
                expect_ok = argv[:2] == ["cache", "list"] or "/dev/null/x" in argv
                ok &= (code == 0) if expect_ok else code in (1, 2) and bool(msg)
                lines.append(f"| `wavetensor {_cell(' '.join(argv), 90)}` | {code} | "
                             f"{_cell(msg)} | {sec:.2f} |")
            lines += ["", "## Library and relighting inputs", "",
                      "| call | result | seconds |", "| --- | --- | --- |"]
            for label, fn in _api_cases() + _relight_api_cases(tmp):
                result, sec = _run_api(fn)
                ok &= result != "accepted"
                lines.append(f"| `{label}` | {_cell(result)} | {sec:.2f} |")
            store_ok, store_rows = _store_cases(tmp)
            ok &= store_ok
            lines += ["", "## Tampered stores", "",
                      "A tiny store (121 vertices, 4 chunks), damaged, then: `wavetensor relight "
                      "--store` (exit code and error), `wavetensor store verify` (exit code and "
                      "its last line), and a rerun of the same `precompute`, after which the "
                      "relit radiance is compared with the undamaged store's bit for bit.", "",
                      "| damage | relight --store | store verify | precompute rerun | seconds |",
                      "| --- | --- | --- | --- | --- |", *store_rows]
        finally:
            if old is None:
                os.environ.pop("WAVETENSOR_CACHE", None)
            else:
                os.environ["WAVETENSOR_CACHE"] = old
    code, rows = _forged()
    ok &= code == 0
    lines += ["", "## Forged and crafted cache entries", "",
              f"{len(rows)} variants (`tests/test_cache_forged.py`; checksum recomputed for the "
              f"forged ones), run in child processes (exit code {code}). Columns: what "
              f"`cache verify` says, the load's status after the CacheWarning, whether the "
              f"result equals a fresh build, and the warning. Periodic and interval entries "
              f"(`interval-…/` variants) get the same variants.", "",
              ]
    for boundary, c in _forged_counts(rows).items():
        lines.append(f"* {boundary} entries: {c['variants']} variants, {c['silently used']} "
                     f"silently used, {c['signals']} signals, {c['reported']} reported, "
                     f"rebuilt and never used")
    lines += ["", "| variant | verify | status | correct | warning |",
              "| --- | --- | --- | --- | --- |"]
    for r in rows:
        good = (r["verify"] == "bad" and r["warned"] and r["correct"] and r["rebuilt"])
        ok &= good
        warning = r["warning"].split("cannot be used: ", 1)[-1].replace(
            "; it is ignored and replaced", "")
        lines.append(f"| {r['name']} | {r['verify']} | {r['status']} | "
                     f"{'yes' if r['correct'] else 'NO'} | {_cell(warning, 130)} |")
    lines.append("")
    text = "\n".join(lines)
    if not args.check:
        OUT.write_text(text, encoding="utf-8")
        print(f"wrote {OUT} ({'all refused cleanly' if ok else 'SOME INPUTS GOT THROUGH'})")
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
