"""Fill and cost of the single-precision PARDISO factor of K_eff under its fill-reducing orderings.

    python benchmarks/bench_ordering.py [--size 800] [--seed 1] [--orderings metis,mmd,vbsr]

K_eff = K(0) + c·M on the free DOFs at the 1/s base step (c = 1/(βΔt0²) = 10¹²), scaled to unit
diagonal as ``linsolve.Factor`` does, is analysed and factorised once per ordering, each in its
own subprocess: ``metis`` (PARDISO's nested dissection, iparm[1] = 2, what the solver uses),
``mmd`` (minimum degree, iparm[1] = 0) and ``vbsr`` (METIS on PARDISO's variable block rows,
iparm[36] = −80). Printed and stored (``results/ordering.json``): the entries of the factor as
PARDISO reports them (iparm[17]; blocks for ``vbsr``), its memory (iparm[14–16], kB), the
analysis and factorisation walls, and the median and the fastest of 15 solves (on a shared
machine the fastest is the least disturbed).
"""

from __future__ import annotations

import argparse

from _common import child_result, save

CHILD = r"""
import json, statistics, sys, time
import numpy as np
import scipy.sparse as sp
from ratescale.discrete import pardiso
from ratescale.discrete.loading import loading
from ratescale.discrete.network import Network
from ratescale.discrete.realization import build_realization

D, seed, ordering = float(sys.argv[1]), int(sys.argv[2]), sys.argv[3]
meso, law, _ = build_realization(size=D, seed=seed)
dofs, velocity = loading(meso, 1.0)
network = Network(meso, law, dofs, velocity)
A = network.matrix(network.stiffness_weights(None), 1e12).tocsc()
scale = sp.diags(1.0 / np.sqrt(A.diagonal()))
upper = sp.triu(scale @ A @ scale).tocsr()
upper.sort_indices()
SETTINGS = {"metis": {}, "mmd": {1: 0}, "vbsr": {36: -80}}


class Factor(pardiso.SymmetricFactor):
    # SymmetricFactor's set-up with the ordering's iparm entries and the fill reported (iparm[17]).
    def __init__(self, indptr, indices):
        self._lib = pardiso.library()
        self.n = int(indptr.size - 1)
        self.dtype = np.float32
        self._indptr = np.ascontiguousarray(indptr, dtype=np.int32)
        self._indices = np.ascontiguousarray(indices, dtype=np.int32)
        self._data = np.zeros(self._indices.size, self.dtype)
        self._handle = np.zeros(64, np.int64)
        iparm = np.zeros(64, np.int32)
        iparm[[0, 1, 9, 17, 27, 34]] = [1, 2, 13, -1, 1, 1]
        for key, value in SETTINGS[ordering].items():
            iparm[key] = value
        self._iparm = iparm
        self._live = False
        self._call(11)
        self._live = True


start = time.perf_counter()
factor = Factor(upper.indptr, upper.indices)
analysis = time.perf_counter() - start
factor.values[:] = upper.data
start = time.perf_counter()
factor.factor()
factorisation = time.perf_counter() - start
b = np.random.default_rng(0).standard_normal(factor.n)
solves = []
for _ in range(15):
    start = time.perf_counter()
    factor.solve(b)
    solves.append(time.perf_counter() - start)
p = factor._iparm
print("RESULT " + json.dumps({
    "ordering": ordering, "n": factor.n, "factor_entries": int(p[17]),
    "memory_kb": {"analysis_peak": int(p[14]), "permanent": int(p[15]),
                  "factorisation": int(p[16])},
    "analysis_s": analysis, "factorisation_s": factorisation,
    "median_solve_s": statistics.median(solves), "fastest_solve_s": min(solves)}))
"""


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--size", type=float, default=800.0, help="D in µm")
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--orderings", default="metis,mmd,vbsr")
    args = ap.parse_args()
    cases = []
    for ordering in args.orderings.split(","):
        case = child_result(CHILD, str(args.size * 1e-6), str(args.seed), ordering)
        cases.append(case)
        print(f"{ordering:6} factor entries {case['factor_entries']:>11,}  analysis "
              f"{case['analysis_s']:.2f} s  factorisation {case['factorisation_s']:.2f} s  "
              f"solve {1e3 * case['median_solve_s']:.0f} ms "
              f"(fastest {1e3 * case['fastest_solve_s']:.0f})", flush=True)
    print("results:", save("ordering", {"size_um": args.size, "seed": args.seed,
                                        "cases": cases}))


if __name__ == "__main__":
    main()
