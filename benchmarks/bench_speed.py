"""Smooth bases on the error-versus-time front (issue #10): D6 relighting speed against Haar.

knot-64 (12,417 vertices), glossy BRDF, the ``sky`` map, V = T = L budgets, visibility in Haar,
transport and lighting in D6 (``db3``) on interval faces, at n = 32 and n = 64.  Per n, in one
process, timed the same way (one untimed warm-up frame per relighter and route, then the median
of ``--frames`` frames with the lighting turning 20 degrees per frame):

* Haar for all three factors, Ng et al.'s closed form (route ``"haar"``);
* D6 through the split route (``"split"``: a small dense block for the coarse (V, T) pairs,
  per-vertex pixel tables for the rest; exact), with the lighting truncated to the same
  budget and, as a second configuration, not truncated at all (the split route's frame cost
  does not depend on the lighting budget), and the factored contraction (``"basis"``) at the
  reference budget;
* the pixel-domain sum at n (the ground truth), n/2 and n/4.

Error: relative L2 of the ray-cast image against the ground-truth image (as the demo).  Also:
the Pareto front of error against time per n; exactness of every route with nothing truncated
(a small cube map, a few vertices) against the pixel ground truth; and, for the fastest D6
route and for Haar, a model of the multiply-adds and bytes moved per frame set against this
machine's measured peak (a numpy matrix product and a stream copy, same process).

The machine is shared: by default every kernel runs on one thread (``--threads``), the load
average is recorded, and only ratios measured back to back in this process are claimed.

Writes benchmarks/results/speed.json and docs/figures/speed_front.png.

Usage: python benchmarks/bench_speed.py [--quick] [--threads T] [--frames F]
"""
from __future__ import annotations

import argparse
import os
import sys

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))


def _set_threads(argv):
    ap = argparse.ArgumentParser(add_help=False)
    ap.add_argument("--threads", type=int, default=1)
    args, _ = ap.parse_known_args(argv)
    t = str(max(1, args.threads))
    # before numpy and the OpenMP runtime start
    for var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS",
                "WAVETENSOR_THREADS"):
        os.environ[var] = t
    return int(t)


def main(argv=None):
    argv = sys.argv[1:] if argv is None else argv
    threads = _set_threads(argv)
    import time

    import numpy as np

    from wavetensor.relight._envmap import load_envmap
    from wavetensor.relight._inputs import resolve_brdf, resolve_scene
    from wavetensor.relight._outputs import write_json
    from wavetensor.relight._precompute import (
        Imager,
        evaluate_pixel,
        evaluate_wavelet,
        pareto_front,
        precompute,
        rotate_envmap,
    )
    from wavetensor.relight._relighter import WaveletRelighter
    from wavetensor.relight._run_bench import retruncate

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="small scene, n = 8 and 16")
    ap.add_argument("--threads", type=int, default=1)
    ap.add_argument("--frames", type=int, default=3)
    ap.add_argument("--sizes", default=None, help="face sizes, comma-separated (32,64)")
    args = ap.parse_args(argv)
    os.chdir(ROOT)
    t_start = time.perf_counter()
    size = 16 if args.quick else 64
    sizes = [int(s) for s in (args.sizes or ("8,16" if args.quick else "32,64")).split(",")]
    budgets = [16, 32] if args.quick else [32, 64, 128, 192, 256]
    ref_budget = 32 if args.quick else 128
    frames = args.frames
    scene = resolve_scene("knot", size, "y")
    brdf = resolve_brdf("glossy", 32.0)
    imager = Imager(scene, None)
    doc = {"settings": {"scene": scene.name, "vertices": scene.n_vertices, "sizes": sizes,
                        "map": "sky", "brdf": repr(brdf), "budgets": budgets,
                        "reference_budget": ref_budget, "frames": frames, "threads": threads,
                        "families_d6": ["haar", "db3", "db3"], "boundary_d6": "interval",
                        "time_per_frame": "median of the timed frames after one untimed "
                                          "warm-up frame; the lighting turns 20 degrees per "
                                          "frame; full relight call (transform, truncation, "
                                          "contraction, bilinear forms)",
                        "error_metric": "relative L2 of the ray-cast image (object pixels) "
                                        "against the ground-truth image"},
           "load_average_start": list(os.getloadavg()), "peak": _peak(np),
           "exactness": _exactness(np, WaveletRelighter), "per_n": {}}
    for n in sizes:
        doc["per_n"][str(n)] = _one_size(
            n, scene, brdf, budgets, ref_budget, frames, imager, np, load_envmap, precompute,
            rotate_envmap, evaluate_wavelet, evaluate_pixel, pareto_front, retruncate,
            WaveletRelighter)
    doc["peak_end"] = _peak(np)
    doc["load_average_end"] = list(os.getloadavg())
    doc["claims"] = _claims(doc, sizes, ref_budget)
    doc["work_model"] = _work_model(doc, sizes, ref_budget)
    fig = os.path.join("docs", "figures", "speed_front.png")
    _chart(doc, sizes, fig)
    doc["figure"] = fig
    doc["wall_s"] = time.perf_counter() - t_start
    path = write_json(os.path.join("benchmarks", "results", "speed.json"), doc)
    c = doc["claims"]
    print(f"wrote {path} and {fig} ({doc['wall_s']:.0f} s)")
    for key, val in c.items():
        print(f"  {key}: {val}")
    return 0


# ---------------------------------------------------------------------------------------------
def _peak(np):
    """This machine's attainable peak, measured: a float64 matrix product (multiply-adds per
    second) and a stream copy (bytes read + written per second)."""
    import time
    rng = np.random.default_rng(0)
    a = rng.standard_normal((1024, 1024))
    b = rng.standard_normal((1024, 1024))
    a @ b
    best = min(_timed(time, lambda: a @ b) for _ in range(3))
    src = np.ones(32 * 2 ** 20 // 8 * 8)           # 256 MiB
    dst = np.empty_like(src)
    np.copyto(dst, src)
    bw = min(_timed(time, lambda: np.copyto(dst, src)) for _ in range(3))
    return {"matmul_madds_per_s": 1024 ** 3 / best,
            "stream_copy_bytes_per_s": 2 * src.nbytes / bw,
            "how": "numpy float64 1024^3 product (BLAS, same thread count) and a 256 MiB "
                   "numpy copy (read + write), best of 3"}


def _timed(time, f):
    t = time.perf_counter()
    f()
    return time.perf_counter() - t


def _exactness(np, WaveletRelighter):
    """Every route with nothing truncated against the pixel ground truth (n = 8, 6 vertices,
    random visibility / transport / lighting, 3 channels): max |B - truth| / max |truth|."""
    rng = np.random.default_rng(10)
    n, P = 8, 6
    V = (rng.random((P, 6, n, n)) > 0.4).astype(np.float64)
    T = rng.random((P, 6, n, n))
    L = rng.random((6, n, n, 3))
    truth = np.einsum("pfyx,pfyx,fyxc->pc", V, T, L)
    out = {"n": n, "vertices": P, "tolerance": 1e-10, "routes": {}}

    def err(B):
        return float(np.abs(B - truth).max() / np.abs(truth).max())

    rh = WaveletRelighter(V, T, ("haar", "haar", "haar"))
    out["routes"]["haar"] = err(rh.relight(L, None, method="haar"))
    for bd in ("interval", "periodic"):
        rl = WaveletRelighter(V, T, ("haar", "db3", "db3"), boundary=bd)
        for route in ("basis",) + (("tensor",) if bd == "periodic" else ()):
            out["routes"][f"{route}:{bd}"] = err(rl.relight(L, None, method=route))
        for coarse in (16, 4):                       # 4: fine transport entries tabulated too
            rl.split_coarse = coarse
            for level in (1, 2, 3):
                rl.split_level = level
                out["routes"][f"split(coarse={coarse}, level={level}):{bd}"] = err(
                    rl.relight(L, None, method="split"))
    out["exact_routes_within_tolerance"] = bool(all(v <= 1e-10
                                                    for v in out["routes"].values()))
    return out


def _one_size(n, scene, brdf, budgets, ref_budget, frames, imager, np, load_envmap, precompute,
              rotate_envmap, evaluate_wavelet, evaluate_pixel, pareto_front, retruncate,
              WaveletRelighter):
    import time
    t0 = time.perf_counter()
    L = load_envmap("sky", n)
    bmax = max(budgets)
    pre = precompute(scene, n, brdf, ("haar",), ("haar", "db3:interval"), bmax, bmax,
                     lights={"sky": L}, keep_pixels=(0, 1, 2), progress=False)
    rot = [rotate_envmap(L, 20.0 * f) for f in range(frames)]
    truth = pre.truth["sky"]
    truth_img = imager(truth)
    records = []
    for k in (0, 1, 2):
        V, T = pre.pixels[k]
        rec, _, _ = evaluate_pixel(V, T, k, rot, frames, imager, truth_img, truth)
        rec.update(group="pixel", label="pixel domain", point=f"n={n >> k}", budget=None)
        records.append(rec)
    pre.pixels = {}                                   # free the pixel-domain arrays
    for b in budgets:
        Vb = retruncate(pre.Vc["haar"], b)
        rh = WaveletRelighter.from_coefficients(Vb, retruncate(pre.Tc["haar"], b), (6, n, n),
                                                ("haar", "haar", "haar"), b, b)
        rd = WaveletRelighter.from_coefficients(Vb, retruncate(pre.Tc["db3:interval"], b),
                                                (6, n, n), ("haar", "db3", "db3"), b, b,
                                                boundary="interval")
        jobs = [(rh, "haar", "haar", "Haar (Ng et al. closed form)", b),
                (rd, "split", "d6_split", "D6 interval, split", b),
                (rd, "split", "d6_split_allL", "D6 interval, split, lighting not truncated",
                 None)]
        if b == ref_budget:
            jobs.append((rd, "basis", "d6_basis", "D6 interval, factored contraction", b))
        for rl, route, group, label, lb in jobs:
            rec, _, B = evaluate_wavelet(rl, rot, lb, route, frames, imager, truth_img, truth)
            rec.update(group=group, label=label, point=str(b), budget=b)
            if route == "split":
                t = rd.last_timing
                rec.update(split_level=t["split_level"], coarse=t["coarse"],
                           stored_pixels_per_vertex=t["stored_pixels_per_vertex"],
                           fine_transport_entries=t["fine_transport_entries"],
                           stored_per_vertex=rl.stored_per_vertex
                           + t["stored_pixels_per_vertex"],
                           plan=_plan_counts(rd))
            records.append(rec)
        rd._split = None
    for r in records:
        r.pop("files", None)
    idx = pareto_front([r["time_per_frame_s"] for r in records],
                       [r["relative_l2"] for r in records])
    front = [{"group": records[i]["group"], "point": records[i]["point"],
              "time_per_frame_s": records[i]["time_per_frame_s"],
              "relative_l2": records[i]["relative_l2"]} for i in idx]
    return {"n": n, "records": records, "pareto_front": front,
            "d6_on_front": [f"{f['group']}@{f['point']}" for f in front
                            if f["group"].startswith("d6")],
            "precompute": pre.timing, "wall_s": time.perf_counter() - t0}


def _get(doc, n, group, point):
    for r in doc["per_n"][str(n)]["records"]:
        if r["group"] == group and r["point"] == point:
            return r
    return None


def _claims(doc, sizes, ref_budget):
    out = {}
    b = str(ref_budget)
    for n in sizes:
        h = _get(doc, n, "haar", b)
        pix = _get(doc, n, "pixel", f"n={n}")
        for g in ("d6_split", "d6_split_allL", "d6_basis"):
            d = _get(doc, n, g, b)
            if d and h:
                out[f"n{n}_{g}_over_haar"] = d["time_per_frame_s"] / h["time_per_frame_s"]
            if d and pix:
                out[f"n{n}_{g}_over_pixel"] = d["time_per_frame_s"] / pix["time_per_frame_s"]
        out[f"n{n}_d6_on_front"] = doc["per_n"][str(n)]["d6_on_front"]
    big = max(sizes)
    small = min(sizes)
    best = {str(n): out.get(f"n{n}_d6_split_over_haar", 1e9) for n in sizes}
    out["within_3x_of_haar_at_every_n (split, V = T = L budget)"] = bool(all(
        v <= 3 for v in best.values()))
    out["best_ratio_over_haar"] = best
    out[f"fifth_of_pixel_at_n{big}"] = bool(out.get(f"n{big}_d6_split_over_pixel", 1e9) <= 0.2)
    out["d6_on_front_at_every_n"] = bool(all(doc["per_n"][str(n)]["d6_on_front"]
                                             for n in (small, big)))
    out["exact_with_nothing_truncated"] = doc["exactness"]["exact_routes_within_tolerance"]
    return out


def _plan_counts(rl):
    """What one frame of the split route touches (from its cached plan): pairs, tabulated
    pixels and runs, groups, stream entries, block entries, and the factors' sizes."""
    p = rl._split
    Fy, Fx = p["factors"][0], p["factors"][1]
    return {"split_level": p["l0"], "coarse": p["K"], "pairs": p["costs"][p["l0"]][0],
            "pixels": p["stored_pixels"], "runs": int(p["g_rs"].size),
            "groups": int(p["gv"].shape[0]), "v_entries": int(p["g_vi"].size),
            "t_entries": int(p["g_cj"].size), "block_entries": 6 * p["R"] * p["K2"],
            "x_factors": int(Fx.shape[0]), "y_factors": int(Fy.shape[0]), "n": rl.n}


def _work_model(doc, sizes, ref_budget):
    """Multiply-adds and bytes moved per frame (a count of the kernels' inner loops and of
    the arrays they stream, not a hardware measurement) for the split route and for Haar at
    the reference budget, and the fraction of the measured peak that the measured time
    attains."""
    peak = doc["peak"]
    out = {"note": "split: 4 lanes per (V, T) pair and per tabulated pixel, plus forming the "
                   "block (per face: x-factors x n^2, coarse functions x n x 2^l0, and the "
                   "Haar pyramid, 4 lanes each); bytes streamed from memory: the tables (8 B "
                   "per pixel, 16 B per run), the groups' V and T entries (12 B each) and "
                   "ranges (48 B per group), the block written once and the lighting (32 B "
                   "per entry); the pair lookups in the block hit cache and are counted apart "
                   "(32 B each). haar: one multiply-add per channel and M entry scanned "
                   "(counted by the kernel), bytes 4 (index) + 1 (hit byte) per entry "
                   "scanned + 8 C per M entry.",
           "per_n": {}}
    b = str(ref_budget)
    for n in sizes:
        rows = {}
        P = doc["settings"]["vertices"]
        h = _get(doc, n, "haar", b)
        if h:
            scanned = h["scanned_per_vertex"] * P
            rows["haar"] = _attain(scanned * 3, scanned * (4 + 1) + h["nnz_M"] * 3 * 8, h,
                                   peak)
        d = _get(doc, n, "d6_split", b)
        if d and d.get("plan"):
            c = d["plan"]
            s2 = 1 << c["split_level"]
            K2 = c["coarse"] ** 2
            form = 6 * 4 * (c["x_factors"] * n * n + K2 * n * s2 + K2 * s2 * s2)
            madds = form + 4 * (c["pairs"] + c["pixels"])
            by = (8 * c["pixels"] + 16 * c["runs"] + 12 * (c["v_entries"] + c["t_entries"])
                  + 48 * c["groups"] + 32 * c["block_entries"] + 32 * 6 * n * n)
            rows["d6_split"] = dict(_attain(madds, by, d, peak),
                                    cache_bytes_pair_lookups=32 * c["pairs"], counts=c)
        out["per_n"][str(n)] = rows
    return out


def _attain(madds, by, rec, peak):
    t = rec["time_per_frame_s"]
    return {"multiply_adds": madds, "bytes": by, "time_s": t,
            "madds_per_s": madds / t, "bytes_per_s": by / t,
            "fraction_of_matmul_peak": madds / t / peak["matmul_madds_per_s"],
            "fraction_of_stream_peak": by / t / peak["stream_copy_bytes_per_s"]}


def _chart(doc, sizes, path):
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    style = {"pixel": ("#444444", "s"), "haar": ("#d62728", "o"), "d6_split": ("#1f77b4", "^"),
             "d6_split_allL": ("#17becf", "v"), "d6_basis": ("#e377c2", "*")}
    fig, axes = plt.subplots(1, len(sizes), figsize=(6 * len(sizes), 4.6), squeeze=False)
    for ax, n in zip(axes[0], sizes):
        part = doc["per_n"][str(n)]
        floor = 1e-4
        groups = {}
        for r in part["records"]:
            groups.setdefault(r["group"], []).append(r)
        for g, recs in groups.items():
            recs = sorted(recs, key=lambda r: r["time_per_frame_s"])
            c, mk = style.get(g, ("k", "x"))
            ax.plot([r["time_per_frame_s"] for r in recs],
                    [max(floor, r["relative_l2"]) for r in recs], marker=mk, color=c,
                    label=recs[0]["label"], linestyle="-" if g != "pixel" else ":")
            for r in recs:
                ax.annotate(r["point"], (r["time_per_frame_s"], max(floor, r["relative_l2"])),
                            fontsize=7, xytext=(3, 3), textcoords="offset points")
        fr = part["pareto_front"]
        ax.step([f["time_per_frame_s"] for f in fr],
                [max(floor, f["relative_l2"]) for f in fr], where="post", color="0.6",
                linewidth=4, alpha=0.35, label="Pareto front")
        ax.set_xscale("log")
        ax.set_yscale("log")
        ax.set_xlabel("time per frame (s, median)")
        ax.set_ylabel(f"relative L2 image error (floor {floor:g})")
        ax.set_title(f"n = {n}: D6 on front: {', '.join(part['d6_on_front']) or 'none'}",
                     fontsize=9)
        ax.grid(True, which="both", alpha=0.3)
        ax.legend(fontsize=7)
    fig.suptitle(f"{doc['settings']['scene']} ({doc['settings']['vertices']} vertices), sky, "
                 f"glossy; {doc['settings']['threads']} thread(s); load average "
                 f"{doc['load_average_start'][0]:.1f}", fontsize=9)
    fig.tight_layout()
    os.makedirs(os.path.dirname(path), exist_ok=True)
    fig.savefig(path, dpi=110)
    plt.close(fig)


if __name__ == "__main__":
    sys.exit(main())
