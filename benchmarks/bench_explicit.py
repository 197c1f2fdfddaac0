"""Cost of one explicit step (fused facet pass + per-body 6×6 update) against specimen size.

One thread (numba and BLAS), seed 1, the default AlN realization. For each size: the median
wall time of :meth:`CentralDifference.step` over ``--repeat`` steps from a state in the elastic
range (most facets of a run are, at most steps), per step and per facet, and the Lanczos
estimate of ω_max with its time. Writes ``benchmarks/results/explicit.json``.

    python benchmarks/bench_explicit.py [--sizes 100,200,400,800] [--repeat 30]
"""

from __future__ import annotations

import argparse
import time

import numpy as np

from _common import median_time, save


def main() -> None:
    import numba

    from ratescale.discrete.explicit import CentralDifference
    from ratescale.discrete.loading import loading
    from ratescale.discrete.network import Network
    from ratescale.discrete.realization import build_realization

    ap = argparse.ArgumentParser()
    ap.add_argument("--sizes", default="100,200,400,800", help="D in µm, comma-separated")
    ap.add_argument("--repeat", type=int, default=30)
    args = ap.parse_args()
    numba.set_num_threads(1)
    try:
        from threadpoolctl import threadpool_limits
        threadpool_limits(1)
    except ImportError:
        pass
    rows = []
    for size in (float(x) for x in args.sizes.split(",")):
        meso, law, _ = build_realization(size=size * 1e-6, seed=1)
        dofs, vel = loading(meso, 1e4)
        network = Network(meso, law, dofs, vel)
        scheme = CentralDifference(network)
        start = time.perf_counter()
        dt_crit = scheme.critical_time_step()
        lanczos_s = time.perf_counter() - start
        v0 = np.zeros(network.n_dof)
        v0[0::6] = 1e4 * meso.nuclei[:, 0]
        state = network.initial_state(v0)
        dt = 0.9 * dt_crit
        for _ in range(20):  # into the elastic rise, off the trivial zero state
            state = scheme.step(state, dt).state
        step_s = median_time(lambda: scheme.step(state, dt), repeat=args.repeat)
        row = dict(size_um=size, bodies=meso.n_bodies, facets=meso.n_facets,
                   step_ms=1e3 * step_s, ns_per_facet=1e9 * step_s / meso.n_facets,
                   dt_crit_s=dt_crit, lanczos_s=lanczos_s)
        rows.append(row)
        print(f"{size:5.0f} µm: {meso.n_bodies:6d} bodies {meso.n_facets:7d} facets, step "
              f"{row['step_ms']:7.2f} ms = {row['ns_per_facet']:5.1f} ns per facet; "
              f"dt_crit {dt_crit:.3e} s (Lanczos {lanczos_s:.2f} s)", flush=True)
    if len(rows) > 1:
        k = np.polyfit(np.log([r["bodies"] for r in rows]), np.log([r["step_ms"] for r in rows]), 1)[0]
        print(f"step time ∝ bodies^{k:.2f}")
    else:
        k = None
    save("explicit", {"threads": 1, "seed": 1, "cases": rows, "exponent_in_bodies": k})


if __name__ == "__main__":
    main()
