"""Ng, Ramamoorthi & Hanrahan (2004): closed-form Haar triple products, the relighting baseline.

For the 2-D nonstandard Haar basis (each cube-map face on its own), the discrete binding
coefficients C_ijk = sum_x Psi_i[x] Psi_j[x] Psi_k[x] are nonzero in three cases only
(docs/design.md §2.4):

1. all three are the same coarsest scaling function (value ``1/s`` for a node of side s pixels);
2. the three are the three different wavelet types of one node (value ``1/s``);
3. two are the same wavelet of a node q and the third is the scaling function or a wavelet at a
   *strictly coarser* node containing q: the value is the third function's constant value on q
   (``+-1/s'`` for a node of side s', since sum_x Psi_q[x]^2 = 1).

Everything else vanishes (two different wavelets of one node multiply to the third wavelet of
that node, which integrates any function that is constant on the node to zero).  With the
*ancestor matrix* A (A[i, j] = value of basis function j on the node of wavelet i, for the
ancestors j of i: the three wavelets of every strictly coarser node containing it and the
coarsest scaling function), the contraction with a lighting vector L is

    M = sum_k C_ijk L_k = diag(A L + w1 L_scaling) + G_L + diag(L) A + A^T diag(L)

where ``A L`` holds, for every node, the *parent-path sum* of the lighting (the value of its
coarser approximation on the node: case 3 with L the coarser function), ``diag(L) A`` and
``A^T diag(L)`` are case 3 with V or T the coarser function, and G_L (six entries per node) is
case 2.  M has O(N + |supp L| log N) nonzeros, each row O(log N) (plus the descendants of that
coefficient that the lighting keeps), so the per-vertex bilinear form V_p^T M T_p costs
O(nnz(V_p) log N): the sublinear evaluation of Ng et al., vectorised over all vertices by the
bilinear kernel of :mod:`wavetensor.relight._relighter`.

Every value here is taken from the sampled 1-D Haar prototypes of :mod:`wavetensor._blocks`, so
the sign conventions are those of the transform itself; :meth:`HaarTriple.coo` lists the whole
closed-form tensor, which the tests compare with the binding-tensor engine.
"""
from __future__ import annotations

import numpy as np
import scipy.sparse as sp

from wavetensor._blocks import PHI, PSI, blocks_2d_nonstandard, prototype
from wavetensor._validation import check_grid, check_layout, check_levels

__all__ = ["HaarTriple"]


class HaarTriple:
    """The closed-form Haar triple-product structure of a 2-D grid or cube map.

    Parameters
    ----------
    shape : (n, n) or (6, n, n)
        Grid of the signals (faces are independent).
    levels : int, optional
        Decomposition levels (default: full, log2 n).
    layout : {"nonstandard"}
        Only the nonstandard 2-D basis has Ng et al.'s closed form.

    Attributes
    ----------
    N : int
        Number of coefficients (6 n^2 for a cube map).
    A : scipy.sparse.csr_array, shape (N, N)
        The ancestor matrix (see the module docstring).
    """

    def __init__(self, shape, levels=None, layout="nonstandard"):
        shape, n, J = check_grid(shape, "shape")
        if len(shape) == 1:
            raise ValueError(f"shape = {shape}: the Haar closed form is for 2-D grids (n, n) "
                             f"or cube maps (6, n, n)")
        layout = check_layout(layout)
        if layout != "nonstandard":
            raise ValueError("the Haar closed form (Ng et al. 2004) needs layout='nonstandard'; "
                             "use the binding tensor for the standard layout")
        self.shape, self.n, self.levels = shape, n, check_levels(levels, J)
        self.faces = 6 if len(shape) == 3 else 1
        self.face_size = n * n
        self.N = self.faces * self.face_size
        self._build()

    # -- structure -----------------------------------------------------------------------------
    def _build(self):
        n, Lv, m = self.n, self.levels, self.face_size
        blocks = blocks_2d_nonstandard(Lv, n)
        proto = {(k, lev): prototype("haar", k, lev, n)[: 1 << lev]
                 for k in (PHI, PSI) for lev in range(1 if k == PSI else 0, Lv + 1)}
        scal = blocks[0]
        by_level = {}
        for b in blocks[1:]:
            by_level.setdefault(b.level, []).append(b)      # [H, V, D] per level

        def trans(side):
            r, c = np.divmod(np.arange(side * side), side)
            return r, c

        # ancestor matrix A: rows = wavelets i, cols = coarser wavelets / the scaling function
        rows, cols, vals = [], [], []
        for lev in range(1, Lv + 1) if Lv else ():
            for bi in by_level[lev]:
                ri, ci = trans(bi.side)
                i = bi.start + ri * bi.side + ci
                pr, pc = ri << lev, ci << lev                   # top-left pixel of the node
                anc = [(bj, lj) for lj in range(lev + 1, Lv + 1) for bj in by_level[lj]]
                anc.append((scal, Lv))
                for bj, lj in anc:
                    rj, cj = pr >> lj, pc >> lj
                    off_r, off_c = pr - (rj << lj), pc - (cj << lj)
                    v = proto[(bj.row_kind, lj)][off_r] * proto[(bj.col_kind, lj)][off_c]
                    rows.append(i)
                    cols.append(bj.start + rj * bj.side + cj)
                    vals.append(v)
        cat = (lambda x: np.concatenate(x)) if rows else (lambda x: np.zeros(0))
        a_rows = cat(rows).astype(np.int64)
        a_cols = cat(cols).astype(np.int64)
        a_vals = cat(vals).astype(np.float64)

        # case 2: the three wavelet types of one node, weight sum_x psi_H psi_V psi_D
        g_h, g_v, g_d, g_w = [], [], [], []
        for lev in range(1, Lv + 1) if Lv else ():
            bh, bv, bd = by_level[lev]
            r, c = trans(bh.side)
            local = r * bh.side + c
            w = (np.sum(proto[(bh.row_kind, lev)] * proto[(bv.row_kind, lev)]
                        * proto[(bd.row_kind, lev)])
                 * np.sum(proto[(bh.col_kind, lev)] * proto[(bv.col_kind, lev)]
                          * proto[(bd.col_kind, lev)]))
            g_h.append(bh.start + local)
            g_v.append(bv.start + local)
            g_d.append(bd.start + local)
            g_w.append(np.full(local.size, w))
        g = [np.concatenate(x) if x else np.zeros(0) for x in (g_h, g_v, g_d, g_w)]

        # case 1: three equal coarsest scaling functions
        s_idx = np.arange(scal.side * scal.side, dtype=np.int64) + scal.start
        w1 = float(np.sum(proto[(PHI, Lv)] ** 3) ** 2)

        # replicate per face
        F = self.faces
        off = (np.arange(F, dtype=np.int64) * m)[:, None]
        rep = lambda x: (np.asarray(x, np.int64)[None, :] + off).ravel()  # noqa: E731
        tile = lambda x: np.tile(np.asarray(x, np.float64), F)            # noqa: E731
        self._a = (rep(a_rows), rep(a_cols), tile(a_vals))
        self._g = (rep(g[0]), rep(g[1]), rep(g[2]), tile(g[3]))
        self._s = rep(s_idx)
        self._w1 = w1
        self.A = sp.csr_array((self._a[2], (self._a[0], self._a[1])), shape=(self.N, self.N))
        self.A.sort_indices()

    def __repr__(self):
        return (f"HaarTriple(shape={self.shape}, levels={self.levels}, "
                f"ancestor entries={self.A.nnz})")

    # -- the tensor itself ---------------------------------------------------------------------
    def coo(self):
        """Every nonzero C_ijk of the closed form: ``(coords (3, nnz), data)``, sorted
        lexicographically (the format of ``BindingTensor.coords`` / ``.data``)."""
        ar, ac, av = self._a
        gh, gv, gd, gw = self._g
        s = self._s
        parts = [
            (s, s, s, np.full(s.size, self._w1)),                    # case 1
            (gh, gv, gd, gw), (gh, gd, gv, gw), (gv, gh, gd, gw),    # case 2, all permutations
            (gv, gd, gh, gw), (gd, gh, gv, gw), (gd, gv, gh, gw),
            (ar, ar, ac, av), (ar, ac, ar, av), (ac, ar, ar, av),    # case 3, the coarser one
        ]                                                            # third, second, first
        coords = np.stack([np.concatenate([p[a] for p in parts]).astype(np.int64)
                           for a in range(3)])
        data = np.concatenate([p[3] for p in parts]).astype(np.float64)
        keep = data != 0
        coords, data = coords[:, keep], data[keep]
        order = np.lexsort(coords[::-1])
        return coords[:, order], data[order]

    # -- contraction with a lighting vector ------------------------------------------------------
    def _check_lighting(self, L):
        L = np.asarray(L, dtype=np.float64)
        scalar = L.ndim == 1
        L2 = L[:, None] if scalar else L
        if L2.ndim != 2 or L2.shape[0] != self.N:
            raise ValueError(f"lighting coefficients must have shape ({self.N},) or "
                             f"({self.N}, C), got {L.shape}")
        if not np.all(np.isfinite(L2)):
            raise ValueError("lighting coefficients must be finite")
        return L2, scalar

    def matrix_entries(self, L):
        """COO entries (rows, cols, data (nnz, C)) of M_c = sum_k C_ijk L[k, c], duplicates
        not yet summed; only terms whose lighting coefficient is nonzero are listed."""
        L, _ = self._check_lighting(L)
        ar, ac, av = self._a
        gh, gv, gd, gw = self._g
        s = self._s
        nz = np.any(L != 0, axis=1)
        # diag(A L): parent-path sums of the lighting on every wavelet's node, + case 1
        path = self.A @ L                                              # (N, C)
        diag = path
        diag[s] += self._w1 * L[s]
        drows = np.flatnonzero(np.any(diag != 0, axis=1))
        rows, cols, data = [drows], [drows], [diag[drows]]
        # case 2: G_L, six entries per node whose third coefficient is nonzero
        for (r, c, k) in ((gh, gv, gd), (gv, gh, gd), (gh, gd, gv), (gd, gh, gv),
                          (gv, gd, gh), (gd, gv, gh)):
            sel = nz[k]
            rows.append(r[sel])
            cols.append(c[sel])
            data.append(gw[sel, None] * L[k[sel]])
        # case 3 with V or T the coarser function: diag(L) A and A^T diag(L)
        sel = nz[ar]
        w = av[sel, None] * L[ar[sel]]
        rows += [ar[sel], ac[sel]]
        cols += [ac[sel], ar[sel]]
        data += [w, w]
        return (np.concatenate(rows).astype(np.int64), np.concatenate(cols).astype(np.int64),
                np.concatenate(data, axis=0))

    def contract(self, L):
        """M = sum_k C_ijk L_k as a CSR (N, N) array (what ``BindingTensor.contract(L, 2)``
        gives for Haar^3); for (N, C) lighting, a list of C matrices."""
        L2, scalar = self._check_lighting(L)
        rows, cols, data = self.matrix_entries(L2)
        mats = []
        for c in range(L2.shape[1]):
            M = sp.csr_array((data[:, c], (rows, cols)), shape=(self.N, self.N))
            M.sum_duplicates()
            M.eliminate_zeros()
            mats.append(M)
        return mats[0] if scalar else mats
