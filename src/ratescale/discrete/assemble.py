"""Global matrices and forces of the rigid-body network (spec §2 nodal forces, §5 mass, §8.B).

With the strain operator B of :mod:`ratescale.discrete.kinematics` and facet weights A·l:

* internal forces ``f_int = Bᵀ (A·l·t)`` (t: (m, 3) tractions in the facet frame),
* secant stiffness ``K = Bᵀ diag(A·l·(1−ω)·D) B`` with D = (E0, αE0, αE0),
* consistent mass: block diagonal, one 6×6 block per body about its nucleus.
"""

from __future__ import annotations

import numpy as np
import scipy.sparse as sp

from ratescale.meso.structure import Mesostructure

#: Smallest secant factor (1 − ω) put into matrices. Fully broken facets keep a vanishing
#: stiffness so that the sparsity pattern (and CHOLMOD's symbolic analysis) never changes; the
#: matrix only drives the iterations, the residual uses the exact tractions.
MIN_SECANT = 1e-6


def mass_matrix(meso: Mesostructure) -> sp.csr_matrix:
    """Block-diagonal consistent mass matrix (6n × 6n) [kg, kg m, kg m²]."""
    n = meso.n_bodies
    return sp.bsr_matrix((meso.mass, np.arange(n), np.arange(n + 1)), shape=(6 * n, 6 * n)).tocsr()


def internal_force(B: sp.csr_matrix, meso: Mesostructure, traction: np.ndarray) -> np.ndarray:
    """Internal force vector (6n,) [N, N m] from facet tractions (m, 3) [Pa]."""
    w = (meso.facet_area * meso.facet_length)[:, None] * traction
    return B.T @ w.ravel()


def stiffness_weights(meso: Mesostructure, stiffness: np.ndarray, omega: np.ndarray | None = None) -> np.ndarray:
    """Diagonal weights (3m,) of K = Bᵀ diag(w) B [N/m · m² ...].

    Parameters
    ----------
    stiffness : (3,) or (m, 3) float
        Elastic facet moduli D [Pa].
    omega : (m,) float, optional
        Damage; the factor 1 − ω is floored at :data:`MIN_SECANT`.
    """
    d = np.broadcast_to(np.asarray(stiffness, float), (meso.n_facets, 3))
    w = (meso.facet_area * meso.facet_length)[:, None] * d
    if omega is not None:
        w = w * np.maximum(1.0 - omega, MIN_SECANT)[:, None]
    return w.ravel()


def stiffness_matrix(B: sp.csr_matrix, weights: np.ndarray) -> sp.csr_matrix:
    """K = Bᵀ diag(weights) B (6n × 6n, symmetric positive semi-definite)."""
    return (B.T @ sp.diags(weights) @ B).tocsr()


def block_products(blocks: np.ndarray, weights: np.ndarray) -> np.ndarray:
    """Per-facet Gram blocks bᵀ diag(w) b: (k, 3, r) blocks and (k, 3) weights → (k, r, r)."""
    return np.matmul(np.transpose(blocks * weights[:, :, None], (0, 2, 1)), blocks)


def changed_facets(old: np.ndarray | None, new: np.ndarray) -> np.ndarray | None:
    """Facets whose weights (m, 3) differ between ``old`` and ``new``, for an incremental
    update; None when a full rebuild is due instead: no ``old`` (or another shape), or more than
    a quarter of the facets changed (a full build is then as cheap, and it clears the rounding
    that repeated increments accumulate)."""
    if old is None or old.shape != new.shape:
        return None
    changed = np.flatnonzero(np.any(new != old, axis=1))
    return None if 4 * changed.size > new.shape[0] else changed


class EffectivePattern:
    """Fixed-pattern assembly of K_eff = c·M + Bᵀ diag(w) B restricted to the free DOFs.

    scipy's sparse products drop entries that happen to cancel (regular geometries do that), so
    the pattern of ``Bᵀ diag(w) B`` would depend on the values and CHOLMOD's symbolic analysis
    could not be reused. Here the pattern is the union of all facet and mass blocks, fixed once;
    each facet's 12×12 block has a fixed place in the data array. The stiffness part of the data
    is kept between calls, and a call re-adds only the facets whose weights changed (their
    weight change times their blocks): after a few steps of a quasi-static run a few hundred of
    ~180,000 facets at 800 µm, where the full batched product costs a third of each
    refactorisation.

    Parameters
    ----------
    meso : Mesostructure
    free : (k,) int
        Free global DOFs, increasing.
    """

    def __init__(self, meso: Mesostructure, free: np.ndarray, strain_blocks=None):
        from ratescale.discrete import kinematics

        n_dof = 6 * meso.n_bodies
        position = np.full(n_dof, -1, dtype=np.int64)
        position[free] = np.arange(free.size)
        self.n = int(free.size)
        # ``strain_blocks``: the (values, dofs) of kinematics.strain_blocks when the caller holds
        # them already (~50 MB at 800 µm).
        self.blocks, dofs = (kinematics.strain_blocks(meso) if strain_blocks is None
                             else strain_blocks)
        fr = position[dofs]  # (m, 12)
        rows = np.broadcast_to(fr[:, :, None], fr.shape + (12,))
        cols = np.broadcast_to(fr[:, None, :], fr.shape + (12,))
        facet_keep = ((rows >= 0) & (cols >= 0)).reshape(len(fr), 144)
        bodies = np.arange(meso.n_bodies)
        mdofs = position[6 * bodies[:, None] + np.arange(6)]
        mrows = np.broadcast_to(mdofs[:, :, None], mdofs.shape + (6,))
        mcols = np.broadcast_to(mdofs[:, None, :], mdofs.shape + (6,))
        mkeep = ((mrows >= 0) & (mcols >= 0)).ravel()
        # Column-major keys give CSC order after sorting.
        fkey = (cols.reshape(len(fr), 144) * self.n + rows.reshape(len(fr), 144))[facet_keep]
        mkey = (mcols.ravel() * self.n + mrows.ravel())[mkeep]
        keys, inverse = np.unique(np.concatenate([fkey, mkey]), return_inverse=True)
        self.nnz = int(keys.size)
        # Place of every entry of every facet block in the data array, −1 where the entry
        # touches a prescribed DOF.
        index_type = np.int32 if self.nnz < 2**31 else np.int64
        self._slot = np.full((len(fr), 144), -1, dtype=index_type)
        self._slot[facet_keep] = inverse[: fkey.size]
        self.indices = (keys % self.n).astype(index_type)
        col = keys // self.n
        self.indptr = np.searchsorted(col, np.arange(self.n + 1)).astype(index_type)
        self._mass_data = np.bincount(inverse[fkey.size:], weights=meso.mass.ravel()[mkeep],
                                      minlength=self.nnz)
        self._weights = None
        self._stiffness_data = None
        self._buffer = None

    def _add_facets(self, data: np.ndarray, facets, weights: np.ndarray) -> None:
        """data += the blocks Bᵀ diag(weights) B of ``facets`` (weights (k, 3))."""
        local = block_products(self.blocks[facets], weights).reshape(-1, 144)
        slot = self._slot[facets]
        keep = slot >= 0
        if keep.sum() > self.nnz // 8:
            data += np.bincount(slot[keep], weights=local[keep], minlength=self.nnz)
        else:  # a few facets: no pass over the whole data array
            np.add.at(data, slot[keep], local[keep])

    def matrix(self, weights: np.ndarray, mass_factor: float,
               reuse_buffer: bool = False) -> sp.csc_matrix:
        """K_eff (k × k, CSC, fixed pattern) for facet weights (3m,) and c = ``mass_factor``.

        With ``reuse_buffer`` the values are written into one array kept by the pattern, which
        the next such call overwrites: for a caller that factorises the matrix at once (at
        800 µm a fresh 100 MB array per refactorisation cost ~0.9 s in page faults inside a
        long run, against 0.05 s for the whole assembly in a fresh process).
        """
        w = np.asarray(weights, dtype=float).reshape(-1, 3)
        changed = changed_facets(None if self._stiffness_data is None else self._weights, w)
        if changed is None:
            self._stiffness_data = np.zeros(self.nnz)
            self._add_facets(self._stiffness_data, slice(None), w)
        elif changed.size:
            self._add_facets(self._stiffness_data, changed, w[changed] - self._weights[changed])
        self._weights = w.copy()
        if reuse_buffer:
            if self._buffer is None:
                self._buffer = np.empty(self.nnz)
            data = np.multiply(self._mass_data, mass_factor, out=self._buffer)
            data += self._stiffness_data
        else:
            data = self._stiffness_data + mass_factor * self._mass_data
        return sp.csc_matrix((data, self.indices, self.indptr), shape=(self.n, self.n))
