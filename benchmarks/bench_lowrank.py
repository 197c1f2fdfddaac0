"""Would a low-rank update of the stored factor (Woodbury) make a 1/s run cheaper?

The implicit iteration preconditions with K̂ = c_f·M + K(ω_f), a factor of the damage ω_f it
was built at. K(ω) − K(ω_f) = Bᵀ diag(Δw) B has rank 3 per facet whose damage moved since
(one scalar ω per facet scales its three stiffness weights), so a Woodbury correction of rank
r = 3·(facets damaged since the factor) would give the current secant's inverse from the old
factor at the price of the r solves K̂⁻¹U, a dense r × r factorisation and, per iteration, one
more solve. This script measures the two things that decide whether that can pay:

* per implicit attempt of a 1/s run (``simulate_realization(size=D, strain_rate=1, seed=1)``,
  default ``SolverOptions``, one thread): its iterations and outcome, whether the factor was
  built at the attempt's own committed damage (*fresh*: what a Woodbury update at the step's
  start would emulate), and r/3, the facets whose damage differs from the factor's;
* the cost of solves with r right-hand sides at once with a factor of this size (MKL PARDISO,
  the run's precision), against one refactorisation (``--costs-only``: only these, on a
  specimen built without running it).

A Woodbury start of step can at best bring a stale attempt down to what fresh attempts take,
and it pays only where r right-hand sides cost less than a refactorisation (which gives the
same preconditioner exactly).

    python benchmarks/bench_lowrank.py [--sizes 400] [--rhs 1,16,64,256] [--costs-only]

Results go to ``benchmarks/results/lowrank_<UTC date>.json`` (one entry per size).
"""

import os

for _var in ("OMP_NUM_THREADS", "MKL_NUM_THREADS", "OPENBLAS_NUM_THREADS", "NUMBA_NUM_THREADS"):
    os.environ[_var] = "1"

import argparse  # noqa: E402
import datetime  # noqa: E402
import json  # noqa: E402
import time  # noqa: E402

import numpy as np  # noqa: E402

from _common import RESULTS, provenance, save_run, specimen_network  # noqa: E402


def install(attempts: list, seen: dict) -> None:
    """Record every implicit attempt and keep the run's network in ``seen`` (numerics
    untouched: arguments and results pass through)."""
    from ratescale.discrete import newmark

    iterate = newmark.Newmark._iterate

    def recorded(self, state, dt):
        seen["network"] = self.network
        factor = self.factor
        fresh = bool(factor.built_at(state.t, dt))
        omega_f = factor._built[1] if factor._built is not None else None
        since = (int(np.count_nonzero(state.law_state.omega > omega_f))
                 if omega_f is not None else -1)
        outcome = iterate(self, state, dt)
        step = -1
        if outcome.state is not None:
            step = int(np.count_nonzero(outcome.state.law_state.omega > state.law_state.omega))
        attempts.append(dict(t=float(state.t), dt=float(dt), iterations=int(outcome.iterations),
                             outcome="accepted" if outcome.state is not None else outcome.reason,
                             fresh=fresh, facets_since_factor=since, facets_in_step=step))
        return outcome
    newmark.Newmark._iterate = recorded


def solve_costs(network, rhs_counts, repeat: int = 3) -> dict:
    """Median wall of one refactorisation of the intact K_eff (assembly and symbolic analysis
    reused, as a run's refactorisations reuse them) and of solves with k right-hand sides, in
    the precision and back-end the run's factor uses by default."""
    from ratescale.discrete.linsolve import factorize
    from ratescale.discrete.newmark import mass_factor
    from ratescale.discrete.options import SolverOptions
    from ratescale.discrete.stepping import base_time_step

    dt0 = base_time_step(1.0, SolverOptions())  # the base step of a 1/s run
    A = network.matrix(network.stiffness_weights(None), mass_factor(dt0))
    factor = factorize(A, "auto", "auto")
    walls = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        factor.refactor(A)
        walls.append(time.perf_counter() - t0)
    out = dict(backend=factor.backend, precision=factor.precision,
               refactorisation_s=float(np.median(walls)), solve_s={})
    rng = np.random.default_rng(0)
    for k in rhs_counts:
        b = rng.standard_normal((A.shape[0], k))
        walls = []
        for _ in range(repeat):
            t0 = time.perf_counter()
            factor.solve(b if k > 1 else b[:, 0])
            walls.append(time.perf_counter() - t0)
        out["solve_s"][str(k)] = float(np.median(walls))
    return out


def summary(attempts: list) -> dict:
    def stats(rows, key):
        values = np.array([r[key] for r in rows], float)
        if values.size == 0:
            return {}
        return {p: float(np.percentile(values, q)) for p, q in
                (("p10", 10), ("median", 50), ("p90", 90), ("max", 100))}

    accepted = [r for r in attempts if r["outcome"] == "accepted"]
    out = dict(attempts=len(attempts), accepted=len(accepted),
               iterations=int(sum(r["iterations"] for r in attempts)),
               iterations_failed=int(sum(r["iterations"] for r in attempts
                                         if r["outcome"] != "accepted")))
    for name, rows in (("fresh", [r for r in accepted if r["fresh"]]),
                       ("stale", [r for r in accepted if not r["fresh"]])):
        out[f"accepted_{name}"] = dict(count=len(rows),
                                       iterations=int(sum(r["iterations"] for r in rows)),
                                       iterations_per_step=stats(rows, "iterations"))
    stale = [r for r in attempts if not r["fresh"] and r["facets_since_factor"] >= 0]
    out["facets_since_factor_stale"] = stats(stale, "facets_since_factor")
    out["facets_in_step_accepted"] = stats(accepted, "facets_in_step")
    return out


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--sizes", default="400", help="D in µm, comma separated")
    ap.add_argument("--rhs", default="1,16,64,256", help="right-hand-side counts to time")
    ap.add_argument("--costs-only", action="store_true",
                    help="only time the solves and the refactorisation (no run); they replace "
                         "the costs of the stored entry of that size")
    args = ap.parse_args()
    from ratescale.discrete.realization import simulate_realization

    attempts: list = []
    seen: dict = {}
    install(attempts, seen)
    date = datetime.datetime.now(datetime.timezone.utc).date().isoformat()
    path = RESULTS / f"lowrank_{date}.json"
    rhs = [int(k) for k in args.rhs.split(",")]
    for D in (float(s) for s in args.sizes.split(",")):
        if args.costs_only:
            costs = solve_costs(specimen_network(D), rhs)
            try:
                stored = json.loads(path.read_text())["runs"]
            except (OSError, ValueError, KeyError):
                stored = []
            entry = next((r for r in stored if r["size_um"] == D), dict(size_um=D))
            entry.update(costs=costs, costs_measured=provenance())
            save_run(path, "benchmarks/bench_lowrank.py", entry, indent=1)
            print(json.dumps(dict(size_um=D, costs=costs), indent=1), flush=True)
            continue
        attempts.clear()
        t0 = time.perf_counter()
        result = simulate_realization(size=D * 1e-6, strain_rate=1.0, seed=1)
        wall = time.perf_counter() - t0
        costs = solve_costs(seen.pop("network"), rhs)
        entry = dict(size_um=D, sigma_n_pa=result.nominal_strength, wall_s=wall,
                     n_facets=int(result.info["n_facets"]), **provenance(),
                     summary=summary(attempts), costs=costs, attempts=list(attempts))
        save_run(path, "benchmarks/bench_lowrank.py", entry, indent=1)
        print(json.dumps(dict(size_um=D, wall_s=wall, summary=entry["summary"], costs=costs),
                         indent=1), flush=True)
    print(f"wrote {path}")

if __name__ == "__main__":
    main()
