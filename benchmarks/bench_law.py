"""Facet law: nanoseconds per facet evaluation, numpy reference versus the numba kernel.

Run: ``.venv/bin/python benchmarks/bench_law.py``. Writes ``benchmarks/results/law.json``.
Target: ≤ 50 ns per facet evaluation with 2×10⁵ facets.

Three strain mixes, because the kernel skips exp/pow on the elastic branch:
``elastic`` (virgin facets below the strength), ``mixed`` (random strains, about a quarter of
the facets softening), ``softening`` (every facet past its peak).
"""

from __future__ import annotations

import sys

import numba
import numpy as np

from _common import best_time, median_time, save
from ratescale.discrete import law as law_module
from ratescale.discrete.law import FacetLaw, FacetState
from ratescale.discrete.material import Material

N_FACETS = 200_000


def _inputs(mix: str, m: int, rng: np.random.Generator):
    law = FacetLaw.build(Material.aln(), rng.uniform(6e-6, 13.7e-6, m), rng.uniform(0.5, 1.5, m))
    state = law.initial_state()
    if mix == "elastic":
        strain = rng.normal(size=(m, 3)) * 2e-5
    elif mix == "mixed":
        strain = rng.normal(size=(m, 3)) * 4e-4
    else:  # softening: pure tension beyond the peak, with some shear
        strain = np.column_stack(
            [rng.uniform(1e-3, 3e-3, m), rng.normal(size=m) * 2e-4, rng.normal(size=m) * 2e-4]
        )
        state = FacetState(np.zeros(m), np.zeros(m), np.full(m, 0.5))
    return law, strain, state



def _parallel(law, strain, state):
    # The raw kernel, as FacetLaw.evaluate calls it but without its thread policy (the
    # crossover below measures where that policy should switch).
    return law_module._kernel(
        strain, state.e_n_max, state.e_t_max, state.omega, law.ft, law.Kt, law.n_t,
        law.E0, law.alpha, law.eta, law.mu, law.psi0, law.elastic_ratio,
    )


def main() -> int:
    rng = np.random.default_rng(2024)
    max_threads = numba.config.NUMBA_NUM_THREADS
    rows = []
    print(f"facet law, {N_FACETS} facets, ns per facet evaluation: median (best) of 15 calls")
    print(f"{'mix':10s} {'numpy':>16s} {'numba 1 thread':>16s} {'numba 2 threads':>16s}  damaging")
    for mix in ("elastic", "mixed", "softening"):
        law, strain, state = _inputs(mix, N_FACETS, rng)
        _, trial = law.evaluate(strain, state)
        damaging = float(np.mean(trial.omega > state.omega))
        row = {"mix": mix, "n_facets": N_FACETS, "fraction_damaging": damaging}
        cells = []
        for name, fn, threads in (
            ("numpy", lambda: law.evaluate_reference(strain, state), max_threads),
            ("numba_1t", lambda: _parallel(law, strain, state), 1),
            ("numba_2t", lambda: _parallel(law, strain, state), 2),
        ):
            if threads > max_threads:
                cells.append(f"{'n/a':>16s}")
                continue
            numba.set_num_threads(threads)
            row[f"{name}_ns"] = median_time(fn, 15) / N_FACETS * 1e9
            row[f"{name}_best_ns"] = best_time(fn, 15) / N_FACETS * 1e9
            cells.append(f"{row[f'{name}_ns']:8.1f} ({row[f'{name}_best_ns']:5.1f})")
        numba.set_num_threads(max_threads)
        rows.append(row)
        print(f"{mix:10s} {' '.join(cells)}  {damaging:.2f}")

    # Where the parallel kernel starts paying for its thread start-up (sets PARALLEL_MIN_FACETS).
    crossover = []
    print("\nnumba kernel on 1 and 2 threads, mixed strains, ns per facet (median of 31 calls)")
    print(f"{'facets':>8s} {'1t':>8s} {'2t':>8s} {'evaluate':>8s}")
    for m in (100, 300, 1_000, 3_000, 10_000, 100_000):
        law, strain, state = _inputs("mixed", m, rng)
        row = {"n_facets": m}
        for threads in (1, 2):
            if threads <= max_threads:
                numba.set_num_threads(threads)
                row[f"parallel_{threads}t_ns"] = (
                    median_time(lambda: _parallel(law, strain, state), 31) / m * 1e9
                )
        numba.set_num_threads(max_threads)
        # The public method (thread policy of PARALLEL_MIN_FACETS, checks, state object).
        row["evaluate_ns"] = median_time(lambda: law.evaluate(strain, state), 31) / m * 1e9
        crossover.append(row)
        print(f"{m:8d} {row.get('parallel_1t_ns', float('nan')):8.1f} "
              f"{row.get('parallel_2t_ns', float('nan')):8.1f} {row['evaluate_ns']:8.1f}")

    path = save("law", {"rows": rows, "crossover": crossover,
                        "parallel_min_facets": law_module.PARALLEL_MIN_FACETS,
                        "note": "medians; say in the docs whether the machine was idle"})
    print(f"\nwrote {path}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
