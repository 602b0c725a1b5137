"""Shared test configuration: a deterministic hypothesis profile and PyWavelets references.

The references build ``pywt.Wavelet`` objects from wavetensor's own (repaired) filters, so
that the comparison checks the transform and the coefficient order, not the filter tables.
"""
from __future__ import annotations

import contextlib
import os
import types
import warnings
import zlib

import numpy as np
import pytest
import pywt
from hypothesis import HealthCheck, settings

import wavetensor as wt

# When a property test fails, hypothesis's pytest plugin imports libcst (to suggest a patch),
# which raises a DeprecationWarning; under filterwarnings=error that turns a plain test failure
# into an INTERNALERROR that hides the report.  Import it once here, quietly.
with warnings.catch_warnings():
    warnings.simplefilter("ignore", DeprecationWarning)
    try:
        import hypothesis.extra._patching  # noqa: F401
    except Exception:  # pragma: no cover - optional dependency chain
        pass

# Deterministic: the same examples on every run and every machine (no example database,
# no deadline: CI machines are slow and noisy).
settings.register_profile(
    "wavetensor",
    derandomize=True,
    database=None,
    deadline=None,
    max_examples=40,
    print_blob=True,
    suppress_health_check=[HealthCheck.too_slow],
)
# A heavier profile for an occasional deep run: HYPOTHESIS_PROFILE=thorough pytest
settings.register_profile("thorough", parent=settings.get_profile("wavetensor"),
                          max_examples=500)
settings.load_profile(os.environ.get("HYPOTHESIS_PROFILE", "wavetensor"))

# ---------------------------------------------------------------------------------------
# PyWavelets references (docs/design.md §2.1), with wavetensor's filters
# ---------------------------------------------------------------------------------------
_WAVELETS: dict[str, pywt.Wavelet] = {}


def pywt_wavelet(name) -> pywt.Wavelet:
    """A ``pywt.Wavelet`` carrying exactly wavetensor's filters for ``name``."""
    fam = wt.get_family(name)
    if fam.name not in _WAVELETS:
        lo, hi = fam.dec_lo, fam.dec_hi
        _WAVELETS[fam.name] = pywt.Wavelet(fam.name + "_wt",
                                           filter_bank=(lo, hi, lo[::-1], hi[::-1]))
    return _WAVELETS[fam.name]


@contextlib.contextmanager
def _quiet():
    """Suppress pywt's "Level value ... too high" warning (deep periodized levels are fine)."""
    with warnings.catch_warnings():
        warnings.filterwarnings("ignore", message="Level value", category=UserWarning)
        yield


def ref_forward_1d(x, name, levels, axis=-1):
    """``concatenate(pywt.wavedec(x, level=levels, mode="periodization"))`` along ``axis``."""
    with _quiet():
        coeffs = pywt.wavedec(x, pywt_wavelet(name), mode="periodization", level=levels,
                              axis=axis)
    return np.concatenate(coeffs, axis=axis)


def ref_forward_2d(x, name, levels, layout):
    """Canonical 2-D coefficients of ``x`` (batch + (n, n)) as batch + (n*n,)."""
    batch = x.shape[:-2]
    if layout == "standard":
        y = ref_forward_1d(x, name, levels, axis=-1)
        y = ref_forward_1d(y, name, levels, axis=-2)
        return y.reshape(batch + (-1,))
    with _quiet():
        coeffs = pywt.wavedec2(x, pywt_wavelet(name), mode="periodization", level=levels,
                               axes=(-2, -1))
    blocks = [coeffs[0].reshape(batch + (-1,))]
    for detail in coeffs[1:]:                      # coarsest to finest, each (cH, cV, cD)
        blocks.extend(d.reshape(batch + (-1,)) for d in detail)
    return np.concatenate(blocks, axis=-1)


def ref_forward(x, name, grid, levels, layout="nonstandard"):
    """Reference for ``wt.forward(x, name, shape=grid, levels=levels, layout=layout)``."""
    grid = tuple(grid)
    if len(grid) == 1:
        return ref_forward_1d(x, name, levels)
    if len(grid) == 2:
        return ref_forward_2d(x, name, levels, layout)
    # cube map (6, n, n): six independent faces, index = face * n^2 + index within face
    batch = x.shape[:-3]
    return ref_forward_2d(x, name, levels, layout).reshape(batch + (-1,))


@pytest.fixture
def rng(request):
    """A numpy Generator seeded from the test's node id: stable across runs and machines."""
    return np.random.default_rng(zlib.crc32(request.node.nodeid.encode()))


@pytest.fixture(scope="session")
def pywt_ref():
    """PyWavelets references with wavetensor's filters: ``.wavelet(name)``,
    ``.forward(x, name, grid, levels, layout)``, ``.forward_1d(x, name, levels, axis)``."""
    return types.SimpleNamespace(wavelet=pywt_wavelet, forward=ref_forward,
                                 forward_1d=ref_forward_1d, forward_2d=ref_forward_2d,
                                 quiet=_quiet)


# ---------------------------------------------------------------------------------------
# Tensor cache: tests never read or write the real user cache (docs/design.md §5)
# ---------------------------------------------------------------------------------------
@pytest.fixture(scope="session")
def _session_tensor_cache(tmp_path_factory):
    return tmp_path_factory.mktemp("wavetensor-cache")


@pytest.fixture(autouse=True)
def _isolated_tensor_cache(_session_tensor_cache, monkeypatch):
    """Point ``WAVETENSOR_CACHE`` at a per-session temporary folder for every test."""
    monkeypatch.setenv("WAVETENSOR_CACHE", str(_session_tensor_cache))
