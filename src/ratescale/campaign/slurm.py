"""Campaigns on a SLURM cluster: the ``[slurm]`` table of a campaign file → dask-jobqueue.

``ratescale campaign run FILE --slurm`` starts a Dask scheduler in the driver, which submits
SLURM batch jobs through dask-jobqueue's ``SLURMCluster``; each job runs ``cores``
single-threaded Dask workers and the cluster scales adaptively between ``min_jobs`` and
``jobs`` jobs. The driver writes the store locally, as with local workers. The table::

    [slurm]
    queue = "compute"            # sbatch -p (default: the cluster's default partition)
    account = "myproject"        # sbatch -A (default: none)
    walltime = "12:00:00"        # sbatch -t, per job
    cores = 16                   # per job: 16 single-threaded workers
    memory = "64GB"              # per job (default 4 GB per core)
    jobs = 20                    # at most this many jobs at once
    min_jobs = 0                 # adaptive scaling keeps at least this many
    prologue = ["source /path/to/ratescale/.venv/bin/activate"]
    directives = ["--qos=normal"]          # more #SBATCH lines
    python = "/path/to/.venv/bin/python"   # on the nodes (default: the driver's interpreter)
    interface = "ib0"            # network interface of scheduler and workers
    log_directory = "slurm-logs" # job output (default: SLURM's, the submit directory)

The table says *where* tasks run, not what they compute: it is not part of the spec's digest,
so it can change between runs of one store. Its strings go into the batch script (``#SBATCH``
lines, the worker's command line), so reading the table checks each against what it may be
(:data:`FIELD_FORMS`) and refuses a control character (a line break would end the header and
add shell lines) in any of them, prologue lines included: an :class:`~ratescale.errors.
InputError` naming the key, before the store or a script is written. Before anything is
submitted or the store is touched, the job script goes through ``sbatch --test-only``: a
missing ``sbatch``, an unreachable controller or a rejected script (partition, account,
limits) is one :class:`~ratescale.errors.InputError` naming the cause.
"""

from __future__ import annotations

import contextlib
import dataclasses
import re
import shutil
import subprocess
import tempfile
import unicodedata
from dataclasses import dataclass
from typing import Any, Iterator, Mapping

from ratescale.campaign.checks import check_keys, positive_int
from ratescale.campaign.environment import WORKER_ENV
from ratescale.errors import InputError

# ASCII digits and spaces only: ``\d`` and ``\s`` would let other digits and line breaks in.
_MEMORY = re.compile(r" *[0-9]+(\.[0-9]+)? *([kmgtp]i?b?|b)? *", re.IGNORECASE)
#: SLURM's time forms: M, M:S, H:M:S, D-H, D-H:M, D-H:M:S.
_WALLTIME = re.compile(r"[0-9]+(:[0-9]{1,2}){0,2}|[0-9]+-[0-9]+(:[0-9]{1,2}){0,2}")
_NAME = r"[A-Za-z0-9_.+-]+"
#: What each string of the table may be, with the words of the error that refuses it. Each is
#: written into the batch script (``#SBATCH -p QUEUE``, ``-A ACCOUNT``, ``-e/-o LOG_DIR/...``,
#: ``#SBATCH DIRECTIVE``; ``PYTHON -m distributed.cli.dask_worker ... --interface IF``), so each
#: is kept to characters that neither sbatch's header parser nor the shell reads as syntax.
FIELD_FORMS: dict[str, tuple[re.Pattern, str]] = {
    "queue": (re.compile(rf"{_NAME}(,{_NAME})*"),
              "a partition name (letters, digits, _ . + -), or several separated by commas"),
    "account": (re.compile(_NAME), "an account name (letters, digits, _ . + -)"),
    "walltime": (_WALLTIME, "[D-]HH:MM:SS (SLURM's forms M, M:S, H:M:S, D-H, D-H:M, D-H:M:S)"),
    "memory": (_MEMORY, "an amount like '16GB'"),
    "directives": (re.compile(r"--[A-Za-z0-9][A-Za-z0-9_-]*(=[!-~]+)?"),
                   "one sbatch option token --option or --option=value (no spaces, e.g. "
                   "'--qos=normal')"),
    "python": (re.compile(r"[A-Za-z0-9_./+@:,=~-]+( [A-Za-z0-9_./+@:,=~-]+)*"),
               "a path to Python, or a command of plain words (letters, digits, _ . / + @ "
               ": , = ~ - separated by single spaces; no shell syntax: set variables in the "
               "prologue)"),
    "interface": (re.compile(r"[A-Za-z0-9_.:@-]{1,64}"),
                  "a network interface name like 'ib0' (letters, digits, _ . : @ -)"),
    "log_directory": (re.compile(r"[A-Za-z0-9_./+@,:=-]+"),
                      "a path of letters, digits and _ . / + @ , : = - (no spaces; no %, which "
                      "sbatch reads as a file-name pattern; no $ or ~, which it does not "
                      "expand)"),
}
#: Seconds ``sbatch --test-only`` may take before the controller counts as unreachable.
SBATCH_TIMEOUT_S = 60.0


@dataclass(frozen=True)
class SlurmSettings:
    """How a campaign uses SLURM (the ``[slurm]`` table; module docstring for the keys).

    Attributes
    ----------
    queue, account : str or None
        Partition (``sbatch -p``) and account (``sbatch -A``); None: not given (the cluster's
        default, or dask-jobqueue's ``jobqueue.slurm`` configuration).
    walltime : str
        Time limit of one job, ``[D-]HH:MM:SS`` (or any form sbatch takes).
    cores : int
        Cores per job = single-threaded Dask workers per job.
    memory : str or None
        Memory per job (``"16GB"``); None: 4 GB per core.
    jobs, min_jobs : int
        Adaptive scaling between ``min_jobs`` and ``jobs`` jobs.
    prologue : tuple of str
        Shell lines run in each job before the workers start (activate the environment).
    directives : tuple of str
        Extra ``#SBATCH`` options, e.g. ``"--qos=normal"``.
    python, interface, log_directory : str or None
        The nodes' Python, the network interface, the directory of the jobs' output.
    """

    queue: str | None = None
    account: str | None = None
    walltime: str = "01:00:00"
    cores: int = 1
    memory: str | None = None
    jobs: int = 4
    min_jobs: int = 0
    prologue: tuple[str, ...] = ()
    directives: tuple[str, ...] = ()
    python: str | None = None
    interface: str | None = None
    log_directory: str | None = None

    def __post_init__(self):
        # Whatever builds the settings (the table, a test, a caller), nothing that could end a
        # line of the batch script reaches dask-jobqueue.
        for key in ("queue", "account", "walltime", "memory", "python", "interface",
                    "log_directory"):
            value = getattr(self, key)
            if value is not None:
                _check_string(value, key)
        for key in ("prologue", "directives"):
            for k, value in enumerate(getattr(self, key)):
                _check_string(value, key, k)

    @property
    def job_memory(self) -> str:
        """Memory per job as given to dask-jobqueue (the default: 4 GB per core)."""
        return self.memory if self.memory is not None else f"{4 * self.cores}GB"

    def describe(self) -> str:
        """One line for the user: what each job asks for and how many jobs."""
        where = ", ".join(f"{k} {v}" for k, v in (("queue", self.queue),
                                                   ("account", self.account)) if v)
        return (f"SLURM jobs of {self.cores} core(s) (one Dask worker each), "
                f"{self.job_memory}, walltime {self.walltime}"
                f"{', ' + where if where else ''}; adaptive {self.min_jobs}-{self.jobs} jobs")


_FIELDS = tuple(f.name for f in dataclasses.fields(SlurmSettings))


def _control(text: str) -> str | None:
    """The first control, format or line/paragraph-separator character of ``text``, or
    None."""
    for ch in text:
        if unicodedata.category(ch) in ("Cc", "Cf", "Cs", "Zl", "Zp"):
            return ch
    return None


def _check_string(value: Any, key: str, index: int | None = None) -> None:
    """Raise :class:`InputError` unless ``value`` (``slurm.KEY``, or its entry ``index``) is a
    string without control characters in the form :data:`FIELD_FORMS` gives for ``key``.
    Prologue lines are shell lines by design: for them only line breaks and other control
    characters (a tab excepted) are refused."""
    where = f"slurm.{key}" if index is None else f"slurm.{key}[{index}]"
    if not isinstance(value, str):
        raise InputError(f"{where} = {value!r} must be a string")
    bad = _control(value.replace("\t", "") if key == "prologue" else value)
    if bad is not None:
        raise InputError(f"{where} = {value!r} holds the control character {bad!r} "
                         f"(U+{ord(bad):04X}); every [slurm] value is one line of the batch "
                         "script")
    form = FIELD_FORMS.get(key)
    if form is not None and not form[0].fullmatch(value):
        raise InputError(f"{where} = {value!r} is not {form[1]}")


def _text(value: Any, key: str) -> str:
    if not isinstance(value, str) or not value.strip():
        raise InputError(f"slurm.{key} = {value!r} must be a non-empty string")
    return value


def _lines(value: Any, key: str) -> tuple[str, ...]:
    if not isinstance(value, list) or not all(isinstance(v, str) for v in value):
        raise InputError(f"slurm.{key} = {value!r} must be a list of strings")
    return tuple(value)


def slurm_from_mapping(table: Mapping[str, Any]) -> SlurmSettings:
    """Validate a ``[slurm]`` table (parsed TOML) into :class:`SlurmSettings`.

    Raises
    ------
    InputError
        Unknown key (named with the allowed ones), or a value of the wrong kind.
    """
    check_keys(table, _FIELDS, "slurm")
    values: dict[str, Any] = {}
    for key in ("queue", "account", "python", "interface", "log_directory", "walltime",
                "memory"):
        if key in table:
            values[key] = _text(table[key], key)
    for key in ("prologue", "directives"):
        if key in table:
            values[key] = _lines(table[key], key)
    for key, minimum in (("cores", 1), ("jobs", 1), ("min_jobs", 0)):
        if key in table:
            values[key] = positive_int(table[key], f"slurm.{key}", minimum)
    settings = SlurmSettings(**values)     # checks every string (SlurmSettings.__post_init__)
    if settings.min_jobs > settings.jobs:
        raise InputError(f"slurm.min_jobs = {settings.min_jobs} exceeds slurm.jobs = "
                         f"{settings.jobs}")
    return settings


def job_name(campaign: str) -> str:
    """SLURM job name of a campaign's workers: ``ratescale-NAME`` (for squeue/scancel)."""
    return "ratescale-" + (re.sub(r"[^A-Za-z0-9_.-]+", "_", campaign) or "campaign")


def cluster_kwargs(settings: SlurmSettings, campaign: str) -> dict[str, Any]:
    """Keyword arguments of dask-jobqueue's ``SLURMCluster`` (and of its ``SLURMJob``).

    One single-threaded worker per core (``processes = cores``): each task is a serial
    simulation. The worker environment's one-thread variables come first in the prologue.
    """
    exports = "export " + " ".join(f"{k}={v}" for k, v in WORKER_ENV.items())
    kwargs: dict[str, Any] = {
        "cores": settings.cores, "processes": settings.cores, "memory": settings.job_memory,
        "walltime": settings.walltime, "job_name": job_name(campaign),
        "job_script_prologue": [exports, *settings.prologue],
        "job_extra_directives": list(settings.directives),
    }
    for key in ("queue", "account", "python", "interface", "log_directory"):
        value = getattr(settings, key)
        if value is not None:
            kwargs[key] = value
    return kwargs


def job_script(settings: SlurmSettings, campaign: str,
               scheduler: str = "tcp://127.0.0.1:8786") -> str:
    """The batch script dask-jobqueue submits for one job (``scheduler``: its address)."""
    from dask_jobqueue.slurm import SLURMJob

    try:
        return SLURMJob(scheduler, name=job_name(campaign),
                        **cluster_kwargs(settings, campaign)).job_script()
    except ValueError as err:  # e.g. a memory amount dask cannot parse
        raise InputError(f"[slurm] table: {' '.join(str(err).split())}") from None


def _one_line(text: str) -> str:
    lines = [re.sub(r"^(sbatch: )?(error: )?", "", line.strip()) for line in text.splitlines()]
    return "; ".join(line for line in lines if line) or "no message"


def check_job_script(script: str) -> None:
    """Ask the controller whether it would accept ``script`` (``sbatch --test-only``).

    Nothing is queued. Raises :class:`InputError` for a missing ``sbatch``, a controller that
    does not answer within :data:`SBATCH_TIMEOUT_S`, or a rejected script, with sbatch's reason.
    """
    sbatch = shutil.which("sbatch")
    if sbatch is None:
        raise InputError("--slurm: 'sbatch' is not on PATH; run the campaign where SLURM's "
                         "commands are (a login node), or use --workers or --scheduler")
    with tempfile.NamedTemporaryFile("w", prefix="ratescale-job-", suffix=".sh") as fh:
        fh.write(script)
        fh.flush()
        try:
            done = subprocess.run([sbatch, "--test-only", fh.name], capture_output=True,
                                  text=True, timeout=SBATCH_TIMEOUT_S)
        except subprocess.TimeoutExpired:
            raise InputError(f"--slurm: 'sbatch --test-only' got no answer from the SLURM "
                             f"controller in {SBATCH_TIMEOUT_S:g} s") from None
    if done.returncode != 0:
        reason = _one_line(done.stderr + "\n" + done.stdout)
        what = ("cannot reach the SLURM controller" if "contact slurm controller" in reason
                else "SLURM rejected the job script")
        raise InputError(f"--slurm: {what} (sbatch --test-only): {reason}")


@contextlib.contextmanager
def slurm_cluster(settings: SlurmSettings, campaign: str) -> Iterator[Any]:
    """A started, adaptively scaling ``SLURMCluster`` for ``campaign``; closed on exit.

    The job script is checked first (:func:`check_job_script`), so nothing is started when
    SLURM would refuse it. A job that ends early is replaced
    (:class:`~ratescale.campaign.jobqueue.ReplacingSLURMCluster`). Closing the cluster cancels
    its jobs (``scancel``).
    """
    try:
        from ratescale.campaign.jobqueue import ReplacingSLURMCluster
    except ImportError:
        raise InputError("--slurm needs dask-jobqueue: pip install 'ratescale[cluster]'"
                         ) from None
    check_job_script(job_script(settings, campaign))
    # The scheduler runs in this process, on the workers' interface; no dashboard.
    cluster = ReplacingSLURMCluster(scheduler_options={"dashboard_address": None},
                                    **cluster_kwargs(settings, campaign))
    try:
        cluster.adapt(minimum_jobs=settings.min_jobs, maximum_jobs=settings.jobs)
        yield cluster
    finally:
        cluster.close()
