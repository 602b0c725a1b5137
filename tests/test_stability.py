"""Where methods fail (issue #6): each test asserts a documented limit or failure mode.

The numbers behind every assertion are measured and charted by ``benchmarks/stability.py``
(``docs/stability.md``).  Sections:

* sampled quadrature against the exact continuous coefficients (convergence order, and the
  error at the paper's own resolution);
* float32 against float64 (tensor rounding, the product-integral identity, relighting), with a
  derived rounding-error bound;
* PyWavelets' published symlet filters against wavetensor's repaired ones;
* coarse levels that wrap around the period, ``levels = 0`` and ``n = 2``;
* extreme and degenerate inputs (budget 1, zero/constant/spike signals, NaN/Inf, huge requests,
  mismatched arguments);
* pruning: the reported error against the true one, as a function of the tolerance.
"""
from __future__ import annotations

import math
import time
import tracemalloc
import warnings

import numpy as np
import pytest
import pywt

import wavetensor as wt
from wavetensor.relight._pixel import ground_truth
from wavetensor.relight._relighter import WaveletRelighter

U32 = np.finfo(np.float32).eps / 2          # unit round-off of float32 (2**-24)
EPS32 = np.finfo(np.float32).eps


# ---------------------------------------------------------------------------------------
# helpers
# ---------------------------------------------------------------------------------------
def gamma(m, u=U32):
    """Higham's γ_m = m u / (1 − m u): the rigorous bound for m chained roundings."""
    return m * u / (1 - m * u)


def dense_exact(fams, n, mode="continuous"):
    return wt.binding_tensor(fams, (n,), mode=mode, cache=False).todense()


def rel_max(a, b):
    return float(np.abs(a - b).max() / np.abs(b).max())


def fit_order(qs, errs):
    return float(-np.polyfit(np.log(qs), np.log(errs), 1)[0])


def float32_terms(T, F, G, H):
    """The terms C_ijk F_i G_j H_k in float64 and evaluated in float32 arithmetic."""
    c = T.coords
    t64 = T.data * F[c[0]] * G[c[1]] * H[c[2]]
    f32 = [np.asarray(v, dtype=np.float32) for v in (F, G, H)]
    t32 = T.data.astype(np.float32) * f32[0][c[0]] * f32[1][c[1]] * f32[2][c[2]]
    assert t32.dtype == np.float32
    return t64, t32


def sequential_sum32(t32):
    """Left-to-right float32 summation (what a plain loop, or one GPU thread, does)."""
    return float(np.cumsum(t32, dtype=np.float32)[-1])


def published_basis(name, n):
    """W (n, n) of PyWavelets' *published* filter table (periodization, full depth)."""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", UserWarning)     # "Level value ... too high"
        blocks = pywt.wavedec(np.eye(n), pywt.Wavelet(name), mode="periodization",
                              level=int(math.log2(n)), axis=-1)
    return np.concatenate(blocks, axis=-1).T


def orth_defect(W):
    return float(np.abs(W @ W.T - np.eye(W.shape[0])).max())


def cube_factors(rng, n, P):
    """Synthetic (V, T, L) on a (6, n, n) cube map: binary visibility, positive lobes."""
    y, x = np.meshgrid(np.linspace(0, 1, n), np.linspace(0, 1, n), indexing="ij")
    V = ((x + y)[None, None] > 2 * rng.random((P, 6, 1, 1))).astype(np.float64)
    T = np.exp(-3 * (x[None, None] - rng.random((P, 6, 1, 1))) ** 2) / (6 * n * n)
    L = np.stack([1 + np.sin(3 * x) * np.cos(2 * y) * k / 6 for k in range(1, 7)])
    return V, T, L[..., None] * np.array([1.0, 0.5, 0.2])


@pytest.fixture
def memory_budget():
    """Set the memory budget for one test; restores the default afterwards."""
    yield wt.set_memory_budget
    wt.set_memory_budget(None)


# ---------------------------------------------------------------------------------------
# 1. Sampled quadrature against the exact continuous coefficients
# ---------------------------------------------------------------------------------------
QUAD_N = 16
QUAD_Q = (8, 16, 32, 64)


@pytest.mark.parametrize("fams, lo, hi", [
    (("db2", "db2", "db2"), 2.2, 3.0),           # one family: higher order (measured 2.5)
    (("db3", "db3", "db3"), 2.7, 3.3),           # measured 3.0
    (("haar", "db3", "db2"), 0.9, 1.1),          # mixed families: first order
    (("db2", "db3", "db3"), 0.9, 1.1),
    (("haar", "db3", "db3"), 0.9, 1.1),
])
def test_quadrature_converges_at_measured_order(fams, lo, hi):
    exact = dense_exact(fams, QUAD_N)
    errs = [rel_max(wt.quadrature_tensor(fams, (QUAD_N,), q), exact) for q in QUAD_Q]
    assert all(b < a for a, b in zip(errs, errs[1:])), errs          # decreases with q
    assert lo <= fit_order(QUAD_Q, errs) <= hi, errs


def test_quadrature_exact_for_haar():
    fams = ("haar",) * 3
    exact = dense_exact(fams, QUAD_N)
    for q in (1, 2, 8, 64):
        assert rel_max(wt.quadrature_tensor(fams, (QUAD_N,), q), exact) <= 1e-13


#: Documented floor: at the paper's resolution (oversample 1) the sampled quadrature of any
#: D4/D6 mix is off by more than 10 % of max|C| (measured 0.22 … 1.4).
PAPER_RESOLUTION_FLOOR = 0.1


@pytest.mark.parametrize("fams", [("db2",) * 3, ("db3",) * 3, ("haar", "db3", "db3"),
                                  ("haar", "db3", "db2"), ("db2", "db3", "db3")])
def test_quadrature_unusable_at_paper_resolution(fams):
    exact = dense_exact(fams, QUAD_N)
    q1 = wt.quadrature_tensor(fams, (QUAD_N,), 1)
    assert rel_max(q1, exact) > PAPER_RESOLUTION_FLOOR
    # ... and q = 1 *is* the discrete tensor (rescaled): exact for pixel sums, not integrals.
    discrete = dense_exact(fams, QUAD_N, mode="discrete")
    np.testing.assert_allclose(q1, QUAD_N ** 0.5 * discrete, rtol=0, atol=1e-13)


def test_mixed_quadrature_needs_huge_oversampling():
    """First order: reaching 1e-3 relative for (haar, db3, db2) needs q > 1000."""
    fams = ("haar", "db3", "db2")
    exact = dense_exact(fams, QUAD_N)
    e64 = rel_max(wt.quadrature_tensor(fams, (QUAD_N,), 64), exact)
    q_needed = 64 * e64 / 1e-3                 # order 1 extrapolation
    assert q_needed > 1000


# ---------------------------------------------------------------------------------------
# 2. float32 against float64
# ---------------------------------------------------------------------------------------
MIX = ("haar", "db3", "db3")


def test_float32_tensor_rounding_is_half_an_ulp():
    T = wt.binding_tensor(MIX, (256,), cache=False)
    rel = np.abs(T.data.astype(np.float32).astype(np.float64) - T.data) / np.abs(T.data)
    assert rel.max() <= U32                           # round-to-nearest: ≤ eps32 / 2
    assert rel.max() > U32 / 4                        # ... and the rounding is really there
    assert 0.1 * U32 < np.median(rel) < 0.9 * U32


def _identity_errors(rng, n, seeds):
    """Relative float32 errors of Σ C F G H (sequential and numpy pairwise) vs Σ f g h."""
    T = wt.binding_tensor(MIX, (n,), cache=False)
    out = []
    for _ in range(seeds):
        f, g, h = rng.random((3, n)) + 0.5
        F, G, H = (wt.forward(x, a) for x, a in zip((f, g, h), MIX))
        t64, t32 = float32_terms(T, F, G, H)
        exact = float(np.sum(f * g * h))
        A = float(np.abs(t64).sum())                  # Σ |terms|
        out.append((abs(sequential_sum32(t32) - exact), abs(float(t32.sum()) - exact), A,
                    exact))
    return T.nnz, out


def test_float32_identity_error_grows_with_n_within_bound(rng):
    """Sequential float32 error grows like sqrt(nnz) and stays below sqrt(nnz)·eps32·Σ|t|.

    Each term carries 7 roundings (C, F, G, H to float32, three products) and, summed left
    to right, up to nnz − 1 additions: rigorously |err| ≤ γ_{nnz+6} Σ|t|.  Rounding errors
    behave like independent zero-mean variables, so the realistic (probabilistic, Higham &
    Mary 2019) bound replaces nnz·u by λ·sqrt(nnz)·u; λ = 2 (i.e. c = 1 in eps32 units) holds
    with margin (measured c ≤ 0.3).  numpy's pairwise np.sum grows only like log(nnz).
    """
    rel_seq = {}
    for n in (16, 64, 256, 1024):
        nnz, rows = _identity_errors(rng, n, 6)
        for seq, pair, A, _exact in rows:
            assert seq <= gamma(nnz + 6) * A
            assert seq <= 1.0 * math.sqrt(nnz) * EPS32 * A
            assert pair <= gamma(math.ceil(math.log2(nnz)) + 26) * A
            assert pair <= 10 * U32 * A                # pairwise: no growth with n
        rel_seq[n] = np.mean([seq / exact for seq, _, _, exact in rows])
    assert rel_seq[1024] > 3 * rel_seq[16]            # grows with n (sqrt(nnz): ~30x)
    assert rel_seq[1024] < 1e-4                       # but float32 stays usable here


def test_float32_identity_error_grows_with_retained_coefficients(rng):
    n = 1024
    T = wt.binding_tensor(MIX, (n,), cache=False)
    f, g, h = rng.random((3, n)) + 0.5
    F, G, H = (wt.forward(x, a) for x, a in zip((f, g, h), MIX))
    errs, counts = [], []
    for budget in (8, 32, 128, 512, 1024):
        kept = []
        for v in (F, G, H):
            keep = np.zeros(n, dtype=bool)
            keep[np.argsort(-np.abs(v))[:budget]] = True
            kept.append(np.where(keep, v, 0.0))
        t64, t32 = float32_terms(T, *kept)
        nz = t64 != 0
        t64, t32 = t64[nz], t32[nz]
        k = t64.size
        ref = math.fsum(t64)
        A = float(np.abs(t64).sum())
        err = abs(sequential_sum32(t32) - ref)
        assert err <= gamma(k + 6) * A
        assert err <= math.sqrt(k) * EPS32 * A
        errs.append(err / A)
        counts.append(k)
    assert counts == sorted(counts) and counts[-1] > 100 * counts[0]
    assert np.mean(errs[-2:]) > 3 * np.mean(errs[:2])


@pytest.mark.parametrize("budgets", [(None, None, None), (16, 16, 16)])
def test_float32_relighting_sums(rng, budgets):
    """Relighting B_p = V_pᵀ M T_p (M = Σ_k C_ijk L_k) in float32 vs float64.

    Per vertex, each term V_i M_ij T_j carries 5 roundings (V, M, T, two products) and the
    sparse row sums chain at most nnz(V_p) + nnz(T_p) additions:
    |err_p| ≤ γ_{nnz(V_p) + nnz(T_p) + 5} · |V_p|ᵀ |M| |T_p|.
    """
    vb, tb, lb = budgets
    V, T, L = cube_factors(rng, 8, 20)
    R = WaveletRelighter(V, T, v_budget=vb, t_budget=tb)
    B64 = R.relight(L, l_budget=lb)
    Lc = R.lighting_coefficients(L, lb)
    V32, T32 = R.Vc.astype(np.float32), R.Tc.astype(np.float32)
    kV, kT = np.diff(R.Vc.indptr), np.diff(R.Tc.indptr)
    for ch in range(Lc.shape[1]):
        M = R.contract(Lc[:, ch])
        M32 = M.astype(np.float32)
        B32 = np.asarray((V32 @ M32).multiply(T32).sum(axis=1)).ravel()
        assert B32.dtype == np.float32
        A = np.asarray((abs(R.Vc) @ abs(M)).multiply(abs(R.Tc)).sum(axis=1)).ravel()
        err = np.abs(B32 - B64[:, ch])
        assert np.all(err <= gamma(kV + kT + 5) * A + 1e-300)
        rel = err.max() / np.abs(B64[:, ch]).max()
        assert 1e-9 < rel < 1e-5                     # float32 visible, but harmless here
    # The pixel-domain ground truth in float32 (one dot product of 6 n² terms per vertex).
    gt64 = ground_truth(V, T, L)
    P, N = V.shape[0], V[0].size
    gt32 = (V.reshape(P, N).astype(np.float32) * T.reshape(P, N).astype(np.float32)) \
        @ L.reshape(N, -1).astype(np.float32)
    A = (np.abs(V.reshape(P, N)) * np.abs(T.reshape(P, N))) @ np.abs(L.reshape(N, -1))
    assert np.all(np.abs(gt32 - gt64) <= gamma(N + 4) * A)


# ---------------------------------------------------------------------------------------
# 3. Filter tables: PyWavelets' published symlets against the repaired filters
# ---------------------------------------------------------------------------------------
#: Symlets whose published tables carry a defect (docs/filters.md); sym9, sym10 are ~1e-14.
DEFECTIVE_SYMLETS = ("sym2", "sym3", "sym4", "sym5", "sym6", "sym7", "sym8")


@pytest.mark.parametrize("name", DEFECTIVE_SYMLETS)
def test_published_symlet_orthonormality_defect(name):
    n = 64
    published = orth_defect(published_basis(name, n))
    repaired = orth_defect(wt.basis_matrix(name, n))
    assert published > 1e-13                         # far above round-off ...
    assert published < 1e-10
    assert repaired <= 2e-15                         # ... which the repair restores
    # the measured defect is the one docs/filters.md and Family.published_defect report
    assert 0.5 <= published / wt.get_family(name).published_defect <= 2


def test_sym3_defect_is_near_1e_11():
    d = orth_defect(published_basis("sym3", 64))
    assert 5e-12 < d < 1e-10


@pytest.mark.parametrize("name", ["sym3", "sym2", "sym6"])
def test_published_filters_break_the_triple_product_identity(rng, name):
    """Σ C F G H = Σ f g h holds only to the filters' defect with published tables."""
    n = 64
    Wp = published_basis(name, n)
    Cp = np.einsum("ix,jx,kx->ijk", Wp, Wp, Wp)
    fams = (name,) * 3
    T = wt.binding_tensor(fams, (n,), cache=False)
    pub, rep = [], []
    for _ in range(4):
        f, g, h = rng.random((3, n))
        exact = float(np.sum(f * g * h))
        pub.append(abs(np.einsum("ijk,i,j,k->", Cp, Wp @ f, Wp @ g, Wp @ h) - exact) / exact)
        F, G, H = (wt.forward(x, name) for x in (f, g, h))
        rep.append(abs(wt.product_integral([F, G, H], fams, (n,)) - exact) / exact)
    assert max(pub) > 5e-14                          # broken at the defect level
    assert max(rep) <= 1e-14                         # repaired: round-off
    # the two tensors differ by about the defect, not by round-off
    assert 1e-13 < np.abs(Cp - T.todense()).max() < 1e-10


def test_published_daubechies_filters_need_no_repair():
    for name in ("db2", "db3", "coif5"):
        Wp = published_basis(name, 32)
        assert orth_defect(Wp) <= 2e-15
        np.testing.assert_allclose(Wp, wt.basis_matrix(name, 32), rtol=0, atol=1e-15)


# ---------------------------------------------------------------------------------------
# 4. Wrap-around levels, levels = 0, n = 2
# ---------------------------------------------------------------------------------------
@pytest.mark.parametrize("shape, layout", [
    ((8,), "nonstandard"), ((16,), "nonstandard"), ((8, 8), "nonstandard"),
    ((8, 8), "standard"), ((6, 4, 4), "nonstandard"), ((6, 4, 4), "standard")])
def test_wraparound_levels_exact(shape, layout, pywt_ref):
    """coif5 (support 29) at full depth on 4…16 samples: coarse functions wrap many times."""
    fams = ("coif5", "haar", "coif5")
    Ws = [wt.basis_matrix(f, shape, layout=layout) for f in fams]
    for W in Ws:
        assert orth_defect(W) <= 2e-15
    T = wt.binding_tensor(fams, shape, layout=layout, cache=False)
    ref = np.einsum("ix,jx,kx->ijk", *Ws)
    np.testing.assert_allclose(T.todense(), ref, rtol=0, atol=1e-14)
    if len(shape) == 1:                               # the basis is still PyWavelets' one
        n = shape[0]
        ref_W = pywt_ref.forward_1d(np.eye(n), "coif5", int(math.log2(n))).T
        np.testing.assert_allclose(Ws[0], ref_W, rtol=0, atol=1e-14)


@pytest.mark.parametrize("n", [4, 8])
def test_wraparound_continuous_exact(n):
    """Continuous mode periodizes Λ over several wraps: coif5³ still matches quadrature."""
    fams = ("coif5",) * 3
    C = dense_exact(fams, n)
    np.testing.assert_allclose(C[0], np.eye(n), rtol=0, atol=1e-13)   # Ψ_0 = 1
    assert rel_max(wt.quadrature_tensor(fams, (n,), 64), C) < 1e-12


@pytest.mark.parametrize("shape", [(8,), (4, 4), (6, 2, 2)])
@pytest.mark.parametrize("fams", [("haar", "db3", "db3"), ("coif5", "sym5", "db10")])
def test_levels_zero_is_the_pixel_basis(shape, fams):
    T = wt.binding_tensor(fams, shape, levels=0, cache=False)
    N = T.shape[0]
    assert T.nnz == N
    np.testing.assert_array_equal(T.coords, np.tile(np.arange(N), (3, 1)))   # C_iii only
    np.testing.assert_array_equal(T.data, np.ones(N))                         # exactly 1
    x = np.random.default_rng(0).random(shape)
    np.testing.assert_array_equal(wt.forward(x, fams[1], levels=0), x.ravel())


#: The continuous n = 2 tensor of the longest coiflets takes 10-33 s each on two cores
#: (connection coefficients of 72-102-tap filters): slow, run by CI.
_N2_SLOW = {f"coif{i}" for i in range(12, 18)}


@pytest.mark.parametrize("name", [pytest.param(f, marks=pytest.mark.slow) if f in _N2_SLOW
                                  else f for f in wt.families()])
def test_n2_every_family(name):
    fams = (name, "haar", name)
    for shape in [(2,), (2, 2)]:
        Ws = [wt.basis_matrix(f, shape) for f in fams]
        for W in Ws:
            # each entry of W W^T is a sum of N products: a few ulps per term, whatever the
            # BLAS kernel's summation order (1.1e-15 under OPENBLAS_CORETYPE=Nehalem)
            assert orth_defect(W) <= 4 * W.shape[0] * np.finfo(float).eps
        T = wt.binding_tensor(fams, shape, cache=False)
        np.testing.assert_allclose(T.todense(), np.einsum("ix,jx,kx->ijk", *Ws),
                                   rtol=0, atol=1e-15)
    C = wt.binding_tensor((name,) * 3, (2,), mode="continuous", cache=False).todense()
    np.testing.assert_allclose(C[0], np.eye(2), rtol=0, atol=1e-13)


# ---------------------------------------------------------------------------------------
# 5. Extreme and degenerate inputs
# ---------------------------------------------------------------------------------------
def test_relighter_budget_one(rng):
    V, T, L = cube_factors(rng, 8, 20)
    gt = ground_truth(V, T, L)
    full = WaveletRelighter(V, T).relight(L)
    assert np.linalg.norm(full - gt) <= 1e-13 * np.linalg.norm(gt)
    R = WaveletRelighter(V, T, v_budget=1, t_budget=1)
    B = R.relight(L, l_budget=1)
    assert B.shape == gt.shape and np.all(np.isfinite(B))
    assert R.stored_per_vertex == 2 and R.last_timing["l_nonzeros"] == 1
    err = np.linalg.norm(B - gt) / np.linalg.norm(gt)
    # Works, but says little: one coefficient per factor is one face's scaling coefficient;
    # a vertex whose V, T and L coefficients sit on different faces is relit to exactly 0.
    assert 0.5 < err <= 1.0                          # measured 0.98 … 1.0
    zero = np.all(B == 0, axis=1)
    assert zero.mean() >= 0.5
    assert np.all(np.isin(R.Vc.indices, np.arange(6) * 64))       # the face averages
    errs = [np.linalg.norm(WaveletRelighter(V, T, v_budget=b, t_budget=b).relight(L, b) - gt)
            for b in (4, 64)]
    assert errs[1] < errs[0] < err * np.linalg.norm(gt)


@pytest.mark.parametrize("shape", [(16,), (8, 8), (6, 4, 4)])
def test_zero_signals_integrate_to_exact_zero(shape):
    fams = ("haar", "db3", "coif5")
    F = [wt.forward(np.zeros(shape), f) for f in fams]
    assert all(np.count_nonzero(v) == 0 for v in F)
    assert wt.product_integral(F, fams, shape) == 0.0


@pytest.mark.parametrize("name", wt.families())
def test_constant_signal_has_only_scaling_coefficients(name):
    c = 0.7
    for shape in [(16,), (8, 8)]:
        X = wt.forward(np.full(shape, c), name)
        N = X.size
        assert X[0] == pytest.approx(c * math.sqrt(N), rel=1e-14)
        assert np.abs(X[1:]).max() <= 1e-14 * c * math.sqrt(N)
    X = wt.forward(np.full((6, 4, 4), c), name)                 # one per cube face
    faces = np.arange(6) * 16
    np.testing.assert_allclose(X[faces], 4 * c, rtol=1e-14)
    assert np.abs(np.delete(X, faces)).max() <= 1e-14
    X = wt.forward(np.full(16, c), name, levels=2)              # coarse block: 4 equal entries
    np.testing.assert_allclose(X[:4], 2 * c, rtol=1e-14)
    assert np.abs(X[4:]).max() <= 1e-14


@pytest.mark.parametrize("shape", [(16,), (8, 8), (6, 4, 4)])
@pytest.mark.parametrize("fams", [("haar", "db3", "db2"), ("coif5", "sym5", "db10")])
def test_constant_product_integral(shape, fams):
    c = 0.7
    F = [wt.forward(np.full(shape, c), f) for f in fams]
    N = math.prod(shape)
    assert wt.product_integral(F, fams, shape) == pytest.approx(N * c**3, rel=1e-14)


@pytest.mark.parametrize("shape", [(16,), (8, 8), (6, 4, 4)])
def test_single_pixel_spike(shape):
    fams = ("coif5", "sym5", "db10")
    e = np.zeros(shape)
    e.flat[5] = 1.0
    d = np.zeros(shape)
    d.flat[6] = 1.0
    F = [wt.forward(e, f) for f in fams]
    for f, v in zip(fams, F):                         # a spike's coefficients: a column of W
        np.testing.assert_allclose(v, wt.basis_matrix(f, shape)[:, 5], rtol=0, atol=1e-15)
    assert wt.product_integral(F, fams, shape) == pytest.approx(1.0, abs=1e-14)
    # Disjoint spikes: the exact answer 0 comes out of O(1) terms that cancel -> round-off.
    G = [F[0], F[1], wt.forward(d, fams[2])]
    assert abs(wt.product_integral(G, fams, shape)) <= 1e-14


@pytest.mark.parametrize("bad", [np.nan, np.inf, -np.inf])
def test_nonfinite_inputs_name_the_argument(bad):
    x = np.ones(16)
    x[3] = bad
    fams = ("haar", "db3", "db3")
    with pytest.raises(ValueError, match=r"^x contains 1 NaN or Inf"):
        wt.forward(x, "db3")
    with pytest.raises(ValueError, match=r"^c contains 1 NaN or Inf"):
        wt.inverse(x, "db3", shape=(16,))
    with pytest.raises(ValueError, match=r"factors\[1\] contains 1 NaN or Inf"):
        wt.product_integral([np.ones(16), x, np.ones(16)], fams, (16,))
    T = wt.binding_tensor(fams, (16,), cache=False)
    with pytest.raises(ValueError, match=r"vector contains 1 NaN or Inf"):
        T.contract(x, axis=1)
    V = np.ones((2, 6, 2, 2))
    Vbad = V.copy()
    Vbad[1, 2, 0, 1] = bad
    with pytest.raises(ValueError, match=r"^V contains 1 NaN or Inf"):
        WaveletRelighter(Vbad, V)
    with pytest.raises(ValueError, match=r"^T contains 1 NaN or Inf"):
        WaveletRelighter(V, Vbad)
    R = WaveletRelighter(V, V)
    with pytest.raises(ValueError, match=r"^lighting L contains 1 NaN or Inf"):
        R.relight(Vbad[1])


def test_huge_request_refused_quickly_without_allocating():
    t0 = time.perf_counter()
    T = wt.binding_tensor(("haar", "db3", "db3"), (6, 512, 512), cache=False)
    assert T.nnz > 10**11                            # counted from the factored form
    tracemalloc.start()
    try:
        for attr in ("coords", "data"):
            with pytest.raises(wt.MemoryBudgetError, match=r"T\.slice.*T\.contract"):
                getattr(T, attr)
        with pytest.raises(wt.MemoryBudgetError, match="slice"):
            T.todense()
        peak = tracemalloc.get_traced_memory()[1]
    finally:
        tracemalloc.stop()
    assert peak < 64 * 2**20                         # bookkeeping only, no entries
    assert time.perf_counter() - t0 < 15
    # the recommended alternative works: a slice at one of the finest indices is small
    S = T.slice(0, T.shape[0] - 1)
    assert 0 < S.nnz < 10**6


def test_contract_respects_the_memory_budget(memory_budget):
    T = wt.binding_tensor(("haar", "db3", "db3"), (6, 8, 8), cache=False)
    budget = 2 * 2**20
    memory_budget(budget)
    with pytest.raises(wt.MemoryBudgetError):
        T.coords                                      # 1.1e6 entries: refused
    tracemalloc.start()
    try:
        try:
            M = T.contract(np.ones(T.shape[0]), axis=2)
        except wt.MemoryBudgetError:
            return                                    # refusing is fine
        peak = tracemalloc.get_traced_memory()[1]
    finally:
        tracemalloc.stop()
    result = M.data.nbytes + M.indices.nbytes + M.indptr.nbytes
    assert peak <= 2 * budget + 4 * result, (peak, budget, result)


def test_mismatched_families_and_shapes():
    fams = ("haar", "db3", "db3")
    F = np.ones(16)
    with pytest.raises(ValueError, match="factor 2 has 8 coefficients; shape"):
        wt.product_integral([F, F, np.ones(8)], fams, (16,))
    with pytest.raises(ValueError, match="2 factors given for 3 families"):
        wt.product_integral([F, F], fams, (16,))
    with pytest.raises(ValueError, match="families has 1 entries"):
        wt.product_integral([F], ("haar",), (16,))
    with pytest.raises(ValueError, match="families has 5 entries"):
        wt.binding_tensor(("haar",) * 5, (16,))
    with pytest.raises(TypeError, match="not a string"):
        wt.binding_tensor("haar", (16,))
    with pytest.raises(ValueError, match="not an orthogonal wavelet"):
        wt.binding_tensor(("haar", "bior2.2", "db3"), (16,))
    with pytest.raises(ValueError, match="must be square"):
        wt.binding_tensor(fams, (8, 4))
    with pytest.raises(ValueError, match="not a power of two"):
        wt.product_integral([np.ones(12)] * 3, fams, (12,))
    T = wt.binding_tensor(fams, (16,), cache=False)
    with pytest.raises(ValueError, match="vector has 8 entries"):
        T.contract(np.ones(8), axis=1)
    V = np.ones((2, 6, 4, 4))
    with pytest.raises(ValueError, match="differ from"):
        WaveletRelighter(V, V, tensor=wt.binding_tensor(("haar", "db2", "db2"), (6, 4, 4),
                                                        cache=False))
    with pytest.raises(ValueError, match="does not match the cube map"):
        WaveletRelighter(V, V, tensor=wt.binding_tensor(fams, (6, 2, 2), cache=False))
    with pytest.raises(ValueError, match="lighting must have shape"):
        WaveletRelighter(V, V).relight(np.ones((6, 8, 8)))


# ---------------------------------------------------------------------------------------
# 6. Pruning: reported error against the true error
# ---------------------------------------------------------------------------------------
TOLS = (1e-14, 1e-12, 1e-10, 1e-8, 1e-6, 1e-4, 1e-3, 1e-2)


def true_pruning_error(T0, T):
    """Frobenius norm of T0 − T, T's entries being a subset of T0's (checked)."""
    k0 = np.ravel_multi_index(tuple(T0.coords), T0.shape)
    k = np.ravel_multi_index(tuple(T.coords), T.shape)
    pos = np.searchsorted(k0, k)
    assert np.all(pos < k0.size) and np.array_equal(k0[pos], k)   # pruning only removes
    diff = T0.data.copy()
    diff[pos] -= T.data
    assert np.all(diff[pos] == 0)                                   # kept entries untouched
    return float(np.sqrt(np.sum(diff**2)))


@pytest.mark.parametrize("fams, shape, layout, mode", [
    (("db3", "db3", "db3"), (64,), "nonstandard", "discrete"),
    (("haar", "db3", "db3"), (8, 8), "nonstandard", "discrete"),
    (("haar", "db3", "db3"), (8, 8), "standard", "discrete"),
    (("haar", "db3", "db2"), (6, 4, 4), "nonstandard", "discrete"),
    (("db2", "db3", "db3"), (32,), "nonstandard", "continuous"),
])
def test_pruning_error_is_reported_exactly(rng, fams, shape, layout, mode):
    kw = dict(layout=layout, mode=mode, cache=False)
    T0 = wt.binding_tensor(fams, shape, tol=0, **kw)
    x = [rng.standard_normal(shape) for _ in fams]
    F = [wt.forward(v, f) for v, f in zip(x, fams)]
    full = sum(T0.data * F[0][T0.coords[0]] * F[1][T0.coords[1]] * F[2][T0.coords[2]])
    norms = math.prod(np.linalg.norm(v) for v in F)
    last_err, last_nnz = 0.0, T0.nnz
    for tol in TOLS:
        T = wt.binding_tensor(fams, shape, tol=tol, **kw)
        true = true_pruning_error(T0, T)
        reported = T.stats["pruned_frobenius"]
        assert reported == pytest.approx(true, rel=1e-6, abs=1e-300)
        assert true >= last_err and T.nnz <= last_nnz                # monotone in tol
        last_err, last_nnz = true, T.nnz
        # what the number buys a user: |Σ (C0 − C) F G H| ≤ ‖C0 − C‖_F ‖F‖ ‖G‖ ‖H‖
        part = sum(T.data * F[0][T.coords[0]] * F[1][T.coords[1]] * F[2][T.coords[2]])
        assert abs(full - part) <= reported * norms * (1 + 1e-9) + 1e-13 * norms
    assert last_nnz < 0.9 * T0.nnz                  # tol = 1e-2 really saves entries


def test_default_tolerance_drops_only_round_off():
    """tol = 64 eps (default) drops entries ≤ round-off only: the identity stays exact."""
    T = wt.binding_tensor(("db3",) * 3, (64,), cache=False)
    T0 = wt.binding_tensor(("db3",) * 3, (64,), tol=0, cache=False)
    assert T.nnz < T0.nnz                            # round-off zeros are dropped ...
    assert T.stats["pruned_max"] <= 64 * np.finfo(float).eps
    assert T.stats["pruned_frobenius"] < 1e-14       # ... at a reported cost of round-off


def test_pruning_report_survives_the_cache():
    fams = ("db3",) * 3
    a = wt.binding_tensor(fams, (32,), tol=1e-3)
    b = wt.binding_tensor(fams, (32,), tol=1e-3)
    assert b.cache_info["status"] == "hit"
    assert b.stats["pruned_frobenius"] == a.stats["pruned_frobenius"] > 0
    assert b.nnz == a.nnz
