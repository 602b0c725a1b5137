"""Structural and numerical checks of a cache entry's arrays, before any C kernel sees them.

The cache's SHA-256 checksum detects accidental damage only: anyone who can write to the
cache folder can also recompute it.  So every entry is treated as untrusted input and
checked here, in Python, against what its own parameters imply (docs/cache.md):

* every array has exactly the dtype and number of dimensions the writer uses, and float
  arrays hold finite values only;
* the branch table: every key has ``d`` items, sorted, with family index, kind and level
  in range; ``scales`` and ``anchors`` follow from the keys; offsets start at 0, never
  decrease and end at the entry count; every translation lies in ``0 .. n/2^scale - 1``
  with the anchor's at 0; every kept value exceeds the drop threshold, which must equal
  ``tol * scale_bound`` of the parameters;
* the block combinations (when stored): exactly the block tuples of the layout, in order,
  each referencing existing branches through a permutation that maps every factor to the
  item its block requires, with the starts and multipliers of that block (interval entries
  too: their items are the tagged item families, their blocks the same);
* the values: a randomised identity (Freivalds' trick) per branch in discrete mode --
  ``Σ_e v_e Π_q a_q[t_eq] = Σ_x g_A(x) Π_q (a_q ⊛ g_q)(x)`` for fresh random vectors
  ``a_q`` -- which any changed, duplicated or moved value fails unless the change is below
  the pruning threshold; in continuous mode the same identity with the connection stencil
  (above :data:`CONTINUOUS_WORK` a random subset of the branches); for the explicit
  (interval) branches ``Σ_t v_t Π_q a_q[t_q] = Σ_x Π_q (W_q^T a_q)(x)`` with a random
  vector on every factor (:func:`_check_values_explicit`).

Every check raises ``ValueError`` naming the array and what is wrong.
"""
from __future__ import annotations

import secrets
from functools import lru_cache

import numpy as np

from wavetensor._blocks import (
    INTERVAL_TAG,
    blocks_1d,
    blocks_2d_nonstandard,
    item_family,
    item_rows,
    prototype,
)

__all__ = ["check_entry"]

EPS = float(np.finfo(np.float64).eps)

_I32, _I64, _F64 = np.dtype(np.int32), np.dtype(np.int64), np.dtype(np.float64)
# key -> (dtype kind or exact dtype, ndim)
_SPEC = {
    "table/n": (_I64, 0), "table/mode": ("U", 0), "table/drop": (_F64, 0),
    "table/factor": (_F64, 0), "table/stats_names": ("U", 1), "table/stats_values": (_F64, 1),
    "branch/families": ("U", 1), "branch/keys": (_I32, 2), "branch/key_offsets": (_I64, 1),
    "branch/trans": (_I32, 2), "branch/vals": (_F64, 1), "branch/offsets": (_I64, 1),
    "branch/scales": (_I32, 2), "branch/anchors": (_I32, 1), "branch/dropped": (_F64, 1),
    "combos/d": (_I64, 0), "levels/blocks_1d": (_I64, 2), "levels/block_starts": (_I64, 1),
}
_COMBO_1 = ("rbranch", "cbranch")
_COMBO_2 = ("rperm", "cperm", "rstart", "mult", "cstart", "blocks")
for _name in _COMBO_1:
    _SPEC[f"combos/{_name}"] = (_I32, 1)
for _name in _COMBO_2:
    _SPEC[f"combos/{_name}"] = (_I32, 2)
_REQUIRED = [k for k in _SPEC if k.startswith(("table/", "branch/"))] + ["levels/blocks_1d"]


def _fail(message):
    raise ValueError(message)


def _check_types(arrays):
    for key, a in arrays.items():
        if not isinstance(a, np.ndarray) or a.dtype.hasobject or a.dtype.kind not in "biufU":
            _fail(f"{key} has dtype {getattr(a, 'dtype', type(a))}, not a plain number or "
                  f"string array")
        if a.dtype.kind == "f" and a.size and not np.all(np.isfinite(a)):
            _fail(f"{key} holds NaN or infinite values")
    for key in _REQUIRED:
        if key not in arrays:
            _fail(f"{key} is missing")
    for key, (dtype, ndim) in _SPEC.items():
        if key not in arrays:
            continue
        a = arrays[key]
        ok = a.dtype.kind == "U" if dtype == "U" else a.dtype == dtype
        if not ok or a.ndim != ndim:
            want = "str" if dtype == "U" else str(dtype)
            _fail(f"{key} is {a.dtype} with {a.ndim} dimensions; the writer stores {want} "
                  f"with {ndim}")


def _check_table(arrays, params, drop_expected):
    d = len(params["families"])
    n = int(params["shape"][-1])
    levels = int(params["levels"])
    if int(arrays["table/n"]) != n:
        _fail(f"table/n = {int(arrays['table/n'])}, the parameters say {n}")
    if str(arrays["table/mode"]) != params["mode"]:
        _fail("table/mode differs from the parameters")
    if drop_expected is not None and float(arrays["table/drop"]) != drop_expected:
        _fail(f"table/drop = {float(arrays['table/drop'])!r}, the parameters imply "
              f"{drop_expected!r}")
    stats = arrays["table/stats_values"]
    if stats.shape != arrays["table/stats_names"].shape or np.any(stats < 0):
        _fail("table/stats_values does not match table/stats_names or is negative")
    fams = [str(f) for f in arrays["branch/families"]]
    # the engine's item families: "db3:interval" on the interval (Haar stays "haar")
    boundary = params.get("boundary", "periodic")
    allowed = {item_family(f, boundary) for f in params["families"]}
    if fams != sorted(set(fams)) or not set(fams) <= allowed:
        _fail("branch/families is not a sorted subset of the entry's families")
    anchors = arrays["branch/anchors"]
    nb = anchors.size
    keys, koff = arrays["branch/keys"], arrays["branch/key_offsets"]
    if keys.shape != (nb * d, 3) or not np.array_equal(koff, np.arange(nb + 1) * d):
        _fail(f"branch/keys {keys.shape} and branch/key_offsets do not give {nb} keys of "
              f"{d} items")
    K = keys.reshape(nb, d, 3).astype(np.int64)
    if nb:
        if K[..., 0].min() < 0 or K[..., 0].max() >= len(fams):
            _fail("branch/keys holds a family index out of range")
        if not np.isin(K[..., 1], (0, 1)).all():
            _fail("branch/keys holds a kind other than 0 (scaling) and 1 (wavelet)")
        if K[..., 2].min() < 0 or K[..., 2].max() > levels or np.any((K[..., 1] == 1)
                                                                     & (K[..., 2] < 1)):
            _fail(f"branch/keys holds a level outside 0..{levels}")
        code = (K[..., 0] * 2 + K[..., 1]) * (levels + 1) + K[..., 2]
        if np.any(np.diff(code, axis=1) < 0):
            _fail("branch/keys holds a key whose items are not sorted")
        if np.unique(code, axis=0).shape[0] != nb:
            _fail("branch/keys holds the same key twice")
    scales = arrays["branch/scales"]
    if scales.shape != (nb, d) or not np.array_equal(scales, K[..., 2]):
        _fail("branch/scales does not follow from the keys' levels")
    # Branches holding an interval item are tabulated explicitly (anchor -1, nothing
    # slides); every other branch is anchored at its coarsest item.
    explicit = np.array([fams[i].endswith(INTERVAL_TAG) for i in range(len(fams))], bool)
    explicit = explicit[K[..., 0]].any(axis=1) if nb else np.zeros(0, bool)
    expected = np.where(explicit, -1, np.argmax(K[..., 2], axis=1)) if nb else anchors
    if nb and not np.array_equal(anchors, expected):
        _fail("branch/anchors is not the coarsest item of each sliding key (or -1 for an "
              "explicit one)")
    vals, trans, off = arrays["branch/vals"], arrays["branch/trans"], arrays["branch/offsets"]
    ne = vals.size
    if off.shape != (nb + 1,) or off[0] != 0 or off[-1] != ne or np.any(np.diff(off) < 0):
        _fail(f"branch/offsets does not run from 0 to the {ne} entries without decreasing")
    if trans.shape != (ne, d):
        _fail(f"branch/trans has shape {trans.shape}, expected ({ne}, {d})")
    if "branch/dropped" in arrays and (arrays["branch/dropped"].shape != (nb,)
                                       or np.any(arrays["branch/dropped"] < 0)):
        _fail("branch/dropped does not hold one non-negative value per branch")
    if ne:
        owner = np.repeat(np.arange(nb), np.diff(off))
        lim = (np.int64(n) >> scales.astype(np.int64))[owner]
        if np.any(trans < 0) or np.any(trans >= lim):
            _fail("branch/trans holds a translation outside 0 .. n/2^scale - 1")
        slid = anchors[owner] >= 0
        if np.any(trans[np.arange(ne)[slid], anchors[owner][slid]] != 0):
            _fail("branch/trans holds an anchor translation other than 0")
        if np.any(np.abs(vals) <= float(arrays["table/drop"])):
            _fail("branch/vals holds a value at or below the drop threshold")
    return fams, K


def _expected_combos(params, famidx):
    """Per combination and factor: the row/column items, rstart, mult, cstart (vectorised)."""
    d = len(params["families"])
    grid, levels, layout = params["shape"], int(params["levels"]), params["layout"]
    n = int(grid[-1])
    fi = np.asarray(famidx, dtype=np.int64)
    if len(grid) == 1 or layout == "standard":
        b1 = np.array(blocks_1d(levels, n), dtype=np.int64)     # kind, level, start, count
        nb1 = len(b1)
        nblocks = nb1 if len(grid) == 1 else nb1 * nb1
    else:
        b2 = blocks_2d_nonstandard(levels, n)
        nblocks = len(b2)
    if len(grid) >= 2 and layout == "standard":
        # for each row tuple (itertools.product order), every column tuple
        tup = np.indices((nb1,) * d).reshape(d, -1).T
        r = np.repeat(tup, len(tup), axis=0)
        c = np.tile(tup, (len(tup), 1))
        blocks = r * nb1 + c
        f = np.broadcast_to(fi, blocks.shape)
        row = np.stack([f, b1[r, 0], b1[r, 1]], -1)
        col = np.stack([f, b1[c, 0], b1[c, 1]], -1)
        return blocks, row, col, b1[r, 2], np.full_like(blocks, n), b1[c, 2]
    blocks = np.indices((nblocks,) * d).reshape(d, -1).T        # itertools.product order
    if len(grid) == 1:
        row = np.stack([np.broadcast_to(fi, blocks.shape), b1[blocks, 0], b1[blocks, 1]], -1)
        return blocks, row, None, b1[blocks, 2], np.ones_like(blocks), np.zeros_like(blocks)
    t = np.array([(b.row_kind, b.col_kind, b.level, b.start, b.side) for b in b2], np.int64)
    f = np.broadcast_to(fi, blocks.shape)
    row = np.stack([f, t[blocks, 0], t[blocks, 2]], -1)
    col = np.stack([f, t[blocks, 1], t[blocks, 2]], -1)
    return blocks, row, col, np.zeros_like(blocks), t[blocks, 4], t[blocks, 3]


def _is_perm(p, d):
    return p.shape[1] == d and np.array_equal(np.sort(p, axis=1),
                                              np.broadcast_to(np.arange(d), p.shape))


def _check_combos(arrays, params, fams, K):
    d = len(params["families"])
    if int(arrays["combos/d"]) != d:
        _fail(f"combos/d = {int(arrays['combos/d'])}, the entry has {d} factors")
    c = {name: arrays[f"combos/{name}"].astype(np.int64) for name in _COMBO_1 + _COMBO_2}
    count = c["rbranch"].shape[0]
    for name, a in c.items():
        if a.shape[0] != count or (a.ndim == 2 and a.shape[1] != d):
            _fail(f"combos/{name} has shape {a.shape}, expected ({count}{', %d' % d if a.ndim == 2 else ''})")
    nb = K.shape[0]
    one_d = len(params["shape"]) == 1
    if count and (c["rbranch"].min() < 0 or c["rbranch"].max() >= nb):
        _fail("combos/rbranch references a branch the table lacks")
    if one_d:
        if np.any(c["cbranch"] != -1) or np.any(c["cperm"] != 0):
            _fail("combos/cbranch or combos/cperm is set on a 1-D grid")
    elif count and (c["cbranch"].min() < 0 or c["cbranch"].max() >= nb):
        _fail("combos/cbranch references a branch the table lacks")
    if not _is_perm(c["rperm"], d) or (not one_d and not _is_perm(c["cperm"], d)):
        _fail("combos/rperm or combos/cperm holds a row that is not a permutation")
    # the items the blocks require are the engine's item families ("db3:interval" on the
    # interval, Haar stays "haar"): the same block, start and multiplier tables either way
    boundary = params.get("boundary", "periodic")
    spec = [item_family(f, boundary) for f in params["families"]]
    famidx = [fams.index(f) if f in fams else -1 for f in spec]
    blocks, row, col, rstart, mult, cstart = _expected_combos(params, famidx)
    if c["blocks"].shape != blocks.shape or not np.array_equal(c["blocks"], blocks):
        _fail("combos/blocks is not the list of the layout's block tuples")
    for name, want in (("rstart", rstart), ("mult", mult), ("cstart", cstart)):
        if not np.array_equal(c[name], want):
            _fail(f"combos/{name} differs from what the blocks require")
    got = K[c["rbranch"][:, None], c["rperm"]]
    if not np.array_equal(got, row):
        _fail("combos/rbranch or combos/rperm maps a factor to the wrong item")
    if col is not None:
        got = K[c["cbranch"][:, None], c["cperm"]]
        if not np.array_equal(got, col):
            _fail("combos/cbranch or combos/cperm maps a factor to the wrong item")


def _check_levels(arrays, params):
    grid, levels = params["shape"], int(params["levels"])
    n = int(grid[-1])
    want = np.array(blocks_1d(levels, n), dtype=np.int64).reshape(-1, 4)
    if not np.array_equal(arrays["levels/blocks_1d"], want):
        _fail("levels/blocks_1d differs from the canonical blocks of the parameters")
    if "levels/block_starts" in arrays:
        if len(grid) >= 2 and params["layout"] != "standard":
            starts = [b.start for b in blocks_2d_nonstandard(levels, n)]
        else:
            starts = [b[2] for b in blocks_1d(levels, n)]
        if not np.array_equal(arrays["levels/block_starts"], np.asarray(starts, np.int64)):
            _fail("levels/block_starts differs from the canonical block starts")


@lru_cache(maxsize=4096)
def _spectra(family, kind, level, n):
    g = prototype(family, kind, level, n)
    return np.fft.rfft(g), np.fft.rfft(np.abs(g))


def _weighted(fams, K, b, A, n, rng, trans_b):
    """Random weights per non-anchor factor: (entry weights, G_q, |G|_q per factor, l1)."""
    weight = np.ones(trans_b.shape[0])
    G, Gabs, l1 = [], [], 1.0
    for q in range(K.shape[1]):
        fam, kind, lev = fams[K[b, q, 0]], int(K[b, q, 1]), int(K[b, q, 2])
        if q == A:
            g = prototype(fam, kind, lev, n)
            G.append(g)
            Gabs.append(np.abs(g))
            continue
        a = rng.standard_normal(n >> lev)
        weight *= a[trans_b[:, q]]
        u = np.zeros(n)
        u[:: 1 << lev] = a
        ua = np.zeros(n)
        ua[:: 1 << lev] = np.abs(a)
        spec, spec_abs = _spectra(fam, kind, lev, n)
        G.append(np.fft.irfft(np.fft.rfft(u) * spec, n))
        Gabs.append(np.fft.irfft(np.fft.rfft(ua) * spec_abs, n))
        l1 *= float(np.abs(a).sum())
    return weight, G, Gabs, l1


#: Largest stencil terms x samples x factors checked per entry in continuous mode; above it
#: a random subset of branches is checked (the rest, and their cost, are left out).
CONTINUOUS_WORK = 2e8


#: Elements (branches x samples) per batch of the vectorised discrete check.
_BATCH_ELEMENTS = 1 << 21


def _check_values_discrete(arrays, fams, K, n, rng):
    """The discrete identity for many branches at once (batched FFTs; same maths as
    :func:`_check_values`)."""
    vals, trans, off = arrays["branch/vals"], arrays["branch/trans"], arrays["branch/offsets"]
    anchors = arrays["branch/anchors"].astype(np.int64)
    drop = float(arrays["table/drop"])
    nb, d = K.shape[0], K.shape[1]
    J = n.bit_length() - 1
    counts = np.diff(off)
    owner = np.repeat(np.arange(nb), counts)
    step = max(1, _BATCH_ELEMENTS // n)
    items = {}
    for b in range(nb):
        for q in range(d):
            items.setdefault((int(K[b, q, 0]), int(K[b, q, 1]), int(K[b, q, 2])), None)
    index = {it: i for i, it in enumerate(items)}
    protos = np.stack([prototype(fams[f], k, lev, n) for f, k, lev in items])
    spec = np.fft.rfft(protos, axis=1)
    spec_abs = np.fft.rfft(np.abs(protos), axis=1)
    item_of = np.array([[index[(int(K[b, q, 0]), int(K[b, q, 1]), int(K[b, q, 2]))]
                         for q in range(d)] for b in range(nb)], dtype=np.int64).reshape(nb, d)
    weight = np.ones(vals.size)
    lhs = np.zeros(nb)
    rhs, rhs_abs, l1 = np.zeros(nb), np.zeros(nb), np.ones(nb)
    for lo in range(0, nb, step):
        hi = min(nb, lo + step)
        bs = np.arange(lo, hi)
        prod = np.ones((hi - lo, n))
        prod_abs = np.ones((hi - lo, n))
        e_lo, e_hi = int(off[lo]), int(off[hi])
        w = np.ones(e_hi - e_lo)
        own = owner[e_lo:e_hi] - lo
        for q in range(d):
            lev = K[bs, q, 2].astype(np.int64)
            is_anchor = anchors[bs] == q
            a = rng.standard_normal((hi - lo, n))
            # keep translations t < n >> lev only; the anchor's weight is the unit impulse
            t_of_x = np.arange(n)[None, :]
            keep = (t_of_x < (n >> lev)[:, None])
            a = np.where(keep, a, 0.0)
            a[is_anchor] = 0.0
            a[is_anchor, 0] = 1.0
            w *= a[own, trans[e_lo:e_hi, q]]
            u = np.zeros((hi - lo, n))
            ua = np.zeros((hi - lo, n))
            rows = np.repeat(np.arange(hi - lo), n)
            tt = np.tile(np.arange(n), hi - lo)
            ok = keep.ravel()
            pos = (tt[ok] << np.repeat(lev, n)[ok]) & (n - 1)
            u[rows[ok], pos] = a.ravel()[ok]
            ua[rows[ok], pos] = np.abs(a).ravel()[ok]
            sp = spec[item_of[bs, q]]
            sa = spec_abs[item_of[bs, q]]
            prod *= np.fft.irfft(np.fft.rfft(u, axis=1) * sp, n, axis=1)
            prod_abs *= np.fft.irfft(np.fft.rfft(ua, axis=1) * sa, n, axis=1)
            l1[bs] *= np.where(is_anchor, 1.0, np.abs(a).sum(axis=1))
        weight[e_lo:e_hi] = w
        rhs[bs] = prod.sum(axis=1)
        rhs_abs[bs] = prod_abs.sum(axis=1)
    terms = vals * weight
    lhs = np.bincount(owner, weights=terms, minlength=nb)
    terms_abs = np.bincount(owner, weights=np.abs(terms), minlength=nb)
    bound = drop * l1 + 1e3 * EPS * (d + J) * (terms_abs + np.abs(rhs_abs))
    bad = np.flatnonzero(~(np.abs(lhs - rhs) <= bound))
    if bad.size:
        b = int(bad[0])
        _fail(f"branch {b}: its values fail the randomised consistency check "
              f"(|{lhs[b]:.6g} - {rhs[b]:.6g}| > {bound[b]:.2g}); they are not the binding "
              f"coefficients of its key")


@lru_cache(maxsize=1024)
def _item_mats(spec, kind, level, n):
    """The sampled functions of an item (CSR (n, n >> level), row = sample, column =
    translation) with their absolute values and their support pattern (ones)."""
    M = item_rows(spec, kind, level, n)
    absolute = abs(M)
    pattern = M.copy()
    pattern.data = np.ones_like(pattern.data)
    return M, absolute.tocsr(), pattern.tocsr()


def _gamma(k):
    """Higham's gamma_k = k eps / (1 - k eps): the relative error bound of k float operations."""
    return k * EPS / (1.0 - k * EPS)


def _check_values_explicit(arrays, fams, K, n, rng, sel):
    """The randomised identity for explicit (interval) branches ``sel`` (anchor -1).

    An explicit branch stores every kept entry ``v_t = Σ_x Π_q W_q[t_q, x]`` with all its
    translations (``W_q[t, x]`` = ``item_rows(item_q)[x, t]``, the sampled basis functions of
    item q).  For random vectors a_q (one per factor, fresh entropy on every load) the
    exact identity

        Σ_t v_t Π_q a_q[t_q] = Σ_x Π_q G_q(x),   G_q = W_q^T a_q (a synthesised signal)

    holds over *all* translation tuples; the stored entries leave out those with
    |v_t| <= drop (each shares a sample x of all its supports), which move the left side by
    at most ``drop · Σ_x Π_q (S_q^T |a_q|)(x)`` (S_q: the support pattern of W_q).  Round-off:
    every stored value is a sum of at most n products of d samples (relative error
    gamma_{n+d} of Σ_x Π_q |W_q[t_q, x]|), the left side a sum of N_b products of d + 1
    numbers, each G_q(x) a sum of at most n products; so the two sides differ by at most
    ``gamma_K · (Σ_t |v_t Π_q a_q[t_q]| + Σ_x Π_q (|W_q|^T |a_q|)(x))`` with
    K = (d + 2) n + N_b + 2 d, taken twice.  A value scaled, negated, removed, duplicated,
    moved to other translations or handed to another branch changes the left side by
    ``|δ v · Π_q a_q[t_q]|`` for random a_q, far above that bound unless |δ v| is itself
    below the pruning threshold (or the weights vanish, probability ~0).
    """
    vals, trans, off = arrays["branch/vals"], arrays["branch/trans"], arrays["branch/offsets"]
    drop = float(arrays["table/drop"])
    d = K.shape[1]
    step = max(1, _BATCH_ELEMENTS // (n * d))
    for lo in range(0, sel.size, step):
        bs = sel[lo:lo + step]
        nsel = bs.size
        G = np.empty((nsel, d, n))
        Gabs = np.empty((nsel, d, n))
        Gsup = np.empty((nsel, d, n))
        # random weights: factor q of branch bs[j] owns aflat[aoff[j, q] : + n >> level]
        lens = (np.int64(n) >> K[bs, :, 2].astype(np.int64))
        aoff = np.concatenate([[0], np.cumsum(lens.ravel())[:-1]]).reshape(nsel, d)
        aflat = rng.standard_normal(int(lens.sum()))
        # the (branch, factor) uses of each item, grouped without a Python loop over uses
        Kb = K[bs].reshape(-1, 3).astype(np.int64)
        code = (Kb[:, 0] * 2 + Kb[:, 1]) * 64 + Kb[:, 2]          # levels <= 30 (checked)
        order = np.argsort(code, kind="stable")
        starts = np.flatnonzero(np.r_[True, np.diff(code[order]) != 0])
        bounds = np.r_[starts, order.size]
        for u in range(starts.size):
            use = order[bounds[u]:bounds[u + 1]]
            f, k, lev = (int(v) for v in Kb[use[0]])
            js, qs = use // d, use % d
            M, Mabs, Msup = _item_mats(fams[f], k, lev, n)
            m = n >> lev
            A = aflat[aoff[js, qs][None, :] + np.arange(m)[:, None]]      # (m, uses)
            G[js, qs] = (M @ A).T
            absA = np.abs(A)
            Gabs[js, qs] = (Mabs @ absA).T
            Gsup[js, qs] = (Msup @ absA).T
        rhs = G.prod(axis=1).sum(axis=1)
        rhs_abs = Gabs.prod(axis=1).sum(axis=1)
        overlap = Gsup.prod(axis=1).sum(axis=1)
        e_lo, e_hi = int(off[bs[0]]), int(off[bs[-1] + 1])
        counts = np.diff(off)[bs]
        # the selected branches need not be contiguous: gather their entries
        if e_hi - e_lo == int(counts.sum()):
            rows = np.arange(e_lo, e_hi)
        else:
            rows = np.concatenate([np.arange(off[b], off[b + 1]) for b in bs])
        owner = np.repeat(np.arange(nsel), counts)
        w = np.ones(rows.size)
        for q in range(d):
            w *= aflat[aoff[owner, q] + trans[rows, q]]
        terms = vals[rows] * w
        lhs = np.bincount(owner, weights=terms, minlength=nsel)
        terms_abs = np.bincount(owner, weights=np.abs(terms), minlength=nsel)
        kk = (d + 2) * n + counts + 2 * d
        bound = drop * overlap + 2.0 * _gamma(kk) * (terms_abs + rhs_abs)
        bad = np.flatnonzero(~(np.abs(lhs - rhs) <= bound))
        if bad.size:
            j = int(bad[0])
            _fail(f"branch {int(bs[j])}: its values fail the randomised consistency check "
                  f"(|{lhs[j]:.6g} - {rhs[j]:.6g}| > {bound[j]:.2g}); they are not the "
                  f"binding coefficients of its key")


def _subset(arrays, sel):
    """The branch arrays of the branches ``sel`` only (for the sliding check)."""
    off = arrays["branch/offsets"]
    rows = np.concatenate([np.arange(off[b], off[b + 1]) for b in sel]) if sel.size else \
        np.zeros(0, np.int64)
    counts = np.diff(off)[sel]
    return {"branch/vals": arrays["branch/vals"][rows], "branch/trans": arrays["branch/trans"][rows],
            "branch/offsets": np.concatenate([[0], np.cumsum(counts)]).astype(np.int64),
            "branch/anchors": arrays["branch/anchors"][sel], "table/drop": arrays["table/drop"],
            "table/factor": arrays["table/factor"]}


def _check_values(arrays, fams, K, n, mode, rng):
    """Freivalds' identity per branch with fresh random weights (see the module docstring).

    Discrete: ``Σ_e v_e Π_q a_q[t_eq] = Σ_x Π_q G_q(x)``, ``G_q = a_q ⊛ g_q`` (upsampled by
    the factor's step) and ``G_A = g_A``.  Continuous: the same with the connection
    stencil, ``factor · Σ_k w_k Σ_x Π_q G_q(x + l_kq)``.
    """
    from wavetensor._connection import stencil

    vals, trans, off = arrays["branch/vals"], arrays["branch/trans"], arrays["branch/offsets"]
    anchors = arrays["branch/anchors"]
    drop = float(arrays["table/drop"])
    d, J = K.shape[1], n.bit_length() - 1
    nb = K.shape[0]
    order = np.arange(nb)
    factor = float(arrays["table/factor"]) ** (d - 2)
    if mode == "continuous":
        work = sum(stencil(tuple(fams[f] for f in K[b, :, 0]))[0].shape[0] for b in
                   range(nb)) * n * d
        if work > CONTINUOUS_WORK:
            order = rng.permutation(nb)[: max(1, int(nb * CONTINUOUS_WORK / work))]
    p = np.arange(n)
    for b in order:
        lo, hi = int(off[b]), int(off[b + 1])
        weight, G, Gabs, l1 = _weighted(fams, K, b, int(anchors[b]), n, rng, trans[lo:hi])
        if mode == "discrete":
            rhs_val = float(np.prod(G, axis=0).sum())
            rhs_abs = float(np.prod(Gabs, axis=0).sum())
        else:
            offs, w, _ = stencil(tuple(fams[f] for f in K[b, :, 0]))
            lq = np.concatenate([np.zeros((offs.shape[0], 1), np.int64), offs], axis=1)
            prod = np.ones((offs.shape[0], n))
            prod_abs = np.ones((offs.shape[0], n))
            for q in range(d):
                idx = (p[None, :] + lq[:, q:q + 1]) & (n - 1)
                prod *= G[q][idx]
                prod_abs *= Gabs[q][idx]
            rhs_val = factor * float(w @ prod.sum(axis=1))
            rhs_abs = abs(factor) * float(np.abs(w) @ prod_abs.sum(axis=1))
        terms = vals[lo:hi] * weight
        lhs = float(terms.sum())
        bound = drop * l1 + 1e3 * EPS * (d + J) * (float(np.abs(terms).sum()) + rhs_abs)
        if not abs(lhs - rhs_val) <= bound:
            _fail(f"branch {int(b)}: its values fail the randomised consistency check "
                  f"(|{lhs:.6g} - {rhs_val:.6g}| > {bound:.2g}); they are not the binding "
                  f"coefficients of its key")


def check_entry(arrays, params, drop_expected=None, values=True, seed=None):
    """Check a cache entry's arrays against its parameters; ValueError if anything is off.

    Parameters
    ----------
    arrays : dict of str to numpy.ndarray
        The entry's arrays, as read from the file.
    params : dict
        The entry's parameters (``meta/params``), already known to be the expected ones.
    drop_expected : float, optional
        ``tol * scale_bound(...)``: the drop threshold the parameters imply.
    values : bool
        Also check the values (randomised identity, see the module docstring).
    seed : int, optional
        Seed of the random weights (default: fresh entropy, so that a forger cannot
        tune an entry to them).

    Returns
    -------
    None
    """
    _check_types(arrays)
    boundary = params.get("boundary", "periodic")
    if boundary not in ("periodic", "interval"):
        _fail(f"meta/params names the boundary {boundary!r}, not 'periodic' or 'interval'")
    if boundary == "interval" and params["mode"] != "discrete":
        _fail("meta/params names a continuous interval entry: interval bases have discrete "
              "binding coefficients only")
    fams, K = _check_table(arrays, params, drop_expected)
    _check_levels(arrays, params)
    has = [k for k in arrays if k.startswith("combos/")]
    if has:
        missing = [f"combos/{k}" for k in ("d",) + _COMBO_1 + _COMBO_2
                   if f"combos/{k}" not in arrays]
        if missing or "levels/block_starts" not in arrays:
            _fail(f"{(missing or ['levels/block_starts'])[0]} is missing")
        _check_combos(arrays, params, fams, K)
    if values and K.shape[0]:
        rng = np.random.default_rng(secrets.randbits(64) if seed is None else seed)
        n = int(params["shape"][-1])
        explicit = arrays["branch/anchors"] < 0        # interval branches (checked above)
        if explicit.any():
            _check_values_explicit(arrays, fams, K, n, rng, np.flatnonzero(explicit))
            sel = np.flatnonzero(~explicit)
            if not sel.size:
                return
            arrays, K = _subset(arrays, sel), K[sel]
        if params["mode"] == "discrete":
            _check_values_discrete(arrays, fams, K, n, rng)
        else:
            _check_values(arrays, fams, K, n, params["mode"], rng)
