"""Quasi-static (1/s) nominal strength of 50 µm specimens: random field and h = 1.

Compares with the paper (≈ 120 MPa) and the §9 prototype (122 MPa with h = 1, 106–109 MPa with
the random field). Writes ``benchmarks/results/validate_strength.json``.

    python benchmarks/validate_strength.py [--n 10] [--size 50] [--rate 1]
"""

from __future__ import annotations

import argparse
import time

import numpy as np

from _common import save


def main() -> None:
    from ratescale.discrete.realization import simulate_realization

    ap = argparse.ArgumentParser()
    ap.add_argument("--n", type=int, default=10)
    ap.add_argument("--size", type=float, default=50.0, help="D in µm")
    ap.add_argument("--rate", type=float, default=1.0)
    args = ap.parse_args()
    out = {}
    for label, uniform in (("random_field", False), ("uniform_h1", True)):
        rows = []
        for seed in range(args.n):
            t0 = time.perf_counter()
            r = simulate_realization(size=args.size * 1e-6, strain_rate=args.rate, seed=seed,
                                     uniform_field=uniform)
            s = r.summary()
            rows.append(s)
            print(f"{label:13s} seed {seed:2d}: σ_N {s['nominal_strength_pa'] / 1e6:7.2f} MPa, "
                  f"reaction {s['reaction_strength_x1max_pa'] / 1e6:7.2f} MPa, "
                  f"E {s['initial_modulus_pa'] / 1e9:6.1f} GPa, ε_peak {s['strain_at_peak']:.2e}, "
                  f"{time.perf_counter() - t0:5.1f} s", flush=True)
        sn = np.array([s["nominal_strength_pa"] for s in rows])
        out[label] = {
            "mean_pa": float(sn.mean()), "std_pa": float(sn.std(ddof=1)),
            "sem_pa": float(sn.std(ddof=1) / np.sqrt(sn.size)), "values_pa": sn.tolist(),
            "mean_modulus_pa": float(np.mean([s["initial_modulus_pa"] for s in rows])),
            "mean_wall_s": float(np.mean([s["wall_s"] for s in rows])),
        }
        print(f"{label}: mean σ_N = {sn.mean() / 1e6:.2f} ± {sn.std(ddof=1) / np.sqrt(sn.size) / 1e6:.2f}"
              f" MPa (n = {sn.size}, std {sn.std(ddof=1) / 1e6:.2f} MPa)", flush=True)
    save("validate_strength", {"size_um": args.size, "rate_per_s": args.rate, "n": args.n,
                               "paper_mpa": 120, "prototype_h1_mpa": 122,
                               "prototype_random_mpa": [106, 109], **out})


if __name__ == "__main__":
    main()
