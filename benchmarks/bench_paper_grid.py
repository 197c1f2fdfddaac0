"""Measured cost of the paper's grid: one realization of each of its 50 cells.

Runs ``campaigns/paper.toml`` as it is (sizes, rates, material, field, solver defaults, root
seed) but with ``--realizations`` per cell (default 1) into a scratch store, through the
project's own campaign runner (one realization per worker process, one thread each). Reports the
task CPU and wall seconds per cell (geometry, field and simulation: the whole task), the sum over
the grid, and the total for the paper's 70 realizations per cell with its hours on this machine
with ``--workers`` workers. Writes ``benchmarks/results/paper_grid.json``; the store is resumable
(rerun the same command to finish an interrupted measurement).

    python benchmarks/bench_paper_grid.py [--workers 2] [--realizations 1] [--store DIR]
"""

from __future__ import annotations

import argparse
import pathlib
import subprocess
import sys
import time
import tomllib

import numpy as np

from _common import save

ROOT = pathlib.Path(__file__).resolve().parent.parent


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--realizations", type=int, default=1)
    ap.add_argument("--store", default=str(ROOT / "benchmarks" / "out" / "paper_grid"))
    args = ap.parse_args()
    spec_text = (ROOT / "campaigns" / "paper.toml").read_text()
    spec = tomllib.loads(spec_text)
    store = pathlib.Path(args.store).resolve()
    store.parent.mkdir(parents=True, exist_ok=True)
    lines = []
    for line in spec_text.splitlines():
        if line.startswith("realizations"):
            line = f"realizations = {args.realizations}"
        elif line.startswith("store"):
            line = f'store = "{store.as_posix()}"'
        lines.append(line)
    scratch = store.parent / "paper_grid.toml"
    scratch.write_text("\n".join(lines) + "\n")
    start = time.perf_counter()
    rc = subprocess.call([str(pathlib.Path(sys.executable).parent / "ratescale"), "campaign",
                          "run", str(scratch), "--workers", str(args.workers)])
    wall = time.perf_counter() - start

    from ratescale.campaign.store import open_store

    table = open_store(store).table()
    sizes = [float(s) for s in np.unique(table["size_m"])]
    rates = [float(r) for r in np.unique(table["rate_per_s"])]
    cells, failed = [], []
    for d in sizes:
        for r in rates:
            sel = (table["size_m"] == d) & (table["rate_per_s"] == r)
            done = sel & (table["status"] == "done")
            failed += [str(t) for t in table["task_id"][sel & (table["status"] != "done")]]
            cells.append(dict(size_um=d * 1e6, rate=r, tasks=int(done.sum()),
                              task_cpu_s=float(np.mean(table["task_cpu_s"][done])) if done.any() else None,
                              task_wall_s=float(np.mean(table["task_wall_s"][done])) if done.any() else None,
                              simulate_wall_s=float(np.mean(table["wall_s"][done])) if done.any() else None,
                              integrator=str(table["integrator"][done][0]) if done.any() else ""))
    per_realization = sum(c["task_cpu_s"] or 0.0 for c in cells)
    full = 70 * per_realization / 3600
    print("\n| D | " + " | ".join(f"{r:g}/s" for r in rates) + " |")
    print("|---|" + "---|" * len(rates))
    for d in sizes:
        row = [c for c in cells if c["size_um"] == d * 1e6]
        print(f"| {d * 1e6:g} µm | " + " | ".join(
            "–" if c["task_cpu_s"] is None else f"{c['task_cpu_s']:.1f}" for c in row) + " |")
    print(f"\none realization of every cell: {per_realization:.0f} CPU-s; 70 realizations: "
          f"{full:.2f} core-hours = {full / args.workers:.2f} h on {args.workers} workers; "
          f"campaign wall {wall:.0f} s; failed: {failed or 'none'}")
    save("paper_grid", dict(workers=args.workers, realizations=args.realizations,
                            campaign_rc=rc, campaign_wall_s=wall, cells=cells, failed=failed,
                            cpu_s_per_realization_of_every_cell=per_realization,
                            core_hours_for_70=full, hours_for_70_on_workers=full / args.workers))


if __name__ == "__main__":
    main()
