"""Light and camera changing every frame (issue 21): routes, tables, errors, one process.

knot-64 (12,417 vertices), Phong s = 32 (specular 0.6, diffuse 0.2), budgets V = T = L = 128,
the maps ``sky`` and ``courtyard`` (a shipped CC0 HDR map), n = 32 (``--sizes``).  Visibility
is cast once.  Frames: the camera turns ``--orbit`` degrees (30) and the map 15 degrees per
frame, ``--frames`` frames (6) after one untimed warm-up frame.  Per map and frame, back to back:

* the changing-view routes (transport from the BRDF table at each vertex's view, table
  resolution m = 16, smooth lookup unless stated): Haar (three Haar bases, Ng et al.'s closed
  form), D6 (Haar visibility, D6 transport and lighting on interval faces) through the grouped
  ``entry`` route, and D6 through ``basis`` (table rows in the bilinear kernel);
* the same routes with the camera held at the first frame's (the fixed-view frame of the
  same route: only the light turns);
* a full precomputation at each frame's camera (exact transport at that view, truncated to the
  same budget; Haar closed form and the D6 split route), its error and frame time;
* the pixel domain at n, n/2, n/4 with the exact transport evaluated at each frame's view;
* the table sweep: m = 8, 16, 32, nearest and smooth lookup: table error (untruncated table
  against the exact per-view sum), total error, bytes, build time.

Errors are vertex relative L2 against the frame's exact per-view pixel sum at n.  The exactness
check (nothing truncated, lookup ``exact``: every route against the exact per-view sum) runs on
knot-16 at n = 8.  Threads: 1 (WAVETENSOR_THREADS), the machine's load average recorded.

Writes benchmarks/results/dynamic.json, docs/figures/dynamic_error_time.png and the generated
blocks of docs/dynamic.md (``--doc-only`` regenerates the doc from the JSON).

Usage: python benchmarks/bench_dynamic.py [--sizes 32] [--frames 6] [--orbit 30] [--doc-only]
"""
from __future__ import annotations

import argparse
import os
import platform
import statistics
import sys
import time

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
JSON = os.path.join("benchmarks", "results", "dynamic.json")
FIG = os.path.join("docs", "figures", "dynamic_error_time.png")
DOC = os.path.join("docs", "dynamic.md")
for _var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS", "WAVETENSOR_THREADS"):
    os.environ[_var] = "1"

MAPS = ("sky", "courtyard")
BUDGET = 128
ROUTES = {  # key: (label, families, boundary, method)
    "haar": ("Haar, closed form", ("haar",) * 3, "periodic", "haar"),
    "d6_entry": ("D6 interval, grouped entry route", ("haar", "db3", "db3"), "interval", "entry"),
    "d6_basis": ("D6 interval, table rows + basis", ("haar", "db3", "db3"), "interval", "basis"),
}


def _rel(a, b):
    import numpy as np
    return float(np.linalg.norm(a - b) / np.linalg.norm(b))


def _timed(fn):
    t = time.perf_counter()
    out = fn()
    return out, time.perf_counter() - t


def exactness_check():
    """Nothing truncated, lookup exact: every route against the exact per-view pixel sum."""
    import numpy as np

    from wavetensor.relight import load_envmap, load_scene, make_brdf, visibility
    from wavetensor.relight._view import set_camera
    from wavetensor.relight.dynamic import (
        ViewRelighter,
        build_table,
        encode_visibility,
        view_directions,
        view_truth,
    )

    scene = load_scene("knot", size=16)
    n = 8
    V = visibility(scene, n, progress=False)
    brdf = make_brdf("glossy", exponent=32.0)
    rows = []
    for key, (label, fams, bnd, _) in ROUTES.items():
        table = build_table(brdf, fams[1], n=n, resolution=4, budget=None, boundary=bnd,
                            progress=False)
        rl = ViewRelighter(encode_visibility(V, fams[0], None, bnd), table, scene.normals,
                           scene.vertices, fams, boundary=bnd, lookup="exact")
        worst = 0.0
        for mp in MAPS:
            L = load_envmap(mp, n)
            for az in (35.0, 125.0):
                cam = set_camera(scene, (25.0, az)).camera
                truth = view_truth(V, scene.normals, view_directions(scene.vertices, cam),
                                   brdf, L)
                B = rl.relight(L, None, camera=cam, method=ROUTES[key][3])
                worst = max(worst, float(np.abs(B - truth).max() / np.abs(truth).max()))
        rows.append({"route": key, "label": label, "max_relative_error": worst})
    return {"scene": "knot-16", "vertices": scene.n_vertices, "n": n, "rows": rows}


def run_size(n, frames, orbit, light_turn, progress, sweep=True):
    import numpy as np

    from wavetensor.relight import WaveletRelighter, load_envmap, load_scene, make_brdf, transport, visibility
    from wavetensor.relight._pixel import downsample
    from wavetensor.relight._view import rotated_envmap, set_camera
    from wavetensor.relight.dynamic import (
        ViewRelighter,
        build_table,
        encode_visibility,
        table_truth,
        view_directions,
        view_truth,
    )
    from wavetensor.relight.dynamic._run import orbit_cameras

    scene = load_scene("knot", size=64)
    brdf = make_brdf("glossy", exponent=32.0)
    V, vis_s = _timed(lambda: visibility(scene, n, progress=progress))
    cams = [set_camera(scene, c).camera for c in orbit_cameras(None, orbit, frames)]
    views = [view_directions(scene.vertices, c) for c in cams]
    doc = {"n": n, "vertices": scene.n_vertices, "visibility_s": vis_s,
           "loadavg_start": list(os.getloadavg()),
           "rays": scene.n_vertices * 6 * n * n, "maps": {}}
    Vcs = {bnd: encode_visibility(V, "haar", BUDGET, bnd) for bnd in ("periodic", "interval")}
    tables, table_info = {}, []
    resolutions = (8, 16, 32) if sweep else (16,)
    for fam, bnd in (("haar", "periodic"), ("db3", "interval")):
        for m in resolutions:
            t, s = _timed(lambda: build_table(brdf, fam, n=n, resolution=m, budget=BUDGET,
                                              boundary=bnd, progress=False))
            tables[fam, m] = t
            table_info.append({"family": fam, "boundary": bnd, "resolution": m,
                               "entries": t.n_entries, "bytes": t.nbytes, "build_s": s})
            print(f"table {fam} m={m}: {t.n_entries} entries {t.nbytes / 2**20:.1f} MiB "
                  f"{s:.1f} s", file=sys.stderr, flush=True)
    doc["tables"] = table_info
    full_tables = {m: build_table(brdf, "haar", n=n, resolution=m, budget=None, progress=False)
                   for m in resolutions} if sweep else {}
    for mp in MAPS:
        L0 = load_envmap(mp, n)
        lights = [rotated_envmap(L0, light_turn * k) for k in range(frames)]
        truths = [view_truth(V, scene.normals, views[k], brdf, lights[k]) for k in range(frames)]
        rec = {"routes": {}, "full": {}, "pixel": {}, "sweep": []}
        for key, (label, fams, bnd, method) in ROUTES.items():
            if key == "d6_basis" and not sweep:
                continue              # the factored contraction's M: 20x the others at n = 32
            table = tables[fams[1], 16]
            rl = ViewRelighter(Vcs[bnd], table, scene.normals, scene.vertices, fams,
                               boundary=bnd, lookup="smooth")
            rl.relight(lights[0], BUDGET, camera=cams[0], method=method)     # warm-up
            changing, errs, parts = [], [], []
            for k in range(frames):
                B = rl.relight(lights[k], BUDGET, camera=cams[k], method=method)
                changing.append(rl.last_timing["total_s"])
                errs.append(_rel(B, truths[k]))
                parts.append({x: v for x, v in rl.last_timing.items() if x.endswith("_s")})
            fixed = []
            for k in range(frames):
                rl.relight(lights[k], BUDGET, camera=cams[0], method=method)
                fixed.append(rl.last_timing["total_s"])
            rec["routes"][key] = {"label": label, "changing_s": changing, "fixed_view_s": fixed,
                                  "changing_median_s": statistics.median(changing),
                                  "fixed_view_median_s": statistics.median(fixed),
                                  "errors": errs, "timing_parts": parts}
            print(f"{mp} {key}: {statistics.median(changing):.4f} s changing, "
                  f"{statistics.median(fixed):.4f} s fixed, err {statistics.median(errs):.4f}",
                  file=sys.stderr, flush=True)
        # a full precomputation at each frame's camera
        for key, fams, bnd, method in (("haar", ("haar",) * 3, "periodic", "haar"),
                                       ("d6_split", ("haar", "db3", "db3"), "interval", "split")):
            errs, times = [], []
            for k in range(frames):
                T = transport(brdf, scene.normals, views[k], n)
                # the visibility rows are the same at every camera: only T is encoded again
                Tc = encode_visibility(T, fams[1], BUDGET, bnd)
                full = WaveletRelighter.from_coefficients(Vcs[bnd], Tc, (6, n, n), fams, BUDGET,
                                                          BUDGET, boundary=bnd)
                full.relight(lights[k], BUDGET, method=method)
                B = full.relight(lights[k], BUDGET, method=method)
                times.append(full.last_timing["total_s"])
                errs.append(_rel(B, truths[k]))
                del T, Tc, full
            rec["full"][key] = {"errors": errs, "frame_s": times,
                                "frame_median_s": statistics.median(times)}
        # the pixel domain with the exact transport at each frame's view
        for k_red in (0, 1, 2):
            m_side = n >> k_red
            Vk = downsample(V, k_red, "density") if k_red else V.astype(np.float64)
            Vk = Vk.reshape(len(V), -1)
            errs, times = [], []
            for k in range(frames):
                Lk = downsample(lights[k], k_red, "density", channels_last=True) if k_red \
                    else lights[k]
                t0 = time.perf_counter()
                T = transport(brdf, scene.normals, views[k], m_side).reshape(len(V), -1)
                B = (Vk * T) @ Lk.reshape(-1, 3)
                times.append(time.perf_counter() - t0)
                errs.append(_rel(B, truths[k]))
            rec["pixel"][f"n{m_side}"] = {"side": m_side, "errors": errs, "frame_s": times,
                                          "frame_median_s": statistics.median(times)}
        # table sweep (Haar and D6 entry route; the table part from the untruncated Haar table)
        for fam, bnd, fams, method in ((("haar", "periodic", ("haar",) * 3, "haar"),
                                        ("db3", "interval", ("haar", "db3", "db3"), "entry"))
                                       if sweep else ()):
            for m in resolutions:
                for lookup in ("nearest", "smooth"):
                    rl = ViewRelighter(Vcs[bnd], tables[fam, m], scene.normals, scene.vertices,
                                       fams, boundary=bnd, lookup=lookup)
                    rl.relight(lights[0], BUDGET, camera=cams[0], method=method)
                    errs, terrs, times = [], [], []
                    for k in range(frames):
                        B = rl.relight(lights[k], BUDGET, camera=cams[k], method=method)
                        times.append(rl.last_timing["total_s"])
                        errs.append(_rel(B, truths[k]))
                        if fam == "haar":
                            tab, e, w, a = full_tables[m].lookup(scene.normals, views[k], lookup)
                            terrs.append(_rel(table_truth(V, tab, e, w, a, lights[k]), truths[k]))
                    rec["sweep"].append({"family": fam, "resolution": m, "lookup": lookup,
                                         "errors": errs, "table_errors": terrs or None,
                                         "frame_median_s": statistics.median(times)})
        doc["maps"][mp] = rec
    doc["loadavg_end"] = list(os.getloadavg())
    return doc


def checks(doc):
    """The issue's must-show ratios, per size and map."""
    out = []
    for size in doc["sizes"]:
        for mp, rec in size["maps"].items():
            r = rec["routes"]
            for key in r:
                out.append({"n": size["n"], "map": mp, "route": key,
                            "changing_over_fixed": r[key]["changing_median_s"]
                            / r[key]["fixed_view_median_s"]})
            for key, full in (("haar", "haar"), ("d6_entry", "d6_split")):
                worst = max(a / b for a, b in zip(r[key]["errors"], rec["full"][full]["errors"]))
                out.append({"n": size["n"], "map": mp, "route": key,
                            "worst_error_over_full_precompute": worst,
                            # beside the fastest fixed-view route of a full precomputation
                            # (Haar closed form; D6 split), whose view cannot change
                            "time_over_fixed_view_precomputed_route":
                                r[key]["changing_median_s"] / rec["full"][full]["frame_median_s"]})
            out.append({"n": size["n"], "map": mp, "route": "d6_entry",
                        "d6_over_haar_time": r["d6_entry"]["changing_median_s"]
                        / r["haar"]["changing_median_s"],
                        "d6_error_below_haar": statistics.median(r["d6_entry"]["errors"])
                        < statistics.median(r["haar"]["errors"])})
    return out


def chart(doc):
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from wavetensor._atomic import save_figure

    size = doc["sizes"][0]
    fig, axes = plt.subplots(1, len(size["maps"]), figsize=(6 * len(size["maps"]), 4.5),
                             squeeze=False)
    for ax, (mp, rec) in zip(axes[0], size["maps"].items()):
        for _key, r in rec["routes"].items():
            ax.scatter(r["changing_median_s"], statistics.median(r["errors"]), s=60,
                       label=f"{r['label']} (changing view)")
        for key, f in rec["full"].items():
            ax.scatter(f["frame_median_s"], statistics.median(f["errors"]), marker="x", s=60,
                       label=f"full precompute per camera: {key} (fixed-view frame)")
        for key, p in rec["pixel"].items():
            ax.scatter(p["frame_median_s"], max(statistics.median(p["errors"]), 1e-16),
                       marker="s", s=40, label=f"pixel domain {key}, exact T per frame")
        ax.set_xscale("log")
        ax.set_yscale("log")
        ax.set_xlabel("time per frame, s (median)")
        ax.set_ylabel("vertex relative L2 (median over frames)")
        ax.set_title(f"{mp}, n = {size['n']}, knot-64, orbit {doc['orbit']} deg/frame")
        ax.grid(True, which="both", alpha=0.3)
    axes[0][0].legend(fontsize=7, loc="best")
    fig.tight_layout()
    save_figure(fig, FIG, dpi=110)
    plt.close(fig)


def render_doc(doc):
    sys.path.insert(0, os.path.join(ROOT, "benchmarks"))
    from _docblocks import load_line, replace_block

    lines = [f"Measured by `benchmarks/bench_dynamic.py` ({doc['generated']}; {load_line(doc)}; "
             f"one thread). knot-64, Phong s = 32, V = T = L = {BUDGET} coefficients, orbit "
             f"{doc['orbit']}°/frame with the map turning {doc['light_turn']}°/frame, "
             f"median of {doc['frames']} frames.", ""]
    lines += ["Each size's load average: " + "; ".join(
        f"n = {sz['n']}: {sz['loadavg_start'][0]:.1f} → {sz['loadavg_end'][0]:.1f}"
        for sz in doc["sizes"] if "loadavg_start" in sz) + ".", ""]
    lines += ["| n | map | route | changing view, s/frame | fixed view, same route | ratio | "
              "error (median) | worst error / full precompute |", "|---|---|---|---|---|---|---|---|"]
    ck = {(c["n"], c["map"], c["route"]): c for c in doc["checks"]
          if "worst_error_over_full_precompute" in c}
    for size in doc["sizes"]:
        for mp, rec in size["maps"].items():
            for key, r in rec["routes"].items():
                w = ck.get((size["n"], mp, key))
                lines.append(f"| {size['n']} | {mp} | {r['label']} | {r['changing_median_s']:.4f} | "
                             f"{r['fixed_view_median_s']:.4f} | "
                             f"{r['changing_median_s'] / r['fixed_view_median_s']:.2f} | "
                             f"{statistics.median(r['errors']):.4f} | "
                             f"{w['worst_error_over_full_precompute']:.2f} |" if w else
                             f"| {size['n']} | {mp} | {r['label']} | {r['changing_median_s']:.4f} | "
                             f"{r['fixed_view_median_s']:.4f} | "
                             f"{r['changing_median_s'] / r['fixed_view_median_s']:.2f} | "
                             f"{statistics.median(r['errors']):.4f} | – |")
    lines += ["", "Beside them, what a user would otherwise run at every new camera:", "",
              "| n | map | method | s/frame | error (median) |", "|---|---|---|---|---|"]
    for size in doc["sizes"]:
        for mp, rec in size["maps"].items():
            for key, f in rec["full"].items():
                lines.append(f"| {size['n']} | {mp} | full precomputation at the camera, {key} "
                             f"(frame only; the precomputation itself casts "
                             f"{size['rays']:,} rays, {size['visibility_s']:.0f} s of them "
                             f"visibility) | {f['frame_median_s']:.4f} | "
                             f"{statistics.median(f['errors']):.4f} |")
            for _key, p in rec["pixel"].items():
                lines.append(f"| {size['n']} | {mp} | pixel domain at {p['side']}, exact "
                             f"transport per frame"
                             f"{' (the truth itself)' if p['side'] == size['n'] else ''} | "
                             f"{p['frame_median_s']:.4f} | "
                             f"{statistics.median(p['errors']):.2e} |")
    replace_block(DOC, "dynamic-routes", "\n".join(lines))
    lines = [f"Table sweep ({load_line(doc)}): error at the changing view against the "
             "table's resolution and lookup (sky map first); `table error` is the untruncated "
             "table against the exact per-view sum (Haar table, the same functions).", "",
             "| n | map | transport | m | lookup | entries | MiB | build s | table error | "
             "total error | s/frame |", "|---|---|---|---|---|---|---|---|---|---|---|"]
    for size in doc["sizes"]:
        info = {(t["family"], t["resolution"]): t for t in size["tables"]}
        for mp, rec in size["maps"].items():
            for s in rec["sweep"]:
                t = info[s["family"], s["resolution"]]
                te = (f"{statistics.median(s['table_errors']):.4f}" if s["table_errors"]
                      else "–")
                lines.append(f"| {size['n']} | {mp} | {s['family']} | {s['resolution']} | "
                             f"{s['lookup']} | {t['entries']} | {t['bytes'] / 2**20:.1f} | "
                             f"{t['build_s']:.1f} | {te} | {statistics.median(s['errors']):.4f} | "
                             f"{s['frame_median_s']:.4f} |")
    replace_block(DOC, "dynamic-tables", "\n".join(lines))
    ex = doc["exactness"]
    lines = [f"Nothing truncated, lookup `exact` ({ex['scene']}, {ex['vertices']} vertices, "
             f"n = {ex['n']}, both maps, two cameras): largest |B − truth| / max |truth|.", "",
             "| route | max relative error |", "|---|---|"]
    lines += [f"| {r['label']} | {r['max_relative_error']:.1e} |" for r in ex["rows"]]
    replace_block(DOC, "dynamic-exact", "\n".join(lines))
    lines = ["| n | map | route | check | value |", "|---|---|---|---|---|"]
    for c in doc["checks"]:
        for k, v in c.items():
            if k in ("n", "map", "route"):
                continue
            lines.append(f"| {c['n']} | {c['map']} | {c['route']} | {k} | "
                         f"{v if isinstance(v, bool) else f'{v:.2f}'} |")
    replace_block(DOC, "dynamic-checks", "\n".join(lines))


def main(argv=None):
    import json

    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--sizes", default="32")
    p.add_argument("--frames", type=int, default=4)
    p.add_argument("--orbit", type=float, default=30.0)
    p.add_argument("--light-turn", type=float, default=15.0)
    p.add_argument("--sweep-sizes", default="32",
                   help="sizes at which the table sweep (m = 8, 16, 32) and D6 basis run")
    p.add_argument("--doc-only", action="store_true")
    p.add_argument("--merge", action="store_true",
                   help="keep the other sizes of the existing JSON (each size records its own "
                        "load average)")
    p.add_argument("--no-progress", action="store_true")
    a = p.parse_args(argv)
    os.chdir(ROOT)
    if a.doc_only:
        with open(JSON) as fh:
            doc = json.load(fh)
    else:
        from wavetensor._atomic import write_json

        doc = {"benchmark": "bench_dynamic", "generated": time.strftime("%Y-%m-%d %H:%M UTC", time.gmtime()),
               "machine": {"cpu": platform.processor() or platform.machine(),
                           "cores": os.cpu_count(), "loadavg_start": list(os.getloadavg())},
               "frames": a.frames, "orbit": a.orbit, "light_turn": a.light_turn,
               "budget": BUDGET, "brdf": "Glossy(exponent=32, specular=0.6, diffuse=0.2, phong)"}
        doc["exactness"] = exactness_check()
        sweep = {int(n) for n in a.sweep_sizes.split(",") if n}
        doc["sizes"] = [run_size(int(n), a.frames, a.orbit, a.light_turn, not a.no_progress,
                                 sweep=int(n) in sweep) for n in a.sizes.split(",")]
        if a.merge and os.path.exists(JSON):
            with open(JSON) as fh:
                old = json.load(fh)
            done = {s_["n"] for s_ in doc["sizes"]}
            doc["sizes"] = sorted(doc["sizes"] + [s_ for s_ in old.get("sizes", [])
                                                  if s_["n"] not in done], key=lambda s_: s_["n"])
        doc["machine"]["loadavg_end"] = list(os.getloadavg())
        doc["checks"] = checks(doc)
        write_json(JSON, doc)
    chart(doc)
    render_doc(doc)
    print(json.dumps(doc["checks"], indent=1))


if __name__ == "__main__":
    main()
