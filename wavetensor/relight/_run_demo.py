"""``wavetensor demo``: the paper's relighting comparison (Figures 8-10) on built-in defaults.

A self-shadowing scene (torus knot over a ground plane, 12,417 vertices), the smooth ``sky`` and
the sharp ``sun`` maps on 6 x 32 x 32 cube maps, glossy BRDF.  For each map and each lighting
budget (16, 64, 128): the ground truth, Haar for all three factors evaluated by Ng et al.'s
closed form, D6 (db3) lighting and transport with Haar visibility on periodized faces through
the binding tensor, and the same on boundary-adapted (interval) faces through the factored
contraction; and Haar / Coif5 / Sym5 lighting with the rest fixed, both ways (Figure 10).
Writes the figures, ``metrics.json`` (per map, method and budget: relative L2, PSNR, SSIM,
time per frame), the speed-versus-accuracy chart, and every panel as EXR and PNG, and tests the
paper's claim that D6 lighting beats Haar on the smooth map at 64 and 128 coefficients (with
D6 on the interval; the periodized result is reported beside it).
"""
from __future__ import annotations

import os
import sys
import time

from wavetensor.relight._defaults import FRAME_ROTATION_DEG, VERTEX_CHUNK
from wavetensor.relight._inputs import check_frames, check_out, resolve_brdf, resolve_scene
from wavetensor.relight._outputs import staged_folder, write_json, write_view
from wavetensor.relight._reference import reference_error

__all__ = ["demo"]

MIXED = ("haar", "coif5", "sym5")
LABELS = {"haar": "Haar", "db3": "D6", "db3:interval": "D6 interval", "coif5": "Coif5",
          "sym5": "Sym5"}
#: Bases of the lighting-only comparison and of the precomputed transport.
LO_BASES = ("haar", "db3", "db3:interval")
CLAIM_BUDGETS = (64, 128)
RANKINGS = ("magnitude", "transport_weighted")


CHUNK = VERTEX_CHUNK


def demo(scene="knot", *, n=32, budgets=(16, 64, 128), v_budget=128, t_budget=128,
         mixed_budget=64, frames=3, brdf="glossy", exponent=32.0, size=64, up="y",
         image_size=None, out="wavetensor-demo", progress=True, orbit=30.0, orbit_frames=12):
    """The paper's relighting comparison (Figures 8-10); returns the ``metrics.json`` document.

    Parameters
    ----------
    scene : Scene or str
        The scene (default the built-in 12,417-vertex torus knot, resolution ``size``).
    n : int
        Cube-map face side (at least 8: the reduced-resolution comparators use n/4).
    budgets : sequence of int
        Lighting budgets, the columns of the figures.
    v_budget, t_budget : int
        Visibility and transport coefficients kept per vertex.
    mixed_budget : int
        Lighting budget of the mixed-bases figure.
    frames : int
        Frames timed per configuration (the lighting turns 20 degrees per frame; medians),
        1 to 1000 (``MAX_FRAMES``).
    brdf : str or BRDF
        ``lambert``, ``glossy`` or ``blinn`` (lobe ``exponent``), or a BRDF object.
    exponent : float
        Glossy lobe exponent.
    size : int
        Resolution of the built-in ``knot`` scene.
    up : {"y", "z", "x"}
        Up axis of a mesh file.
    image_size : tuple of int, optional
        Size of the rendered views (default 480x360).
    out : str
        Output folder: figures, ``metrics.json``, the chart and every panel as EXR and PNG.
    progress : bool
        Progress bars on stderr.
    orbit : float
        The orbit sequence: degrees the camera turns per frame (the sky map turns 15
        degrees per frame too), D6 on interval faces through the view-dependent BRDF table
        (docs/dynamic.md); frames in ``orbit/`` and ``orbit_contact_sheet.png``.  0 skips it
        (also skipped for a BRDF without a table: Blinn).
    orbit_frames : int
        Frames of the orbit sequence.

    Returns
    -------
    dict
        Settings, timing, per-map and per-method metrics, the claim's test, the speed table
        and the Pareto fronts; ``summary["metrics"]`` is the path of ``metrics.json``.
    """
    from wavetensor.relight._envmap import sky_envmap, sun_envmap
    from wavetensor.relight._precompute import (
        Imager,
        crop_box,
        evaluate_pixel,
        evaluate_wavelet,
        image_record,
        lighting_diagnosis,
        lighting_pixels,
        precompute,
        rotate_envmap,
        speed_accuracy_chart,
        transport_importance,
    )
    from wavetensor.relight._relighter import WaveletRelighter
    from wavetensor.relight._render import comparison_figure

    t_start = time.perf_counter()
    if None in budgets:
        raise ValueError("budgets: give numbers (the figure columns), not 'all'")
    budgets = sorted(set(budgets))
    if n < 8:
        raise ValueError(f"n {n}: the demo needs n >= 8 (the reduced-resolution "
                           f"comparators use n/4)")
    frames = check_frames(frames)
    check_out(out)
    N = 6 * n * n
    for name, b in (("v_budget", v_budget), ("t_budget", t_budget),
                    ("mixed_budget", mixed_budget)):
        if b > N:
            raise ValueError(f"{name} {b} exceeds the {N} coefficients of a 6x{n}x{n} "
                               f"cube map")
    if max(budgets) > N:
        raise ValueError(f"budgets {max(budgets)} exceeds the {N} coefficients of a "
                           f"6x{n}x{n} cube map")
    scene = resolve_scene(scene, size, up)
    brdf = resolve_brdf(brdf, exponent)
    final = out
    with staged_folder(final) as out:
        img_dir = os.path.join(out, "images")
        os.makedirs(img_dir, exist_ok=True)

        maps = {"sky": sky_envmap(n), "sun": sun_envmap(n)}
        rotations = {k: [rotate_envmap(L, FRAME_ROTATION_DEG * f) for f in range(frames)]
                     for k, L in maps.items()}
        # lighting-only truncations (V, T exact), ranked by magnitude and transport-weighted
        importance = transport_importance(scene, n, brdf, LO_BASES)
        lo_keys = {}
        for mp, L in maps.items():
            for fam in LO_BASES:
                for rank in RANKINGS:
                    for b in budgets:
                        w = importance[fam] if rank == "transport_weighted" else None
                        lo_keys[(mp, fam, rank, b)] = lighting_pixels(L, fam, b, n, weights=w)
        pre = precompute(scene, n, brdf, ("haar",), LO_BASES, v_budget, t_budget,
                         lights=maps, lighting_only=lo_keys, keep_pixels=(1, 2), chunk=CHUNK,
                         progress=progress)
        t_pre = time.perf_counter() - t_start
        imager = Imager(scene, image_size)
        shape = (6, n, n)
        haar = WaveletRelighter.from_coefficients(pre.Vc["haar"], pre.Tc["haar"], shape,
                                                  ("haar", "haar", "haar"), v_budget,
                                                  t_budget)
        d6 = WaveletRelighter.from_coefficients(pre.Vc["haar"], pre.Tc["db3"], shape,
                                                ("haar", "db3", "db3"), v_budget, t_budget)
        # D6 on boundary-adapted faces (no wrap at the face edges): factored contraction
        d6i = WaveletRelighter.from_coefficients(pre.Vc["haar"], pre.Tc["db3:interval"], shape,
                                                 ("haar", "db3", "db3"), v_budget,
                                                 t_budget, boundary="interval")
        mixed = {f: WaveletRelighter.from_coefficients(pre.Vc["haar"], pre.Tc["db3"], shape,
                                                       ("haar", "db3", f), v_budget,
                                                       t_budget) for f in MIXED}
        mixed_i = {f: WaveletRelighter.from_coefficients(pre.Vc["haar"], pre.Tc["db3:interval"],
                                                         shape, ("haar", "db3", f), v_budget,
                                                         t_budget, boundary="interval")
                   for f in MIXED}

        jobs = []
        for mp in maps:
            for b in budgets:
                jobs.append((mp, "haar", b))
                jobs.append((mp, "d6", b))
                jobs.append((mp, "d6_basis", b))
                jobs.append((mp, "d6_interval", b))
            jobs += [(mp, "pixel_n2", None), (mp, "pixel_n4", None)]
        jobs += [("sky", "mixed_" + f, mixed_budget) for f in MIXED]
        jobs += [("sky", "mixedi_" + f, mixed_budget) for f in MIXED]

        # method -> (relighter, route, label) of every wavelet job
        wavelet_jobs = {
            "haar": (haar, "haar", "Haar (Ng et al. 2004)"),
            "d6": (d6, "tensor", "D6 lighting+transport, Haar visibility (tensor)"),
            "d6_basis": (d6, "basis",
                         "D6 lighting+transport, Haar visibility (factored contraction)"),
            "d6_interval": (d6i, "basis", "D6 interval (boundary-adapted faces) lighting+"
                                          "transport, Haar visibility (factored contraction)"),
        }
        for f in MIXED:
            wavelet_jobs["mixed_" + f] = (mixed[f], "tensor", f"{LABELS[f]} lighting, D6 "
                                          f"transport, Haar visibility (tensor)")
            wavelet_jobs["mixedi_" + f] = (mixed_i[f], "basis", f"{LABELS[f]} lighting, D6 "
                                           f"transport, Haar visibility, interval faces "
                                           f"(factored)")

        from tqdm import tqdm
        results = {mp: {"ground_truth": {}, "methods": {}} for mp in maps}
        images = {}
        truth_img = {mp: imager(pre.truth[mp]) for mp in maps}
        for mp in maps:
            files = write_view(img_dir, f"{mp}_ground_truth", truth_img[mp], out)
            results[mp]["ground_truth"] = {
                "route": "pixel", "resolution": n, "relative_l2": 0.0,
                "time_per_frame_s": pre.timing["pixel_frame_s"] if mp == "sky" else None,
                "stored_per_vertex": 2 * N, "files": files}
        for mp, method, b in tqdm(jobs, desc="relight", unit="config", file=sys.stderr,
                                  disable=not progress, leave=False):
            rot = rotations[mp]
            if method in wavelet_jobs:
                rl, route, label = wavelet_jobs[method]
                rec, img, _ = evaluate_wavelet(rl, rot, b, route, frames, imager,
                                               truth_img[mp], pre.truth[mp])
                rec["label"] = label
            else:
                k = 1 if method == "pixel_n2" else 2
                V, T = pre.pixels[k]
                rec, img, _ = evaluate_pixel(V, T, k, rot, frames, imager, truth_img[mp],
                                             pre.truth[mp])
                rec["label"] = f"pixel domain at n/{1 << k}"
            stem = f"{mp}_{method}" + ("" if b is None else f"_l{b}")
            rec["files"] = write_view(img_dir, stem, img, out)
            images[(mp, method, b)] = img
            results[mp]["methods"].setdefault(method, {})["all" if b is None else str(b)] = rec

        # lighting-only truncation (V and T exact): the pixel identity, rendered
        for mp in maps:
            lo = {rank: {LABELS[f]: {} for f in LO_BASES} for rank in RANKINGS}
            for (m2, fam, rank, b), B in pre.lighting_only.items():
                if m2 == mp:
                    lo[rank][LABELS[fam]][str(b)] = image_record(imager(B), truth_img[mp],
                                                                 imager.mask, B, pre.truth[mp])
            results[mp]["lighting_only"] = lo

        # figures 8-10 (cropped to the object)
        r0, r1, c0, c1 = crop_box(imager.mask)
        crop = lambda img: img[r0:r1, c0:c1]  # noqa: E731
        images = {k: crop(v) for k, v in images.items()}
        fig_truth = {mp: crop(truth_img[mp]) for mp in maps}
        figs = {}
        for mp, fname, desc in (("sky", "fig8_sky.png", "smooth sky map"),
                                ("sun", "fig9_sun.png", "sharp sun map")):
            fig_rows = (("Haar (Ng et al.)", "haar"), ("D6 periodized (tensor)", "d6"),
                        ("D6 interval (factored)", "d6_interval"))
            rows = {lab: [images[(mp, key, b)] for b in budgets] for lab, key in fig_rows}
            errs = {lab: [results[mp]["methods"][key][str(b)]["relative_l2"] for b in budgets]
                    for lab, key in fig_rows}
            path = os.path.join(out, fname)
            comparison_figure(fig_truth[mp], rows, budgets, path=path, errors=errs,
                              title=f"{scene.name}, {desc}, n = {n}; V, T: {v_budget}, "
                                    f"{t_budget} coefficients per vertex")
            figs[mp] = path
        mb = mixed_budget
        mrows = (("periodized (tensor)", "mixed_"), ("interval (factored)", "mixedi_"))
        mixed_imgs = {lab: [images[("sky", pre_ + f, mb)] for f in MIXED] for lab, pre_ in mrows}
        mixed_err = {lab: [results["sky"]["methods"][pre_ + f][str(mb)]["relative_l2"]
                           for f in MIXED] for lab, pre_ in mrows}
        path = os.path.join(out, "fig10_mixed.png")
        comparison_figure(fig_truth["sky"], mixed_imgs,
                          [f"{LABELS[f]} lighting ({mb} coeff.)" for f in MIXED], path=path,
                          errors=mixed_err,
                          title=f"{scene.name}, sky map: Haar visibility, D6 transport, lighting "
                                f"in Haar / Coif5 / Sym5")
        figs["mixed"] = path

        # the chart
        records = []
        groups = {"haar": ("haar", "Haar (Ng et al.)"), "d6": ("d6", "D6 (tensor)"),
                  "d6_basis": ("d6_basis", "D6 (factored contraction)"),
                  "d6_interval": ("d6_interval", "D6 interval (factored)"),
                  "pixel_n2": ("pixel", "pixel domain"), "pixel_n4": ("pixel", "pixel domain")}
        for mp in maps:
            gt = results[mp]["ground_truth"]
            if gt["time_per_frame_s"] is not None:
                records.append({"map": mp, "group": "pixel", "label": "pixel domain",
                                "point": f"n={n}", "relative_l2": 0.0,
                                "time_per_frame_s": gt["time_per_frame_s"],
                                "stored_per_vertex": gt["stored_per_vertex"]})
            for method, per_b in results[mp]["methods"].items():
                for bl, rec in per_b.items():
                    if method in groups:
                        g, lab = groups[method]
                        point = f"n={rec['resolution']}" if g == "pixel" else bl
                    elif method.startswith("mixedi_"):
                        g, lab = "mixed2", "mixed bases, interval faces (factored)"
                        point = LABELS[method.split("_", 1)[1]]
                    else:
                        g, lab = "mixed", "mixed bases (tensor)"
                        point = LABELS[method.split("_", 1)[1]]
                    records.append({"map": mp, "group": g, "label": lab, "point": point,
                                    "relative_l2": rec["relative_l2"],
                                    "time_per_frame_s": rec["time_per_frame_s"],
                                    "stored_per_vertex": rec["stored_per_vertex"]})
        for mp in maps:       # the full-resolution pixel time was measured on the sky pass only
            if results[mp]["ground_truth"]["time_per_frame_s"] is None:
                results[mp]["ground_truth"]["time_per_frame_s"] = pre.timing["pixel_frame_s"]
                records.append({"map": mp, "group": "pixel", "label": "pixel domain",
                                "point": f"n={n}", "relative_l2": 0.0,
                                "time_per_frame_s": pre.timing["pixel_frame_s"],
                                "stored_per_vertex": 2 * N})
        chart = os.path.join(out, "speed_accuracy.png")
        fronts = speed_accuracy_chart(records, chart, title=f"{scene.name}, {scene.n_vertices} "
                                      f"vertices, 6x{n}x{n} cube maps: error vs cost "
                                      f"(median of {frames} frames)")

        claim = _claim(results, budgets)
        claim["diagnosis"] = lighting_diagnosis(maps, n, budgets, families=LO_BASES)
        speed = {mp: {str(b): {
            "haar_s": results[mp]["methods"]["haar"][str(b)]["time_per_frame_s"],
            "d6_tensor_s": results[mp]["methods"]["d6"][str(b)]["time_per_frame_s"],
            "d6_basis_s": results[mp]["methods"]["d6_basis"][str(b)]["time_per_frame_s"],
            "d6_interval_s": results[mp]["methods"]["d6_interval"][str(b)]["time_per_frame_s"],
            "ratio_d6_interval_over_haar":
                results[mp]["methods"]["d6_interval"][str(b)]["time_per_frame_s"]
                / results[mp]["methods"]["haar"][str(b)]["time_per_frame_s"],
            "nnz_M_d6_interval": results[mp]["methods"]["d6_interval"][str(b)]["nnz_M"],
            "ratio_d6_over_haar": results[mp]["methods"]["d6"][str(b)]["time_per_frame_s"]
            / results[mp]["methods"]["haar"][str(b)]["time_per_frame_s"],
            "ratio_d6_basis_over_haar":
                results[mp]["methods"]["d6_basis"][str(b)]["time_per_frame_s"]
                / results[mp]["methods"]["haar"][str(b)]["time_per_frame_s"],
            "nnz_M_haar": results[mp]["methods"]["haar"][str(b)]["nnz_M"],
            "nnz_M_d6": results[mp]["methods"]["d6"][str(b)]["nnz_M"]} for b in budgets}
            for mp in maps}
        summary = {
            "settings": {"scene": scene.name, "vertices": scene.n_vertices,
                         "faces": scene.n_faces, "n": n, "brdf": repr(brdf),
                         "budgets": budgets, "v_budget": v_budget, "t_budget": t_budget,
                         "mixed_budget": mb, "frames": frames,
                         "image_size": [imager.width, imager.height],
                         "error_metric": "relative L2 over the object's pixels of ray-cast images "
                                         "(float64) against the ground-truth image; PSNR over the "
                                         "same pixels; SSIM (scikit-image's local SSIM map) "
                                         "averaged over the same pixels (ssim_over: object; "
                                         "ssim_image: the whole-image value)",
                         "time_per_frame": "median over frames (the lighting turned 20 degrees "
                                           "per frame) of the full relight call: lighting "
                                           "transform + truncation + contraction + bilinear forms; "
                                           "the full-resolution pixel time is one frame measured "
                                           "during precomputation"},
            "timing": {"precompute_s": t_pre, **pre.timing},
            "maps": results, "claim": claim, "speed": speed, "pareto": fronts,
            # The ground truth's own error (n against 2n on a vertex sample, docs/design.md §6).
            "reference": {mp: reference_error(scene, n, brdf, fn) for mp, fn in
                          (("sky", sky_envmap), ("sun", sun_envmap))},
            "figures": {k: os.path.relpath(v, out) for k, v in (
                ("fig8", figs["sky"]), ("fig9", figs["sun"]), ("fig10", figs["mixed"]),
                ("speed_accuracy", chart))},
            "paths": "relative to the folder of metrics.json",
        }
        summary["orbit"] = None
        if orbit and getattr(brdf, "model", "phong") == "phong":
            from wavetensor.relight.dynamic._orbit import orbit_sequence

            summary["orbit"] = orbit_sequence(scene, pre.Vc["haar"], brdf, maps["sky"], n,
                                              budgets[-1], t_budget, out,
                                              frames=check_frames(orbit_frames),
                                              orbit=float(orbit), image_size=image_size,
                                              progress=progress)
        summary["wall_s"] = time.perf_counter() - t_start
        write_json(os.path.join(out, "metrics.json"), summary)
    summary["metrics"] = os.path.join(final, "metrics.json")
    return summary


def _claim(results, budgets):
    """The paper's claim, tested with D6 on boundary-adapted faces (``d6_interval``, the
    basis that does not wrap at the cube-face edges) and, for the record, with the
    periodized D6 of docs/design.md §2.1 (``d6``)."""
    sel = [b for b in CLAIM_BUDGETS if b in budgets] or budgets[-2:]

    def errs(mp, method):
        return {str(b): results[mp]["methods"][method][str(b)]["relative_l2"] for b in budgets}

    out = {"statement": "on the smooth sky map, D6 lighting (with D6 transport and Haar "
                        "visibility) has a lower relative L2 image error than Haar (Ng et al.) "
                        f"at {' and '.join(map(str, sel))} lighting coefficients "
                        "(Michiels et al., Figures 8-9)",
           "d6_basis": "D6 on the interval per cube face (boundary-adapted, no wrap)",
           "budgets": sel}
    for mp in results:
        h, d, dp = errs(mp, "haar"), errs(mp, "d6_interval"), errs(mp, "d6")
        out[mp] = {"haar_relative_l2": h, "d6_relative_l2": d,
                   "d6_lower": {b: d[b] < h[b] for b in h},
                   "d6_periodized_relative_l2": dp,
                   "d6_periodized_lower": {b: dp[b] < h[b] for b in h}}
        for rank, lo in results[mp]["lighting_only"].items():
            lo_h = {b: lo["Haar"][b]["relative_l2"] for b in lo["Haar"]}
            lo_d = {b: lo["D6 interval"][b]["relative_l2"] for b in lo["D6 interval"]}
            lo_p = {b: lo["D6"][b]["relative_l2"] for b in lo["D6"]}
            out[mp][f"lighting_only_{rank}"] = {
                "haar_relative_l2": lo_h, "d6_relative_l2": lo_d,
                "d6_lower": {b: lo_d[b] < lo_h[b] for b in lo_h},
                "d6_periodized_relative_l2": lo_p,
                "d6_periodized_lower": {b: lo_p[b] < lo_h[b] for b in lo_h}}
    out["holds"] = bool(all(out["sky"]["d6_lower"][str(b)] for b in sel))
    out["holds_periodized"] = bool(all(out["sky"]["d6_periodized_lower"][str(b)] for b in sel))
    out["holds_lighting_only"] = {
        rank: bool(all(out["sky"][f"lighting_only_{rank}"]["d6_lower"][str(b)] for b in sel))
        for rank in RANKINGS}
    out["lighting_only_note"] = ("lighting-only: V and T not truncated, only L (exactly "
                                 "sum_x V T L~, the wavelet sum with full V, T); "
                                 "'magnitude' keeps the largest |L_k| (what the relighter "
                                 "does), 'transport_weighted' ranks |L_k| times the RMS over "
                                 "vertices of the (V T) coefficient k")
    return out


