"""What ``wavetensor relight`` prints (without ``--json``): one function per kind of run."""
from __future__ import annotations

from wavetensor.relight._inputs import budget_label

__all__ = ["print_adaptive", "print_relight", "print_store"]


def print_store(doc):
    """The table of ``wavetensor relight --store``."""
    t = doc["truth"]
    print(f"{doc['scene']} (store {doc['store']}): {doc['vertices']} vertices, n = {doc['n']}, "
          f"families {','.join(doc['families'])} ({doc['method']}, {doc['boundary']}); truth "
          f"on {t['count']} vertices ({t['vertices']})")
    print(f"{'l-budget':>9}  {'vertex L2':>9}  {'s/frame':>8}  {'read s':>7}")
    for r in doc["results"]:
        print(f"{budget_label(r['l_budget']):>9}  {r['vertex_relative_l2']:9.4g}  "
              f"{r['time_per_frame_s']:8.3f}  {r['read_s']:7.3f}")
    print(f"wrote {doc['metrics']}")


def print_adaptive(doc):
    """The chosen and the fixed model of ``relight --target-error``."""
    for label, key in (("chosen", "chosen"), ("fixed ", "fixed_default")):
        m = doc[key]
        print(f"{label}: {m['description']}")
        print(f"        error {m['error']:.4g} (target {doc['target_error']:g}), "
              f"{m['time_per_frame_s'] * 1e3:.1f} ms/frame, {m['stored_per_vertex']:.0f} "
              f"numbers per vertex, {m['memory_bytes'] / 2**20:.1f} MiB, tensor branches "
              f"computed {m['branches_computed']}/{m['branches_registered']}")
    print(f"wrote {doc['adaptive']}")


def print_relight(doc):
    """The table of ``wavetensor relight``."""
    print(f"{doc['scene']}: {doc['vertices']} vertices, n = {doc['n']}, {doc['envmap']} map, "
          f"families {','.join(doc['families'])} ({doc['method']}, {doc['boundary']}), "
          f"{doc['stored_per_vertex']:.0f} numbers stored per vertex")
    print(f"{'l-budget':>9}  {'rel. L2':>9}  {'PSNR dB':>8}  {'SSIM':>6}  {'s/frame':>8}")
    for r in doc["results"]:
        ps = "inf" if r["psnr"] is None else f"{r['psnr']:.2f}"
        print(f"{budget_label(r['l_budget']):>9}  {r['relative_l2']:9.4g}  {ps:>8}  "
              f"{r['ssim']:6.4f}  {r['time_per_frame_s']:8.3f}")
    print(f"wrote {doc['metrics']} and the ground_truth / relit_l* views (.exr, .png)")
