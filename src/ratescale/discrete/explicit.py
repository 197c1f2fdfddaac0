"""Explicit central-difference integration of the rigid-body network (Newmark β = 0, γ = ½).

One step from t_n to t_n + Δt costs one pass of the fused strain/law/force kernel and one 6×6
product per body:

* u_{n+1} = u_n + Δt v_n + ½Δt² a_n (prescribed DOFs: u_n + Δt v_p, their acceleration is 0);
* strains, tractions, the law's trial history and f_int at u_{n+1}; the history is committed at
  once (there is no iteration to undo);
* a_{n+1} = M⁻¹(−f_int) body by body on the free DOFs: for a gripped body (u1 and the rotations
  prescribed) the free accelerations solve the free–free sub-block of its consistent 6×6 mass,
  M_ff a_f = −f_f (not rows of the full inverse, which would couple in the prescribed
  components' zero acceleration wrongly);
* v_{n+1} = v_n + ½Δt (a_n + a_{n+1}).

Stable for Δt < 2/ω_max, ω_max² the largest eigenvalue of M_ff⁻¹ K_ff of the intact network
(:meth:`CentralDifference.critical_time_step`). It stays a bound throughout the run: the facet
law is secant, t = (1 − ω) D e in tension, shear and compression alike, with 1 − ω ≤ 1 and ω
never decreasing, so no facet is ever stiffer than its elastic D and K(ω) ≤ K(0) in the Loewner
order (softening tangents are lower still). For a linear system the scheme keeps the modified
energy ½vᵀMv + ½uᵀKu − (Δt²/8) aᵀMa exactly, so the true energy stays within (Δt ω_max)²/4 of
it: bounded, no drift.

The scheme knows nothing of σ_N, stop rules or files, and of the network only the public
functions of :mod:`ratescale.discrete.network`; :mod:`ratescale.discrete.handover` chooses it
(``SolverOptions.integrator``) and :func:`ratescale.discrete.simulate.simulate` runs it.
"""

from __future__ import annotations

import numpy as np
import scipy.sparse.linalg as spla

from ratescale.discrete.network import Network, State, StepOutcome
from ratescale.discrete.sums import body_products


def free_mass_blocks(mass: np.ndarray, free_components: np.ndarray, transform) -> np.ndarray:
    """``transform`` of every body's free–free mass sub-block, zero-padded to 6×6.

    Parameters
    ----------
    mass : (n, 6, 6) float
        Consistent body masses about the nuclei [kg, kg m, kg m²].
    free_components : (n, 6) bool
        Which of each body's DOFs are free.
    transform : callable
        Applied to a stack (b, k, k) of the sub-blocks of the b bodies with the same k free
        components (``np.linalg.inv``: G with G_k(−f_k) the acceleration of body k, zero on its
        prescribed components).
    """
    out = np.zeros(mass.shape)
    patterns, which = np.unique(free_components, axis=0, return_inverse=True)
    for p, pattern in enumerate(patterns):
        bodies = np.flatnonzero(which.ravel() == p)
        idx = np.flatnonzero(pattern)
        if bodies.size and idx.size:
            out[np.ix_(bodies, idx, idx)] = transform(mass[np.ix_(bodies, idx, idx)])
    return out


def _inverse_cholesky(blocks: np.ndarray) -> np.ndarray:
    """L⁻¹ of M = L Lᵀ for a stack of SPD blocks."""
    return np.linalg.inv(np.linalg.cholesky(blocks))


class CentralDifference:
    """Explicit steps of a :class:`Network` (``step(state, dt) -> StepOutcome``).

    The network owns the operators, the fused facet kernel, the prescribed DOFs and the
    observables; this scheme only adds its step, so it shares one :class:`State` with the
    implicit scheme and the two can alternate within a run.
    """

    def __init__(self, network: Network):
        self.network = network
        n = network.meso.n_bodies
        is_free = np.zeros(network.n_dof, bool)
        is_free[network.free] = True
        self._components = is_free.reshape(n, 6)
        self._inverse_mass = free_mass_blocks(network.mass_blocks, self._components,
                                              np.linalg.inv)
        self._omega_max = None
        self.steps = 0

    def acceleration(self, f_int: np.ndarray) -> np.ndarray:
        """a = M⁻¹(−f_int) on the free DOFs, 0 on the prescribed ones (6n,)."""
        return -body_products(self._inverse_mass, f_int)

    def step(self, state: State, dt: float) -> StepOutcome:
        """One central-difference step of ``dt`` from ``state`` (never modifies it)."""
        net = self.network
        u = state.u + dt * state.v + 0.5 * dt * dt * state.a
        net.impose(u, state, dt)
        strain, traction, trial, f_int = net.forces(u, state.law_state)
        if not np.all(np.isfinite(f_int)):
            return StepOutcome(None, 0, np.inf, "diverged")
        a = self.acceleration(f_int)
        v = state.v + 0.5 * dt * (state.a + a)
        v[net.prescribed] = net.prescribed_velocity
        self.steps += 1
        new = State(state.t + dt, u, v, a, trial, strain, traction, f_int, u - state.u, dt)
        return StepOutcome(new, 0, 0.0)

    def highest_frequency(self, tolerance: float = 1e-3) -> float:
        """ω_max [rad/s] of the intact network on the free DOFs (Lanczos, ``eigsh``).

        The Ritz value approaches λ_max = ω_max² from below; with ``tolerance`` 1e-3 it is
        within ~1e-3 of it (ω_max within 5e-4), far inside the margin of the explicit step's
        safety factor (0.9). Each Lanczos product is one elastic force pass
        (:meth:`Network.stiffness_product`).
        """
        if self._omega_max is None:
            net = self.network
            free = net.free
            # Symmetric form L⁻¹ K L⁻ᵀ with M_ff = L Lᵀ body by body: λ(M⁻¹K) = λ(L⁻¹KL⁻ᵀ).
            inv_l = free_mass_blocks(net.mass_blocks, self._components, _inverse_cholesky)
            inv_lt = np.ascontiguousarray(inv_l.transpose(0, 2, 1))

            def matvec(x):
                y = np.zeros(net.n_dof)
                y[free] = x
                Ky = net.stiffness_product(body_products(inv_lt, y))  # K L⁻ᵀ x
                return body_products(inv_l, Ky)[free]

            op = spla.LinearOperator((free.size, free.size), matvec=matvec, dtype=float)
            v0 = np.random.default_rng(0).standard_normal(free.size)
            lam = spla.eigsh(op, k=1, which="LA", tol=tolerance, v0=v0,
                             return_eigenvectors=False)[0]
            self._omega_max = float(np.sqrt(max(lam, 0.0)))
        return self._omega_max

    def critical_time_step(self) -> float:
        """Δt_crit = 2/ω_max [s] of the intact network (a bound for the whole run)."""
        return 2.0 / self.highest_frequency()
