"""The interactive viewer (issue 23): framework choice, frame latency seen by the page, soak.

Three measurements, each in a real browser (Debian's headless ``chromium`` through Playwright,
WebGL on SwiftShader: software rendering on the 2 CPU cores, no GPU):

* ``frameworks`` — the update latency of per-vertex colours for the two candidate frameworks,
  trame + trame-vtk (PyVista's web path, a vtk.js local view) and viser (three.js), at 12 k,
  100 k and 300 k vertices of a torus mesh: the page stamps ``performance.now()``, asks the
  benchmark (a loopback ``fetch``) to push new colours, and waits for the first animation
  frame whose canvas differs (``wavetensor/relight/viewer/_browser.py``).  The viewer is built
  on the faster one.
* ``viewer`` — the viewer itself (``wavetensor.relight.viewer``): the page moves the light
  slider, and the time to the repaint is measured in the page, beside the relighting time alone
  (the server's readout), for Haar (closed form) and D6 (split route) at 12 k and 300 k
  vertices.  knot-64 (12,417 vertices) is precomputed at n = 8; the 300 k scene is knot-64
  subdivided twice with each new vertex given the coefficient rows of its nearest original
  vertex (synthesised rows: the per-frame work is that of 300 k vertices with the same
  row sparsity, the shading is the 12 k mesh's, interpolated).
* ``soak`` — 200 parameter changes in a row (the light slider, as fast as the page sends them),
  then the server must still answer and its resident memory must be flat (RSS sampled).

Writes benchmarks/results/viewer.json, docs/figures/viewer_latency.png, the viewer screenshots
docs/figures/viewer_*.png and the generated blocks of docs/viewer.md.

Usage: python benchmarks/bench_viewer.py [--only frameworks|viewer|soak] [--repeats R]
       [--doc-only]
"""
from __future__ import annotations

import argparse
import json
import os
import statistics
import sys
import time

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
JSON = os.path.join(ROOT, "benchmarks", "results", "viewer.json")
FIG = os.path.join(ROOT, "docs", "figures", "viewer_latency.png")
DOC = os.path.join(ROOT, "docs", "viewer.md")
SIZES = (12_000, 100_000, 300_000)


def _load():
    if os.path.exists(JSON):
        with open(JSON, encoding="utf-8") as fh:
            return json.load(fh)
    return {}


def _save(doc):
    os.makedirs(os.path.dirname(JSON), exist_ok=True)
    tmp = JSON + ".tmp"
    with open(tmp, "w", encoding="utf-8") as fh:
        json.dump(doc, fh, indent=1)
    os.replace(tmp, JSON)


def _machine():
    import platform
    return {"cpu_count": os.cpu_count(), "python": platform.python_version(),
            "loadavg_start": list(os.getloadavg())}


def _versions():
    from importlib.metadata import version
    out = {}
    for pkg in ("viser", "trame", "trame-vtk", "vtk", "playwright"):
        try:
            out[pkg] = version(pkg)
        except Exception:               # noqa: BLE001 - absent package
            out[pkg] = None
    import subprocess

    from wavetensor.relight.viewer._browser import chromium_path
    path = chromium_path()
    out["chromium"] = (subprocess.run([path, "--version"], capture_output=True, text=True)
                       .stdout.strip() if path else None)
    return out


# ---------------------------------------------------------------------------------------
# frameworks
# ---------------------------------------------------------------------------------------
def bench_frameworks(repeats, sizes=SIZES, names=("trame", "viser")):
    from _sidechannel import SideChannel
    from _viewer_frameworks import TARGETS, torus
    from playwright.sync_api import sync_playwright

    from wavetensor.relight.viewer import _browser as B

    out = {}
    port = 8850
    with sync_playwright() as pw:
        for name in names:
            out[name] = {}
            for P in sizes:
                verts, faces = torus(P)
                port += 1
                target = TARGETS[name](verts, faces, port)
                side = SideChannel(target.push)
                browser, page = B.launch(pw)
                rec = {"vertices": int(len(verts)), "faces": int(len(faces))}
                try:
                    t0 = time.perf_counter()
                    page.goto(target.url)
                    B.wait_canvas(page, timeout_s=180)
                    rec["load_s"] = time.perf_counter() - t0
                    ms, push_s, k = [], [], 0
                    for r in range(repeats + 1):       # the first is a warm-up
                        k += 1
                        res = B.time_repaint(page, side.trigger_js(k), timeout_s=120)
                        t = target.push  # noqa: F841 - keep a reference for clarity
                        if r and res["ms"] is not None:
                            ms.append(res["ms"])
                            push_s.append(res["sent_ms"])
                        B.wait_canvas(page, timeout_s=120, settle_frames=3)
                    rec.update({"repaint_ms": ms, "median_ms": statistics.median(ms) if ms
                                else None, "request_returned_ms": push_s})
                    print(f"{name:6s} P={len(verts):7d}: request->repaint median "
                          f"{rec['median_ms']:.0f} ms ({', '.join(f'{m:.0f}' for m in ms)})",
                          flush=True)
                finally:
                    browser.close()
                    side.close()
                    target.close()
                out[name][str(P)] = rec
    return out


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--only", choices=("frameworks", "viewer", "soak"), action="append")
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--sizes", type=lambda s: tuple(int(x) for x in s.split(",")), default=SIZES)
    ap.add_argument("--doc-only", action="store_true")
    args = ap.parse_args(argv)
    doc = _load()
    if not args.doc_only:
        parts = args.only or ["frameworks", "viewer", "soak"]
        doc.setdefault("machine", {}).update(_machine())
        doc["versions"] = _versions()
        if "frameworks" in parts:
            doc["frameworks"] = {"what": "request (performance.now() before the page's fetch "
                                         "that makes the server push new per-vertex colours) "
                                         "to the first animation frame whose canvas differs, "
                                         "ms, in headless Chromium (SwiftShader WebGL)",
                                 "repeats": args.repeats,
                                 "results": bench_frameworks(args.repeats, args.sizes)}
        doc["machine"]["loadavg_end"] = list(os.getloadavg())
        _save(doc)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
