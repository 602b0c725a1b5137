"""Each mapping of docs/pywavelets.md against PyWavelets itself."""
from __future__ import annotations

import math
import warnings

import numpy as np
import pytest
import pywt

import wavetensor as wt

J, N = 6, 64


def _wavedec(x, name, level, axis=-1):
    with warnings.catch_warnings():
        warnings.filterwarnings("ignore", message="Level value", category=UserWarning)
        return pywt.wavedec(x, name, mode="periodization", level=level, axis=axis)


@pytest.mark.parametrize("name", ["haar", "db3", "sym5", "coif2"])
def test_forward_is_wavedec_periodization_at_full_depth(rng, name):
    x = rng.standard_normal((3, N))
    ref = np.concatenate(_wavedec(x, name, J), axis=-1)
    np.testing.assert_allclose(wt.forward(x, name, shape=(N,)), ref, rtol=0, atol=1e-9)
    back = wt.inverse(ref, name, shape=(N,))
    with warnings.catch_warnings():
        warnings.filterwarnings("ignore", message="Level value", category=UserWarning)
        edges = [N >> lev for lev in range(J, 0, -1)]          # as in docs/pywavelets.md
        rec = pywt.waverec(np.split(ref, edges, axis=-1), name, mode="periodization")
    np.testing.assert_allclose(back, rec, rtol=0, atol=1e-9)
    np.testing.assert_allclose(back, x, rtol=0, atol=1e-9)


def test_default_levels_differ_from_wavedec_and_how_to_match(rng):
    x = rng.standard_normal(N)
    w = pywt.Wavelet("db3")
    default = np.concatenate(pywt.wavedec(x, "db3", mode="periodization"))
    assert pywt.dwt_max_level(N, w.dec_len) == 3 < J
    assert np.abs(wt.forward(x, "db3") - default).max() > 0.5        # the documented trap
    matched = wt.forward(x, "db3", levels=pywt.dwt_max_level(N, w.dec_len))
    np.testing.assert_allclose(matched, default, rtol=0, atol=1e-9)


@pytest.mark.parametrize("name", ["db2", "sym4"])
def test_2d_layouts(rng, name):
    img = rng.standard_normal((16, 16))
    with warnings.catch_warnings():
        warnings.filterwarnings("ignore", message="Level value", category=UserWarning)
        coeffs = pywt.wavedec2(img, name, mode="periodization", level=4)
    flat = [coeffs[0].ravel()] + [b.ravel() for lev in coeffs[1:] for b in lev]
    np.testing.assert_allclose(wt.forward(img, name), np.concatenate(flat), rtol=0, atol=1e-9)
    rows = np.concatenate(_wavedec(img, name, 4, axis=1), axis=1)
    both = np.concatenate(_wavedec(rows, name, 4, axis=0), axis=0)
    np.testing.assert_allclose(wt.forward(img, name, layout="standard"), both.ravel(),
                               rtol=0, atol=1e-9)


@pytest.mark.parametrize("spelling, name", [("d6", "db3"), ("D6", "db3"), ("h", "haar"),
                                            ("d4", "db2"), ("D8", "db4"), ("COIF5", "coif5"),
                                            ("sym5", "sym5"), ("SYM5", "sym5"), ("Db1", "haar")])
def test_aliases_are_case_insensitive(spelling, name):
    assert wt.canonical(spelling) == name
    x = np.arange(16.0)
    np.testing.assert_array_equal(wt.forward(x, spelling), wt.forward(x, name))


@pytest.mark.parametrize("name", ["haar", "db1", "db3", "sym8", "coif2", "db20", "coif11"])
def test_pywt_wavelet_objects_are_accepted(rng, name):
    w = pywt.Wavelet(name)
    assert wt.canonical(w) == wt.canonical(name)
    x = rng.standard_normal(N)
    np.testing.assert_array_equal(wt.forward(x, w), wt.forward(x, name))
    F = [wt.forward(x, f) for f in (w, "haar")]
    assert wt.product_integral(F, (w, "haar"), (N,)) == pytest.approx(float(x @ x), rel=1e-13)


def test_non_orthogonal_and_custom_pywt_wavelets_are_refused():
    with pytest.raises(ValueError, match="not an orthogonal wavelet"):
        wt.canonical(pywt.Wavelet("bior2.2"))
    db3 = pywt.Wavelet("db3")
    bank = [np.asarray(f) * (1 + 1e-6) for f in db3.filter_bank]
    with pytest.raises(ValueError, match="custom filter banks"):
        wt.forward(np.zeros(8), pywt.Wavelet("db3", filter_bank=bank))


def test_grid_is_a_deprecated_name_of_shape(rng):
    x = rng.standard_normal((2, 8, 8))
    with pytest.warns(DeprecationWarning, match="use shape="):
        old = wt.forward(x, "db2", grid=(8, 8))
    np.testing.assert_array_equal(old, wt.forward(x, "db2", shape=(8, 8)))
    np.testing.assert_array_equal(old, wt.forward(x, "db2", (8, 8)))          # positional
    with pytest.raises(TypeError, match="both"):
        wt.forward(x, "db2", shape=(8, 8), grid=(8, 8))


NEW = ([f"db{i}" for i in range(11, 39)] + [f"sym{i}" for i in range(11, 21)]
       + [f"coif{i}" for i in range(6, 18)])
#: The longest coiflets (72-102 taps), shipped last (docs/pywavelets.md).
LONG_COIFLETS = [f"coif{i}" for i in range(12, 18)]


def test_every_orthogonal_pywt_family_is_supported():
    ours = set(wt.families())
    for fam in ("haar", "db", "sym", "coif"):
        for name in pywt.wavelist(fam):
            assert wt.canonical(name) in ours, name
    assert set(NEW) <= ours and set(LONG_COIFLETS) <= ours
    with pytest.raises(ValueError, match="unknown wavelet family"):
        wt.canonical("coif18")                      # PyWavelets stops at coif17


@pytest.mark.parametrize("name", NEW)
def test_new_families_meet_the_same_standard(name):
    """Within 1e-10 of PyWavelets' table, orthonormal to 1e-14, and the transform equals
    wavedec with that table at PyWavelets' own maximal level on a longer signal."""
    fam, pub = wt.get_family(name), pywt.Wavelet(name)
    assert np.abs(fam.dec_lo - np.asarray(pub.dec_lo)).max() <= 1e-10
    W = wt.basis_matrix(name, 64)
    assert np.abs(W @ W.T - np.eye(64)).max() <= 1e-14
    x = np.random.default_rng(len(name)).standard_normal(512)
    level = max(1, pywt.dwt_max_level(512, pub.dec_len))
    ref = np.concatenate(_wavedec(x, pub, level))
    assert np.abs(wt.forward(x, name, levels=level) - ref).max() <= 1e-10 * math.sqrt(512)


@pytest.mark.parametrize("name", LONG_COIFLETS)
def test_long_coiflets_match_pywavelets(name, rng):
    """coif12-coif17 against pywt.Wavelet(name): the filter to 1e-10, an orthonormal basis to
    1e-14, and wt.forward equal to wavedec(mode="periodization") at full depth on a grid
    longer than the filter (n = 128 > 102 taps: the coarse levels wrap, as in docs/design.md §2.1)."""
    k = int(name[4:])
    pub, fam = pywt.Wavelet(name), wt.get_family(name)
    assert fam.filter_length == pub.dec_len == 6 * k
    assert fam.vanishing_moments == pub.vanishing_moments_psi == 2 * k
    assert np.abs(fam.dec_lo - np.asarray(pub.dec_lo)).max() <= 1e-10
    assert np.abs(fam.dec_hi - np.asarray(pub.dec_hi)).max() <= 1e-10
    assert wt.canonical(pub) == name and wt.canonical(name.upper()) == name
    n, J = 128, 7
    W = wt.basis_matrix(name, n)
    assert np.abs(W @ W.T - np.eye(n)).max() <= 1e-14
    x = rng.standard_normal((2, n))
    ref = np.concatenate(_wavedec(x, pub, J), axis=-1)
    c = wt.forward(x, name, shape=(n,))
    assert np.abs(c - ref).max() <= 1e-12
    np.testing.assert_allclose(c, x @ W.T, rtol=0, atol=1e-12)
    assert np.abs(wt.inverse(c, name, shape=(n,)) - x).max() <= 1e-12
    assert np.abs(wt.forward(x, pub, shape=(n,)) - c).max() == 0       # pywt.Wavelet = its name


@pytest.mark.parametrize("name", LONG_COIFLETS)
def test_long_coiflets_on_the_interval(name, rng):
    """Boundary-adapted bases of the long coiflets at n = 64 (levels shorter than the filter:
    polynomial spaces, docs/interval.md): orthonormal, and the transform exact.  (At n = 256
    the construction takes 15-35 s per family on two cores: not tested here.)"""
    n = 64
    W = wt.basis_matrix(name, n, boundary="interval")
    assert np.abs(W @ W.T - np.eye(n)).max() <= 1e-14
    x = rng.standard_normal(n)
    c = wt.forward(x, name, boundary="interval")
    np.testing.assert_allclose(c, W @ x, rtol=0, atol=1e-13)
    assert np.abs(wt.inverse(c, name, shape=(n,), boundary="interval") - x).max() <= 1e-13
