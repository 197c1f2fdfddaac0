"""Campaign machinery: per-task overhead, 1 vs 2 workers, demo wall time.

    python benchmarks/bench_campaign.py            # everything (runs campaigns/demo.toml: minutes)
    python benchmarks/bench_campaign.py --no-demo  # skip the demo campaign

Medians; the load average at the start is printed with the table (and the one at the end is
stored with the results). Writes ``benchmarks/results/campaign.json``.

What is measured
----------------
* ``driver_overhead_s``: per-task cost of the machinery alone (transport of the task and of a
  result with the arrays of a real 50 µm result, checksums, atomic writes with fsync, log),
  from campaigns of null tasks: (wall(N) − wall(1)) / (N − 1), 1 worker.
* ``task_s_50um``: median worker time of a real 50 µm simulation (rate 1e4 /s).
* ``overhead_fraction``: driver_overhead_s / task_s_50um (target ≤ 2 %), and the
  end-to-end fraction (campaign wall − Σ task time) / Σ task time of a 1-worker campaign of
  real 50 µm tasks, which also carries the worker start-up (spawn, imports, numba cache load).
* ``speedup_2_workers``: wall(1 worker) / wall(2 workers) for the same real 50 µm tasks; next
  to it the same ratio for pure-CPU tasks through the pool, and for two plain processes
  started by hand (``raw_two_process_ratio``): on a machine shared with other work the last one
  is the ceiling, and the pool's ratio is judged against it.
* ``demo_wall_s``: ``campaigns/demo.toml`` with 2 workers, from an empty store.

The cost of the paper grid is measured, not extrapolated: ``benchmarks/bench_paper_grid.py``
(one realization per cell) or the grid's own store (``docs/campaign.md``).
"""

from __future__ import annotations

import argparse
import os
import pathlib
import statistics
import sys
import tempfile
import time

import numpy as np

sys.path.insert(0, str(pathlib.Path(__file__).resolve().parent))
from _common import save  # noqa: E402

from ratescale.campaign.runner import run_campaign  # noqa: E402
from ratescale.campaign.spec import load_spec, spec_from_mapping  # noqa: E402
from ratescale.campaign.store import open_store  # noqa: E402

ROOT = pathlib.Path(__file__).resolve().parents[1]


class _Arrays:
    """A result made of given arrays (the shapes of a real one) with trivial cost."""

    def __init__(self, summary, curves, fields):
        self._s, self._c, self._f = summary, curves, fields

    def summary(self):
        return dict(self._s)

    def curves(self):
        return self._c

    def fields(self):
        return self._f


def null_task(task, params):
    """Returns arrays shaped like a real 50 µm result (sizes passed in the raw solver table)."""
    shapes = params["solver"]
    n_steps, n_facets = shapes["n_steps"], shapes["n_facets"]
    rng = np.random.default_rng(task.seed)
    curves = {name: rng.standard_normal(n_steps) for name in shapes["curve_names"]}
    fields = {"facet_centroid": rng.standard_normal((n_facets, 3)),
              "damage_at_peak": rng.random(n_facets), "damage_final": rng.random(n_facets)}
    summary = {"nominal_strength_pa": float(curves[shapes["curve_names"][0]].max()),
               "n_facets": n_facets, "wall_s": 0.0}
    return _Arrays(summary, curves, fields)


class _Empty:
    def summary(self):
        return {"nominal_strength_pa": 1.0}

    def curves(self):
        return {"strain": np.zeros(1)}

    def fields(self):
        return {}


def busy_task(task, params):
    """Pure-Python CPU work of ``params["solver"]["cpu_s"]`` seconds (no BLAS, no I/O)."""
    start = time.process_time()
    while time.process_time() - start < params["solver"]["cpu_s"]:
        sum(range(1000))
    return _Empty()


_BUSY = "import time\nc=time.process_time()\nwhile time.process_time()-c<{}: sum(range(1000))\n"


def raw_parallel_ratio(cpu_s: float = 3.0) -> float:
    """Throughput of 2 concurrent plain processes / 1 process: what the machine offers now."""
    import subprocess

    def wall(n: int) -> float:
        start = time.perf_counter()
        procs = [subprocess.Popen([sys.executable, "-c", _BUSY.format(cpu_s)]) for _ in range(n)]
        for proc in procs:
            proc.wait()
        return time.perf_counter() - start

    return 2 * wall(1) / wall(2)


def pool_busy_ratio(tmp: pathlib.Path, n_tasks: int = 16, cpu_s: float = 0.5) -> float:
    """Same ratio for the campaign pool (2 workers vs 1) with pure CPU tasks."""
    walls = {}
    for workers in (1, 2):
        spec = _spec(tmp / f"busy-{workers}", sizes=["50um"], rates=[1.0], realizations=n_tasks,
                     solver={"cpu_s": cpu_s}, raw=True)
        walls[workers] = run_campaign(spec, workers=workers, task_fn=busy_task).wall_s
    return walls[1] / walls[2]


def _spec(store, *, sizes, rates, realizations, solver=None, raw=False, root_seed=1):
    data = {"campaign": {"name": "bench", "root_seed": root_seed, "realizations": realizations,
                         "sizes": sizes, "rates": rates, "store": str(store)}}
    if solver is not None:
        data["solver"] = solver
    return spec_from_mapping(data, resolve_sections=not raw)


def _load() -> str:
    try:
        return " ".join(f"{x:.2f}" for x in os.getloadavg())
    except OSError:
        return "?"


def measure_real_50um(tmp: pathlib.Path, n_tasks: int) -> dict:
    """1-worker and 2-worker campaigns of the same real 50 µm tasks."""
    out = {}
    for workers in (1, 2):
        spec = _spec(tmp / f"real-{workers}", sizes=["50um"], rates=[1e4],
                     realizations=n_tasks)
        report = run_campaign(spec, workers=workers)
        table = open_store(spec.store).table()
        ok = table["status"] == "done"
        task_sum = float(np.sum(table["task_wall_s"][ok]))
        out[workers] = {"wall_s": report.wall_s, "task_sum_s": task_sum,
                        "task_median_s": float(np.median(table["task_wall_s"][ok])),
                        "task_cpu_median_s": float(np.median(table["task_cpu_s"][ok])),
                        "failed": report.failed}
        print(f"  real 50 µm × {n_tasks}, {workers} worker(s): wall {report.wall_s:.1f} s, "
              f"Σ task {task_sum:.1f} s, median task {out[workers]['task_median_s']:.2f} s",
              flush=True)
    return out


def measure_driver_overhead(tmp: pathlib.Path, shapes: dict, n_tasks: int, repeat: int) -> float:
    """Per-task machinery cost with null tasks, 1 worker: (wall(N) − wall(1)) / (N − 1)."""
    per_task = []
    for r in range(repeat):
        walls = {}
        for n in (1, n_tasks):
            spec = _spec(tmp / f"null-{r}-{n}", sizes=["50um"], rates=[1e4], realizations=n,
                         solver=shapes, raw=True)
            walls[n] = run_campaign(spec, workers=1, task_fn=null_task).wall_s
        per_task.append((walls[n_tasks] - walls[1]) / (n_tasks - 1))
    return statistics.median(per_task)


def main(argv: list[str]) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--no-demo", action="store_true", help="skip the demo campaign")
    parser.add_argument("--tasks", type=int, default=8, help="real 50 µm tasks per run")
    args = parser.parse_args(argv)
    load = _load()
    print(f"load average at start: {load}", flush=True)
    results: dict = {"load_average_start": load}
    with tempfile.TemporaryDirectory(prefix="bench-campaign-") as tmpdir:
        tmp = pathlib.Path(tmpdir)
        real = measure_real_50um(tmp, args.tasks)
        store = open_store(tmp / "real-1")
        first = store.curves(50e-6, 1e4)[0]
        fields = store.fields(50e-6, 1e4, 0) or {"facet_centroid": np.zeros((450, 3))}
        curve_names = [k for k in first if k not in ("realization", "seed")]
        shapes = {"n_steps": int(first["strain"].size),
                  "n_facets": int(fields["facet_centroid"].shape[0]), "curve_names": curve_names}
        overhead = measure_driver_overhead(tmp, shapes, n_tasks=40, repeat=3)
        task_s = real[1]["task_median_s"]
        end_to_end = (real[1]["wall_s"] - real[1]["task_sum_s"]) / real[1]["task_sum_s"]
        speedup = real[1]["wall_s"] / real[2]["wall_s"]
        raw_ratio = raw_parallel_ratio()
        busy_ratio = pool_busy_ratio(tmp)
        results.update({
            "n_real_tasks": args.tasks, "result_shapes": shapes, "real_50um": real,
            "driver_overhead_s": overhead, "task_s_50um": task_s,
            "overhead_fraction": overhead / task_s, "end_to_end_overhead_fraction": end_to_end,
            "speedup_2_workers": speedup, "raw_two_process_ratio": raw_ratio,
            "pool_busy_ratio": busy_ratio,
        })
        print("\n| quantity | value |\n|---|---|")
        print(f"| median real task, 50 µm, 1e4 /s | {task_s:.2f} s |")
        print(f"| driver overhead per task (null tasks, 1 worker) | {overhead * 1e3:.1f} ms "
              f"= {100 * overhead / task_s:.2f} % of the task |")
        print(f"| end-to-end overhead, {args.tasks} real tasks, 1 worker (incl. start-up) | "
              f"{100 * end_to_end:.1f} % |")
        print(f"| throughput 2 workers / 1 worker, real 50 µm tasks | {speedup:.2f}× |")
        print(f"| same, pure-CPU tasks through the pool | {busy_ratio:.2f}× |")
        print(f"| same, two plain processes (what the machine offers now) | {raw_ratio:.2f}× |",
              flush=True)
        if not args.no_demo:
            demo = load_spec(ROOT / "campaigns" / "demo.toml").with_store(tmp / "demo")
            start = time.perf_counter()
            report = run_campaign(demo, workers=2, progress=False)
            wall = time.perf_counter() - start
            results.update({"demo_wall_s": wall, "demo_tasks": report.ran,
                            "demo_failed": report.failed})
            print(f"| campaigns/demo.toml, 2 workers ({report.ran} tasks, {report.failed} "
                  f"failed) | {wall:.0f} s |")
            table = open_store(tmp / "demo").table()
            cpu = float(np.nansum(table["task_cpu_s"]))
            results["demo_cpu_s"] = cpu
            print(f"| demo: Σ worker CPU time → ideal 2-core wall | {cpu:.0f} core-s → "
                  f"{cpu / 2:.0f} s |")
    path = save("campaign", results)
    print(f"\nwrote {path}")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
