"""``wavetensor bench``: speed versus accuracy of the relighting methods.

On the demo scene (12,417 vertices, 6 x 32 x 32 cube maps) and both built-in maps, every method
is run at several budgets and timed over several frames (the lighting turns 20 degrees per
frame; medians reported):

* pixel domain at full resolution (the ground truth) and at n/2, n/4 (downsampled factors);
* Haar triple product (Ng et al. 2004: all factors Haar, closed form);
* D6 triple product (D6 lighting and transport, Haar visibility) through the binding tensor,
  and the same numbers through the factored contraction (tensor-free, see
  :mod:`wavetensor.relight._relighter`);
* D6 on the interval per cube face (boundary-adapted, no wrap; factored contraction);
* mixed bases (Haar visibility, D6 transport, Coif5 lighting; factored contraction).

The wavelet budgets are equal for the three factors (V and T per vertex, L global).  Writes
``relight.json`` and the chart ``speed_accuracy.png`` (relative L2 image error against time per
frame and against numbers stored per vertex, Pareto fronts marked), and reports whether D6's
triple-product evaluation is within 3x of Haar's at equal budgets, with what bounds it.
"""
from __future__ import annotations

import os
import platform
import sys
import time

import numpy as np
import scipy.sparse as sp

from wavetensor.relight._defaults import FRAME_ROTATION_DEG, VERTEX_CHUNK
from wavetensor.relight._inputs import (
    MAP_NAMES,
    check_frames,
    check_out,
    envmap_loader,
    resolve_brdf,
    resolve_scene,
)
from wavetensor.relight._outputs import write_json
from wavetensor.relight._reference import reference_error
from wavetensor.relight._relighter import keep_largest

__all__ = ["bench", "retruncate"]

MAPS = ("sky", "sun")
TENSOR_MAX_BUDGET = 128          # the tensor route is timed up to this lighting budget
CHUNK = VERTEX_CHUNK


def retruncate(X, budget):
    """Keep the ``budget`` largest-magnitude entries of every row of a CSR array (the top-b of
    a top-B truncation, b <= B, is the top-b of the original row)."""
    X = sp.csr_array(X)
    if budget is None:
        return X
    counts = np.diff(X.indptr)
    if counts.max(initial=0) <= budget:
        return X
    P = X.shape[0]
    width = int(counts.max())
    vals = np.zeros((P, width))
    cols = np.zeros((P, width), dtype=np.int64)
    pos = np.arange(X.nnz) - np.repeat(X.indptr[:-1], counts)
    rows = np.repeat(np.arange(P), counts)
    vals[rows, pos] = X.data
    cols[rows, pos] = X.indices
    # the relighter's deterministic rule (magnitude, then stored position = column order)
    keep = keep_largest(np.abs(vals), budget)
    r, k = np.nonzero(keep)
    out = sp.csr_array((vals[r, k], (r, cols[r, k])), shape=X.shape)
    out.eliminate_zeros()
    return out


def bench(scene="knot", *, n=32, budgets=(32, 64, 128, 256), maps=MAPS, frames=5,
          tensor_frames=3, tensor_max_budget=TENSOR_MAX_BUDGET, brdf="glossy", exponent=32.0,
          size=64, up="y", image_size=None, out="wavetensor-bench", json_path=None,
          figure=None, progress=True, baselines=True):
    """Speed versus accuracy of every relighting method; returns the ``relight.json`` document.

    Parameters
    ----------
    scene : Scene or str
        The scene (default the built-in torus knot at resolution ``size``).
    n : int
        Cube-map face side (at least 8: the benchmark also runs n/4).
    budgets : sequence of int
        Budgets, the same for V and T (per vertex) and L.
    maps : sequence of str or str
        Built-in maps (``sky``, ``sun``, ``constant``) or shipped ones (``courtyard``,
        ``forest``, ``interior``, ``studio``, ``sunset``), or one comma-separated string.
    frames : int
        Frames timed per configuration (medians reported), 1 to
        1000 (``MAX_FRAMES``).
    tensor_frames : int
        Frames for the binding-tensor route (same bound).
    tensor_max_budget : int
        Largest budget timed through the binding tensor.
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
        Output folder for ``relight.json`` and ``speed_accuracy.png``.
    json_path, figure : str, optional
        Where to write the JSON and the chart instead.
    progress : bool
        Progress bars on stderr.
    baselines : bool
        Also the fixed-view baselines (:mod:`wavetensor.relight.baselines`): the double
        product in Haar and in D6 on the interval at every budget, spherical harmonics at the
        degree whose (D + 1)^2 is nearest each budget, and the pixel domain with V·T stored.

    Returns
    -------
    dict
        Settings, precompute timing, one record per (map, method, budget), the Pareto fronts
        and the D6-versus-Haar comparison; ``doc["json"]`` is the path written.
    """
    from wavetensor.relight._precompute import (
        Imager,
        basis_spec,
        evaluate_pixel,
        evaluate_wavelet,
        precompute,
        rotate_envmap,
        speed_accuracy_chart,
    )
    from wavetensor.relight._relighter import WaveletRelighter

    t_start = time.perf_counter()
    if None in budgets:
        raise ValueError("budgets: give numbers, not 'all'")
    budgets = sorted(set(budgets))
    maps = [m.strip() for m in maps.split(",") if m.strip()] if isinstance(maps, str) \
        else list(maps)
    bad = [m for m in maps if m not in MAP_NAMES]
    if bad or not maps:
        raise ValueError(f"maps {maps!r}: choose from {', '.join(MAP_NAMES)}")
    frames = check_frames(frames)
    tensor_frames = check_frames(tensor_frames, "tensor_frames")
    check_out(out)
    for what, p in (("json_path", json_path), ("figure", figure)):
        if p is not None:
            check_out(p, what)
    if n < 8:
        raise ValueError(f"n {n}: the benchmark needs n >= 8 (it also runs n/4)")
    N = 6 * n * n
    if max(budgets) > N:
        raise ValueError(f"budgets {max(budgets)} exceeds the {N} coefficients of a "
                           f"6x{n}x{n} cube map")
    scene = resolve_scene(scene, size, up)
    brdf = resolve_brdf(brdf, exponent)
    sources = {m: envmap_loader(m) for m in maps}        # each map read once
    lights = {m: sources[m](n) for m in maps}
    # inputs checked: now the output folders (every file in them is written atomically)
    os.makedirs(out, exist_ok=True)
    json_path = json_path or os.path.join(out, "relight.json")
    fig_path = figure or os.path.join(out, "speed_accuracy.png")
    for p in (json_path, fig_path):
        d = os.path.dirname(os.path.abspath(p))
        os.makedirs(d, exist_ok=True)
    bmax = max(budgets)
    pre = precompute(scene, n, brdf, ("haar",), ("haar", "db3", "db3:interval"), bmax, bmax,
                     lights=lights,
                     keep_pixels=(0, 1, 2), chunk=CHUNK, progress=progress)
    t_pre = time.perf_counter() - t_start
    imager = Imager(scene, image_size)
    shape = (6, n, n)
    frames = frames
    rot = {m: [rotate_envmap(lights[m], FRAME_ROTATION_DEG * f) for f in range(max(frames,
                                                                     tensor_frames))]
           for m in maps}
    truth_img = {m: imager(pre.truth[m]) for m in maps}
    Vb = {b: retruncate(pre.Vc["haar"], b) for b in budgets}
    Tb = {(f, b): retruncate(pre.Tc[f], b) for f in ("haar", "db3", "db3:interval")
          for b in budgets}

    methods = [  # key, group, label, families, T basis, route, budgets, frames
        ("haar", "haar", "Haar triple product (Ng et al. 2004)", ("haar", "haar", "haar"),
         "haar", "haar", budgets, frames),
        ("d6_tensor", "d6", "D6 triple product, binding tensor", ("haar", "db3", "db3"),
         "db3", "tensor", [b for b in budgets if b <= tensor_max_budget],
         tensor_frames),
        ("d6_basis", "d6_basis", "D6 triple product, factored contraction",
         ("haar", "db3", "db3"), "db3", "basis", budgets, frames),
        ("d6_interval", "d6_interval", "D6 on the interval per face, factored contraction",
         ("haar", "db3", "db3"), "db3:interval", "basis", budgets, frames),
        ("mixed", "mixed", "mixed: Haar V, D6 T, Coif5 L (factored)", ("haar", "db3", "coif5"),
         "db3", "basis", budgets, frames),
    ]
    jobs = [(m, "pixel", k) for m in maps for k in (0, 1, 2)]
    jobs += [(m, key, b) for m in maps for key, *_rest in methods
             for b in next(x for x in methods if x[0] == key)[6]]
    records = []
    relighters = {}
    from tqdm import tqdm
    for mp, key, b in tqdm(jobs, desc="bench", unit="config", file=sys.stderr,
                           disable=not progress, leave=False):
        if key == "pixel":
            V, T = pre.pixels[b]
            rec, _, _ = evaluate_pixel(V, T, b, rot[mp], frames, imager, truth_img[mp],
                                       pre.truth[mp])
            rec.update(group="pixel", method=f"pixel_n{1 << b}" if b else "pixel",
                       label="pixel domain (n, n/2, n/4)",
                       point=f"n={n >> b}", budget=None)
        else:
            _, group, label, fams, tf, route, _b, fr = next(x for x in methods if x[0] == key)
            rk = (fams, tf, b)
            if rk not in relighters:
                relighters[rk] = WaveletRelighter.from_coefficients(
                    Vb[b], Tb[(tf, b)], shape, fams, b, b,
                    boundary=basis_spec(tf)[1])
            rl = relighters[rk]
            rec, _, _ = evaluate_wavelet(rl, rot[mp], b, route, fr, imager, truth_img[mp],
                                         pre.truth[mp])
            rec.update(group=group, method=key, label=label, point=str(b), budget=b)
        rec["map"] = mp
        rec.pop("files", None)
        records.append(rec)
    if baselines:
        from wavetensor.relight.baselines._bench import baseline_records

        records += baseline_records(*pre.pixels[0], n, budgets, maps, rot, frames, imager,
                                    truth_img, pre.truth)
    fronts = speed_accuracy_chart(
        records, fig_path,
        title=f"{scene.name} ({scene.n_vertices} vertices), 6x{n}x{n} cube maps, "
              f"{type(brdf).__name__} BRDF: relative L2 image error vs cost "
              f"(median of {frames} frames; budgets V = T = L)")
    comparison = _d6_vs_haar(records, maps, budgets)
    doc = {
        "settings": {"scene": scene.name, "vertices": scene.n_vertices, "n": n,
                     "brdf": repr(brdf), "budgets": budgets, "maps": maps, "frames": frames,
                     "tensor_frames": tensor_frames,
                     "tensor_max_budget": tensor_max_budget,
                     "image_size": [imager.width, imager.height],
                     "threads": _threads_used(),
                     "machine": {"platform": platform.platform(),
                                 "processor": platform.processor() or platform.machine(),
                                 "cpus": os.cpu_count()}},
        "precompute": {"seconds": t_pre, **pre.timing},
        "records": records,
        "pareto": fronts,
        "d6_vs_haar": comparison,
        # The ground truth's own error (n against 2n on a vertex sample, docs/design.md §6).
        "reference": {mp: reference_error(scene, n, brdf, sources[mp]) for mp in maps},
        "figure": fig_path,
        "wall_s": time.perf_counter() - t_start,
    }
    doc["json"] = write_json(json_path, doc)
    return doc


def _threads_used():
    from wavetensor.relight._relighter import _threads
    return _threads()


def _d6_vs_haar(records, maps, budgets):
    """Per map and budget: times of Haar and D6, the ratios, and what bounds D6."""
    out = {"question": "is D6's triple-product evaluation within 3x of Haar's (Ng et al.) "
                       "at equal budgets?"}
    get = {(r["map"], r["method"], r["budget"]): r for r in records}
    rows = {}
    for mp in maps:
        rows[mp] = {}
        for b in budgets:
            h = get.get((mp, "haar", b))
            dt = get.get((mp, "d6_tensor", b))
            db = get.get((mp, "d6_basis", b))
            di = get.get((mp, "d6_interval", b))
            if h is None or db is None:
                continue
            row = {"haar_s": h["time_per_frame_s"], "d6_basis_s": db["time_per_frame_s"],
                   "ratio_basis": db["time_per_frame_s"] / h["time_per_frame_s"],
                   "nnz_M_haar": h["nnz_M"], "nnz_M_d6": db["nnz_M"],
                   "scanned_per_vertex_haar": h["scanned_per_vertex"],
                   "scanned_per_vertex_d6": db["scanned_per_vertex"],
                   "bilinear_s_haar": h["bilinear_s"], "bilinear_s_d6": db["bilinear_s"],
                   "contract_s_haar": h["contract_s"], "contract_s_d6_basis": db["contract_s"],
                   "l2_haar": h["relative_l2"], "l2_d6": db["relative_l2"]}
            if di is not None:
                row.update(d6_interval_s=di["time_per_frame_s"],
                           ratio_interval=di["time_per_frame_s"] / h["time_per_frame_s"],
                           nnz_M_d6_interval=di["nnz_M"], l2_d6_interval=di["relative_l2"])
            if dt is not None:
                row.update(d6_tensor_s=dt["time_per_frame_s"],
                           ratio_tensor=dt["time_per_frame_s"] / h["time_per_frame_s"],
                           contract_s_d6_tensor=dt["contract_s"])
            rows[mp][str(b)] = row
    out["per_map"] = rows
    ratios = [r["ratio_basis"] for m in rows.values() for r in m.values()]
    out["within_3x_basis"] = bool(ratios) and all(r <= 3 for r in ratios)
    rt = [r["ratio_tensor"] for m in rows.values() for r in m.values() if "ratio_tensor" in r]
    out["within_3x_tensor"] = bool(rt) and all(r <= 3 for r in rt)
    out["ratio_range_basis"] = [min(ratios), max(ratios)] if ratios else None
    out["ratio_range_tensor"] = [min(rt), max(rt)] if rt else None
    ri = [r["ratio_interval"] for m in rows.values() for r in m.values() if "ratio_interval" in r]
    out["within_3x_interval"] = bool(ri) and all(r <= 3 for r in ri)
    out["ratio_range_interval"] = [min(ri), max(ri)] if ri else None
    return out


