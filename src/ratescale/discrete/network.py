"""The rigid-body network as a mechanical system: its state, operators, forces and energies
(spec §2, §5, §8.B) — what every time-stepping scheme shares, with no scheme in it.

With the strain operator B of :mod:`ratescale.discrete.kinematics` (e = B U), facet weights
A·l and the facet law t(e, history):

* internal forces f_int = Bᵀ (A·l·t) (:meth:`Network.forces`, one fused pass when the law
  has one);
* secant stiffness K(ω) = Bᵀ diag(A·l·(1 − ω)·D) B (:meth:`Network.stiffness_weights`;
  K(0)·x as :meth:`Network.stiffness_product`), and c·M + K on the free DOFs in a fixed
  sparsity pattern (:meth:`Network.matrix`);
* the consistent mass, block diagonal, one 6×6 block per body about its nucleus;
* prescribed DOFs that move at constant velocity (zero acceleration), their reactions
  (M a + f_int)_p and the kinetic energy ½ vᵀ M v.

A scheme (:mod:`ratescale.discrete.newmark`, :mod:`ratescale.discrete.explicit`) maps a
:class:`State` and Δt to the next :class:`State` through these functions only, in the manner of
an ``init_fn`` (:meth:`Network.initial_state`) and a ``step_fn`` over a state with the forces
passed in.
"""

from __future__ import annotations

import functools
from dataclasses import dataclass

import numpy as np
import scipy.sparse as sp

from ratescale.discrete import assemble
from ratescale.discrete.kinematics import facet_geometry, strain_blocks, strain_operator
from ratescale.discrete.sums import body_quadratic
from ratescale.meso.structure import Mesostructure


@dataclass(frozen=True)
class State:
    """The network at one instant (all arrays over all 6n DOFs).

    Attributes
    ----------
    t : float
        Time [s].
    u, v, a : (6n,) float
        Displacements/rotations [m, rad], their rates and second rates.
    law_state : object
        Committed facet history (``FacetState`` of the law).
    strain, traction : (m, 3) float
        Facet strains [-] and tractions [Pa] at ``u``.
    f_int : (6n,) float
        Internal forces at ``u`` [N, N m].
    increment : (6n,) float or None
        u − u_previous of the step that led here, and ``dt`` its size [s] (start of the next
        step's iterations; the schemes themselves do not depend on them).
    """

    t: float
    u: np.ndarray
    v: np.ndarray
    a: np.ndarray
    law_state: object
    strain: np.ndarray
    traction: np.ndarray
    f_int: np.ndarray
    increment: np.ndarray | None = None
    dt: float = 0.0


@dataclass(frozen=True)
class StepOutcome:
    """Result of one attempted step of a scheme: ``state`` is None when it failed."""

    state: State | None
    iterations: int
    residual: float
    reason: str = ""


class Network:
    """One mesostructure, its facet law and the DOFs whose motion is imposed.

    Parameters
    ----------
    meso : Mesostructure
    law : FacetLaw-like
        ``evaluate(strain (m,3), state) -> (traction (m,3), trial_state)``, ``initial_state()``,
        ``stiffness`` (3,) [Pa]; ``trial_state.omega`` is the damage. With
        ``evaluate_with_forces`` the strains, law and forces are one pass over the facets.
    prescribed : (k,) int
        Global DOF indices (6·body + component) whose motion is imposed.
    prescribed_velocity : (k,) float
        Their constant velocity [m/s or rad/s].
    """

    def __init__(self, meso: Mesostructure, law, prescribed: np.ndarray,
                 prescribed_velocity: np.ndarray):
        self.meso = meso
        self.law = law
        self.n_dof = 6 * meso.n_bodies
        self.prescribed = np.asarray(prescribed, dtype=np.int64)
        self.prescribed_velocity = np.asarray(prescribed_velocity, dtype=float)
        mask = np.ones(self.n_dof, bool)
        mask[self.prescribed] = False
        self.free = np.flatnonzero(mask)
        self.M = assemble.mass_matrix(meso)
        #: (n, 6, 6) consistent body masses about the nuclei [kg, kg m, kg m²]
        self.mass_blocks = np.ascontiguousarray(meso.mass, dtype=np.float64)
        #: A·l of every facet [m³]
        self.facet_weight = meso.facet_area * meso.facet_length
        self._pattern = None
        # The one-pass strain/law/force kernel (one range of facets per numba thread); laws
        # without it go through two sparse products around ``evaluate``.
        self._fused = hasattr(law, "evaluate_with_forces")
        self._geometry = facet_geometry(meso)

    # Built on first use: an explicit run at a high rate needs none of them (at 800 µm they
    # take ~1 s to build).
    @functools.cached_property
    def B(self) -> sp.csr_matrix:
        """The sparse strain operator (``kinematics.strain_operator``)."""
        return strain_operator(self.meso)

    @functools.cached_property
    def BT(self) -> sp.csr_matrix:
        return self.B.T.tocsr()

    @functools.cached_property
    def strain_blocks(self) -> tuple[np.ndarray, np.ndarray]:
        """Per-facet blocks of B and their DOFs (``kinematics.strain_blocks``)."""
        blocks, dofs = strain_blocks(self.meso)
        return blocks, np.ascontiguousarray(dofs, dtype=np.int64)

    @property
    def pattern(self) -> assemble.EffectivePattern:
        """Fixed sparsity pattern of c·M + K on the free DOFs, built on first use (explicit
        runs never need it; at 800 µm it holds ~0.5 GB)."""
        if self._pattern is None:
            self._pattern = assemble.EffectivePattern(self.meso, self.free, self.strain_blocks)
        return self._pattern

    def matrix(self, weights: np.ndarray, mass_factor: float) -> sp.csc_matrix:
        """c·M_ff + K_ff for facet weights (3m,) (:meth:`stiffness_weights`) and c =
        ``mass_factor``, in the fixed pattern; its values live in one buffer that the next
        call overwrites (for a caller that factorises it at once)."""
        return self.pattern.matrix(weights, mass_factor, reuse_buffer=True)

    def stiffness_weights(self, omega: np.ndarray | None = None) -> np.ndarray:
        """Diagonal weights (3m,) of K(ω) = Bᵀ diag(w) B: A l (1 − ω) D (``omega`` None: 0)."""
        return assemble.stiffness_weights(self.meso, self.law.stiffness, omega)

    # -- forces ------------------------------------------------------------------------------
    def forces(self, u: np.ndarray, law_state):
        """Facet strains (m, 3), tractions (m, 3), trial history and internal forces (6n,) at
        ``u``, from the committed history ``law_state``."""
        if self._fused:
            return self.law.evaluate_with_forces(u, self._geometry, self.facet_weight, law_state)
        strain = (self.B @ u).reshape(-1, 3)
        traction, trial = self.law.evaluate(strain, law_state)
        f_int = self.BT @ (self.facet_weight[:, None] * traction).ravel()
        return strain, traction, trial, f_int

    @functools.cached_property
    def _intact_law_state(self):
        return self.law.initial_state()

    def stiffness_product(self, x: np.ndarray) -> np.ndarray:
        """K(0)·x, the intact elastic stiffness times ``x`` (6n,).

        With the fused kernel this is one force pass at a scaled copy of x, so small that no
        facet leaves the elastic range, where the law is linear (t = D e) and f_int = K x
        exactly; without it, Bᵀ(w (B x)).
        """
        if not self._fused:
            return self.BT @ (self.stiffness_weights(None) * (self.B @ x))
        norm = float(np.max(np.abs(x)))
        if norm == 0.0:
            return np.zeros_like(x)
        scale = 1e-12 / norm
        for _ in range(8):
            _, _, trial, f = self.forces(scale * x, self._intact_law_state)
            if not np.any(trial.omega > 0.0):
                return f / scale
            scale *= 1e-3
        raise RuntimeError("no elastic scaling found for the stiffness product")

    # -- states ------------------------------------------------------------------------------
    def initial_state(self, velocity: np.ndarray | None = None) -> State:
        """State at t = 0: u = 0, given velocity (default 0; the prescribed DOFs move at
        theirs), a = 0 (f_int(0) = 0)."""
        u = np.zeros(self.n_dof)
        v = np.zeros(self.n_dof) if velocity is None else np.array(velocity, float)
        v[self.prescribed] = self.prescribed_velocity
        ls = self.law.initial_state()
        strain = np.zeros((self.meso.n_facets, 3))  # u = 0
        traction, _ = self.law.evaluate(strain, ls)
        f_int = np.zeros(self.n_dof)  # Bᵀ(A l t) of t = D·0
        return State(0.0, u, v, np.zeros(self.n_dof), ls, strain, traction, f_int)

    def impose(self, u: np.ndarray, state: State, dt: float) -> None:
        """Put the prescribed DOFs of ``u`` (in place) where they are ``dt`` after ``state``."""
        u[self.prescribed] = state.u[self.prescribed] + dt * self.prescribed_velocity

    # -- observables -------------------------------------------------------------------------
    def reaction(self, state: State) -> np.ndarray:
        """Forces the prescribed DOFs need, (M a + f_int)_p (k,) [N, N m]; inertia included."""
        body, component = self.prescribed // 6, self.prescribed % 6
        inertia = np.einsum("ij,ij->i", self.mass_blocks[body, component],
                            state.a.reshape(-1, 6)[body])  # (M a)_p: M is block-diagonal
        return inertia + state.f_int[self.prescribed]

    def kinetic_energy(self, state: State) -> float:
        """½ vᵀ M v [J]."""
        return body_quadratic(self.mass_blocks, state.v)
