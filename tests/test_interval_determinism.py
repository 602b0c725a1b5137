"""The interval bases are the same on every machine (issue 20).

The boundary construction of ``wavetensor/_interval.py`` takes null spaces and eigenvectors
from LAPACK, whose choice of basis (signs, rotations inside a null space) depends on the BLAS
kernel.  It then replaces every such basis by the canonical one the space determines
(Laplacian eigenvectors, signs fixed), so the result may differ between kernels only by
round-off.  Here the same basis matrices are computed in child processes under three
OpenBLAS kernels (``OPENBLAS_CORETYPE``; ignored where numpy does not use OpenBLAS or the CPU
lacks the kernel, and then the processes agree trivially) and compared entry by entry.

Tolerance: 1e-13 absolute on orthonormal matrices (entries <= 1), i.e. a few hundred ulps of
float64: the construction's Gram-Schmidt and eigen-solves each lose a few ulps, and nothing
that is a *choice* (a sign flip gives ~1, a rotation ~0.1) can hide below it.
"""
from __future__ import annotations

import os
import subprocess
import sys
import textwrap

import numpy as np
import pytest

import wavetensor as wt

KERNELS = ("Haswell", "Nehalem", "Sandybridge")
# From the shipped table (n <= 64; coif5 and db10 are where float64 construction alone
# differs between kernels, by up to 2e-9 and 2e-10), and constructed at run time (n = 128,
# 256: well-conditioned D4/D6, which the construction reproduces to ~1e-15).
CASES = [("db2", (16, 16)), ("db3", (16, 16)), ("db3", (32,)), ("db4", (64,)),
         ("coif5", (64,)), ("sym5", (64,)), ("db10", (6, 32, 32)), ("db3", (256,)),
         ("db2", (128,))]

_CHILD = textwrap.dedent("""
    import sys, numpy as np, wavetensor as wt
    cases = {cases!r}
    out = {{f"{{f}}/{{'x'.join(map(str, s))}}": wt.basis_matrix(f, s, boundary="interval")
            for f, s in cases}}
    np.savez(sys.argv[1], **out)
""")


def _run(kernel, path):
    env = dict(os.environ, OPENBLAS_CORETYPE=kernel)
    code = _CHILD.format(cases=CASES)
    subprocess.run([sys.executable, "-c", code, str(path)], check=True, env=env,
                   cwd=str(path.parent), timeout=600)
    with np.load(path) as z:
        return {k: z[k] for k in z.files}


def test_interval_basis_is_the_same_under_every_blas_kernel(tmp_path):
    here = {f"{f}/{'x'.join(map(str, s))}": wt.basis_matrix(f, s, boundary="interval")
            for f, s in CASES}
    for kernel in KERNELS:
        got = _run(kernel, tmp_path / f"{kernel}.npz")
        assert got.keys() == here.keys()
        for key in here:
            diff = float(np.abs(got[key] - here[key]).max())
            assert diff <= 1e-13, f"{key}: OPENBLAS_CORETYPE={kernel} differs by {diff:.2e}"


@pytest.mark.parametrize("family, shape", CASES)
def test_canonical_convention_holds(family, shape):
    """The stated convention, checked on the result: every wavelet row the construction
    chooses (all but the family's own filter rows) has its first entry above 1e-6 of its
    largest positive, and every step is orthogonal (the convention must not cost
    orthogonality).  Boundary scaling rows come from Gram-Schmidt on fixed polynomials, in
    a fixed order, so they involve no choice."""
    from wavetensor._interval import interval_steps

    fam = wt.get_family(family)
    filters = [np.asarray(f, dtype=np.float64)[::-1] for f in (fam.dec_lo, fam.dec_hi)]
    n = shape[-1]
    made = 0
    for step in interval_steps(family, n, int(n).bit_length() - 1):
        M = step.dense()
        np.testing.assert_allclose(M @ M.T, np.eye(step.m), atol=1e-12)
        for row in M[step.m // 2:]:
            nz = np.nonzero(row)[0]
            vals = row[nz[0]:nz[-1] + 1]
            if any(vals.size == f.size and np.array_equal(vals, f) for f in filters):
                continue
            made += 1
            big = np.nonzero(np.abs(row) > 1e-6 * np.abs(row).max())[0]
            assert row[big[0]] > 0
    assert made > 0


def test_fingerprint_separates_bases():
    """The cache key's basis fingerprint: interval differs from periodic for smooth
    families, equals it for Haar, and depends on every family and its position."""
    from wavetensor._interval import basis_fingerprint

    assert basis_fingerprint(["db3"], "interval", 32) != basis_fingerprint(["db3"], "periodic")
    assert basis_fingerprint(["haar"], "interval", 32) == basis_fingerprint(["haar"], "periodic")
    # every tabulated size has its own boundary functions; constructed sizes share the
    # construction's fingerprint
    assert basis_fingerprint(["db3"], "interval", 32) != basis_fingerprint(["db3"], "interval", 64)
    assert basis_fingerprint(["db3"], "interval", 128) == basis_fingerprint(["db3"], "interval",
                                                                             256)
    assert basis_fingerprint(["haar", "db3"]) != basis_fingerprint(["db3", "haar"])
    assert basis_fingerprint(["db3", "db3"]) != basis_fingerprint(["db3"])


def test_shipped_table_is_what_the_construction_gives_here():
    """The table against a construction on this machine: equal to the round-off of the
    construction's conditioning (1e-13 for D4/D6; the long filters are why it ships)."""
    from wavetensor._interval import _table_steps, construct_steps

    for family, n in [("db2", 64), ("db3", 32), ("db3", 64), ("sym4", 16)]:
        shipped = _table_steps(family, n)
        assert shipped is not None
        for a, b in zip(shipped, construct_steps(family, n)):
            np.testing.assert_allclose(a.dense(), b.dense(), rtol=0, atol=1e-13)


def test_damaged_table_is_refused(tmp_path, monkeypatch):
    """A table whose bytes do not match the recorded SHA-256 is an error, never used."""
    import shutil

    from wavetensor import _interval

    pkg = tmp_path / "pkg"
    pkg.mkdir()
    here = os.path.dirname(_interval.__file__)
    for name in (_interval._TABLE_FILE, _interval._DIGEST_FILE):
        shutil.copy(os.path.join(here, name), pkg / name)
    data = bytearray((pkg / _interval._TABLE_FILE).read_bytes())
    data[len(data) // 2] ^= 0xFF
    (pkg / _interval._TABLE_FILE).write_bytes(bytes(data))
    monkeypatch.setattr(_interval, "__file__", str(pkg / "_interval.py"))
    _interval._table.cache_clear()
    try:
        with pytest.raises(RuntimeError, match="does not match the SHA-256"):
            _interval._table()
    finally:
        monkeypatch.undo()
        _interval._table.cache_clear()
