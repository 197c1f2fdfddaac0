"""Sparse symmetric positive-definite solves behind one interface: ``factorize(A).solve(b)``.

Back-ends
---------
``pardiso``
    Intel MKL PARDISO (the ``mkl`` wheel, :mod:`ratescale.discrete.pardiso`). Default when
    ``libmkl_rt`` loads: on the 800 µm matrices a refactorisation takes 2.0 s and a solve
    0.107 s on one core (CHOLMOD 4.9 s and 0.117 s), 1.2 s and 0.057 s on two (CHOLMOD 2.9 s
    and 0.090 s). ``precision="single"`` halves a solve's memory traffic again.
``cholmod``
    CHOLMOD supernodal Cholesky (scikit-sparse, needs the system SuiteSparse). Default when
    importable and MKL is not. :meth:`Factor.refactor` reuses the symbolic analysis (same
    sparsity pattern), as PARDISO does.
``splu``
    scipy SuperLU with the symmetric ``MMD_AT_PLUS_A`` ordering. Never scipy's default COLAMD
    (``factorized``): for these matrices it is 2–3× slower and uses ~8× more memory.
"""

from __future__ import annotations

import time
from dataclasses import dataclass
from typing import Callable

import numba
import numpy as np
import scipy.sparse as sp
import scipy.sparse.linalg as spla

from ratescale.discrete import pardiso
from ratescale.discrete.options import BACKENDS, PRECISIONS
from ratescale.errors import InputError


@numba.njit(cache=True)
def _scaled_entries(data, keep, rows, cols, scale, out):
    """out[k] = data[keep[k]]·scale[rows[k]]·scale[cols[k]]: the scaled lower triangle in one
    pass, into PARDISO's own value array (no temporaries of the matrix's size)."""
    for k in range(keep.size):
        out[k] = data[keep[k]] * scale[rows[k]] * scale[cols[k]]


def cholmod_available() -> bool:
    """Whether scikit-sparse's CHOLMOD can be imported."""
    try:
        import sksparse.cholmod  # noqa: F401
    except ImportError:
        return False
    return True


class Factor:
    """A factorised SPD matrix. ``solve(b)`` for (k,) or (k, r) right-hand sides."""

    def __init__(self, A: sp.spmatrix, backend: str, precision: str = "double"):
        self.backend = backend
        self.precision = precision
        self.shape = A.shape
        self._chol = None
        self._lu = None
        self._pardiso = None
        self._columns = None  # (indptr, column of every entry) of the last pattern
        # (indptr, indices) of the last pattern, and its lower triangle's entries, rows and
        # columns (PARDISO's upper-triangle CSR)
        self._lower = None
        self.refactor(A, reuse=False)

    def refactor(self, A: sp.spmatrix, reuse: bool = True) -> None:
        """Factorise ``A`` (same sparsity pattern as before when ``reuse``).

        The matrix is first scaled symmetrically to unit diagonal: translations (N/m) and
        rotations (N m) differ by ~1e10 in these matrices, which costs SuperLU its accuracy.
        """
        A = sp.csc_matrix(A)
        if not A.has_sorted_indices:
            A = A.sorted_indices()
        d = A.diagonal()
        if np.any(d <= 0):
            raise np.linalg.LinAlgError("matrix has a non-positive diagonal entry")
        self._scale = 1.0 / np.sqrt(d)
        if self.backend == "pardiso":
            try:
                self._refactor_pardiso(A, reuse)
            except np.linalg.LinAlgError:
                if self.precision != "single":
                    raise
                # float32 could not resolve a nearly singular pivot (a fragment held only by
                # broken facets and a tiny mass term): double from now on.
                self.precision = "double"
                self._refactor_pardiso(A, reuse=False)
            return
        # S A S entry by entry on A's own pattern (two sparse products cost more than the
        # assembly at 800 µm, and could drop entries, changing the pattern CHOLMOD analysed).
        col = self._column_of_entries(A.indptr)
        As = sp.csc_matrix((A.data * self._scale[A.indices] * self._scale[col],
                            A.indices, A.indptr), shape=A.shape)
        if self.backend == "cholmod":
            from sksparse.cholmod import cholesky

            if reuse and self._chol is not None:
                self._chol.cholesky_inplace(As)
            else:
                self._chol = cholesky(As)
        else:
            self._lu = spla.splu(As, permc_spec="MMD_AT_PLUS_A",
                                 options={"SymmetricMode": True}, diag_pivot_thresh=0.1)

    def _refactor_pardiso(self, A: sp.csc_matrix, reuse: bool) -> None:
        # The lower triangle of a symmetric CSC matrix, read row-wise, is the upper triangle in
        # CSR form that PARDISO wants: no transpose; per refactorisation only the scaled values
        # of the lower triangle are gathered (half the entries, one pass).
        lower = self._lower
        if not (reuse and self._pardiso is not None and lower is not None
                and np.array_equal(lower[0], A.indptr) and np.array_equal(lower[1], A.indices)):
            # Not cached: PARDISO needs it only for a new pattern (0.2 GB at 1.6 mm).
            col = self._column_of_entries(A.indptr, cache=False)
            index_type = np.int32 if A.nnz < 2**31 else np.int64  # half the bytes of int64
            keep = np.flatnonzero(A.indices >= col).astype(index_type)
            rows, cols = A.indices[keep], col[keep]
            indptr = np.concatenate([[0], np.cumsum(np.bincount(cols, minlength=A.shape[0]))])
            if self._pardiso is not None:
                self._pardiso.release()
            self._pardiso = pardiso.SymmetricFactor(indptr, rows,
                                                    single=self.precision == "single")
            lower = self._lower = (A.indptr.copy(), A.indices.copy(), keep, rows, cols)
        _, _, keep, rows, cols = lower
        _scaled_entries(A.data, keep, rows, cols, self._scale, self._pardiso.values)
        self._pardiso.factor()

    def _column_of_entries(self, indptr: np.ndarray, cache: bool = True) -> np.ndarray:
        """Column index of every stored entry; with ``cache`` kept while the pattern stays
        (0.5 s at 800 µm, where every refactorisation has the same pattern)."""
        cached = self._columns
        if cached is None or not np.array_equal(cached[0], indptr):
            index_type = np.int32 if indptr[-1] < 2**31 else np.int64
            columns = np.arange(indptr.size - 1, dtype=index_type)
            cached = (indptr.copy(), np.repeat(columns, np.diff(indptr)))
            if cache:
                self._columns = cached
        return cached[1]

    def solve(self, b: np.ndarray) -> np.ndarray:
        """Solve A x = b."""
        b = np.asarray(b, dtype=float)
        s = self._scale if b.ndim == 1 else self._scale[:, None]
        if self.backend == "pardiso":
            return s * self._pardiso.solve(s * b)
        if self.backend == "cholmod":
            return s * self._chol(s * b)
        return s * self._lu.solve(s * b)


def default_backend() -> str:
    """What ``backend="auto"`` picks: PARDISO if MKL loads, else CHOLMOD if scikit-sparse
    imports, else SuperLU."""
    if pardiso.available():
        return "pardiso"
    return "cholmod" if cholmod_available() else "splu"


def factorize(A: sp.spmatrix, backend: str = "auto", precision: str = "double") -> Factor:
    """Factorise a sparse symmetric positive-definite matrix.

    Parameters
    ----------
    A : sparse (k, k)
        Symmetric positive definite.
    backend : {"auto", "pardiso", "cholmod", "splu"}
        ``auto``: :func:`default_backend`.
    precision : {"auto", "double", "single"}
        ``single`` only with PARDISO: the factor and the solves in float32 (the result is
        returned in float64; as a preconditioner of the Newmark iteration, whose residual is
        evaluated in double, it costs iterations, not accuracy). ``auto``: single with PARDISO,
        double otherwise (what the Newmark factor uses by default). A single-precision
        factorisation that meets a zero pivot is redone in double, which the factor then keeps.
    """
    if backend not in BACKENDS:
        raise InputError(f"linear solver backend {backend!r}; allowed: {', '.join(BACKENDS)}")
    if precision not in PRECISIONS:
        raise InputError(f"factor precision {precision!r}; allowed: {', '.join(PRECISIONS)}")
    if backend == "auto":
        backend = default_backend()
    if backend == "cholmod" and not cholmod_available():
        raise InputError("backend 'cholmod' requested but scikit-sparse is not importable; "
                         "allowed: auto, pardiso, splu (or install scikit-sparse)")
    if backend == "pardiso" and not pardiso.available():
        raise InputError("backend 'pardiso' requested but MKL (libmkl_rt) cannot be loaded; "
                         "allowed: auto, cholmod, splu (or pip install mkl)")
    if precision == "auto":
        precision = "single" if backend == "pardiso" else "double"
    if precision == "single" and backend != "pardiso":
        raise InputError(f"precision 'single' needs the pardiso backend, not {backend!r}")
    return Factor(A, backend, precision)


@dataclass
class FactorCounts:
    """How many factorisations and solves a component did, and the factorisations' wall time
    (assembly of the matrix included) [s]."""

    factorizations: int = 0
    solves: int = 0
    factor_seconds: float = 0.0


def counted_factorize(factor: Factor | None, assemble_matrix: Callable[[], sp.spmatrix],
                      backend: str, precision: str, counts: FactorCounts) -> Factor:
    """Factorise ``assemble_matrix()`` into ``factor`` (reusing its symbolic analysis), or into
    a new factor when it is None; counted and timed in ``counts``."""
    start = time.perf_counter()
    A = assemble_matrix()
    if factor is None:
        factor = factorize(A, backend, precision)
    else:
        factor.refactor(A)
    counts.factorizations += 1
    counts.factor_seconds += time.perf_counter() - start
    return factor
