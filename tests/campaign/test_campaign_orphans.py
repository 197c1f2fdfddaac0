"""A campaign driver killed without warning takes its worker processes with it.

``kill -9`` of ``ratescale campaign run`` (or the OOM killer choosing it) used to leave the
pool's workers computing their tasks for as long as those take, and the multiprocessing
resource tracker waiting for them. The processes are found through ``/proc`` (Linux).
"""

from __future__ import annotations

import os
import pathlib
import signal
import subprocess
import sys
import textwrap
import time

import pytest

from campaign_helpers import campaign_toml

pytestmark = pytest.mark.skipif(not sys.platform.startswith("linux") or not os.path.isdir("/proc"),
                                reason="finds the worker processes through /proc")

#: A task function that says it started, then computes for a minute (far beyond the test).
SLOW_MODULE = textwrap.dedent("""
    import os
    import pathlib
    import time


    def slow_task(task, params):
        marker = pathlib.Path(os.environ["ORPHAN_TEST_MARKERS"]) / f"{os.getpid()}.started"
        marker.write_text(task.task_id)
        time.sleep(60)
        raise RuntimeError("the test should have ended before this")


    def init_without_prctl(driver_pid):
        # The portable fallback alone: prctl is made unavailable, as off Linux.
        import ctypes

        def refuse(*args, **kwargs):
            raise OSError("no prctl here")

        ctypes.CDLL = refuse
        from ratescale.campaign.runner import _worker_init

        _worker_init(driver_pid)
""")

CAMPAIGN = campaign_toml("orphans", root_seed=1, realizations=4)


def _stat(pid: int) -> tuple[int, str, int] | None:
    """(ppid, state, start time in clock ticks) of a process, None when it is gone."""
    try:
        text = pathlib.Path(f"/proc/{pid}/stat").read_text()
    except OSError:
        return None
    fields = text[text.rindex(")") + 2:].split()   # the name, in parentheses, may hold spaces
    return int(fields[1]), fields[0], int(fields[19])


def _descendants(root: int) -> dict[int, int]:
    """{pid: start time} of every living descendant of ``root``."""
    children: dict[int, list[int]] = {}
    starts = {}
    for entry in os.listdir("/proc"):
        if entry.isdigit():
            info = _stat(int(entry))
            if info is not None and info[1] != "Z":
                children.setdefault(info[0], []).append(int(entry))
                starts[int(entry)] = info[2]
    found, todo = {}, [root]
    while todo:
        for child in children.get(todo.pop(), []):
            found[child] = starts[child]
            todo.append(child)
    return found


def _alive(pid: int, start: int) -> bool:
    info = _stat(pid)
    return info is not None and info[1] != "Z" and info[2] == start   # not a reused pid


def _wait_for(condition, timeout_s: float, what: str) -> None:
    deadline = time.monotonic() + timeout_s
    while not condition():
        if time.monotonic() > deadline:
            pytest.fail(f"timed out waiting for {what}")
        time.sleep(0.05)


def _kill_driver_and_check(proc: subprocess.Popen, markers: pathlib.Path, n_workers: int,
                           grace_s: float) -> None:
    try:
        _wait_for(lambda: len(list(markers.glob("*.started"))) >= n_workers
                  or proc.poll() is not None, 15, "the workers to start their tasks")
        assert proc.poll() is None, proc.communicate()
        workers = {int(p.name.split(".")[0]) for p in markers.glob("*.started")}
        helpers = _descendants(proc.pid)
        assert workers <= set(helpers), (workers, helpers)
        os.kill(proc.pid, signal.SIGKILL)           # the driver, without warning
        proc.wait(5)
        deadline = time.monotonic() + grace_s
        while time.monotonic() < deadline and any(_alive(p, s) for p, s in helpers.items()):
            time.sleep(0.1)
        survivors = {p for p, s in helpers.items() if _alive(p, s)}
        assert not survivors, (f"processes of the killed driver still alive {grace_s} s later: "
                               + "; ".join(pathlib.Path(f"/proc/{p}/cmdline").read_bytes()
                                           .replace(b"\0", b" ").decode(errors="replace")
                                           for p in survivors))
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait(5)
        try:
            os.killpg(proc.pid, signal.SIGKILL)     # whatever of this test's session remains
        except (ProcessLookupError, PermissionError):
            pass


@pytest.fixture
def workdir(tmp_path):
    (tmp_path / "orphan_slow.py").write_text(SLOW_MODULE)
    (tmp_path / "c.toml").write_text(CAMPAIGN)
    (tmp_path / "markers").mkdir()
    env = dict(os.environ, ORPHAN_TEST_MARKERS=str(tmp_path / "markers"),
               PYTHONPATH=os.pathsep.join([str(tmp_path), os.environ.get("PYTHONPATH", "")]))
    return tmp_path, env


def test_sigkill_of_campaign_run_ends_its_workers(workdir):
    tmp_path, env = workdir
    proc = subprocess.Popen(
        [sys.executable, "-m", "ratescale.cli.main", "campaign", "run", "c.toml", "--workers",
         "2", "--no-progress", "--task-fn", "orphan_slow:slow_task"],
        cwd=tmp_path, env=env, start_new_session=True, stdout=subprocess.PIPE,
        stderr=subprocess.PIPE)
    # The workers and the resource tracker; the kernel kills the workers at once
    # (PR_SET_PDEATHSIG), the tracker ends when they are gone.
    _kill_driver_and_check(proc, tmp_path / "markers", n_workers=2, grace_s=10)


DRIVER = textwrap.dedent("""
    import concurrent.futures as cf
    import multiprocessing
    import os
    import time

    from orphan_slow import init_without_prctl, slow_task

    pool = cf.ProcessPoolExecutor(1, mp_context=multiprocessing.get_context("spawn"),
                                  initializer=init_without_prctl, initargs=(os.getpid(),))
    pool.submit(slow_task, None, None)
    time.sleep(60)
""")


def test_without_prctl_the_workers_poll_for_their_driver(workdir):
    tmp_path, env = workdir
    # slow_task writes task.task_id: give it an object with one.
    (tmp_path / "orphan_slow.py").write_text(SLOW_MODULE.replace(
        "marker.write_text(task.task_id)", "marker.write_text(str(task))"))
    proc = subprocess.Popen([sys.executable, "-c", DRIVER], cwd=tmp_path, env=env,
                            start_new_session=True, stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE)
    _kill_driver_and_check(proc, tmp_path / "markers", n_workers=1, grace_s=5)


def test_a_worker_whose_driver_is_already_gone_exits_at_once():
    import concurrent.futures as cf
    import multiprocessing

    from ratescale.campaign.runner import _worker_init

    # The driver pid it is given is not its parent's: as if the driver died before the worker
    # got to its initializer.
    pool = cf.ProcessPoolExecutor(1, mp_context=multiprocessing.get_context("spawn"),
                                  initializer=_worker_init, initargs=(os.getpid() + 10**7,))
    start = time.monotonic()
    with pytest.raises(cf.process.BrokenProcessPool):
        pool.submit(time.sleep, 30).result(timeout=20)
    assert time.monotonic() - start < 15
    pool.shutdown(wait=True)
