"""Interval branches by the C branch kernel: interior functions slide (issue 24).

References, independent of the route under test:

* the interval basis itself (``item_rows``: the rows of ``basis_matrix(..., "interval")``)
  for what counts as an interior function;
* the plain explicit sum Σ_x Π_q W_q[t_q, x] over the sampled rows
  (``explicit_branch(..., slide=False)``, numpy, every entry on its own) for every branch;
* the definition of the pruning error, ‖C(tol=0) − C(tol)‖_F, for the statistics.

Tolerance of the branch comparison, absolute (the functions are orthonormal, samples ≤ 1):
an interior function equals its translate of the periodic prototype to INTERIOR_ULPS ulps of
the prototype's largest sample, and the two routes add the same products in different orders,
so an entry, a sum of at most n products of three samples, moves by at most about
3 n INTERIOR_ULPS eps ≈ 1e-12 at n = 128 in the worst case; measured, every entry agrees to
a few 1e-17 (≤ 3e-16 of the largest entry).  Held at 64 eps ≈ 1.4e-14, the pruning threshold:
far above the measured round-off, far below any wrong entry.
"""
from __future__ import annotations

import numpy as np
import pytest

import wavetensor as wt
from wavetensor import _engine
from wavetensor._blocks import item_rows
from wavetensor._families import get_family
from wavetensor._interval_slide import INTERIOR_ULPS, boundary_functions, interior_translates

EPS = np.finfo(np.float64).eps


def _ids(x):
    return "-".join(map(str, x)) if isinstance(x, tuple) else str(x)


@pytest.mark.parametrize("family", ["db2", "db3", "db4", "coif5", "sym5"])
@pytest.mark.parametrize("n", [64, 256])
def test_interior_functions_are_translates_and_boundary_ones_are_not(family, n):
    spec = family + ":interval"
    fine_interior = 0
    for level in range(1, n.bit_length() - 1):
        for kind in (0, 1):
            proto, (lo, length), interior = interior_translates(spec, kind, level, n)
            cols = item_rows(spec, kind, level, n).toarray()        # column t = function t
            m = cols.shape[1]
            tol = INTERIOR_ULPS * EPS * np.abs(proto).max()
            for t in range(m):
                err = np.abs(cols[:, t] - np.roll(proto, t << level)).max()
                assert (err <= tol) == interior[t], (level, kind, t, err)
            nz = np.flatnonzero(proto)
            assert np.all((nz - lo) % n < length)                     # the arc holds the support
            ts, vecs, _, _ = boundary_functions(spec, kind, level, n)
            np.testing.assert_array_equal(ts, np.flatnonzero(~interior))
            np.testing.assert_array_equal(vecs, cols[:, ts].T)
            if level == 1:
                fine_interior += int(interior.sum())
    # at the finest level all but the functions within a filter length of an end (both
    # kinds) are the family's own
    flen = get_family(family).filter_length
    assert fine_interior >= 2 * (n // 2 - 2 * flen) and fine_interior > 0


def test_periodic_items_are_interior_everywhere():
    proto, arc, interior = interior_translates("haar", 1, 3, 64)
    assert interior.all() and interior.size == 8


MIXES = [(("db3", "db3"), (64,)), (("haar", "db3", "db3"), (128,)),
         (("db2", "db3", "coif2"), (64,)), (("db4", "sym5", "haar"), (64,)),
         (("haar", "db2", "db3", "db3"), (32,)), (("haar", "db3", "coif5"), (16, 16)),
         (("db2", "db2", "db2"), (8, 8))]


@pytest.mark.parametrize("fams, shape", MIXES, ids=_ids)
def test_every_interval_branch_equals_the_plain_sum(fams, shape):
    T = wt.binding_tensor(fams, shape, cache=False, boundary="interval")
    table = T._table
    explicit = [b for b, a in enumerate(table.anchors) if a < 0]
    assert explicit
    for b in explicit:
        key = table.items[b]
        trans, vals, *_ = _engine.explicit_branch(key, table.n, table.drop, slide=False)
        np.testing.assert_array_equal(table.trans[b], trans, err_msg=str(key))
        assert np.abs(table.vals[b] - vals).max(initial=0.0) <= 64 * EPS, key


def test_interval_pruning_is_reported_exactly():
    # the statistics count exactly the entries the tensor omits: held against the
    # definition, the Frobenius norm of what a loose tolerance removes from the full tensor
    fams, shape = ("haar", "db3", "db3"), (32,)
    T0 = wt.binding_tensor(fams, shape, cache=False, boundary="interval", tol=0)
    T = wt.binding_tensor(fams, shape, cache=False, boundary="interval", tol=1e-3)
    assert T.nnz < T0.nnz
    dense0, dense = T0.todense(), T.todense()
    kept = dense != 0
    np.testing.assert_array_equal(dense[kept], dense0[kept])          # pruning only removes
    true = float(np.sqrt(np.sum((dense0 - dense) ** 2)))
    assert T.stats["pruned_frobenius"] == pytest.approx(true, rel=1e-6)
    assert 0 < T.stats["pruned_max"] <= T.stats["drop_threshold"]


def test_interval_branches_in_one_call_equal_one_at_a_time():
    # the tensor's table computes its explicit branches in one kernel call; each alone
    # (the lazy path) gives the same arrays bit for bit
    fams, shape = ("db2", "db3", "haar"), (32,)
    T = wt.binding_tensor(fams, shape, cache=False, boundary="interval")
    table = T._table
    for b, key in enumerate(table.items):
        if table.anchors[b] >= 0:
            continue
        trans, vals, *_ = _engine.explicit_branch(key, table.n, table.drop)
        np.testing.assert_array_equal(table.trans[b], trans)
        np.testing.assert_array_equal(table.vals[b], vals)


def _one_sliding_part(value, room):
    """One key, one sliding part: a d = 2 branch entry (0, 0) on n = 8 at scale 1 (four
    translations, all interior), slid over the anchor's four."""
    from wavetensor._ext import _binding_ext

    i64 = np.int64
    return _binding_ext.held_assemble(
        2, 8, np.array([0, 1], i64), np.zeros((1, 2), np.int32), np.array([value]),
        np.zeros(1, i64), np.zeros(1, np.int32), np.ones((1, 2), np.int32),
        np.full((1, 2), -1, i64), np.zeros((1, 2), i64), np.ones(4, np.uint8),
        np.array([0, 4], i64), np.arange(4, dtype=i64), np.array([0, 4], i64), 64 * EPS,
        np.array([0, 1], i64), np.array([0, room], i64))


def test_assembly_slides_prunes_and_refuses_a_short_room():
    t, v, kept, cand, worst, sumsq = _one_sliding_part(0.5, 4)
    np.testing.assert_array_equal(t[:kept[0]], [[0, 0], [1, 1], [2, 2], [3, 3]])
    np.testing.assert_array_equal(v[:kept[0]], [0.5] * 4)
    assert cand[0] == 4 and worst[0] == 0.0 and sumsq[0] == 0.0
    t, v, kept, cand, worst, sumsq = _one_sliding_part(1e-20, 4)      # below the threshold
    assert kept[0] == 0 and cand[0] == 4 and worst[0] == 1e-20
    assert sumsq[0] == pytest.approx(4e-40)
    with pytest.raises(ValueError, match="inconsistent block description"):
        _one_sliding_part(0.5, 3)                  # the room must bound what a key keeps
