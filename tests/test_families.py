"""Wavelet families: names, aliases, refusals and the repaired filters.

See docs/design.md §2.1 and docs/filters.md.
"""
from __future__ import annotations

import math
import re
import warnings

import numpy as np
import pytest
import pywt

import wavetensor as wt

FAMILIES = wt.families()
EXPECTED = (["haar"] + [f"db{i}" for i in range(2, 39)] + [f"sym{i}" for i in range(2, 21)]
            + [f"coif{i}" for i in range(1, 18)])
ALIASES = {"H": "haar", "D4": "db2", "D6": "db3", "D8": "db4", "Coif5": "coif5", "Sym5": "sym5"}
# Symlets whose published PyWavelets table is measurably not orthonormal (docs/filters.md);
# sym9 (4e-15) and sym10 (8e-14) are published accurately enough to fall below 1e-13.
BAD_PUBLISHED = [f"sym{i}" for i in range(2, 9)]


def _published_matrix(name, n=64):
    """The n x n periodized full-depth DWT matrix built by pywt from its published table."""
    J = int(math.log2(n))
    with warnings.catch_warnings():
        warnings.filterwarnings("ignore", message="Level value", category=UserWarning)
        rows = pywt.wavedec(np.eye(n), pywt.Wavelet(name), mode="periodization", level=J, axis=-1)
    return np.concatenate(rows, axis=-1).T       # row i = Ψ_i sampled on the grid


def _defect(W):
    return float(np.abs(W @ W.T - np.eye(W.shape[0])).max())


# --------------------------------------------------------------------------------------
# Names
# --------------------------------------------------------------------------------------
def test_families_are_the_canonical_pywt_names():
    assert FAMILIES == EXPECTED
    assert all(isinstance(f, str) for f in FAMILIES)
    names = wt.families()
    names.append("mutated")
    assert "mutated" not in wt.families()


@pytest.mark.parametrize("alias, name", sorted(ALIASES.items()))
def test_aliases(alias, name):
    assert wt.canonical(alias) == name
    fam = wt.get_family(alias)
    assert fam.name == name
    assert alias in fam.aliases
    np.testing.assert_array_equal(fam.dec_lo, wt.get_family(name).dec_lo)


def test_alias_transform_is_identical():
    x = np.random.default_rng(7).standard_normal((3, 32))
    for alias, name in ALIASES.items():
        np.testing.assert_array_equal(wt.forward(x, alias, shape=(32,)),
                                      wt.forward(x, name, shape=(32,)))


@pytest.mark.parametrize("spelling, name", [("Haar", "haar"), ("HAAR", "haar"), ("db1", "haar"),
                                            ("DB3", "db3"), (" sym4 ", "sym4"),
                                            ("Coif2", "coif2")])
def test_canonical_is_forgiving_about_case(spelling, name):
    assert wt.canonical(spelling) == name


@pytest.mark.parametrize("name", FAMILIES)
def test_canonical_names_map_to_themselves(name):
    assert wt.canonical(name) == name
    assert wt.canonical(wt.get_family(name)) == name


@pytest.mark.parametrize("bad", ["bior1.3", "bior2.2", "rbio3.1", "dmey", "gaus1", "mexh",
                                 "morl", "cgau2", "shan", "fbsp", "cmor1.5-1.0"])
def test_non_orthogonal_families_are_refused(bad):
    with pytest.raises(ValueError, match="not an orthogonal") as info:
        wt.canonical(bad)
    _assert_lists_accepted(str(info.value))
    with pytest.raises(ValueError, match=re.escape(repr(bad))):
        wt.forward(np.zeros(8), bad)


@pytest.mark.parametrize("bad", ["foo", "", "db0", "db39", "db50", "sym1", "sym21", "coif0",
                                 "coif18", "coif20", "d5", "haar2"])
def test_unknown_families_are_refused(bad):
    with pytest.raises(ValueError, match="unknown wavelet family") as info:
        wt.get_family(bad)
    _assert_lists_accepted(str(info.value))
    with pytest.raises(ValueError, match="unknown wavelet family"):
        wt.basis_matrix(bad, 8)


def _assert_lists_accepted(message):
    for name in FAMILIES:
        assert re.search(rf"\b{name}\b", message), f"{name} missing from: {message}"
    for alias, name in ALIASES.items():
        assert f"{alias}={name}" in message


@pytest.mark.parametrize("bad", [
    3, None, 2.0, b"db3",
    ["db3"],
])
def test_family_must_be_a_string(bad):
    with pytest.raises(TypeError, match="family must be a string"):
        wt.canonical(bad)
    with pytest.raises(TypeError, match="family"):
        wt.forward(np.zeros(8), bad)


# --------------------------------------------------------------------------------------
# Filters
# --------------------------------------------------------------------------------------
@pytest.mark.parametrize("name", FAMILIES)
def test_filter_structure(name):
    fam = wt.get_family(name)
    lo, hi = fam.dec_lo, fam.dec_hi
    L = fam.filter_length
    assert lo.dtype == hi.dtype == np.float64 and lo.shape == hi.shape == (L,)
    assert not lo.flags.writeable and not hi.flags.writeable
    # Lengths and vanishing moments of each family.
    prefix = name.rstrip("0123456789")
    k = int(name[len(prefix):] or 1)
    expect_vm = {"haar": 1, "db": k, "sym": k, "coif": 2 * k}[prefix]
    expect_len = {"haar": 2, "db": 2 * k, "sym": 2 * k, "coif": 6 * k}[prefix]
    assert fam.vanishing_moments == expect_vm
    assert L == expect_len
    # Normalisation and exact orthonormality of the (repaired) filter itself.
    assert abs(math.fsum(lo) - math.sqrt(2)) <= 1e-15
    for m in range(L // 2):
        acc = math.fsum(lo[i] * lo[i + 2 * m] for i in range(L - 2 * m))
        assert abs(acc - (1.0 if m == 0 else 0.0)) <= 4e-16, (m, acc)
    # Quadrature mirror high-pass with PyWavelets' sign convention.
    np.testing.assert_array_equal(hi, [(-1.0) ** (i + 1) * lo[L - 1 - i] for i in range(L)])
    # Vanishing moments of the wavelet (moments taken about the filter centre: shift invariant,
    # better conditioned).
    centre = (L - 1) / 2
    kk = np.arange(L) - centre
    for q in range(expect_vm):
        terms = (-1.0) ** np.arange(L) * kk**q * lo
        assert abs(math.fsum(terms)) <= 1e-13 * np.abs(terms).sum() + 1e-15, q


@pytest.mark.parametrize("name", FAMILIES)
def test_family_record(name):
    fam = wt.get_family(name)
    assert isinstance(fam, wt.Family)
    assert fam.name == name
    assert fam.aliases == tuple(a for a, c in ALIASES.items() if c == name)
    assert fam.repaired_defect <= 1e-14
    assert fam.published_defect >= 0
    with pytest.raises(AttributeError):
        fam.name = "other"


@pytest.mark.parametrize("name", FAMILIES)
def test_filters_match_the_published_table(name):
    published = pywt.Wavelet(name)
    fam = wt.get_family(name)
    assert np.abs(np.asarray(published.dec_lo) - fam.dec_lo).max() < 1e-10
    assert np.abs(np.asarray(published.dec_hi) - fam.dec_hi).max() < 1e-10
    np.testing.assert_allclose(published.rec_lo, fam.dec_lo[::-1], rtol=0, atol=1e-10)
    np.testing.assert_allclose(published.rec_hi, fam.dec_hi[::-1], rtol=0, atol=1e-10)


@pytest.mark.parametrize("name", FAMILIES)
def test_published_defect_is_measured_and_repaired(name):
    """The defect of pywt's own table, measured here, matches what the family reports, and
    our basis is orthonormal to round-off whatever the published table does."""
    measured = _defect(_published_matrix(name))
    fam = wt.get_family(name)
    assert measured == pytest.approx(fam.published_defect, rel=0.25, abs=1e-15)
    ours = _defect(wt.basis_matrix(name, 64))
    assert ours <= 1e-14
    # Our basis is the published one, computed accurately.
    assert np.abs(wt.basis_matrix(name, 64) - _published_matrix(name)).max() < 1e-10


@pytest.mark.parametrize("name", BAD_PUBLISHED)
def test_published_symlets_are_not_orthonormal_but_ours_are(name):
    assert _defect(_published_matrix(name)) > 1e-13
    assert _defect(wt.basis_matrix(name, 64)) <= 1e-14


def test_db_and_coif_tables_are_already_accurate():
    for name in FAMILIES:
        if not name.startswith("sym"):
            assert _defect(_published_matrix(name)) <= 1e-14, name
