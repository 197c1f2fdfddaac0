"""σ_N and cost of the quasi-static path to the peak against today's ``auto``, seed by seed.

Each seed's specimen is built once and run twice, with ``integrator="auto"`` and
``integrator="quasistatic"`` (one thread each; ``--jobs 2`` runs two seeds at a time, so the
walls then include the other run's load). Writes
``benchmarks/results/quasistatic_<date>_<size>um_<rate>.json`` with every run and the summary:
mean relative difference of σ_N with its 95 % t interval, the largest |difference|, the
hand-over strain against the strain at the peak, and the walls.

    python benchmarks/validate_quasistatic.py --size 200 --seeds 1-20 --jobs 2
    python benchmarks/validate_quasistatic.py --size 800 --seeds 1-3 --jobs 2
    python benchmarks/validate_quasistatic.py --size 200 --seeds 1-20 --null   # auto vs auto
"""

from __future__ import annotations

import os

for _name in ("OMP_NUM_THREADS", "MKL_NUM_THREADS", "OPENBLAS_NUM_THREADS", "NUMBA_NUM_THREADS"):
    os.environ[_name] = "1"

import argparse  # noqa: E402
import datetime  # noqa: E402
import multiprocessing  # noqa: E402
import time  # noqa: E402

import numpy as np  # noqa: E402
import scipy.stats  # noqa: E402

from _common import save  # noqa: E402


def _seeds(text: str) -> list[int]:
    if "-" in text:
        first, last = text.split("-")
        return list(range(int(first), int(last) + 1))
    return [int(s) for s in text.split(",")]


def one_seed(job: tuple[float, float, int, bool]) -> dict:
    size_um, rate, seed, null = job
    from ratescale.discrete.options import SolverOptions
    from ratescale.discrete.realization import build_realization
    from ratescale.discrete.simulate import simulate

    meso, law, _ = build_realization(size=size_um * 1e-6, seed=seed, thickness=10e-6,
                                     l_min=6e-6)
    row = {"seed": seed, "n_bodies": int(meso.n_bodies)}
    # The null comparison puts "auto" again at a rate 1e-12 higher in the second entry: a
    # last-bit change of every step's time, to show how far auto's own σ_N moves by rounding.
    second = ("auto", rate * (1 + 1e-12)) if null else ("quasistatic", rate)
    for key, (integrator, run_rate) in (("auto", ("auto", rate)), ("quasistatic", second)):
        start = time.perf_counter()
        result = simulate(meso, law, run_rate, SolverOptions(integrator=integrator,
                                                             blas_threads=1))
        info = result.summary()
        row[key] = {
            "sigma_n_pa": float(result.nominal_strength), "wall_s": time.perf_counter() - start,
            "strain_at_peak": float(info["strain_at_peak"]), "steps": info["steps"],
            "iterations": info["iterations"], "factorizations": info["factorizations"],
            "explicit_steps": info["explicit_steps"], "stop_reason": info["stop_reason"],
            "integrator": info["integrator"], "quasistatic_steps": info["quasistatic_steps"],
            "quasistatic_jumps": info["quasistatic_jumps"],
            "handover_strain": float(info["handover_time_s"]) * rate}
    row["relative_difference"] = (row["quasistatic"]["sigma_n_pa"] / row["auto"]["sigma_n_pa"]
                                  - 1.0)
    print(f"seed {seed}: auto {row['auto']['sigma_n_pa'] / 1e6:.3f} MPa "
          f"{row['auto']['wall_s']:.1f} s, quasistatic {row['quasistatic']['sigma_n_pa'] / 1e6:.3f}"
          f" MPa {row['quasistatic']['wall_s']:.1f} s ({100 * row['relative_difference']:+.3f} %),"
          f" hand-over at {row['quasistatic']['handover_strain'] / row['auto']['strain_at_peak']:.2f}"
          " of the peak strain", flush=True)
    return row


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--size", type=float, default=200.0, help="D in µm")
    ap.add_argument("--rate", type=float, default=1.0)
    ap.add_argument("--seeds", default="1-20", help="'1-20' or '1,4,7'")
    ap.add_argument("--jobs", type=int, default=1)
    ap.add_argument("--null", action="store_true",
                    help="compare auto with auto at the rate times 1 + 1e-12 instead (what "
                         "rounding alone moves); the 'quasistatic' entries are that run")
    args = ap.parse_args()
    jobs = [(args.size, args.rate, s, args.null) for s in _seeds(args.seeds)]
    if args.jobs > 1:
        with multiprocessing.get_context("spawn").Pool(args.jobs) as pool:
            rows = pool.map(one_seed, jobs, chunksize=1)
    else:
        rows = [one_seed(job) for job in jobs]
    diff = np.array([r["relative_difference"] for r in rows])
    n = diff.size
    half = (scipy.stats.t.ppf(0.975, n - 1) * diff.std(ddof=1) / np.sqrt(n)) if n > 1 else np.nan
    walls = {k: float(np.median([r[k]["wall_s"] for r in rows])) for k in ("auto", "quasistatic")}
    summary = {
        "n": n, "mean_relative_difference": float(diff.mean()),
        "ci95": [float(diff.mean() - half), float(diff.mean() + half)],
        "max_abs_relative_difference": float(np.max(np.abs(diff))),
        "within_0.5_percent": int(np.sum(np.abs(diff) <= 5e-3)),
        "median_wall_s": walls,
        "median_handover_over_peak_strain": float(np.median(
            [r["quasistatic"]["handover_strain"] / r["auto"]["strain_at_peak"] for r in rows])),
        "jobs": args.jobs, "null": args.null,
    }
    print(summary)
    date = datetime.date.today().isoformat()
    save(f"quasistatic_{date}_{args.size:g}um_{args.rate:g}{'_null' if args.null else ''}",
         {"size_um": args.size, "rate_per_s": args.rate, "summary": summary, "runs": rows})


if __name__ == "__main__":
    main()
