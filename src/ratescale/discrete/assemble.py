"""Global matrices and forces of the rigid-body network (spec §2 nodal forces, §5 mass, §8.B).

With the strain operator B of :mod:`ratescale.discrete.kinematics` and facet weights A·l:

* internal forces ``f_int = Bᵀ (A·l·t)`` (t: (m, 3) tractions in the facet frame),
* secant stiffness ``K = Bᵀ diag(A·l·(1−ω)·D) B`` with D = (E0, αE0, αE0),
* consistent mass: block diagonal, one 6×6 block per body about its nucleus.
"""

from __future__ import annotations

import numba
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


#: Facets per chunk of :meth:`EffectivePattern._add_facets` (20 MB of blocks).
_FACET_CHUNK = 16384


@numba.njit(cache=True)
def _accumulate(data, slot, local):
    """data[slot] += local entry by entry, in order, skipping slots < 0 (a prescribed DOF)."""
    for f in range(slot.shape[0]):
        for e in range(slot.shape[1]):
            s = slot[f, e]
            if s >= 0:
                data[s] += local[f, e]


@numba.njit(cache=True)
def _body_columns(facet_bodies, position, n_bodies, n):
    """The body graph behind the CSC pattern of :class:`EffectivePattern`: every block couples
    all six DOFs of two bodies, so column (q, c) holds the free DOFs of q's neighbours (q
    included) in increasing order. Returns, per body q, its sorted unique neighbours
    ``neighbours[start[q]:start[q] + count[q]]``, the free rows before each of them in the
    column (``offset``), the rank of every DOF among its body's free DOFs (``rank``, −1 if
    prescribed) and indptr (n + 1,)."""
    m = facet_bodies.shape[0]
    start = np.zeros(n_bodies + 1, np.int64)
    for f in range(m):
        start[facet_bodies[f, 0] + 1] += 1
        start[facet_bodies[f, 1] + 1] += 1
    for q in range(n_bodies):
        start[q + 1] += start[q] + 1  # + 1: the body itself
    neighbours = np.empty(start[n_bodies], np.int64)
    fill = start[:-1].copy()
    for q in range(n_bodies):
        neighbours[fill[q]] = q
        fill[q] += 1
    for f in range(m):
        a, b = facet_bodies[f, 0], facet_bodies[f, 1]
        neighbours[fill[a]] = b
        fill[a] += 1
        neighbours[fill[b]] = a
        fill[b] += 1
    free_count = np.zeros(n_bodies, np.int64)
    rank = np.full(6 * n_bodies, -1, np.int64)
    for q in range(n_bodies):
        for k in range(6):
            if position[6 * q + k] >= 0:
                rank[6 * q + k] = free_count[q]
                free_count[q] += 1
    count = np.zeros(n_bodies, np.int64)
    offset = np.zeros(start[n_bodies], np.int64)
    column_length = np.zeros(n_bodies, np.int64)
    for q in range(n_bodies):
        segment = np.sort(neighbours[start[q]:start[q + 1]])
        rows = 0
        for i in range(segment.size):
            if i == 0 or segment[i] != segment[i - 1]:
                at = start[q] + count[q]
                neighbours[at] = segment[i]
                offset[at] = rows
                rows += free_count[segment[i]]
                count[q] += 1
        column_length[q] = rows
    indptr = np.zeros(n + 1, np.int64)
    for q in range(n_bodies):
        for k in range(6):
            c = position[6 * q + k]
            if c >= 0:
                indptr[c + 1] = column_length[q]
    for c in range(n):
        indptr[c + 1] += indptr[c]
    return start, count, neighbours, offset, rank, indptr


@numba.njit(cache=True)
def _neighbour_index(start, count, neighbours, q, p):
    """Index of body p in q's sorted neighbour list (p must be there)."""
    lo, hi = start[q], start[q] + count[q]
    while lo < hi:
        mid = (lo + hi) // 2
        if neighbours[mid] < p:
            lo = mid + 1
        else:
            hi = mid
    return lo


@numba.njit(cache=True)
def _fill_pattern(start, count, neighbours, offset, rank, indptr, position, dofs,
                  indices, slot, mass_slot):
    """Fill the row indices of every column, the slot of every facet-block entry (entry
    12·i + j: row dofs[f, i], column dofs[f, j]; −1 where it touches a prescribed DOF) and of
    every mass-block entry (36·q + 6·k + l: row (q, k), column (q, l))."""
    n_bodies = count.size
    for q in range(n_bodies):
        for k in range(6):
            c = position[6 * q + k]
            if c < 0:
                continue
            at = indptr[c]
            for i in range(start[q], start[q] + count[q]):
                p = neighbours[i]
                for l in range(6):
                    r = position[6 * p + l]
                    if r >= 0:
                        indices[at] = r
                        at += 1
    for f in range(dofs.shape[0]):
        for j in range(12):
            col_dof = dofs[f, j]
            c = position[col_dof]
            if c < 0:
                continue
            q = col_dof // 6
            for i in range(12):
                row_dof = dofs[f, i]
                if position[row_dof] >= 0:
                    e = _neighbour_index(start, count, neighbours, q, row_dof // 6)
                    slot[f, 12 * i + j] = indptr[c] + offset[e] + rank[row_dof]
    for q in range(n_bodies):
        own = offset[_neighbour_index(start, count, neighbours, q, q)]
        for k in range(6):
            if position[6 * q + k] < 0:
                continue
            for l in range(6):
                c = position[6 * q + l]
                if c >= 0:
                    mass_slot[36 * q + 6 * k + l] = indptr[c] + own + rank[6 * q + k]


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
        if np.any(np.diff(free) <= 0):
            raise ValueError("the free DOFs must be strictly increasing")
        position = np.full(n_dof, -1, dtype=np.int64)
        position[free] = np.arange(free.size)
        self.n = int(free.size)
        # ``strain_blocks``: the (values, dofs) of kinematics.strain_blocks when the caller holds
        # them already (~50 MB at 800 µm).
        self.blocks, dofs = (kinematics.strain_blocks(meso) if strain_blocks is None
                             else strain_blocks)
        dofs = np.ascontiguousarray(dofs, dtype=np.int64)
        graph = _body_columns(np.ascontiguousarray(dofs[:, [0, 6]] // 6), position,
                              meso.n_bodies, self.n)
        self.nnz = int(graph[-1][-1])
        index_type = np.int32 if self.nnz < 2**31 else np.int64
        self.indptr = graph[-1].astype(index_type)
        self.indices = np.empty(self.nnz, index_type)
        # Place of every entry of every facet block in the data array, −1 where the entry
        # touches a prescribed DOF.
        self._slot = np.full((len(dofs), 144), -1, dtype=index_type)
        mass_slot = np.full(36 * meso.n_bodies, -1, dtype=np.int64)
        _fill_pattern(*graph, position, dofs, self.indices, self._slot, mass_slot)
        kept = mass_slot >= 0
        self._mass_data = np.zeros(self.nnz)
        # (+ 0.0: a −0.0 mass entry is stored as +0.0, as a sum into zeros gives it.)
        mass = np.asarray(meso.mass, dtype=float).reshape(-1)
        self._mass_data[mass_slot[kept]] = mass[kept] + 0.0
        self._weights = None
        self._stiffness_data = None
        self._buffer = None

    def _add_facets(self, data: np.ndarray, facets: np.ndarray | None,
                    weights: np.ndarray) -> None:
        """data += the blocks Bᵀ diag(weights) B of ``facets`` (weights (k, 3)).

        ``facets`` None: every facet, into zero ``data``, in chunks (the blocks of all facets
        at once take 1.2 kB per facet, 0.8 GB at 1.6 mm), each entry added in facet order,
        which is what one ``np.bincount`` over all of them gives.
        """
        if facets is None:
            for begin in range(0, self._slot.shape[0], _FACET_CHUNK):
                part = slice(begin, begin + _FACET_CHUNK)
                local = block_products(self.blocks[part], weights[part])
                _accumulate(data, self._slot[part], local.reshape(-1, 144))
            return
        local = block_products(self.blocks[facets], weights).reshape(-1, 144)
        slot = self._slot[facets]
        keep = slot >= 0
        if keep.sum() > self.nnz // 8:
            data += np.bincount(slot[keep], weights=local[keep], minlength=self.nnz)
        else:  # a few facets: no pass over the whole data array (as np.add.at, in order)
            _accumulate(data, slot, local)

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
            self._add_facets(self._stiffness_data, None, w)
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
