"""Relighting at scale (issues #16, #24): precompute on Dask into a zarr store, relight from it.

For the built-in knot scene at growing sizes (12 k, 100 k, 300 k vertices at n = 32 by
default) runs :func:`wavetensor.relight.precompute_store` on a local Dask cluster of 2 workers
(Haar visibility; Haar and D6 transport on interval faces; 128 coefficients per vertex each)
and :func:`wavetensor.relight.relight_store` from the store (128 lighting coefficients; 3
frames, median; ground truth on a random sample of 512 vertices): Haar and D6 interval streamed
(the rows read from the store every frame; D6 through the factored contraction), Haar with the
rows kept in memory (``keep_rows=True``), and D6 with the rows kept (the split route) up to
``--d6-kept-max`` vertices (its tables grow with the scene: 5.2 GB at 100 k, 17 GB at 300 k,
more than this machine can spare; the bounded-memory D6 route is a separate part of issue 24).
Every stage runs in its own fresh process, so that each peak RSS is the stage's own.
Records precompute wall and CPU time, rays per wall and per CPU second, store size, peak RSS
of the client and of the workers, per-frame time and its parts, peak RSS of every relighting
process, the error against the sampled truth, and the load average before and after each
point.  Every number is measured: sizes not run are listed as not run, never projected.

Checks first, on the knot of 3,137 vertices at n = 32 (chunks of 512 vertices): a serial run
(no Dask) gives the store of the 2-worker cluster; a run killed with SIGKILL (its whole process
group: the client and its workers) after two chunks and rerun gives the identical store.

Writes benchmarks/results/scale.json (after every point), docs/figures/scale_growth.png, and
the generated tables of docs/scale.md and docs/relighting.md (``--docs`` rewrites them from
an existing scale.json without running anything).

Usage: python benchmarks/bench_scale.py [--quick] [--plan N:SIZE,...] [--docs]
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
#: the default plan (issue 24): 12 k, 100 k and 300 k at n = 32, smallest first
PLAN = [(32, 64), (32, 182), (32, 316)]
#: D6 with the rows kept (split route) only up to this many vertices by default
D6_KEPT_MAX = 120_000
#: streamed Haar per frame at 300 k vertices, n = 32 (issue 24)
HAAR_STREAMED_TARGET_S = 1.0
HAAR = ("haar", "haar", "haar")
D6 = ("haar", "db3", "db3")
FAMILIES = [HAAR, D6]
KW = dict(families=FAMILIES, boundary="interval", v_budget=128, t_budget=128, chunk=2048)
TARGET_P = 300_000
#: the changing view of issue 21: camera and light degrees per frame
ORBIT_DEG, ORBIT_LIGHT_DEG = 30.0, 15.0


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


def _orbit(path, triple, frames, truth_sample, orbit, rotate_env):
    """The store's visibility rows kept, the transport from the BRDF table at each frame's
    camera (docs/dynamic.md): ``orbit`` 0 is a fixed camera through the same route."""
    method = "haar" if triple == HAAR else "entry"
    doc = relight_store(path, "sky", families=triple, l_budget=[128], frames=frames,
                        truth_sample=truth_sample, progress=False, keep_rows=True,
                        method=method, orbit=orbit, rotate_env=rotate_env)
    r = doc["results"][0]
    for key in ("peak_rss_bytes", "truth", "table_bytes", "table_s", "table_source",
                "table_entries", "table_resolution", "setup_s", "read_s", "orbit",
                "rotate_env_per_frame", "lookup"):
        r[key] = doc[key]
    r["frames"] = [{k: f[k] for k in ("camera", "rotate_env", "time_s", "vertex_relative_l2")}
                   for f in r["frames"]]
    return r


def _table_build(path, family):
    """Build the store material's BRDF table for ``family`` from scratch (no cache): its
    bytes, seconds and this process's peak RSS."""
    from wavetensor.relight._inputs import resolve_brdf
    from wavetensor.relight._run_store import _store_brdf
    from wavetensor.relight._store import _peak_rss
    from wavetensor.relight.dynamic._table import DEFAULT_RESOLUTION, build_table

    st = open_store(path)
    s = st.settings
    brdf = _store_brdf(s, None, resolve_brdf)
    boundary = "periodic" if family == "haar" else s["boundary"]
    t0 = time.perf_counter()
    table = build_table(brdf, family, n=st.n, resolution=DEFAULT_RESOLUTION,
                        budget=s["t_budget"], boundary=boundary, progress=False)
    return {"family": family, "boundary": boundary, "n": st.n,
            "resolution": DEFAULT_RESOLUTION, "budget": s["t_budget"],
            "entries": table.n_entries, "bytes": table.nbytes,
            "build_s": time.perf_counter() - t0, "peak_rss_bytes": _peak_rss()}


def _precompute(path, n, size, workers, progress, kw, reuse):
    """Precompute the store at ``path`` (its record saved beside it), or with ``reuse`` load
    the record of a complete store an earlier run of this script measured there."""
    import json

    record = path + ".precompute.json"
    if reuse and os.path.exists(record):
        st = open_store(path)                       # refuses an incomplete or damaged store
        with open(record, encoding="utf-8") as fh:
            pre = json.load(fh)
        if st.n_vertices != pre["vertices"] or st.n != n:
            raise SystemExit(f"{path}: the store does not match {record}")
        pre["reused_from_earlier_run"] = True
        return pre
    shutil.rmtree(path, ignore_errors=True)
    pre = _in_child(precompute_store, path, "knot", size=size, n=n, workers=workers,
                    progress=progress, **kw)
    write_json(record, pre)
    return pre


def _point(tmp, n, size, workers, frames, truth_sample, progress, kw=None,
           d6_kept_max=D6_KEPT_MAX, reuse=False):
    """One size: precompute, then relight (Haar and D6 streamed, Haar with the rows kept, D6
    with every row kept: the split route, up to ``d6_kept_max`` vertices, and the grouped
    entry route whose memory does not grow with the tables; the camera orbiting with Haar and
    D6), each in its own process."""
    path = os.path.join(tmp, f"knot{size}_n{n}")
    load0 = os.getloadavg()
    if kw is not None:
        pre = _in_child(precompute_store, path, "knot", size=size, n=n, workers=workers,
                        progress=progress, **kw)
        return {"n": n, "size": size, "vertices": pre["vertices"], "precompute": pre}, path
    pre = _precompute(path, n, size, workers, progress, KW, reuse)
    rec = {"n": n, "size": size, "vertices": pre["vertices"], "precompute": pre,
           "relight": {}, "loadavg_start": load0}
    load1 = os.getloadavg()
    rec["relight"]["haar"] = _in_child(_relight, path, HAAR, frames, truth_sample)
    rec["relight"]["haar_kept"] = _in_child(_relight, path, HAAR, frames, truth_sample,
                                            keep_rows=True)
    rec["relight"]["d6_interval"] = _in_child(_relight, path, D6, frames, truth_sample)
    if pre["vertices"] <= d6_kept_max:
        # the interactive mode; memory grows with the scene, reported as such
        rec["relight"]["d6_interval_split"] = _in_child(_relight, path, D6, frames,
                                                        truth_sample, keep_rows=True)
    else:
        rec["relight"]["d6_interval_split"] = {
            "not_run": f"{pre['vertices']} vertices > {d6_kept_max}: the split route's tables "
                       f"grow with the scene (17.0 GiB peak at 300 k measured for issue 24); "
                       f"its bounded-memory route is a separate part of issue 24"}
    # the BRDF tables the changing view takes its transport from, built from scratch
    rec["tables"] = [_in_child(_table_build, path, fam) for fam in ("haar", "db3")]
    # D6 in bounded memory: the grouped entry route at the store's camera (orbit 0)
    rec["relight"]["d6_entry_kept"] = _in_child(_orbit, path, D6, frames, truth_sample, 0.0,
                                                15.0)
    for name, triple in (("orbit_haar", HAAR), ("orbit_d6", D6)):
        rec["relight"][name] = _in_child(_orbit, path, triple, frames, truth_sample,
                                         ORBIT_DEG, ORBIT_LIGHT_DEG)
    rec["loadavg_relight_start"] = load1
    rec["loadavg_end"] = os.getloadavg()
    sp = rec["relight"]["d6_interval_split"]
    split = "not run" if "not_run" in sp else \
        f"{sp['time_per_frame_s']:.3f} s split (rows kept, setup {sp['setup_s']:.1f} s)"
    print(f"n={n} P={pre['vertices']}: precompute {pre['run_s']:.0f} s "
          f"({pre['rays_per_s'] / 1e6:.2f} M rays/s, {pre['rays_per_cpu_s'] / 1e6:.2f} M per "
          f"CPU-s), store {pre['store_bytes'] / 2**20:.0f} MiB ({pre['codec']}), peak RSS client "
          f"{pre['peak_rss_client_bytes'] / 2**20:.0f} / worker "
          f"{pre['peak_rss_worker_bytes'] / 2**20:.0f} MiB; frame Haar "
          f"{rec['relight']['haar']['time_per_frame_s']:.3f} s streamed, "
          f"{rec['relight']['haar_kept']['time_per_frame_s']:.3f} s kept, D6 "
          f"{rec['relight']['d6_interval']['time_per_frame_s']:.3f} s streamed, {split}, "
          f"{rec['relight']['d6_entry_kept']['time_per_frame_s']:.3f} s entry (rows kept, "
          f"setup {rec['relight']['d6_entry_kept']['setup_s']:.1f} s, peak "
          f"{rec['relight']['d6_entry_kept']['peak_rss_bytes'] / 2**20:.0f} MiB); orbit Haar "
          f"{rec['relight']['orbit_haar']['time_per_frame_s']:.3f} s, D6 "
          f"{rec['relight']['orbit_d6']['time_per_frame_s']:.3f} s; "
          f"load {load0[0]:.1f} -> {rec['loadavg_end'][0]:.1f}", flush=True)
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


def _summary(points):
    """Per n: the measured series (one entry per size run, smallest first) and the ratios of
    peak RSS largest / smallest size.  Nothing is fitted or projected."""
    out = {}

    def get(p, route, key):
        r = p["relight"].get(route, {})
        return r.get(key)

    for n in sorted({p["n"] for p in points}):
        pts = sorted((p for p in points if p["n"] == n), key=lambda p: p["vertices"])
        P = [p["vertices"] for p in pts]
        pre = lambda k: [p["precompute"].get(k) for p in pts]  # noqa: E731
        series = {
            "precompute_run_s": pre("run_s"), "precompute_wall_s": pre("wall_s"),
            "precompute_cpu_s": pre("compute_cpu_s"), "client_cpu_s": pre("client_cpu_s"),
            "rays": pre("rays"), "rays_per_s": pre("rays_per_s"),
            "rays_per_cpu_s": pre("rays_per_cpu_s"), "store_bytes": pre("store_bytes"),
            "codec": pre("codec"),
            "peak_rss_client_bytes": pre("peak_rss_client_bytes"),
            "peak_rss_worker_bytes": pre("peak_rss_worker_bytes"),
        }
        for route in ("haar", "haar_kept", "d6_interval", "d6_interval_split",
                      "d6_entry_kept", "orbit_haar", "orbit_d6"):
            for key in ("time_per_frame_s", "read_s", "bilinear_s", "setup_s",
                        "peak_rss_bytes", "vertex_relative_l2", "table_bytes", "table_s"):
                series[f"{route}.{key}"] = [get(p, route, key) for p in pts]
        series["loadavg_start"] = [p.get("loadavg_start") for p in pts]
        series["loadavg_end"] = [p.get("loadavg_end") for p in pts]
        rss_keys = ("peak_rss_client_bytes", "peak_rss_worker_bytes", "haar.peak_rss_bytes",
                    "d6_interval.peak_rss_bytes", "haar_kept.peak_rss_bytes")
        flat = {k: max(series[k]) / min(series[k]) for k in rss_keys
                if len(P) > 1 and all(series[k])}
        rec = {"vertices": P, "series": series, "rss_ratio_largest_to_smallest": flat,
               "streamed_rss_flat_within_1_5x": all(
                   v <= 1.5 for k, v in flat.items() if k != "haar_kept.peak_rss_bytes")
               if flat else None}
        big = [p for p in pts if p["vertices"] >= 0.99 * TARGET_P]
        if big:
            f = big[-1]["relight"]["haar"]["time_per_frame_s"]
            rec["haar_streamed_at_300k_s"] = f
            rec["haar_streamed_within_1s_at_300k"] = f <= HAAR_STREAMED_TARGET_S
        else:
            rec["haar_streamed_at_300k_s"] = None
            rec["not_run"] = f"no size of >= {TARGET_P} vertices was run at n = {n}"
        out[str(n)] = rec
    return out


def _chart(points, summary, path):
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    fig = Figure(figsize=(11, 8), dpi=120)
    FigureCanvasAgg(fig)
    axes = fig.subplots(2, 2)
    colors = {32: "#1f77b4", 64: "#d62728"}
    nan = lambda v: np.array([np.nan if x is None else x for x in v], float)  # noqa: E731
    for n_key, rec in summary.items():
        n = int(n_key)
        c = colors.get(n, "#2ca02c")
        P = np.array(rec["vertices"]) / 1e3
        s = rec["series"]
        axes[0, 0].plot(P, s["precompute_run_s"], "o-", color=c, label=f"wall, n = {n}")
        axes[0, 0].plot(P, nan(s["precompute_cpu_s"]), "s--", color=c, alpha=0.7,
                        label=f"CPU of the workers, n = {n}")
        ax = axes[0, 1]
        for key, mk, lab in (("peak_rss_worker_bytes", "o-", "precompute worker"),
                             ("peak_rss_client_bytes", "s--", "precompute client"),
                             ("haar.peak_rss_bytes", "^-.", "relight Haar streamed"),
                             ("haar_kept.peak_rss_bytes", "x:", "relight Haar rows kept"),
                             ("d6_interval.peak_rss_bytes", "v:", "relight D6 streamed")):
            ax.plot(P, nan(s[key]) / 2**20, mk, color=c, alpha=0.8, label=f"{lab}, n = {n}")
        axes[1, 0].plot(P, np.array(s["store_bytes"]) / 2**20, "o-", color=c,
                        label=f"n = {n}, {s['codec'][-1]}")
        ax = axes[1, 1]
        for key, mk, lab in (("haar.time_per_frame_s", "o-", "Haar streamed"),
                             ("haar_kept.time_per_frame_s", "s:", "Haar, rows kept"),
                             ("d6_interval.time_per_frame_s", "^--", "D6 interval streamed"),
                             ("d6_interval_split.time_per_frame_s", "v-.",
                              "D6 interval split (rows kept)")):
            ax.plot(P, nan(s[key]), mk, color=c, label=f"{lab}, n = {n}")
    axes[1, 1].axhline(HAAR_STREAMED_TARGET_S, color="gray", linewidth=0.8,
                       label="1 s per frame (target at 300 k, streamed Haar)")
    titles = (("precompute time (s)", "precompute, 2 workers"),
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
    fig.suptitle("Knot scene at growing size: precompute on Dask into zarr, relight from it "
                 "(every point measured)", fontsize=11)
    fig.tight_layout()
    fig.savefig(path)


def _mib(b):
    return "–" if b is None else f"{b / 2**20:.0f}"


def _sec(t, digits=2):
    return "–" if t is None else f"{t:.{digits}f}"


def render_docs(doc, root=ROOT):
    """The generated blocks of docs/scale.md (``scale-table``, ``scale-claims``),
    docs/relighting.md (``scale-summary``) and README.md (``readme-scale``) from a scale.json
    document."""
    from _docblocks import replace_block

    rows = []
    for p in sorted(doc["points"], key=lambda p: (p["n"], p["vertices"])):
        pre, r = p["precompute"], p["relight"]
        sp = r.get("d6_interval_split", {})
        kept_d6 = "not run" if "not_run" in sp else \
            f"{_sec(sp.get('time_per_frame_s'), 3)} [{_sec(sp.get('setup_s'), 0)} s setup, " \
            f"{_mib(sp.get('peak_rss_bytes'))} MiB]"
        la0, la1 = p.get("loadavg_start"), p.get("loadavg_end")
        load = "–" if not la0 else f"{la0[0]:.1f} → {la1[0]:.1f}"
        if p.get("precompute_loadavg"):
            a, b = p["precompute_loadavg"]
            load = f"precompute {a[0]:.1f} → {b[0]:.1f} (earlier run), relight {load}"
        rows.append(
            f"| {p['n']} | {p['vertices']:,} | {_sec(pre['run_s'], 0)} / "
            f"{_sec(pre.get('compute_cpu_s'), 0)} | {pre['rays_per_s'] / 1e6:.2f} / "
            f"{(pre.get('rays_per_cpu_s') or 0) / 1e6:.2f} | {_mib(pre['store_bytes'])} "
            f"({pre.get('codec', 'zstd')}) | {_mib(pre['peak_rss_client_bytes'])} / "
            f"{_mib(pre['peak_rss_worker_bytes'])} | "
            f"{_sec(r['haar']['time_per_frame_s'], 3)} [{_sec(r['haar']['read_s'], 3)}] / "
            f"{_sec(r['haar_kept']['time_per_frame_s'], 3)} | "
            f"{_sec(r['d6_interval']['time_per_frame_s'], 3)} / {kept_d6} | "
            f"{_mib(r['haar']['peak_rss_bytes'])} / {_mib(r['haar_kept']['peak_rss_bytes'])} "
            f"/ {_mib(r['d6_interval']['peak_rss_bytes'])} | "
            f"{r['haar']['vertex_relative_l2']:.4f} / "
            f"{r['d6_interval']['vertex_relative_l2']:.4f} | {load} |")
    m = doc["machine"]
    table = "\n".join([
        f"Generated by `benchmarks/bench_scale.py` from `benchmarks/results/scale.json` "
        f"({_status(doc)}; "
        f"{m.get('cpu_count')} cores shared with other jobs: the load average over each "
        f"point is in its row; every row measured, nothing projected).",
        "",
        "| n | vertices | precompute wall / worker CPU (s) | M rays per wall s / per CPU s "
        "| store MiB (codec) | peak RSS precompute client / worker (MiB) "
        "| Haar frame (s): streamed [read wait] / rows kept "
        "| D6 interval frame (s): streamed / split, rows kept "
        "| relight peak RSS (MiB): Haar streamed / Haar kept / D6 streamed "
        "| rel. L2 error Haar / D6 (sampled truth) | load average start → end |",
        "|---|---|---|---|---|---|---|---|---|---|---|"] + rows)
    claims = []
    for n_key, rec in doc["summary"].items():
        ratios = ", ".join(f"{k.replace('.peak_rss_bytes', '')} {v:.2f}×"
                           for k, v in rec["rss_ratio_largest_to_smallest"].items())
        P = rec["vertices"]
        s = rec["series"]
        claims.append(
            f"* n = {n_key}, {P[0]:,} → {P[-1]:,} vertices: rays per wall second "
            f"{', '.join(f'{x / 1e6:.2f} M' for x in s['rays_per_s'])} (per worker CPU "
            f"second {', '.join(f'{(x or 0) / 1e6:.2f} M' for x in s['rays_per_cpu_s'])}); "
            f"peak RSS largest / smallest size: {ratios or 'one size only'}.")
        if rec.get("haar_streamed_at_300k_s") is not None:
            f = rec["haar_streamed_at_300k_s"]
            claims.append(f"* Haar streamed at {P[-1]:,} vertices: {f:.2f} s per frame "
                          f"({'within' if f <= HAAR_STREAMED_TARGET_S else 'over'} the 1 s "
                          f"target).")
        else:
            claims.append(f"* {rec['not_run']}: no 300 k figure (nothing is projected).")
    not_run = doc.get("not_run") or []
    claims += [f"* Not run: {x}" for x in not_run]
    replace_block(os.path.join(root, "docs", "scale.md"), "scale-table", table)
    dyn = render_dynamic(doc)
    replace_block(os.path.join(root, "docs", "scale.md"), "scale-dynamic", dyn)
    replace_block(os.path.join(root, "docs", "dynamic.md"), "dynamic-scale", dyn)
    replace_block(os.path.join(root, "docs", "scale.md"), "scale-claims", "\n".join(claims))
    bigs = _largest_per_n(doc["points"])
    if bigs:
        def at(p):
            pre, r = p["precompute"], p["relight"]
            text = (f"{p['vertices']:,} vertices at n = {p['n']}: precompute "
                    f"{pre['run_s'] / 60:.1f} min on 2 workers "
                    f"({pre['rays_per_s'] / 1e6:.2f} M rays per second, "
                    f"{(pre.get('rays_per_cpu_s') or 0) / 1e6:.2f} M per worker CPU second; "
                    f"{_pointload(p)}), store {pre['store_bytes'] / 2**20:.0f} MiB "
                    f"({pre.get('codec')}); Haar {r['haar']['time_per_frame_s']:.2f} s per "
                    f"frame streamed, {r['haar_kept']['time_per_frame_s']:.2f} s with the rows "
                    f"kept")
            if "d6_entry_kept" in r:
                e, oh, od = r["d6_entry_kept"], r["orbit_haar"], r["orbit_d6"]
                text += (f"; D6 by the grouped entry route {e['time_per_frame_s']:.2f} s "
                         f"(peak RSS {_mib(e['peak_rss_bytes'])} MiB, setup "
                         f"{e['setup_s']:.0f} s); camera and light changing every frame: Haar "
                         f"{oh['time_per_frame_s']:.2f} s, D6 {od['time_per_frame_s']:.2f} s")
            return text

        summary = ("Largest size measured at each face size (`benchmarks/results/scale.json`): "
                   + "; ".join(at(p) for p in bigs) + ".")
        replace_block(os.path.join(root, "docs", "relighting.md"), "scale-summary", summary)
        sizes = ", ".join(f"{p['vertices']:,} (n = {p['n']})"
                          for p in sorted(doc["points"], key=lambda p: (p["n"], p["vertices"])))
        readme = (f"  sizes {sizes} vertices; at " + "; at ".join(at(p) for p in bigs)
                  + " (see docs/scale.md for every size and ratio).")
        replace_block(os.path.join(root, "README.md"), "readme-scale", readme)


def render_dynamic(doc):
    """The table of the routes whose memory does not grow with per-vertex tables: D6 by the
    grouped entry route at the store's camera (issue 24, D6 in bounded memory) and the camera
    orbiting with the light turning (issue 21), Haar and D6, from the store's visibility rows
    and the BRDF tables."""
    rows = []
    for p in sorted(doc["points"], key=lambda p: (p["n"], p["vertices"])):
        r = p["relight"]
        if "orbit_haar" not in r:
            continue
        cells = []
        for key in ("d6_entry_kept", "orbit_haar", "orbit_d6"):
            x = r[key]
            worst = max(f["vertex_relative_l2"] for f in x["frames"])
            cells.append(f"{_sec(x['time_per_frame_s'], 3)} [{_sec(x['setup_s'], 1)} s setup, "
                         f"{_mib(x['peak_rss_bytes'])} MiB] {x['vertex_relative_l2']:.4f} / "
                         f"{worst:.4f}")
        if p.get("tables"):
            tables = "; ".join(
                f"{'D6' if t['family'] == 'db3' else 'Haar'} {t['entries']} entries, "
                f"{t['bytes'] / 2**20:.1f} MiB, built in {t['build_s']:.1f} s (peak "
                f"{_mib(t['peak_rss_bytes'])} MiB)" for t in p["tables"])
        else:
            tables = "; ".join(f"{name} {r[key]['table_bytes'] / 2**20:.1f} MiB, "
                               f"{r[key]['table_s']:.1f} s ({r[key]['table_source']})"
                               for name, key in (("D6 fixed camera", "d6_entry_kept"),
                                                 ("Haar orbit", "orbit_haar"),
                                                 ("D6 orbit", "orbit_d6")))
        la0, la1 = p.get("loadavg_relight_start"), p.get("loadavg_end")
        load = "–" if not la0 else f"{la0[0]:.1f} → {la1[0]:.1f}"
        rows.append(f"| {p['n']} | {p['vertices']:,} | " + " | ".join(cells)
                    + f" | {tables} | {load} |")
    if not rows:
        return "No point of scale.json was relit through the BRDF tables yet."
    return "\n".join([
        "Generated by `benchmarks/bench_scale.py` from `benchmarks/results/scale.json`: the "
        "store's visibility rows kept (Haar, 128 per vertex), the transport from the BRDF table "
        "(Phong s = 32, m = 16, smooth lookup) at each vertex's view, 128 lighting "
        f"coefficients, median of {doc['settings']['frames']} frames after an untimed warm-up, "
        "every route in its own process. *D6 entry, fixed camera*: the grouped entry route at "
        "the store's camera with the map turning 15° per frame (its memory does not grow with "
        "per-vertex tables, unlike the split route). *Orbit*: the camera turning "
        f"{ORBIT_DEG:.0f}° and the map {ORBIT_LIGHT_DEG:.0f}° per frame. Cells: time per frame "
        "(s) [setup: reading the rows, loading or building the table, the route's set-up; peak "
        "RSS of that process] median / worst frame error (relative L2 against the exact "
        "per-view pixel sum on the sampled vertices). The table's size and the time to load "
        "it from the store's `brdf-tables/` (or to build it: `built`) are in the next column.",
        "",
        "| n | vertices | D6 entry, fixed camera | orbit, Haar | orbit, D6 entry "
        "| BRDF tables (built from scratch, or: bytes, time to load or build (source)) "
        "| load average start → end |",
        "|---|---|---|---|---|---|---|"] + rows)


def _not_run(points):
    """The points issue 24 asks for that ``points`` (dicts with ``n`` and ``size``) lack."""
    have = {(p["n"], p["size"]) for p in points}
    return [f"{SIZES[size]} vertices at n = {n}" for n, size in PLAN + [(64, 316)]
            if (n, size) not in have]


def _largest_per_n(points):
    """The point with the most vertices at each face size, smallest n first."""
    best = {}
    for p in points:
        if p["n"] not in best or p["vertices"] > best[p["n"]]["vertices"]:
            best[p["n"]] = p
    return [best[n] for n in sorted(best)]


def _status(doc):
    if doc.get("merged_from"):
        return (f"points of {len(doc['merged_from'])} runs merged, the notes in the JSON say "
                f"how each ran")
    return "complete" if doc.get("complete") else "partial: the run was still going"


def _pointload(p):
    a, b = p.get("loadavg_start"), p.get("loadavg_end")
    if not a or not b:
        return "load average not recorded"
    if p.get("precompute_loadavg"):
        c, d = p["precompute_loadavg"]
        return (f"load average {c[0]:.1f} → {d[0]:.1f} over the precompute, {a[0]:.1f} → "
                f"{b[0]:.1f} over the relighting, 2 shared cores")
    return f"load average {a[0]:.1f} → {b[0]:.1f} over that point, 2 shared cores"


def _merge(paths, out):
    """One document from the points of several runs (each point as measured; a point of a
    later document replaces one of the same (n, size)), the first checks found, the load
    averages of all; the summary, chart and docs recomputed from the points."""
    import json

    docs = []
    for p in paths:
        with open(p, encoding="utf-8") as fh:
            docs.append(json.load(fh))
    points = {}
    for d in docs:
        for p in d["points"]:
            old = points.get((p["n"], p["size"]))
            if (old is not None and p["precompute"].get("reused_from_earlier_run")
                    and old["precompute"].get("digest") == p["precompute"].get("digest")):
                # relit again from the same store: the precompute's load is the earlier run's
                p = dict(p, precompute_loadavg=old.get("precompute_loadavg") or [
                    old.get("loadavg_start"), old.get("loadavg_relight_start")])
            points[(p["n"], p["size"])] = p
    pts = sorted(points.values(), key=lambda p: (p["n"], p["vertices"]))
    first = docs[0]
    summary = _summary(pts)
    doc = dict(first, points=pts, summary=summary,
               complete=all(d.get("complete") for d in docs),
               checks=next((d["checks"] for d in docs if d.get("checks")), None),
               merged_from=[{"path": os.path.relpath(p, ROOT), "complete": d.get("complete"),
                             "machine": d["machine"], "plan": d["settings"]["plan"]}
                            for p, d in zip(paths, docs)],
               not_run=_not_run(pts))
    doc["machine"] = dict(first["machine"],
                          loadavg_start=min((d["machine"]["loadavg_start"] for d in docs),
                                            key=lambda v: v[0]),
                          loadavg_now=docs[-1]["machine"]["loadavg_now"])
    fig = os.path.join("docs", "figures", "scale_growth.png")
    _chart(pts, summary, fig)
    write_json(out, doc)
    render_docs(doc)
    print(f"merged {len(pts)} points into {out}; rewrote the docs and {fig}")
    return 0


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true",
                    help="tiny scenes at n = 8 (checks the script; writes under /tmp)")
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--plan", default=None, metavar="N:SIZE,...",
                    help="points to run, e.g. 32:64,32:182,32:316 (face side : knot size; "
                         "default %s)" % ",".join(f"{n}:{s}" for n, s in PLAN))
    ap.add_argument("--d6-kept-max", type=int, default=D6_KEPT_MAX,
                    help="largest vertex count relit by D6 with the rows kept")
    ap.add_argument("--docs", action="store_true",
                    help="only rewrite the generated doc blocks from scale.json")
    ap.add_argument("--no-checks", action="store_true",
                    help="skip the serial / kill-and-resume checks")
    ap.add_argument("--out", default=None, metavar="JSON",
                    help="write the document here (default benchmarks/results/scale.json)")
    ap.add_argument("--merge", nargs="+", default=None, metavar="JSON",
                    help="only merge the points (and checks) of these documents, in order, "
                         "into --out (or scale.json) and rewrite the docs")
    ap.add_argument("--note", default=None, help="a note recorded with every point of this run")
    ap.add_argument("--stores", default=None, metavar="DIR",
                    help="keep each point's store (and its precompute record) in DIR instead "
                         "of a temporary folder")
    ap.add_argument("--reuse", action="store_true",
                    help="with --stores: a complete store of an earlier run there is relit "
                         "again, its precompute record (measured by that run) kept")
    args = ap.parse_args(argv)
    os.chdir(ROOT)
    sys.path.insert(0, os.path.join(ROOT, "benchmarks"))
    json_path = args.out or os.path.join("benchmarks", "results", "scale.json")
    if args.merge:
        return _merge(args.merge, json_path)
    if args.docs:
        import json
        with open(json_path, encoding="utf-8") as fh:
            render_docs(json.load(fh))
        print("rewrote the generated blocks of docs/scale.md and docs/relighting.md")
        return 0
    if args.quick:
        plan, check, frames, truth_sample = [(8, 8), (8, 16), (16, 8)], (8, 8), 2, 64
        out_dir = tempfile.mkdtemp(prefix="bench_scale_")
        json_path = os.path.join(out_dir, "scale.json")
        fig_path = os.path.join(out_dir, "scale_growth.png")
    else:
        plan = PLAN
        check, frames, truth_sample = (32, 32), 3, 512
        fig_path = os.path.join("docs", "figures", "scale_growth.png")
    if args.plan:
        plan = [tuple(int(v) for v in p.split(":")) for p in args.plan.split(",")]
    t0 = time.perf_counter()
    load0 = os.getloadavg()
    tmp = tempfile.mkdtemp(prefix="wt_scale_")
    if args.reuse and not args.stores:
        ap.error("--reuse needs --stores DIR")
    if args.stores:
        os.makedirs(args.stores, exist_ok=True)
    points, checks = [], None
    settings = {"scene": "knot", "envmap": "sky", "brdf": "glossy", **KW,
                "families": [list(f) for f in FAMILIES], "workers": args.workers,
                "l_budget": 128, "frames": frames, "truth_sample": truth_sample,
                "d6_kept_max": args.d6_kept_max,
                "plan": [{"n": n, "size": s} for n, s in plan],
                "checks_at": {"n": check[0], "size": check[1],
                              "chunk": 64 if args.quick else 512}}
    not_run = _not_run([{"n": n, "size": s} for n, s in plan])

    def save(final):
        summary = _summary(points)
        doc = {"issue": 24, "complete": final,
               "machine": {"cpu_count": os.cpu_count(), "loadavg_start": load0,
                           "loadavg_now": os.getloadavg(),
                           "note": "2 cores shared with other jobs: times are noisy; rays per "
                                   "CPU second change least with the load"},
               "settings": settings, "points": points, "checks": checks, "summary": summary,
               "not_run": not_run, "figure": fig_path, "wall_s": time.perf_counter() - t0}
        _chart(points, summary, fig_path)
        write_json(json_path, doc)
        if not args.quick:
            render_docs(doc)
        return doc

    try:
        if not args.no_checks:
            # the checks first, on a small scene: a local-cluster reference, serial, killed
            check_kw = dict(KW, chunk=64 if args.quick else 512)
            ref, path = _point(tmp, check[0], check[1], args.workers, 1, 64, False, check_kw)
            checks = _checks(tmp, check[0], check[1], ref["precompute"]["digest"],
                             args.workers, check_kw)
            checks["vertices"] = ref["vertices"]
            print(f"checks ({ref['vertices']} vertices, n = {check[0]}): serial identical "
                  f"{checks['serial']['identical']}, killed after "
                  f"{checks['kill']['chunks_done_when_killed']} chunks and resumed: identical "
                  f"{checks['kill']['identical']}", flush=True)
            for sub in ("serial", "killed", os.path.basename(path)):
                shutil.rmtree(os.path.join(tmp, sub), ignore_errors=True)
        for n, size in plan:
            rec, path = _point(args.stores or tmp, n, size, args.workers, frames,
                               truth_sample, True, d6_kept_max=args.d6_kept_max,
                               reuse=args.reuse)
            if args.note:
                rec["note"] = args.note
            points.append(rec)
            if not args.stores:
                shutil.rmtree(path, ignore_errors=True)
            save(False)
    finally:
        shutil.rmtree(tmp, ignore_errors=True)
    doc = save(True)
    print(f"wrote {json_path} and {fig_path} in {doc['wall_s']:.0f} s")
    return 0


if __name__ == "__main__":
    sys.exit(main())
