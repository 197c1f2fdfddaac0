"""Specimen set-up of one campaign task: ``build_realization`` timed as geometry and field.

``ratescale.discrete.realization.build_realization(size=(D, D, 10 µm), seed=s, l_min=6 µm)`` is
what a campaign task runs before its simulation: RSA nuclei, Voronoi cells, facets and mass
matrices (``meso.geometry.generate``), then the Gauss–Weibull field on the facet centroids
(``meso.fields.sample``), then the facet law. This script times each call with both clocks
(wall and process CPU) by wrapping ``generate`` and ``sample`` for the duration of the call, so
the split is that of the very call a task makes. One thread for BLAS and numba, as campaign
workers run (the variables are set before numpy is imported).

For each size: ``--repeats`` (default 3) realizations with seeds 0, 1, 2, … after one
untimed warm-up at 50 µm (imports, numba cache, the marginal's solve); the table gives the
medians, and the fit gives the exponent p of time ∝ bodies^p over the sizes.

    python benchmarks/bench_setup.py [--sizes 200,400,800] [--large] [--repeats 3]
                                     [--tessellation voro++|qhull] [--tag TEXT] [--note TEXT]

``--large`` adds 1.6 mm (123–125k bodies). ``--tessellation`` picks the Voronoi backend
(``meso.geometry.TESSELLATIONS``, through $RATESCALE_TESSELLATION; default the package's);
code without that option (before the voro++ backend) is timed as it is. Results go to
``benchmarks/results/setup_<UTC date>[_<tag>].json`` with the command, machine and load
average. Say in ``--note`` whether other work shared the machine.
"""

from __future__ import annotations

import os

for _var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS", "NUMBA_NUM_THREADS"):
    os.environ.setdefault(_var, "1")

import argparse  # noqa: E402
import contextlib  # noqa: E402
import datetime  # noqa: E402
import statistics  # noqa: E402
import sys  # noqa: E402
import time  # noqa: E402

import numpy as np  # noqa: E402

from _common import save  # noqa: E402

UM = 1e-6
THICKNESS = 10e-6
L_MIN = 6e-6


class _Clock:
    """Accumulated wall and CPU seconds of the wrapped calls."""

    def __init__(self):
        self.wall = 0.0
        self.cpu = 0.0

    def wrap(self, fn):
        def timed(*args, **kwargs):
            w, c = time.perf_counter(), time.process_time()
            try:
                return fn(*args, **kwargs)
            finally:
                self.wall += time.perf_counter() - w
                self.cpu += time.process_time() - c
        return timed


@contextlib.contextmanager
def _timed(module, name: str, clock: _Clock):
    original = getattr(module, name)
    setattr(module, name, clock.wrap(original))
    try:
        yield
    finally:
        setattr(module, name, original)


def one_setup(size_um: float, seed: int) -> dict:
    """Build one realization; wall and CPU seconds of geometry, field and the whole call."""
    from ratescale.discrete.realization import build_realization
    from ratescale.meso import fields, geometry

    geo, fld = _Clock(), _Clock()
    with _timed(geometry, "generate", geo), _timed(fields, "sample", fld):
        w, c = time.perf_counter(), time.process_time()
        meso, law, info = build_realization(size=(size_um * UM, size_um * UM, THICKNESS),
                                            seed=seed, l_min=L_MIN)
        wall, cpu = time.perf_counter() - w, time.process_time() - c
    return {"seed": seed, "bodies": meso.n_bodies, "facets": meso.n_facets,
            "field_modes": info.get("field_modes"),
            "tessellation": meso.generation.get("tessellation", "qhull (code without the option)"),
            "geometry_s": geo.wall, "field_s": fld.wall, "total_s": wall,
            "geometry_cpu_s": geo.cpu, "field_cpu_s": fld.cpu, "total_cpu_s": cpu}


def _slope(bodies, seconds) -> float | None:
    if len(bodies) < 2:
        return None
    return float(np.polyfit(np.log(bodies), np.log(seconds), 1)[0])


def main(argv: list[str]) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--sizes", default="200,400,800", help="D in µm, comma-separated")
    ap.add_argument("--large", action="store_true", help="add 1600 µm")
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--tessellation", default=None)
    ap.add_argument("--tag", default="")
    ap.add_argument("--note", default="")
    args = ap.parse_args(argv)
    sizes = [float(s) for s in args.sizes.split(",") if s]
    if args.large:
        sizes.append(1600.0)

    if args.tessellation:
        os.environ["RATESCALE_TESSELLATION"] = args.tessellation  # read by meso.geometry
    from ratescale.meso import fields

    one_setup(50.0, 0)  # imports, numba cache, the marginal
    fields.marginal(fields.FieldSpec())
    rows = []
    print(f"{'D (um)':>7} {'bodies':>7} {'facets':>8} {'geometry (s)':>13} {'field (s)':>10} "
          f"{'total (s)':>10} {'total CPU (s)':>14}  backend")
    for d in sizes:
        runs = [one_setup(d, seed) for seed in range(args.repeats)]
        med = {k: statistics.median(r[k] for r in runs)
               for k in ("bodies", "facets", "geometry_s", "field_s", "total_s",
                         "geometry_cpu_s", "field_cpu_s", "total_cpu_s")}
        row = {"size_um": d, "repeats": args.repeats, "median": med, "runs": runs,
               "tessellation": runs[0]["tessellation"]}
        rows.append(row)
        print(f"{d:7.0f} {med['bodies']:7.0f} {med['facets']:8.0f} {med['geometry_s']:13.2f} "
              f"{med['field_s']:10.2f} {med['total_s']:10.2f} {med['total_cpu_s']:14.2f}  "
              f"{row['tessellation']}", flush=True)
    bodies = [r["median"]["bodies"] for r in rows]
    fits = {key: _slope(bodies, [r["median"][key] for r in rows])
            for key in ("geometry_s", "field_s", "total_s", "total_cpu_s")}
    print("exponent p of time ∝ bodies^p: " +
          ", ".join(f"{k} {v:.2f}" for k, v in fits.items() if v is not None))
    print(f"load average {os.getloadavg()[0]:.2f}")
    date = datetime.datetime.now(datetime.timezone.utc).date().isoformat()
    name = f"setup_{date}" + (f"_{args.tag}" if args.tag else "")
    path = save(name, {"l_min_um": L_MIN / UM, "thickness_um": THICKNESS / UM,
                       "threads": 1, "tessellation_option": args.tessellation,
                       "rows": rows, "exponent_vs_bodies": fits,
                       "targets_total_s": {"800": 4.0, "1600": 16.0},
                       "note": args.note or "medians"})
    print(f"wrote {path}")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
