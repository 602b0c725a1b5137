"""Per-frame references at a changing view: the exact pixel sum and the table's own error.

* :func:`view_truth`: B_p = sum_x V_p[x] T_p[x](omega_o) L[x] with the exact transport of
  :func:`wavetensor.relight.transport` at each vertex's own view (the clamped cosine, no
  table), the ground truth of every frame;
* :func:`table_truth`: the same sum with T_p the *untruncated* table functions interpolated
  at the vertex (nothing else truncated): its distance to :func:`view_truth` is the table's
  part of the error (quantisation and interpolation), the rest is truncation.
"""
from __future__ import annotations

import numpy as np
import scipy.sparse as sp

from wavetensor._transforms import forward
from wavetensor.relight._brdf import transport
from wavetensor.relight._defaults import CHUNK_ELEMENTS
from wavetensor.relight._relighter import truncate_rows
from wavetensor.relight.dynamic._table import _lobe_functions

__all__ = ["view_truth", "table_truth", "encode_visibility"]


def _flat_light(L):
    L = np.asarray(L, dtype=np.float64)
    return L.reshape(-1, L.shape[-1]) if L.ndim == 4 else L.reshape(-1, 1)


def view_truth(V, normals, views, brdf, L, vertices=None):
    """Exact per-view pixel sums (P, C) for visibility pixels ``V`` (P, 6, n, n)."""
    V = np.asarray(V)
    P, n = V.shape[0], V.shape[-1]
    N = 6 * n * n
    Lf = _flat_light(L)
    idx = np.arange(P) if vertices is None else np.asarray(vertices, dtype=np.int64)
    out = np.empty((len(idx), Lf.shape[1]))
    step = max(1, CHUNK_ELEMENTS // N)
    for s in range(0, len(idx), step):
        rows = idx[s:s + step]
        T = transport(brdf, normals, views, n, vertices=rows).reshape(len(rows), N)
        out[s:s + len(rows)] = (V[rows].reshape(len(rows), N) * T) @ Lf
    return out


def table_truth(V, table, entries, weights, factors, L):
    """sum_x V_p T_p L with T_p = sum_k w sum_c n_c F_{e_k, c}, the table's functions not
    truncated (the table part of a frame's error)."""
    from wavetensor._ext import _relight_ext
    from wavetensor.relight._relighter import _csr64, _threads

    V = np.asarray(V)
    P, n = V.shape[0], V.shape[-1]
    N = 6 * n * n
    Lf = _flat_light(L)                                           # (N, H)
    H = Lf.shape[1]
    vrows = _csr64(sp.csr_array(V.reshape(P, N).astype(np.float64)))
    used, slots = np.unique(entries, return_inverse=True)
    slots = slots.reshape(entries.shape)
    out = np.zeros((P, H))
    step = max(1, (64 << 20) // (3 * H * N * 8))
    for s in range(0, len(used), step):
        F = _lobe_functions(table.params, table.axes[used[s:s + step]], n)    # (u, 3, N)
        G = np.ascontiguousarray(F.transpose(0, 2, 1)[:, :, :, None] * Lf[:, None, :])  # (u, N, 3, H)
        local = np.where((slots >= s) & (slots < s + step), slots - s, -1)
        _relight_ext.entry_gather(*vrows, np.ascontiguousarray(local, np.int64),
                                  np.ascontiguousarray(weights, np.float64),
                                  np.ascontiguousarray(factors, np.float64), G, out,
                                  _threads())
    return out


def encode_visibility(V, family="haar", budget=None, boundary="periodic", levels=None,
                      layout="nonstandard"):
    """Visibility pixels (P, 6, n, n) as truncated coefficient rows (P, N) CSR."""
    V = np.asarray(V)
    P, n = V.shape[0], V.shape[-1]
    N = 6 * n * n
    step = max(1, CHUNK_ELEMENTS // N)
    parts = []
    for s in range(0, P, step):
        c = forward(np.asarray(V[s:s + step], dtype=np.float64), family, shape=(6, n, n),
                    levels=levels, layout=layout, boundary=boundary)
        parts.append(truncate_rows(c, budget))
    if not parts:
        return sp.csr_array((0, N))
    return sp.csr_array(sp.vstack(parts, format="csr"))
