"""Cost of one separation check (``bounds.SeparationBound.static_response``): its factorisation,
its solves and the memory it adds, with a single- or a double-precision factor.

    python benchmarks/bench_separation_check.py [--sizes 800,1600] [--precisions single,double]
                                                [--repeat 3] [--seed 1]

Each size and precision runs in its own subprocess: the specimen of ``seed`` (the default
material and field), a damage state like that of a separated 1/s run (every facet across the
mid-plane x1 = D/2 broken, 5 % of the others at ω uniform in [0, 1)), then ``--repeat`` checks.
Printed and stored (``results/separation_check.json``): the median wall of a check, its solves,
the resident memory before the checks and the process's peak, both in GB (``ru_maxrss``), and
the bound itself, which must agree between the precisions.
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys

from _common import save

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


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--sizes", default="800,1600", help="D in µm, comma separated")
    ap.add_argument("--precisions", default="single,double")
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--seed", type=int, default=1)
    args = ap.parse_args()
    cases = []
    for size in args.sizes.split(","):
        for precision in args.precisions.split(","):
            done = subprocess.run([sys.executable, "-c", CHILD, str(float(size) * 1e-6),
                                   precision, str(args.repeat), str(args.seed)],
                                  capture_output=True, text=True)
            lines = [ln for ln in done.stdout.splitlines() if ln.startswith("RESULT ")]
            if done.returncode != 0 or not lines:
                raise SystemExit(f"{size} µm, {precision}: {done.stderr.strip()[-400:]}")
            case = json.loads(lines[0][len("RESULT "):])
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
