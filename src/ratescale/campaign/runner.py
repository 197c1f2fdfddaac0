"""Run a campaign: local worker processes (default), a Dask distributed cluster, or SLURM jobs.

The driver owns the store: it checks what is already recorded (corrupt records are moved to
``quarantine/`` and redone), sends the remaining tasks to the workers in realization rounds (largest specimens first
within a round), and writes
each outcome as it arrives. A worker only computes: it returns plain arrays and scalars, so
records are written by one process, atomically, and the store needs no shared file system.
Seeds come from the task coordinates only, so records do not depend on the backend, the number
of workers, the order of completion or on resumption after a kill.
"""

from __future__ import annotations

import concurrent.futures as cf
import contextlib
import multiprocessing
import os
import pathlib
import sys
import time
from dataclasses import dataclass
from datetime import datetime, timezone
from typing import Any, Callable, Iterator, TextIO

from ratescale.campaign.environment import WORKER_ENV
from ratescale.campaign.spec import CampaignSpec
from ratescale.campaign.store import Store, prepare_store
from ratescale.campaign.tasks import (Task, TaskOutcome, execute_task, in_rounds, make_tasks,
                                      simulation_parameters)
from ratescale.errors import InputError
from ratescale.paths import check_output_dir

TaskFunction = Callable[[Task, Any], Any]


@dataclass(frozen=True)
class RunReport:
    """What one :func:`run_campaign` call did.

    Attributes
    ----------
    store : pathlib.Path
    n_tasks : int
        Tasks in the spec.
    already_done : int
        Tasks found recorded and intact (skipped).
    skipped_failed : int
        Failed tasks not retried (no ``retry_failed``).
    corrupt : int
        Records found corrupt, quarantined and re-run.
    ran : int
        Tasks executed in this call.
    succeeded, failed : int
        Outcomes of the executed tasks.
    wall_s : float
        Wall time of the call, s.
    backend : str
        ``"local:N"``, ``"inline"``, ``"dask:ADDRESS"`` or ``"slurm:ADDRESS"`` (the address
        of the scheduler that the driver ran for the SLURM jobs).
    superseded : pathlib.Path or None
        Where ``new_store`` moved an old store of another spec.
    first_error : str or None
        ``"Type: message"`` of the first task that failed in this call, else of the first
        failed task not retried; None when no task of the spec is recorded failed.
    input_errors_only : bool
        True when tasks failed and every failure is a user error (``InputError`` or
        ``ModelFileError``: the spec asks for what cannot be simulated, e.g. ``l_min`` larger
        than the specimen, or more memory than the machine has); False when none failed or
        any failed otherwise (no convergence, a crash, a killed worker).
    """

    store: pathlib.Path
    n_tasks: int
    already_done: int
    skipped_failed: int
    corrupt: int
    ran: int
    succeeded: int
    failed: int
    wall_s: float
    backend: str
    superseded: pathlib.Path | None = None
    first_error: str | None = None
    input_errors_only: bool = False

    @property
    def n_failed(self) -> int:
        """Tasks of the spec recorded as failed after this call (``failed + skipped_failed``)."""
        return self.failed + self.skipped_failed


#: Error types (the first word of a failure's ``"Type: message"``) that a user's spec causes.
_INPUT_ERROR_TYPES = ("InputError", "ModelFileError", "RatescaleError")


def _is_input_error(error: str | None) -> bool:
    return (error or "").split(":", 1)[0].strip() in _INPUT_ERROR_TYPES


@contextlib.contextmanager
def _environment(values: dict[str, str]) -> Iterator[None]:
    """Set environment variables for processes started inside the block (then restore)."""
    saved = {k: os.environ.get(k) for k in values}
    os.environ.update(values)
    try:
        yield
    finally:
        for k, v in saved.items():
            if v is None:
                os.environ.pop(k, None)
            else:
                os.environ[k] = v


def _failed_outcome(task: Task, error: str, tb: str | None = None) -> TaskOutcome:
    return TaskOutcome(task=task, ok=False, summary=None, curves=None, fields=None, error=error,
                       traceback=tb or "", log="", wall_s=0.0, cpu_s=0.0, host="", pid=0,
                       started_utc=datetime.now(timezone.utc).isoformat(timespec="seconds"))


#: How often a worker checks that its driver is still alive (the portable fallback), s.
_PARENT_POLL_S = 1.0


def _worker_init(driver_pid: int) -> None:
    """Worker initializer: Ctrl-C is the driver's to handle (it stops the workers itself), and
    the worker dies with its driver.

    A driver killed without warning (SIGKILL, the OOM killer, a lost SSH session's SIGHUP to the
    driver alone) cannot stop its workers, which would go on computing tasks whose results no
    one collects, for as long as those tasks take. On Linux the kernel sends the worker SIGKILL
    when the driver dies (``PR_SET_PDEATHSIG``; the kernel watches the thread that started the
    worker, here the one running the campaign, which outlives its pools); everywhere a daemon
    thread checks once a second that the worker's parent is still ``driver_pid`` and ends the
    process otherwise. The pool's other helper, the multiprocessing resource tracker (started
    for the pool's semaphores under 'spawn'; it removes them should their owners die), needs
    nothing: it exits by itself once the driver and the workers, the holders of its pipe, are
    gone.
    """
    import signal

    signal.signal(signal.SIGINT, signal.SIG_IGN)
    _die_with_parent(driver_pid)


def _die_with_parent(driver_pid: int) -> None:
    import threading

    if sys.platform.startswith("linux"):
        try:
            import ctypes

            libc = ctypes.CDLL(None, use_errno=True)
            pr_set_pdeathsig = 1
            libc.prctl(pr_set_pdeathsig, 9, 0, 0, 0)   # SIGKILL
        except (OSError, AttributeError):
            pass   # the polling thread below still ends the worker
    if os.getppid() != driver_pid:   # the driver died before the worker got here
        os._exit(1)

    def watch() -> None:
        while True:
            time.sleep(_PARENT_POLL_S)
            if os.getppid() != driver_pid:
                os._exit(1)

    threading.Thread(target=watch, name="ratescale-driver-watch", daemon=True).start()


def _stop_workers(pool: cf.ProcessPoolExecutor) -> None:
    """Cancel queued tasks and terminate the pool's worker processes (interrupt, error).

    ``shutdown(wait=False)`` alone would leave workers computing their current task, which
    can take minutes for large specimens.
    """
    processes = list(getattr(pool, "_processes", {}).values())  # no public API before 3.14
    pool.shutdown(wait=False, cancel_futures=True)
    for process in processes:
        if process.is_alive():
            process.terminate()
    for process in processes:
        process.join(5)


def _run_inline(tasks, params, task_fn) -> Iterator[TaskOutcome]:
    for task in tasks:
        yield execute_task(task, params, task_fn)


def _run_isolated(tasks, params, task_fn, context) -> Iterator[TaskOutcome]:
    """Each task in its own one-process pool, concurrently: a crash blames only its task."""
    pools = {}
    try:
        for task in tasks:
            pool = cf.ProcessPoolExecutor(max_workers=1, mp_context=context,
                                          initializer=_worker_init,
                                          initargs=(os.getpid(),))
            pools[pool.submit(execute_task, task, params, task_fn)] = (task, pool)
        for future in cf.as_completed(pools):
            task, pool = pools[future]
            try:
                outcome = future.result()
            except cf.process.BrokenProcessPool:
                outcome = _failed_outcome(
                    task, "BrokenProcessPool: the worker process died while running this task "
                          "alone (killed, out of memory, or a crash in compiled code)")
            except Exception as err:
                import traceback

                outcome = _failed_outcome(task, f"{type(err).__name__}: {err}",
                                          traceback.format_exc())
            pool.shutdown(wait=True)
            yield outcome
    except BaseException:
        for _, pool in pools.values():
            _stop_workers(pool)
        raise


def _run_local(tasks, params, task_fn, workers: int) -> Iterator[TaskOutcome]:
    """Local process pool that survives a dying worker (crash, OOM kill).

    When a worker dies, the pool breaks and every unfinished task with it. The pool hands
    tasks out in submission order, at most ``2 workers + 1`` ahead (running + its call queue),
    so the task that killed the worker is among the first ``2 workers + 1`` unfinished ones:
    those are re-run each in its own process (a crash there blames that task alone), the rest
    in a new pool.
    """
    pending = list(tasks)
    # spawn: workers start clean (no copied locks or threads of the driver, e.g. the progress
    # bar) and read the one-thread environment when they import numpy.
    context = multiprocessing.get_context("spawn")
    with _environment(WORKER_ENV):
        while pending:
            pool = cf.ProcessPoolExecutor(max_workers=workers, mp_context=context,
                                          initializer=_worker_init,
                                          initargs=(os.getpid(),))
            futures = {pool.submit(execute_task, t, params, task_fn): t for t in pending}
            finished: set[str] = set()
            broken = False
            try:
                for future in cf.as_completed(futures):
                    task = futures[future]
                    try:
                        outcome = future.result()
                    except cf.process.BrokenProcessPool:
                        # Every unfinished future now fails this way; keep harvesting those
                        # that finished before the break.
                        broken = True
                        continue
                    except Exception as err:  # e.g. an unpicklable result
                        import traceback

                        outcome = _failed_outcome(task, f"{type(err).__name__}: {err}",
                                                  traceback.format_exc())
                    finished.add(task.task_id)
                    yield outcome
            except BaseException:  # interrupt, or the driver failed to write
                _stop_workers(pool)
                raise
            pool.shutdown(wait=not broken, cancel_futures=True)
            unfinished = [t for t in pending if t.task_id not in finished]
            if not broken:
                return
            # In flight at the break: up to ``workers`` running plus ``workers + 1`` in the
            # pool's call queue, the earliest unfinished ones in submission order.
            window = 2 * workers + 1
            suspects, pending = unfinished[:window], unfinished[window:]
            yield from _run_isolated(suspects, params, task_fn, context)


@contextlib.contextmanager
def _dask_client(scheduler, connect_timeout_s: float) -> Iterator[Any]:
    """A client of ``scheduler``: an address (``tcp://host:8786``), a cluster object (e.g.
    dask-jobqueue's) or a connected Client, which is used as it is and left open."""
    try:
        from distributed import Client
    except ImportError:
        raise InputError("--scheduler needs dask distributed: pip install 'ratescale[cluster]'"
                         ) from None
    if isinstance(scheduler, Client):
        yield scheduler
        return
    try:
        client = Client(scheduler, timeout=f"{connect_timeout_s}s")
    except (OSError, TimeoutError, ValueError) as err:
        raise InputError(f"cannot reach the Dask scheduler {scheduler!r}: "
                         f"{' '.join(str(err).split())}") from None
    try:
        yield client
    finally:
        client.close()


def _run_dask(tasks, params, task_fn, client) -> Iterator[TaskOutcome]:
    """The tasks through a connected Dask client; the scheduler retries a task whose worker
    died (``distributed.scheduler.allowed-failures``), then reports ``KilledWorker``."""
    from distributed import as_completed

    # The shared parameters (a few kB) travel with each task: scattering them once would need
    # workers, which an adaptive cluster (SLURM) starts only once there are tasks.
    n = len(tasks)
    futures = {}
    for rank, task in enumerate(tasks):
        # Higher priority runs first: the order of ``tasks`` (:func:`in_rounds`) is kept. The key's
        # first word is shared by all tasks, so the scheduler learns their duration (adaptive
        # scaling).
        future = client.submit(execute_task, task, params, task_fn, pure=False,
                               priority=n - rank, key=f"ratescale-{task.task_id}-"
                               f"{os.getpid()}-{time.time_ns()}")
        futures[future] = task
    for future in as_completed(futures):
        task = futures.pop(future)
        try:
            outcome = future.result()
        except Exception as err:  # KilledWorker and the like: the task is recorded failed
            import traceback

            outcome = _failed_outcome(task, f"{type(err).__name__}: {err}",
                                      traceback.format_exc())
        future.release()
        yield outcome


@contextlib.contextmanager
def _cluster(spec: CampaignSpec, scheduler: Any, slurm: bool, connect_timeout_s: float
             ) -> Iterator[tuple[str, Any]]:
    """``(backend name, Dask client or None)``, connected before the store is touched, so that
    an unreachable scheduler or a job script SLURM refuses leaves the store as it was."""
    if slurm and scheduler is not None:
        raise InputError("give --slurm or --scheduler, not both")
    with contextlib.ExitStack() as stack:
        if slurm:
            from ratescale.campaign.slurm import slurm_cluster

            scheduler = stack.enter_context(slurm_cluster(spec.slurm, spec.name))
            name = f"slurm:{scheduler.scheduler_address}"
        elif scheduler is not None:
            name = f"dask:{getattr(scheduler, 'scheduler_address', None) or scheduler}"
        else:
            yield "", None
            return
        yield name, stack.enter_context(_dask_client(scheduler, connect_timeout_s))


def _stdout_is_tty() -> bool:
    try:
        return sys.stdout.isatty()
    except (AttributeError, ValueError):   # replaced by an object without it, or closed
        return False


def _clock(seconds: float) -> str:
    seconds = int(round(seconds))
    return f"{seconds // 3600}:{seconds // 60 % 60:02d}:{seconds % 60:02d}"


class _Progress:
    """Progress of a run: on a terminal (stdout a tty, or Jupyter) a rich bar with done/failed
    counts and an ETA; into a log (nohup, a batch job) one plain line on ``stream`` (stderr)
    when the run starts and then after a finished task once a tenth of the run more is done,
    a task failed, a minute passed since the last line, or the run is complete (for a run of
    at most ten tasks, after every task), with the same counts and an ETA from the
    throughput so far (elapsed time per finished task: with several workers it runs high
    until the first tasks of every worker have finished); nothing when disabled. Whether
    stdout is a tty decides, not rich's own terminal guess, which ``FORCE_COLOR`` turns on
    for a pipe."""

    def __init__(self, total: int, enabled: bool, description: str,
                 stream: TextIO | None = None) -> None:
        self.failed = self.done = 0
        self.total, self.description = total, description
        self._bar = self._stream = None
        self._start = self._last_line = time.perf_counter()
        self._lines_at = 0            # tasks done at the last line
        if not (enabled and total):
            return
        from rich.console import Console

        if stream is None and not (_stdout_is_tty() or Console().is_jupyter):
            stream = sys.stderr
        if stream is not None:
            self._stream = stream
            self._say(f"{total} task{'s' if total != 1 else ''} to run")
            return
        from rich.progress import (BarColumn, MofNCompleteColumn, Progress, TextColumn,
                                   TimeElapsedColumn, TimeRemainingColumn)

        self._bar = Progress(
            TextColumn("[bold]{task.description}"), BarColumn(), MofNCompleteColumn(),
            TextColumn("failed {task.fields[failed]}"), TextColumn("elapsed"),
            TimeElapsedColumn(), TextColumn("ETA"), TimeRemainingColumn(),
            transient=False,
        )
        self._bar.start()
        self._id = self._bar.add_task(description, total=total, failed=0)

    def _say(self, text: str) -> None:
        print(f"{self.description}: {text}", file=self._stream, flush=True)

    def advance(self, ok: bool) -> None:
        self.done += 1
        self.failed += not ok
        if self._bar is not None:
            self._bar.update(self._id, advance=1, failed=self.failed)
        elif self._stream is not None:
            now = time.perf_counter()
            if not (self.done == self.total or not ok or now - self._last_line >= 60.0
                    or self.done - self._lines_at >= max(1, self.total // 10)):
                return
            self._last_line, self._lines_at = now, self.done
            elapsed = now - self._start
            left = elapsed / self.done * (self.total - self.done)
            self._say(f"{self.done} of {self.total} done, {self.failed} failed; elapsed "
                      f"{_clock(elapsed)}" + (f", about {_clock(left)} left"
                                              if self.done < self.total else ""))

    def close(self) -> None:
        if self._bar is not None:
            self._bar.stop()


def default_workers() -> int:
    """Number of usable cores (the default of ``--workers``)."""
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except AttributeError:  # not on Linux
        return max(1, os.cpu_count() or 1)


def run_campaign(spec: CampaignSpec, *, store: str | pathlib.Path | None = None,
                 workers: int | None = None, scheduler: Any = None, slurm: bool = False,
                 retry_failed: bool = False,
                 new_store: bool = False, task_fn: TaskFunction | None = None,
                 progress: bool = False, on_outcome: Callable[[TaskOutcome], None] | None = None,
                 connect_timeout_s: float = 30.0) -> RunReport:
    """Run (or resume) every task of ``spec`` that the store does not hold yet.

    Parameters
    ----------
    spec : CampaignSpec
    store : path, optional
        Store directory; default ``spec.store``.
    workers : int, optional
        Local worker processes (default: the number of cores); 0 runs the tasks in this
        process, one after the other. Ignored with ``scheduler`` or ``slurm``.
    scheduler : str or distributed.Client, optional
        Dask scheduler address (``tcp://host:8786``), a Dask cluster object or a connected
        client.
    slurm : bool
        Submit SLURM jobs of Dask workers as ``spec.slurm`` says (``[slurm]`` table;
        :mod:`ratescale.campaign.slurm`), scaled adaptively; the jobs are cancelled at the end.
    retry_failed : bool
        Run the tasks recorded as failed again.
    new_store : bool
        If the store was made by another spec, move it aside and start a new one.
    task_fn : callable, optional
        ``task_fn(task, params)`` → object with ``summary()``, ``curves()``, ``fields()``;
        default the discrete simulation. Must be picklable for worker processes.
    progress : bool
        Show progress: a bar on a terminal (or in Jupyter); otherwise (stdout a log) lines on
        stderr at the start and as tasks finish (:class:`_Progress`).
    on_outcome : callable, optional
        Called in the driver after each outcome has been written.
    connect_timeout_s : float
        How long to wait for the Dask scheduler, s.

    Raises
    ------
    InputError
        Bad worker count, a store path that cannot be written (a file, under a file, no
        permission: before any work), a store of another spec (without ``new_store``), a store
        in use or being created by another run, an unreachable scheduler, no ``sbatch``, a job
        script SLURM rejects (these three before the store is created or changed). Failing
        tasks do not raise: they are recorded, counted in ``failed`` and ``first_error``.
    """
    start = time.perf_counter()
    if workers is not None and (isinstance(workers, bool) or not isinstance(workers, int)
                                or workers < 0):
        raise InputError(f"workers = {workers!r} must be an integer >= 0 (0: in this process)")
    workers = default_workers() if workers is None else workers
    target = store if store is not None else spec.store
    if target is not None:      # a store path that cannot be written fails before any work
        check_output_dir(target, "store")
    with _cluster(spec, scheduler, slurm, connect_timeout_s) as (backend, client):
        # Locked as it is opened or created: a second run meanwhile is told the store is busy.
        st, superseded = prepare_store(spec, store, new_store=new_store, lock=True)
        try:
            st.remove_temporaries()
            todo, done, skipped_failed, corrupt = [], 0, 0, 0
            old_errors: list[str] = []      # of the failed tasks not retried
            for task in make_tasks(spec):
                state = st.check_record(task, arrays=True)
                if state == "corrupt":
                    st.quarantine(task)
                    corrupt += 1
                    todo.append(task)
                elif state == "done":
                    done += 1
                elif state == "failed" and not retry_failed:
                    skipped_failed += 1
                    old_errors.append(st.failure_error(task))
                else:
                    todo.append(task)
            todo = in_rounds(todo)
            params = simulation_parameters(spec)
            if client is not None:
                outcomes = _run_dask(todo, params, task_fn, client)
            elif workers == 0:
                backend = "inline"
                outcomes = _run_inline(todo, params, task_fn)
            else:
                backend = f"local:{workers}"
                outcomes = _run_local(todo, params, task_fn, min(workers, max(1, len(todo))))
            bar = _Progress(len(todo), progress, f"{spec.name} ({backend})")
            succeeded = failed = 0
            new_errors: list[str] = []
            try:
                for outcome in outcomes:
                    st.write_outcome(outcome)
                    succeeded += outcome.ok
                    failed += not outcome.ok
                    if not outcome.ok:
                        new_errors.append(outcome.error or "unknown error")
                    bar.advance(outcome.ok)
                    if on_outcome is not None:
                        on_outcome(outcome)
            finally:
                bar.close()
                if hasattr(outcomes, "close"):
                    outcomes.close()
                st.write_tables()
            errors = new_errors + old_errors
            report = RunReport(store=st.path, n_tasks=spec.n_tasks, already_done=done,
                               skipped_failed=skipped_failed, corrupt=corrupt, ran=len(todo),
                               succeeded=succeeded, failed=failed,
                               wall_s=time.perf_counter() - start, backend=backend,
                               superseded=superseded,
                               first_error=errors[0] if errors else None,
                               input_errors_only=bool(errors) and all(map(_is_input_error,
                                                                          errors)))
            finished = datetime.now(timezone.utc).isoformat(timespec="seconds")
            st.note_run({"finished_utc": finished, "backend": backend, "ran": report.ran,
                         "succeeded": succeeded, "failed": failed, "corrupt_redone": corrupt,
                         "wall_s": round(report.wall_s, 3)})
            return report
        finally:
            st.unlock()
