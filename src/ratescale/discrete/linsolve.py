"""Sparse symmetric positive-definite solves behind one interface: ``factorize(A).solve(b)``.

Back-ends
---------
``cholmod``
    CHOLMOD supernodal Cholesky (scikit-sparse, needs the system SuiteSparse). Default when
    importable. :meth:`Factor.refactor` reuses the symbolic analysis (same sparsity pattern).
``splu``
    scipy SuperLU with the symmetric ``MMD_AT_PLUS_A`` ordering. Never scipy's default COLAMD
    (``factorized``): for these matrices it is 2–3× slower and uses ~8× more memory.
"""

from __future__ import annotations

import numpy as np
import scipy.sparse as sp
import scipy.sparse.linalg as spla

from ratescale.errors import InputError


def cholmod_available() -> bool:
    """Whether scikit-sparse's CHOLMOD can be imported."""
    try:
        import sksparse.cholmod  # noqa: F401
    except ImportError:
        return False
    return True


class Factor:
    """A factorised SPD matrix. ``solve(b)`` for (k,) or (k, r) right-hand sides."""

    def __init__(self, A: sp.spmatrix, backend: str):
        self.backend = backend
        self.shape = A.shape
        self._chol = None
        self._lu = None
        self._columns = None  # (indptr, column of every entry) of the last pattern
        self.refactor(A, reuse=False)

    def refactor(self, A: sp.spmatrix, reuse: bool = True) -> None:
        """Factorise ``A`` (same sparsity pattern as before when ``reuse``).

        The matrix is first scaled symmetrically to unit diagonal: translations (N/m) and
        rotations (N m) differ by ~1e10 in these matrices, which costs SuperLU its accuracy.
        """
        A = sp.csc_matrix(A)
        d = A.diagonal()
        if np.any(d <= 0):
            raise np.linalg.LinAlgError("matrix has a non-positive diagonal entry")
        self._scale = 1.0 / np.sqrt(d)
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

    def _column_of_entries(self, indptr: np.ndarray) -> np.ndarray:
        """Column index of every stored entry; kept while the pattern stays (0.5 s at 800 µm,
        where every refactorisation has the same pattern)."""
        cached = self._columns
        if cached is None or not np.array_equal(cached[0], indptr):
            cached = (indptr.copy(), np.repeat(np.arange(indptr.size - 1), np.diff(indptr)))
            self._columns = cached
        return cached[1]

    def solve(self, b: np.ndarray) -> np.ndarray:
        """Solve A x = b."""
        b = np.asarray(b, dtype=float)
        s = self._scale if b.ndim == 1 else self._scale[:, None]
        if self.backend == "cholmod":
            return s * self._chol(s * b)
        return s * self._lu.solve(s * b)


def factorize(A: sp.spmatrix, backend: str = "auto") -> Factor:
    """Factorise a sparse symmetric positive-definite matrix.

    Parameters
    ----------
    A : sparse (k, k)
        Symmetric positive definite.
    backend : {"auto", "cholmod", "splu"}
        ``auto`` picks CHOLMOD when scikit-sparse imports, else SuperLU.
    """
    if backend == "auto":
        backend = "cholmod" if cholmod_available() else "splu"
    if backend == "cholmod" and not cholmod_available():
        raise InputError("backend 'cholmod' requested but scikit-sparse is not importable; "
                         "allowed: auto, splu (or install scikit-sparse)")
    if backend not in ("cholmod", "splu"):
        raise InputError(f"linear solver backend {backend!r}; allowed: auto, cholmod, splu")
    return Factor(A, backend)
