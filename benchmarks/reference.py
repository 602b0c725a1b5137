"""The reference a numpy + PyWavelets user writes for binding coefficients.

For each basis function w_i of the first factor, take the rows w_j of the
second factor whose support overlaps it, form the products w_i ⊙ w_j, and
transform them (batched) with PyWavelets in the third factor's basis: the
result's k-th coefficient is C_ijk = Σ_x w_i w_j w_k.  Entries at or below
the round-off threshold are dropped, as the engine does.  Output is in
lexicographic order by construction.
"""
from __future__ import annotations

import warnings

import numpy as np
import pywt

import wavetensor as wt


def _pywt_wavelet(family):
    fam = wt.get_family(family)
    return pywt.Wavelet(fam.name + "_ref", filter_bank=(fam.dec_lo, fam.dec_hi,
                                                        fam.dec_lo[::-1], fam.dec_hi[::-1]))


def _transform(batch, wavelet, shape, levels):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")   # pywt warns about deep levels; periodization is exact
        if len(shape) == 1:
            parts = pywt.wavedec(batch, wavelet, mode="periodization", level=levels, axis=-1)
            return np.concatenate(parts, axis=-1)
        coeffs = pywt.wavedec2(batch, wavelet, mode="periodization", level=levels, axes=(-2, -1))
        m = batch.shape[0]
        flat = [coeffs[0].reshape(m, -1)] + [c.reshape(m, -1) for det in coeffs[1:] for c in det]
        return np.concatenate(flat, axis=-1)


def reference_triple_tensor(families, shape, levels=None, rel_tol=64 * np.finfo(float).eps,
                            batched=True):
    """(coords (3, nnz), data) of the discrete triple tensor, 1-D or 2-D nonstandard.

    ``batched=False`` is the literal loop: one PyWavelets call per overlapping
    pair (i, j).  ``batched=True`` stacks all pairs of one i into a single
    call, the faster version a careful numpy user writes.
    """
    shape = tuple(shape)
    n = shape[-1]
    levels = int(np.log2(n)) if levels is None else levels
    fa, fb, fc = families
    Wa = wt.basis_matrix(fa, shape, levels=levels)
    Wb = wt.basis_matrix(fb, shape, levels=levels)
    wavelet_c = _pywt_wavelet(fc)
    Na = Wa.shape[0]
    nz_b = Wb != 0
    coords, values = [], []
    thresh = rel_tol * max(np.abs(Wa).max(), np.abs(Wb).max())
    for i in range(Na):
        support = Wa[i] != 0
        js = np.flatnonzero(nz_b[:, support].any(axis=1))
        if js.size == 0:
            continue
        prods = (Wa[i] * Wb[js]).reshape((js.size,) + shape)
        if batched:
            c = _transform(prods, wavelet_c, shape, levels)
        else:
            c = np.concatenate([_transform(p[None], wavelet_c, shape, levels) for p in prods])
        jj, kk = np.nonzero(np.abs(c) > thresh)
        coords.append(np.stack([np.full(jj.size, i), js[jj], kk]))
        values.append(c[jj, kk])
    return np.concatenate(coords, axis=1), np.concatenate(values)
