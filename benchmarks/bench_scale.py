"""Relighting at scale (issue #16): precompute on Dask into a zarr store, relight from it.

For the built-in knot scene at growing sizes (12 k, 50 k, 100 k vertices; 300 k with
``--with-300k``) and face sides n = 32 and 64, runs
:func:`wavetensor.relight.precompute_store` on a local Dask cluster of 2 workers (Haar
visibility; Haar and D6 transport on interval faces; 128 coefficients per vertex each) and
:func:`wavetensor.relight.relight_store` from the store (128 lighting coefficients; 3 frames,
median; ground truth on a random sample of 512 vertices): Haar and D6 interval streamed (the
rows read from the store every frame; D6 through the factored contraction), and both with
the rows kept in memory (``keep_rows=True``: Haar's closed form, D6 by the split route).
Every stage runs in its own fresh process, so that each peak RSS is the stage's own.
Records precompute time, rays per second, store size, peak RSS of
the client and of the workers, per-frame time and its parts, and the error against the sampled
truth; fits each against the vertex count and projects to 300,000 vertices where that size was
not run (marked ``projected``).

Checks first, on the knot of 3,137 vertices at n = 32 (chunks of 512 vertices): a serial run
(no Dask) gives the store of the 2-worker cluster; a run killed with SIGKILL (its whole process
group: the client and its workers) after two chunks and rerun gives the identical store.

Writes benchmarks/results/scale.json and docs/figures/scale_growth.png.

Usage: python benchmarks/bench_scale.py [--quick] [--with-300k] [--plan N:SIZE,...]
"""
from __future__ import annotations

import argparse
import multiprocessing as mp
import os
import shutil
import signal
import sys
import tempfile
import time

import numpy as np

from wavetensor._atomic import write_json
from wavetensor.relight import open_store, precompute_store, relight_store

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
#: knot size -> about this many vertices (3 size^2).
SIZES = {64: "12k", 128: "50k", 182: "100k", 316: "300k"}
HAAR = ("haar", "haar", "haar")
D6 = ("haar", "db3", "db3")
FAMILIES = [HAAR, D6]
KW = dict(families=FAMILIES, boundary="interval", v_budget=128, t_budget=128, chunk=2048)
TARGET_P = 300_000
HAAR_LIMIT_S = 5.0                      # per frame per 300 k vertices (Ng et al.: 3-5 s)


def _killable_run(path, kw):
    """Child process: its own process group (so the parent can kill it with its workers)."""
    os.setpgrp()
    precompute_store(path, progress=False, **kw)


def _child_main(conn, fn, args, kwargs):
    """Child process: run ``fn(*args, **kwargs)`` and send back its result (or the error)."""
    try:
        conn.send(("ok", fn(*args, **kwargs)))
    except BaseException as exc:                            # noqa: BLE001 (re-raised above)
        conn.send(("error", repr(exc)))
    finally:
        conn.close()


def _in_child(fn, *args, **kwargs):
    """``fn(*args, **kwargs)`` in a fresh (spawned, non-daemonic: it may start a Dask
    cluster) process, so that its peak RSS is its own and its memory does not linger into
    the next measurement."""
    ctx = mp.get_context("spawn")
    parent, child = ctx.Pipe(duplex=False)
    proc = ctx.Process(target=_child_main, args=(child, fn, args, kwargs))
    proc.start()
    child.close()
    status, value = parent.recv()
    proc.join()
    if status != "ok":
        raise RuntimeError(f"{fn.__name__} failed in its child process: {value}")
    return value


def _relight(path, triple, frames, truth_sample, keep_rows=False):
    doc = relight_store(path, "sky", families=triple, l_budget=[128], frames=frames,
                        truth_sample=truth_sample, progress=False, keep_rows=keep_rows)
    r = doc["results"][0]
    r["peak_rss_bytes"] = doc["peak_rss_bytes"]
    r["truth"] = doc["truth"]
    return r


def _point(tmp, n, size, workers, frames, truth_sample, progress, kw=None):
    """One size: precompute, then relight (Haar and D6 streamed, D6 with every row kept: the
    split route), each in its own process."""
    path = os.path.join(tmp, f"knot{size}_n{n}")
    pre = _in_child(precompute_store, path, "knot", size=size, n=n, workers=workers,
                    progress=progress, **(kw or KW))
    rec = {"n": n, "size": size, "vertices": pre["vertices"], "precompute": pre,
           "relight": {}}
    if kw is not None:
        return rec, path
    rec["relight"]["haar"] = _in_child(_relight, path, HAAR, frames, truth_sample)
    rec["relight"]["haar_kept"] = _in_child(_relight, path, HAAR, frames, truth_sample,
                                            keep_rows=True)
    rec["relight"]["d6_interval"] = _in_child(_relight, path, D6, frames, truth_sample)
    # the interactive mode; memory grows with the scene, reported as such
    rec["relight"]["d6_interval_split"] = _in_child(_relight, path, D6, frames, truth_sample,
                                                    keep_rows=True)
    print(f"n={n} P={pre['vertices']}: precompute {pre['run_s']:.0f} s "
          f"({pre['rays_per_s'] / 1e6:.2f} M rays/s), store {pre['store_bytes'] / 2**20:.0f} MiB,"
          f" peak RSS client {pre['peak_rss_client_bytes'] / 2**20:.0f} / worker "
          f"{pre['peak_rss_worker_bytes'] / 2**20:.0f} MiB; frame Haar "
          f"{rec['relight']['haar']['time_per_frame_s']:.3f} s, D6 "
          f"{rec['relight']['d6_interval']['time_per_frame_s']:.3f} s streamed, "
          f"{rec['relight']['d6_interval_split']['time_per_frame_s']:.3f} s split (rows kept, "
          f"setup {rec['relight']['d6_interval_split']['setup_s']:.1f} s)", flush=True)
    return rec, path


def _checks(tmp, n, size, reference, workers, kw):
    """Serial == local cluster; SIGKILL after two chunks + rerun == uninterrupted."""
    out = {}
    t0 = time.perf_counter()
    ser = precompute_store(os.path.join(tmp, "serial"), "knot", size=size, n=n, workers=0,
                           progress=False, **kw)
    out["serial"] = {"digest": ser["digest"], "identical": ser["digest"] == reference,
                     "run_s": ser["run_s"], "rays_per_s": ser["rays_per_s"],
                     "peak_rss_bytes": ser["peak_rss_client_bytes"]}
    path = os.path.join(tmp, "killed")
    kw = dict(kw, scene="knot", size=size, n=n, workers=workers)
    child = mp.get_context("spawn").Process(target=_killable_run, args=(path, kw))
    child.start()
    done_dir = os.path.join(path, "chunks_done")
    while child.is_alive():
        if os.path.isdir(done_dir) and len(os.listdir(done_dir)) >= 2:
            os.killpg(child.pid, signal.SIGKILL)
            break
        time.sleep(0.05)
    child.join()
    st = open_store(path, complete=False)
    killed_at = len(st.done())
    res = precompute_store(path, progress=False, **kw)
    out["kill"] = {"exitcode": child.exitcode, "chunks_done_when_killed": killed_at,
                   "chunks": st.n_chunks, "resumed_chunks": res["resumed_chunks"],
                   "computed_chunks": res["computed_chunks"], "digest": res["digest"],
                   "identical": res["digest"] == reference,
                   "verified_chunks": open_store(path).verify()}
    out["seconds"] = time.perf_counter() - t0
    return out


def _fit(P, y, at):
    """Least-squares a + b P through the measured points, evaluated at ``at``."""
    P, y = np.asarray(P, float), np.asarray(y, float)
    if len(P) < 2:
        return float(y[0] * at / P[0])
    b, a = np.polyfit(P, y, 1)
    return float(a + b * at)


def _summary(points):
    out = {}
    for n in sorted({p["n"] for p in points}):
        pts = sorted((p for p in points if p["n"] == n), key=lambda p: p["vertices"])
        P = [p["vertices"] for p in pts]
        measured = TARGET_P <= max(P) * 1.01
        series = {
            "precompute_run_s": [p["precompute"]["run_s"] for p in pts],
            "rays_per_s": [p["precompute"]["rays_per_s"] for p in pts],
            "store_bytes": [p["precompute"]["store_bytes"] for p in pts],
            "peak_rss_client_bytes": [p["precompute"]["peak_rss_client_bytes"] for p in pts],
            "peak_rss_worker_bytes": [p["precompute"]["peak_rss_worker_bytes"] for p in pts],
            "frame_haar_s": [p["relight"]["haar"]["time_per_frame_s"] for p in pts],
            "frame_d6_interval_s": [p["relight"]["d6_interval"]["time_per_frame_s"] for p in pts],
            "relight_rss_haar_bytes": [p["relight"]["haar"]["peak_rss_bytes"] for p in pts],
            "relight_rss_d6_interval_bytes": [p["relight"]["d6_interval"]["peak_rss_bytes"]
                                              for p in pts],
            "error_haar": [p["relight"]["haar"]["vertex_relative_l2"] for p in pts],
            "error_d6_interval": [p["relight"]["d6_interval"]["vertex_relative_l2"] for p in pts],
            "frame_d6_split_kept_s": [p["relight"]["d6_interval_split"]["time_per_frame_s"]
                                      for p in pts],
            "frame_haar_kept_s": [p["relight"]["haar_kept"]["time_per_frame_s"] for p in pts],
            "relight_rss_haar_kept_bytes": [p["relight"]["haar_kept"]["peak_rss_bytes"]
                                            for p in pts],
            "setup_d6_split_kept_s": [p["relight"]["d6_interval_split"]["setup_s"] for p in pts],
            "relight_rss_d6_split_kept_bytes": [p["relight"]["d6_interval_split"]
                                                ["peak_rss_bytes"] for p in pts],
            "error_d6_split_kept": [p["relight"]["d6_interval_split"]["vertex_relative_l2"]
                                    for p in pts],
        }
        rss_keys = ("peak_rss_client_bytes", "peak_rss_worker_bytes", "relight_rss_haar_bytes",
                    "relight_rss_d6_interval_bytes")
        flat = {k: max(series[k]) / min(series[k]) for k in rss_keys}
        P_big = P[-1]
        haar_300k = series["frame_haar_s"][-1] * TARGET_P / P_big
        rec = {"vertices": P, "series": series,
               "rss_ratio_largest_to_smallest": flat,
               "rss_flat_within_1_5x": all(v <= 1.5 for v in flat.values()),
               "haar_frame_per_300k_s_scaled_from_largest": haar_300k,
               "haar_within_5s_per_300k": haar_300k <= HAAR_LIMIT_S,
               "d6_interval_frame_per_300k_s_scaled_from_largest":
                   series["frame_d6_interval_s"][-1] * TARGET_P / P_big,
               "d6_split_kept_frame_per_300k_s_scaled_from_largest":
                   series["frame_d6_split_kept_s"][-1] * TARGET_P / P_big,
               "haar_kept_frame_per_300k_s_scaled_from_largest":
                   series["frame_haar_kept_s"][-1] * TARGET_P / P_big}
        if not measured:
            rec["projection_300k"] = {
                "projected": True, "vertices": TARGET_P,
                "how": "least-squares line a + b P through the measured sizes",
                **{k: _fit(P, series[k], TARGET_P) for k in
                   ("precompute_run_s", "store_bytes", "frame_haar_s", "frame_d6_interval_s",
                    "frame_d6_split_kept_s", "frame_haar_kept_s")},
                "peak_rss_worker_bytes": max(series["peak_rss_worker_bytes"]),
                "rss_note": "flat in P: the largest measured value"}
        out[str(n)] = rec
    return out


def _chart(points, summary, path):
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    fig = Figure(figsize=(11, 8), dpi=120)
    FigureCanvasAgg(fig)
    axes = fig.subplots(2, 2)
    colors = {32: "#1f77b4", 64: "#d62728"}
    for n_key, rec in summary.items():
        n = int(n_key)
        c = colors.get(n, "#2ca02c")
        P = np.array(rec["vertices"]) / 1e3
        s = rec["series"]
        proj = rec.get("projection_300k")
        ax = axes[0, 0]
        ax.plot(P, s["precompute_run_s"], "o-", color=c, label=f"n = {n}, 2 workers")
        if proj:
            ax.plot([P[-1], 300], [s["precompute_run_s"][-1], proj["precompute_run_s"]], ":",
                    color=c, label=f"n = {n}, projected")
        ax = axes[0, 1]
        ax.plot(P, np.array(s["peak_rss_worker_bytes"]) / 2**20, "o-", color=c,
                label=f"precompute worker, n = {n}")
        ax.plot(P, np.array(s["peak_rss_client_bytes"]) / 2**20, "s--", color=c,
                label=f"precompute client, n = {n}")
        ax.plot(P, np.array(s["relight_rss_haar_bytes"]) / 2**20, "^-.", color=c, alpha=0.7,
                label=f"relight Haar, n = {n}")
        ax.plot(P, np.array(s["relight_rss_d6_interval_bytes"]) / 2**20, "v:", color=c,
                alpha=0.7, label=f"relight D6 interval streamed, n = {n}")
        ax = axes[1, 0]
        ax.plot(P, np.array(s["store_bytes"]) / 2**20, "o-", color=c, label=f"n = {n}")
        if proj:
            ax.plot([P[-1], 300], [s["store_bytes"][-1] / 2**20, proj["store_bytes"] / 2**20],
                    ":", color=c)
        ax = axes[1, 1]
        ax.plot(P, s["frame_haar_s"], "o-", color=c, label=f"Haar streamed, n = {n}")
        ax.plot(P, s["frame_haar_kept_s"], "s:", color=c, label=f"Haar, rows kept, n = {n}")
        ax.plot(P, s["frame_d6_interval_s"], "^--", color=c,
                label=f"D6 interval streamed, n = {n}")
        ax.plot(P, s["frame_d6_split_kept_s"], "v-.", color=c,
                label=f"D6 interval split (rows kept), n = {n}")
    axes[1, 1].plot([0, 300], [0, HAAR_LIMIT_S], color="gray", linewidth=0.8,
                    label="5 s per 300 k vertices")
    titles = (("precompute time (s)", "precompute wall time"),
              ("peak RSS (MiB)", "peak RSS per process"),
              ("store size (MiB)", "zarr store on disk"),
              ("time per frame (s)", "relight from the store (128 lighting coeffs)"))
    for ax, (ylabel, title) in zip(axes.ravel(), titles):
        ax.set_xlabel("vertices (thousands)")
        ax.set_ylabel(ylabel)
        ax.set_title(title, fontsize=10)
        ax.grid(True, alpha=0.3)
        ax.legend(fontsize=7)
    axes[0, 1].set_ylim(bottom=0)
    fig.suptitle("Knot scene at growing size: precompute on Dask into zarr, relight from it",
                 fontsize=11)
    fig.tight_layout()
    fig.savefig(path)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true",
                    help="tiny scenes at n = 8 (checks the script; writes under /tmp)")
    ap.add_argument("--with-300k", action="store_true", help="also 300 k vertices at n = 32")
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--plan", default=None, metavar="N:SIZE,...",
                    help="points to run, e.g. 32:64,64:64 (face side : knot size)")
    args = ap.parse_args(argv)
    os.chdir(ROOT)
    if args.quick:
        plan, check, frames, truth_sample = [(8, 8), (8, 16), (16, 8)], (8, 8), 2, 64
        out_dir = tempfile.mkdtemp(prefix="bench_scale_")
        json_path = os.path.join(out_dir, "scale.json")
        fig_path = os.path.join(out_dir, "scale_growth.png")
    else:
        plan = [(32, 64), (64, 64), (32, 128), (32, 182)] + \
            ([(32, 316)] if args.with_300k else []) + [(64, 128)]
        check, frames, truth_sample = (32, 32), 3, 512
        json_path = os.path.join("benchmarks", "results", "scale.json")
        fig_path = os.path.join("docs", "figures", "scale_growth.png")
    if args.plan:
        plan = [tuple(int(v) for v in p.split(":")) for p in args.plan.split(",")]
    t0 = time.perf_counter()
    load0 = os.getloadavg()
    tmp = tempfile.mkdtemp(prefix="wt_scale_")
    points, checks = [], None
    settings = {"scene": "knot", "envmap": "sky", "brdf": "glossy", **KW,
                "families": [list(f) for f in FAMILIES], "workers": args.workers,
                "l_budget": 128, "frames": frames, "truth_sample": truth_sample,
                "plan": [{"n": n, "size": s} for n, s in plan],
                "checks_at": {"n": check[0], "size": check[1],
                              "chunk": 64 if args.quick else 512}}

    def save(final):
        summary = _summary(points)
        doc = {"issue": 16, "complete": final,
               "machine": {"cpu_count": os.cpu_count(), "loadavg_start": load0,
                           "loadavg_now": os.getloadavg(),
                           "note": "2 cores shared with other jobs: times are noisy"},
               "settings": settings, "points": points, "checks": checks, "summary": summary,
               "figure": fig_path, "wall_s": time.perf_counter() - t0}
        _chart(points, summary, fig_path)
        write_json(json_path, doc)
        return doc

    try:
        # the checks first, on a small scene: a local-cluster reference, serial, killed
        check_kw = dict(KW, chunk=64 if args.quick else 512)
        ref, path = _point(tmp, check[0], check[1], args.workers, 1, 64, False, check_kw)
        checks = _checks(tmp, check[0], check[1], ref["precompute"]["digest"], args.workers,
                         check_kw)
        checks["vertices"] = ref["vertices"]
        print(f"checks ({ref['vertices']} vertices, n = {check[0]}): serial identical "
              f"{checks['serial']['identical']}, killed after "
              f"{checks['kill']['chunks_done_when_killed']} chunks and resumed: identical "
              f"{checks['kill']['identical']}", flush=True)
        for sub in ("serial", "killed", os.path.basename(path)):
            shutil.rmtree(os.path.join(tmp, sub), ignore_errors=True)
        for n, size in plan:
            rec, path = _point(tmp, n, size, args.workers, frames, truth_sample, True)
            points.append(rec)
            shutil.rmtree(path, ignore_errors=True)
            save(False)
    finally:
        shutil.rmtree(tmp, ignore_errors=True)
    doc = save(True)
    print(f"wrote {json_path} and {fig_path} in {doc['wall_s']:.0f} s")
    return 0


if __name__ == "__main__":
    sys.exit(main())
