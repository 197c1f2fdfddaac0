"""Rerun tasks of the shipped paper grid with the current code and compare their cost.

Each task is rebuilt from the store's spec and its record's seed (``make_tasks``) and run in
this process, one after the other, by the campaign's own ``execute_task`` (geometry, field and
simulation, one thread), whose ``cpu_s`` is what the records hold as ``task_cpu_s``. Printed and saved per task: process CPU seconds now and in the record, their
ratio, σ_N, steps, iterations and factorisations now and then, and the stop reasons; then the
sums and the ratio of the sums. Run two of these side by side to reproduce the grid's two
workers (the records were computed that way). Writes ``benchmarks/results/NAME.json``.

    python benchmarks/rerun_grid_tasks.py d04-r00-n00002 d04-r00-n00004 [--name rerun_grid_tasks]
"""

from __future__ import annotations

import argparse
import pathlib

from _common import save

ROOT = pathlib.Path(__file__).resolve().parent.parent
COUNTERS = ("steps", "iterations", "factorizations")


def main() -> None:
    from ratescale.campaign.store import open_store
    from ratescale.campaign.tasks import execute_task, make_tasks, simulation_parameters

    ap = argparse.ArgumentParser()
    ap.add_argument("task_ids", nargs="+", help="e.g. d04-r00-n00002 (size, rate, realization)")
    ap.add_argument("--store", default=str(ROOT / "validation" / "paper" / "store"))
    ap.add_argument("--name", default="rerun_grid_tasks")
    args = ap.parse_args()
    store = open_store(pathlib.Path(args.store))
    tasks = {t.task_id: t for t in make_tasks(store.spec)}
    table = store.table()
    row_of = {str(x): k for k, x in enumerate(table["task_id"])}
    unknown = [t for t in args.task_ids if t not in tasks or t not in row_of]
    if unknown:
        raise SystemExit(f"no record for {', '.join(unknown)} in {args.store}")
    params = simulation_parameters(store.spec)
    rows = []
    for tid in args.task_ids:
        k = row_of[tid]
        outcome = execute_task(tasks[tid], params)
        if not outcome.ok:
            raise SystemExit(f"{tid} failed: {outcome.error}")
        now, cpu = outcome.summary, outcome.cpu_s
        then = {name: table[name][k] for name in
                ("task_cpu_s", "nominal_strength_pa", "stop_reason") + COUNTERS}
        row = {"task_id": tid, "cpu_s": cpu, "record_cpu_s": float(then["task_cpu_s"]),
               "ratio": cpu / float(then["task_cpu_s"]),
               "sigma_n_pa": float(now["nominal_strength_pa"]),
               "record_sigma_n_pa": float(then["nominal_strength_pa"]),
               "stop_reason": now["stop_reason"], "record_stop_reason": str(then["stop_reason"])}
        for name in COUNTERS:
            row[name], row[f"record_{name}"] = int(now[name]), int(then[name])
        rows.append(row)
        print(f"{tid}: CPU {cpu:.1f} s (record {row['record_cpu_s']:.1f} s, ×{row['ratio']:.3f}), "
              f"σ_N {row['sigma_n_pa'] / 1e6:.4f} MPa (record {row['record_sigma_n_pa'] / 1e6:.4f}), "
              + ", ".join(f"{n} {row[n]} ({row['record_' + n]})" for n in COUNTERS), flush=True)
    total, recorded = sum(r["cpu_s"] for r in rows), sum(r["record_cpu_s"] for r in rows)
    print(f"all: CPU {total:.1f} s against {recorded:.1f} s recorded, ×{total / recorded:.3f}")
    path = save(args.name, {"store": args.store, "tasks": rows, "cpu_s": total,
                            "record_cpu_s": recorded, "ratio": total / recorded})
    print(f"wrote {path}")


if __name__ == "__main__":
    main()
