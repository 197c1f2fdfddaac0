"""When a run stops, and the peak the rules refer to (spec §9 resolution 4; docs/solver.md,
"Stop" and "Separation stop").

* ``softened``: σ_a < stop_drop·max σ_a and ε_a > stop_strain_factor·ε(max);
* ``separated`` (``stop_separated``): σ_a < stop_drop·max σ_a after a peak at which some facet
  had damaged, and the damaged network provably cannot carry stop_drop·max σ_a again before
  that strain, nor σ_N at all (:class:`ratescale.discrete.bounds.SeparationBound`), checked
  now and then (:class:`SeparationChecks`);
* ``max_strain``: ε_a ≥ max_strain; ``max_steps``: that many accepted steps.

Once σ_a has dropped below stop_drop·max the peak is behind (until σ_a climbs back) and the
run only has to reach the stop strain: the damage control may relax there
(:meth:`Stopping.damage_limit`).
"""

from __future__ import annotations

import numpy as np

from ratescale.discrete.bounds import SeparationBound
from ratescale.discrete.network import State
from ratescale.discrete.options import SolverOptions

#: The least work between two separation checks, in explicit sub-steps (an implicit iteration
#: counts ``handover_iteration_cost``). A check is one factorisation and a handful of
#: solves, as much as ~120 explicit sub-steps at 200 µm and ~310 at 800 µm on one thread. In
#: an explicit tail the step-count doubling alone checked after 8, 16, 32 … sub-steps, the
#: first checks costing up to ~40 times the stepping since the last; with this floor a check
#: costs about as much as the stepping before it, and an implicit phase (~100 per step) is
#: still checked every 8 steps (docs/decisions/solver.md, "How often the separation stop checks").
SEPARATION_CHECK_WORK = 256.0


class SeparationChecks:
    """When the separation stop checks (one factorisation each), once σ_a is below the drop
    level: at the first such step, then once both as many steps again as have passed since that
    one (at least 8) and :data:`SEPARATION_CHECK_WORK` of stepping since the last check are
    done."""

    def __init__(self):
        self._first_drop = None
        self._next_step = None
        self._next_work = 0.0

    def due(self, steps: int, work: float) -> bool:
        """Whether to check now, at accepted step ``steps`` with ``work`` done so far (explicit
        sub-steps plus ``handover_iteration_cost`` per implicit iteration); if so, the next
        check is scheduled."""
        if self._first_drop is None:
            self._first_drop = steps
        elif steps < self._next_step or work < self._next_work:
            return False
        self._next_step = steps + max(8, steps - self._first_drop)
        self._next_work = work + SEPARATION_CHECK_WORK
        return True


class Stopping:
    """The peak of σ_a so far and the stop rules of one run.

    Parameters
    ----------
    options : SolverOptions
    bound : SeparationBound
        What the separation stop evaluates.
    state, sigma, strain
        The initial state and its σ_a [Pa] and ε_a.

    Attributes
    ----------
    peak_sigma, peak_strain : float
        max σ_a so far and ε_a there.
    damage_at_peak : (m,) float
        The damage at that step.
    static_stress, ringing_stress : float
        The two parts of the last separation check's bound [Pa] (NaN before the first).
    """

    def __init__(self, options: SolverOptions, bound: SeparationBound, state: State,
                 sigma: float, strain: float):
        self.options = options
        self.bound = bound
        self.peak_sigma, self.peak_strain = sigma, strain
        self.damage_at_peak = np.array(state.law_state.omega, copy=True)
        self.peak_damaged = False
        self.static_stress = self.ringing_stress = float("nan")
        self._checks = SeparationChecks()  # a handful of factorisations per run, after the drop

    def _below(self, sigma: float) -> bool:
        return self.peak_sigma > 0 and sigma < self.options.stop_drop * self.peak_sigma

    def damage_limit(self, sigma: float) -> float:
        """The largest damage increase of one facet that a step from a state with σ_a =
        ``sigma`` may make: ``damage_increment_after_drop`` once σ_a is below the drop level
        after a peak at which some facet had damaged (an elastic wave dip below half an early
        maximum must not lift the control), else ``damage_increment``."""
        opts = self.options
        dropped = self.peak_damaged and sigma < opts.stop_drop * self.peak_sigma
        return opts.damage_increment_after_drop if dropped else opts.damage_increment

    def observe(self, state: State, sigma: float, strain: float) -> None:
        """Keep the peak after an accepted step."""
        if sigma > self.peak_sigma:
            self.peak_sigma, self.peak_strain = sigma, strain
            self.damage_at_peak = np.array(state.law_state.omega, copy=True)
            self.peak_damaged = bool(np.any(self.damage_at_peak > 0.0))

    def progress(self, sigma: float, strain: float) -> float:
        """The fraction of the run done: ε_a over the strain it stops at, as far as known."""
        target = self.options.max_strain
        if self._below(sigma):
            target = min(target, self.options.stop_strain_factor * self.peak_strain)
        return min(1.0, strain / target)

    def reason(self, state: State, sigma: float, strain: float, steps: int,
               work: float) -> str | None:
        """Why the run stops after accepted step ``steps`` (state, σ_a, ε_a; ``work`` as
        :meth:`SeparationChecks.due` counts it), or None to go on."""
        opts = self.options
        below = self._below(sigma)
        if below and strain > opts.stop_strain_factor * self.peak_strain:
            return "softened"
        if opts.stop_separated and below and self.peak_damaged and self._checks.due(steps, work):
            if self._separated(state):
                return "separated"
        if strain >= opts.max_strain:
            return "max_strain"
        if steps >= opts.max_steps:
            return "max_steps"
        return None

    def _separated(self, state: State) -> bool:
        """Whether the network with the damage of ``state`` cannot reach stop_drop·σ_N again
        in statics before the spec's stop strain (σ_static < stop_drop·σ_N), and σ_N stays out
        of reach of the static part and the ringing together (σ_static + σ_ring < σ_N), so that
        σ_N cannot change."""
        self.static_stress, self.ringing_stress = self.bound.stresses(state, self.peak_strain)
        return (self.static_stress < self.options.stop_drop * self.peak_sigma
                and self.static_stress + self.ringing_stress < self.peak_sigma)


def describe(reason: str, options: SolverOptions) -> str:
    """One line on a stop reason, with the options' numbers (for the command line)."""
    drop, factor = f"{options.stop_drop:g}", f"{options.stop_strain_factor:g}"
    return {
        "softened": f"softened: σ_a < {drop} max and ε_a > {factor} ε(max) (spec §9)",
        "separated": f"separated: the damaged network cannot carry {drop} max σ_a again before "
                     f"{factor} ε(max) (static stiffness bound)",
        "max_strain": "at the maximum strain",
        "max_steps": "at the maximum number of steps",
    }.get(reason, reason)
