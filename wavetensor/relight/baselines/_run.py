"""``wavetensor relight --method double | sh``: the baselines as a relighting job.

Called by :func:`wavetensor.relight.relight` for ``method="double"`` or ``"sh"``; returns the
same kind of document (``metrics.json``), with the settings that do not apply named in
``notes``.
"""
from __future__ import annotations

import math
import os
import statistics
import sys
import time

__all__ = ["relight_baseline", "BASELINE_METHODS", "FIXED_VIEW_NOTE"]

#: The baseline routes of ``relight(method=...)``.
BASELINE_METHODS = ("double", "sh")
FIXED_VIEW_NOTE = ("fixed view only: V·T (and its SH projection) bakes the BRDF for the "
                   "scene camera's view of each vertex; a changing view needs the triple "
                   "products")


def _degrees(sh_degree, l_budget):
    from wavetensor.relight.baselines._sh import _check_degree, sh_degree_for

    if sh_degree is None:
        return [sh_degree_for(6 * 1024 if b is None else b) for b in l_budget]
    degrees = [sh_degree] if isinstance(sh_degree, int) else list(sh_degree)
    if not degrees or any(d is None for d in degrees):
        raise ValueError(f"sh_degree {sh_degree!r}: give one or more degrees (integers >= 0)")
    return [_check_degree(d) for d in degrees]


def relight_baseline(scene, envmap, *, method, n, families, v_budget, t_budget, l_budget,
                     boundary, sh_degree, brdf, exponent, size, up, image_size, out, progress,
                     reference_sample, frames, camera, rotate_env, exposure, subdivide):
    """The body of :func:`wavetensor.relight.relight` for the baselines (same arguments)."""
    from tqdm import tqdm

    from wavetensor.relight._inputs import (
        budget_label,
        check_row_memory,
        resolve_brdf,
        resolve_envmap,
        resolve_scene,
    )
    from wavetensor.relight._outputs import staged_folder, write_json, write_view
    from wavetensor.relight._precompute import Imager, basis_key, image_record
    from wavetensor.relight._reference import reference_error
    from wavetensor.relight._view import (
        check_mesh_detail,
        rotated_envmap,
        set_camera,
        subdivide_scene,
    )
    from wavetensor.relight.baselines._double import DoubleRelighter
    from wavetensor.relight.baselines._products import precompute_products
    from wavetensor.relight.baselines._sh import SHRelighter, sh_count

    if method not in BASELINE_METHODS:
        raise ValueError(f"method {method!r}: the baselines are {', '.join(BASELINE_METHODS)}")
    t_start = time.perf_counter()
    l_budget = list(l_budget)
    basis = basis_key(families[2] if boundary == "periodic" else f"{families[2]}:interval")
    degrees = _degrees(sh_degree, l_budget) if method == "sh" else None
    scene = set_camera(subdivide_scene(resolve_scene(scene, size, up), subdivide), camera)
    mesh = check_mesh_detail(scene, n, subdivide)
    brdf = resolve_brdf(brdf, exponent)
    if method == "double":
        check_row_memory(scene.n_vertices, 6 * n * n, t_budget, 0)
    L = rotated_envmap(resolve_envmap(envmap, n), float(rotate_env))
    if not math.isfinite(float(exposure)):
        raise ValueError(f"exposure = {exposure!r}: give a finite number of stops")
    frames = int(frames)
    if frames < 1:
        raise ValueError(f"frames {frames}: time at least one frame")
    notes = [FIXED_VIEW_NOTE]
    final = out
    with staged_folder(final) as out:
        pre = precompute_products(scene, n, brdf, {"env": L}, v_families=(), t_families=(),
                                  double_bases=(basis,) if method == "double" else (),
                                  budget=t_budget if method == "double" else None,
                                  sh_degree=max(degrees) if degrees else None,
                                  progress=progress)
        imager = Imager(scene, image_size)
        truth = pre.truth["env"]
        truth_img = imager(truth)
        views = {"ground_truth": write_view(out, "ground_truth", truth_img, out, exposure)}
        if method == "double":
            notes.append(f"v_budget ({v_budget}) ignored: the double product stores V·T "
                         f"alone, {t_budget} coefficients per vertex (t_budget) in {basis}, "
                         f"the lighting's basis (families[2] on {boundary} faces)")
            rl = DoubleRelighter.from_coefficients(pre.VTc[basis], n, basis, t_budget)
            configs = [(b, b, lambda b=b: rl.relight(L, b)) for b in l_budget]
            stored = rl.stored_per_vertex
        else:
            notes.append("l_budget, v_budget, t_budget and families ignored: SH of degree D "
                         "keeps (D + 1)^2 coefficients of V·T and of the lighting")
            configs = []
            for d in degrees:
                sh = SHRelighter(pre.sh_transport[:, :sh_count(d)], n, d)
                configs.append((sh_count(d), d, lambda sh=sh: sh.relight(L)))
            stored = float(sh_count(max(degrees)))
        results = []
        if configs:
            configs[0][2]()                                  # warm-up, not timed
        for count, key, run in tqdm(configs, desc="relight", unit="frame", file=sys.stderr,
                                    disable=not progress, leave=False):
            times, B = [], None
            for k in range(frames):
                t0 = time.perf_counter()
                Bk = run()
                times.append(time.perf_counter() - t0)
                B = Bk if k == 0 else B
            img = imager(B)
            stem = f"relit_l{budget_label(count)}" if method == "double" else f"relit_sh{key}"
            rec = {"l_budget": count, "time_per_frame_s": statistics.median(times),
                   "times_s": times, "stored_per_vertex": (float(count) if method == "sh"
                                                           else stored)}
            if method == "sh":
                rec["sh_degree"] = key
            rec.update(image_record(img, truth_img, imager.mask, B, truth))
            rec["files"] = write_view(out, stem, img, out, exposure)
            results.append(rec)
        summary = {
            "scene": scene.name, "vertices": scene.n_vertices, "n": n,
            "envmap": envmap if isinstance(envmap, str) else "array", "brdf": repr(brdf),
            "families": [basis] * 2 if method == "double" else ["sh"] * 2,
            "method": method, "boundary": boundary if method == "double" else "sphere",
            "basis": basis if method == "double" else "real spherical harmonics",
            "v_budget": None, "t_budget": t_budget if method == "double" else None,
            "sh_degrees": degrees, "view": "fixed", "notes": notes,
            "stored_per_vertex": stored, "frames": frames,
            "time_per_frame": "median of the timed frames after one untimed warm-up frame",
            "precompute_s": sum(pre.timing.values()),
            "image_size": [imager.width, imager.height], "views": views, "results": results,
            "reference": (reference_error(scene, n, brdf, envmap, sample=reference_sample)
                          if reference_sample else None),
            "mesh": mesh, "rotate_env": float(rotate_env), "exposure": float(exposure),
            "camera": {"position": scene.camera.position.tolist(),
                       "focal_point": scene.camera.focal_point.tolist()},
            "paths": "relative to the folder of metrics.json",
            "wall_s": time.perf_counter() - t_start,
        }
        write_json(os.path.join(out, "metrics.json"), summary)
    summary["metrics"] = os.path.join(final, "metrics.json")
    return summary
