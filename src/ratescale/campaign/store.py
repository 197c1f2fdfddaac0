"""The campaign store: a directory with one atomically written record per finished task.

Layout (format described for readers without this package in ``docs/store-format.md``)::

    STORE/
      manifest.json          format, spec digest, the canonical spec, package version
      records/<id>.npz       curves (and fields) of a finished task, numpy arrays
      records/<id>.json      its scalars + sha256 of the .npz + its own checksum (commit marker)
      failures/<id>.json     error and traceback of a failed task
      logs/<id>.log          the task's log
      quarantine/            records found corrupt, moved aside before their task is re-run
      table.csv              one row per task (done or failed), rewritten after each run
      summary.csv            statistics of sigma_N per (size, rate), rewritten after each run

A record exists when its ``.json`` exists and both checksums match; the ``.npz`` is written (and
made durable) first, the ``.json`` last, each through a temporary file in the same directory,
``fsync`` and ``os.replace``, so a kill at any instant leaves either a whole record or none.
Only the campaign driver writes (workers send their outcome back), under a lock file
(``.lock``, an advisory ``flock``), taken before a new store's first file is written, so that a
second run meanwhile is told that the store is being created, not that it is no store.
"""

from __future__ import annotations

import csv
import errno
import fcntl
import hashlib
import io
import json
import math
import os
import pathlib
import secrets
import shutil
from datetime import datetime, timezone
from typing import Any, Iterator

import numpy as np

from ratescale._version import __version__
from ratescale.paths import atomic_write_bytes
from ratescale.campaign.frames import to_dataframe, to_dataset
from ratescale.campaign.seeds import task_seed
from ratescale.campaign.spec import CampaignSpec, spec_from_canonical
from ratescale.campaign.tasks import Task, TaskOutcome, make_tasks, task_id
from ratescale.errors import InputError, ModelFileError

FORMAT = "ratescale-campaign-store"
FORMAT_VERSION = 1
_CURVE_PREFIX = "curve__"
_FIELD_PREFIX = "field__"


def _utc_now() -> str:
    return datetime.now(timezone.utc).isoformat(timespec="seconds")


def _json_bytes(content: dict) -> bytes:
    return (json.dumps(content, indent=1, sort_keys=True, allow_nan=False) + "\n").encode()


def _checksum(content: dict) -> str:
    """sha256 of a record's canonical JSON without its ``checksum`` key."""
    body = {k: v for k, v in content.items() if k != "checksum"}
    return hashlib.sha256(json.dumps(body, sort_keys=True, separators=(",", ":"),
                                     allow_nan=False).encode()).hexdigest()


class Store:
    """A campaign store on disk (use :func:`open_store` or :func:`create_store`).

    Attributes
    ----------
    path : pathlib.Path
        The store directory.
    manifest : dict
        Contents of ``manifest.json``.
    """

    def __init__(self, path: pathlib.Path, manifest: dict) -> None:
        self.path = pathlib.Path(path)
        self.manifest = manifest
        self._lock_fd: int | None = None
        self._tasks_cache: tuple[str, dict[str, Task]] | None = None

    # ---- identity -------------------------------------------------------------------------
    @property
    def spec(self) -> CampaignSpec:
        """The campaign spec the records belong to (``store`` set to this directory)."""
        return spec_from_canonical(self.manifest["spec"], self.path)

    @property
    def digest(self) -> str:
        """The spec digest kept in the manifest."""
        return self.manifest["spec_digest"]

    @property
    def records_dir(self) -> pathlib.Path:
        return self.path / "records"

    def _write_manifest(self) -> None:
        self.manifest["updated_utc"] = _utc_now()
        atomic_write_bytes(self.path / "manifest.json", _json_bytes(self.manifest))

    def extend_realizations(self, realizations: int) -> None:
        """Record a larger realization count (same digest: existing records stay valid)."""
        if realizations > self.manifest["spec"]["realizations"]:
            self.manifest["spec"]["realizations"] = int(realizations)
            self._write_manifest()

    def note_run(self, info: dict) -> None:
        """Append a short description of a run (workers, counts, wall time) to the manifest."""
        self.manifest.setdefault("runs", []).append(info)
        self._write_manifest()

    # ---- locking --------------------------------------------------------------------------
    def lock(self) -> None:
        """Take the store's writer lock (released on :meth:`unlock` or process death); a no-op
        when this object holds it already."""
        if self._lock_fd is not None:
            return
        fd = _try_lock(self.path)
        if fd is None:
            raise InputError(f"store {str(self.path)!r} is being written by another "
                             "campaign process; wait for it or use another --store")
        self._lock_fd = fd
        # A store checked out of git has no empty directories (no failures, logs not kept).
        for sub in ("records", "failures", "logs"):
            (self.path / sub).mkdir(exist_ok=True)

    def unlock(self) -> None:
        if self._lock_fd is not None:
            fcntl.flock(self._lock_fd, fcntl.LOCK_UN)
            os.close(self._lock_fd)
            self._lock_fd = None

    def remove_temporaries(self) -> int:
        """Delete temporary files left by a writer that was killed; returns how many."""
        count = 0
        for directory in (self.path, self.records_dir, self.path / "failures", self.path / "logs"):
            for tmp in directory.glob(".*.tmp"):
                tmp.unlink(missing_ok=True)
                count += 1
        return count

    # ---- writing --------------------------------------------------------------------------
    def write_outcome(self, outcome: TaskOutcome) -> None:
        """Write a finished task: its record (success) or its failure, and its log."""
        t = outcome.task
        self._check_task(t)
        header = (f"# task {t.task_id}: size {t.size_m:.6g} m, rate {t.rate_per_s:.6g} /s, "
                  f"realization {t.realization}, seed {t.seed}\n"
                  f"# host {outcome.host} pid {outcome.pid} started {outcome.started_utc} "
                  f"wall {outcome.wall_s:.3f} s cpu {outcome.cpu_s:.3f} s\n")
        tail = ("# done\n" if outcome.ok else f"# FAILED: {outcome.error}\n{outcome.traceback}")
        # A log is advice, not data: no fsync (one less disk flush per task).
        atomic_write_bytes(self.path / "logs" / f"{t.task_id}.log",
                           (header + outcome.log + tail).encode(), durable=False)
        base = self._base_content(t, outcome)
        if outcome.ok:
            self._write_record(t, outcome, base)
            (self.path / "failures" / f"{t.task_id}.json").unlink(missing_ok=True)
        else:
            previous = self._read_json(self.path / "failures" / f"{t.task_id}.json")
            base.update(status="failed", error=outcome.error, traceback=outcome.traceback,
                        attempts=1 + (previous or {}).get("attempts", 0))
            base["checksum"] = _checksum(base)
            atomic_write_bytes(self.path / "failures" / f"{t.task_id}.json", _json_bytes(base))

    def _check_task(self, t: Task) -> None:
        spec = self.manifest["spec"]
        if (t.task_id != task_id(t.size_index, t.rate_index, t.realization)
                or t.seed != task_seed(spec["root_seed"], t.size_index, t.rate_index,
                                       t.realization)
                or not math.isclose(t.size_m, spec["sizes_m"][t.size_index], rel_tol=1e-12)
                or not math.isclose(t.rate_per_s, spec["rates_per_s"][t.rate_index],
                                    rel_tol=1e-12)):
            raise ModelFileError(f"task {t.task_id} does not belong to the store's campaign")

    def _base_content(self, t: Task, outcome: TaskOutcome) -> dict:
        return {
            "format": FORMAT, "format_version": FORMAT_VERSION, "task_id": t.task_id,
            "size_index": t.size_index, "rate_index": t.rate_index, "realization": t.realization,
            "size_m": t.size_m, "rate_per_s": t.rate_per_s, "seed": t.seed,
            "spec_digest": self.digest, "package_version": __version__,
            "host": outcome.host, "pid": outcome.pid, "started_utc": outcome.started_utc,
            "task_wall_s": outcome.wall_s, "task_cpu_s": outcome.cpu_s,
            "commit": outcome.code.get("commit"), "cpu_model": outcome.code.get("cpu_model"),
        }

    def _write_record(self, t: Task, outcome: TaskOutcome, base: dict) -> None:
        arrays = {_CURVE_PREFIX + k: v for k, v in outcome.curves.items()}
        if outcome.fields is not None:
            arrays.update({_FIELD_PREFIX + k: v for k, v in outcome.fields.items()})
        buffer = io.BytesIO()
        np.savez_compressed(buffer, **arrays)
        data = buffer.getvalue()
        atomic_write_bytes(self.records_dir / f"{t.task_id}.npz", data)
        content = dict(base, status="done", summary=outcome.summary,
                       curves=sorted(outcome.curves), fields=sorted(outcome.fields or {}),
                       npz_sha256=hashlib.sha256(data).hexdigest(), npz_bytes=len(data))
        content["checksum"] = _checksum(content)
        # The sidecar is the commit marker: written last, only after the arrays are durable.
        atomic_write_bytes(self.records_dir / f"{t.task_id}.json", _json_bytes(content))

    # ---- reading and checking -------------------------------------------------------------
    @staticmethod
    def _read_json(path: pathlib.Path) -> dict | None:
        try:
            return json.loads(path.read_bytes())
        except (OSError, ValueError):
            return None

    def _valid_sidecar(self, t: Task, content: dict | None) -> bool:
        return (isinstance(content, dict) and content.get("checksum") == _checksum(content)
                and content.get("task_id") == t.task_id and content.get("seed") == t.seed
                and content.get("spec_digest") == self.digest)

    def check_record(self, t: Task, *, arrays: bool = True) -> str:
        """State of task ``t`` on disk: ``"done"``, ``"failed"``, ``"corrupt"`` or ``"absent"``.

        ``"corrupt"`` means a sidecar or array file exists but a checksum, the coordinates or
        the digest do not match (a truncated or damaged record). ``arrays=False`` skips
        hashing the ``.npz`` (the sidecar's own checksum is still checked).
        """
        sidecar = self.records_dir / f"{t.task_id}.json"
        npz = self.records_dir / f"{t.task_id}.npz"
        if sidecar.exists():
            content = self._read_json(sidecar)
            if not self._valid_sidecar(t, content):
                return "corrupt"
            if arrays:
                try:
                    data = npz.read_bytes()
                except OSError:
                    return "corrupt"
                if (len(data) != content.get("npz_bytes")
                        or hashlib.sha256(data).hexdigest() != content.get("npz_sha256")):
                    return "corrupt"
            return "done"
        # An array file without its sidecar is a write interrupted before the commit marker:
        # not a record; the task simply runs again and overwrites it.
        failure = self.path / "failures" / f"{t.task_id}.json"
        if failure.exists():
            content = self._read_json(failure)
            if self._valid_sidecar(t, content):
                return "failed"
            return "corrupt"
        return "absent"

    def failure_error(self, t: Task) -> str:
        """``"Type: message"`` of the recorded failure of task ``t`` (``""`` if none)."""
        content = self._read_json(self.path / "failures" / f"{t.task_id}.json")
        return str((content or {}).get("error") or "")

    def quarantine(self, t: Task) -> None:
        """Move a corrupt record's files aside (kept for inspection) so its task re-runs."""
        target = self.path / "quarantine"
        target.mkdir(exist_ok=True)
        stamp = datetime.now(timezone.utc).strftime("%Y%m%dT%H%M%S%f")
        for path in (self.records_dir / f"{t.task_id}.json", self.records_dir / f"{t.task_id}.npz",
                     self.path / "failures" / f"{t.task_id}.json"):
            if path.exists():
                os.replace(path, target / f"{path.parent.name}-{path.name}.{stamp}")

    def tasks(self) -> list[Task]:
        """Every task of the store's campaign, in grid order."""
        return list(self._tasks_by_id().values())

    def _tasks_by_id(self) -> dict[str, Task]:
        # Built once per spec (3500 seeds take ~0.1 s; a report asks once per cell).
        key = json.dumps(self.manifest["spec"], sort_keys=True)
        if self._tasks_cache is None or self._tasks_cache[0] != key:
            self._tasks_cache = (key, {t.task_id: t for t in make_tasks(self.spec)})
        return self._tasks_cache[1]

    def states(self, *, arrays: bool = False) -> dict[str, str]:
        """:meth:`check_record` of every task, keyed by task id."""
        return {t.task_id: self.check_record(t, arrays=arrays) for t in self.tasks()}

    def _sidecars(self, directory: str, pattern: str = "*") -> Iterator[dict]:
        by_id = self._tasks_by_id()
        for path in sorted((self.path / directory).glob(f"{pattern}.json")):
            t = by_id.get(path.stem)
            content = self._read_json(path)
            if t is not None and self._valid_sidecar(t, content):
                yield content

    def table(self) -> dict[str, np.ndarray]:
        """One row per recorded task (done or failed), as a dict of 1-D arrays.

        Columns: ``task_id`` (str), ``size_index``, ``rate_index``, ``realization``, ``seed``
        (int64), ``size_m`` (m), ``rate_per_s`` (1/s), ``status`` (``"done"``/``"failed"``),
        ``task_wall_s`` and ``task_cpu_s`` (s, the worker's wall and CPU time for the task),
        ``host``, ``commit`` and ``cpu_model`` (str, "" where not recorded), then every scalar
        of the
        solver's summary: numbers as float64 (NaN where missing or failed), e.g.
        ``nominal_strength_pa``, ``strain_at_peak``, ``initial_modulus_pa``, ``n_bodies``,
        ``n_facets``, ``steps``, ``wall_s``; strings (e.g. a stop reason) as str ("" where
        missing). Nested entries stay in the JSON sidecars. Rows are sorted by
        (size_index, rate_index, realization).
        """
        rows = list(self._sidecars("records"))
        done_ids = {r["task_id"] for r in rows}
        rows += [f for f in self._sidecars("failures") if f["task_id"] not in done_ids]
        rows.sort(key=lambda r: (r["size_index"], r["rate_index"], r["realization"]))
        keys: list[str] = []
        for r in rows:
            for k in (r.get("summary") or {}):
                if k not in keys:
                    keys.append(k)
        table: dict[str, np.ndarray] = {
            "task_id": np.array([r["task_id"] for r in rows], dtype=str),
            "size_index": np.array([r["size_index"] for r in rows], dtype=np.int64),
            "rate_index": np.array([r["rate_index"] for r in rows], dtype=np.int64),
            "realization": np.array([r["realization"] for r in rows], dtype=np.int64),
            "size_m": np.array([r["size_m"] for r in rows], dtype=float),
            "rate_per_s": np.array([r["rate_per_s"] for r in rows], dtype=float),
            "seed": np.array([r["seed"] for r in rows], dtype=np.int64),
            "status": np.array([r["status"] for r in rows], dtype=str),
            "task_wall_s": np.array([r["task_wall_s"] for r in rows], dtype=float),
            "task_cpu_s": np.array([r.get("task_cpu_s", math.nan) for r in rows], dtype=float),
        }
        for key in ("host", "commit", "cpu_model"):    # where it ran (provenance)
            table[key] = np.array([str(r.get(key) or "") for r in rows], dtype=str)
        for k in keys:
            if k in table:
                # e.g. the solver's own "seed": the store's exact int64 column is kept (a float
                # column would round a 63-bit seed and break reproduction from the table).
                continue
            values = [(r.get("summary") or {}).get(k) for r in rows]
            if any(isinstance(v, (dict, list)) for v in values):
                continue  # nested entries (e.g. solver options) stay in the sidecar only
            if any(isinstance(v, str) for v in values):
                table[k] = np.array(["" if v is None else str(v) for v in values], dtype=str)
            else:
                table[k] = np.array([math.nan if v is None else float(v) for v in values],
                                    dtype=float)
        return table

    def _cell(self, size_m: float, rate_per_s: float) -> tuple[int, int]:
        spec = self.manifest["spec"]
        sizes, rates = np.asarray(spec["sizes_m"]), np.asarray(spec["rates_per_s"])
        i = np.flatnonzero(np.isclose(sizes, size_m, rtol=1e-6, atol=0))
        j = np.flatnonzero(np.isclose(rates, rate_per_s, rtol=1e-6, atol=0))
        if i.size != 1:
            raise InputError(f"size {size_m!r} m is not in the campaign; sizes: "
                             f"{', '.join(f'{s:g}' for s in sizes)} m")
        if j.size != 1:
            raise InputError(f"strain rate {rate_per_s!r} /s is not in the campaign; rates: "
                             f"{', '.join(f'{r:g}' for r in rates)} /s")
        return int(i[0]), int(j[0])

    def _load_arrays(self, content: dict) -> dict[str, np.ndarray]:
        path = self.records_dir / f"{content['task_id']}.npz"
        data = path.read_bytes()
        if hashlib.sha256(data).hexdigest() != content["npz_sha256"]:
            raise ModelFileError(f"record {str(path)!r} is corrupt (checksum mismatch); "
                                 "run the campaign again to redo it")
        with np.load(io.BytesIO(data), allow_pickle=False) as npz:
            return {k: npz[k] for k in npz.files}

    def curves(self, size_m: float, rate_per_s: float) -> list[dict[str, Any]]:
        """Curves of every finished realization of one cell, ordered by realization.

        Each dict holds the solver's 1-D curve arrays (``time_s``, ``strain``, ``stress_pa``,
        ...) plus ``realization`` and ``seed`` (int).
        """
        i, j = self._cell(size_m, rate_per_s)
        out = []
        # Only this cell's sidecars (task ids start with the cell's coordinates): a report
        # reads every cell, and parsing all sidecars for each would grow as cells².
        for content in self._sidecars("records", task_id(i, j, 0).rsplit("-", 1)[0] + "-*"):
            if content["size_index"] == i and content["rate_index"] == j:
                arrays = self._load_arrays(content)
                curve = {k[len(_CURVE_PREFIX):]: v for k, v in arrays.items()
                         if k.startswith(_CURVE_PREFIX)}
                curve.update(realization=content["realization"], seed=content["seed"])
                out.append(curve)
        return sorted(out, key=lambda c: c["realization"])

    def fields(self, size_m: float, rate_per_s: float, realization: int
               ) -> dict[str, np.ndarray] | None:
        """Facet fields (``facet_centroid`` (m,3) in m, ``damage_at_peak`` (m,), ...) of one
        realization, or None when that record did not keep them (see ``keep_fields``)."""
        i, j = self._cell(size_m, rate_per_s)
        t = task_id(i, j, int(realization))
        content = self._read_json(self.records_dir / f"{t}.json")
        if content is None or content.get("status") != "done" or not content.get("fields"):
            return None
        arrays = self._load_arrays(content)
        return {k[len(_FIELD_PREFIX):]: v for k, v in arrays.items() if k.startswith(_FIELD_PREFIX)}

    def failures(self) -> list[dict[str, Any]]:
        """Failed tasks (not since succeeded): coordinates, seed, error, traceback, attempts."""
        done = {c["task_id"] for c in self._sidecars("records")}
        return [f for f in self._sidecars("failures") if f["task_id"] not in done]

    def status(self) -> list[dict[str, Any]]:
        """Per (size, rate): ``size_m``, ``rate_per_s``, ``done``, ``failed``, ``remaining``
        and ``damaged``.

        A task is done when its record passes the check the runner makes before it skips a
        task (:meth:`check_record` with the ``.npz`` hashed): a damaged record (a truncated or
        altered file) is not done but ``remaining``, since the next run quarantines and redoes
        it, and is also counted in ``damaged``.
        """
        states = self.states(arrays=True)
        spec = self.spec
        rows = []
        for i, size in enumerate(spec.sizes):
            for j, rate in enumerate(spec.rates):
                counts = {"done": 0, "failed": 0, "remaining": 0, "damaged": 0}
                for k in range(spec.realizations):
                    s = states[task_id(i, j, k)]
                    counts[s if s in ("done", "failed") else "remaining"] += 1
                    counts["damaged"] += s == "corrupt"
                rows.append({"size_m": size, "rate_per_s": rate, **counts})
        return rows

    def to_dataframe(self):
        """pandas DataFrame, one row per recorded realization (the ``frames`` extra;
        :func:`ratescale.campaign.frames.to_dataframe`)."""
        return to_dataframe(self)

    def to_dataset(self):
        """xarray Dataset of the scalars over size × rate × realization, SI units in the
        attributes (the ``frames`` extra; :func:`ratescale.campaign.frames.to_dataset`)."""
        return to_dataset(self)

    def write_tables(self) -> None:
        """Rewrite ``table.csv`` (one row per task) and ``summary.csv`` (per cell)."""
        from ratescale.campaign.summary import summarize

        table = self.table()
        atomic_write_bytes(self.path / "table.csv", table_to_csv(table).encode())
        if "nominal_strength_pa" in table or not np.any(table["status"] == "done"):
            atomic_write_bytes(self.path / "summary.csv",
                               table_to_csv(summarize(table)).encode())
        # else: a task function without sigma_N (``--task-fn``); no summary, and no failure
        # at the end of a finished campaign.


def table_to_csv(table: dict[str, np.ndarray]) -> str:
    """CSV text of a dict of equal-length 1-D arrays (floats with 17 significant digits)."""
    out = io.StringIO()
    writer = csv.writer(out, lineterminator="\n")
    names = list(table)
    writer.writerow(names)
    n = len(next(iter(table.values()))) if table else 0
    for row in range(n):
        cells = []
        for name in names:
            v = table[name][row]
            if isinstance(v, (float, np.floating)):
                cells.append("" if math.isnan(v) else repr(float(v)))
            else:
                cells.append(str(v))
        writer.writerow(cells)
    return out.getvalue()


def _is_store(path: pathlib.Path) -> bool:
    return (path / "manifest.json").is_file()


def _try_lock(path: pathlib.Path, create: bool = True) -> int | None:
    """The descriptor of ``path/.lock`` locked exclusively, or None when another process (or
    another descriptor of this one) holds the lock; ``create=False``: None also when there is
    no lock file."""
    try:
        fd = os.open(path / ".lock", os.O_RDWR | (os.O_CREAT if create else 0), 0o644)
    except FileNotFoundError:
        if create:
            raise
        return None
    try:
        fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
    except OSError as err:
        os.close(fd)
        if err.errno in (errno.EAGAIN, errno.EACCES):
            return None
        raise
    return fd


def _lock_held(path: pathlib.Path) -> bool:
    """Whether a campaign process holds the lock of the store directory ``path`` now."""
    if not os.path.lexists(path / ".lock"):
        return False
    fd = _try_lock(path, create=False)
    if fd is None:
        return os.path.lexists(path / ".lock")
    fcntl.flock(fd, fcntl.LOCK_UN)
    os.close(fd)
    return False


#: What :func:`create_store` makes before the manifest, which it writes last.
_CREATION_DIRS = ("records", "failures", "logs")


def _creation_leftovers_only(path: pathlib.Path) -> bool:
    """Whether the directory ``path`` holds only what a store's creation makes before its
    manifest (the lock file, empty sub-directories, a temporary manifest): an unfinished
    store, or one being created right now."""
    for entry in path.iterdir():
        name = entry.name
        if name in _CREATION_DIRS and entry.is_dir() and not any(entry.iterdir()):
            continue
        if name == ".lock" and entry.is_file():
            continue
        if name.startswith(".manifest.json.") and name.endswith(".tmp"):
            continue
        return False
    return True


def _not_a_store(path: pathlib.Path) -> str:
    """Why ``path`` (no store) cannot be opened as one: the message of the InputError."""
    where = repr(str(path))
    if not os.path.lexists(path):
        return f"campaign store {where} does not exist"
    if not path.is_dir():
        hint = ""
        if path.suffix.lower() == ".toml":
            from ratescale.campaign.spec import load_spec

            try:
                store = load_spec(path, resolve_sections=False).store
                hint = f" (this campaign file's store is {str(store)!r})"
            except (InputError, ModelFileError, OSError):
                hint = (" (a campaign file's store is its `store`, default FILE.store next "
                        "to it)")
        return f"{where} is a file, not a campaign store; give the store directory{hint}"
    if _creation_leftovers_only(path) and any(path.iterdir()):
        if _lock_held(path):
            return (f"store {where} is being created by another campaign run (it holds the "
                    "store's lock); wait for it to start, then try again")
        return (f"store {where} is unfinished (its creation was interrupted: no "
                "manifest.json); `ratescale campaign run` with its campaign file creates it")
    return f"{where} is a directory but not a campaign store (no manifest.json)"


def open_store(path: str | pathlib.Path) -> Store:
    """Open an existing store for reading (and for writing by the runner).

    Raises
    ------
    InputError
        ``path`` is not a campaign store (missing, a file, a directory without a manifest,
        a store another run is still creating).
    ModelFileError
        Its manifest is unreadable or of another format.
    """
    path = pathlib.Path(path)
    if not _is_store(path):
        raise InputError(_not_a_store(path))
    try:
        manifest = json.loads((path / "manifest.json").read_bytes())
    except (OSError, ValueError) as err:
        raise ModelFileError(f"manifest of store {str(path)!r} is unreadable: {err}") from None
    if manifest.get("format") != FORMAT or manifest.get("format_version") != FORMAT_VERSION:
        raise ModelFileError(f"store {str(path)!r} has format {manifest.get('format')!r} "
                             f"version {manifest.get('format_version')!r}; this version reads "
                             f"{FORMAT!r} version {FORMAT_VERSION}")
    store = Store(path, manifest)
    store.spec  # validates the spec held in the manifest
    return store


class _CreatedMeanwhile(Exception):
    """Another run created the store between our look at the directory and our lock."""


def create_store(path: str | pathlib.Path, spec: CampaignSpec, *, lock: bool = False) -> Store:
    """Create an empty store for ``spec`` at ``path`` (a missing or empty directory, or the
    leftovers of a creation that was interrupted).

    The store's lock is taken before anything is written in it, so that another run sees a
    store being created, not a directory of unknown content; ``lock``: keep it (the caller
    then :meth:`Store.unlock` s), else release it once the manifest is written.
    """
    path = pathlib.Path(path)
    if path.exists() and (not path.is_dir() or not _creation_leftovers_only(path)):
        raise InputError(f"cannot create a store at {str(path)!r}: it exists and is not an "
                         "empty directory")
    path.mkdir(parents=True, exist_ok=True)
    manifest = {
        "format": FORMAT, "format_version": FORMAT_VERSION, "spec_digest": spec.digest,
        "package_version": __version__, "created_utc": _utc_now(), "spec": spec.canonical(),
        "runs": [],
    }
    store = Store(path, manifest)
    try:
        store.lock()      # also makes records/, failures/, logs/
    except InputError:
        raise InputError(f"store {str(path)!r} is being created by another campaign run (it "
                         "holds the store's lock); wait for it or use another --store") from None
    try:
        if _is_store(path):
            raise _CreatedMeanwhile
        store._write_manifest()
    except BaseException:
        store.unlock()
        raise
    if not lock:
        store.unlock()
    return store


def prepare_store(spec: CampaignSpec, path: str | pathlib.Path | None = None, *,
                  new_store: bool = False, lock: bool = False
                  ) -> tuple[Store, pathlib.Path | None]:
    """Open the store of ``spec`` (creating it if needed), refusing one made by another spec.

    Returns the store and, when ``new_store`` set an old store aside, where it went.
    ``lock``: the store is returned locked (:meth:`Store.lock`), taken before the store is
    created, changed or moved aside; without it the lock is held only while doing so.

    Raises
    ------
    InputError
        The store's digest differs from ``spec.digest`` and ``new_store`` is false, the path
        exists and is not a store, or another campaign process holds the store's lock.
    """
    if path is None:
        path = spec.store
    if path is None:
        raise InputError("the campaign names no store; give --store PATH")
    path = pathlib.Path(path)
    for _ in range(3):   # another run may create the store while we look
        try:
            return _prepare_store(spec, path, new_store, lock)
        except _CreatedMeanwhile:
            continue
    raise InputError(f"store {str(path)!r} keeps being created by other campaign runs; "
                     "try again")


def _prepare_store(spec: CampaignSpec, path: pathlib.Path, new_store: bool, lock: bool
                   ) -> tuple[Store, pathlib.Path | None]:
    moved = None
    if os.path.lexists(path) and not path.is_dir():
        raise InputError(f"store {str(path)!r} is a file, not a directory")
    if _is_store(path):
        store = open_store(path)
        store.lock()
        keep = False
        try:
            if store.digest == spec.digest:
                store.extend_realizations(spec.realizations)
                keep = lock
                return store, None
            if not new_store:
                raise InputError(
                    f"store {str(path)!r} holds records of a different campaign spec (digest "
                    f"{store.digest[:12]} vs {spec.digest[:12]} of this file); use --new-store "
                    "to set the old store aside and start a new one, or --store PATH")
            stamp = datetime.now(timezone.utc).strftime("%Y%m%dT%H%M%SZ")
            moved = path.with_name(f"{path.name}.superseded-{stamp}")
            shutil.move(str(path), str(moved))
        finally:
            if not keep:
                store.unlock()
    elif path.is_dir() and any(path.iterdir()):
        if not _creation_leftovers_only(path):
            raise InputError(f"{str(path)!r} exists, is not empty and is not a campaign store; "
                             "choose another --store")
        if _lock_held(path):
            raise InputError(f"store {str(path)!r} is being created by another campaign run "
                             "(it holds the store's lock); wait for it or use another --store")
        # else: a creation that was interrupted; it is done again.
    return create_store(path, spec, lock=lock), moved
