"""One specimen pulled at a constant strain rate: loading, step control, observations, stop.

Loading (spec §5, §8.E.4): at t = 0 every nucleus moves with v1 = ε̇·x1; the bodies whose cell
touches the face x1 = 0 (``SolverOptions.grip_bodies="cells"``, default; ``"nuclei"``: those whose
nucleus lies on it, ``meso.on_face["x1_min"]``) keep u1 = 0 and those on x1 = D move with u1 = ε̇·D·t; their rotations are held
(``grip="clamped"``, default), also u2, u3 (``"fixed"``) or nothing else (``"free"``); every other
DOF is free. Observations per accepted step: σ_a (Eq. 24, as Σ_f A l t_g,1 n_1 / V), the
reaction stresses of both loaded faces (M a + f_int on the prescribed DOFs, over L·b), ε_a = u/D,
and the energy balance W_ext + T_0 = T + Σ_f W_f, where W_f = ∫ t·de A l is the work done on facet
f (trapezoidal, the rule under which Newmark's average acceleration balances exactly) and
dissipation = Σ W_f − elastic energy. Stop (§9 resolution 4) when σ_a < stop_drop·max σ_a and
ε_a > stop_strain_factor·ε(max), or at ``max_strain``; or, with ``stop_separated``, as soon as
σ_a < stop_drop·max σ_a and a static bound shows that the damaged network cannot carry
stop_drop·max σ_a again before that strain (:func:`_separated`).
"""

from __future__ import annotations

import dataclasses
import time
from typing import Callable

import numpy as np

from ratescale.discrete.explicit import CentralDifference
from ratescale.discrete.kinematics import nominal_stress_weights
from ratescale.discrete.newmark import Integrator
from ratescale.discrete.options import SolverOptions
from ratescale.discrete.result import Result
from ratescale.discrete.sums import accept_facets, largest_increase
from ratescale.errors import ConvergenceError, InputError
from ratescale.meso.structure import Mesostructure

Progress = Callable[[float, str], None]


def base_time_step(strain_rate: float, options: SolverOptions) -> float:
    """Δt0 = dt_scale · strain_increment / ε̇ (or ``options.dt`` when fixed) [s]."""
    if options.dt is not None:
        return float(options.dt)
    return options.dt_scale * options.strain_increment / strain_rate


def gripped_bodies(meso: Mesostructure, bodies: str = "nuclei") -> tuple[np.ndarray, np.ndarray]:
    """The bodies the grips hold on the faces x1 = 0 and x1 = D (sorted body indices).

    ``"nuclei"``: those whose nucleus lies on the face (``meso.on_face``, spec §5); ``"cells"``:
    those whose cell touches the face (``meso.boundaries``), the on-face nuclei included, i.e.
    what a rigid plate on the face holds (see ``SolverOptions.grip_bodies``).
    """
    if bodies == "nuclei":
        source, what = meso.on_face, "no nuclei on the faces x1 = 0 and x1 = D (on_face)"
    elif bodies == "cells":
        source, what = meso.boundaries, "no cells touching the faces x1 = 0 and x1 = D"
    else:
        raise InputError(f"grip bodies {bodies!r}; allowed: nuclei, cells")
    lo = np.asarray(source.get("x1_min", []), dtype=np.int64)
    hi = np.asarray(source.get("x1_max", []), dtype=np.int64)
    if lo.size == 0 or hi.size == 0:
        hint = (" (a face without nuclei needs grip_bodies='cells')"
                if bodies == "nuclei" else "")
        raise InputError(f"the mesostructure has {what}; the load cannot be applied{hint}")
    return lo, hi


def loading(meso: Mesostructure, strain_rate: float, grip: str = "clamped",
            bodies: str = "nuclei") -> tuple[np.ndarray, np.ndarray]:
    """Prescribed DOFs and their velocities [m/s].

    The gripped bodies are :func:`gripped_bodies` (``bodies``). The first ``len(lo)`` entries
    are u1 of the x1 = 0 bodies, the next ``len(hi)`` u1 of the x1 = D bodies; with
    ``grip="clamped"`` the rotations θ1, θ2, θ3 of both sets follow body by body, held at zero,
    and with ``grip="fixed"`` θ1, θ2, θ3, u2, u3 of each (see ``SolverOptions.grip``).
    """
    lo, hi = gripped_bodies(meso, bodies)
    D = float(meso.size[0])
    dofs = [6 * lo, 6 * hi]
    vel = [np.zeros(lo.size), np.full(hi.size, strain_rate * D)]
    held = {"free": (), "clamped": (3, 4, 5), "fixed": (3, 4, 5, 1, 2)}.get(grip)
    if held is None:
        raise InputError(f"grip {grip!r}; allowed: clamped, free, fixed")
    if held:  # body by body: θ1, θ2, θ3 (and u2, u3 for "fixed") of each gripped body
        gripped = np.concatenate([lo, hi])
        extra = (6 * gripped[:, None] + np.asarray(held)[None, :]).ravel()
        dofs.append(extra)
        vel.append(np.zeros(extra.size))
    return np.concatenate(dofs), np.concatenate(vel)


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


def _separated(integ: Integrator, state, pulled: np.ndarray, D: float, area: float,
               strain_rate: float, peak_sigma: float, peak_strain: float,
               w_sigma: np.ndarray, options: SolverOptions) -> tuple[bool, float, float]:
    """Whether the run may stop: the network with the damage of ``state`` cannot reach
    stop_drop·σ_N again in statics before the spec's stop strain, K_bound·δ_stop <
    stop_drop·σ_N·area with δ_stop = stop_strain_factor·ε(max)·D (see
    :meth:`Integrator.static_stiffness_bound`), and σ_static + σ_ring < σ_N.

    Also returns the two parts of the bound on σ_a after this state (docs/solver.md,
    "Separation stop"): the static part σ_static = K_bound·δ_stop/area, and the ringing part
    σ_ring, the largest fabric stress the motion about static equilibrium can produce
    (:meth:`Integrator.ringing_stress`).
    """
    omega = state.law_state.omega
    bound, unit_response = integ.static_response(omega, pulled)
    delta_stop = options.stop_strain_factor * peak_strain * D
    static_stress = bound * delta_stop / area
    grip = float(np.mean(state.u[pulled]))
    ringing_stress = integ.ringing_stress(state, unit_response, grip, strain_rate * D, omega,
                                          w_sigma)
    # The stop needs both: the spec's stop strain unreachable in statics, and σ_N out of reach
    # of the static part and the ringing together, so that σ_N cannot change.
    separated = (static_stress < options.stop_drop * peak_sigma
                 and static_stress + ringing_stress < peak_sigma)
    return separated, static_stress, ringing_stress


#: An explicit run whose energy balance (W_ext + T_0 = T + Σ W_f) is off by more than this
#: fraction of the work done has gone unstable: a stable run's error is O((Δt ω)²) of the
#: energy in the highest modes, ~3e-4 (docs/solver.md), while an unstable mode grows by a
#: factor of ~e per step and crosses any such limit within a few dozen steps.
_EXPLICIT_ENERGY_LIMIT = 0.1

#: The least work between two separation checks, in explicit sub-steps (an implicit iteration
#: counts ``handover_iteration_cost``). A check is one double-precision factorisation, as much
#: as ~120 explicit sub-steps at 200 µm and ~310 at 800 µm on one thread. In an explicit tail
#: the step-count doubling alone checked after 8, 16, 32 … sub-steps, the first checks costing
#: up to ~40 times the stepping since the last; with this floor a check costs about as much as
#: the stepping before it, and an implicit phase (~100 per step) is still checked every 8
#: steps (docs/decisions/solver.md, "How often the separation stop checks").
_SEPARATION_CHECK_WORK = 256.0


class _SeparationChecks:
    """When the separation stop checks (one factorisation each), once σ_a is below the drop
    level: at the first such step, then once both as many steps again as have passed since that
    one (at least 8) and ``_SEPARATION_CHECK_WORK`` of stepping since the last check are done."""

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
        self._next_work = work + _SEPARATION_CHECK_WORK
        return True


def _choose_scheme(integ: Integrator, dt0: float, options: SolverOptions):
    """The explicit scheme or None, Δt_crit [s] (NaN if not needed), and whether the whole run
    is explicit.

    ``"explicit"``: every step. ``"auto"``: the whole run when the implicit base step is at
    most ``explicit_step_ratio`` times the explicit one (every rate from ~640/s on), else
    implicit steps, each of which is taken as explicit sub-steps when these cost less than the
    implicit steps of its level have been costing (the cut steps of the localisation events
    and of the post-peak snap of a quasi-static run; docs/decisions/solver.md, "Explicit or
    implicit"). A fixed ``dt`` keeps ``"auto"`` implicit.
    """
    if options.integrator == "implicit" or (options.integrator == "auto"
                                            and options.dt is not None):
        return None, float("nan"), False
    scheme = CentralDifference(integ)
    dt_crit = scheme.critical_time_step()
    whole = (options.integrator == "explicit"
             or dt0 <= options.explicit_step_ratio * options.explicit_safety * dt_crit)
    return scheme, dt_crit, whole


class _HandoverCost:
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

    def __init__(self, stats, iteration_cost: float):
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


def _unstable(state, steps: int, dt: float, dt_crit: float, why: str) -> str:
    return (f"explicit integration went unstable at t = {state.t:.6g} s (step {steps + 1}): "
            f"{why}; dt = {dt:.4g} s against the stability limit dt_crit = 2/omega_max = "
            f"{dt_crit:.4g} s (keep dt below it, e.g. explicit_safety < 1)")


def simulate(meso: Mesostructure, law, strain_rate: float,
             options: SolverOptions = SolverOptions(), progress: Progress | None = None) -> Result:
    """Simulate one specimen in uniaxial tension at a constant strain rate.

    See :func:`_simulate` for the parameters; this wrapper only limits the BLAS/OpenMP and
    numba thread pools to ``options.blas_threads`` for the duration of the run.
    """
    if not options.blas_threads:
        return _simulate(meso, law, strain_rate, options, progress)
    import contextlib

    import numba

    from ratescale.discrete import pardiso
    from ratescale.discrete.linsolve import cholmod_available

    # Load MKL, CHOLMOD (and the system BLAS it links) first: threadpoolctl only limits the
    # thread pools of libraries that are loaded when the limit is entered.
    pardiso.available()
    cholmod_available()
    with contextlib.ExitStack() as stack:
        try:
            from threadpoolctl import threadpool_limits
        except ImportError:  # optional: without it the BLAS pools keep their defaults
            pass
        else:
            stack.enter_context(threadpool_limits(limits=options.blas_threads))
            # numpy's and scipy's own OpenBLAS only see the iteration's small vector work
            # (Anderson, norms): their idle threads would spin beside the solver's and take its
            # cores (400 µm, 1/s, two threads: a PARDISO solve 5.8 ms with them at one thread,
            # 47 ms without).
            stack.enter_context(threadpool_limits(limits={"libscipy_openblas": 1}))
        # The facet-law kernel's idle numba threads spin like OpenBLAS's do: on a loaded 2-core
        # machine one thread made a 200 µm quasi-static run 1.6x faster (218 s -> 139 s, same
        # σ_N to 4e-8; docs/decisions/solver.md, "Threads"). With more, the strain/law/force
        # pass splits its facets into one range per thread.
        numba_threads = numba.get_num_threads()
        numba.set_num_threads(min(options.blas_threads, numba.config.NUMBA_NUM_THREADS))
        stack.callback(numba.set_num_threads, numba_threads)
        return _simulate(meso, law, strain_rate, options, progress)


def _simulate(meso: Mesostructure, law, strain_rate: float,
              options: SolverOptions = SolverOptions(), progress: Progress | None = None) -> Result:
    """Simulate one specimen in uniaxial tension at a constant strain rate.

    Parameters
    ----------
    meso : Mesostructure
        The specimen (SI units).
    law : FacetLaw
        Facet law built for ``meso``'s facets (``law.n_facets == meso.n_facets``).
    strain_rate : float
        ε̇ > 0 [1/s].
    options : SolverOptions
    progress : callable(fraction: float, info: str), optional
        Called after accepted steps.

    Returns
    -------
    Result

    Raises
    ------
    InputError
        Bad rate, or no nuclei on the loaded faces.
    ConvergenceError
        A step failed at the smallest allowed Δt; the message gives time, step and residual.
    """
    if not (isinstance(strain_rate, (int, float)) and np.isfinite(strain_rate) and strain_rate > 0):
        raise InputError(f"strain rate {strain_rate!r} must be a positive finite number (1/s)")
    n_law = getattr(law, "n_facets", meso.n_facets)
    if n_law != meso.n_facets:
        raise InputError(f"the law has {n_law} facets but the mesostructure has {meso.n_facets}")
    wall_start = time.perf_counter()
    opts = options
    D, L, b = (float(x) for x in meso.size)
    dofs, vel = loading(meso, strain_rate, opts.grip, opts.grip_bodies)
    integ = Integrator(meso, law, dofs, vel, opts)
    v0 = np.zeros(6 * meso.n_bodies)
    if opts.initial_velocity == "strain_rate":
        v0[0::6] = strain_rate * meso.nuclei[:, 0]
    state = integ.initial_state(v0)
    grip_lo, grip_hi = gripped_bodies(meso, opts.grip_bodies)
    n_lo = len(grip_lo)
    n_u1 = n_lo + len(grip_hi)  # u1 entries of `dofs` (rotations follow)
    hi_dofs = dofs[n_lo:n_u1]
    area = L * b
    w_sigma = nominal_stress_weights(meso, (grip_lo, grip_hi))
    weight = meso.facet_area * meso.facet_length

    dt0 = base_time_step(strain_rate, opts)
    explicit, dt_crit, all_explicit = _choose_scheme(integ, dt0, opts)
    dt_explicit = (opts.dt_scale * opts.explicit_safety * dt_crit if explicit is not None
                   else float("nan"))
    if all_explicit:
        # Central differences at a fixed step: no iterations, no damage control (the stable
        # step is far below what the damage rule would ask for).
        dt0 = float(opts.dt) if opts.dt is not None else dt_explicit
    adaptive = opts.dt is None and not all_explicit
    # Within an implicit run, an implicit step is taken as explicit sub-steps of at most
    # dt_explicit (one "macro" step for the step control) when they cost less than the
    # implicit steps of that level have been costing (_HandoverCost). At most
    # ``handover_substeps`` sub-steps: the implicit cost is only re-counted on implicit steps,
    # and an estimate left high by one hard step must not send a calm phase explicit.
    cost = _HandoverCost(integ.stats, opts.handover_iteration_cost)
    switching = explicit is not None and not all_explicit and adaptive
    sub_left, sub_dt, macro_start = 0, 0.0, None
    level, calm = 0, 0
    grow_wait, just_grown = opts.grow_after, False
    steps = cuts = rejections = 0
    max_level = 0
    kinetic0 = integ.kinetic_energy(state)
    facet_work = np.zeros(meso.n_facets)
    external_work = 0.0
    reaction = integ.reaction(state)
    energy_error_max = 0.0

    rows = []

    def record(st, reac, previous):
        # facet_work += the step's trapezoidal work (from ``previous``), and the sums of st
        sigma, elastic, total_work, max_damage = accept_facets(
            weight, w_sigma, previous.traction, st.traction, previous.strain, st.strain,
            st.law_state.omega, facet_work)
        r_lo = -float(np.sum(reac[:n_lo])) / area
        r_hi = float(np.sum(reac[n_lo:n_u1])) / area
        strain = float(np.mean(st.u[hi_dofs])) / D
        kin = integ.kinetic_energy(st)
        rows.append((st.t, strain, sigma, r_lo, r_hi, kin, elastic, total_work - elastic,
                     external_work, max_damage))
        return sigma, strain, kin, total_work

    sigma, strain, _, _ = record(state, reaction, state)
    peak_sigma, peak_strain = sigma, strain
    damage_at_peak = np.array(state.law_state.omega, copy=True)
    peak_damaged = False
    checks = _SeparationChecks()  # a handful of factorisations per run, after the drop
    static_stress = ringing_stress = float("nan")  # of the separated stop, if any
    stop_reason = "max_strain"
    while True:
        dt = dt0 / 2.0**level
        if switching and sub_left == 0:
            substeps = int(np.ceil(dt / dt_explicit * (1 - 1e-12)))
            if substeps <= opts.handover_substeps and cost.explicit_pays(substeps, level):
                sub_left, sub_dt, macro_start = substeps, dt / substeps, state
        explicit_now = all_explicit or sub_left > 0
        cost.start(explicit_now)
        if sub_left > 0:
            dt = sub_dt
        outcome = (explicit if explicit_now else integ).step(state, dt)
        if outcome.state is None and explicit_now:
            raise ConvergenceError(_unstable(state, steps, dt, dt_crit, outcome.reason))
        if outcome.state is None:
            cuts += 1
            grow_wait, just_grown = _grow_wait_after(grow_wait, just_grown, False, opts), False
            if level >= opts.max_cuts:
                raise ConvergenceError(
                    f"time step did not converge at t = {state.t:.6g} s (step {steps + 1}, "
                    f"strain {state.t * strain_rate:.4g}) with dt = {dt:.3g} s after "
                    f"{level} halvings: {outcome.reason}, relative residual {outcome.residual:.3g}"
                    f" > tolerance {opts.tolerance:g}; the network is likely snapping "
                    f"(raise max_cuts or lower strain_increment)")
            level += 1
            calm = 0
            continue
        new = outcome.state
        macro_done = True
        if sub_left > 0:  # damage over the whole macro step, for the step control at its end
            sub_left -= 1
            macro_done = sub_left == 0
            d_omega = 0.0
            if macro_done:
                d_omega = largest_increase(macro_start.law_state.omega, new.law_state.omega)
                # The next implicit step starts from the increment of the whole macro step:
                # the last sub-step's, scaled up by dt/sub_dt, would carry the ringing the
                # sub-steps resolve into its first guess.
                new = dataclasses.replace(new, increment=new.u - macro_start.u,
                                          dt=new.t - macro_start.t)
        else:
            d_omega = largest_increase(state.law_state.omega, new.law_state.omega)
        # Once σ_a has dropped below stop_drop·max the peak is behind (until σ_a climbs back) and
        # the run only has to reach the stop strain: the damage control may relax there.
        # (Only past a peak at which some facet had damaged: an elastic wave dip below half an
        # early maximum must not lift the control.)
        dropped = peak_damaged and sigma < opts.stop_drop * peak_sigma
        limit = opts.damage_increment_after_drop if dropped else opts.damage_increment
        if adaptive and not explicit_now and d_omega > limit and level < opts.max_cuts:
            rejections += 1
            # Damage grows at least linearly with the step: jump straight to a step that
            # should meet the target instead of halving one level at a time.
            jump = max(1, int(np.ceil(np.log2(d_omega / limit))))
            level = min(level + jump, opts.max_cuts)
            calm = 0
            grow_wait, just_grown = _grow_wait_after(grow_wait, just_grown, False, opts), False
            continue
        grow_wait, just_grown = _grow_wait_after(grow_wait, just_grown, True, opts), False
        cost.accepted(explicit_now, level)
        # Accept: energy bookkeeping with the trapezoidal rule.
        new_reaction = integ.reaction(new)
        external_work += float(0.5 * (reaction + new_reaction) @ (new.u[dofs] - state.u[dofs]))
        previous, state, reaction = state, new, new_reaction
        steps += 1
        max_level = max(max_level, level)
        sigma, strain, kin, total_work = record(state, reaction, previous)
        scale = max(external_work + kinetic0, 1e-300)
        energy_error = abs(external_work + kinetic0 - kin - total_work) / scale
        energy_error_max = max(energy_error_max, energy_error)
        if explicit_now and energy_error > _EXPLICIT_ENERGY_LIMIT:
            raise ConvergenceError(_unstable(state, steps, dt, dt_crit,
                                             f"energy balance off by {energy_error:.3g}"))
        if sigma > peak_sigma:
            peak_sigma, peak_strain = sigma, strain
            damage_at_peak = np.array(state.law_state.omega, copy=True)
            peak_damaged = bool(np.any(damage_at_peak > 0.0))
        if adaptive and macro_done:
            calm = calm + 1 if d_omega < 0.25 * limit else 0
            if calm >= grow_wait and level > 0:
                level -= 1
                calm = 0
                just_grown = True
        if progress is not None:
            target = opts.max_strain
            if peak_sigma > 0 and sigma < opts.stop_drop * peak_sigma:
                target = min(target, opts.stop_strain_factor * peak_strain)
            progress(min(1.0, strain / target), f"step {steps} ε={strain:.3g} σ={sigma / 1e6:.4g} MPa")
        below = peak_sigma > 0 and sigma < opts.stop_drop * peak_sigma
        if below and strain > opts.stop_strain_factor * peak_strain:
            stop_reason = "softened"
            break
        if opts.stop_separated and below and peak_damaged:
            # Work in counts (explicit sub-steps, an iteration as handover_iteration_cost of
            # them), so that a run stops at the same step on every machine.
            work = ((0 if explicit is None else explicit.steps)
                    + opts.handover_iteration_cost * integ.stats.iterations)
            if checks.due(steps, work):
                separated, static_stress, ringing_stress = _separated(
                    integ, state, hi_dofs, D, area, strain_rate, peak_sigma, peak_strain,
                    w_sigma, opts)
                if separated:
                    stop_reason = "separated"
                    break
        if strain >= opts.max_strain:
            stop_reason = "max_strain"
            break
        if steps >= opts.max_steps:
            stop_reason = "max_steps"
            break

    arr = np.array(rows)
    keys = ("time_s", "strain", "stress_pa", "reaction_stress_x1min_pa",
            "reaction_stress_x1max_pa", "kinetic_energy_j", "elastic_energy_j",
            "dissipated_energy_j", "external_work_j", "max_damage")
    curves = {k: arr[:, i].copy() for i, k in enumerate(keys)}
    last = rows[-1]
    final_scale = max(external_work + kinetic0, 1e-300)
    info = dict(
        n_bodies=meso.n_bodies, n_facets=meso.n_facets, size_m=[D, L, b],
        strain_rate_per_s=float(strain_rate), steps=steps, iterations=integ.stats.iterations,
        solves=integ.stats.solves, cg_iterations=integ.stats.cg_iterations,
        factorizations=integ.stats.factorizations, factor_s=integ.stats.factor_seconds,
        stalls=integ.stats.stalls,
        cuts=cuts, rejections=rejections, dt0_s=dt0, dt_min_s=dt0 / 2.0**max_level,
        backend=integ.backend, iteration=opts.iteration, stop_reason=stop_reason,
        integrator=("explicit" if all_explicit else "implicit" if explicit is None
                    or explicit.steps == 0 else "mixed"),
        explicit_steps=0 if explicit is None else explicit.steps, dt_crit_s=dt_crit,
        energy_error=abs(external_work + kinetic0 - last[5] - float(np.sum(facet_work))) / final_scale,
        energy_error_max=energy_error_max, initial_kinetic_energy_j=kinetic0,
        external_work_j=external_work, dissipated_energy_j=last[7],
        wall_s=time.perf_counter() - wall_start,
        separation_static_stress_pa=static_stress if stop_reason == "separated" else float("nan"),
        separation_ringing_stress_pa=ringing_stress if stop_reason == "separated" else float("nan"),
    )
    fields = dict(facet_centroid=np.array(meso.facet_centroid), damage_at_peak=damage_at_peak,
                  damage_final=np.array(state.law_state.omega, copy=True))
    return Result(curves, fields, info)


def check_time_step(meso: Mesostructure, law, strain_rate: float,
                    options: SolverOptions = SolverOptions(),
                    progress: Progress | None = None) -> tuple[Result, Result, float]:
    """Run with the given Δt rule and again with Δt halved (the paper's trial runs).

    Returns
    -------
    result, result_half, relative_change
        ``relative_change = |σ_N(Δt/2) − σ_N(Δt)| / σ_N(Δt/2)``; the goal is ≤ 1 %.
    """
    first = simulate(meso, law, strain_rate, options, progress)
    if options.dt is not None:
        half_opts = options.replace(dt=options.dt / 2)
    else:
        half_opts = options.replace(dt_scale=options.dt_scale / 2)
    second = simulate(meso, law, strain_rate, half_opts, progress)
    change = abs(second.nominal_strength - first.nominal_strength) / abs(second.nominal_strength)
    return first, second, float(change)
