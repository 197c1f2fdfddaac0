"""The separation stop against the spec's stop rule: same σ_N, nothing missed, time saved.

Every realization runs twice, with ``stop_separated`` (default) and without it (spec §9
resolution 4 alone). Reported per run: both stop reasons, both σ_N (they must be equal: the runs
are identical up to the separated stop), the largest σ_a of the full run after the separated
stop divided by σ_N (the bound says it stays below ``stop_drop`` = 0.5 in statics), and the steps
and wall time of both. Writes ``benchmarks/results/validate_separation.json``.

    python benchmarks/validate_separation.py [--sizes 100,200] [--rates 1,1e4] [--seeds 3]
"""

from __future__ import annotations

import argparse

import numpy as np

from _common import save


def main() -> None:
    from ratescale.discrete.options import SolverOptions
    from ratescale.discrete.realization import simulate_realization

    ap = argparse.ArgumentParser()
    ap.add_argument("--sizes", default="100,200", help="D in µm, comma-separated")
    ap.add_argument("--rates", default="1,1e4", help="strain rates in 1/s, comma-separated")
    ap.add_argument("--seeds", type=int, default=3, help="seeds 0 .. n-1")
    args = ap.parse_args()
    rows = []
    for size in (float(x) for x in args.sizes.split(",")):
        for rate in (float(x) for x in args.rates.split(",")):
            for seed in range(args.seeds):
                runs = [simulate_realization(size=size * 1e-6, strain_rate=rate, seed=seed,
                                             options=SolverOptions(stop_separated=flag))
                        for flag in (True, False)]
                short, full = (r.summary() for r in runs)
                t_stop = runs[0].curves()["time_s"][-1]
                c = runs[1].curves()
                later = c["time_s"] > t_stop
                after = (float(np.max(c["stress_pa"][later])) / full["nominal_strength_pa"]
                         if later.any() else None)
                row = dict(size_um=size, rate=rate, seed=seed,
                           reason=short["stop_reason"], reason_full=full["stop_reason"],
                           sigma_n_pa=short["nominal_strength_pa"],
                           sigma_n_full_pa=full["nominal_strength_pa"],
                           max_after_stop_over_sigma_n=after,
                           steps=short["steps"], steps_full=full["steps"],
                           wall_s=short["wall_s"], wall_full_s=full["wall_s"])
                rows.append(row)
                print(f"{size:5.0f} µm {rate:7.0e}/s seed {seed}: {row['reason']:9s} / "
                      f"{row['reason_full']:9s} σ_N {short['nominal_strength_pa'] / 1e6:7.3f} "
                      f"/ {full['nominal_strength_pa'] / 1e6:7.3f} MPa, later max "
                      f"{'-' if after is None else f'{after:.3f}'} σ_N, steps {row['steps']} / "
                      f"{row['steps_full']}, {row['wall_s']:6.1f} / {row['wall_full_s']:6.1f} s",
                      flush=True)
    same = all(r["sigma_n_pa"] == r["sigma_n_full_pa"] for r in rows)
    later = [r["max_after_stop_over_sigma_n"] for r in rows
             if r["max_after_stop_over_sigma_n"] is not None]
    summary = dict(runs=len(rows), separated=sum(r["reason"] == "separated" for r in rows),
                   sigma_n_identical=same,
                   worst_later_max_over_sigma_n=max(later) if later else None,
                   wall_s=sum(r["wall_s"] for r in rows),
                   wall_full_s=sum(r["wall_full_s"] for r in rows))
    print(summary)
    save("validate_separation", dict(summary=summary, rows=rows))


if __name__ == "__main__":
    main()
