"""Small helpers shared by the benchmark scripts: timing medians, machine description, output."""

from __future__ import annotations

import datetime
import json
import os
import pathlib
import platform
import shlex
import statistics
import sys
import time

RESULTS = pathlib.Path(__file__).resolve().parent / "results"


def machine() -> dict:
    """A short description of the machine the numbers come from."""
    cpu = platform.processor() or platform.machine()
    try:
        with open("/proc/cpuinfo") as fh:
            for line in fh:
                if line.startswith("model name"):
                    cpu = line.split(":", 1)[1].strip()
                    break
    except OSError:
        pass
    return {"cpu": cpu, "cores": os.cpu_count(), "python": platform.python_version()}


def run_times(fn, repeat: int = 5, warmup: int = 1) -> list[float]:
    """Wall times of ``fn()`` in seconds, ``repeat`` runs after ``warmup`` untimed ones."""
    for _ in range(warmup):
        fn()
    times = []
    for _ in range(repeat):
        start = time.perf_counter()
        fn()
        times.append(time.perf_counter() - start)
    return times


def median_time(fn, repeat: int = 5, warmup: int = 1) -> float:
    """Median wall time of ``fn()`` in seconds over ``repeat`` runs after ``warmup`` runs."""
    return statistics.median(run_times(fn, repeat, warmup))


def best_time(fn, repeat: int = 15, warmup: int = 1) -> float:
    """Fastest of ``repeat`` runs [s]: on a shared machine the least disturbed one."""
    return min(run_times(fn, repeat, warmup))


def provenance() -> dict:
    """The command line that produced a result, the UTC date and the machine."""
    script = pathlib.Path(sys.argv[0]).name
    command = " ".join(["python", f"benchmarks/{script}", *map(shlex.quote, sys.argv[1:])])
    return {"command": command,
            "date": datetime.datetime.now(datetime.timezone.utc).date().isoformat(),
            "machine": machine(),
            # 1-, 5- and 15-minute load averages when the result is written: on a 2-core
            # machine a value near 2 or above means the timings were taken beside other work.
            "load_average": [round(x, 2) for x in os.getloadavg()]}


def save(name: str, payload: dict) -> pathlib.Path:
    """Write ``payload`` with its command, date and machine to ``results/<name>.json``."""
    RESULTS.mkdir(exist_ok=True)
    path = RESULTS / f"{name}.json"
    path.write_text(json.dumps({**provenance(), **payload}, indent=2, default=float))
    return path


def save_run(path: pathlib.Path, benchmark: str, entry: dict, indent: int = 2) -> None:
    """Put ``entry`` into the results file ``path`` of ``benchmark``, replacing an earlier run of
    the same ``size_um`` (files holding one run per size: a rerun of a size replaces it)."""
    try:
        stored = json.loads(path.read_text())
    except (OSError, ValueError):
        stored = {"benchmark": benchmark, "runs": []}
    stored["runs"] = [r for r in stored["runs"] if r["size_um"] != entry["size_um"]] + [entry]
    RESULTS.mkdir(exist_ok=True)
    path.write_text(json.dumps(stored, indent=indent, default=float))


def specimen_network(D_um: float, seed: int = 1, strain_rate: float = 1.0):
    """The network of one D × D specimen (default material, field and grips) pulled at
    ``strain_rate``, set up as a run sets it up but not run (its mesostructure and law are
    ``network.meso`` and ``network.law``)."""
    from ratescale.discrete.loading import Grips
    from ratescale.discrete.network import Network
    from ratescale.discrete.options import SolverOptions
    from ratescale.discrete.realization import build_realization

    meso, law, _ = build_realization(size=D_um * 1e-6, seed=seed)
    grips = Grips.build(meso, strain_rate, SolverOptions())
    return Network(meso, law, grips.dofs, grips.velocity)


def child_result(code: str, *args: str) -> dict:
    """Run ``python -c code args…`` in a fresh process and return the JSON of its ``RESULT ``
    line; exits with the child's error where it fails or prints none."""
    import subprocess

    done = subprocess.run([sys.executable, "-c", code, *args], capture_output=True, text=True)
    lines = [ln for ln in done.stdout.splitlines() if ln.startswith("RESULT ")]
    if done.returncode != 0 or not lines:
        raise SystemExit(f"{' '.join(args)}: {done.stderr.strip()[-400:]}")
    return json.loads(lines[0][len("RESULT "):])


def parse_option(text: str) -> tuple[str, object]:
    """``--option KEY=VALUE`` of a benchmark: VALUE as JSON (numbers, true/false), else a string."""
    key, sep, value = text.partition("=")
    if not sep:
        raise SystemExit(f"--option {text!r}: expected KEY=VALUE")
    try:
        return key, json.loads(value)
    except json.JSONDecodeError:
        return key, value
