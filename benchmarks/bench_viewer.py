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
docs/figures/viewer_knot.png and viewer_compare.png (``screenshots``), and the generated blocks
of docs/viewer.md and README.md.

Needs the ``view`` and ``test`` extras, Debian's ``chromium``, and for ``frameworks`` also
``pip install viser`` (the framework not chosen: nothing else imports it).

Usage: python benchmarks/bench_viewer.py [--only frameworks|viewer|soak|screenshots]
       [--repeats R] [--doc-only]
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
    from playwright.sync_api import sync_playwright

    from wavetensor.relight.viewer import _browser as B
    with sync_playwright() as pw:
        browser, _ = B.launch(pw)
        out["chromium"] = f"Chromium {browser.version} ({B.chromium_path()})"
        browser.close()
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


# ---------------------------------------------------------------------------------------
# the viewer itself
# ---------------------------------------------------------------------------------------
KNOT_SIZES = {12_000: 64, 300_000: 316}        # knot-64: 12,417 vertices; knot-316: 300,201
MODELS = {"haar": ("haar", ("haar", "haar", "haar")), "d6_split": ("split", ("haar", "db3", "db3"))}


def _rss():
    with open("/proc/self/status", encoding="ascii") as fh:
        for line in fh:
            if line.startswith("VmRSS:"):
                return int(line.split()[1]) * 1024
    return None


def _models(n):
    """knot-64 precomputed at n, and knot-316 with each vertex given the rows of its nearest
    knot-64 vertex (synthesised: see the module docstring)."""
    from scipy.spatial import cKDTree

    from wavetensor.relight import load_scene
    from wavetensor.relight.viewer import ExpandedSource, ViewerModel

    t0 = time.perf_counter()
    small = ViewerModel.from_scene("knot", "sky", n=n, size=KNOT_SIZES[12_000], progress=False)
    pre_s = time.perf_counter() - t0
    fine = load_scene("knot", size=KNOT_SIZES[300_000])
    parent = cKDTree(small.vertices).query(fine.vertices)[1]
    big = ViewerModel(ExpandedSource(small.source, parent), small.L, fine.vertices, fine.faces,
                      name=f"{fine.name} (rows of knot-64's nearest vertex)", camera=fine.camera)
    return {12_000: small, 300_000: big}, pre_s


def _open(pw, app):
    from wavetensor.relight.viewer import _browser as B

    browser, page = B.launch(pw, 1280, 800)
    page.goto(app.url)
    B.wait_canvas(page, timeout_s=300)
    page.wait_for_function("() => /ready/.test(document.querySelector('#wt-status')?.innerText"
                           " || '')", timeout=300_000)
    B.wait_canvas(page, timeout_s=300, settle_frames=5)
    return browser, page


def bench_view(repeats, n=8):
    from playwright.sync_api import sync_playwright

    from wavetensor.relight.viewer import FrameParams, serve
    from wavetensor.relight.viewer import _browser as B

    models, pre_s = _models(n)
    out = {"n": n, "precompute_knot64_s": pre_s, "runs": {}}
    with sync_playwright() as pw:
        for P, model in models.items():
            for key, (method, fams) in MODELS.items():
                app = serve(model, FrameParams(method=method, families=fams, v_budget=64,
                                               t_budget=64, l_budget=64))
                rec = {"vertices": model.P, "method": method, "families": list(fams),
                       "budgets": [64, 64, 64]}
                try:
                    assert app.wait_frame(1, 600)
                    browser, page = _open(pw, app)
                    try:
                        page_ms, relight_ms, server_ms, apply_ms = [], [], [], []
                        for r in range(repeats + 1):          # the first is a warm-up
                            shown = app.frames_shown
                            angle = 37.0 * (r + 1) % 360
                            res = B.time_repaint(
                                page, f"window.trame.state.set('rotate_env', {angle});",
                                thresh=0.5, timeout_s=300)
                            app.wait_frame(shown + 1, 300)
                            app.worker.wait_idle(300)
                            B.wait_canvas(page, timeout_s=300, settle_frames=3)
                            if r and res["ms"] is not None:
                                page_ms.append(res["ms"])
                                relight_ms.append(1e3 * app.last_frame.relight_s)
                                server_ms.append(1e3 * app.last_compute_s)
                                apply_ms.append(1e3 * app.last_apply_s)
                        rec.update({"page_ms": page_ms, "relight_ms": relight_ms,
                                    "server_frame_ms": server_ms, "apply_ms": apply_ms,
                                    "median_page_ms": statistics.median(page_ms),
                                    "median_relight_ms": statistics.median(relight_ms),
                                    "error": app.last_frame.error,
                                    "truth": f"{app.last_frame.truth_kind}, "
                                             f"{app.last_frame.truth_count} vertices",
                                    "coefficients": app.last_frame.coefficients})
                        print(f"viewer P={model.P:7d} {key:8s}: page request->repaint "
                              f"{rec['median_page_ms']:.0f} ms, relight alone "
                              f"{rec['median_relight_ms']:.0f} ms", flush=True)
                    finally:
                        browser.close()
                finally:
                    app.close()
                out["runs"][f"{key}_{P}"] = rec
    return out, models[12_000]


def screenshots(n=8):
    """docs/figures/viewer_knot.png (knot-64, Haar, the light turned) and viewer_compare.png
    (D6 split beside Haar on the same frame), taken in headless Chromium."""
    from playwright.sync_api import sync_playwright

    from wavetensor.relight.viewer import FrameParams, ViewerModel, serve
    from wavetensor.relight.viewer import _browser as B

    model = ViewerModel.from_scene("knot", "sky", n=n, size=KNOT_SIZES[12_000])
    app = serve(model, FrameParams(rotate_env=120.0))
    out = []
    try:
        assert app.wait_frame(1, 300)
        with sync_playwright() as pw:
            browser, page = _open(pw, app)
            try:
                out.append(_screenshot(page, "viewer_knot.png"))
                for values in ({"method": "split"}, {"compare": "haar"}):
                    shown = app.frames_shown
                    B.time_repaint(page, f"await window.trame.trigger('wt_set', "
                                         f"[{json.dumps(values)}]);", thresh=0.5, timeout_s=300)
                    app.wait_frame(shown + 1, 300)
                    app.worker.wait_idle(300)
                    time.sleep(2.0)
                    B.wait_canvas(page, timeout_s=300, settle_frames=10)
                out.append(_screenshot(page, "viewer_compare.png"))
            finally:
                browser.close()
    finally:
        app.close()
    return [os.path.relpath(p, ROOT) for p in out]


def _screenshot(page, name):
    path = os.path.join(ROOT, "docs", "figures", name)
    page.screenshot(path=path)
    return path


def bench_soak(model, changes=200, rounds=3):
    """``rounds`` bursts of ``changes`` light changes from the page; RSS after each."""
    import gc

    from playwright.sync_api import sync_playwright

    from wavetensor.relight.viewer import FrameParams, serve
    from wavetensor.relight.viewer import _browser as B

    app = serve(model, FrameParams())
    out = {"changes_per_round": changes, "rounds": []}
    try:
        assert app.wait_frame(1, 300)
        with sync_playwright() as pw:
            browser, page = _open(pw, app)
            try:
                out["rss_before_bytes"] = _rss()
                for r in range(rounds):
                    sub0, sup0, shown0 = app.worker.submitted, app.worker.superseded, \
                        app.frames_shown
                    t0 = time.perf_counter()
                    page.evaluate(
                        """async (k) => { for (let i = 0; i < k; i++) {
                             await window.trame.trigger('wt_set',
                                                        [{rotate_env: (i * 7.3) % 360}]); } }""",
                        changes)
                    sent_s = time.perf_counter() - t0
                    app.worker.wait_idle(300)
                    gc.collect()
                    res = B.time_repaint(page, "window.trame.state.set('rotate_env', "
                                               f"{100 + 40 * r});", thresh=0.5, timeout_s=120)
                    app.worker.wait_idle(300)
                    out["rounds"].append({
                        "sent_s": sent_s, "settled_s": time.perf_counter() - t0,
                        "requests": app.worker.submitted - sub0,
                        "superseded": app.worker.superseded - sup0,
                        "frames_shown": app.frames_shown - shown0,
                        "failed": app.worker.failed,
                        "after_burst_repaint_ms": res["ms"], "rss_bytes": _rss()})
                    print(f"soak round {r}: {out['rounds'][-1]}", flush=True)
            finally:
                browser.close()
        rss = [x["rss_bytes"] for x in out["rounds"]]
        out["rss_growth_after_first_round_bytes"] = rss[-1] - rss[0]
    finally:
        app.close()
    return out


# ---------------------------------------------------------------------------------------
# the docs
# ---------------------------------------------------------------------------------------
def _load_text(rec):
    la = rec.get("loadavg")
    if not la:
        return "load average not recorded"
    return (f"load average {la['start'][0]:.1f} at the start, {la['end'][0]:.1f} at the end "
            f"(2 cores, shared with other work)")


def render_frameworks(doc):
    fw = doc["frameworks"]
    res = fw["results"]
    sizes = sorted({int(p) for r in res.values() for p in r}, key=int)
    lines = [f"Median request to repaint over {fw['repeats']} updates after one warm-up, ms "
             f"({_load_text(fw)}; {doc['versions'].get('chromium')}, trame "
             f"{doc['versions'].get('trame')}, trame-vtk {doc['versions'].get('trame-vtk')}, "
             f"viser {doc['versions'].get('viser')}):", "",
             "| vertices | " + " | ".join(res) + " | faster |",
             "|---:|" + "---:|" * len(res) + "---|"]
    for P in sizes:
        row = {name: res[name].get(str(P), {}).get("median_ms") for name in res}
        best = min((v, k) for k, v in row.items() if v is not None)[1]
        lines.append(f"| {res[next(iter(res))][str(P)]['vertices']:,} | "
                     + " | ".join(f"{row[k]:.0f}" if row[k] is not None else "—" for k in res)
                     + f" | {best} |")
    wins = {min((res[k][str(P)]["median_ms"], k) for k in res)[1] for P in sizes}
    lines += ["", (f"**{wins.pop()} is faster at every size, and the viewer is built on it**; "
                   f"the other is not a dependency (only this benchmark imports it)."
                   if len(wins) == 1 else "Neither framework is faster at every size.")]
    return "\n".join(lines)


def render_latency(doc):
    v = doc["viewer"]
    lines = [f"Median of {len(next(iter(v['runs'].values()))['page_ms'])} light changes after "
             f"one warm-up, ms ({_load_text(v)}); n = {v['n']}, budgets 64/64/64:", "",
             "| vertices | method | page: request to repaint | relighting alone | server frame "
             "(relight + truth sample + colours) | paint (colours to vtk.js) | error (vs truth) |",
             "|---:|---|---:|---:|---:|---:|---:|"]
    for r in v["runs"].values():
        label = {"haar": "Haar closed form", "split": "D6 split (haar,db3,db3)"}[r["method"]]
        lines.append(f"| {r['vertices']:,} | {label} | {r['median_page_ms']:.0f} | "
                     f"{r['median_relight_ms']:.0f} | "
                     f"{statistics.median(r['server_frame_ms']):.0f} | "
                     f"{statistics.median(r['apply_ms']):.0f} | {r['error']:.4f} "
                     f"({r['truth'].replace(' (', ', ').rstrip(')')}) |")
    lines += ["", f"Rays cast once for knot-64 at n = {v['n']}: "
                  f"{v['precompute_knot64_s']:.1f} s."]
    return "\n".join(lines)


def render_soak(doc):
    s = doc["soak"]
    mb = 2 ** 20
    lines = [f"{len(s['rounds'])} bursts of {s['changes_per_round']} light changes sent by the "
             f"page one after the other, each as soon as the server has the last "
             f"(`trame.trigger('wt_set', ...)`, a round trip each), knot-64, Haar, in a process "
             f"of its own ({_load_text(s)}); after each burst one more change is timed to the "
             f"repaint and the server's resident memory is read:", "",
             "| burst | requests received | superseded | frames painted | sent in (s) | "
             "settled in (s) | "
             "next change to repaint (ms) | RSS (MiB) |", "|---:|---:|---:|---:|---:|---:|---:|---:|"]
    for i, r in enumerate(s["rounds"]):
        ms = r["after_burst_repaint_ms"]
        lines.append(f"| {i + 1} | {r['requests']} | {r['superseded']} | {r['frames_shown']} | "
                     f"{r['sent_s']:.2f} | {r['settled_s']:.2f} | "
                     f"{'—' if ms is None else f'{ms:.0f}'} | {r['rss_bytes'] / mb:.1f} |")
    lines += ["", "Requests received count the burst and the timed change after it; superseded "
                  "requests were replaced while waiting and never computed; every computed frame "
                  "is painted, newest first.",
              "", f"RSS before the first burst {s['rss_before_bytes'] / mb:.1f} MiB; from the "
                  f"first burst to the last it changed by "
                  f"{s['rss_growth_after_first_round_bytes'] / mb:+.1f} MiB; frames failed: "
                  f"{s['rounds'][-1]['failed']}."]
    return "\n".join(lines)


def chart(doc, path=FIG):
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(6.4, 4.0), dpi=110)
    for name, res in doc["frameworks"]["results"].items():
        pts = sorted((r["vertices"], r["median_ms"]) for r in res.values() if r.get("median_ms"))
        ax.plot(*zip(*pts), "o-", label=f"{name}: colour update, request to repaint")
    if "viewer" in doc:
        for key, mk in (("haar", "s"), ("d6_split", "^")):
            runs = sorted((r["vertices"], r["median_page_ms"], r["median_relight_ms"])
                          for k, r in doc["viewer"]["runs"].items() if k.startswith(key + "_"))
            if runs:
                P, page, rel = zip(*runs)
                ax.plot(P, page, mk + "--", label=f"viewer, {key}: request to repaint")
                ax.plot(P, rel, mk + ":", label=f"viewer, {key}: relighting alone")
    ax.set_xscale("log")
    ax.set_yscale("log")
    ax.set_xlabel("vertices")
    ax.set_ylabel("ms")
    ax.set_title("Per-vertex colour updates in headless Chromium (software WebGL)")
    ax.grid(True, which="both", alpha=0.3)
    ax.legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(path)
    plt.close(fig)


def write_docs(doc):
    sys.path.insert(0, os.path.join(ROOT, "benchmarks"))
    from _docblocks import replace_block

    if "frameworks" in doc:
        replace_block(DOC, "viewer-frameworks", render_frameworks(doc))
    if "viewer" in doc:
        replace_block(DOC, "viewer-latency", render_latency(doc))
    if "soak" in doc:
        replace_block(DOC, "viewer-soak", render_soak(doc))
    if "frameworks" in doc:
        chart(doc)
        res = doc["frameworks"]["results"]
        big = str(max(int(p) for p in res["trame"]))
        line = ("* **Interactive viewer** (`docs/viewer.md`): `wavetensor view` serves a local "
                "page where the light turns as you drag the map, methods and budgets switch "
                "live, and each frame reads out its time and its error against the pixel truth; "
                "built on trame + trame-vtk, chosen over viser by timing per-vertex colour "
                f"updates in headless Chromium (request to repaint at "
                f"{res['trame'][big]['vertices']:,} vertices: trame "
                f"{res['trame'][big]['median_ms']:.0f} ms, viser "
                f"{res['viser'][big]['median_ms']:.0f} ms; {_load_text(doc['frameworks'])})")
        if "viewer" in doc:
            runs = doc["viewer"]["runs"]
            h, d = runs.get("haar_12000"), runs.get("d6_split_12000")
            if h and d:
                line += (f"; the viewer at 12 k vertices repaints {h['median_page_ms']:.0f} ms "
                         f"(Haar) and {d['median_page_ms']:.0f} ms (D6) after the request")
        line += ".\n\n  ![the viewer](docs/figures/viewer_knot.png)"
        replace_block(os.path.join(ROOT, "README.md"), "viewer-readme", line)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--only", choices=("frameworks", "viewer", "soak", "screenshots"),
                    action="append")
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--sizes", type=lambda s: tuple(int(x) for x in s.split(",")), default=SIZES)
    ap.add_argument("--doc-only", action="store_true")
    args = ap.parse_args(argv)
    doc = _load()
    if not args.doc_only:
        parts = args.only or ["frameworks", "viewer", "soak", "screenshots"]
        doc.setdefault("machine", {}).update(_machine())
        doc["versions"] = _versions()
        if "frameworks" in parts:
            load0 = list(os.getloadavg())
            doc["frameworks"] = {"what": "request (performance.now() before the page's fetch "
                                         "that makes the server push new per-vertex colours) "
                                         "to the first animation frame whose canvas differs, "
                                         "ms, in headless Chromium (SwiftShader WebGL)",
                                 "repeats": args.repeats,
                                 "results": bench_frameworks(args.repeats, args.sizes)}
            doc["frameworks"]["loadavg"] = {"start": load0, "end": list(os.getloadavg())}
            _save(doc)
        model = None
        if "viewer" in parts:
            load0 = list(os.getloadavg())
            doc["viewer"], model = bench_view(args.repeats)
            doc["viewer"]["what"] = ("the page sets the light (trame state, as the slider does)"
                                     " and times to the first animation frame whose canvas "
                                     "differs; relight_ms is the relighting alone (server)")
            doc["viewer"]["loadavg"] = {"start": load0, "end": list(os.getloadavg())}
            _save(doc)
        if "soak" in parts:
            if model is None:
                model = _models(8)[0][12_000]
            load0 = list(os.getloadavg())
            doc["soak"] = bench_soak(model)
            doc["soak"]["loadavg"] = {"start": load0, "end": list(os.getloadavg())}
        if "screenshots" in parts:
            doc["screenshots"] = screenshots()
        doc["machine"]["loadavg_end"] = list(os.getloadavg())
        _save(doc)
    write_docs(doc)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
