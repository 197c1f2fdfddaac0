"""What one implicit iteration costs in explicit steps, on the state where the hand-over acts.

``SolverOptions.handover_iteration_cost`` is this ratio: an ``"auto"`` run at 1/s takes an
implicit step as n explicit sub-steps when n < ratio × the iterations the implicit steps of its
level have been taking. Both costs are measured on the same state, the first one at or after
``--at`` × the time at peak of an implicit run (seed 1, 1/s, the default realization; the
localisation events and the snap after the peak are where steps are cut), one thread:

* explicit: the median of ``--repeat`` :meth:`CentralDifference.step` calls (a facet pass on
  the damaging network and a 6×6 product per body);
* implicit: the median over ``--repeat`` :meth:`Newmark.step` calls of the step's wall time
  per nonlinear iteration (force pass, solve with the stored factor, Anderson update), at each
  of ``--dts``, after one untimed call at that Δt (which builds the factor for it; the
  factorisations a run needs are in the second number, amortised over the run's iterations).

Writes ``benchmarks/results/handover.json``.

    python benchmarks/bench_handover.py [--sizes 200,400] [--at 0.99] [--repeat 5]
                                        [--dts 2.5e-7,3.125e-8,7.8125e-9]
"""

from __future__ import annotations

import argparse
import statistics
import time

from _common import save


class _Captured(Exception):
    pass


def _state_near_peak(size: float, at: float):
    """(implicit scheme, state, run summary): the first state at ≥ at × t_peak of an implicit
    run."""
    from ratescale.discrete import newmark
    from ratescale.discrete.options import SolverOptions
    from ratescale.discrete.realization import build_realization
    from ratescale.discrete.simulate import simulate

    meso, law, _ = build_realization(size=size * 1e-6, seed=1)
    opts = SolverOptions(blas_threads=1, integrator="implicit")
    summary = simulate(meso, law, 1.0, opts).summary()
    t_cut = at * summary["time_at_peak_s"]
    captured = {}
    step = newmark.Newmark.step

    def capture(self, state, dt):
        if state.t >= t_cut:
            captured.update(integ=self, state=state)
            raise _Captured
        return step(self, state, dt)

    newmark.Newmark.step = capture
    try:
        simulate(meso, law, 1.0, opts)
    except _Captured:
        pass
    finally:
        newmark.Newmark.step = step
    return captured["integ"], captured["state"], summary


def main() -> None:
    import numba
    import numpy as np

    from ratescale.discrete.explicit import CentralDifference

    ap = argparse.ArgumentParser()
    ap.add_argument("--sizes", default="200,400", help="D in µm, comma-separated")
    ap.add_argument("--at", type=float, default=0.99, help="fraction of the time at peak")
    ap.add_argument("--repeat", type=int, default=5)
    ap.add_argument("--dts", default="2.5e-7,3.125e-8,7.8125e-9", help="implicit steps [s]")
    args = ap.parse_args()
    numba.set_num_threads(1)
    from threadpoolctl import threadpool_limits
    threadpool_limits(1)
    rows = []
    for size in (float(x) for x in args.sizes.split(",")):
        integ, state, summary = _state_near_peak(size, args.at)
        scheme = CentralDifference(integ.network)
        dt_explicit = integ.options.explicit_safety * scheme.critical_time_step()
        scheme.step(state, dt_explicit)  # compile, warm caches
        explicit = []
        for _ in range(args.repeat):
            start = time.perf_counter()
            scheme.step(state, dt_explicit)
            explicit.append(time.perf_counter() - start)
        explicit_s = statistics.median(explicit)
        implicit = []
        for dt in (float(x) for x in args.dts.split(",")):
            integ.step(state, dt)  # builds the factor for this Δt
            per_iteration = []
            for _ in range(args.repeat):
                before = integ.stats.iterations
                start = time.perf_counter()
                integ.step(state, dt)
                wall = time.perf_counter() - start
                per_iteration.append(wall / max(integ.stats.iterations - before, 1))
            implicit.append(dict(dt_s=dt, per_iteration_s=statistics.median(per_iteration),
                                 ratio=statistics.median(per_iteration) / explicit_s))
        factor_per_iteration = summary["factor_s"] / max(summary["iterations"], 1)
        row = dict(size_um=size, bodies=int(integ.network.meso.n_bodies),
                   facets=int(integ.network.meso.n_facets), state_time_s=state.t,
                   damaged_fraction=float(np.mean(state.law_state.omega > 0)),
                   explicit_step_s=explicit_s, implicit=implicit,
                   run_factor_s_per_iteration=factor_per_iteration,
                   ratio_with_factorisations=float(np.median(
                       [(c["per_iteration_s"] + factor_per_iteration) / explicit_s
                        for c in implicit])))
        rows.append(row)
        print(f"{size:5.0f} µm: explicit step {explicit_s * 1e3:.2f} ms; per implicit iteration "
              + ", ".join(f"{c['per_iteration_s'] * 1e3:.2f} ms at {c['dt_s']:.2g} s "
                          f"(× {c['ratio']:.1f})" for c in implicit)
              + f"; with the run's factorisations × {row['ratio_with_factorisations']:.1f}",
              flush=True)
    save("handover", {"rows": rows})


if __name__ == "__main__":
    main()
