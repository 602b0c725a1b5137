"""The "split" relighting route: Haar visibility with a smooth, separable transport basis.

B_p = sum_x V_p(x) T_p(x) L~(x) (L~ the truncated lighting in pixels; discrete mode: the
identity sum_ijk C_ijk V_i T_j L_k = sum_x V(x) T(x) L~(x)).  V_p is split at a Haar level l0
(``split_level``) into V^c (the 4^l0 coarse functions of a face, constant on blocks of
w x w pixels, w = n / 2^l0) and V^f, and T_p after its K^2 coarsest functions
(``split_coarse = K``) into T^c and T^f.  Then

    B_p = sum_{i in V^c, j in T^c} V_i T_j D_ij  +  sum_x [V^f T + V T^f](x) L~(x)

* the first sum: one lookup per (i, j) pair in a small dense block D[f, i, j, c]
  (6 x 4^l0 x K^2 x 4 lanes), formed per frame from the lighting: the coarse transport
  functions are separable, uy(y) ux(x), so the block sums of t_j L~ over the w x w blocks take
  one pass over the lighting per distinct x-factor and one per function, and a Haar pyramid
  on the 2^l0 x 2^l0 grid of block sums gives D (C kernel ``wt_coarse_block``);
* the second: W_p = V^f T + V T^f is tabulated per vertex once, in pixels (V^f lives on the
  few blocks holding fine Haar functions, T^f on the few faces holding fine transport
  functions), and a frame costs one multiply-add per tabulated pixel against L~(x).

The kernel (``wt_split_groups``) visits one group per (vertex, face), ordered by face so that
one face's rows of D stay in cache, with every stream laid out in group order.  Nothing is
truncated or approximated: the result equals the factored contraction and the pixel-domain
sum to round-off.  ``split_level`` defaults to the level of least modelled time for the stored
rows (:func:`choose_level`).
"""
from __future__ import annotations

import numpy as np
import scipy.sparse as sp

from wavetensor._transforms import inverse

__all__ = ["SPLIT_COARSE", "split_plan", "split_relight", "split_costs", "factor_sets"]

#: Coarse transport functions per face axis kept dense by the ``"split"`` route.
SPLIT_COARSE = 16

#: Work arrays of the per-vertex tables are built in batches of at most this many numbers.
_BATCH_ELEMENTS = 2 ** 21


def _levels_of(local):
    """Haar level of nonstandard face-local indices (the scaling function counts as level 0:
    index < 4^l0 <=> level < l0 for l0 >= 1)."""
    local = np.asarray(local, dtype=np.int64)
    lev = np.zeros(local.shape, dtype=np.int64)
    nz = local > 0
    # 4^l <= local < 4^(l+1)  <=>  l = floor(log4(local)); exact with integer bit lengths
    lev[nz] = (np.frexp(local[nz].astype(np.float64))[1] - 1) // 2
    return lev


def _cells(local):
    """(level, row, column) of the dyadic cell of each nonstandard face-local Haar index."""
    lev = _levels_of(local)
    base = np.where(local > 0, 4 ** lev, 1)
    pos = np.where(local > 0, (local - base) % base, 0)
    side = 2 ** lev
    return lev, pos // side, pos % side


def coarse_order(K):
    """Nonstandard indices 0 .. K^2 - 1 of one face sorted by (level, Morton code of the
    position, type): a vertex's transport coefficients are clustered in space, so its
    lookups in a row of D fall into fewer cache lines than in the nonstandard order."""
    idx = np.arange(K * K)
    level = np.zeros(K * K, dtype=np.int64)
    for lv in range(1, K.bit_length()):
        level[idx >= 4 ** lv] = lv
    base = 4 ** level
    within = np.where(idx == 0, 0, idx - base)
    side = np.maximum(1, 2 ** level)
    typ = np.where(idx == 0, -1, within // (side * side))
    pos = np.where(idx == 0, 0, within % (side * side))
    ky, kx = np.divmod(pos, side)
    morton = np.zeros_like(idx)
    for bit in range(max(1, K.bit_length())):
        morton |= ((ky >> bit) & 1) << (2 * bit + 1) | ((kx >> bit) & 1) << (2 * bit)
    return np.lexsort((typ, morton, level))


def _coarse_functions(rl, K):
    """The K^2 coarsest transport functions of one face as separable factors
    ``uy[j](y) ux[j](x)`` (rank-1 splits of the basis images, checked)."""
    n, m, K2 = rl.n, rl.n * rl.n, K * K
    eye = np.zeros((K2, m))
    eye[np.arange(K2), np.arange(K2)] = 1.0
    img = inverse(eye, rl.families[1], shape=(n, n), levels=rl.levels, layout=rl.layout,
                  boundary=rl.boundary).reshape(K2, n, n)
    u, sv, vt = np.linalg.svd(img)
    if K2 and np.any(sv[:, 1] > 1e-11 * sv[:, 0]):
        raise ValueError(f"method='split': the coarse functions of {rl.families[1]!r} are "
                         f"not separable; use method='basis'")
    r = np.sqrt(sv[:, 0])
    return (np.ascontiguousarray(u[:, :, 0] * r[:, None]),
            np.ascontiguousarray(vt[:, 0, :] * r[:, None]))


def split_costs(rl, K=SPLIT_COARSE):
    """Counted work per frame of the split route at every ``split_level`` l0 = 1 .. log2 n:
    {l0: (pairs, pixels of the blocks holding fine V (the tables' V^f T part, an upper
    bound), block entries)} for the stored rows of ``rl``."""
    n, m = rl.n, rl.n * rl.n
    J = n.bit_length() - 1
    K = max(1, min(int(K), n))
    K2 = K * K
    vp, vi, _ = rl._rows64("V")
    tp, tj, _ = rl._rows64("T")
    P = vp.size - 1
    vrow = np.repeat(np.arange(P), np.diff(vp))
    trow = np.repeat(np.arange(P), np.diff(tp))
    tface, tlocal = np.divmod(tj, m)
    tc = tlocal < K2
    seg = np.bincount(trow[tc] * 6 + tface[tc], minlength=6 * P)
    vface, vlocal = np.divmod(vi, m)
    lev, ky, kx = _cells(vlocal)
    per = seg[vrow * 6 + vface]
    face_key = vrow * 6 + vface
    out = {}
    for l0 in range(1, J + 1):
        coarse = lev < l0
        fine = ~coarse
        sh = lev[fine] - l0
        blocks = np.unique((face_key[fine] << (2 * l0))
                           + ((ky[fine] >> sh) << l0) + (kx[fine] >> sh)).size
        out[l0] = (int(per[coarse].sum()), int(blocks * (n >> l0) ** 2),
                   6 * 4 ** l0 * K2 * 4)
    return out


def choose_level(costs):
    """The split level with the least modelled time per frame.  Weights measured on the
    knot-64 scene (``benchmarks/bench_speed.py``, one thread): a pair ~1.0-1.7 ns, a
    tabulated pixel ~1.4-2.0 ns (it streams 12 bytes of table), a block entry formed ~7 ns
    (two matrix passes and a Haar pyramid per entry group)."""
    return min(costs, key=lambda l0: (costs[l0][0] + 1.3 * costs[l0][1] + 5 * costs[l0][2] / 4,
                                      -l0))


def _csr_of(rows, P, sel, values):
    """CSR pointer over P vertices of the selected entries (already grouped by row)."""
    ptr = np.zeros(P + 1, dtype=np.int64)
    np.cumsum(np.bincount(rows[sel], minlength=P), out=ptr[1:])
    return ptr, np.ascontiguousarray(values)


def factor_sets(uy, ux):
    """The distinct 1-D factors of the separable coarse functions: (Fy, Fx, iy, ix, scale)
    with uy[j] (x) ux[j] = scale[j] Fy[iy[j]] (x) Fx[ix[j]] (unit-norm factors, sign fixed by a
    generic projection; a 2-D nonstandard basis has about 2 K distinct factors per axis for
    its K^2 coarse functions)."""
    probe = np.random.default_rng(0).standard_normal(uy.shape[1])

    def distinct(u):
        norm = np.linalg.norm(u, axis=1)
        f = u / np.where(norm > 0, norm, 1.0)[:, None]
        sign = np.where(f @ probe < 0, -1.0, 1.0)
        f = f * sign[:, None]
        _, first, inv = np.unique(np.round(f, 9), axis=0, return_index=True,
                                  return_inverse=True)
        return np.ascontiguousarray(f[first]), inv.ravel(), norm * sign

    Fy, iy, sy = distinct(uy)
    Fx, ix, sx = distinct(ux)
    return Fy, Fx, iy, ix, sy * sx


def _tcoarse_blocks(Cm, Fy, Fx, Y, X, s, w):
    """T's coarse part on w x w pixel blocks: Fy[:, block Y]^T C Fx[:, block X] for each
    block (C: the (ny, nx) factor coefficients of the block's face)."""
    ny, nx = Fy.shape[0], Fx.shape[0]
    FyT = Fy.reshape(ny, s, w).transpose(1, 2, 0)            # [Y, w, ny]
    FxB = Fx.reshape(nx, s, w).transpose(1, 0, 2)            # [X, nx, w]
    return np.matmul(FyT[Y], np.matmul(Cm, FxB[X]))          # (B, w, w)


def _pixel_tables(rl, vcoarse, plan):
    """Per vertex, the pixels x where W_p(x) = V_p^fine(x) T_p(x) + V_p^coarse(x) T_p^fine(x)
    is non-zero, and its values: every part of the product V_p T_p except coarse x coarse
    (which goes through D).  ``vcoarse`` marks V's stored entries below the split level; T's
    fine entries are those past the K^2 coarsest.  Returns (pointer, int32 global pixel index
    f n^2 + y n + x, float64 values), grouped by face within each vertex (a pixel can
    appear twice, once per part).

    V's fine part lives on blocks of w x w pixels (w = n / 2^l0): within a block it is the
    Haar synthesis of the fine coefficients inside it, on the w x w grid.  T's coarse part is
    evaluated on those blocks only, through the distinct separable factors; the few faces
    with fine T entries are evaluated whole (sparse basis rows) for both terms."""
    n, m = rl.n, rl.n * rl.n
    l0, K2 = plan["l0"], plan["K2"]
    s, w = 1 << l0, n >> l0
    vp, vi, vd = rl._rows64("V")
    tp, tj, td = rl._rows64("T")
    P = vp.size - 1
    Fy, Fx, iy, ix, scale = plan["factors"]
    ny, nx = Fy.shape[0], Fx.shape[0]
    slot_of = plan["slot_of"]                  # face-local coarse index -> D column (slot)
    vkey = np.repeat(np.arange(P, dtype=np.int64) * 6, np.diff(vp)) + vi // m
    tkey = np.repeat(np.arange(P, dtype=np.int64) * 6, np.diff(tp)) + tj // m
    vloc, tloc = vi % m, tj % m
    tfine = tloc >= K2

    def coarse_T(keys):
        """(len(keys), ny, nx) factor coefficients of T's coarse part on each (vertex, face)
        of the sorted ``keys``."""
        lo, hi = np.searchsorted(tkey, [keys[0], keys[-1] + 1])
        k = tkey[lo:hi]
        rows = np.searchsorted(keys, k)
        hit = (keys[np.minimum(rows, keys.size - 1)] == k) & ~tfine[lo:hi]
        j = slot_of[tloc[lo:hi][hit]]
        return np.bincount((rows[hit] * ny + iy[j]) * nx + ix[j],
                           weights=td[lo:hi][hit] * scale[j],
                           minlength=keys.size * ny * nx).reshape(keys.size, ny, nx)

    parts = []                                 # (global pixel key p * 6 m + f m + x, value)
    # 1. V^fine T on the blocks holding fine V entries
    fine = ~vcoarse
    if fine.any() and w >= 2:
        lev, ky, kx = _cells(vloc[fine])
        sh = lev - l0
        Y, X = ky >> sh, kx >> sh
        loc = 4 ** sh * ((vloc[fine] - 4 ** lev) // 4 ** lev + 1) \
            + ((ky - (Y << sh)) << sh) + (kx - (X << sh))
        bkey = (vkey[fine] * s + Y) * s + X
        order = np.argsort(bkey, kind="stable")
        bkey, loc, vals = bkey[order], loc[order], vd[fine][order]
        ublk, first = np.unique(bkey, return_index=True)
        first = np.append(first, bkey.size)
        bface = ublk // (s * s)
        fkeys = np.unique(bface)
        fstep = max(1, _BATCH_ELEMENTS // (8 * ny * nx))
        bstep = max(1, _BATCH_ELEMENTS // (w * w + ny * nx))
        for f0 in range(0, fkeys.size, fstep):
            fk = fkeys[f0:f0 + fstep]
            Cf = coarse_T(fk)
            lo_b, hi_b = np.searchsorted(bface, [fk[0], fk[-1] + 1])
            for b0 in range(lo_b, hi_b, bstep):
                b1 = min(hi_b, b0 + bstep)
                blk = ublk[b0:b1]
                e0, e1 = first[b0], first[b1]
                rows = np.repeat(np.arange(b1 - b0), np.diff(first[b0:b1 + 1]))
                Xb = np.zeros((b1 - b0, w * w))
                Xb[rows, loc[e0:e1]] = vals[e0:e1]
                vb = inverse(Xb, rl.families[0], shape=(w, w)).reshape(b1 - b0, w, w)
                pf = blk // (s * s)
                BY, BX = (blk // s) % s, blk % s
                tb = _tcoarse_blocks(Cf[np.searchsorted(fk, pf)], Fy, Fx, BY, BX, s, w)
                val = vb * tb
                yy = BY[:, None, None] * w + np.arange(w)[None, :, None]
                xx = BX[:, None, None] * w + np.arange(w)[None, None, :]
                gk = pf[:, None, None] * m + yy * n + xx
                nz = val != 0
                parts.append((gk[nz], val[nz]))
    # 2. the faces with fine T entries: V^fine T^fine + V^coarse T^fine, whole faces
    fkeys = np.unique(tkey[tfine])
    if fkeys.size:
        Wt = sp.csr_array(rl._sparse_basis(rl.families[1]))
        step = max(1, _BATCH_ELEMENTS // (2 * m))
        for k0 in range(0, fkeys.size, step):
            kb = fkeys[k0:k0 + step]
            lo, hi = np.searchsorted(tkey, [kb[0], kb[-1] + 1])
            sel = np.flatnonzero(tfine[lo:hi]) + lo
            rows = np.searchsorted(kb, tkey[sel])
            ok = kb[np.minimum(rows, kb.size - 1)] == tkey[sel]
            A = sp.csr_array((td[sel][ok], (rows[ok], tloc[sel][ok])), shape=(kb.size, m))
            tf_pix = (A @ Wt).toarray()
            lo, hi = np.searchsorted(vkey, [kb[0], kb[-1] + 1])
            rows = np.searchsorted(kb, vkey[lo:hi])
            ok = kb[np.minimum(rows, kb.size - 1)] == vkey[lo:hi]
            Xv = np.zeros((kb.size, m))
            Xv[rows[ok], vloc[lo:hi][ok]] = vd[lo:hi][ok]
            v_pix = inverse(Xv, rl.families[0], shape=(n, n)).reshape(kb.size, m)
            val = v_pix * tf_pix
            r, x = np.nonzero(val)
            parts.append((kb[r] * m + x, val[r, x]))
    if parts:
        gk = np.concatenate([p[0] for p in parts])
        gv = np.concatenate([p[1] for p in parts])
        # grouped by (vertex, face); a pixel of both parts is kept twice (the sum is linear)
        order = np.argsort(gk // m, kind="stable")
        gk, gv = gk[order], gv[order]
    else:
        gk, gv = np.zeros(0, np.int64), np.zeros(0)
    ptr = np.zeros(P + 1, dtype=np.int64)
    np.cumsum(np.bincount(gk // (6 * m), minlength=P), out=ptr[1:])
    return (ptr, np.ascontiguousarray((gk % (6 * m)).astype(np.int32)),
            np.ascontiguousarray(gv))


def split_plan(rl):
    """Everything of the split route that depends on the bases and the stored rows only
    (cached on the relighter): the split level, the separable coarse transport functions
    (as distinct 1-D factors), and one group per (vertex, face) holding its coarse V entries
    (as rows of D), its coarse T entries (as columns of D) and its tabulated pixels, laid out
    in group order."""
    Tc, Vc = rl.Tc, rl.Vc
    K_set = int(rl.__dict__.get("split_coarse", SPLIT_COARSE))
    l0_set = rl.__dict__.get("split_level")
    key = (id(Tc), Tc.nnz, id(Vc), Vc.nnz, K_set, l0_set)
    plan = rl.__dict__.get("_split")
    if plan is not None and plan["key"] == key:
        return plan
    n, m = rl.n, rl.n * rl.n
    J = n.bit_length() - 1
    K = max(1, min(K_set, n))
    K2 = K * K
    costs = split_costs(rl, K)
    P = rl.Vc.shape[0]
    l0 = choose_level(costs) if l0_set is None else int(l0_set)
    if not 1 <= l0 <= J:
        raise ValueError(f"split_level={l0}: use 1 .. {J} (log2 n) or None")
    R = 4 ** l0
    uy, ux = _coarse_functions(rl, K)
    order = coarse_order(K)
    uy, ux = np.ascontiguousarray(uy[order]), np.ascontiguousarray(ux[order])
    slot = np.empty(K2, dtype=np.int64)
    slot[order] = np.arange(K2)
    # T: coarse entries as codes face * K2 + slot (ascending within a row), fine as columns
    tp, tj, td = rl._rows64("T")
    tface, tlocal = np.divmod(tj, m)
    tcoarse = tlocal < K2
    trows = np.repeat(np.arange(P), np.diff(tp))
    code = tface[tcoarse] * K2 + slot[tlocal[tcoarse]]
    srt = np.lexsort((code, trows[tcoarse]))
    cp, cj = _csr_of(trows, P, tcoarse, code[srt].astype(np.int32))
    cd = np.ascontiguousarray(td[tcoarse][srt])
    # V: coarse entries (level < l0) renumbered as rows f * R + local of D
    vp, vi, vd = rl._rows64("V")
    vrows = np.repeat(np.arange(P), np.diff(vp))
    vface, vlocal = np.divmod(vi, m)
    vcoarse = vlocal < R
    vpc, vic = _csr_of(vrows, P, vcoarse, (vface * R + vlocal)[vcoarse])
    vdc = np.ascontiguousarray(vd[vcoarse])
    plan = dict(key=key, K=K, K2=K2, l0=l0, R=R, costs=costs,
                factors=factor_sets(uy, ux), slot_of=slot,
                fine_t=int(np.count_nonzero(~tcoarse)))
    pp, pj, pw = _pixel_tables(rl, vcoarse, plan)
    if vic.max(initial=0) >= 6 * R or cj.max(initial=0) >= 6 * K2 \
            or pj.max(initial=0) >= 6 * m:
        raise AssertionError("split plan: an index is out of range")      # never expected
    groups = _groups(P, vpc, vic // R, cp, cj // K2, pp, pj // m)
    gv, gt, gx = groups.pop("v_gather"), groups.pop("t_gather"), groups.pop("x_gather")
    plan.update(groups, g_vi=vic[gv].astype(np.int32), g_vd=vdc[gv],
                g_cj=(cj[gt] % K2).astype(np.int32), g_cd=cd[gt], g_pw=pw[gx],
                stored_pixels=int(pj.size), P=P)
    # pixels renumbered into the blocked layout of the lighting (each w x w block of the split
    # level contiguous), sorted within each group: a block of fine visibility is one run
    pix = _blocked(pj[gx], n, l0)
    gx_ = plan.pop("gx")
    grp = np.repeat(np.arange(gx_.shape[0]), gx_[:, 1] - gx_[:, 0])
    srt = np.lexsort((pix, grp))
    plan["g_pw"] = plan["g_pw"][srt]
    plan.update(_runs(pix[srt], gx_))
    rl._split = plan
    return plan


def _blocked(pix, n, l0):
    """Global pixel indices f n^2 + y n + x in the blocked layout of :func:`blocked_lighting`."""
    m, s, w = n * n, 1 << l0, n >> l0
    f, r = np.divmod(pix, m)
    y, x = np.divmod(r, n)
    (Y, yy), (X, xx) = np.divmod(y, w), np.divmod(x, w)
    return f * m + ((Y * s + X) * w + yy) * w + xx


def blocked_lighting(Lpix, l0):
    """(C, 6, n, n) pixel lighting as (6 n^2, 4) lanes in the blocked layout: face-major, the
    2^l0 x 2^l0 blocks of w x w pixels row by row, each block row-major."""
    C, _, n, _ = Lpix.shape
    s, w = 1 << l0, n >> l0
    L4 = np.zeros((6, s, s, w, w, 4))
    L4[..., :C] = Lpix.reshape(C, 6, s, w, s, w).transpose(1, 2, 4, 3, 5, 0)
    return L4.reshape(6 * n * n, 4)


def _runs(pix, ranges):
    """Runs of consecutive pixel indices within each group's range of ``pix``: (start pixel,
    length, offset of the first value; one more offset at the end) and each group's range of
    runs."""
    G = ranges.shape[0]
    new = np.ones(pix.size, dtype=bool)
    if pix.size:
        new[1:] = pix[1:] != pix[:-1] + 1
        starts = ranges[:, 0][ranges[:, 1] > ranges[:, 0]]
        new[starts] = True
    first = np.flatnonzero(new)
    rw = np.concatenate([first, [pix.size]]).astype(np.int64)
    # runs per group: the runs whose first pixel lies in the group's range
    gr = np.stack([np.searchsorted(first, ranges[:, 0]), np.searchsorted(first, ranges[:, 1])],
                  axis=1) if G else np.zeros((0, 2), dtype=np.int64)
    return dict(g_rs=pix[first].astype(np.int32), g_rl=np.diff(rw).astype(np.int32), g_rw=rw,
                gr=np.ascontiguousarray(gr, dtype=np.int64))


def _groups(P, vptr, vface, tptr, tface, xptr, xface):
    """One group per (vertex, face) with coarse pairs or tabulated pixels on that face,
    ordered by face then vertex.  Returns the groups' vertex and face, and for each of the
    three streams (coarse V entries, coarse T entries, pixels) the gather that lays it out in
    group order (so that the kernel reads every stream front to back) and the groups'
    (start, end) ranges in it."""
    def ranges(ptr, face):
        key = np.repeat(np.arange(P, dtype=np.int64) * 6, np.diff(ptr)) + face
        cnt = np.bincount(key, minlength=6 * P)
        start = np.zeros(6 * P + 1, dtype=np.int64)
        np.cumsum(cnt, out=start[1:])
        return start, cnt
    sv, nv = ranges(vptr, vface)
    st, nt = ranges(tptr, tface)
    sx, nx = ranges(xptr, xface)
    keep = np.flatnonzero(((nv > 0) & (nt > 0)) | (nx > 0))
    vert, face = np.divmod(keep, 6)
    order = np.lexsort((vert, face))
    keep, vert, face = keep[order], vert[order], face[order]

    def layout(start, cnt):
        c = cnt[keep]
        new = np.zeros(keep.size + 1, dtype=np.int64)
        np.cumsum(c, out=new[1:])
        gather = np.repeat(start[keep] - new[:-1], c) + np.arange(new[-1], dtype=np.int64)
        return gather, np.ascontiguousarray(np.stack([new[:-1], new[1:]], axis=1))
    out = dict(gvert=vert, gface=np.ascontiguousarray(face))
    for name, (start, cnt) in (("v", (sv, nv)), ("t", (st, nt)), ("x", (sx, nx))):
        out[name + "_gather"], out["g" + name] = layout(start, cnt)
    return out


def split_relight(rl, Lpix, method="split"):
    """out (P, C) of the split route for the pixel lighting ``Lpix`` (C, 6, n, n); returns
    (out, timing details)."""
    import time

    from wavetensor._ext import _relight_ext
    from wavetensor.relight._relighter import _threads

    plan = split_plan(rl)
    C = Lpix.shape[0]
    if C > 4:
        raise ValueError(f"method={method!r} takes at most 4 lighting channels, got {C}")
    t0 = time.perf_counter()
    threads = _threads()
    L4 = blocked_lighting(Lpix, plan["l0"])
    D = np.empty((6, plan["R"], plan["K2"], 4))
    Fy, Fx, iy, ix, scale = plan["factors"]
    _relight_ext.coarse_block(L4, rl.n, plan["l0"], Fy, Fx, iy, ix, scale, D, threads)
    t1 = time.perf_counter()
    P = plan["P"]
    G = plan["gface"].size
    res = np.empty((G, 4))
    work = _relight_ext.split_groups(plan["gv"], plan["gt"], plan["gr"],
                                     plan["g_vi"], plan["g_vd"], plan["g_cj"], plan["g_cd"],
                                     plan["g_rs"], plan["g_rl"], plan["g_rw"], plan["g_pw"], D,
                                     L4, res, threads)
    out = np.empty((P, C))
    for c in range(C):
        out[:, c] = np.bincount(plan["gvert"], weights=res[:, c], minlength=P)
    t2 = time.perf_counter()
    return out, {"form_s": t1 - t0, "pairs_s": t2 - t1, "pairs": work,
                 "nnz_M": int(D.size // 4), "coarse": plan["K"],
                 "split_level": plan["l0"], "fine_transport_entries": plan["fine_t"],
                 "stored_pixels_per_vertex": plan["stored_pixels"] / max(1, P)}
