"""Time-step control and its checks (``docs/solver.md``, "Time step"; the rule in
:mod:`ratescale.discrete.options`).

* Base step Δt0 = dt_scale·strain_increment/ε̇ (:func:`base_time_step`); steps are
  Δt0/2^level (:class:`StepControl`): a failed step is halved (a cut), a step that raised some
  facet's damage by more than the limit is redone with a step that should meet it (a
  rejection), and after calm steps the step doubles back towards Δt0.
* An explicit step must stay below the stability limit 2/ω_max: refused before the run when
  the options put it beyond (:func:`check_explicit_stability`), and detected during it from
  the energy balance (:data:`EXPLICIT_ENERGY_LIMIT`, :func:`unstable_message`).
* The paper's trial runs: the same run with Δt halved, σ_N within 1 %
  (:func:`check_time_step`; also ``ratescale simulate --check-dt``).
"""

from __future__ import annotations

from typing import Callable

import numpy as np

from ratescale.discrete.network import State, StepOutcome
from ratescale.discrete.options import SolverOptions
from ratescale.discrete.result import Result
from ratescale.errors import ConvergenceError, InputError


def base_time_step(strain_rate: float, options: SolverOptions) -> float:
    """Δt0 = dt_scale · strain_increment / ε̇ (or ``options.dt`` when fixed) [s]."""
    if options.dt is not None:
        return float(options.dt)
    return options.dt_scale * options.strain_increment / strain_rate


def _grow_wait_after(wait: int, just_grown: bool, held: bool, options: SolverOptions) -> int:
    """Calm steps required before the next growth of Δt, after an attempt at the current Δt.

    Only an attempt right after a growth changes it: if the larger step failed or was rejected
    the wait doubles (back-off, at most ``grow_wait_max``), if it held the wait halves again (at
    least ``grow_after``).
    """
    if not just_grown:
        return wait
    if held:
        return max(options.grow_after, wait // 2)
    return min(2 * wait, options.grow_wait_max)


class StepControl:
    """Δt = Δt0/2^level and the rules that move the level.

    ``adaptive`` (no fixed ``dt``, not an all-explicit run): the damage control rejects and
    the calm steps grow; without it only cuts move the level.
    """

    def __init__(self, dt0: float, adaptive: bool, options: SolverOptions):
        self.dt0 = dt0
        self.adaptive = adaptive
        self.options = options
        self.level = 0
        self.max_level = 0
        self.cuts = 0
        self.rejections = 0
        self._calm = 0
        self._grow_wait = options.grow_after
        self._just_grown = False

    @property
    def dt(self) -> float:
        """The step of the current level [s]."""
        return self.dt0 / 2.0**self.level

    @property
    def dt_min(self) -> float:
        """The smallest step an accepted step had [s]."""
        return self.dt0 / 2.0**self.max_level

    def _attempted(self, held: bool) -> None:
        self._grow_wait = _grow_wait_after(self._grow_wait, self._just_grown, held, self.options)
        self._just_grown = False

    def cut(self, state: State, steps: int, strain_rate: float, dt: float,
            outcome: StepOutcome) -> None:
        """A step failed: halve Δt, or raise :class:`ConvergenceError` at ``max_cuts``."""
        opts = self.options
        self.cuts += 1
        self._attempted(held=False)
        if self.level >= opts.max_cuts:
            raise ConvergenceError(
                f"time step did not converge at t = {state.t:.6g} s (step {steps + 1}, "
                f"strain {state.t * strain_rate:.4g}) with dt = {dt:.3g} s after "
                f"{self.level} halvings: {outcome.reason}, relative residual "
                f"{outcome.residual:.3g} > tolerance {opts.tolerance:g}; the network is likely "
                f"snapping (raise max_cuts or lower strain_increment)")
        self.level += 1
        self._calm = 0

    def rejects(self, d_omega: float, limit: float) -> bool:
        """Whether a converged step that raised some facet's damage by ``d_omega`` must be
        redone against the ``limit``; if so, at the level that should meet it."""
        if not (self.adaptive and d_omega > limit and self.level < self.options.max_cuts):
            return False
        self.rejections += 1
        # Damage grows at least linearly with the step: jump straight to a step that should
        # meet the target instead of halving one level at a time.
        jump = max(1, int(np.ceil(np.log2(d_omega / limit))))
        self.level = min(self.level + jump, self.options.max_cuts)
        self._calm = 0
        self._attempted(held=False)
        return True

    def accepted(self, d_omega: float, limit: float, macro_done: bool) -> None:
        """A step was accepted with the damage increase ``d_omega`` (of its whole macro step,
        once ``macro_done``): count it calm below a quarter of the ``limit``, and double Δt
        after enough calm steps."""
        self._attempted(held=True)
        self.max_level = max(self.max_level, self.level)
        if self.adaptive and macro_done:
            self._calm = self._calm + 1 if d_omega < 0.25 * limit else 0
            if self._calm >= self._grow_wait and self.level > 0:
                self.level -= 1
                self._calm = 0
                self._just_grown = True


#: An explicit run whose energy balance (W_ext + T_0 = T + Σ W_f) is off by more than this
#: fraction of the work done has gone unstable: a stable run's error is O((Δt ω)²) of the
#: energy in the highest modes, ~3e-4 (docs/solver.md), while an unstable mode grows by a
#: factor of ~e per step and crosses any such limit within a few dozen steps.
EXPLICIT_ENERGY_LIMIT = 0.1


def check_explicit_stability(dt: float, dt_crit: float, options: SolverOptions) -> None:
    """Central differences grow without bound once Δt > Δt_crit = 2/ω_max: a step the options
    put beyond it is the user's choice, refused before the run rather than after it blew up."""
    if dt <= dt_crit:
        return
    if options.dt is not None and options.integrator == "explicit":
        raise InputError(f"the fixed time step dt = {dt:.3g} s exceeds the explicit stability "
                         f"limit 2/ω_max = {dt_crit:.3g} s")
    raise InputError(
        f"dt_scale {options.dt_scale:g} puts the explicit step at {dt:.3g} s, beyond the "
        f"stability limit 2/ω_max = {dt_crit:.3g} s: dt_scale × explicit_safety "
        f"({options.explicit_safety:g}) must stay at most 1, i.e. dt_scale ≤ "
        f"{1 / options.explicit_safety:.3g} (or integrator 'implicit')")


def unstable_message(state: State, steps: int, dt: float, dt_crit: float, why: str) -> str:
    """The message of the :class:`ConvergenceError` of an explicit run gone unstable."""
    return (f"explicit integration went unstable at t = {state.t:.6g} s (step {steps + 1}): "
            f"{why}; dt = {dt:.4g} s against the stability limit dt_crit = 2/omega_max = "
            f"{dt_crit:.4g} s (keep dt below it, e.g. explicit_safety < 1)")


def halved_time_step(options: SolverOptions) -> SolverOptions:
    """The options of the trial run with Δt halved: ``dt`` when fixed, else ``dt_scale``."""
    if options.dt is not None:
        return options.replace(dt=options.dt / 2)
    return options.replace(dt_scale=options.dt_scale / 2)


def time_step_change(result: Result, result_half: Result) -> float:
    """|σ_N(Δt/2) − σ_N(Δt)| / σ_N(Δt/2); the paper's goal is ≤ 1 %."""
    first, second = result.nominal_strength, result_half.nominal_strength
    return float(abs(second - first) / abs(second))


def check_time_step(run: Callable[[SolverOptions], Result],
                    options: SolverOptions) -> tuple[Result, Result, float]:
    """``run`` with ``options`` and again with Δt halved (the paper's trial runs): both
    results and :func:`time_step_change`."""
    first = run(options)
    second = run(halved_time_step(options))
    return first, second, time_step_change(first, second)
