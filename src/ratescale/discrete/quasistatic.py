"""Quasi-static steps of the rigid-body network: equilibrium without inertia under the
imposed grip displacement, the path to the peak at low rates (``docs/solver.md``,
"Quasi-static path to the peak").

One step from t_n to t_n + Δt: the grips move by Δt·v_p, the free DOFs solve

    R(u) = f_int(u)_f = 0,

the facet law's rate-independent response at the new strains (its history committed only when
the step converged, as in the dynamic schemes). The iteration is the implicit scheme's
(:class:`ratescale.discrete.newmark.Newmark`): modified Newton with a *stored* factor, accelerated
by Anderson mixing, started from the last increment scaled to Δt. Only the inertial forces are
gone from the residual. The factor is that of

    K̂ = K(ω_f) + c_f M,    c_f = 1/(β Δt_f²),

the Newmark matrix of a base step Δt_f at the reference rate :data:`REFERENCE_RATE` (or the
run's own base step when it is longer): c_f M is below 0.1 % of the lowest mode's stiffness
K x = ω₁² M x up to 1.6 mm (ω₁² ≳ 4·10¹⁴ s⁻², c_f = 10¹² s⁻²), so K̂⁻¹ K has its spectrum in
[0.999, 1] on the intact network, while c_f M keeps K̂ definite in the rigid translations
x2 and x3 that the grips leave free (f_int has no component in them, so the iteration does not
move along them). The factor is reused across load steps and across damage changes: damage
lowers the secant stiffness of a few facets per step, a low-rank change that the Anderson
mixing (a Krylov method in disguise for a linear residual) absorbs; it is rebuilt only when a
step needs ``refactor_iterations`` iterations. Because the factor is Newmark's own
:class:`ratescale.discrete.newmark.StoredFactor` at the run's base step, the dynamic scheme
that takes over at the peak finds it ready (one factor in memory, not two).

The path loses stability where the static problem has no nearby equilibrium (a crack that
snaps through): the iteration then stalls. :mod:`ratescale.discrete.handover` hands the run to
the dynamic schemes there, or as soon as the static σ_a falls below its maximum, so the peak's
neighbourhood and everything after it are dynamic, as the paper has it.
"""

from __future__ import annotations

import numpy as np

from ratescale.discrete.network import Network, State, StepOutcome
from ratescale.discrete.newmark import Newmark
from ratescale.discrete.options import SolverOptions

#: The rate whose base step sets the stored factor's mass term c_f = 1/(β Δt_f²) [1/s]: the
#: paper's quasi-static end.
REFERENCE_RATE = 1.0


class QuasiStatic(Newmark):
    """Static equilibrium steps of a :class:`Network` (``step(state, dt) -> StepOutcome``).

    Parameters
    ----------
    network : Network
    factor_dt : float
        Δt_f of the stored factor's mass term [s] (:func:`factor_time_step`).
    options : SolverOptions
    newmark : Newmark, optional
        The dynamic scheme of the same run, whose stored factor and counters this one shares.
    """

    def __init__(self, network: Network, factor_dt: float,
                 options: SolverOptions = SolverOptions(), newmark: Newmark | None = None):
        super().__init__(network, options, None if newmark is None else newmark.factor)
        self.factor_time_step = float(factor_dt)
        # The patient iteration of a jump (:meth:`jump`).
        self._jump_options = options.replace(max_iterations=max(options.quasistatic_iterations, 1),
                                             stall_window=0)

    def step(self, state: State, dt: float) -> StepOutcome:
        """Attempt one load step of ``dt`` from ``state`` (never modifies it)."""
        self.factor.prepare(state, self.factor_time_step)
        return self._iterate(state, dt)

    def jump(self, state: State, dt: float) -> StepOutcome:
        """The load step of ``dt`` from ``state`` where :meth:`step` stalled, tried again with
        the factor rebuilt at the damage of ``state``, up to ``quasistatic_iterations``
        iterations and no stall stop: a group of facets may snap there to a new equilibrium at
        the same grip displacement, whose residual falls slowly, in plateaus."""
        options, self.options = self.options, self._jump_options
        try:
            self.factor.outdated = True
            return self.step(state, dt)
        finally:
            self.options = options

    def _inertia(self, u, u_tilde, c):
        return np.zeros_like(u), None

    def _velocity(self, state: State, u: np.ndarray, v_tilde, a, dt: float) -> np.ndarray:
        # The rate of the static path: what the dynamic scheme starts from at the hand-over.
        return (u - state.u) / dt

    def _factor_dt(self, dt: float) -> float:
        return self.factor_time_step



def factor_time_step(dt0: float, options: SolverOptions) -> float:
    """Δt_f of the quasi-static factor: the base step at :data:`REFERENCE_RATE`, or ``dt0``
    when that is longer [s]."""
    return max(dt0, options.dt_scale * options.strain_increment / REFERENCE_RATE)
