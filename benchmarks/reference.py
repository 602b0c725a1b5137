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


def strong_reference_triple_tensor(families, shape, levels=None, rel_tol=64 * np.finfo(float).eps,
                                   batch_rows=2048):
    """(coords (3, nnz), data) of the discrete triple tensor: the *strong* numpy reference.

    What a careful numpy + PyWavelets user writes (issue 24), against which the
    engine's speed is stated:

    * the overlapping pairs (i, j) come from one sparse product of the two
      support patterns (scipy), not a scan per i;
    * **i <-> j symmetry**: when the first two factors share a family, only the
      pairs i <= j are transformed and every entry (i, j, k) with i < j is
      mirrored to (j, i, k) (C_ijk = C_jik);
    * **batched PyWavelets calls**: the products w_i ⊙ w_j of many pairs (many i
      at once, ``batch_rows`` products per call) go through one ``wavedec``
      (``wavedec2`` in 2-D) along the last axes;
    * the result is put in lexicographic order without sorting the entries:
      the pairs (mirrored ones included) are sorted once and each pair's
      k-sorted segment is gathered, so it is the same sorted COO as
      ``BindingTensor.coords``.

    Entries with |C| at or below rel_tol * max|W| are dropped, as in
    :func:`reference_triple_tensor`.  ``tests/test_reference.py`` checks it
    entry by entry against the engine on small sizes.
    """
    import scipy.sparse as sp

    shape = tuple(shape)
    n = shape[-1]
    levels = int(np.log2(n)) if levels is None else levels
    fa, fb, fc = families
    Wa = wt.basis_matrix(fa, shape, levels=levels)
    symmetric = wt.get_family(fa).name == wt.get_family(fb).name
    Wb = Wa if symmetric else wt.basis_matrix(fb, shape, levels=levels)
    wavelet_c = _pywt_wavelet(fc)
    N = Wa.shape[0]
    thresh = rel_tol * max(np.abs(Wa).max(), np.abs(Wb).max())
    Ma = sp.csr_array((Wa != 0).astype(np.float32))
    Mb = Ma if symmetric else sp.csr_array((Wb != 0).astype(np.float32))
    overlap = (Ma @ Mb.T).tocoo()
    I, J = overlap.row.astype(np.int64), overlap.col.astype(np.int64)
    if symmetric:
        keep = I <= J
        I, J = I[keep], J[keep]
    order = np.argsort(I * N + J)
    I, J = I[order], J[order]
    ks, vs, counts = [], [], []
    for s in range(0, I.size, batch_rows):
        bi, bj = I[s:s + batch_rows], J[s:s + batch_rows]
        c = _transform((Wa[bi] * Wb[bj]).reshape((bi.size,) + shape), wavelet_c, shape, levels)
        p, k = np.nonzero(np.abs(c) > thresh)          # row-major: pair, then k ascending
        ks.append(k)
        vs.append(c[p, k])
        counts.append(np.bincount(p, minlength=bi.size))
    K, V, counts = np.concatenate(ks), np.concatenate(vs), np.concatenate(counts)
    if not symmetric:                                  # pairs in (i, j) order: already sorted
        return np.stack([np.repeat(I, counts), np.repeat(J, counts), K]), V
    # Mirror: every pair (i, j), i < j, also stands for (j, i); order all pairs once (a sort of
    # the pairs, not of the entries) and gather each pair's segment of k-sorted entries.
    seg = np.concatenate([[0], np.cumsum(counts)[:-1]])
    off = np.flatnonzero(I != J)
    first = np.concatenate([I, J[off]])
    second = np.concatenate([J, I[off]])
    src = np.concatenate([np.arange(I.size), off])
    order = np.argsort(first * N + second)
    first, second, src = first[order], second[order], src[order]
    lengths = counts[src]
    out_start = np.cumsum(lengths) - lengths
    idx = np.repeat(seg[src] - out_start, lengths) + np.arange(int(lengths.sum()))
    return np.stack([np.repeat(first, lengths), np.repeat(second, lengths), K[idx]]), V[idx]
