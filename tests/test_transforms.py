"""Periodized orthonormal transforms: orthonormality, perfect reconstruction, equality with
PyWavelets in the canonical order (docs/design.md §2.1), dtypes, threads, and input errors."""
from __future__ import annotations

import math
from concurrent.futures import ThreadPoolExecutor

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

import wavetensor as wt

FAMILIES = wt.families()
BATCH = (2, 3)
SIZES = (2, 4, 8, 32)
# (grid builder, layout) for every layout the canonical order defines.
KINDS = {
    "1d": (lambda n: (n,), "nonstandard"),
    "2d-nonstandard": (lambda n: (n, n), "nonstandard"),
    "2d-standard": (lambda n: (n, n), "standard"),
    "cube-nonstandard": (lambda n: (6, n, n), "nonstandard"),
    "cube-standard": (lambda n: (6, n, n), "standard"),
}
EPS32 = float(np.finfo(np.float32).eps)


def _defect(W):
    return float(np.abs(W @ W.T - np.eye(W.shape[0])).max())


# --------------------------------------------------------------------------------------
# Orthonormality of the basis
# --------------------------------------------------------------------------------------
@pytest.mark.parametrize("name", FAMILIES)
@pytest.mark.parametrize("shape, layout", [((64,), "nonstandard"), ((16, 16), "nonstandard"),
                                           ((16, 16), "standard")])
def test_basis_is_orthonormal(name, shape, layout, rng):
    W = wt.basis_matrix(name, shape, layout=layout)
    size = math.prod(shape)
    assert W.shape == (size, size) and W.dtype == np.float64
    assert _defect(W) <= 1e-14
    assert float(np.abs(W.T @ W - np.eye(size)).max()) <= 1e-14
    # forward(x) == W @ x.ravel()
    x = rng.standard_normal(shape)
    np.testing.assert_allclose(wt.forward(x, name, layout=layout), W @ x.ravel(),
                               rtol=0, atol=1e-13)


@pytest.mark.parametrize("name", ["haar", "db3", "sym4", "coif2", "db10"])
def test_basis_is_orthonormal_at_every_level(name):
    for levels in range(7):
        assert _defect(wt.basis_matrix(name, 64, levels=levels)) <= 1e-14, levels
    for levels in range(5):
        for layout in ("nonstandard", "standard"):
            W = wt.basis_matrix(name, (16, 16), levels=levels, layout=layout)
            assert _defect(W) <= 1e-14, (levels, layout)


def test_level_zero_is_the_identity():
    np.testing.assert_array_equal(wt.basis_matrix("db4", 16, levels=0), np.eye(16))
    np.testing.assert_array_equal(wt.basis_matrix("db4", (4, 4), levels=0), np.eye(16))


def test_cube_basis_is_block_diagonal():
    W = wt.basis_matrix("db2", (6, 4, 4))
    face = wt.basis_matrix("db2", (4, 4))
    np.testing.assert_array_equal(W, np.kron(np.eye(6), face))


def test_basis_matrix_float32():
    W = wt.basis_matrix("db3", 32, dtype=np.float32)
    assert W.dtype == np.float32
    np.testing.assert_allclose(W, wt.basis_matrix("db3", 32), rtol=0, atol=10 * EPS32)


# --------------------------------------------------------------------------------------
# Equality with PyWavelets and perfect reconstruction, every family x layout x level
# --------------------------------------------------------------------------------------
@pytest.mark.parametrize("n", SIZES)
@pytest.mark.parametrize("kind", list(KINDS))
@pytest.mark.parametrize("name", FAMILIES)
def test_matches_pywavelets_and_reconstructs(name, kind, n, rng, pywt_ref):
    grid_of, layout = KINDS[kind]
    grid = grid_of(n)
    J = int(math.log2(n))
    x = rng.standard_normal(BATCH + grid)
    for levels in range(J + 1):
        c = wt.forward(x, name, shape=grid, levels=levels, layout=layout)
        assert c.shape == BATCH + (math.prod(grid),) and c.dtype == np.float64
        ref = pywt_ref.forward(x, name, grid, levels, layout)
        assert np.abs(c - ref).max() <= 1e-12, levels
        back = wt.inverse(c, name, shape=grid, levels=levels, layout=layout)
        assert back.shape == x.shape
        assert np.abs(back - x).max() <= 1e-12, levels
        # The inverse of the *reference* coefficients is the signal too.
        assert np.abs(wt.inverse(ref, name, shape=grid, levels=levels, layout=layout)
                      - x).max() <= 1e-12, levels


def test_pywavelets_docstring_form(pywt_ref):
    """The literal (docs/design.md §2.1) definition of the 1-D order, with the db filters pywt ships."""
    import pywt

    x = np.random.default_rng(3).standard_normal(64)
    for name in ("haar", "db2", "db3", "db6", "coif3"):
        with pywt_ref.quiet():
            ref = np.concatenate(pywt.wavedec(x, name, mode="periodization", level=6))
        np.testing.assert_allclose(wt.forward(x, name), ref, rtol=0, atol=1e-12)


def test_cube_is_six_independent_faces(rng):
    x = rng.standard_normal((2, 6, 16, 16))
    for layout in ("nonstandard", "standard"):
        c = wt.forward(x, "db3", shape=(6, 16, 16), layout=layout, levels=3)
        faces = wt.forward(x, "db3", shape=(16, 16), layout=layout, levels=3)
        np.testing.assert_array_equal(c, faces.reshape(2, 6 * 256))


def test_nonstandard_block_order(rng):
    """Block boundaries of the nonstandard order: [cA, cH, cV, cD coarsest ... finest]."""
    x = np.zeros((8, 8))
    x[2, 5] = 1.0
    c = wt.forward(x, "haar", levels=1)
    W = wt.basis_matrix("haar", (8, 8), levels=1).reshape(64, 8, 8)
    # level-1 haar: cA (16) then cH, cV, cD of 16 each; each block is a 4x4 C-order raster.
    lo = np.array([1.0, 1.0]) / math.sqrt(2)
    hi = np.array([-1.0, 1.0]) / math.sqrt(2)     # pywt's haar dec_hi
    for block, (fr, fc) in enumerate([(lo, lo), (hi, lo), (lo, hi), (hi, hi)]):
        for r in range(4):
            for s in range(4):
                expect = np.zeros((8, 8))
                expect[2 * r:2 * r + 2, 2 * s:2 * s + 2] = np.outer(fr[::-1], fc[::-1])
                np.testing.assert_allclose(W[block * 16 + r * 4 + s], expect, atol=1e-15)
    np.testing.assert_allclose(c, W.reshape(64, 64) @ x.ravel(), atol=1e-15)


def test_standard_index_is_row_times_n_plus_col(rng):
    n = 8
    W1 = wt.basis_matrix("db2", n)
    W2 = wt.basis_matrix("db2", (n, n), layout="standard")
    np.testing.assert_allclose(W2, np.kron(W1, W1), rtol=0, atol=1e-15)


# --------------------------------------------------------------------------------------
# Property tests
# --------------------------------------------------------------------------------------
@st.composite
def _problems(draw):
    name = draw(st.sampled_from(FAMILIES + ["H", "D4", "D6", "D8", "Coif5", "Sym5"]))
    kind = draw(st.sampled_from(list(KINDS)))
    J = draw(st.integers(1, 5 if kind == "1d" else 4))
    levels = draw(st.one_of(st.none(), st.integers(0, J)))
    batch = draw(st.lists(st.integers(0, 3), max_size=2).map(tuple))
    seed = draw(st.integers(0, 2**32 - 1))
    grid_of, layout = KINDS[kind]
    return name, grid_of(2**J), layout, levels, batch, seed


@given(_problems())
def test_roundtrip_parseval_linearity(problem):
    name, grid, layout, levels, batch, seed = problem
    rng = np.random.default_rng(seed)
    x = rng.standard_normal(batch + grid)
    y = rng.standard_normal(batch + grid)
    a = float(rng.uniform(-3, 3))
    c = wt.forward(x, name, shape=grid, levels=levels, layout=layout)
    assert c.shape == batch + (math.prod(grid),)
    np.testing.assert_allclose(wt.inverse(c, name, shape=grid, levels=levels, layout=layout), x,
                               rtol=0, atol=1e-12)
    # orthonormal: energy preserved per signal
    np.testing.assert_allclose(np.linalg.norm(c, axis=-1),
                               np.linalg.norm(x.reshape(c.shape), axis=-1), rtol=1e-13)
    cy = wt.forward(y, name, shape=grid, levels=levels, layout=layout)
    np.testing.assert_allclose(wt.forward(a * x + y, name, shape=grid, levels=levels,
                                          layout=layout), a * c + cy, rtol=0, atol=1e-12)


@given(st.sampled_from(FAMILIES), st.integers(1, 6), st.integers(0, 2**32 - 1))
def test_inverse_is_transpose(name, J, seed):
    n = 2**J
    c = np.random.default_rng(seed).standard_normal(n)
    W = wt.basis_matrix(name, n)
    np.testing.assert_allclose(wt.inverse(c, name, shape=(n,)), W.T @ c, rtol=0, atol=1e-13)


# --------------------------------------------------------------------------------------
# Shapes, defaults and dtypes
# --------------------------------------------------------------------------------------
def test_defaults(rng):
    x = rng.standard_normal((16, 16))
    full = wt.forward(x, "db2", shape=(16, 16), levels=4, layout="nonstandard")
    np.testing.assert_array_equal(wt.forward(x, "db2"), full)
    np.testing.assert_array_equal(wt.forward(x, "db2", shape=[16, 16]), full)
    v = rng.standard_normal((5, 32))
    np.testing.assert_array_equal(wt.forward(v, "db2", shape=32), wt.forward(v, "db2", shape=(32,)))
    np.testing.assert_array_equal(wt.forward(v[0], "db2", levels=np.int64(5)),
                                  wt.forward(v[0], "db2"))


def test_batch_shapes(rng):
    x = rng.standard_normal((2, 3, 4, 8, 8))
    c = wt.forward(x, "db3", shape=(8, 8))
    assert c.shape == (2, 3, 4, 64)
    np.testing.assert_array_equal(c[1, 2, 3], wt.forward(x[1, 2, 3], "db3"))
    assert wt.forward(np.zeros((0, 8)), "db2", shape=(8,)).shape == (0, 8)
    assert wt.inverse(np.zeros((0, 3, 64)), "db2", shape=(8, 8)).shape == (0, 3, 8, 8)
    assert wt.inverse(np.zeros((2, 6 * 16)), "db2", shape=(6, 4, 4)).shape == (2, 6, 4, 4)


def test_input_is_not_modified_and_layout_in_memory_does_not_matter(rng):
    x = rng.standard_normal((4, 16, 16))
    keep = x.copy()
    c = wt.forward(x, "sym4", shape=(16, 16))
    np.testing.assert_array_equal(x, keep)
    np.testing.assert_array_equal(wt.forward(np.asfortranarray(x), "sym4", shape=(16, 16)), c)
    big = rng.standard_normal((4, 32, 32))
    view = big[:, ::2, 1::2]
    np.testing.assert_array_equal(wt.forward(view, "sym4", shape=(16, 16)),
                                  wt.forward(view.copy(), "sym4", shape=(16, 16)))
    cc = c.copy()
    wt.inverse(c, "sym4", shape=(16, 16))
    np.testing.assert_array_equal(c, cc)


@pytest.mark.parametrize("dtype", [np.int32, np.int64, np.uint8, np.bool_, np.float16])
def test_other_real_dtypes_become_float64(dtype, rng):
    x = (rng.integers(0, 2, 32)).astype(dtype)
    c = wt.forward(x, "db2")
    assert c.dtype == np.float64
    np.testing.assert_allclose(c, wt.forward(x.astype(np.float64), "db2"), rtol=0, atol=1e-14)


@pytest.mark.parametrize("name", FAMILIES)
@pytest.mark.parametrize("grid, layout", [((256,), "nonstandard"), ((32, 32), "nonstandard"),
                                          ((32, 32), "standard"), ((6, 16, 16), "nonstandard")])
def test_float32_stays_float32_and_accurate(name, grid, layout, rng):
    x32 = rng.standard_normal((3,) + grid).astype(np.float32)
    x64 = x32.astype(np.float64)
    norm = np.linalg.norm(x64.reshape(3, -1), axis=-1)[:, None]
    c32 = wt.forward(x32, name, shape=grid, layout=layout)
    c64 = wt.forward(x64, name, shape=grid, layout=layout)
    assert c32.dtype == np.float32
    assert np.all(np.abs(c32 - c64) <= 50 * EPS32 * norm)
    back32 = wt.inverse(c32, name, shape=grid, layout=layout)
    assert back32.dtype == np.float32
    back64 = wt.inverse(c32.astype(np.float64), name, shape=grid, layout=layout)
    assert np.all(np.abs(back32 - back64).reshape(3, -1) <= 50 * EPS32 * norm)
    assert np.all(np.abs(back32 - x32).reshape(3, -1) <= 100 * EPS32 * norm)


# --------------------------------------------------------------------------------------
# Threads: the kernels run without the GIL and share no state
# --------------------------------------------------------------------------------------
def test_thread_pool_matches_serial():
    rng = np.random.default_rng(11)
    jobs = []
    for i, name in enumerate(FAMILIES * 2):
        kind = list(KINDS)[i % len(KINDS)]
        grid_of, layout = KINDS[kind]
        grid = grid_of(32 if kind == "1d" else 16)
        x = rng.standard_normal((64,) + grid)
        if i % 3 == 0:
            x = x.astype(np.float32)
        jobs.append((x, name, grid, layout, i % 4 or None))

    def run(job):
        x, name, grid, layout, levels = job
        c = wt.forward(x, name, shape=grid, levels=levels, layout=layout)
        return c, wt.inverse(c, name, shape=grid, levels=levels, layout=layout)

    serial = [run(job) for job in jobs]
    with ThreadPoolExecutor(max_workers=4) as pool:
        threaded = list(pool.map(run, jobs))
    for (c0, b0), (c1, b1) in zip(serial, threaded):
        assert c0.dtype == c1.dtype
        np.testing.assert_array_equal(c0, c1)
        np.testing.assert_array_equal(b0, b1)


# --------------------------------------------------------------------------------------
# Errors: each names the argument at fault
# --------------------------------------------------------------------------------------
def _z(*shape, dtype=np.float64):
    return np.zeros(shape, dtype=dtype)


_NAN = np.array([0.0, np.nan, 1.0, 2.0])
_INF = np.array([0.0, 1.0, -np.inf, 2.0])

ERRORS = {
    # grid / shape sizes
    "n=48": (lambda: wt.forward(_z(48), "db2"), ValueError,
             r"shape side = 48 is not a power of two"),
    "n=1": (lambda: wt.forward(_z(1), "db2"), ValueError, r"shape side = 1 is not a power of two"),
    "n=0": (lambda: wt.forward(_z(3, 0), "db2", shape=(0,)), ValueError, r"shape side = 0"),
    "2-D 48": (lambda: wt.forward(_z(48, 48), "db2"), ValueError, r"shape side = 48"),
    "inverse n=12": (lambda: wt.inverse(_z(12), "db2", shape=(12,)), ValueError,
                     r"shape side = 12 is not a power of two"),
    "basis n=48": (lambda: wt.basis_matrix("db2", 48), ValueError, r"shape side = 48"),
    "basis n=1": (lambda: wt.basis_matrix("db2", 1), ValueError, r"shape side = 1"),
    # levels
    "levels too high": (lambda: wt.forward(_z(8), "db2", levels=4), ValueError,
                        r"levels = 4 is out of range.*0 <= levels <= 3"),
    "levels negative": (lambda: wt.forward(_z(8), "db2", levels=-1), ValueError,
                        r"levels = -1 is out of range"),
    "levels 2-D too high": (lambda: wt.forward(_z(8, 8), "db2", levels=5), ValueError,
                            r"levels = 5 is out of range"),
    "levels float": (lambda: wt.forward(_z(8), "db2", levels=1.5), TypeError,
                     r"levels must be an integer"),
    "levels integral float": (lambda: wt.forward(_z(8), "db2", levels=2.0), TypeError,
                              r"levels must be an integer"),
    "levels str": (lambda: wt.forward(_z(8), "db2", levels="2"), TypeError,
                   r"levels must be an integer"),
    "levels bool": (lambda: wt.forward(_z(8), "db2", levels=True), TypeError,
                    r"levels must be an integer"),
    "inverse levels": (lambda: wt.inverse(_z(8), "db2", shape=(8,), levels=9), ValueError,
                       r"levels = 9 is out of range"),
    "basis levels": (lambda: wt.basis_matrix("db2", 8, levels=4), ValueError,
                     r"levels = 4 is out of range"),
    # non-finite values
    "NaN": (lambda: wt.forward(_NAN, "db2"), ValueError, r"x contains 1 NaN or Inf"),
    "Inf": (lambda: wt.forward(_INF, "db2"), ValueError, r"x contains 1 NaN or Inf"),
    "inverse NaN": (lambda: wt.inverse(_NAN, "db2", shape=(4,)), ValueError,
                    r"c contains 1 NaN or Inf"),
    "float32 Inf": (lambda: wt.forward(_INF.astype(np.float32), "db2"), ValueError,
                    r"x contains 1 NaN or Inf"),
    # shapes
    "grid mismatch": (lambda: wt.forward(_z(3, 8), "db2", shape=(16,)), ValueError,
                      r"x has shape \(3, 8\).*shape \(16,\)"),
    "grid larger than x": (lambda: wt.forward(_z(8), "db2", shape=(8, 8)), ValueError,
                           r"x has shape \(8,\).*shape \(8, 8\)"),
    "coefficient count": (lambda: wt.inverse(_z(2, 63), "db2", shape=(8, 8)), ValueError,
                          r"c has shape \(2, 63\).*64 coefficients"),
    "non-square": (lambda: wt.forward(_z(8, 16), "db2"), ValueError,
                   r"shape = \(8, 16\): 2-D grids must be square"),
    "non-square inverse": (lambda: wt.inverse(_z(128), "db2", shape=(8, 16)), ValueError,
                           r"shape = \(8, 16\): 2-D grids must be square"),
    "non-square basis": (lambda: wt.basis_matrix("db2", (4, 8)), ValueError,
                         r"shape = \(4, 8\)"),
    "bad cube": (lambda: wt.forward(_z(5, 8, 8), "db2", shape=(5, 8, 8)), ValueError,
                 r"cube map has shape \(6, n, n\)"),
    "bad cube face": (lambda: wt.forward(_z(6, 8, 4), "db2", shape=(6, 8, 4)), ValueError,
                      r"cube map"),
    "4-D grid": (lambda: wt.forward(_z(2, 2, 2, 2), "db2", shape=(2, 2, 2, 2)), ValueError,
                 r"expected \(n,\), \(n, n\) or a cube map"),
    "grid float": (lambda: wt.forward(_z(8), "db2", shape=8.0), TypeError, r"shape must be an int"),
    "grid None in tuple": (lambda: wt.forward(_z(8), "db2", shape=(None,)), TypeError, r"shape"),
    # layout
    "bad layout": (lambda: wt.forward(_z(8, 8), "db2", layout="Standard"), ValueError,
                   r"layout = 'Standard' is unknown"),
    "layout None": (lambda: wt.forward(_z(8, 8), "db2", layout=None), ValueError,
                    r"layout = None is unknown"),
    "inverse layout": (lambda: wt.inverse(_z(64), "db2", shape=(8, 8), layout="mallat"),
                       ValueError, r"layout = 'mallat'"),
    "basis layout": (lambda: wt.basis_matrix("db2", (8, 8), layout="x"), ValueError,
                     r"layout = 'x'"),
    # dtypes
    "complex": (lambda: wt.forward(_z(8, dtype=complex), "db2"), TypeError, r"x is complex"),
    "complex64": (lambda: wt.forward(_z(8, dtype=np.complex64), "db2"), TypeError,
                  r"x is complex"),
    "inverse complex": (lambda: wt.inverse(_z(8, dtype=complex), "db2", shape=(8,)), TypeError,
                        r"c is complex"),
    "object": (lambda: wt.forward(np.array([1.0, "a"] * 4, dtype=object), "db2"), TypeError,
               r"x must be a real numeric array"),
    "strings": (lambda: wt.forward(np.array(["a"] * 8), "db2"), TypeError,
                r"x must be a real numeric array"),
}


@pytest.mark.parametrize("case", list(ERRORS))
def test_bad_input_is_refused_with_a_clear_error(case):
    call, exc, pattern = ERRORS[case]
    with pytest.raises(exc, match=pattern):
        call()


def test_errors_suggest_a_fix():
    with pytest.raises(ValueError, match=r"pad the signal to 32 or 64"):
        wt.forward(_z(48), "db2")
    with pytest.raises(ValueError, match=r"nan_to_num"):
        wt.forward(_NAN, "db2")


@pytest.mark.parametrize("grid", [(8.5,), ("8",)])
def test_non_integer_grid_entries_are_refused(grid):
    with pytest.raises(TypeError, match="shape"):
        wt.forward(_z(8), "db2", shape=grid)


def test_scalar_input_is_refused():
    with pytest.raises(ValueError, match="x is a scalar"):
        wt.forward(np.float64(3.0), "db2")
