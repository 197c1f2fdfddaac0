"""Anderson acceleration (type II) of the implicit step's fixed-point iteration.

:class:`ratescale.discrete.newmark.Newmark` iterates x ↦ x + d(x) with d = −K̂⁻¹R(x) (a
modified-Newton correction with a stored factor K̂) and mixes the last ``depth`` iterates and
corrections by a small least-squares problem (docs/decisions/solver.md, "Anderson").
"""

from __future__ import annotations

import numpy as np


class Anderson:
    """Anderson acceleration (type II) of the fixed-point map x ↦ x + d(x), d = −K̂⁻¹R(x).

    For a linear residual this is GMRES preconditioned by K̂, so it converges where the plain
    modified-Newton iteration contracts slowly (a softened secant) or not at all (facets whose
    softening tangent makes K_eff − K̂ indefinite), without refactorising. ``depth = 0`` gives
    plain modified Newton.

    The differences live in ring buffers and their Gram matrix is updated one row per
    iteration, so an iteration costs about three passes over ``depth`` vectors (no copies):
    at depth 16 stacking the history and multiplying costs as much as a facet-law evaluation and
    two sparse products together.
    """

    def __init__(self, depth: int):
        self.depth = depth
        self.x_prev = None
        self.d_prev = None
        self.count = 0
        self.dX = None
        self.dD = None
        self.gram = np.zeros((depth, depth))

    def update(self, x: np.ndarray, d: np.ndarray) -> np.ndarray:
        if self.depth == 0:
            return x + d
        if self.x_prev is None:
            self.dX = np.empty((self.depth, x.size))
            self.dD = np.empty((self.depth, x.size))
            self.x_prev, self.d_prev = x.copy(), d.copy()
            return x + d
        slot = self.count % self.depth
        np.subtract(x, self.x_prev, out=self.dX[slot])
        np.subtract(d, self.d_prev, out=self.dD[slot])
        self.x_prev[:] = x
        self.d_prev[:] = d
        self.count += 1
        k = min(self.count, self.depth)
        F = self.dD[:k]
        row = F @ self.dD[slot]
        self.gram[slot, :k] = row
        self.gram[:k, slot] = row
        # Small least-squares problem min ‖d − Fᵀγ‖ by its (scaled, lightly regularised) normal
        # equations: numpy's SVD-based lstsq costs more than the rest of the iteration.
        scale = np.sqrt(np.diag(self.gram)[:k]).copy()
        scale[scale == 0] = 1.0
        G = self.gram[:k, :k] / np.outer(scale, scale)
        G[np.diag_indices_from(G)] += 1e-10
        gamma = np.linalg.solve(G, (F @ d) / scale) / scale
        return x + d - gamma @ self.dX[:k] - gamma @ F
