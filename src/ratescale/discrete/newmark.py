"""Implicit Newmark integration of the rigid-body network (spec §5, §8.E).

Average acceleration (β = 1/4, γ = 1/2, no damping): unconditionally stable and, for a linear
system, exactly energy conserving. One step from t_n to t_n + Δt:

* predictor ũ = u_n + Δt v_n + Δt²(½ − β) a_n, ṽ = v_n + Δt(1 − γ) a_n;
* unknown u_{n+1} on the free DOFs; prescribed DOFs follow their (constant) velocity, so their
  acceleration is zero;
* a_{n+1} = (u_{n+1} − ũ)/(βΔt²), v_{n+1} = ṽ + γΔt a_{n+1};
* residual on the free DOFs R = (M a_{n+1} + f_int(u_{n+1}))_f = 0, iterated with
  ΔU = −K̂⁻¹ R where K̂ is a *stored* factor of K_eff = M/(βΔt²) + K_secant. The factor is kept
  across iterations and steps: it was assembled with older (smaller) damage, so it is stiffer
  than the current secant matrix and the modified-Newton iteration contracts. It is rebuilt when
  Δt changes, or when a step needs more than ``refactor_iterations`` iterations (not when the
  factor was already built at this step's committed damage and Δt: the rebuild would then give
  nearly the same matrix).

Convergence (both): ‖R‖ ≤ tol·F_ref with F_ref the larger of ‖f_int‖ and ‖M a‖ over all DOFs
(prescribed DOFs included, so the reaction sets the scale), and |ΔU·R| ≤ tol·|ΔU₀·R₀|.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
import scipy.sparse as sp
import scipy.sparse.linalg as spla

from ratescale.discrete import assemble
from ratescale.discrete.kinematics import strain_operator
from ratescale.discrete.linsolve import factorize
from ratescale.discrete.options import SolverOptions
from ratescale.meso.structure import Mesostructure

BETA = 0.25
GAMMA = 0.5


@dataclass(frozen=True)
class State:
    """Integrator state at one instant (all arrays over all 6n DOFs).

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
        step's iterations; the scheme itself does not depend on them).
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


@dataclass
class Statistics:
    """Counters of the linear and nonlinear solves (mutable, owned by one integrator)."""

    iterations: int = 0
    factorizations: int = 0
    solves: int = 0
    cg_iterations: int = 0
    factor_seconds: float = 0.0


@dataclass(frozen=True)
class StepOutcome:
    """Result of one attempted step: ``state`` is None when it did not converge."""

    state: State | None
    iterations: int
    residual: float
    reason: str = ""


class Integrator:
    """Newmark stepping of one mesostructure with prescribed DOFs moving at constant velocity.

    Parameters
    ----------
    meso : Mesostructure
    law : FacetLaw-like
        ``evaluate(strain (m,3), state) -> (traction (m,3), trial_state)``, ``initial_state()``,
        ``stiffness`` (3,) [Pa]; ``trial_state.omega`` is the damage.
    prescribed : (k,) int
        Global DOF indices (6·body + component) whose motion is imposed.
    prescribed_velocity : (k,) float
        Their constant velocity [m/s or rad/s].
    options : SolverOptions
    """

    def __init__(self, meso: Mesostructure, law, prescribed: np.ndarray,
                 prescribed_velocity: np.ndarray, options: SolverOptions = SolverOptions()):
        self.meso = meso
        self.law = law
        self.options = options
        n_dof = 6 * meso.n_bodies
        self.n_dof = n_dof
        self.prescribed = np.asarray(prescribed, dtype=np.int64)
        self.prescribed_velocity = np.asarray(prescribed_velocity, dtype=float)
        mask = np.ones(n_dof, bool)
        mask[self.prescribed] = False
        self.free = np.flatnonzero(mask)
        self.B = strain_operator(meso)
        self.BT = self.B.T.tocsr()
        self.B_free = self.B[:, self.free].tocsr()
        self.BT_free = self.B_free.T.tocsr()
        self.M = assemble.mass_matrix(meso)
        self.M_free = self.M[self.free][:, self.free].tocsr()
        self.pattern = assemble.EffectivePattern(meso, self.free)
        self.facet_weight = meso.facet_area * meso.facet_length
        self.stats = Statistics()
        self._factor = None
        self._factor_dt = None
        # Time of the state whose committed damage the factor was built at (or will be, once
        # the step that rebuilt it is accepted); None when unknown.
        self._factor_fresh_at = None

    # -- setup -------------------------------------------------------------------------------
    def initial_state(self, velocity: np.ndarray | None = None) -> State:
        """State at t = 0: u = 0, given velocity (default 0), a = 0 (f_int(0) = 0)."""
        u = np.zeros(self.n_dof)
        v = np.zeros(self.n_dof) if velocity is None else np.array(velocity, float)
        v[self.prescribed] = self.prescribed_velocity
        ls = self.law.initial_state()
        strain = (self.B @ u).reshape(-1, 3)
        traction, _ = self.law.evaluate(strain, ls)
        f_int = assemble.internal_force(self.B, self.meso, traction)
        return State(0.0, u, v, np.zeros(self.n_dof), ls, strain, traction, f_int)

    def _effective(self, dt: float, omega) -> sp.csr_matrix:
        w = assemble.stiffness_weights(self.meso, self.law.stiffness, omega)
        return self.pattern.matrix(w, 1.0 / (BETA * dt * dt))

    def refactor(self, dt: float, omega) -> None:
        """(Re)build the factor of K_eff at step ``dt`` with damage ``omega``."""
        import time

        start = time.perf_counter()
        A = self._effective(dt, omega)
        if self._factor is None:
            self._factor = factorize(A, self.options.backend)
        else:
            self._factor.refactor(A)
        self.stats.factorizations += 1
        self.stats.factor_seconds += time.perf_counter() - start
        self._factor_dt = dt

    @property
    def backend(self) -> str:
        return self._factor.backend if self._factor is not None else "none"

    # -- one step ----------------------------------------------------------------------------
    def step(self, state: State, dt: float) -> StepOutcome:
        """Attempt one Newmark step of size ``dt`` from ``state`` (never modifies it)."""
        opts = self.options
        if self._factor is None or not (
                1.0 / opts.refactor_dt_ratio <= dt / self._factor_dt <= opts.refactor_dt_ratio):
            self.refactor(dt, state.law_state.omega)
            self._factor_fresh_at = state.t
        c = 1.0 / (BETA * dt * dt)
        u_tilde = state.u + dt * state.v + (0.5 - BETA) * dt * dt * state.a
        v_tilde = state.v + (1.0 - GAMMA) * dt * state.a
        p, f = self.prescribed, self.free
        if opts.start == "extrapolate" and state.increment is not None:
            # Linear extrapolation of the last increment: in slow (quasi-static) loading the
            # undamped Newmark velocity alternates step to step, the predictor ũ carries that
            # noise, and the iteration would have to remove it first.
            u = state.u + (dt / state.dt) * state.increment
        else:
            u = u_tilde.copy()
        u[p] = state.u[p] + dt * self.prescribed_velocity
        energy0 = None
        residual = np.inf
        anderson = _Anderson(opts.anderson_depth)
        for it in range(opts.max_iterations + 1):
            strain = (self.B @ u).reshape(-1, 3)
            traction, trial = self.law.evaluate(strain, state.law_state)
            f_int = self.BT @ (self.facet_weight[:, None] * traction).ravel()
            a = c * (u - u_tilde)
            a[p] = 0.0
            Ma = self.M @ a
            R = Ma[f] + f_int[f]
            ref = max(np.linalg.norm(f_int), np.linalg.norm(Ma), 1e-300)
            residual = float(np.linalg.norm(R) / ref)
            if not np.isfinite(residual) or residual > 1e6:
                self.stats.iterations += it
                return StepOutcome(None, it, residual, "diverged")
            if it == opts.max_iterations:
                break
            if it == opts.refactor_iterations and not (
                    self._factor_fresh_at is not None and self._factor_dt == dt
                    and abs(self._factor_fresh_at - state.t) <= 1e-9 * dt):
                # Slow contraction: rebuild the preconditioner at the current secant and Δt,
                # unless it was already built at this step's committed damage and Δt (by this
                # step's start or by the previous step's rebuild): rebuilding then buys little.
                self.refactor(dt, trial.omega)
                self._factor_fresh_at = state.t + dt
                anderson = _Anderson(opts.anderson_depth)
            if residual <= opts.tolerance:
                # Energy norm: work of the current residual on the last applied correction,
                # relative to the larger of the first correction's energy and the work scale of
                # the step (force scale × step increment). Using the last correction instead of a
                # fresh one saves one solve per step.
                converged = it == 0
                if not converged:
                    energy = abs(float(last_step @ R))
                    work_scale = ref * float(np.linalg.norm(u[f] - state.u[f]))
                    energy_ref = (max(energy0, work_scale) if opts.energy_reference == "step"
                                  else energy0)
                    converged = energy <= opts.tolerance * energy_ref
                if converged:
                    self.stats.iterations += it
                    v = v_tilde + GAMMA * dt * a
                    v[p] = self.prescribed_velocity
                    new = State(state.t + dt, u, v, a, trial, strain, traction, f_int,
                                u - state.u, dt)
                    return StepOutcome(new, it, residual)
            du = self._direction(R, dt, trial.omega)
            if energy0 is None:
                energy0 = max(abs(float(du @ R)), 1e-300)
            new_free = anderson.update(u[f], du)
            last_step = new_free - u[f]
            u[f] = new_free
        self.stats.iterations += opts.max_iterations
        return StepOutcome(None, opts.max_iterations, residual, "too many iterations")

    def _direction(self, R: np.ndarray, dt: float, omega) -> np.ndarray:
        self.stats.solves += 1
        if self.options.iteration == "modified_newton":
            return -self._factor.solve(R)
        # PCG on the current secant system, preconditioned by the stored (older) factor.
        w = assemble.stiffness_weights(self.meso, self.law.stiffness, omega)
        c = 1.0 / (BETA * dt * dt)
        B, BT, M = self.B_free, self.BT_free, self.M_free
        n = len(R)
        op = spla.LinearOperator((n, n), matvec=lambda x: BT @ (w * (B @ x)) + c * (M @ x))
        prec = spla.LinearOperator((n, n), matvec=self._factor.solve)
        count = [0]

        def cb(_):
            count[0] += 1

        x, _info = spla.cg(op, -R, rtol=1e-3, maxiter=50, M=prec, callback=cb)
        self.stats.cg_iterations += count[0]
        return x

    # -- observables -------------------------------------------------------------------------
    def reaction(self, state: State) -> np.ndarray:
        """Forces the prescribed DOFs need, (M a + f_int)_p (k,) [N, N m]; inertia included."""
        return (self.M @ state.a + state.f_int)[self.prescribed]

    def kinetic_energy(self, state: State) -> float:
        """½ vᵀ M v [J]."""
        return 0.5 * float(state.v @ (self.M @ state.v))


class _Anderson:
    """Anderson acceleration (type II) of the fixed-point map x ↦ x + d(x), d = −K̂⁻¹R(x).

    For a linear residual this is GMRES preconditioned by K̂, so it converges where the plain
    modified-Newton iteration contracts slowly (a softened secant) or not at all (facets whose
    softening tangent makes K_eff − K̂ indefinite), without refactorising. ``depth = 0`` gives
    plain modified Newton.
    """

    def __init__(self, depth: int):
        self.depth = depth
        self.x_prev = None
        self.d_prev = None
        self.dX: list[np.ndarray] = []
        self.dD: list[np.ndarray] = []

    def update(self, x: np.ndarray, d: np.ndarray) -> np.ndarray:
        if self.depth == 0:
            return x + d
        if self.x_prev is not None:
            self.dX.append(x - self.x_prev)
            self.dD.append(d - self.d_prev)
            if len(self.dX) > self.depth:
                self.dX.pop(0)
                self.dD.pop(0)
        self.x_prev, self.d_prev = x.copy(), d.copy()
        if not self.dX:
            return x + d
        F = np.stack(self.dD, axis=1)
        # Small least-squares problem min ‖d − F γ‖ by its (column-scaled, lightly regularised)
        # normal equations: numpy's SVD-based lstsq costs more than the rest of the iteration.
        scale = np.linalg.norm(F, axis=0)
        scale[scale == 0] = 1.0
        Fs = F / scale
        G = Fs.T @ Fs
        G[np.diag_indices_from(G)] += 1e-10
        gamma = np.linalg.solve(G, Fs.T @ d) / scale
        X = np.stack(self.dX, axis=1)
        return x + d - (X + F) @ gamma
