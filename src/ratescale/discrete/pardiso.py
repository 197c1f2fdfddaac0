"""Intel MKL PARDISO for symmetric positive-definite matrices, through ctypes.

The ``mkl`` wheel on PyPI ships ``libmkl_rt``; nothing else is needed. Only what the solver uses
is wrapped: one matrix per handle (real SPD, ``mtype = 2``), the symbolic analysis once per
sparsity pattern (phase 11), numeric factorisations on that pattern (phase 22) and solves
without iterative refinement (phase 33), in double or single precision.

Why not ``pypardiso``: it converts the index arrays to 1-based int32 and hashes the whole matrix
on every solve to find out whether it is factorised (tens of ms per solve at 800 µm, more than
half a solve), and it is tested for unsymmetric matrices only.
"""

from __future__ import annotations

import ctypes
import ctypes.util
import functools
import glob
import os
import sys

import numpy as np

_SPD = 2  # PARDISO matrix type: real symmetric positive definite
_ANALYSIS, _FACTOR, _SOLVE, _RELEASE = 11, 22, 33, -1
_ERRORS = {
    -1: "input inconsistent", -2: "not enough memory", -3: "reordering problem",
    -4: "zero pivot (matrix not positive definite?)", -5: "unclassified internal error",
    -6: "reordering failed", -7: "diagonal matrix is singular", -8: "32-bit integer overflow",
    -9: "not enough memory for out-of-core", -10: "error opening out-of-core files",
    -11: "read/write error with out-of-core files", -12: "pardiso_64 called from 32-bit library",
}


@functools.cache
def library() -> ctypes.CDLL | None:
    """``libmkl_rt`` (from the ``mkl`` wheel in this environment, or the system), or None."""
    candidates = []
    override = os.environ.get("RATESCALE_MKL_RT")
    if override:
        candidates.append(override)
    candidates += sorted(glob.glob(os.path.join(sys.prefix, "lib", "libmkl_rt.so*")), key=len)
    found = ctypes.util.find_library("mkl_rt")
    if found:
        candidates.append(found)
    for path in candidates:
        try:
            lib = ctypes.CDLL(path)
            lib.pardiso.restype = None
            return lib
        except (OSError, AttributeError):
            continue
    return None


def available() -> bool:
    """Whether MKL PARDISO can be loaded."""
    return library() is not None


class PardisoError(np.linalg.LinAlgError):
    """A PARDISO call returned an error code (a ``LinAlgError``, as CHOLMOD's and numpy's)."""


class SymmetricFactor:
    """PARDISO factor of an SPD matrix given by its upper triangle in CSR form (zero-based).

    Parameters
    ----------
    indptr, indices : int arrays
        Upper-triangle CSR pattern (sorted columns, diagonal present in every row). The symbolic
        analysis (METIS nested dissection) is done here, once.
    single : bool
        Factorise and solve in single precision (half the memory traffic of a solve; the
        matrix values and right-hand sides are rounded to float32).
    """

    def __init__(self, indptr: np.ndarray, indices: np.ndarray, single: bool = False):
        lib = library()
        if lib is None:
            raise PardisoError("MKL PARDISO (libmkl_rt) is not available; pip install mkl")
        self._lib = lib
        self.n = int(indptr.size - 1)
        if indices.size >= 2**31:  # this interface passes 32-bit indices (pardiso, not pardiso_64)
            raise PardisoError(f"{indices.size} stored entries: more than 32-bit PARDISO takes")
        self.dtype = np.float32 if single else np.float64
        self._indptr = np.ascontiguousarray(indptr, dtype=np.int32)
        self._indices = np.ascontiguousarray(indices, dtype=np.int32)
        self._data = np.zeros(self._indices.size, self.dtype)
        self._handle = np.zeros(64, np.int64)
        iparm = np.zeros(64, np.int32)
        iparm[0] = 1    # these settings, not the defaults
        iparm[1] = 2    # METIS nested dissection
        iparm[7] = 0    # no iterative refinement: the Newmark iteration refines
        iparm[9] = 13   # pivot perturbation 1e-13 (not used for SPD)
        iparm[27] = 1 if single else 0
        iparm[34] = 1   # zero-based indices
        self._iparm = iparm
        self._live = False
        self._call(_ANALYSIS)
        self._live = True

    def factor(self) -> None:
        """Numeric factorisation of the values written into :attr:`values`."""
        self._call(_FACTOR)

    @property
    def values(self) -> np.ndarray:
        """The matrix values PARDISO reads (dtype of the precision), to be filled in place."""
        return self._data

    def solve(self, b: np.ndarray) -> np.ndarray:
        """x with A x = b for b of shape (n,) or (n, r); returned in float64."""
        one = b.ndim == 1
        rhs = np.asfortranarray(b.reshape(self.n, -1), dtype=self.dtype)
        x = np.zeros_like(rhs, order="F")
        self._call(_SOLVE, rhs, x, rhs.shape[1])
        x = x.astype(np.float64, copy=False)
        return x[:, 0].copy() if one else np.ascontiguousarray(x)

    def _call(self, phase: int, b: np.ndarray | None = None, x: np.ndarray | None = None,
              nrhs: int = 1) -> None:
        """One PARDISO call; the phases without right-hand sides get placeholders."""
        if b is None:
            b = x = np.zeros(1, self.dtype)
        c_int = ctypes.c_int32
        error = c_int(0)
        self._lib.pardiso(
            self._handle.ctypes.data_as(ctypes.c_void_p),
            ctypes.byref(c_int(1)), ctypes.byref(c_int(1)), ctypes.byref(c_int(_SPD)),
            ctypes.byref(c_int(phase)), ctypes.byref(c_int(self.n)),
            self._data.ctypes.data_as(ctypes.c_void_p),
            self._indptr.ctypes.data_as(ctypes.c_void_p),
            self._indices.ctypes.data_as(ctypes.c_void_p),
            None, ctypes.byref(c_int(nrhs)), self._iparm.ctypes.data_as(ctypes.c_void_p),
            ctypes.byref(c_int(0)), b.ctypes.data_as(ctypes.c_void_p),
            x.ctypes.data_as(ctypes.c_void_p), ctypes.byref(error))
        if error.value:
            raise PardisoError(f"PARDISO phase {phase} failed with error {error.value}: "
                               f"{_ERRORS.get(error.value, 'unknown')}")

    def release(self) -> None:
        """Free PARDISO's internal memory (also done when the object is collected)."""
        if self._live:
            self._live = False
            try:
                self._call(_RELEASE)
            except PardisoError:
                pass

    def __del__(self):
        # At interpreter shutdown numpy and ctypes may already be torn down; the process's
        # memory goes with it anyway.
        try:
            self.release()
        except Exception:
            pass
