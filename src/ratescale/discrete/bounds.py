"""Bounds on what a damaged network can still carry: the static stiffness bound and the ringing
bound behind the separation stop (docs/solver.md, "Separation stop").

Both rest on the facet law being secant, t = (1 − ω) D e in every state (loading, unloading,
compression), with ω never decreasing: every later stiffness K(ω') is below K(ω) in the
Loewner order.
"""

from __future__ import annotations

import functools
import math
from typing import Callable

import numpy as np

from ratescale.discrete import assemble
from ratescale.discrete.linsolve import FactorCounts, counted_factorize
from ratescale.discrete.network import Network, State
from ratescale.discrete.options import SolverOptions
from ratescale.discrete.sums import body_quadratic

#: Ground springs s·M added to the static matrix of :meth:`SeparationBound.static_response`, s
#: relative to the median body's k/m: they remove the rigid modes of free fragments and, being
#: extra stiffness, keep the bound an upper bound; they add ~1e-8·(D/l)² of the intact
#: specimen's axial stiffness.
_STATIC_SHIFT = 1e-8


class SeparationBound:
    """The static and ringing bounds on the fabric stress σ_a of a network under its grips.

    The static matrix K(ω) + s·M has its own factor, in the precision of the run's factors
    (``SolverOptions.factor_precision``: single with PARDISO), built for each check and freed
    after it; ``release_others`` (set by the run: the implicit scheme's
    :meth:`~ratescale.discrete.newmark.StoredFactor.release`) frees the other factor first, so
    that the two never take memory together. The static response is solved in double precision
    by conjugate gradients preconditioned with that factor (:func:`_refined_solve`): the ground
    springs are 1e-8 of the stiffness, below single precision's rounding, so the factor alone
    is not the solution; a refinement that does not converge is redone on a double-precision
    factor, and where that does not converge either the check is inconclusive (both parts
    infinite: the run does not stop on it). Its factorisations and solves are counted in
    ``counts``.

    Parameters
    ----------
    network : Network
    pulled : (k,) int
        The prescribed DOFs the load pulls (u1 of the x1 = D grip, ``Grips.pulled``); every
        other prescribed DOF is held.
    w_sigma : (m, 3) float
        Weights of the fabric stress, σ_a = Σ_f w_f·t_f (Eq. 24).
    strain_rate : float
        ε̇ [1/s]: the grip velocity is ε̇·D.
    options : SolverOptions
    release_others : callable, optional
        Frees the other factor before each check's own.
    """

    def __init__(self, network: Network, pulled: np.ndarray, w_sigma: np.ndarray,
                 strain_rate: float, options: SolverOptions,
                 release_others: Callable[[], None] | None = None):
        self.network = network
        self.pulled = pulled
        self.w_sigma = w_sigma
        self.options = options
        D, L, b = (float(x) for x in network.meso.size)
        self._D, self._area, self._grip_velocity = D, L * b, strain_rate * D
        self.counts = FactorCounts()
        #: Called before each check's factorisation (frees the implicit scheme's factor).
        self.release_others = release_others

    @functools.cached_property
    def _mass_over_k(self) -> float:
        """Median over the bodies of m/k [s²]: translational mass over the translational
        stiffness of the intact facets around the body (the scale of the ground springs)."""
        net = self.network
        meso = net.meso
        blocks = net.strain_blocks[0]
        weights = net.stiffness_weights(None).reshape(-1, 3)
        k_t = np.zeros(meso.n_bodies)
        for side, cols in ((0, slice(0, 3)), (1, slice(6, 9))):
            own = assemble.block_products(np.ascontiguousarray(blocks[:, :, cols]), weights)
            k_t += np.bincount(meso.facet_bodies[:, side], np.trace(own, axis1=1, axis2=2),
                               minlength=meso.n_bodies)
        m_t = np.trace(np.asarray(meso.mass, float)[:, :3, :3], axis1=1, axis2=2)
        return float(np.median(m_t / np.maximum(k_t, 1e-300)))

    def stresses(self, state: State, peak_strain: float) -> tuple[float, float]:
        """The two parts of the bound on σ_a after ``state`` with its damage [Pa]:
        σ_static = K_bound·δ_stop/area, the largest static stress up to the spec's stop strain
        (δ_stop = stop_strain_factor·ε(max)·D), and σ_ring, the largest fabric stress the motion
        about static equilibrium can add (:meth:`ringing_stress`)."""
        omega = state.law_state.omega
        w = self.network.stiffness_weights(omega)  # once for both parts
        bound, unit_response = self.static_response(omega, self.pulled, w)
        if unit_response is None:  # no converged static response: nothing is proven
            return math.inf, math.inf
        delta_stop = self.options.stop_strain_factor * peak_strain * self._D
        static_stress = bound * delta_stop / self._area
        grip = float(np.mean(state.u[self.pulled]))
        ringing_stress = self.ringing_stress(state, unit_response, grip, self._grip_velocity,
                                             omega, w)
        return static_stress, ringing_stress

    def static_stiffness_bound(self, omega: np.ndarray, pulled: np.ndarray) -> float:
        """Upper bound on the static stiffness F/δ [N/m] of the network, now and later
        (:meth:`static_response` without the response)."""
        return self.static_response(omega, pulled)[0]

    def static_response(self, omega: np.ndarray, pulled: np.ndarray,
                        weights: np.ndarray | None = None) -> tuple[float, np.ndarray | None]:
        """Upper bound on the static stiffness F/δ [N/m] of the network, now and later, and
        ĝ (6n,), the static response to a unit displacement of ``pulled`` (inf and None where
        its solve did not converge even on a double-precision factor).

        F is the force on the prescribed DOFs ``pulled`` when they move by δ, every other
        prescribed DOF is held and the free DOFs are in static equilibrium: F/δ = gᵀ S g with
        the Schur complement S = K_pp − K_pf K_ff⁻¹ K_fp and g the indicator of ``pulled``.
        Every later K(ω') is below K(ω), and so is every later S: with any later damage the
        network passes at most δ·gᵀS(ω)g at a displacement δ. Ground springs s·M on the free
        DOFs (``_STATIC_SHIFT``) make K_ff definite when fragments float free; they only
        stiffen it, so the value stays an upper bound. The secant floor
        ``assemble.MIN_SECANT`` does the same. ``weights``: ``stiffness_weights(omega)`` if
        the caller has it already.
        """
        net = self.network
        w = net.stiffness_weights(omega) if weights is None else weights
        if self.release_others is not None:
            self.release_others()
        g = np.zeros(net.n_dof)
        g[pulled] = 1.0

        def stiffness(x):  # K(ω)·x
            return net.BT @ (w * (net.B @ x))

        rhs = -stiffness(g)[net.free]
        shift = _STATIC_SHIFT / self._mass_over_k
        # Assembled once, in the network's shared buffer: nothing reassembles before the return
        # (the implicit factor is rebuilt at the next step), and the refinement needs A itself.
        matrix = net.matrix(w, shift)
        u_free, precision = None, self.options.factor_precision
        while u_free is None:
            factor = counted_factorize(None, lambda: matrix, self.options.backend, precision,
                                       self.counts)
            u_free, solves = _refined_solve(matrix, factor.solve, rhs)
            self.counts.solves += solves
            tried_double = factor.precision == "double"  # also after a zero pivot in single
            del factor  # its memory goes at once: checks are rare, and it was built for this one
            if u_free is None and tried_double:
                return math.inf, None
            precision = "double"
        u = g.copy()
        u[net.free] = u_free
        return _grip_energy(net, w, shift, u), u

    def ringing_stress(self, state: State, unit_response: np.ndarray, grip_displacement: float,
                       grip_velocity: float, omega: np.ndarray,
                       weights: np.ndarray | None = None) -> float:
        """The largest fabric stress σ_a = Σ_f w_f·t_f [Pa] (Eq. 24) that the motion about
        static equilibrium can produce while the damage stays ``omega``.

        With u_s = δ·ĝ (``unit_response`` ĝ, the static response to a unit grip displacement,
        at ``omega``), u_d = u − u_s and v_d = v − δ̇·ĝ, the energy
        E_d = ½ v_dᵀ M v_d + ½ u_dᵀ K(ω) u_d is kept: u_s moves at constant velocity with zero
        acceleration and u_d is a free vibration. The tractions are secant,
        t = (1 − ω) D e, so by Cauchy–Schwarz |σ_a| ≤ √(2 W_el S) ≤ √(2 E_d S) with
        S = Σ_f Σ_a w_fa² (1 − ω_f) D_a / (A_f l_f). Further damage only removes stiffness.
        ``weights``: ``stiffness_weights(omega)`` if the caller has it already.
        """
        net = self.network
        u_d = state.u - grip_displacement * unit_response
        v_d = state.v - grip_velocity * unit_response
        e_d = net.B @ u_d
        # A l (1 − ω) D per facet and direction
        w = net.stiffness_weights(omega) if weights is None else weights
        energy = body_quadratic(net.mass_blocks, v_d) + 0.5 * float(e_d @ (w * e_d))
        s_omega = float(np.sum(self.w_sigma**2 * w.reshape(-1, 3)
                               / net.facet_weight[:, None]**2))
        return float(np.sqrt(2.0 * max(energy, 0.0) * s_omega))


def _grip_energy(net: Network, weights: np.ndarray, shift: float, u: np.ndarray) -> float:
    """uᵀ(K(ω) + s·M_ff)u for a displacement u (6n,) with the grips' values on the prescribed
    DOFs: a sum of non-negative terms, Σ w e² over the facets and s·u_fᵀM_ff u_f over the free
    DOFs. At the static response it is the force F on the pulled DOFs per unit displacement
    (gᵀKu, since (K + s·M)u vanishes on the free DOFs), and for any other u with the same grip
    values it is larger (the static response minimises it): the static bound stays an upper
    bound whatever the accuracy of u (the ringing bound, which takes u as the static response,
    needs it solved)."""
    strain = net.B @ u
    free_part = np.zeros_like(u)
    free_part[net.free] = u[net.free]
    # body_quadratic is ½vᵀMv, M block-diagonal by body: with v zero on the prescribed DOFs it
    # is ½u_fᵀM_ff u_f.
    mass_term = 2.0 * body_quadratic(net.mass_blocks, free_part)
    return float(strain @ (weights * strain)) + shift * mass_term


#: Relative residual ‖b − A x‖/‖b‖ (the recursively updated one) at which :func:`_refined_solve`
#: stops. With the ground springs the scaled matrices have condition numbers up to ~1e8, so the
#: true residual of the result sits within ~κ·ε_double ≈ 1e-8 of it, where the
#: double-precision direct solve that the refinement replaces left its residual too.
_REFINE_RTOL = 1e-10
_REFINE_MAX_ITERATIONS = 200


def _refined_solve(A, precondition: Callable[[np.ndarray], np.ndarray],
                   b: np.ndarray) -> tuple[np.ndarray | None, int]:
    """A x = b in double precision by conjugate gradients preconditioned with ``precondition``
    (a factor of A, possibly in single precision); returns x and the number of
    preconditioner solves, or None for x where the iteration breaks down (a preconditioner
    that is not positive definite in some direction) or does not converge. (The flexible β,
    rᵀ(z − z_old)/r_oldᵀz_old, meant for preconditioners that are not fixed operators, stalls
    at 1e-9 on a damaged 50 µm specimen where this one reaches 1e-10 in 6 solves.)"""
    x = precondition(b)
    r = b - A @ x
    z = precondition(r)
    solves = 2
    p = z.copy()
    rz = float(r @ z)
    b_norm = float(np.linalg.norm(b))
    for _ in range(_REFINE_MAX_ITERATIONS):
        if float(np.linalg.norm(r)) <= _REFINE_RTOL * b_norm:
            return x, solves
        Ap = A @ p
        curvature = float(p @ Ap)
        if not (curvature > 0.0 and rz > 0.0):
            return None, solves
        alpha = rz / curvature
        x += alpha * p
        r -= alpha * Ap
        z = precondition(r)
        solves += 1
        rz_next = float(r @ z)
        p = z + (rz_next / rz) * p
        rz = rz_next
    return None, solves
