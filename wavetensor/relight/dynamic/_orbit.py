"""The demo's orbit sequence: light and camera turning every frame (docs/dynamic.md).

One visibility precomputation (the demo's Haar rows), the default material's shipped table,
D6 transport and lighting on interval faces through the grouped route; per frame the camera
turns ``orbit`` degrees and the map ``light_turn`` degrees; each frame's error is measured on
a fixed vertex sample against the exact per-view pixel sum; frames are written as images and
laid out on a contact sheet.
"""
from __future__ import annotations

import os
import statistics

import numpy as np

__all__ = ["orbit_sequence", "contact_sheet"]


def contact_sheet(paths, labels, path, title, columns=4):
    """The frames ``paths`` (PNG) on one figure, each with its label; returns ``path``."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.image as mpimg
    import matplotlib.pyplot as plt

    from wavetensor._atomic import save_figure

    rows = -(-len(paths) // columns)
    fig, axes = plt.subplots(rows, columns, figsize=(3.2 * columns, 2.6 * rows + 0.5),
                             squeeze=False)
    for ax in axes.ravel():
        ax.axis("off")
    for ax, p, lab in zip(axes.ravel(), paths, labels):
        ax.imshow(mpimg.imread(p))
        ax.set_title(lab, fontsize=8)
    fig.suptitle(title, fontsize=10)
    fig.tight_layout()
    save_figure(fig, path, dpi=100)
    plt.close(fig)
    return path


def orbit_sequence(scene, Vc, brdf, L, n, l_budget, t_budget, out, *, frames=12, orbit=30.0,
                   light_turn=15.0, sample=1024, image_size=None, progress=False):
    """Relight ``frames`` frames with the camera and the map turning; returns the record."""
    from wavetensor.relight._outputs import write_view
    from wavetensor.relight._precompute import Imager
    from wavetensor.relight._view import set_camera
    from wavetensor.relight._visibility import visibility
    from wavetensor.relight.dynamic._relighter import ViewRelighter, view_directions
    from wavetensor.relight.dynamic._run import orbit_cameras, orbit_frames
    from wavetensor.relight.dynamic._table import DEFAULT_RESOLUTION
    from wavetensor.relight.dynamic._table_cache import load_or_build_table
    from wavetensor.relight.dynamic._truth import view_truth

    fams = ("haar", "db3", "db3")
    table, source = load_or_build_table(brdf, "db3", n, DEFAULT_RESOLUTION, t_budget,
                                        "interval", progress=progress)
    rl = ViewRelighter(Vc, table, scene.normals, scene.vertices, fams, boundary="interval")
    rng = np.random.default_rng(0)
    idx = np.sort(rng.choice(scene.n_vertices, min(sample, scene.n_vertices), replace=False))
    Vs = visibility(scene, n, vertices=idx, progress=False)
    cams = orbit_cameras(None, orbit, frames)
    folder = os.path.join(out, "orbit")
    os.makedirs(folder, exist_ok=True)
    rl.relight(L, l_budget, camera=set_camera(scene, cams[0]).camera)   # warm-up
    recs, paths, labels = [], [], []
    for k, cam, sc, Lk, B, tim in orbit_frames(rl, scene, L, l_budget, cams, light_turn):
        t = tim["total_s"]
        views = view_directions(scene.vertices[idx], sc.camera)
        truth = view_truth(Vs, scene.normals[idx], views, brdf, Lk)
        err = float(np.linalg.norm(B[idx] - truth) / np.linalg.norm(truth))
        files = write_view(folder, f"frame{k:03d}", Imager(sc, image_size)(B), out)
        paths.append(os.path.join(out, files["png"]))
        labels.append(f"camera ({cam[0]:.0f}°, {cam[1]:.0f}°), light {light_turn * k:.0f}°\n"
                      f"error {err:.4f}, {1e3 * t:.0f} ms")
        recs.append({"frame": k, "camera": cam, "rotate_env": light_turn * k, "time_s": t,
                     "vertex_relative_l2": err, "vertex_truth": "sampled", "files": files})
    sheet = contact_sheet(paths, labels, os.path.join(out, "orbit_contact_sheet.png"),
                          f"{scene.name}: light and camera change every frame (D6 interval, "
                          f"grouped route, {l_budget} lighting coefficients; errors on "
                          f"{len(idx)} vertices against the exact per-view sum)")
    return {"frames": recs, "orbit": orbit, "light_turn": light_turn, "l_budget": l_budget,
            "table_source": source, "table_entries": table.n_entries,
            "time_per_frame_s": statistics.median(r["time_s"] for r in recs),
            "vertex_relative_l2": statistics.median(r["vertex_relative_l2"] for r in recs),
            "sample": int(len(idx)), "contact_sheet": os.path.relpath(sheet, out)}
