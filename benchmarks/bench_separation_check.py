"""Cost of one separation check (``bounds.SeparationBound.static_response``): its factorisation,
its solves and the memory it adds, with a single- or a double-precision factor.

    python benchmarks/bench_separation_check.py [--sizes 800,1600] [--precisions single,double]
                                                [--repeat 3] [--seed 1] [--phases]

Each size and precision runs in its own subprocess: the specimen of ``seed`` (the default
material and field), a damage state like that of a separated 1/s run (every facet across the
mid-plane x1 = D/2 broken, 5 % of the others at ω uniform in [0, 1)), then ``--repeat`` checks.
Printed and stored (``results/separation_check.json``): the median wall of a check, its solves,
the resident memory before the checks and the process's peak, both in GB (``ru_maxrss``), and
the bound itself, which must agree between the precisions.

``--phases`` instead follows one process with the default options through the phases of a 1/s
run up to and past a check: the specimen and field, the strain operator and the pattern of
K_eff, a first implicit step (its factor), a check that frees that factor, and the step after
it (which rebuilds it), printing the resident memory after each and the peak so far
(``results/separation_check_phases.json``).
"""

from __future__ import annotations

import argparse

from _common import child_result, save

CHILD = r"""
import json, resource, statistics, sys, time
import numpy as np
from ratescale.discrete.bounds import SeparationBound
from ratescale.discrete.kinematics import nominal_stress_weights
from ratescale.discrete.loading import loading
from ratescale.discrete.network import Network
from ratescale.discrete.options import SolverOptions
from ratescale.discrete.realization import build_realization

D, precision, repeat, seed = float(sys.argv[1]), sys.argv[2], int(sys.argv[3]), int(sys.argv[4])
meso, law, _ = build_realization(size=D, seed=seed)
dofs, velocity = loading(meso, 1.0)
network = Network(meso, law, dofs, velocity)
n_lo, n_hi = len(meso.on_face["x1_min"]), len(meso.on_face["x1_max"])
pulled = dofs[n_lo:n_lo + n_hi]
rng = np.random.default_rng(0)
x = meso.nuclei[:, 0][meso.facet_bodies]
cut = (x.min(axis=1) < D / 2) & (x.max(axis=1) >= D / 2)
omega = np.where(cut, 1.0, rng.uniform(0, 1, meso.n_facets) * (rng.random(meso.n_facets) < 0.05))
check = SeparationBound(network, pulled, nominal_stress_weights(meso), 1.0,
                        SolverOptions(factor_precision=precision))
network.pattern  # built once for the run, not part of a check
with open("/proc/self/statm") as f:
    before = int(f.read().split()[1]) * resource.getpagesize() / 1e9
walls, bounds = [], []
for _ in range(repeat):
    start = time.perf_counter()
    bounds.append(check.static_stiffness_bound(omega, pulled))
    walls.append(time.perf_counter() - start)
peak = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss * 1024 / 1e9
print("RESULT " + json.dumps({
    "size_um": D * 1e6, "precision": precision, "n_bodies": meso.n_bodies,
    "n_facets": meso.n_facets, "wall_s": walls, "median_wall_s": statistics.median(walls),
    "solves_per_check": check.counts.solves / repeat,
    "factor_s_per_check": check.counts.factor_seconds / repeat,
    "rss_before_gb": before, "peak_rss_gb": peak, "bound_n_per_m": bounds[-1]}))
"""


PHASES = r"""
import json, resource, sys, time
import numpy as np
from ratescale.discrete.bounds import SeparationBound
from ratescale.discrete.kinematics import nominal_stress_weights
from ratescale.discrete.loading import loading
from ratescale.discrete.network import Network
from ratescale.discrete.newmark import Newmark
from ratescale.discrete.options import SolverOptions
from ratescale.discrete.realization import build_realization

D, seed = float(sys.argv[1]), int(sys.argv[2])
rows = []

def phase(name, fn):
    start = time.perf_counter()
    fn()
    with open("/proc/self/statm") as f:
        rss = int(f.read().split()[1]) * resource.getpagesize() / 1e9
    peak = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss * 1024 / 1e9
    rows.append({"phase": name, "wall_s": time.perf_counter() - start, "rss_gb": rss,
                 "peak_rss_gb": peak})

built = {}
phase("specimen and field", lambda: built.update(zip(("meso", "law", "info"),
                                                     build_realization(size=D, seed=seed))))
meso = built["meso"]
dofs, velocity = loading(meso, 1.0)
network = Network(meso, built["law"], dofs, velocity)
phase("strain operator and pattern", lambda: (network.B, network.BT, network.pattern))
implicit = Newmark(network, SolverOptions())
state = network.initial_state()
phase("first implicit step", lambda: implicit.step(state, 2e-6))
n_lo, n_hi = len(meso.on_face["x1_min"]), len(meso.on_face["x1_max"])
check = SeparationBound(network, dofs[n_lo:n_lo + n_hi], nominal_stress_weights(meso), 1.0,
                        SolverOptions(), release_others=implicit.factor.release)
x = meso.nuclei[:, 0][meso.facet_bodies]
cut = (x.min(axis=1) < D / 2) & (x.max(axis=1) >= D / 2)
phase("separation check", lambda: check.static_stiffness_bound(np.where(cut, 1.0, 0.0),
                                                               check.pulled))
phase("step after the check", lambda: implicit.step(state, 2e-6))
print("RESULT " + json.dumps({"size_um": D * 1e6, "n_bodies": meso.n_bodies, "phases": rows}))
"""


def phases(args) -> None:
    cases = []
    for size in args.sizes.split(","):
        case = child_result(PHASES, str(float(size) * 1e-6), str(args.seed))
        cases.append(case)
        for row in case["phases"]:
            print(f"{size:>5} µm  {row['phase']:28}  {row['wall_s']:6.1f} s  "
                  f"resident {row['rss_gb']:.2f} GB  peak {row['peak_rss_gb']:.2f} GB", flush=True)
    print("results:", save("separation_check_phases", {"seed": args.seed, "cases": cases}))


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--sizes", default="800,1600", help="D in µm, comma separated")
    ap.add_argument("--precisions", default="single,double")
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--phases", action="store_true",
                    help="follow one default run's memory through its phases instead")
    args = ap.parse_args()
    if args.phases:
        return phases(args)
    cases = []
    for size in args.sizes.split(","):
        for precision in args.precisions.split(","):
            case = child_result(CHILD, str(float(size) * 1e-6), precision, str(args.repeat),
                          str(args.seed))
            cases.append(case)
            print(f"{size:>5} µm  {precision:6}  check {case['median_wall_s']:6.2f} s "
                  f"(factorisation {case['factor_s_per_check']:.2f} s, "
                  f"{case['solves_per_check']:.0f} solves)  memory {case['rss_before_gb']:.2f} "
                  f"-> peak {case['peak_rss_gb']:.2f} GB  bound {case['bound_n_per_m']:.9g} N/m",
                  flush=True)
    print("results:", save("separation_check", {"seed": args.seed, "repeat": args.repeat,
                                                "cases": cases}))


if __name__ == "__main__":
    main()
