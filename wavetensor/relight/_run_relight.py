"""The ``relight`` job: relight a scene under a map at several lighting budgets, as a library call.

:func:`relight` is what ``wavetensor relight`` runs; it returns the document that the command
prints with ``--json`` (and writes as ``metrics.json``).
"""
from __future__ import annotations

import math
import os
import statistics
import sys
import time

from wavetensor.relight._defaults import DEFAULT_BOUNDARY
from wavetensor.relight._inputs import (
    budget_label,
    check_envmap,
    check_frames,
    check_out,
    check_row_memory,
    envmap_loader,
    resolve_brdf,
    resolve_scene,
    route_for,
)
from wavetensor.relight._outputs import staged_folder, write_json, write_view
from wavetensor.relight._view import check_mesh_detail, rotated_envmap, set_camera, subdivide_scene

__all__ = ["relight", "relight_adaptive"]

DEFAULT_FAMILIES = ("haar", "db3", "db3")


def _light(envmap):
    """``at(n)``: the map at any face side, a file read once (an array: at its own size)."""
    import numpy as np

    if isinstance(envmap, np.ndarray):
        def at(m):
            return check_envmap(envmap, m)
        return at
    return envmap_loader(envmap)




def relight(scene="knot", envmap="sky", *, n=32, families=DEFAULT_FAMILIES, v_budget=128,
            t_budget=128, l_budget=(16, 64, 128), boundary=DEFAULT_BOUNDARY, method="auto",
            brdf="glossy", exponent=32.0, size=64, up="y", image_size=None,
            out="wavetensor-relight", progress=True, reference_sample=192, frames=3,
            camera=None, rotate_env=0.0, exposure=0.0, subdivide=0, sh_degree=None,
            orbit=None, lookup="smooth", table_resolution=None):
    """Relight ``scene`` under ``envmap`` with wavelet triple products; write views and metrics.

    Parameters
    ----------
    scene : Scene or str
        A :class:`~wavetensor.relight.Scene`, ``"knot"`` (built-in, resolution ``size``), a
        PyVista bundled mesh name or a mesh file (``up`` is its up axis).
    envmap : ndarray or str
        A (6, n, n, 3) cube map, a built-in name (``sky``, ``sun``, ``constant``,
        ``skimage:<name>``), a shipped map (``courtyard``, ``forest``, ``interior``,
        ``studio``, ``sunset``) or an image file (read once, its codec noise clamped with
        one ``CodecNoiseWarning``).
    n : int
        Cube-map face side, a power of two.
    families : tuple of str
        Bases of visibility, transport and lighting.
    v_budget, t_budget : int or None
        Coefficients kept per vertex (``None``: all).
    l_budget : sequence of int or None
        Lighting budgets, one image each.
    boundary : {"interval", "periodic"}
        Wavelets on each cube face.  Default ``"interval"`` (boundary-adapted, no wrap at
        the face edges), which smooth maps need (see :data:`DEFAULT_BOUNDARY`); Haar is the
        same either way.
    method : {"auto", "tensor", "basis", "haar", "split", "double", "sh"}
        Contraction route (see :class:`~wavetensor.relight.WaveletRelighter`; ``"auto"``:
        ``"haar"`` for three Haar bases, ``"split"`` for Haar visibility on interval faces,
        ``"tensor"`` on periodized faces, ``"basis"`` otherwise: interval tensors exist but
        are denser; every route gives the same numbers).  The baselines (fixed view only,
        :mod:`wavetensor.relight.baselines`): ``"double"``, the double product of Ng et al.
        2003 (V·T per vertex in the lighting's basis ``families[2]`` on ``boundary`` faces,
        truncated to ``t_budget``; ``v_budget`` does not apply), and ``"sh"``, real spherical
        harmonics of degree ``sh_degree`` (Sloan et al. 2002).
    brdf : str or BRDF
        ``lambert``, ``glossy`` or ``blinn`` (with lobe ``exponent``), or a BRDF object.
    exponent : float or sequence of float
        Glossy lobe exponent; several (e.g. ``(8, 32, 128)``) relight every material from
        one visibility precomputation through the view-dependent BRDF tables
        (:mod:`wavetensor.relight.dynamic`), one ``results[]`` entry per exponent and budget.
    size : int
        Resolution of the built-in ``knot`` scene.
    up : {"y", "z", "x"}
        Up axis of a mesh file.
    image_size : tuple of int, optional
        Size of the rendered views (default 480x360).
    out : str
        Output folder.
    progress : bool
        Progress bars on stderr.
    reference_sample : int
        Vertices on which the ground truth's own error is measured (against 2n); 0 skips it.
    frames : int
        Frames timed per budget, as the demo times them: one untimed warm-up frame before the
        first budget (one-off setup: bases, tables, first-touch memory), then the median of
        ``frames`` frames (1 to 1000, ``MAX_FRAMES``).
    camera : None, Camera or (float, float)
        The view: the scene's own camera, a Camera, or (elevation, azimuth) in degrees.
    rotate_env : float
        Degrees the map is turned about the up axis before relighting.
    exposure : float
        Stops applied before tone mapping the PNG views (the EXR views stay linear).
    subdivide : int
        Levels of 4:1 triangle subdivision before precomputation (trimesh); a
        ``CoarseMeshWarning`` says when the edges are long compared with the shadow detail.
    sh_degree : int or sequence of int, optional
        With ``method="sh"``: the degrees D ((D + 1)^2 coefficients), one image each
        (default: the D whose count is nearest each lighting budget).
    orbit : float, optional
        Degrees the camera turns about the up axis per frame (from ``camera``, default
        (25, 35)), with ``rotate_env`` then the degrees the map turns per frame: light and
        camera change every frame.  Visibility is cast once; each frame's transport comes
        from the BRDF's view-dependent table (docs/design.md §6), its truth is the exact
        per-view pixel sum, and every ``results[]`` entry lists ``frames`` (``camera``
        [elevation, azimuth], ``relative_l2``, the table and truncation parts).  Routes:
        ``"haar"`` (three Haar bases), ``"entry"`` (any bases; what replaces ``"split"``),
        ``"basis"``, ``"tensor"``.
    lookup : {"smooth", "nearest", "exact"}
        With ``orbit`` or several exponents: interpolation between table directions.
    table_resolution : int, optional
        Side m of the table's grid of mirror directions (default
        :data:`~wavetensor.relight.dynamic.DEFAULT_RESOLUTION`).

    Returns
    -------
    dict
        The summary written to ``out/metrics.json``: settings, per-budget errors (relative L2,
        PSNR, SSIM) and median time per frame (``times_s``: every timed frame), the paths of
        the written views, and ``reference``: the ground truth's own error (n against 2n on
        a vertex sample: ``n``, ``against_n``, ``sample``, ``vertex_relative_l2``).  Keys
        mean one thing in every command: ``relative_l2`` is the image error (over the
        object's pixels), ``vertex_relative_l2`` the error over vertices, with
        ``vertex_truth`` ``"full"`` (every vertex) or ``"sampled"``.
    """
    import numpy as np
    from tqdm import tqdm

    from wavetensor.relight._precompute import Imager, basis_key, image_record, precompute
    from wavetensor.relight._reference import reference_error
    from wavetensor.relight._relighter import WaveletRelighter

    exponents = ([float(e) for e in exponent] if isinstance(exponent, (list, tuple))
                 else [float(exponent)])
    dynamic = orbit is not None or len(exponents) > 1 or method == "entry"
    if dynamic and method in ("double", "sh"):
        raise ValueError(f"method={method!r} is a fixed-view baseline: its V·T (or SH "
                         f"transfer) is multiplied for one camera and one material, so it "
                         f"cannot follow an orbit or a material edit without a new "
                         f"precomputation; drop orbit/extra exponents, or use a triple-"
                         f"product route")
    if dynamic:
        if sh_degree is not None:
            raise ValueError(f"sh_degree={sh_degree!r} applies to method='sh' only")
        from wavetensor.relight.dynamic._run import relight_orbit

        return relight_orbit(scene, envmap, n=n, families=tuple(families), v_budget=v_budget,
                             t_budget=t_budget, l_budget=l_budget, boundary=boundary,
                             method=method, brdf=brdf, exponents=exponents, size=size, up=up,
                             image_size=image_size, out=out, progress=progress, frames=frames,
                             camera=camera, orbit=0.0 if orbit is None else float(orbit),
                             rotate_env=rotate_env, exposure=exposure, subdivide=subdivide,
                             lookup=lookup, resolution=table_resolution)
    exponent = exponents[0]
    if method in ("double", "sh"):
        from wavetensor.relight.baselines._run import relight_baseline

        return relight_baseline(scene, envmap, method=method, n=n, families=tuple(families),
                                v_budget=v_budget, t_budget=t_budget, l_budget=l_budget,
                                boundary=boundary, sh_degree=sh_degree, brdf=brdf,
                                exponent=exponent, size=size, up=up, image_size=image_size,
                                out=out, progress=progress, reference_sample=reference_sample,
                                frames=frames, camera=camera, rotate_env=rotate_env,
                                exposure=exposure, subdivide=subdivide)
    if sh_degree is not None:
        raise ValueError(f"sh_degree={sh_degree!r} applies to method='sh' only")
    t_start = time.perf_counter()
    frames = check_frames(frames)
    check_out(out)
    families = tuple(families)
    l_budget = list(l_budget)
    route = route_for(families, method, boundary)
    spec = (lambda f: f) if boundary == "periodic" else (lambda f: f"{f}:interval")
    fv, ft, fl = families
    scene = set_camera(subdivide_scene(resolve_scene(scene, size, up), subdivide), camera)
    mesh = check_mesh_detail(scene, n, subdivide)
    brdf = resolve_brdf(brdf, exponent)
    N = 6 * n * n
    check_row_memory(scene.n_vertices, N, v_budget, t_budget)
    light = _light(envmap)
    L = rotated_envmap(light(n), float(rotate_env))
    if not math.isfinite(float(exposure)):
        raise ValueError(f"exposure = {exposure!r}: give a finite number of stops")
    final = out
    with staged_folder(final) as out:
        kv, kt = basis_key(spec(fv)), basis_key(spec(ft))
        pre = precompute(scene, n, brdf, (kv,), (kt,), v_budget, t_budget,
                         lights={"env": L}, progress=progress)
        imager = Imager(scene, image_size)
        truth_img = imager(pre.truth["env"])
        views = {"ground_truth": write_view(out, "ground_truth", truth_img, out, exposure)}
        rl = WaveletRelighter.from_coefficients(pre.Vc[kv], pre.Tc[kt], (6, n, n), families,
                                                v_budget, t_budget, boundary=boundary)
        results = []
        if l_budget:
            rl.relight(L, l_budget[0], method=route)          # warm-up, not timed
        for b in tqdm(l_budget, desc="relight", unit="frame", file=sys.stderr,
                      disable=not progress, leave=False):
            times, B, tim = [], None, None
            for k in range(frames):
                Bk = rl.relight(L, b, method=route)
                times.append(rl.last_timing["total_s"])
                if k == 0:
                    B, tim = Bk, dict(rl.last_timing)
            img = imager(B)
            stem = f"relit_l{budget_label(b)}"
            rec = {"l_budget": b, "time_per_frame_s": statistics.median(times),
                   "times_s": times, "contract_s": tim["contract_s"],
                   "bilinear_s": tim["bilinear_s"], "nnz_M": tim["nnz_M"]}
            rec.update(image_record(img, truth_img, imager.mask, B, pre.truth["env"]))
            rec["files"] = write_view(out, stem, img, out, exposure)
            results.append(rec)
        summary = {
            "scene": scene.name, "vertices": scene.n_vertices, "n": n,
            "envmap": envmap if isinstance(envmap, str) else "array", "brdf": repr(brdf),
            "families": list(families), "method": route, "boundary": boundary,
            "v_budget": v_budget, "t_budget": t_budget,
            "stored_per_vertex": rl.stored_per_vertex, "frames": frames,
            "time_per_frame": "median of the timed frames after one untimed warm-up frame",
            "precompute_s": sum(pre.timing[k] for k in ("visibility_s", "transport_s",
                                                         "encode_s", "truth_s")),
            "ground_truth_frame_s": pre.timing["pixel_frame_s"],
            "image_size": [imager.width, imager.height],
            "views": views, "results": results,
            "reference": (reference_error(scene, n, brdf,
                                          envmap if isinstance(envmap, np.ndarray) else light,
                                          sample=reference_sample)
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


def relight_adaptive(scene="knot", envmap="sky", target_error=0.02, *, n=32,
                     families=DEFAULT_FAMILIES, v_budget=128, t_budget=128,
                     l_budget=(16, 64, 128), boundary=DEFAULT_BOUNDARY, brdf="glossy",
                     exponent=32.0, size=64, up="y", out="wavetensor-relight", progress=True,
                     **search):
    """Scene-adaptive modelling: the cheapest model that reaches ``target_error``.

    Searches resolution (up to ``n``), levels, bases (periodic and interval) and budgets, and
    the pixel domain at n, n/2 and n/4 (no wavelets), for the least time per frame at the
    target relative L2 error of the relit vertex radiance, verifies the choice on the whole
    scene against the reference and compares it with the fixed model given by the other
    arguments.  The reference (the pixel sum at n) has its own error measured against 2n; a
    target it cannot resolve raises the reference to 2n, or is refused with ValueError.

    Parameters
    ----------
    scene, envmap, n, families, v_budget, t_budget, l_budget, boundary, brdf, exponent, size, up
        As for :func:`relight`; they define the fixed model compared against.
    target_error : float
        Relative L2 error to reach, in (0, 1).
    out : str
        Output folder (``adaptive.json``).
    progress : bool
        Progress bars on stderr.
    **search
        Passed to the model search (``sample``,
        ``family_sets``, ``level_options``, ``boundaries``, ``pixel_steps``, ...).

    Returns
    -------
    dict
        The document written to ``out/adaptive.json``: the chosen and the fixed model with
        their verified errors, times and memory, the reference and its own error, and the
        search record (candidates of every kind).
    """
    from wavetensor.relight._adaptive import Model, ReferenceTooCoarse, adapt

    if not 0 < target_error < 1:
        raise ValueError(f"target_error {target_error}: give a relative error in (0, 1), "
                         f"e.g. 0.02")
    check_out(out)
    scene = resolve_scene(scene, size, up)
    brdf = resolve_brdf(brdf, exponent)
    light = _light(envmap)
    J = n.bit_length() - 1
    from wavetensor._families import canonical

    fams = tuple(canonical(f) for f in families)
    fixed = Model(n, J, fams, v_budget or 6 * n * n, t_budget or 6 * n * n,
                  max(b or 6 * n * n for b in l_budget),
                  boundary="periodic" if fams == ("haar",) * 3 else boundary)
    t0 = time.perf_counter()
    try:
        model, result, reference, fixed = adapt(scene, light, target_error, brdf=brdf,
                                                reference_n=n, progress=progress, fixed=fixed,
                                                **search)
    except ReferenceTooCoarse as exc:
        raise ValueError(f"{exc} (the reference was raised to n = {exc.reference['n']} "
                         f"already)") from None
    search_s = time.perf_counter() - t0
    if model is None:
        raise ValueError(f"no model reaches {target_error:g} at n <= {n} against the "
                         f"reference at n = {result.reference_n} (its own error "
                         f"{(result.reference or {}).get('vertex_relative_l2')}): raise n or relax "
                         f"target_error")
    ref = dict(result.reference or {})
    ref["verified_on"] = (f"chosen and fixed models: every one of the {scene.n_vertices} "
                          f"vertices, against the ground truth at n = {result.reference_n}")
    summary = {"scene": scene.name, "vertices": scene.n_vertices, "envmap": envmap,
               "target_error": target_error, "search_s": search_s,
               "reference": ref,
               "candidates_by_kind": result.to_json()["candidates_by_kind"],
               "chosen": model.to_json(), "fixed_default": fixed.to_json(),
               "meets_target": bool(model.error <= target_error),
               "faster_than_default": bool(model.time_per_frame_s < fixed.time_per_frame_s),
               "less_memory_than_default": bool(model.memory_bytes < fixed.memory_bytes),
               "tensor_fraction_computed": (model.branches_computed / model.branches_registered
                                            if model.branches_registered else None),
               "search": result.to_json()}
    summary["chosen"]["description"] = model.describe()
    summary["fixed_default"]["description"] = fixed.describe()
    os.makedirs(out, exist_ok=True)
    summary["adaptive"] = write_json(os.path.join(out, "adaptive.json"), summary)
    return summary
