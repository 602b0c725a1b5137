"""Engine internals: branch bookkeeping, pruning report, nogil thread safety, sorted emission."""
from concurrent.futures import ThreadPoolExecutor

import numpy as np
import pytest

import wavetensor as wt
from wavetensor._blocks import prototype, support_arc


def _dense(fams, shape, layout="nonstandard", levels=None):
    W = [wt.basis_matrix(f, shape, levels=levels, layout=layout) for f in fams]
    return np.einsum("ix,jx,kx->ijk", *W)


@pytest.mark.parametrize("family", ["haar", "db3", "coif5"])
@pytest.mark.parametrize("n", [2, 8, 64])
def test_support_arc_covers_every_nonzero(family, n):
    for level in range(0, n.bit_length()):
        for kind in ((0,) if level == 0 else (0, 1)):
            row = prototype(family, kind, level, n)
            start, length = support_arc(family, kind, level, n)
            inside = np.zeros(n, dtype=bool)
            inside[(start + np.arange(length)) % n] = True
            assert not np.any(row[~inside]), (family, kind, level)


def test_translation_invariance_that_sliding_relies_on():
    # Row t of a level-l block is row 0 shifted by t * 2^l samples.
    n = 32
    W = wt.basis_matrix("db3", n)
    for level, start in ((5, 1), (3, 4), (1, 16)):
        count = n >> level
        for t in range(count):
            assert np.allclose(W[start + t], np.roll(W[start], t << level), atol=1e-15)


def test_mirroring_computes_each_sorted_branch_once():
    T_same = wt.binding_tensor(("db2", "db2", "db2"), (64,))
    T_mixed = wt.binding_tensor(("db2", "db3", "haar"), (64,))
    L = 7  # blocks per factor
    assert T_same.stats["combinations"] == T_mixed.stats["combinations"] == L**3
    # Multisets of size 3 from 7 blocks: C(9, 3) = 84 unique branches.
    assert T_same.stats["branches"] == 84
    assert T_mixed.stats["branches"] == L**3


def test_pruning_is_reported_and_bounded():
    T = wt.binding_tensor(("db3", "db3", "db3"), (128,))
    st = T.stats
    assert 0 < st["drop_threshold"] < 1e-13
    assert st["pruned_max"] <= st["drop_threshold"]
    # A loose tolerance drops more and says so; the kept entries are still exact.
    loose = wt.binding_tensor(("db3", "db3", "db3"), (128,), tol=1e-4)
    assert loose.nnz < T.nnz
    assert loose.stats["pruned_max"] > st["pruned_max"]
    dense = _dense(("db3",) * 3, (128,))
    kept = dense[tuple(loose.coords)]
    assert np.abs(kept - loose.data).max() < 1e-13
    err = np.sqrt(max(0.0, (dense**2).sum() - (kept**2).sum()))
    assert abs(err - loose.stats["pruned_frobenius"]) <= 1e-6 * err + 1e-12
    # 2-D: the same accounting through the row x column products.
    loose2 = wt.binding_tensor(("db2", "db2", "db2"), (8, 8), tol=1e-3)
    dense2 = _dense(("db2",) * 3, (8, 8))
    kept2 = dense2[tuple(loose2.coords)]
    err2 = np.sqrt(max(0.0, (dense2**2).sum() - (kept2**2).sum()))
    assert err2 > 0
    assert abs(err2 - loose2.stats["pruned_frobenius"]) <= 1e-6 * err2 + 1e-12


def test_counts_agree_with_materialised_tensor():
    for shape in [(32,), (8, 8), (6, 4, 4)]:
        T = wt.binding_tensor(("haar", "db2", "db3"), shape)
        nnz = T.nnz
        assert T.coords.shape == (3, nnz) and T.data.shape == (nnz,)
        key = np.ravel_multi_index(tuple(T.coords), T.shape)
        assert np.all(np.diff(key) > 0), "coords must be unique and lexicographically sorted"


def test_thread_pool_builds_agree_with_serial():
    """Branch sums and emission run without the GIL; concurrent builds must not interfere."""
    jobs = [(("haar", "db3", "db2"), (64,)), (("db2", "db2", "db2"), (8, 8)),
            (("coif1", "sym5", "haar"), (32,)), (("db3", "db3", "haar"), (6, 4, 4))] * 3
    serial = [(wt.binding_tensor(f, s).coords.copy(), wt.binding_tensor(f, s).data.copy())
              for f, s in jobs]

    def build(job):
        T = wt.binding_tensor(*job)
        return T.coords, T.data

    with ThreadPoolExecutor(max_workers=4) as pool:
        results = list(pool.map(build, jobs))
    for (c0, d0), (c1, d1) in zip(serial, results):
        assert np.array_equal(c0, c1)
        assert np.array_equal(d0, d1)


def test_set_threads_reaches_every_extension_and_leaves_the_numbers_alone():
    """The thread setting is a variable of the static C library, which every extension links
    its own copy of: wt.set_threads must set it in each one whose kernels read it (it once
    reached the status extension only, and emission kept the CPU count)."""
    from wavetensor._ext import _binding_ext, _status

    job = (("db3", "db3", "db3"), (256,))
    try:
        wt.set_threads(1)
        assert _status.kernel_threads() == 1 and _binding_ext.kernel_threads() == 1
        one = wt.binding_tensor(*job, cache=False)
        c1, d1 = one.coords.copy(), one.data.copy()
        wt.set_threads(3)
        assert _status.kernel_threads() == 3 and _binding_ext.kernel_threads() == 3
        three = wt.binding_tensor(*job, cache=False)
        assert np.array_equal(c1, three.coords) and np.array_equal(d1, three.data)
    finally:
        wt.set_threads(None)
    assert _binding_ext.kernel_threads() == wt.get_threads()


@pytest.mark.parametrize("given, expected", [(None, "PASSIVE"), ("active", "active")])
def test_openmp_wait_policy_is_passive_unless_the_environment_names_one(given, expected,
                                                                       tmp_path):
    # libgomp reads it once, when loaded: it must be set before any extension is imported.
    # The child runs outside the checkout: under a regular install the source tree has no
    # compiled extensions.
    import os
    import subprocess
    import sys

    env = {k: v for k, v in os.environ.items() if k != "OMP_WAIT_POLICY"}
    if given is not None:
        env["OMP_WAIT_POLICY"] = given
    code = ("import sys, wavetensor, os; "
            "print(os.environ['OMP_WAIT_POLICY'], 'wavetensor._ext._status' in sys.modules)")
    out = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True,
                         text=True, check=True, cwd=tmp_path).stdout.split()
    assert out == [expected, "True"]


def test_standard_layout_is_a_kronecker_product():
    n = 8
    T1 = wt.binding_tensor(("haar", "db2", "db2"), (n,)).todense()
    T2 = wt.binding_tensor(("haar", "db2", "db2"), (n, n), layout="standard").todense()
    kron = np.einsum("ace,bdf->abcdef", T1, T1).reshape(n * n, n * n, n * n)
    assert np.abs(T2 - kron).max() < 1e-14


def test_cube_map_is_block_diagonal_over_faces():
    T = wt.binding_tensor(("db2", "db2", "haar"), (6, 4, 4))
    faces = T.coords // 16
    assert np.all(faces[0] == faces[1]) and np.all(faces[1] == faces[2])
    T2 = wt.binding_tensor(("db2", "db2", "haar"), (4, 4))
    for f in range(6):
        sel = faces[0] == f
        assert np.array_equal(T.coords[:, sel] - 16 * f, T2.coords)
        assert np.array_equal(T.data[sel], T2.data)


def test_lazy_tensor_computes_only_touched_branches():
    fams = ("haar", "db3", "db2")
    eager = wt.binding_tensor(fams, (8, 8), cache=False)
    dense = eager.todense()
    lazy = wt.binding_tensor(fams, (8, 8), lazy=True)
    st = lazy.stats
    assert st["branches"] == 0 and st["branches_pending"] == st["branches_registered"] > 0
    assert st["nnz"] is None
    v = np.zeros(lazy.shape[0])
    v[[0, 1]] = [1.0, -2.0]                         # coarse lighting only
    M = lazy.contract(v, axis=2).toarray()
    assert np.abs(M - np.tensordot(dense, v, axes=([2], [0]))).max() < 1e-13
    touched = lazy.stats["branches"]
    assert 0 < touched < st["branches_registered"]
    assert np.abs(lazy.slice(1, 63).toarray() - dense[:, 63]).max() < 1e-13
    # Full materialisation completes every pending branch and agrees exactly.
    assert np.array_equal(lazy.coords, eager.coords)
    assert np.array_equal(lazy.data, eager.data)
    assert lazy.stats["branches_pending"] == 0 and lazy.stats["nnz"] == eager.nnz


def test_contract_channels_equals_per_channel_contractions():
    rng = np.random.default_rng(7)
    for shape in [(16,), (8, 8), (6, 4, 4)]:
        T = wt.binding_tensor(("haar", "db3", "db2"), shape, cache=False)
        dense = T.todense()
        vecs = rng.standard_normal((T.shape[0], 3))
        vecs[rng.random(T.shape[0]) < 0.5] = 0
        for axis in range(3):
            for c, M in enumerate(T.contract_channels(vecs, axis=axis)):
                ref = np.tensordot(dense, vecs[:, c], axes=([axis], [0]))
                assert np.abs(M.toarray() - ref).max() < 1e-12
    with pytest.raises(ValueError, match="shape"):
        T.contract_channels(np.ones(T.shape[0]), axis=2)


_RUN_CASES = [
    (("db3",) * 3, (256,), "periodic"),
    (("db3", "haar", "db2"), (64,), "periodic"),
    (("db2", "db3"), (64,), "periodic"),
    (("db2", "db3", "haar"), (16, 16), "periodic"),
    (("db2", "db2"), (16, 16), "periodic"),
    (("db3",) * 3, (6, 8, 8), "periodic"),
    (("db2", "db3", "db3"), (64,), "interval"),
    (("db2", "db3", "db3"), (8, 8), "interval"),
    (("sym3", "coif1", "db4"), (128,), "periodic"),
]


@pytest.mark.parametrize("fams, shape, boundary", _RUN_CASES)
def test_sorted_runs_equal_the_sorted_emission_bit_for_bit(fams, shape, boundary):
    # wt_emit_runs (in order by construction) against wt_emit_sorted_first (sorted in cache)
    T = wt.binding_tensor(fams, shape, cache=False, boundary=boundary)
    assert T._runs_apply()
    ref = wt.binding_tensor(fams, shape, cache=False, boundary=boundary)
    ref._runs_apply = lambda: False
    np.testing.assert_array_equal(T.coords, ref.coords)
    np.testing.assert_array_equal(T.data, ref.data)
    assert T.coords.dtype == np.int64


@pytest.mark.parametrize("wrong", [-1, 1])
def test_sorted_runs_refuse_a_wrong_entry_count(wrong):
    # emit_runs takes the tensor's known count instead of counting again; the kernel checks it
    # against its own per-index counts, so a wrong one fails instead of giving a wrong tensor
    from wavetensor._config import get_memory_budget
    from wavetensor._ext import _binding_ext
    T = wt.binding_tensor(("db3", "haar", "db2"), (64,), cache=False)
    args = (3, T._table.J, 6, *T._store_args(), *T._combos.arrays(), *T._run_blocks(), 1,
            get_memory_budget())
    coords, data = _binding_ext.emit_runs(*args, T.nnz)
    np.testing.assert_array_equal(coords, T.coords)
    np.testing.assert_array_equal(data, T.data)
    with pytest.raises(ValueError, match="inconsistent block description"):
        _binding_ext.emit_runs(*args, T.nnz + wrong)


@pytest.mark.parametrize("fams, grid_kind, n, levels", [
    (("db3",) * 3, 1, 64, 6), (("db2",) * 3, 2, 32, 5), (("db2", "db3", "haar"), 2, 16, 4),
    (("haar", "db2"), 1, 32, 5), (("db2", "db3:interval", "db3:interval"), 1, 64, 6),
    (("db2:interval",) * 3, 2, 16, 4), (("db4", "db2", "db3", "haar"), 1, 16, 3),
    (("db2", "db2", "db3"), 2, 16, 2)])
def test_array_combinations_equal_the_loop(fams, grid_kind, n, levels):
    from wavetensor import _engine
    from wavetensor._cache import _RecordingTable
    r1, r2 = _RecordingTable(), _RecordingTable()
    a, sa = _engine._build_combos_loop(r1, fams, grid_kind, n, levels, "nonstandard")
    b, sb = _engine._build_combos_arrays(r2, fams, grid_kind, n, levels)
    assert list(r1.ids) == list(r2.ids) and sa == sb       # same branches, same order
    for name in _engine.Combos._FIELDS:
        np.testing.assert_array_equal(np.asarray(getattr(a, name), dtype=np.int64),
                                      np.asarray(getattr(b, name), dtype=np.int64))
