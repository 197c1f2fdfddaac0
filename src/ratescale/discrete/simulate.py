"""One specimen pulled at a constant strain rate: the time loop.

Each step: the scheme whose turn it is (:mod:`ratescale.discrete.handover`: implicit Newmark,
:mod:`ratescale.discrete.newmark`, or explicit central differences,
:mod:`ratescale.discrete.explicit`, over the network of :mod:`ratescale.discrete.network`)
attempts Δt = Δt0/2^level from the last state; the step control
(:mod:`ratescale.discrete.stepping`) cuts a failed step and redoes one that raised some facet's
damage too much; an accepted step is recorded (:mod:`ratescale.discrete.observe`: σ_a of
Eq. 24, reactions, ε_a, energy balance), and the stop rules (:mod:`ratescale.discrete.stopping`,
spec §9 resolution 4, with the separation bound of :mod:`ratescale.discrete.bounds`) decide
whether to go on. The load (grips, initial velocity) is :mod:`ratescale.discrete.loading`'s.
"""

from __future__ import annotations

import time
from dataclasses import dataclass
from typing import Callable

import numpy as np

from ratescale.discrete import memory, stepping
from ratescale.discrete.bounds import SeparationBound
from ratescale.discrete.handover import Schemes
from ratescale.discrete.loading import Grips, gripped_bodies, initial_velocity, loading
from ratescale.discrete.network import Network, State
from ratescale.discrete.observe import Observations
from ratescale.discrete.options import SolverOptions
from ratescale.discrete.result import Result
from ratescale.discrete.stepping import (EXPLICIT_ENERGY_LIMIT, StepControl, base_time_step,
                                         unstable_message)
from ratescale.discrete.stopping import Stopping
from ratescale.errors import ConvergenceError, InputError
from ratescale.meso.structure import Mesostructure

# ``gripped_bodies`` and ``loading`` (loading.py) and ``base_time_step`` (stepping.py) are
# kept importable from here, where they were.
__all__ = ["Progress", "base_time_step", "check_time_step", "gripped_bodies", "loading",
           "simulate"]

Progress = Callable[[float, str], None]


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


@dataclass
class _Run:
    """The parts of one run: the schemes and their choice, the step control, the records,
    the stop rules (with the separation bound)."""

    meso: Mesostructure
    strain_rate: float
    options: SolverOptions
    state: State
    schemes: Schemes
    control: StepControl
    observed: Observations
    stop: Stopping


def _start(meso: Mesostructure, law, strain_rate: float, options: SolverOptions) -> _Run:
    """Check the input and set the run up at t = 0."""
    if not (isinstance(strain_rate, (int, float)) and np.isfinite(strain_rate) and strain_rate > 0):
        raise InputError(f"strain rate {strain_rate!r} must be a positive finite number (1/s)")
    n_law = getattr(law, "n_facets", meso.n_facets)
    if n_law != meso.n_facets:
        raise InputError(f"the law has {n_law} facets but the mesostructure has {meso.n_facets}")
    grips = Grips.build(meso, strain_rate, options)
    network = Network(meso, law, grips.dofs, grips.velocity)
    state = network.initial_state(initial_velocity(meso, strain_rate, options))
    schemes = Schemes(network, base_time_step(strain_rate, options), options, strain_rate)
    memory.check_fits(meso.n_bodies, factorizes=not schemes.all_explicit)
    observed = Observations(network, grips, state)
    bound = SeparationBound(network, grips.pulled, observed.w_sigma, strain_rate, options,
                            release_others=schemes.implicit.factor.release)
    stop = Stopping(options, bound, state, observed.sigma, observed.strain)
    control = StepControl(schemes.dt0, schemes.adaptive, options)
    return _Run(meso, strain_rate, options, state, schemes, control, observed, stop)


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
        Bad rate, no bodies on the loaded faces, or an explicit step beyond its stability limit.
    ConvergenceError
        A step failed at the smallest allowed Δt, or an explicit run went unstable; the message
        gives time, step and residual.
    """
    wall_start = time.perf_counter()
    run = _start(meso, law, strain_rate, options)
    state, schemes, control, observed, stop = (run.state, run.schemes, run.control,
                                               run.observed, run.stop)
    steps, reason = 0, None
    while reason is None:
        limit = stop.damage_limit(observed.sigma)
        outcome, dt = schemes.attempt(state, control.dt, control.level)
        if outcome.state is None:
            if schemes.explicit_now:
                raise ConvergenceError(unstable_message(state, steps, dt, schemes.dt_crit,
                                                        outcome.reason))
            control.cut(state, steps, strain_rate, dt, outcome)
            continue
        new, d_omega, macro_done = schemes.completed(state, outcome.state)
        if not schemes.explicit_now and control.rejects(d_omega, limit):
            continue
        schemes.accepted(control.level)
        control.accepted(d_omega, limit, macro_done)
        previous, state = state, new
        steps += 1
        observed.accepted(previous, state)
        if schemes.explicit_now and observed.energy_error > EXPLICIT_ENERGY_LIMIT:
            raise ConvergenceError(unstable_message(
                state, steps, dt, schemes.dt_crit,
                f"energy balance off by {observed.energy_error:.3g}"))
        sigma, strain = observed.sigma, observed.strain
        stop.observe(state, sigma, strain)
        schemes.observed(state, sigma, stop.peak_sigma)
        if progress is not None:
            progress(stop.progress(sigma, strain),
                     f"step {steps} ε={strain:.3g} σ={sigma / 1e6:.4g} MPa")
        reason = stop.reason(state, sigma, strain, steps, schemes.work())
    return _result(run, state, steps, reason, time.perf_counter() - wall_start)


def _result(run: _Run, state: State, steps: int, reason: str, wall_s: float) -> Result:
    """The run's curves, scalars and damage fields, from its final ``state``."""
    meso, schemes, control, stop = run.meso, run.schemes, run.control, run.stop
    stats, bound = schemes.implicit.stats, stop.bound.counts
    separated = reason == "separated"
    info = dict(
        n_bodies=meso.n_bodies, n_facets=meso.n_facets, size_m=[float(x) for x in meso.size],
        strain_rate_per_s=float(run.strain_rate), steps=steps, iterations=stats.iterations,
        solves=stats.solves + bound.solves, cg_iterations=stats.cg_iterations,
        factorizations=stats.factorizations + bound.factorizations, factor_rebuilds=stats.rebuilds,
        factor_s=stats.factor_seconds + bound.factor_seconds, stalls=stats.stalls,
        cuts=control.cuts, rejections=control.rejections, dt0_s=control.dt0,
        dt_min_s=control.dt_min, backend=schemes.implicit.backend,
        iteration=run.options.iteration, stop_reason=reason, integrator=schemes.kind,
        explicit_steps=schemes.explicit_steps, dt_crit_s=schemes.dt_crit,
        quasistatic_steps=schemes.static_steps, handover_time_s=schemes.handover_time,
        quasistatic_jumps=schemes.jumps,
        **run.observed.energies(), wall_s=wall_s,
        separation_static_stress_pa=stop.static_stress if separated else float("nan"),
        separation_ringing_stress_pa=stop.ringing_stress if separated else float("nan"),
    )
    fields = dict(facet_centroid=np.array(meso.facet_centroid), damage_at_peak=stop.damage_at_peak,
                  damage_final=np.array(state.law_state.omega, copy=True))
    return Result(run.observed.curves(), fields, info)


def check_time_step(meso: Mesostructure, law, strain_rate: float,
                    options: SolverOptions = SolverOptions(),
                    progress: Progress | None = None) -> tuple[Result, Result, float]:
    """Run with the given Δt rule and again with Δt halved (the paper's trial runs;
    :func:`ratescale.discrete.stepping.check_time_step`).

    Returns
    -------
    result, result_half, relative_change
        ``relative_change = |σ_N(Δt/2) − σ_N(Δt)| / σ_N(Δt/2)``; the goal is ≤ 1 %.
    """
    return stepping.check_time_step(
        lambda opts: simulate(meso, law, strain_rate, opts, progress), options)
