"""The strong numpy + PyWavelets reference of benchmarks/reference.py, checked entry by entry.

The engine's speed is stated against ``strong_reference_triple_tensor`` (issue 24), so the
reference itself must compute the same tensor: on small grids its sorted COO is compared with
the engine's (same coordinates, same order, values to round-off) and with the plain per-i
reference, which uses neither the i <-> j symmetry nor the cross-i batching.  Entries near the
drop threshold (64 eps) may fall on either side of it in the two computations, so coordinates
present in only one of them must be at most 1e-13 in magnitude; every other value agrees to
1e-12 (sums of at most n products of unit-norm rows, computed in a different order).
"""
from __future__ import annotations

import importlib.util
import os

import numpy as np
import pytest

import wavetensor as wt

pytest.importorskip("pywt")
_HERE = os.path.dirname(os.path.abspath(__file__))
_spec = importlib.util.spec_from_file_location(
    "wt_bench_reference", os.path.join(_HERE, "..", "benchmarks", "reference.py"))
reference = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(reference)

CASES = [
    (("db3", "db3", "db3"), (64,)),
    (("db2", "db2", "db2"), (8, 8)),
    (("haar", "db3", "db3"), (32,)),        # first two factors differ: no mirroring
    (("db3", "db3", "haar"), (32,)),
    (("coif2", "coif2", "db2"), (8, 8)),
]


def _compare(coords_a, data_a, coords_b, data_b, shape):
    ka = np.ravel_multi_index(tuple(coords_a), shape)
    kb = np.ravel_multi_index(tuple(coords_b), shape)
    assert np.all(np.diff(ka) > 0) and np.all(np.diff(kb) > 0)     # unique, lexicographic
    common, ia, ib = np.intersect1d(ka, kb, assume_unique=True, return_indices=True)
    np.testing.assert_allclose(data_a[ia], data_b[ib], rtol=0, atol=1e-12)
    only_a = np.setdiff1d(np.arange(ka.size), ia)
    only_b = np.setdiff1d(np.arange(kb.size), ib)
    assert np.all(np.abs(data_a[only_a]) <= 1e-13)
    assert np.all(np.abs(data_b[only_b]) <= 1e-13)
    return common.size


@pytest.mark.parametrize("families,shape", CASES)
def test_strong_reference_equals_the_engine_entry_by_entry(families, shape):
    T = wt.binding_tensor(families, shape, cache=False)
    c, v = reference.strong_reference_triple_tensor(families, shape)
    assert c.dtype.kind == "i" and c.shape == (3, v.size)
    n = _compare(c, v, T.coords, T.data, T.shape)
    assert n > 0.99 * T.nnz


@pytest.mark.parametrize("families,shape", CASES)
def test_strong_reference_equals_the_plain_reference(families, shape):
    c, v = reference.strong_reference_triple_tensor(families, shape, batch_rows=7)
    c2, v2 = reference.reference_triple_tensor(families, shape)
    np.testing.assert_array_equal(c, c2)
    np.testing.assert_allclose(v, v2, rtol=0, atol=1e-14)
