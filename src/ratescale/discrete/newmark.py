"""The implicit Newmark step of the rigid-body network (spec §5, §8.E): its stored factor and
its nonlinear iteration.

Average acceleration (β = 1/4, γ = 1/2, no damping): unconditionally stable and, for a linear
system, exactly energy conserving. One step from t_n to t_n + Δt:

* predictor ũ = u_n + Δt v_n + Δt²(½ − β) a_n, ṽ = v_n + Δt(1 − γ) a_n;
* unknown u_{n+1} on the free DOFs; prescribed DOFs follow their (constant) velocity, so their
  acceleration is zero;
* a_{n+1} = (u_{n+1} − ũ)/(βΔt²), v_{n+1} = ṽ + γΔt a_{n+1};
* residual on the free DOFs R = (M a_{n+1} + f_int(u_{n+1}))_f = 0, iterated with
  ΔU = −K̂⁻¹ R where K̂ is a *stored* factor of K_eff = M/(βΔt²) + K_secant (:class:`StoredFactor`).
  The factor is kept across iterations and steps: it was assembled with older (smaller)
  damage, so it is stiffer than the current secant matrix and the modified-Newton iteration
  contracts (accelerated by :class:`ratescale.discrete.anderson.Anderson`). It is rebuilt when
  Δt changes the mass term of the lowest mode too much (:meth:`StoredFactor.fits`), or when a
  step needs more than ``refactor_iterations`` iterations (not when the factor was already
  built at this step's committed damage and Δt: the rebuild would then give nearly the same
  matrix). A step whose residual stops falling (``stall_window``) gives up early and is cut.

Convergence (both): ‖R‖ ≤ tol·F_ref with F_ref the larger of ‖f_int‖ and ‖M a‖ over all DOFs
(prescribed DOFs included, so the reaction sets the scale), and |ΔU·R| ≤ tol·|ΔU₀·R₀|.

The network's operators, forces and state are :mod:`ratescale.discrete.network`'s.
"""

from __future__ import annotations

import functools
import time
from dataclasses import dataclass

import numpy as np
import scipy.sparse as sp
import scipy.sparse.linalg as spla

from ratescale.discrete.anderson import Anderson
from ratescale.discrete.linsolve import FactorCounts, counted_factorize, factorize
from ratescale.discrete.network import Network, State, StepOutcome
from ratescale.discrete.options import SolverOptions

BETA = 0.25
GAMMA = 0.5
# Inverse-iteration solves for the lowest-mode estimate: first factor, later refactorisations.
_MODE_ITERATIONS_FIRST = 12
_MODE_ITERATIONS = 2


def mass_factor(dt: float) -> float:
    """c = 1/(βΔt²), the factor of M in K_eff = c·M + K for a step ``dt``."""
    return 1.0 / (BETA * dt * dt)


@dataclass
class Statistics(FactorCounts):
    """Counters of the implicit scheme's linear and nonlinear solves (mutable, one per
    :class:`Newmark`)."""

    iterations: int = 0
    cg_iterations: int = 0
    stalls: int = 0
    #: Rebuilds of a factor released while another needed the memory (not in
    #: ``factorizations``: the same matrix factorised again, :meth:`StoredFactor.release`).
    rebuilds: int = 0


class StoredFactor:
    """The factor K̂ of K_eff = c_f·M + K(ω_f) that the iterations reuse, the Δt_f and the
    damage it was built at, and the estimate of the lowest mode ω₁ that says how far from Δt_f
    it still serves."""

    def __init__(self, network: Network, options: SolverOptions, stats: Statistics):
        self.network = network
        self.options = options
        self.stats = stats
        self.factor = None
        self.dt = None
        self.omega1_sq = None
        self._mode_vector = None
        # Time of the state whose committed damage the factor was built at (or will be, once
        # the step that rebuilt it is accepted); None when unknown.
        self.fresh_at = None
        # Set by a factor-path attempt that made no progress at all with a factor built at
        # older damage: the next attempt rebuilds it first.
        self.outdated = False
        # The Δt and damage of the last build, kept to rebuild the same factor after a
        # release (:meth:`release`), and the backend and precision it ended up with.
        self._built = None
        self._released = None

    @property
    def backend(self) -> str:
        if self.factor is not None:
            return self.factor.backend
        return self._released[0] if self._released is not None else "none"

    def release(self) -> None:
        """Free the factor's memory while another factor needs it (the separation check's
        own factor: the two together would set a quasi-static run's peak memory). The
        next use factorises the same matrix again first (same Δt and damage, the same ordering
        from the same pattern), so the run goes on exactly as if it had been kept."""
        if self.factor is not None and self._built is not None:
            self._released = (self.factor.backend, self.factor.precision)
            self.factor = None

    def _restore(self) -> None:
        if self._released is None:
            return
        backend, precision = self._released
        dt, omega = self._built
        start = time.perf_counter()
        self.factor = factorize(self.effective(dt, omega), backend, precision)
        self.stats.factor_seconds += time.perf_counter() - start
        self.stats.rebuilds += 1
        self._released = None

    def effective(self, dt: float, omega) -> sp.csc_matrix:
        """K_eff = c·M + K(ω) on the free DOFs, c = 1/(βΔt²)."""
        net = self.network
        return net.matrix(net.stiffness_weights(omega), mass_factor(dt))

    def prepare(self, state: State, dt: float) -> None:
        """Rebuild the factor at the damage of ``state`` before a step of ``dt`` from it when
        there is none, it is outdated, or it does not fit ``dt``."""
        self._restore()
        if self.factor is None or self.outdated or not self.fits(dt):
            self.build(dt, state.law_state.omega)
            self.fresh_at = state.t
            self.outdated = False

    def build(self, dt: float, omega) -> None:
        """(Re)build the factor of K_eff at step ``dt`` with damage ``omega``."""
        # After a release: a new factor with the backend and precision the released one had.
        backend, precision = self._released or (self.options.backend,
                                                self.options.factor_precision)
        self._released = None
        self.factor = counted_factorize(self.factor, lambda: self.effective(dt, omega),
                                        backend, precision, self.stats)
        self.dt = dt
        self._built = (dt, np.array(omega, copy=True))
        self._update_lowest_mode()

    def fits(self, dt: float) -> bool:
        """Whether the stored factor may serve a step of ``dt``.

        What changes with Δt is the mass term c·M of K_eff = c·M + K (c = 1/(βΔt²)). In the
        modes of K x = ω² M x the preconditioned operator K̂⁻¹K_eff has the eigenvalues
        (c + ω²)/(c_f + ω²); their spread is largest in the lowest mode ω₁ (estimated with
        every factorisation). The factor is kept while that stays within
        ``refactor_dt_ratio``²: any Δt while Δt ≪ 1/ω₁ (quasi-static steps), Δt within the
        ratio once the mass term dominates. (The median body's c·m/k, used before, ignored the
        low modes: at 200 µm, 1/s, steps of 2–8 ns then took ~15–19 iterations instead of ~8.)
        """
        ratio = ((mass_factor(dt) + self.omega1_sq)
                 / (mass_factor(self.dt) + self.omega1_sq))
        limit = self.options.refactor_dt_ratio ** 2
        return 1.0 / limit <= ratio <= limit

    def built_at(self, t: float, dt: float) -> bool:
        """Whether the factor was built with the committed damage of the state at time ``t``."""
        return self.fresh_at is not None and abs(self.fresh_at - t) <= 1e-9 * dt

    def current(self, t: float, dt: float) -> bool:
        """Whether the factor was built for this very step: at ``dt`` and at the committed
        damage of the state at ``t`` (rebuilding it then buys little)."""
        return self.dt == dt and self.built_at(t, dt)

    def solve(self, b: np.ndarray) -> np.ndarray:
        self._restore()
        return self.factor.solve(b)

    @functools.cached_property
    def free_mass(self) -> sp.csr_matrix:
        net = self.network
        return net.M[net.free][:, net.free].tocsr()

    @functools.cached_property
    def rigid_translations(self) -> tuple[np.ndarray, np.ndarray]:
        """M-orthonormal rigid translations in x2 and x3 on the free DOFs (T, M T)."""
        M = self.free_mass
        free = self.network.free
        cols = []
        for component in (1, 2):
            t = (free % 6 == component).astype(float)
            for prev in cols:
                t -= prev * float(prev @ (M @ t))
            norm = float(t @ (M @ t))
            if norm > 0:
                cols.append(t / np.sqrt(norm))
        T = np.column_stack(cols) if cols else np.zeros((len(free), 0))
        return T, M @ T

    def _update_lowest_mode(self) -> None:
        """Estimate ω₁², the lowest eigenvalue of K_ff x = ω² M_ff x at the factor's damage.

        Inverse (power) iteration with the new factor: y = K̂⁻¹ M x converges to the mode of the
        largest eigenvalue 1/(c_f + ω₁²) of K̂⁻¹M. The first estimate takes
        ``_MODE_ITERATIONS_FIRST`` solves; later refactorisations warm-start from the stored
        vector and take ``_MODE_ITERATIONS`` (damage only lowers ω₁ gradually). Needed by
        :meth:`fits`: the mass term's mismatch is largest in the lowest mode. The rigid
        translations in x2 and x3 (no stiffness: only x1 is held at the grips) are projected
        out; the Anderson acceleration absorbs those two outliers in two iterations.
        """
        M = self.free_mass
        T, MT = self.rigid_translations
        if self._mode_vector is None:
            x = np.random.default_rng(0).standard_normal(len(self.network.free))
            count = _MODE_ITERATIONS_FIRST
        else:
            x = self._mode_vector
            count = _MODE_ITERATIONS
        x = x - T @ (MT.T @ x)
        Mx = M @ x
        mu = 0.0
        for _ in range(count):
            y = self.factor.solve(Mx)
            self.stats.solves += 1
            # Rayleigh quotient of K̂⁻¹M, which is self-adjoint in the M inner product.
            mu = float(Mx @ y) / float(x @ Mx)
            y = y - T @ (MT.T @ y)
            My = M @ y
            norm = np.sqrt(float(y @ My))
            x, Mx = y / norm, My / norm
        self._mode_vector = x
        self.omega1_sq = (max(1.0 / mu - mass_factor(self.dt), 1e-300) if mu > 0
                          else np.inf)


class Newmark:
    """Implicit Newmark steps of a :class:`Network` (``step(state, dt) -> StepOutcome``).

    Parameters
    ----------
    network : Network
    options : SolverOptions
        The iteration's settings (tolerance, iterations, factor reuse, Anderson depth, back-end).
    """

    def __init__(self, network: Network, options: SolverOptions = SolverOptions(),
                 factor: StoredFactor | None = None):
        self.network = network
        self.options = options
        # ``factor``: another scheme's stored factor, shared with its counters.
        self.factor = factor if factor is not None else StoredFactor(network, options,
                                                                     Statistics())
        self.stats = self.factor.stats

    @property
    def backend(self) -> str:
        return self.factor.backend

    def refactor(self, dt: float, omega) -> None:
        """(Re)build the stored factor of K_eff at step ``dt`` with damage ``omega``."""
        self.factor.build(dt, omega)

    def step(self, state: State, dt: float) -> StepOutcome:
        """Attempt one Newmark step of size ``dt`` from ``state`` (never modifies it)."""
        self.factor.prepare(state, dt)
        return self._iterate(state, dt)

    def _start(self, state: State, dt: float, u_tilde: np.ndarray) -> np.ndarray:
        """Where the iterations start: u_n plus the last increment scaled to Δt
        (``start="extrapolate"``), or the predictor ũ (``"predictor"``, or no increment yet).
        In slow (quasi-static) loading the undamped Newmark velocity alternates step to step,
        the predictor carries that noise, and the iteration would have to remove it first."""
        if self.options.start == "extrapolate" and state.increment is not None:
            u = state.u + (dt / state.dt) * state.increment
        else:
            u = u_tilde.copy()
        self.network.impose(u, state, dt)
        return u

    def _iterate(self, state: State, dt: float) -> StepOutcome:
        opts, net, stats = self.options, self.network, self.stats
        c = mass_factor(dt)
        u_tilde = state.u + dt * state.v + (0.5 - BETA) * dt * dt * state.a
        v_tilde = state.v + (1.0 - GAMMA) * dt * state.a
        f = net.free
        u = self._start(state, dt, u_tilde)
        energy0 = last_step = None
        residual = np.inf
        history = []
        anderson = Anderson(opts.anderson_depth)
        for it in range(opts.max_iterations + 1):
            strain, traction, trial, f_int = net.forces(u, state.law_state)
            a, Ma = self._inertia(u, u_tilde, c)
            R = f_int[f] if Ma is None else Ma[f] + f_int[f]
            ref = max(np.linalg.norm(f_int), 0.0 if Ma is None else np.linalg.norm(Ma), 1e-300)
            residual = float(np.linalg.norm(R) / ref)
            if not np.isfinite(residual) or residual > 1e6:
                stats.iterations += it
                return StepOutcome(None, it, residual, "diverged")
            if it == opts.max_iterations:
                break
            history.append(residual)
            if _stalled(history, opts.stall_window, opts.stall_ratio):
                stats.iterations += it
                stats.stalls += 1
                self._check_progress(history, state, dt)
                return StepOutcome(None, it, residual, "stalled")
            factor_dt = self._factor_dt(dt)
            if it == opts.refactor_iterations and not self.factor.current(state.t, factor_dt):
                # Slow contraction: rebuild the preconditioner at the current secant and Δt,
                # unless it was already built at this step's committed damage and Δt (by this
                # step's start or by the previous step's rebuild): rebuilding then buys little.
                self.factor.build(factor_dt, trial.omega)
                self.factor.fresh_at = state.t + dt
                anderson = Anderson(opts.anderson_depth)
            if residual <= opts.tolerance and (
                    it == 0 or self._energy_converged(R, last_step, energy0,
                                                      ref * float(np.linalg.norm(u[f] - state.u[f])))):
                stats.iterations += it
                v = self._velocity(state, u, v_tilde, a, dt)
                v[net.prescribed] = net.prescribed_velocity
                new = State(state.t + dt, u, v, a, trial, strain, traction, f_int,
                            u - state.u, dt)
                return StepOutcome(new, it, residual)
            du = self._direction(R, factor_dt, trial.omega)
            if energy0 is None:
                energy0 = max(abs(float(du @ R)), 1e-300)
            new_free = anderson.update(u[f], du)
            last_step = new_free - u[f]
            u[f] = new_free
        stats.iterations += opts.max_iterations
        self._check_progress(history, state, dt)
        return StepOutcome(None, opts.max_iterations, residual, "too many iterations")

    # The parts of the iteration a scheme without inertia (``ratescale.discrete.quasistatic``)
    # replaces: the inertial forces, the velocity of a converged step, and the Δt the stored
    # factor is built for.
    def _inertia(self, u: np.ndarray, u_tilde: np.ndarray, c: float):
        """a_{n+1} = c (u − ũ) (zero on the prescribed DOFs, which move at constant
        velocity) and M a_{n+1}."""
        a = c * (u - u_tilde)
        a[self.network.prescribed] = 0.0
        return a, self.network.M @ a

    def _velocity(self, state: State, u: np.ndarray, v_tilde: np.ndarray, a: np.ndarray,
                  dt: float) -> np.ndarray:
        """v_{n+1} = ṽ + γΔt a_{n+1}."""
        return v_tilde + GAMMA * dt * a

    def _factor_dt(self, dt: float) -> float:
        """The Δt whose K_eff the stored factor holds for a step of ``dt``: ``dt`` itself."""
        return dt

    def _energy_converged(self, R: np.ndarray, last_step: np.ndarray, energy0: float,
                          work_scale: float) -> bool:
        """The energy norm: work of the current residual on the last applied correction,
        relative to the larger of the first correction's energy and the work scale of the step
        (force scale × step increment; ``energy_reference="first"``: the first correction's
        only). Using the last correction instead of a fresh one saves one solve per step."""
        energy = abs(float(last_step @ R))
        energy_ref = (max(energy0, work_scale) if self.options.energy_reference == "step"
                      else energy0)
        return energy <= self.options.tolerance * energy_ref

    def _check_progress(self, history: list, state: State, dt: float) -> None:
        """After a failed factor-path attempt: if its residual never fell below a tenth of the
        first one and the factor was built at older damage, the factor is useless for the
        network as it is now (a specimen broken since, whose lowest mode the reuse rule still
        takes as intact), not the step too long; the retry rebuilds it. Stalls of a step that
        is merely too long for a localisation fall far below the first residual and keep it.
        Without this a broken 40 µm specimen was stepped at 2 ns, each longer step stalling
        on the factor of the intact one, until ``max_steps``."""
        if (not self.factor.built_at(state.t, dt) and history
                and min(history) > 0.1 * history[0]):
            self.factor.outdated = True

    @functools.cached_property
    def _free_operators(self):
        """B, Bᵀ and M restricted to the free DOFs (only the ``pcg`` iteration uses them; M is
        the stored factor's :attr:`StoredFactor.free_mass`, built once for both)."""
        net = self.network
        B = net.B[:, net.free].tocsr()
        return B, B.T.tocsr(), self.factor.free_mass

    def _direction(self, R: np.ndarray, dt: float, omega) -> np.ndarray:
        self.stats.solves += 1
        if self.options.iteration == "modified_newton":
            return -self.factor.solve(R)
        # PCG on the current secant system, preconditioned by the stored (older) factor.
        w = self.network.stiffness_weights(omega)
        c = mass_factor(dt)
        B, BT, M = self._free_operators
        n = len(R)
        op = spla.LinearOperator((n, n), matvec=lambda x: BT @ (w * (B @ x)) + c * (M @ x))
        prec = spla.LinearOperator((n, n), matvec=self.factor.solve)
        count = [0]

        def cb(_):
            count[0] += 1

        x, _info = spla.cg(op, -R, rtol=1e-3, maxiter=50, M=prec, callback=cb)
        self.stats.cg_iterations += count[0]
        return x


def _stalled(history: list, window: int, ratio: float) -> bool:
    """Whether the last ``window`` residuals failed to fall below ``ratio`` times the best one
    before them (``window`` 0: never).

    A step whose Δt is too long for a localisation under way (the static problem has lost
    stability in some mode and the mass term of that mode is too small to hold it) does not
    diverge: its residual stays flat, often from the first iteration, until ``max_iterations``.
    Giving up after the window saves most of those iterations and the refactorisation at
    ``refactor_iterations``; the step is then cut like any failed one. Steps that are merely
    slow still gain a factor ``ratio`` per window and go on.
    """
    if window <= 0 or len(history) <= 2 * window:
        return False
    return min(history[-window:]) > ratio * min(history[:-window])
