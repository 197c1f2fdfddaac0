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
        self.refactor(A, reuse=False)

    def refactor(self, A: sp.spmatrix, reuse: bool = True) -> None:
        """Factorise ``A`` (same sparsity pattern as before when ``reuse``)."""
        A = sp.csc_matrix(A)
        if self.backend == "cholmod":
            from sksparse.cholmod import cholesky

            if reuse and self._chol is not None:
                self._chol.cholesky_inplace(A)
            else:
                self._chol = cholesky(A)
        else:
            self._lu = spla.splu(A, permc_spec="MMD_AT_PLUS_A",
                                 options={"SymmetricMode": True})

    def solve(self, b: np.ndarray) -> np.ndarray:
        """Solve A x = b."""
        if self.backend == "cholmod":
            return self._chol(b)
        return self._lu.solve(np.asarray(b, dtype=float))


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
