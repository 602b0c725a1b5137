"""The changing-view ``relight`` job: camera orbit, light turn and several materials from one
visibility precomputation (``wavetensor relight --orbit DEG --exponent 8,32,128``)."""
from __future__ import annotations

import os
import statistics
import sys
import time

import numpy as np

__all__ = ["relight_orbit", "relight_store_orbit", "orbit_cameras", "orbit_frames"]


def orbit_cameras(start, orbit, frames):
    """``frames`` cameras ``[elevation, azimuth]``, the azimuth turned ``orbit`` degrees per
    frame about the up axis, from ``start`` (default: the scene camera's (25, 35))."""
    elevation, azimuth = (25.0, 35.0) if start is None else (float(c) for c in start)
    return [[elevation, (azimuth + k * float(orbit)) % 360.0] for k in range(frames)]


def orbit_frames(rl, scene, L, l_budget, cams, light_turn, method="auto"):
    """Relight the frames of an orbit: yields ``(k, camera, scene at it, lighting, B, timing)``
    with the map turned ``light_turn`` degrees per frame (the frame's time in ``timing``)."""
    from wavetensor.relight._view import rotated_envmap, set_camera

    for k, cam in enumerate(cams):
        sc = set_camera(scene, cam)
        Lk = rotated_envmap(L, float(light_turn) * k)
        B = rl.relight(Lk, l_budget, camera=sc.camera, method=method)
        yield k, cam, sc, Lk, B, dict(rl.last_timing)


def relight_orbit(scene, envmap, *, n, families, v_budget, t_budget, l_budget, boundary,
                  method, brdf, exponents, size, up, image_size, out, progress, frames,
                  camera, orbit, rotate_env, exposure, subdivide, lookup="smooth",
                  resolution=None, cache=True):
    """Relight with the view (and the light) changing every frame; see
    :func:`wavetensor.relight.relight` (``orbit=``, ``exponent=`` a list)."""
    from tqdm import tqdm

    from wavetensor.relight._inputs import (
        budget_label,
        check_frames,
        check_out,
        check_row_memory,
        resolve_brdf,
        resolve_scene,
    )
    from wavetensor.relight._outputs import staged_folder, write_json, write_view
    from wavetensor.relight._precompute import Imager, image_record
    from wavetensor.relight._run_relight import _light
    from wavetensor.relight._view import check_mesh_detail, set_camera, subdivide_scene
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
                for k, cam, sc, Lk, B, tim in orbit_frames(rl, base, L0, lb, cams, rotate_env,
                                                           method):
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


def relight_store_orbit(store, envmap="sky", *, families=None, l_budget=(128,), method="auto",
                        frames=3, truth_sample=1024, seed=0, orbit=30.0, rotate_env=0.0,
                        camera=None, lookup="smooth", resolution=None, keep_rows=True,
                        out=None, progress=True):
    """Relight a precomputed store with the camera (and the light) changing every frame.

    The store's visibility rows are view-independent; its transport rows hold the store's
    fixed view and are not used: each frame's transport comes from the BRDF table of the
    store's material (docs/dynamic.md).  All visibility rows are held (``keep_rows``; the
    grouped route's per-frame products do not depend on the vertex count, so streaming
    chunks would repeat them per chunk).  Truth per frame: the exact per-view pixel sum on
    ``truth_sample`` vertices.
    """
    import scipy.sparse as sp

    from wavetensor.relight._inputs import budget_label, resolve_brdf, resolve_envmap
    from wavetensor.relight._outputs import write_json
    from wavetensor.relight._precompute import encode_batches
    from wavetensor.relight._run_store import _chunk_rows, _save_npy, _store_brdf
    from wavetensor.relight._store import _keys, _peak_rss, family_triples, open_store
    from wavetensor.relight._view import set_camera
    from wavetensor.relight.dynamic._relighter import VIEW_METHODS, ViewRelighter, view_directions
    from wavetensor.relight.dynamic._table import DEFAULT_RESOLUTION
    from wavetensor.relight.dynamic._table_cache import load_or_build_table
    from wavetensor.relight.dynamic._truth import view_truth

    if not keep_rows:
        raise ValueError("--orbit with --store holds every visibility row (--keep-rows): the "
                         "grouped route's per-frame products would be repeated per chunk")
    t_start = time.perf_counter()
    st = open_store(store)
    s = st.settings
    triple = family_triples(families)[0] if families is not None else tuple(s["families"][0])
    if len(triple) != 3:
        raise ValueError(f"families {triple!r}: give one triple (V, T, L)")
    if method == "auto":
        method = "haar" if triple == ("haar",) * 3 else "entry"
    if method not in VIEW_METHODS:
        raise ValueError(f"method={method!r} with a changing view: use one of "
                         f"{', '.join(VIEW_METHODS)}")
    boundary = "periodic" if triple == ("haar",) * 3 else s["boundary"]
    vk, tk = _keys(triple, s["boundary"])
    n, N, P = st.n, st.N, st.n_vertices
    L0 = resolve_envmap(envmap, n)
    scene = st.rebuild_scene()
    brdf = _store_brdf(s, None, resolve_brdf)
    resolution = DEFAULT_RESOLUTION if resolution is None else int(resolution)
    t0 = time.perf_counter()
    parts = []
    for i in range(st.n_chunks):
        _, _, (vi, vv), _ = st.read_chunk(i, vk, tk)
        parts.append(sp.csr_array(_chunk_rows(vi, vv)[::-1], shape=(vi.shape[0], N)))
    Vc = sp.csr_array(sp.vstack(parts))
    read_s = time.perf_counter() - t0
    t0 = time.perf_counter()
    # the store keeps the tables it was relit with beside its visibility rows
    own = os.path.join(st.path, "brdf-tables")
    table, source = load_or_build_table(brdf, triple[1], n, resolution, s["t_budget"],
                                        boundary, progress=progress, first=own)
    if source != "store":
        from wavetensor.relight.dynamic._table_cache import save_table

        save_table(table, own)
    table_s = time.perf_counter() - t0
    rl = ViewRelighter(Vc, table, scene.normals, scene.vertices, triple, s["v_budget"],
                       boundary=boundary, lookup=lookup)
    setup_s = time.perf_counter() - t_start
    if P <= truth_sample:
        sample, kind = np.arange(P), "full"
    else:
        sample = np.sort(np.random.default_rng(seed).choice(P, truth_sample, replace=False))
        kind = "sampled"
    Vs = np.concatenate([b.V for b in encode_batches(scene, n, brdf, sample, (), (), None,
                                                     None, epsilon=s["epsilon"])])
    cams = orbit_cameras(camera, orbit, frames)
    results = []
    for lb in list(l_budget):
        rl.relight(L0, lb, camera=set_camera(scene, cams[0]).camera, method=method)
        recs, times = [], []
        for k, cam, sc, Lk, B, tim in orbit_frames(rl, scene, L0, lb, cams, rotate_env, method):
            times.append(tim["total_s"])
            views = view_directions(scene.vertices[sample], sc.camera)
            truth = view_truth(Vs, scene.normals[sample], views, brdf, Lk)
            recs.append({"frame": k, "camera": [float(c) for c in cam],
                         "rotate_env": float(rotate_env) * k, "time_s": tim["total_s"],
                         "vertex_relative_l2": _rel(B[sample], truth), "vertex_truth": kind,
                         "timing": {x: v for x, v in tim.items() if x.endswith("_s")}})
            if out is not None and k == 0:
                os.makedirs(out, exist_ok=True)
                _save_npy(os.path.join(out, f"relit_l{budget_label(lb)}_frame0.npy"), B)
        results.append({"families": list(triple), "method": method, "l_budget": lb,
                        "time_per_frame_s": statistics.median(times), "times_s": times,
                        "vertex_relative_l2": statistics.median(r["vertex_relative_l2"]
                                                                for r in recs),
                        "vertex_truth": kind, "frames": recs})
    summary = {"store": st.path, "scene": st.meta["scene"]["name"], "vertices": P, "n": n,
               "envmap": envmap if isinstance(envmap, str) else "array", "brdf": s["brdf"],
               "families": list(triple), "method": method, "boundary": boundary,
               "view": "changing: the store's visibility rows, the transport from the BRDF "
                       "table at each frame's view (the store's fixed-view T rows unused)",
               "orbit": float(orbit), "rotate_env_per_frame": float(rotate_env),
               "lookup": lookup, "table_resolution": resolution, "table_source": source,
               "table_entries": table.n_entries, "table_bytes": table.nbytes,
               "table_s": table_s, "read_s": read_s, "setup_s": setup_s,
               "v_budget": s["v_budget"], "t_budget": s["t_budget"],
               "truth": {"vertices": kind, "count": int(len(sample)), "seed": seed},
               "results": results, "peak_rss_bytes": _peak_rss(),
               "wall_s": time.perf_counter() - t_start}
    if out is not None:
        summary["metrics"] = write_json(os.path.join(out, "metrics.json"), summary)
    return summary
