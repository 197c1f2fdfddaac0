"""Would scaling the bodies' rotational inertia lengthen the explicit step?

Selective mass scaling raises the inertia of the modes that set the stability limit 2/ω_max
and leaves the rest; in rigid-body networks those are often rotations of small cells. This
script takes the seed-1 specimen of each size, multiplies every body's rotational mass block
(the 3 × 3 inertia about its nucleus; the coupling to translation kept, so the block stays
positive definite for factors ≥ 1) by each factor and prints 2/ω_max of the intact network
(:meth:`CentralDifference.critical_time_step`, Lanczos). If it barely moves, the highest mode
is translational and rotational scaling cannot cut the explicit sub-steps of a 1/s run.

    python benchmarks/bench_mass_scaling.py [--sizes 200] [--factors 1,3,10,100]

Writes ``benchmarks/results/mass_scaling.json``.
"""

import os

for _var in ("OMP_NUM_THREADS", "MKL_NUM_THREADS", "OPENBLAS_NUM_THREADS", "NUMBA_NUM_THREADS"):
    os.environ[_var] = "1"

import argparse  # noqa: E402

import numpy as np  # noqa: E402

from _common import save, specimen_network  # noqa: E402


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--sizes", default="200", help="D in µm, comma separated")
    ap.add_argument("--factors", default="1,3,10,100", help="rotational inertia factors")
    args = ap.parse_args()
    from ratescale.discrete.explicit import CentralDifference

    rows = []
    for D in (float(s) for s in args.sizes.split(",")):
        network = specimen_network(D)
        intact = network.mass_blocks.copy()
        for factor in (float(f) for f in args.factors.split(",")):
            blocks = intact.copy()
            blocks[:, 3:, 3:] *= factor
            network.mass_blocks = np.ascontiguousarray(blocks)
            dt_crit = CentralDifference(network).critical_time_step()
            rows.append(dict(size_um=D, rotational_factor=factor, dt_crit_s=dt_crit))
            print(f"{D:g} µm, rotational inertia × {factor:g}: 2/ω_max = {dt_crit:.4g} s",
                  flush=True)
    print(f"wrote {save('mass_scaling', dict(rows=rows))}")


if __name__ == "__main__":
    main()
