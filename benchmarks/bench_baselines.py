"""The baselines on the same chart as the triple products, on real maps (issue 22).

knot-64 (12,417 vertices), glossy BRDF (Phong s = 32), a fixed view, n = 32 (``--sizes``), the
maps ``sky`` and ``sun`` and the five CC0 HDR maps of ``../shared/data/hdri/`` (read by path
until they ship with the package; their lossy codec leaves tiny negative values: values
>= -1e-4 x the map's peak are clamped to 0 here, anything more negative is an error).  One
process, one thread, rays cast once (``precompute_products``); per map, back to back:

* Haar triple product (Ng et al. 2004, closed form), V = T = L = budget;
* D6 triple product on interval faces through the split route (Haar visibility), V = T = L;
* double product (Ng et al. 2003): V·T per vertex in Haar, D6 periodized and D6 on the
  interval, truncated to the budget, lighting truncated to the budget;
* spherical harmonics (Sloan et al. 2002) at the degree whose (D + 1)^2 is nearest the budget
  (64: D = 7, 128: D = 10 (121) and D = 11 (144), 256: D = 15);
* the SH triple product (real Gaunt coefficients, V and T projected apart: the SH form that a
  changing view needs) at D = 7 and 10 (64 and 121 coefficients per factor);
* the pixel domain at n, n/2, n/4: V and T kept and multiplied every frame (the comparator
  of ``wavetensor bench``), and V·T stored once (block sums; fixed view).

Each time is the median of ``--frames`` frames (the lighting turned 20 degrees per frame) after
one untimed warm-up frame; each error the relative L2 of the ray-cast image against the
ground-truth image (object pixels), the per-vertex error beside it.  Also: the SH degree
against error on the sky map, and each map's dynamic range and brightest source.

Writes benchmarks/results/baselines.json, docs/figures/baselines_front.png and
docs/baselines.md (the tables are generated from the JSON: ``--doc-only`` regenerates the doc
from an existing JSON).

Usage: python benchmarks/bench_baselines.py [--quick] [--frames F] [--sizes 32] [--doc-only]
"""
from __future__ import annotations

import argparse
import glob
import math
import os
import sys

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
HDRI = os.path.join(os.path.dirname(ROOT), "shared", "data", "hdri")
JSON = os.path.join("benchmarks", "results", "baselines.json")
FIG = os.path.join("docs", "figures", "baselines_front.png")
DOC = os.path.join("docs", "baselines.md")
for _var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS", "WAVETENSOR_THREADS"):
    os.environ[_var] = "1"

METHODS = [  # group, label
    ("haar", "Haar triple (Ng 2004)"), ("d6_split", "D6 interval triple (split)"),
    ("double_haar", "double, Haar (Ng 2003)"), ("double_d6", "double, D6 periodized"),
    ("double_d6i", "double, D6 interval"), ("sh", "spherical harmonics (Sloan 2002)"),
    ("sh_triple", "SH triple (Gaunt), V and T apart"),
    ("pixel", "pixel domain, V·T per frame"), ("pixel_stored", "pixel domain, V·T stored")]
LABEL = dict(METHODS)
COEFF_GROUPS = [g for g, _ in METHODS if not g.startswith("pixel")]


def load_real_map(path, n):
    """A lat-long CC0 EXR as a (6, n, n, 3) cube map, codec noise clamped (see docstring)."""
    import numpy as np

    from wavetensor.relight._envmap import check_radiance, read_image, resample_envmap

    img = read_image(path)
    peak = float(img.max())
    low = float(img.min())
    if low < -1e-4 * peak:
        raise ValueError(f"{path}: value {low:.3g} is below -1e-4 x peak ({peak:.3g})")
    clamped = int((img < 0).sum())
    img = np.maximum(img, 0.0)
    check_radiance(img, repr(path))
    return resample_envmap(img, n), {"clamped_values": clamped, "min_before_clamp": low,
                                     "source_shape": list(img.shape)}


def map_stats(L, n):
    """Dynamic range and the brightest source of a cube map (luminance, exact solid angles)."""
    import numpy as np

    from wavetensor.relight._envmap import cube_solid_angles

    w = cube_solid_angles(n).reshape(-1)
    Y = (np.asarray(L).reshape(-1, 3) @ np.array([0.2126, 0.7152, 0.0722]))
    E = Y * w
    order = np.argsort(-Y, kind="stable")
    cum = np.cumsum(E[order]) / E.sum()
    half = int(np.searchsorted(cum, 0.5)) + 1
    bright = Y >= 0.5 * Y.max()
    sa = float(w[bright].sum())
    return {"peak_over_median": float(Y.max() / max(np.median(Y), 1e-300)),
            "peak_over_mean": float(Y.max() / Y.mean()),
            "bright_solid_angle_sr": sa,
            "bright_disc_degrees": math.degrees(math.acos(max(-1.0, 1 - sa / (2 * math.pi)))),
            "bright_energy_share": float(E[bright].sum() / E.sum()),
            "half_energy_solid_angle_sr": float(w[order[:half]].sum()),
            "half_energy_sphere_share": float(w[order[:half]].sum() / (4 * math.pi))}


def main(argv=None):
    argv = sys.argv[1:] if argv is None else argv
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="small scene, n = 8, budgets 16, 32")
    ap.add_argument("--frames", type=int, default=3)
    ap.add_argument("--sizes", default=None, help="face sizes, comma-separated (default 32)")
    ap.add_argument("--doc-only", action="store_true", help="rewrite the doc from the JSON")
    args = ap.parse_args(argv)
    os.chdir(ROOT)
    if args.doc_only:
        import json
        with open(JSON, encoding="utf-8") as fh:
            doc = json.load(fh)
        for per in doc["per_n"].values():
            per["analysis"] = analyse(per["records"], per["maps"], doc["settings"]["budgets"],
                                      per["n"])
        write_doc(doc)
        print(f"wrote {DOC}")
        return 0
    import time

    from wavetensor.relight._inputs import resolve_brdf, resolve_scene
    from wavetensor.relight._outputs import write_json
    from wavetensor.relight._precompute import Imager

    t_start = time.perf_counter()
    size = 16 if args.quick else 64
    sizes = [int(s) for s in (args.sizes or ("8" if args.quick else "32")).split(",")]
    budgets = [16, 32] if args.quick else [64, 128, 256]
    scene = resolve_scene("knot", size, "y")
    brdf = resolve_brdf("glossy", 32.0)
    imager = Imager(scene, None)
    real = sorted(glob.glob(os.path.join(HDRI, "*.exr")))
    doc = {"settings": {"scene": scene.name, "vertices": scene.n_vertices, "sizes": sizes,
                        "brdf": repr(brdf), "budgets": budgets, "frames": args.frames,
                        "threads": 1, "view": "fixed (the scene camera)",
                        "real_maps": [os.path.basename(p)[:-4] for p in real],
                        "real_map_loading": "lat-long EXR by path, values >= -1e-4 x peak "
                                            "clamped to 0 (codec noise), area resampling",
                        "time_per_frame": "median of the timed frames after one untimed "
                                          "warm-up frame; lighting turned 20 degrees per frame",
                        "error_metric": "relative L2 of the ray-cast image (object pixels) "
                                        "against the ground-truth image; vertex_relative_l2 "
                                        "over vertices"},
           "load_average_start": list(os.getloadavg()), "per_n": {}}
    for n in sizes:
        doc["per_n"][str(n)] = one_size(n, scene, brdf, budgets, args.frames, imager, real,
                                        args.quick)
    doc["load_average_end"] = list(os.getloadavg())
    doc["wall_s"] = time.perf_counter() - t_start
    doc["figures"] = {}
    for n in sizes:
        fig = FIG if n == 32 else FIG.replace(".png", f"_{n}.png")
        chart(doc, n, fig)
        doc["figures"][str(n)] = fig
    path = write_json(JSON, doc)
    write_doc(doc)
    print(f"wrote {path}, {', '.join(doc['figures'].values())} and {DOC} "
          f"({doc['wall_s']:.0f} s)")
    return 0


def _timed(fn, rot, frames):
    import statistics
    import time

    fn(rot[-1])                                           # warm-up, not timed
    times, B0 = [], None
    for f in range(frames):
        t0 = time.perf_counter()
        B = fn(rot[f % len(rot)])
        times.append(time.perf_counter() - t0)
        B0 = B if f == 0 else B0
    return B0, statistics.median(times), times


def one_size(n, scene, brdf, budgets, frames, imager, real, quick):
    import time

    import numpy as np

    from wavetensor.relight._envmap import cube_solid_angles, load_envmap
    from wavetensor.relight._pixel import downsample, ground_truth
    from wavetensor.relight._precompute import image_record, rotate_envmap
    from wavetensor.relight._relighter import WaveletRelighter
    from wavetensor.relight._run_bench import retruncate
    from wavetensor.relight.baselines import (
        DoubleRelighter,
        SHRelighter,
        SHTripleRelighter,
        StoredPixelRelighter,
        cube_sh_basis,
        precompute_products,
        sh_count,
        sh_degree_for,
        sh_gram,
    )

    t0 = time.perf_counter()
    lights, loading = {"sky": load_envmap("sky", n), "sun": load_envmap("sun", n)}, {}
    for p in real:
        name = os.path.basename(p)[:-4]
        lights[name], loading[name] = load_real_map(p, n)
    bmax = max(budgets)
    degrees = sorted({sh_degree_for(b) for b in budgets} | ({11} if 128 in budgets else set()))
    Dmax = max(degrees + ([15] if not quick else [6]))
    pre = precompute_products(scene, n, brdf, lights, v_families=("haar",),
                              t_families=("haar", "db3:interval"),
                              double_bases=("haar", "db3", "db3:interval"), budget=bmax,
                              sh_degree=Dmax, pixel_steps=(0, 1, 2), factor_steps=(0, 1, 2))
    t_pre = time.perf_counter() - t0
    configs = []                                          # (group, point, budget, stored, fn)
    for b in budgets:
        Vb = retruncate(pre.Vc["haar"], b)
        rh = WaveletRelighter.from_coefficients(Vb, retruncate(pre.Tc["haar"], b), (6, n, n),
                                                ("haar",) * 3, b, b)
        rd = WaveletRelighter.from_coefficients(Vb, retruncate(pre.Tc["db3:interval"], b),
                                                (6, n, n), ("haar", "db3", "db3"), b, b,
                                                boundary="interval")
        configs.append(("haar", str(b), b, rh.stored_per_vertex,
                        lambda L, r=rh, b=b: r.relight(L, b, method="haar")))
        configs.append(("d6_split", str(b), b, None,
                        lambda L, r=rd, b=b: r.relight(L, b, method="split")))
        configs[-1] = configs[-1] + (rd,)
        for g, basis in (("double_haar", "haar"), ("double_d6", "db3"),
                         ("double_d6i", "db3:interval")):
            dr = DoubleRelighter.from_coefficients(retruncate(pre.VTc[basis], b), n, basis, b)
            configs.append((g, str(b), b, dr.stored_per_vertex,
                            lambda L, r=dr, b=b: r.relight(L, b)))
    for D in degrees:
        sh = SHRelighter(pre.sh_transport[:, :sh_count(D)], n, D)
        configs.append(("sh", f"D={D} ({sh_count(D)})", sh_count(D), float(sh_count(D)),
                        lambda L, r=sh: r.relight(L)))
    V0, T0 = pre.pixel_factors[0]
    for D in [d for d in (7, 10) if d <= Dmax]:
        st = SHTripleRelighter(V0, T0, D)
        configs.append(("sh_triple", f"D={D} ({sh_count(D)})", sh_count(D), st.stored_per_vertex,
                        lambda L, r=st: r.relight(L)))
    for k in (0, 1, 2):
        sp_ = StoredPixelRelighter(pre.pixel_products[k], k, downsampled=True)
        V, T = pre.pixel_factors[k]
        configs.append(("pixel", f"n={n >> k}", None, 2.0 * 6 * (n >> k) ** 2,
                        lambda L, V=V, T=T, k=k: ground_truth(
                            V, T, L if k == 0 else downsample(L, k, "density",
                                                              channels_last=True))))
        configs.append(("pixel_stored", f"n={n >> k}", None, sp_.stored_per_vertex,
                        lambda L, r=sp_: r.relight(L)))
    records, stats = [], {}
    for name, L in lights.items():
        stats[name] = dict(map_stats(L, n), **loading.get(name, {}))
        rot = [rotate_envmap(L, 20.0 * f) for f in range(frames)]
        truth = pre.truth[name]
        truth_img = imager(truth)
        for cfg in configs:
            group, point, budget, stored, fn = cfg[:5]
            B, med, times = _timed(fn, rot, frames)
            rec = image_record(imager(B), truth_img, imager.mask, B, truth)
            if group == "d6_split":
                t = cfg[5].last_timing
                stored = cfg[5].stored_per_vertex + t["stored_pixels_per_vertex"]
            rec.update(map=name, group=group, label=LABEL[group], point=point, budget=budget,
                       time_per_frame_s=med, times_s=times, stored_per_vertex=float(stored))
            records.append(rec)
    # SH degree against error on the sky map (the table of issue 22), all from one projection
    sky = lights["sky"]
    w = np.sqrt(cube_solid_angles(n)).reshape(-1, 1)
    conv = []
    for D in [d for d in (1, 2, 3, 4, 6, 8, 10, 12, 15) if d <= Dmax]:
        sh = SHRelighter(pre.sh_transport[:, :sh_count(D)], n, D)
        B = sh.relight(sky)
        PL = cube_sh_basis(n, D) @ sh.lighting_coefficients(sky)
        lerr = float(np.linalg.norm(w * (PL - sky.reshape(-1, 3)))
                     / np.linalg.norm(w * sky.reshape(-1, 3)))
        r = image_record(imager(B), imager(pre.truth["sky"]), imager.mask, B, pre.truth["sky"])
        conv.append({"degree": D, "coefficients": sh_count(D), "relative_l2": r["relative_l2"],
                     "vertex_relative_l2": r["vertex_relative_l2"],
                     "lighting_projection_relative_l2": lerr,
                     "gram_defect": float(np.abs(sh_gram(n, D) - np.eye(sh_count(D))).max())})
    return {"n": n, "records": records, "maps": stats, "sh_convergence_sky": conv,
            "precompute_s": t_pre, "precompute_timing": pre.timing,
            "analysis": analyse(records, stats, budgets, n),
            "wall_s": time.perf_counter() - t0}


def _get(records, mp, group, point):
    for r in records:
        if r["map"] == mp and r["group"] == group and r["point"] == point:
            return r
    return None


def analyse(records, stats, budgets, n):
    """Winners per map and budget, Pareto fronts, the sun claim, stored-vs-per-frame pixel."""
    from wavetensor.relight._precompute import pareto_front
    from wavetensor.relight.baselines import sh_count, sh_degree_for

    out = {"winners": {}, "fronts": {}, "pixel_stored_speedup": {}}
    for mp in stats:
        recs = [r for r in records if r["map"] == mp]
        win = {}
        for b in budgets:
            D = sh_degree_for(b)
            cands = [r for r in recs if r["point"] == str(b)] + \
                [r for r in recs if r["group"] in ("sh", "sh_triple")
                 and r["budget"] == sh_count(D)]
            best = min(cands, key=lambda r: r["relative_l2"])
            win[str(b)] = {"group": best["group"], "point": best["point"],
                           "relative_l2": best["relative_l2"],
                           "time_per_frame_s": best["time_per_frame_s"]}
        out["winners"][mp] = win
        idx = pareto_front([r["time_per_frame_s"] for r in recs],
                           [r["relative_l2"] for r in recs])
        out["fronts"][mp] = [f"{recs[i]['group']}@{recs[i]['point']}" for i in idx]
        out["pixel_stored_speedup"][mp] = {
            f"n={n >> k}": (_get(records, mp, "pixel", f"n={n >> k}")["time_per_frame_s"]
                            / _get(records, mp, "pixel_stored", f"n={n >> k}")
                            ["time_per_frame_s"]) for k in (0, 1, 2)}
    out["claim_per_map"] = {}
    for mp in stats:
        row = {}
        for b in budgets:
            pairs = {"triple": ("haar", "d6_split"), "double": ("double_haar", "double_d6i")}
            row[str(b)] = {}
            for kind, (gh, gd) in pairs.items():
                h, d = _get(records, mp, gh, str(b)), _get(records, mp, gd, str(b))
                row[str(b)][kind] = {"haar": h["relative_l2"], "d6_interval": d["relative_l2"],
                                     "d6_wins": bool(d["relative_l2"] < h["relative_l2"])}
            D = sh_degree_for(b)
            shr = next(r for r in records if r["map"] == mp and r["group"] == "sh"
                       and r["budget"] == sh_count(D))
            best_w = min((r for r in records if r["map"] == mp and r["point"] == str(b)),
                         key=lambda r: r["relative_l2"])
            row[str(b)]["sh"] = {"error": shr["relative_l2"], "best_wavelet": best_w["group"],
                                 "best_wavelet_error": best_w["relative_l2"],
                                 "sh_wins": bool(shr["relative_l2"] < best_w["relative_l2"])}
        out["claim_per_map"][mp] = row
    # equal numbers stored per vertex: the double product keeps V·T alone, the triple V and T
    out["equal_storage"] = {}
    for mp in stats:
        row = {}
        for b in budgets:
            if 2 * b in budgets:
                h, d = _get(records, mp, "haar", str(b)), _get(records, mp, "double_haar",
                                                               str(2 * b))
                row[f"haar_triple_{b}_vs_double_haar_{2 * b}"] = {
                    "triple": [h["relative_l2"], h["time_per_frame_s"], h["stored_per_vertex"]],
                    "double": [d["relative_l2"], d["time_per_frame_s"], d["stored_per_vertex"]]}
        for b, D in ((64, 7), (128, 10)):
            h = _get(records, mp, "haar", str(b))
            t = _get(records, mp, "sh_triple", f"D={D} ({sh_count(D)})")
            if h and t:
                row[f"haar_triple_{b}_vs_sh_triple_D{D}"] = {
                    "haar": [h["relative_l2"], h["time_per_frame_s"], h["stored_per_vertex"]],
                    "sh_triple": [t["relative_l2"], t["time_per_frame_s"],
                                  t["stored_per_vertex"]]}
        out["equal_storage"][mp] = row
    quarter = f"n={n >> 2}"
    if 128 in budgets:
        out["pixel_quarter_vs_d6_128"] = {}
        for mp in stats:
            p, d = _get(records, mp, "pixel_stored", quarter), _get(records, mp, "d6_split", "128")
            pf = _get(records, mp, "pixel", quarter)
            out["pixel_quarter_vs_d6_128"][mp] = {
                "pixel_stored": {"relative_l2": p["relative_l2"],
                                 "time_per_frame_s": p["time_per_frame_s"],
                                 "bytes_per_vertex": 8 * p["stored_per_vertex"]},
                "pixel_per_frame": {"relative_l2": pf["relative_l2"],
                                    "time_per_frame_s": pf["time_per_frame_s"],
                                    "bytes_per_vertex": 6 * (n >> 2) ** 2 * 9},
                "d6_split_128": {"relative_l2": d["relative_l2"],
                                 "time_per_frame_s": d["time_per_frame_s"],
                                 "bytes_per_vertex": 12 * 256 + 8 * (d["stored_per_vertex"]
                                                                     - 256)},
                "stored_beats_d6_on_time_error_memory": bool(
                    p["time_per_frame_s"] < d["time_per_frame_s"]
                    and p["relative_l2"] < d["relative_l2"]
                    and 8 * p["stored_per_vertex"] < 12 * 256 + 8 * (d["stored_per_vertex"] - 256))}
    if 128 in budgets and "sun" in stats:
        h = _get(records, "sun", "haar", "128")
        sh = [r for r in records if r["map"] == "sun" and r["group"] == "sh"]
        near = min(sh, key=lambda r: (abs(r["budget"] - 128), r["budget"]))
        out["sun_haar128_vs_sh"] = {
            "haar_128": h["relative_l2"], "sh_nearest": near["point"],
            "sh_nearest_error": near["relative_l2"],
            "sh_all": {r["point"]: r["relative_l2"] for r in sh},
            "haar_beats_sh_nearest": bool(h["relative_l2"] < near["relative_l2"]),
            "ratio_sh_over_haar": near["relative_l2"] / h["relative_l2"]}
    return out


def chart(doc, n, path):
    from wavetensor.relight._precompute import speed_accuracy_chart

    recs = [dict(r, label=LABEL[r["group"]]) for r in doc["per_n"][str(n)]["records"]]
    for r in recs:
        if r["group"] in ("sh", "sh_triple"):
            r["point"] = r["point"].split(" ")[0]
    speed_accuracy_chart(recs, path, title=f"knot-64, n = {n}, fixed view: triple products, "
                                           f"double product, SH, pixel domain")


def _ms(t):
    return f"{t * 1e3:.1f}" if t < 1 else f"{t:.2f} s"


def summary(doc):
    """The findings, one line each, from the analysis of every face size."""
    import statistics

    out = []
    for nkey, per in doc["per_n"].items():
        a = per["analysis"]
        sun = a.get("sun_haar128_vs_sh")
        if sun:
            out.append(f"n = {nkey}, sun: Haar (triple) at 128 lighting coefficients errs "
                       f"{sun['haar_128']:.4f}, SH at the nearest count ({sun['sh_nearest']}) "
                       f"{sun['sh_nearest_error']:.4f}: Haar wins by "
                       f"{sun['ratio_sh_over_haar']:.1f}×.")
        sh_maps = [mp for mp, w in a["winners"].items()
                   if all(x["group"] == "sh" for x in w.values())]
        haar_maps = [mp for mp, w in a["winners"].items()
                     if all(x["group"] in ("haar", "double_haar") for x in w.values())]
        mixed = [mp for mp in a["winners"] if mp not in sh_maps + haar_maps]
        bud = ", ".join(str(b) for b in doc["settings"]["budgets"])
        out.append(f"n = {nkey}, lowest error at every budget ({bud}): SH on "
                   f"{', '.join(sh_maps) or 'none'}; a Haar method (triple or double) on "
                   f"{', '.join(haar_maps) or 'none'}; changing with the budget on "
                   f"{', '.join(mixed) or 'none'} (table \"Who wins\").")
        d6 = [f"{mp} {b} ({', '.join(k for k in ('triple', 'double') if c[k]['d6_wins'])})"
              for mp, row in a["claim_per_map"].items() for b, c in row.items()
              if c["triple"]["d6_wins"] or c["double"]["d6_wins"]]
        total = sum(len(row) for row in a["claim_per_map"].values())
        out.append(f"n = {nkey}, the paper's claim (D6 beats Haar at equal budgets on smooth "
                   f"lighting) holds at {len(d6)} of {total} (map, budget) points: "
                   f"{'; '.join(d6) or 'none'}; elsewhere Haar is better, and where the map "
                   f"is smooth SH, the smoothest basis, beats both.")
        pq = a.get("pixel_quarter_vs_d6_128", {})
        wins = [mp for mp, c in pq.items() if c["stored_beats_d6_on_time_error_memory"]]
        if pq:
            each = {k: sum(c["pixel_stored"][f] < c["d6_split_128"][f] for c in pq.values())
                    for k, f in (("time", "time_per_frame_s"), ("error", "relative_l2"),
                                 ("memory", "bytes_per_vertex"))}
            out.append(f"n = {nkey}: the pixel domain at n/4 = {int(nkey) >> 2} with V·T "
                       f"stored beats D6 (split) at 128 on time, error and memory together on "
                       f"{len(wins)} of {len(pq)} maps ({', '.join(wins) or 'none'}); on time "
                       f"alone on {each['time']}, on error on {each['error']}, on memory on "
                       f"{each['memory']} (its {6 * (int(nkey) >> 2) ** 2:,} numbers per vertex "
                       f"against D6's 256 coefficients and split tables).")
        sp0 = [row[f"n={nkey}"] for row in a["pixel_stored_speedup"].values()]
        sp1 = [v for row in a["pixel_stored_speedup"].values() for k, v in row.items()
               if k != f"n={nkey}"]
        out.append(f"n = {nkey}: storing V·T once makes the pixel-domain frame at n/2 and n/4 "
                   f"{min(sp1):.2f}–{max(sp1):.2f}× faster than multiplying V and T every frame "
                   f"(median {statistics.median(sp1):.2f}×; there both factors are float64, so "
                   f"the product halves the bytes read) and at n itself "
                   f"{min(sp0):.2f}–{max(sp0):.2f}× (median {statistics.median(sp0):.2f}×; "
                   f"there V is one byte, so the bytes read are about equal, 8 per texel "
                   f"against 9, and what is saved is the per-frame product and its "
                   f"temporaries).")
    out.append("With nothing truncated the double product equals the pixel truth to 1e-10 "
               "for Haar, D6 periodized and D6 on the interval, and SH reproduces a "
               "band-limited lighting exactly (`tests/test_baselines.py`); SH converges to "
               "the truth as D grows (the sky table below).")
    out.append("All of this is at a fixed view. The double product and SH bake the BRDF for "
               "the view; a changing view or material needs V and T apart: the triple "
               "products, or the SH triple product (Gaunt coefficients), both in the tables.")
    return out


def write_doc(doc):
    lines = []
    add = lines.append
    s = doc["settings"]
    add("# Baselines: double product and spherical harmonics beside the triple products")
    add("")
    add("Generated by `benchmarks/bench_baselines.py` from `benchmarks/results/baselines.json` "
        "(issue 22). The two classics a graphics user would pick instead of a triple product, "
        "on the same scene and maps, all at a **fixed view**:")
    add("")
    add("* **double product** (Ng, Ramamoorthi, Hanrahan 2003; `wavetensor relight --method "
        "double`, `wavetensor.relight.baselines.DoubleRelighter`): the product V_p·T_p of each "
        "vertex in one orthonormal basis (the lighting's: Haar, D6 periodized or D6 on the "
        "interval), truncated per vertex to `--t-budget`; a frame is B_p = Σ_k (V T)_pk L_k "
        "with the lighting truncated to `--l-budget`. `--v-budget` does not apply (the JSON "
        "says so). With nothing truncated it is the pixel truth to round-off (tested to "
        "1e-10). It bakes the BRDF for the view, so it is fixed-view only;")
    add("* **spherical harmonics** (Sloan, Kautz, Snyder 2002; `--method sh --sh-degree D`, "
        "`wavetensor.relight.baselines.SHRelighter`): real harmonics of degree ≤ D, "
        "(D + 1)² coefficients, projected from the cube map with its exact per-texel solid "
        "angles (the lighting by dω-weighted least squares, so a band-limited lighting is "
        "reproduced exactly; tested);")
    add("* **pixel domain at its strongest**: for a fixed view V·T is one function per vertex, "
        "stored once (block sums at n/2 and n/4, so only the lighting is averaged), against "
        "the comparator of `wavetensor bench` that keeps V and T and multiplies them every "
        "frame.")
    add("")
    add("The model search (`wavetensor relight --target-error`) considers these too, as the "
        "kinds `double` (Haar, D6 periodized, D6 interval), `sh` (the least degree that meets "
        "the target) and `pixel_stored` (n, n/2, n/4), measured exactly on its vertex sample "
        "and verified on the whole scene like its other candidates "
        "([adaptive.md](adaptive.md) was generated before they existed).")
    add("")
    la0, la1 = doc["load_average_start"], doc["load_average_end"]
    add(f"Scene {s['scene']} ({s['vertices']:,} vertices), {s['brdf']}, one thread, "
        f"{s['frames']} timed frames per point ({s['time_per_frame']}). Error: "
        f"{s['error_metric']}. Load average {la0[0]:.1f} at the start and {la1[0]:.1f} at the "
        f"end (2 shared cores): times are comparable within this run only. Real maps: "
        f"{', '.join(s['real_maps'])} ({s['real_map_loading']}).")
    add("")
    add("## Summary")
    add("")
    for line in summary(doc):
        add(f"* {line}")
    add("")
    for nkey, per in doc["per_n"].items():
        n = int(nkey)
        recs = per["records"]
        budgets = s["budgets"]
        add(f"## n = {n}")
        add("")
        fig = doc.get("figures", {}).get(nkey, FIG)
        add(f"![baselines front, n = {n}](figures/{os.path.basename(fig)})")
        add("")
        add("### The maps")
        add("")
        add("| map | peak / median | peak / mean | ≥ ½ peak: solid angle (sr) | as a disc | "
            "its energy share | half the energy within (of the sphere) |")
        add("|---|---|---|---|---|---|---|")
        for mp, st in per["maps"].items():
            add(f"| {mp} | {st['peak_over_median']:.3g} | {st['peak_over_mean']:.3g} | "
                f"{st['bright_solid_angle_sr']:.3g} | {st['bright_disc_degrees']:.2g}° | "
                f"{st['bright_energy_share']:.1%} | {st['half_energy_sphere_share']:.2%} |")
        add("")
        add("### Error and time per frame")
        add("")
        add("Each cell: relative L2 image error, ms per frame. SH at the degree whose "
            "(D + 1)² is nearest the budget (64: D = 7; 128: D = 10, 121 coefficients; 256: "
            "D = 15). Pixel domain at n, n/2, n/4 in the three budget columns.")
        add("")
        for mp in per["maps"]:
            add(f"**{mp}**")
            add("")
            add("| method | " + " | ".join(str(b) for b in budgets) + " |")
            add("|---|" + "---|" * len(budgets))
            for g, label in METHODS:
                cells = []
                for i, b in enumerate(budgets):
                    if g in ("sh", "sh_triple"):
                        from wavetensor.relight.baselines import sh_count, sh_degree_for
                        r = next((x for x in recs if x["map"] == mp and x["group"] == g
                                  and x["budget"] == sh_count(sh_degree_for(b))), None)
                    elif g.startswith("pixel"):
                        r = _get(recs, mp, g, f"n={n >> i}") if i < 3 else None
                    else:
                        r = _get(recs, mp, g, str(b))
                    cells.append("" if r is None else
                                 f"{r['relative_l2']:.4f}, {_ms(r['time_per_frame_s'])}"
                                 + (f" ({r['point']})" if g.startswith("pixel") else ""))
                add(f"| {label} | " + " | ".join(cells) + " |")
            add("")
        a = per["analysis"]
        add("### Who wins")
        add("")
        add("Lowest error at each budget among the coefficient methods (triple, double, SH), "
            "and the Pareto front of error against time per frame over every point "
            "(pixel domain included):")
        add("")
        add("| map | " + " | ".join(f"best at {b}" for b in budgets) + " | front (fastest "
            "first) |")
        add("|---|" + "---|" * (len(budgets) + 1))
        for mp, win in a["winners"].items():
            cells = [f"{LABEL[w['group']]} {w['relative_l2']:.4f}" for w in win.values()]
            add(f"| {mp} | " + " | ".join(cells) + " | " + ", ".join(a["fronts"][mp]) + " |")
        add("")
        add("Why, per map (the winner at each budget beside the map's dynamic range and "
            "brightest source; \"half the energy within\" is the share of the sphere whose "
            "brightest texels hold half the map's energy):")
        add("")
        sh_all, haar_all = [], []
        for mp, win in a["winners"].items():
            st = per["maps"][mp]
            groups = [w["group"] for w in win.values()]
            if all(g == "sh" for g in groups):
                sh_all.append(mp)
            if all(g in ("haar", "double_haar") for g in groups):
                haar_all.append(mp)
            add(f"* **{mp}**: half the energy within {st['half_energy_sphere_share']:.2%} of "
                f"the sphere, peak/mean {st['peak_over_mean']:.3g}, brightest source "
                f"≈ {st['bright_disc_degrees']:.2g}° holding {st['bright_energy_share']:.1%} of "
                f"the energy → " + ", ".join(f"{b}: {LABEL[w['group']]}"
                                             for b, w in win.items()) + ".")
        add("")
        if sh_all and haar_all:
            lo = min(per["maps"][m]["half_energy_sphere_share"] for m in sh_all)
            hi = max(per["maps"][m]["half_energy_sphere_share"] for m in haar_all)
            add(f"Measured rule on these seven maps: SH wins at every budget where half the "
                f"energy is spread over ≥ {lo:.1%} of the sphere ({', '.join(sh_all)}); a Haar "
                f"method wins at every budget where it is concentrated in ≤ {hi:.2%} "
                f"({', '.join(haar_all)}); the maps between change winner with the budget.")
            add("")
        add("**The paper's claim, restated per map** (smooth bases for smooth factors: D6 on "
            "the interval against Haar at equal budgets, as a triple product (V Haar, T and L "
            "D6) and as a double product (V·T and L in D6); and whether SH, the smoothest "
            "basis, beats every wavelet method at the nearest count):")
        add("")
        add("| map | budget | triple: Haar / D6 | double: Haar / D6 | D6 wins (triple, double) "
            "| SH / best wavelet | SH wins |")
        add("|---|---|---|---|---|---|---|")
        for mp, row in a["claim_per_map"].items():
            for b, c in row.items():
                t, d, h = c["triple"], c["double"], c["sh"]
                add(f"| {mp} | {b} | {t['haar']:.4f} / {t['d6_interval']:.4f} | "
                    f"{d['haar']:.4f} / {d['d6_interval']:.4f} | {t['d6_wins']}, "
                    f"{d['d6_wins']} | {h['error']:.4f} / {h['best_wavelet_error']:.4f} "
                    f"({LABEL[h['best_wavelet']]}) | {h['sh_wins']} |")
        add("")
        pq = a.get("pixel_quarter_vs_d6_128")
        if pq:
            add(f"**The pixel domain at n/4 = {n >> 2} against D6 (split) at 128** (error, ms "
                f"per frame, bytes per vertex: the stored product is 8 B per number; D6 keeps "
                f"256 coefficients at 12 B and its split tables at 8 B per pixel):")
            add("")
            add("| map | pixel, V·T stored | pixel, V·T per frame | D6 split, 128 | stored beats "
                "D6 on all three |")
            add("|---|---|---|---|---|")
            for mp, c in pq.items():
                cells = [f"{c[k]['relative_l2']:.4f}, {_ms(c[k]['time_per_frame_s'])}, "
                         f"{c[k]['bytes_per_vertex']:,.0f} B" for k in
                         ("pixel_stored", "pixel_per_frame", "d6_split_128")]
                add(f"| {mp} | " + " | ".join(cells) +
                    f" | {c['stored_beats_d6_on_time_error_memory']} |")
            add("")
        eq = a.get("equal_storage", {})
        if eq:
            add("**At equal numbers stored per vertex** (error, ms per frame, numbers per "
                "vertex). The double product stores V·T alone, the triple products V and T "
                "apart; the SH triple product is the SH form that a changing view needs, "
                "compared with the Haar triple product:")
            add("")
            keys = list(next(iter(eq.values())).keys())
            add("| map | " + " | ".join(k.replace("_", " ") for k in keys) + " |")
            add("|---|" + "---|" * len(keys))
            for mp, row in eq.items():
                cells = []
                for k in keys:
                    a1, a2 = row[k].values()
                    cells.append(f"{a1[0]:.4f}, {_ms(a1[1])}, {a1[2]:.0f} against "
                                 f"{a2[0]:.4f}, {_ms(a2[1])}, {a2[2]:.0f}")
                add(f"| {mp} | " + " | ".join(cells) + " |")
            add("")
        sun = a.get("sun_haar128_vs_sh")
        if sun:
            add(f"**Sun, Haar at 128 against SH at the nearest count**: Haar triple "
                f"{sun['haar_128']:.4f} against SH {sun['sh_nearest']} "
                f"{sun['sh_nearest_error']:.4f} ({sun['ratio_sh_over_haar']:.1f}× the error; "
                f"all SH degrees measured on the sun: "
                + ", ".join(f"{k} {v:.4f}" for k, v in sun["sh_all"].items())
                + f"). Haar beats SH: **{sun['haar_beats_sh_nearest']}**.")
            add("")
        add("**Pixel domain, V·T stored once against multiplied per frame** (time ratio, "
            "per-frame / stored):")
        add("")
        add("| map | " + " | ".join(f"n={n >> k}" for k in (0, 1, 2)) + " |")
        add("|---|---|---|---|")
        for mp, sp_ in a["pixel_stored_speedup"].items():
            add(f"| {mp} | " + " | ".join(f"{v:.2f}×" for v in sp_.values()) + " |")
        add("")
        add("### SH degree against error on the sky map")
        add("")
        add("Relit image and vertex error against the pixel truth, the error of the "
            "lighting's own projection (dω-weighted), and the cube quadrature's "
            "orthonormality defect max|G − I|:")
        add("")
        add("| D | coefficients | image rel. L2 | vertex rel. L2 | lighting projection | "
            "max abs(G − I) |")
        add("|---|---|---|---|---|---|")
        for c in per["sh_convergence_sky"]:
            add(f"| {c['degree']} | {c['coefficients']} | {c['relative_l2']:.4f} | "
                f"{c['vertex_relative_l2']:.4f} | {c['lighting_projection_relative_l2']:.4f} "
                f"| {c['gram_defect']:.1e} |")
        add("")
    notes = doc.get("notes_md")
    if notes:
        lines.extend(notes)
    add("## The SH library")
    add("")
    try:
        import json
        with open(os.path.join("benchmarks", "results", "sh_library.json"),
                  encoding="utf-8") as fh:
            lib = json.load(fh)
        add(f"Measured by `benchmarks/bench_sh_library.py` (degree {lib['degree']}, "
            f"{lib['functions']} functions at the cube-map pixel centres, one thread):")
        add("")
        add("| library | version | max error against mpmath (40 digits) | Y at n = 32 (s) "
            "| Y at n = 64 (s) |")
        add("|---|---|---|---|---|")
        for k, v in lib["libraries"].items():
            if v.get("available"):
                add(f"| {k} | {v['version']} | {v['max_error_vs_mpmath']:.1e} | "
                    f"{v['basis_matrix_s_n32']:.3f} | {v['basis_matrix_s_n64']:.3f} |")
        add("")
        add(f"Chosen: **{lib['choice']['backend']}** — {lib['choice']['why']}. Projecting "
            f"1,024 vertices' V·T at n = 32 took "
            f"{lib['projection_s_per_1024_vertices_n32']:.3f} s, the lighting "
            f"{lib['lighting_projection_s_n32'] * 1e3:.1f} ms.")
    except OSError:
        add("(run `benchmarks/bench_sh_library.py`)")
    add("")
    with open(DOC, "w", encoding="utf-8") as fh:
        fh.write("\n".join(lines))


if __name__ == "__main__":
    sys.exit(main())
