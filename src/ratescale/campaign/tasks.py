"""Tasks of a campaign and what a worker sends back; free of I/O.

A task is one realization of one (size, rate) cell. :func:`execute_task` runs in the worker
(a local process or a Dask worker): it calls the task function, turns its result into plain
arrays and JSON scalars, captures the task's log lines, and never raises for a failing
simulation — the failure travels back as a :class:`TaskOutcome` with its traceback.
"""

from __future__ import annotations

import contextlib
import dataclasses
import functools
import io
import logging
import math
import os
import pathlib
import platform
import socket
import subprocess
import threading
import time
import traceback
from dataclasses import dataclass
from datetime import datetime, timezone
from typing import Any, Callable, Mapping

import numpy as np

from ratescale.campaign.seeds import task_seed
from ratescale.campaign.spec import CampaignSpec, _thaw
from ratescale.discrete.localisation import localisation_summary

@dataclass(frozen=True)
class Task:
    """One realization of one (size, rate) cell.

    Attributes
    ----------
    task_id : str
        ``"d{size_index:02d}-r{rate_index:02d}-n{realization:05d}"``; also the record's file name.
    size_index, rate_index, realization : int
        Coordinates in the campaign grid.
    size_m : float
        Specimen size D in m.
    rate_per_s : float
        Strain rate in 1/s.
    seed : int
        63-bit seed from :func:`ratescale.campaign.seeds.task_seed`.
    keep_fields : bool
        Whether the record keeps the facet fields (damage maps).
    curve_points : int
        0: the record keeps every step of the curves; n > 0: at most n points of them
        (:func:`thin_curves`), and every array of the record in single precision.
    """

    task_id: str
    size_index: int
    rate_index: int
    realization: int
    size_m: float
    rate_per_s: float
    seed: int
    keep_fields: bool
    curve_points: int = 0


def task_id(size_index: int, rate_index: int, realization: int) -> str:
    """File-name-safe identifier of a task (sorts like its coordinates)."""
    return f"d{size_index:02d}-r{rate_index:02d}-n{realization:05d}"


def make_tasks(spec: CampaignSpec) -> list[Task]:
    """Every task of ``spec`` in grid order (size, rate, realization)."""
    tasks = []
    for i, size in enumerate(spec.sizes):
        for j, rate in enumerate(spec.rates):
            for k in range(spec.realizations):
                keep = (spec.keep_fields == "all" or (spec.keep_fields == "first" and k == 0))
                keep = keep and (spec.field_sizes is None or size in spec.field_sizes)
                tasks.append(Task(task_id(i, j, k), i, j, k, float(size), float(rate),
                                  task_seed(spec.root_seed, i, j, k), keep, spec.curve_points))
    return tasks


def in_rounds(tasks: list[Task]) -> list[Task]:
    """Execution order: realization rounds, the largest specimens first within a round.

    Every cell gets its realization k before any cell gets k + 1, so that a campaign stopped
    part-way (a long grid run in parts) leaves every cell with the same number of
    realizations, give or take one. Within a round the largest specimens (the longest tasks)
    go first and, within a size, the lower rates (more time steps), so that the workers stay
    busy at the end of the round.
    """
    return sorted(tasks, key=lambda t: (t.realization, -t.size_m, t.rate_per_s))


def simulation_parameters(spec: CampaignSpec) -> dict:
    """The picklable, task-independent inputs of the simulation (plain dicts, SI units)."""
    return {
        "thickness": spec.thickness,
        "l_min": spec.l_min,
        "material": _thaw(spec.material),
        "field": _thaw(spec.field),
        "solver": _thaw(spec.solver),
    }


def thin_indices(x: np.ndarray, y: np.ndarray, n: int) -> np.ndarray:
    """Indices of at most ``n`` points of the curve (x, y) that draw it (sorted, unique).

    Evenly spaced in arc length of the curve with both axes scaled to unit range, so that a
    stress drop at nearly constant strain (the snap-back of a quasi-static run, thousands of
    explicit sub-steps) gets as many points as the rise; the first and last points and the
    maximum of y (the peak stress) are always kept.
    """
    x = np.asarray(x, dtype=float)
    y = np.asarray(y, dtype=float)
    m = x.size
    if n < 3:
        raise ValueError(f"at least 3 points are needed to keep the ends and the peak, got {n}")
    if m <= n:
        return np.arange(m)
    finite = np.isfinite(x) & np.isfinite(y)
    if not finite.any():
        return np.unique(np.linspace(0, m - 1, n).round().astype(int))
    peak = int(np.argmax(np.where(finite, y, -np.inf)))
    span_x = float(np.ptp(x[finite])) or 1.0
    span_y = float(np.ptp(y[finite])) or 1.0
    seg = np.hypot(np.diff(x) / span_x, np.diff(y) / span_y)
    arc = np.concatenate([[0.0], np.cumsum(np.nan_to_num(seg, nan=0.0, posinf=0.0))])
    targets = np.linspace(0.0, arc[-1], n - 2)   # with the first, last and peak rows: ≤ n
    picked = np.clip(np.searchsorted(arc, targets), 0, m - 1)
    return np.unique(np.concatenate([picked, [0, m - 1, peak]]))


def thin_curves(curves: Mapping[str, np.ndarray], n: int) -> dict:
    """At most ``n`` rows of the equal-length ``curves``, in single precision (``n = 0``: all).

    The rows are :func:`thin_indices` of the stress–strain curve (``strain``, ``stress_pa``),
    or evenly spaced rows where a curve set has no such pair. The record's scalars (σ_N, the
    strain at peak, energies) come from the full curves; these are for plotting and averaging.
    """
    curves = {k: np.asarray(v) for k, v in curves.items()}
    if n == 0 or not curves:
        return curves
    length = len(next(iter(curves.values())))
    if "strain" in curves and "stress_pa" in curves:
        rows = thin_indices(curves["strain"], curves["stress_pa"], n)
    else:
        rows = np.unique(np.linspace(0, length - 1, min(n, length)).round().astype(int))
    return {k: v[rows].astype(np.float32) if v.dtype.kind == "f" else v[rows]
            for k, v in curves.items()}


def single_precision(fields: Mapping[str, np.ndarray]) -> dict:
    """The facet fields with floating-point arrays in float32 (positions to ~0.1 nm at 1 mm)."""
    return {k: np.asarray(v, dtype=np.float32) if np.asarray(v).dtype.kind == "f"
            else np.asarray(v) for k, v in fields.items()}


class _WithLocalisation:
    """A simulation result whose summary also holds the localisation scalars of its fields."""

    def __init__(self, result, size: float) -> None:
        self._result = result
        self._size = size

    def summary(self) -> dict:
        return {**self._result.summary(),
                **localisation_summary(self._result.fields(), self._size)}

    def curves(self) -> dict:
        return self._result.curves()

    def fields(self) -> dict:
        return self._result.fields()


def simulate_task(task: Task, params: Mapping[str, Any]):
    """Default task function: one discrete simulation with the campaign's parameters.

    The solver is imported here, in the worker, so that the campaign machinery does not
    depend on it at import time. Empty ``material``/``field``/``solver`` tables mean the
    solver's defaults.
    """
    from ratescale.discrete.realization import simulate_realization

    material = field = options = None
    if params["material"]:
        from ratescale.discrete.material import Material

        material = Material.from_mapping(params["material"])
    if params["field"]:
        from ratescale.meso.fields import FieldSpec

        field = FieldSpec.from_mapping(params["field"])
    if params["solver"]:
        from ratescale.discrete.options import SolverOptions

        options = SolverOptions.from_mapping(params["solver"])
    result = simulate_realization(
        size=task.size_m, strain_rate=task.rate_per_s, seed=task.seed,
        thickness=params["thickness"], l_min=params["l_min"], material=material, field=field,
        options=options, progress=_ProgressLog(task.task_id),
    )
    return _WithLocalisation(result, task.size_m)


class _ProgressLog:
    """Solver progress callback → the task's log, one line per tenth of the run."""

    def __init__(self, name: str) -> None:
        self.name = name
        self.next = 0.1
        self.log = logging.getLogger("ratescale.campaign.task")

    def __call__(self, fraction: float, info: str = "") -> None:
        if fraction >= self.next:
            self.log.info("%s: %3.0f %% %s", self.name, 100 * fraction, info)
            while self.next <= fraction:
                self.next += 0.1


@dataclass(frozen=True)
class TaskOutcome:
    """What a worker returns for one task (picklable, plain data).

    Attributes
    ----------
    task : Task
    ok : bool
        True when the task function returned a result.
    summary : dict or None
        ``Result.summary()`` as JSON (non-finite floats as None; nested values kept).
    curves : dict of str to ndarray or None
        1-D arrays (``Result.curves()``).
    fields : dict of str to ndarray or None
        ``Result.fields()`` when ``task.keep_fields``, else None.
    error, traceback : str or None
        ``"Type: message"`` and the formatted traceback of a failure.
    log : str
        Log lines captured while the task ran.
    wall_s : float
        Wall time of the task in the worker, s.
    cpu_s : float
        CPU time of the worker process during the task, s (less sensitive than ``wall_s`` to
        other load on the machine).
    host : str
    pid : int
    started_utc : str
        ISO 8601 start time.
    code : dict
        Where the task ran: :func:`code_provenance` (``commit``, ``cpu_model``).
    """

    task: Task
    ok: bool
    summary: dict | None
    curves: dict | None
    fields: dict | None
    error: str | None
    traceback: str | None
    log: str
    wall_s: float
    cpu_s: float
    host: str
    pid: int
    started_utc: str
    code: Mapping[str, str | None] = dataclasses.field(default_factory=dict)


@functools.cache
def code_provenance() -> dict:
    """The worker's code and processor, once per process: ``commit`` (the checkout's commit,
    12 hex digits, with ``-dirty`` when the package's own source differs from it; None outside
    a git checkout) and ``cpu_model`` (``/proc/cpuinfo``'s "model name", else
    ``platform.processor()``)."""
    source = pathlib.Path(__file__).resolve().parents[1]

    def git(*args):
        done = subprocess.run(["git", "-C", str(source), *args], capture_output=True, text=True,
                              timeout=10)
        return done.stdout.strip() if done.returncode == 0 else None

    try:
        commit = git("rev-parse", "--short=12", "HEAD")
        # Only the package's source decides "dirty": edited docs do not change a record.
        if commit and git("status", "--porcelain", "--", str(source)):
            commit += "-dirty"
    except (OSError, subprocess.SubprocessError):
        commit = None
    cpu = None
    try:
        for line in pathlib.Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                cpu = line.split(":", 1)[1].strip()
                break
    except OSError:
        pass
    return {"commit": commit or None, "cpu_model": cpu or platform.processor() or None}


def _json_value(key: str, value: Any) -> Any:
    """JSON form of a summary entry: scalars as such, non-finite floats as None, nested
    dicts/lists (e.g. the solver options) recursively."""
    if isinstance(value, (bool, np.bool_)):
        return bool(value)
    if isinstance(value, (int, np.integer)):
        return int(value)
    if isinstance(value, (float, np.floating)):
        value = float(value)
        return value if math.isfinite(value) else None
    if value is None or isinstance(value, str):
        return value
    if isinstance(value, Mapping):
        return {str(k): _json_value(f"{key}.{k}", v) for k, v in value.items()}
    if isinstance(value, (list, tuple, np.ndarray)):
        return [_json_value(key, v) for v in (value.tolist() if isinstance(value, np.ndarray)
                                              else value)]
    raise TypeError(f"summary value {key!r} = {value!r} cannot be stored as JSON")


def _arrays(mapping: Mapping[str, Any], what: str) -> dict:
    out = {}
    for key, value in mapping.items():
        if not isinstance(key, str) or not key.isidentifier():
            raise TypeError(f"{what} name {key!r} must be an identifier")
        out[key] = np.asarray(value)
        if out[key].dtype == object:
            raise TypeError(f"{what} {key!r} is not a numeric array")
    return out


class _ThreadLogHandler(logging.Handler):
    """Collects log records of one thread (Dask runs several tasks per process in threads)."""

    def __init__(self, stream: io.StringIO) -> None:
        super().__init__(logging.DEBUG)
        self.stream = stream
        self.thread = threading.get_ident()
        self.setFormatter(logging.Formatter("%(asctime)s %(levelname)s %(name)s: %(message)s"))

    def emit(self, record: logging.LogRecord) -> None:
        if record.thread == self.thread:
            self.stream.write(self.format(record) + "\n")


def execute_task(task: Task, params: Mapping[str, Any],
                 task_fn: Callable[[Task, Mapping[str, Any]], Any] | None = None) -> TaskOutcome:
    """Run one task in a worker and package its outcome; never raises for a failing task.

    Parameters
    ----------
    task : Task
    params : Mapping
        :func:`simulation_parameters` of the campaign.
    task_fn : callable, optional
        ``task_fn(task, params)`` returning an object with ``summary()``, ``curves()`` and
        ``fields()``; default :func:`simulate_task`. Must be picklable (module level).
    """
    task_fn = simulate_task if task_fn is None else task_fn
    buffer = io.StringIO()
    handler = _ThreadLogHandler(buffer)
    root = logging.getLogger()
    old_level = root.level
    root.addHandler(handler)
    if root.level > logging.INFO or root.level == logging.NOTSET:
        root.setLevel(logging.INFO)
    started = datetime.now(timezone.utc).isoformat(timespec="seconds")
    start = time.perf_counter()
    cpu_start = time.process_time()
    summary = curves = fields = None
    error = tb = None
    # stdout of the task goes to its log only where no other task shares the process.
    capture = threading.current_thread() is threading.main_thread()
    try:
        with contextlib.ExitStack() as stack:
            if capture:
                stack.enter_context(contextlib.redirect_stdout(buffer))
                stack.enter_context(contextlib.redirect_stderr(buffer))
            result = task_fn(task, params)
            summary = {str(k): _json_value(str(k), v) for k, v in result.summary().items()}
            curves = _arrays(thin_curves(_arrays(result.curves(), "curve"), task.curve_points),
                             "curve")
            fields = _arrays(result.fields(), "field") if task.keep_fields else None
            if fields is not None and task.curve_points:
                fields = single_precision(fields)
    except Exception as err:  # a failing task must not stop the campaign; it is recorded
        summary = curves = fields = None
        error = f"{type(err).__name__}: {err}"
        tb = traceback.format_exc()
    finally:
        root.removeHandler(handler)
        root.setLevel(old_level)
    return TaskOutcome(
        task=task, ok=error is None, summary=summary, curves=curves, fields=fields,
        error=error, traceback=tb, log=buffer.getvalue(), wall_s=time.perf_counter() - start,
        cpu_s=time.process_time() - cpu_start,
        host=socket.gethostname(), pid=os.getpid(), started_utc=started,
        code=code_provenance(),
    )
