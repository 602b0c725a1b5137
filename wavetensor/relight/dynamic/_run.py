"""The changing-view ``relight`` job: camera orbit, light turn and several materials from one
visibility precomputation (``wavetensor relight --orbit DEG --exponent 8,32,128``)."""
from __future__ import annotations

import os
import statistics
import sys
import time

import numpy as np

__all__ = ["relight_orbit", "orbit_cameras"]


def orbit_cameras(start, orbit, frames):
    """``frames`` cameras ``[elevation, azimuth]``, the azimuth turned ``orbit`` degrees per
    frame about the up axis, from ``start`` (default: the scene camera's (25, 35))."""
    elevation, azimuth = (25.0, 35.0) if start is None else (float(c) for c in start)
    return [[elevation, (azimuth + k * float(orbit)) % 360.0] for k in range(frames)]


def relight_orbit(scene, envmap, *, n, families, v_budget, t_budget, l_budget, boundary,
                  method, brdf, exponents, size, up, image_size, out, progress, frames,
                  camera, orbit, rotate_env, exposure, subdivide, lookup="smooth",
                  resolution=None, cache=True):
    """Relight with the view (and the light) changing every frame; see
    :func:`wavetensor.relight.relight` (``orbit=``, ``exponent=`` a list)."""
    from tqdm import tqdm

    from wavetensor.relight._inputs import (budget_label, check_frames, check_out,
                                            check_row_memory, resolve_brdf, resolve_scene)
    from wavetensor.relight._outputs import staged_folder, write_json, write_view
    from wavetensor.relight._precompute import Imager, image_record
    from wavetensor.relight._run_relight import _light
    from wavetensor.relight._view import check_mesh_detail, rotated_envmap, set_camera, subdivide_scene
    from wavetensor.relight._visibility import visibility
    from wavetensor.relight.dynamic._relighter import VIEW_METHODS, ViewRelighter, view_directions
    from wavetensor.relight.dynamic._table import DEFAULT_RESOLUTION
    from wavetensor.relight.dynamic._table_cache import load_or_build_table
    from wavetensor.relight.dynamic._truth import encode_visibility, table_truth, view_truth

    t_start = time.perf_counter()
    frames = check_frames(frames)
    check_out(out)
    families = tuple(families)
    if method == "auto":
        method = "haar" if families == ("haar",) * 3 else "entry"
    if method not in VIEW_METHODS:
        raise ValueError(f"method={method!r} with a changing view: use one of "
                         f"{', '.join(VIEW_METHODS)} ('split' tabulates V·T for one view; "
                         f"'entry' is what replaces it)")
    resolution = DEFAULT_RESOLUTION if resolution is None else int(resolution)
    fv, ft, fl = families
    spec_boundary = "periodic" if families == ("haar",) * 3 else boundary
    base = subdivide_scene(resolve_scene(scene, size, up), subdivide)
    mesh = check_mesh_detail(base, n, subdivide)
    N = 6 * n * n
    check_row_memory(base.n_vertices, N, v_budget, t_budget)
    light = _light(envmap)
    L0 = light(n)
    cams = orbit_cameras(camera, orbit, frames)
    brdfs = [resolve_brdf(brdf, float(s)) for s in exponents]
    l_budget = list(l_budget)

    t0 = time.perf_counter()
    V = visibility(base, n, progress=progress)                 # view-independent, once
    vis_s = time.perf_counter() - t0
    t0 = time.perf_counter()
    Vc = encode_visibility(V, fv, v_budget, spec_boundary)
    encode_s = time.perf_counter() - t0
    rays = int(base.n_vertices) * N
    final = out
    results, views = [], {}
    with staged_folder(final) as out:
        imagers = {}
        for b_index, (s, br) in enumerate(zip(exponents, brdfs)):
            t0 = time.perf_counter()
            table, source = load_or_build_table(br, ft, n, resolution, t_budget,
                                                spec_boundary, cache=cache, progress=progress)
            table_s = time.perf_counter() - t0
            rl = ViewRelighter(Vc, table, base.normals, base.vertices, families, v_budget,
                               boundary=spec_boundary, lookup=lookup)
            if l_budget:
                rl.relight(L0, l_budget[0], camera=set_camera(base, cams[0]).camera,
                           method=method)                         # warm-up, not timed
            for lb in tqdm(l_budget, desc=f"relight s={s:g}", unit="budget", file=sys.stderr,
                           disable=not progress, leave=False):
                recs, times = [], []
                for k, cam in enumerate(cams):
                    sc = set_camera(base, cam)
                    Lk = rotated_envmap(L0, float(rotate_env) * k)
                    B = rl.relight(Lk, lb, camera=sc.camera, method=method)
                    tim = dict(rl.last_timing)
                    times.append(tim["total_s"])
                    vdirs = view_directions(base.vertices, sc.camera)
                    truth = view_truth(V, base.normals, vdirs, br, Lk)
                    tab, e, w, a = table.lookup(base.normals, vdirs, lookup)
                    tab_truth = table_truth(V, tab, e, w, a, Lk)
                    key = tuple(cam)
                    if key not in imagers:
                        imagers[key] = Imager(sc, image_size)
                    imager = imagers[key]
                    img, truth_img = imager(B), imager(truth)
                    rec = {"frame": k, "camera": [float(c) for c in cam],
                           "rotate_env": float(rotate_env) * k, "time_s": tim["total_s"]}
                    rec.update(image_record(img, truth_img, imager.mask, B, truth))
                    rec["table_vertex_relative_l2"] = _rel(tab_truth, truth)
                    rec["truncation_vertex_relative_l2"] = _rel(B, tab_truth)
                    rec["timing"] = {k2: v for k2, v in tim.items() if k2.endswith("_s")}
                    if b_index == 0 and lb == l_budget[-1]:
                        stem = f"frame{k:03d}"
                        rec["files"] = write_view(out, stem, img, out, exposure)
                        views[f"truth_{stem}"] = write_view(out, f"truth_{stem}", truth_img,
                                                            out, exposure)
                    recs.append(rec)
                results.append({
                    "exponent": float(s), "brdf": repr(br), "l_budget": lb,
                    "time_per_frame_s": statistics.median(times), "times_s": times,
                    "relative_l2": statistics.median(r["relative_l2"] for r in recs),
                    "vertex_relative_l2": statistics.median(r["vertex_relative_l2"]
                                                            for r in recs),
                    "table_s": table_s, "table_source": source,
                    "table_entries": table.n_entries, "table_bytes": table.nbytes,
                    "frames": recs, "label": f"s{s:g}_l{budget_label(lb)}"})
        summary = {
            "scene": base.name, "vertices": base.n_vertices, "n": n,
            "envmap": envmap if isinstance(envmap, str) else "array",
            "families": list(families), "method": method, "boundary": spec_boundary,
            "v_budget": v_budget, "t_budget": t_budget, "lookup": lookup,
            "table_resolution": resolution, "orbit": float(orbit),
            "rotate_env_per_frame": float(rotate_env), "frames": frames,
            "view": "changing: each frame's camera in results[].frames[].camera; transport "
                    "from the BRDF table at each vertex's view",
            "rays": {"cast_once": True, "count": rays, "visibility_s": vis_s,
                     "rays_per_s": rays / vis_s if vis_s > 0 else None,
                     "materials": len(exponents)},
            "encode_s": encode_s,
            "time_per_frame": "median over the frames (one untimed warm-up frame first); "
                              "each frame's own time in frames[].time_s",
            "truth": "per frame: sum_x V T(omega_o of that frame, exact transport) L at n; "
                     "table_vertex_relative_l2: the untruncated table against it; "
                     "truncation_vertex_relative_l2: the relit result against the "
                     "untruncated table",
            "image_size": ([next(iter(imagers.values())).width, next(iter(imagers.values())).height]
                           if imagers else None),
            "views": views, "results": results, "mesh": mesh, "exposure": float(exposure),
            "paths": "relative to the folder of metrics.json",
            "wall_s": time.perf_counter() - t_start,
        }
        write_json(os.path.join(out, "metrics.json"), summary)
    summary["metrics"] = os.path.join(final, "metrics.json")
    return summary


def _rel(a, b):
    d = float(np.linalg.norm(b))
    return float(np.linalg.norm(a - b) / d) if d > 0 else float(np.linalg.norm(a))
