"""Which scheme takes each step: implicit Newmark, explicit central differences, or implicit
steps handed over to explicit sub-steps (``SolverOptions.integrator``; docs/decisions/solver.md,
"Explicit or implicit").

``"explicit"``: every step, at a fixed Δt = dt_scale·explicit_safety·2/ω_max (or ``dt``).
``"auto"``: the whole run explicit when the implicit base step is at most
``explicit_step_ratio`` explicit steps (every rate from ~640/s on for AlN), else implicit steps,
each of which is taken as explicit sub-steps (one "macro" step for the step control) when those
cost less than the implicit steps of its level have been costing (:class:`HandoverCost`): the
cut steps of the localisation events and of the post-peak snap of a quasi-static run. A fixed
``dt`` keeps ``"auto"`` implicit. Costs are counts (explicit sub-steps, an implicit iteration as
``handover_iteration_cost`` of them), not wall times, so a run is the same on every machine.
"""

from __future__ import annotations

import dataclasses

import numpy as np

from ratescale.discrete.explicit import CentralDifference
from ratescale.discrete.network import Network, State, StepOutcome
from ratescale.discrete.newmark import Newmark, Statistics
from ratescale.discrete.options import SolverOptions
from ratescale.discrete.quasistatic import QuasiStatic, factor_time_step
from ratescale.discrete.stepping import check_explicit_stability
from ratescale.discrete.sums import largest_increase
from ratescale.errors import InputError


class HandoverCost:
    """What one implicit step costs, in explicit sub-steps, for the choice between it and
    ``n`` explicit sub-steps spanning the same time.

    Per step level (Δt0/2^level), a moving average of the nonlinear iterations from the first
    attempt of a step to its acceptance at that level (failed attempts and cuts included),
    times what one iteration costs in sub-steps (``SolverOptions.handover_iteration_cost``,
    measured once: a force pass, a solve and the Anderson update against a force pass and a
    6×6 product per body). Counts, not wall times: the choice, and so the run, is the same on
    every machine and under any load. A level never accepted implicitly is tried implicitly
    first, unless its sub-steps cost less than the one iteration every implicit step takes.
    """

    _WEIGHT = 0.2  # of the newest sample in the moving averages

    def __init__(self, stats: Statistics, iteration_cost: float):
        self._stats = stats
        self._iteration_cost = iteration_cost
        self.implicit: dict[int, float] = {}
        self._iterations_since = None  # iteration count at the current step's first attempt

    def start(self, explicit: bool) -> None:
        if not explicit and self._iterations_since is None:
            self._iterations_since = self._stats.iterations

    def accepted(self, explicit: bool, level: int) -> None:
        if not explicit and self._iterations_since is not None:
            sample = float(self._stats.iterations - self._iterations_since)
            mean = self.implicit.get(level)
            self.implicit[level] = (sample if mean is None
                                    else (1 - self._WEIGHT) * mean + self._WEIGHT * sample)
            self._iterations_since = None

    def explicit_pays(self, substeps: int, level: int) -> bool:
        if substeps < self._iteration_cost:  # cheaper than the one iteration of any implicit step
            return True
        implicit = self.implicit.get(level)
        return implicit is not None and substeps < self._iteration_cost * implicit


class Schemes:
    """The schemes of one run and the choice between them, step by step.

    Attributes
    ----------
    implicit : Newmark
    explicit : CentralDifference or None
        None when the run never steps explicitly (``"implicit"``, or ``"auto"`` with a fixed
        ``dt``).
    dt_crit : float
        2/ω_max of the intact network [s] (NaN when not computed).
    all_explicit : bool
        The whole run explicit, at the fixed step :attr:`dt0`.
    dt0 : float
        The base step of the step control [s].
    adaptive : bool
        Whether the step control adapts Δt (no fixed ``dt``, not all explicit).
    """

    def __init__(self, network: Network, dt0: float, options: SolverOptions,
                 strain_rate: float | None = None):
        self.implicit = Newmark(network, options)
        self.options = options
        self.explicit, self.dt_crit, self.all_explicit = None, float("nan"), False
        if not (options.integrator == "implicit"
                or (options.integrator in ("auto", "quasistatic") and options.dt is not None)):
            self.explicit = CentralDifference(network)
            self.dt_crit = self.explicit.critical_time_step()
            explicit_pays = dt0 <= (options.explicit_step_ratio * options.explicit_safety
                                    * self.dt_crit)
            if options.integrator == "quasistatic" and explicit_pays:
                raise InputError(quasistatic_refusal(strain_rate, dt0, self.dt_crit, options))
            self.all_explicit = options.integrator == "explicit" or (
                options.integrator == "auto" and explicit_pays)
        self.dt_explicit = (options.dt_scale * options.explicit_safety * self.dt_crit
                            if self.explicit is not None else float("nan"))
        if self.explicit is not None:
            check_explicit_stability(dt0 if self.all_explicit and options.dt is not None
                                     else self.dt_explicit, self.dt_crit, options)
        if self.all_explicit:
            # Central differences at a fixed step: no iterations, no damage control (the
            # stable step is far below what the damage rule would ask for).
            dt0 = float(options.dt) if options.dt is not None else self.dt_explicit
        self.dt0 = dt0
        self.adaptive = options.dt is None and not self.all_explicit
        # Within an implicit run, an implicit step is taken as explicit sub-steps of at most
        # dt_explicit when they cost less than the implicit steps of that level have been
        # costing. At most ``handover_substeps`` sub-steps: the implicit cost is only
        # re-counted on implicit steps, and an estimate left high by one hard step must not
        # send a calm phase explicit.
        self._cost = HandoverCost(self.implicit.stats, options.handover_iteration_cost)
        self._switching = self.explicit is not None and not self.all_explicit and self.adaptive
        self._sub_left, self._sub_dt, self._macro_start = 0, 0.0, None
        self.explicit_now = self.all_explicit
        # The quasi-static path to the peak: forced, or chosen by "auto" up to
        # ``quasistatic_rate_max``; it shares the implicit scheme's stored factor.
        self.quasistatic = None
        if self.adaptive and not self.all_explicit and (
                options.integrator == "quasistatic"
                or (options.integrator == "auto" and strain_rate is not None
                    and strain_rate <= options.quasistatic_rate_max)):
            self.quasistatic = QuasiStatic(network, factor_time_step(dt0, options), options,
                                           newmark=self.implicit)
        self.static_now = self.quasistatic is not None
        self.static_steps = self.jumps = 0
        #: Time of the last static state, where the dynamic schemes took over [s] (NaN: never).
        self.handover_time = float("nan")

    def attempt(self, state: State, dt: float, level: int) -> tuple[StepOutcome, float]:
        """Attempt the step of ``dt`` (level ``level``) from ``state`` with the scheme whose turn
        it is (:attr:`static_now` and :attr:`explicit_now` tell which): its outcome and the Δt
        it took (a sub-step's within a macro step). A static step whose iteration stalls is
        tried once more with patience (:meth:`QuasiStatic.jump`: a group of facets snapping to
        a new equilibrium); if that fails too the run goes dynamic for good, and the dynamic
        schemes take the same step at once."""
        if self.static_now:
            self.explicit_now = False
            outcome = self.quasistatic.step(state, dt)
            if outcome.state is None and self.options.quasistatic_iterations > 0:
                outcome = self.quasistatic.jump(state, dt)
                self.jumps += outcome.state is not None
            if outcome.state is not None:
                return outcome, dt
            self.hand_over(state)
        if self._switching and self._sub_left == 0:
            substeps = int(np.ceil(dt / self.dt_explicit * (1 - 1e-12)))
            if (substeps <= self.options.handover_substeps
                    and self._cost.explicit_pays(substeps, level)):
                self._sub_left, self._sub_dt, self._macro_start = substeps, dt / substeps, state
        self.explicit_now = self.all_explicit or self._sub_left > 0
        self._cost.start(self.explicit_now)
        if self._sub_left > 0:
            dt = self._sub_dt
        scheme = self.explicit if self.explicit_now else self.implicit
        return scheme.step(state, dt), dt

    def completed(self, state: State, new: State) -> tuple[State, float, bool]:
        """After a converged attempt from ``state`` to ``new``: the state to go on from, the
        largest damage increase of one facet over the step (over the whole macro step at its
        last sub-step, 0 before), and whether the step (or macro step) is complete."""
        if self._sub_left == 0:
            return new, largest_increase(state.law_state.omega, new.law_state.omega), True
        self._sub_left -= 1
        if self._sub_left > 0:
            return new, 0.0, False
        start = self._macro_start
        d_omega = largest_increase(start.law_state.omega, new.law_state.omega)
        # The next implicit step starts from the increment of the whole macro step: the last
        # sub-step's, scaled up by dt/sub_dt, would carry the ringing the sub-steps resolve
        # into its first guess.
        return dataclasses.replace(new, increment=new.u - start.u, dt=new.t - start.t), d_omega, True

    def accepted(self, level: int) -> None:
        """The attempted step was accepted at ``level``."""
        if self.static_now:
            self.static_steps += 1
            return
        self._cost.accepted(self.explicit_now, level)

    def observed(self, state: State, sigma: float, peak_sigma: float) -> None:
        """After an accepted step to ``state`` with σ_a = ``sigma`` (largest so far
        ``peak_sigma``): a static path whose σ_a has fallen below its maximum has passed a
        peak, and the dynamic schemes go on from here."""
        if self.static_now and sigma < peak_sigma:
            self.hand_over(state)

    def hand_over(self, state: State) -> None:
        """From ``state`` on the run is dynamic, for good (as under ``"auto"`` without the
        static path)."""
        self.static_now = False
        self.handover_time = state.t

    @property
    def explicit_steps(self) -> int:
        return 0 if self.explicit is None else self.explicit.steps

    def work(self) -> float:
        """Work done so far, in explicit sub-steps (an implicit iteration counts
        ``handover_iteration_cost``): the same on every machine."""
        return (self.explicit_steps
                + self.options.handover_iteration_cost * self.implicit.stats.iterations)

    @property
    def kind(self) -> str:
        """``"explicit"``, ``"implicit"`` or ``"mixed"``: which schemes took steps, prefixed
        ``"quasistatic+"`` when the static path took the first ones."""
        if self.all_explicit:
            return "explicit"
        dynamic = "implicit" if self.explicit_steps == 0 else "mixed"
        return f"quasistatic+{dynamic}" if self.static_steps else dynamic


def quasistatic_refusal(strain_rate: float | None, dt0: float, dt_crit: float,
                        options: SolverOptions) -> str:
    """Why ``integrator="quasistatic"`` does not apply: at this rate the base step spans at
    most ``explicit_step_ratio`` explicit steps, so inertia shapes the response to the peak
    and ``"auto"`` runs it explicitly."""
    rate = f"{strain_rate:g}/s" if strain_rate is not None else "this rate"
    spans = dt0 / (options.explicit_safety * dt_crit)
    return (f"integrator 'quasistatic' does not apply at {rate}: a base step spans only "
            f"{spans:.3g} explicit steps (quasi-static needs more than "
            f"{options.explicit_step_ratio:g}), so inertia matters before the peak; use "
            "'auto' (explicit here) or 'explicit'")
