"""The runner: same records whatever the backend, the worker count, a kill or a crash."""

from __future__ import annotations

import os
import pathlib
import signal
import subprocess
import sys
import textwrap
import time

import pytest

from ratescale.campaign.runner import run_campaign
from ratescale.campaign.store import open_store
from ratescale.errors import InputError

from campaign_fake import fake_task
from campaign_helpers import assert_same_records, record_contents

HERE = pathlib.Path(__file__).resolve().parent


def test_one_and_two_workers_and_inline_give_identical_records(spec_factory):
    records = {}
    for workers in (0, 1, 2):
        spec = spec_factory(name=f"w{workers}")
        report = run_campaign(spec, workers=workers, task_fn=fake_task)
        assert report.succeeded == 12 and report.failed == 0
        records[workers] = record_contents(spec.store)
    assert len(records[0]) == 12
    assert_same_records(records[0], records[1])
    assert_same_records(records[1], records[2])


@pytest.mark.parametrize("processes", [False, True], ids=["threads", "processes"])
def test_dask_local_cluster_gives_the_local_pool_records(spec_factory, processes):
    # Dask is a test dependency (pyproject `test` extra): a missing one must fail, not skip.
    import distributed
    pool_spec = spec_factory(name="pool", solver={"fail_realizations": [1]})
    run_campaign(pool_spec, workers=2, task_fn=fake_task)
    dask_spec = spec_factory(name="dask", solver={"fail_realizations": [1]})
    # threads: one worker with two threads in this process; processes: two worker processes.
    with distributed.LocalCluster(n_workers=2 if processes else 1,
                                  threads_per_worker=1 if processes else 2, processes=processes,
                                  dashboard_address=None) as cluster:
        report = run_campaign(dask_spec, scheduler=cluster.scheduler_address, task_fn=fake_task)
    assert report.backend.startswith("dask:") and (report.succeeded, report.failed) == (8, 4)
    assert_same_records(record_contents(pool_spec.store), record_contents(dask_spec.store))
    failed_pool = sorted(f["task_id"] for f in open_store(pool_spec.store).failures())
    failed_dask = sorted(f["task_id"] for f in open_store(dask_spec.store).failures())
    assert failed_pool == failed_dask and len(failed_dask) == 4


def test_unreachable_scheduler_is_an_input_error(spec_factory):
    with pytest.raises(InputError, match="cannot reach the Dask scheduler"):
        run_campaign(spec_factory(), scheduler="tcp://127.0.0.1:9", task_fn=fake_task,
                     connect_timeout_s=1.0)


def test_failures_are_recorded_and_retried(spec_factory, tmp_path):
    flag = tmp_path / "still-failing"
    flag.write_text("")
    spec = spec_factory(solver={"fail_realizations": [0, 2], "fail_while_file": str(flag)})
    first = run_campaign(spec, workers=2, task_fn=fake_task)
    assert (first.succeeded, first.failed) == (4, 8)
    again = run_campaign(spec, workers=2, task_fn=fake_task)   # failed ones are not retried
    assert (again.ran, again.skipped_failed, again.already_done) == (0, 8, 4)
    retry = run_campaign(spec, workers=2, task_fn=fake_task, retry_failed=True)
    assert (retry.ran, retry.failed) == (8, 8)
    assert {f["attempts"] for f in open_store(spec.store).failures()} == {2}
    flag.unlink()
    fixed = run_campaign(spec, workers=2, task_fn=fake_task, retry_failed=True)
    assert (fixed.ran, fixed.succeeded) == (8, 8)
    store = open_store(spec.store)
    assert store.failures() == [] and all(r["done"] == 3 for r in store.status())
    reference = spec_factory(name="ref")
    run_campaign(reference, workers=0, task_fn=fake_task)
    assert_same_records(record_contents(spec.store), record_contents(reference.store))


@pytest.mark.parametrize("crasher", [1, 5])
def test_a_crashing_worker_process_fails_only_its_task(spec_factory, crasher):
    # One realization kills its worker process every time; the others are healthy and some
    # of them are in flight or queued when the pool breaks.
    spec = spec_factory(sizes=("50um",), rates=(1,), realizations=7,
                        solver={"crash_realizations": [crasher], "sleep_s": 0.05})
    report = run_campaign(spec, workers=2, task_fn=fake_task)
    store = open_store(spec.store)
    assert report.succeeded == 6 and report.failed == 1
    [failure] = store.failures()
    assert failure["realization"] == crasher and "BrokenProcessPool" in failure["error"]
    reference = spec_factory(name="ref", sizes=("50um",), rates=(1,), realizations=7)
    run_campaign(reference, workers=0, task_fn=fake_task)
    expected = {k: v for k, v in record_contents(reference.store).items()
                if not k.endswith(f"-n{crasher:05d}")}
    assert_same_records(record_contents(spec.store), expected)


DRIVER = textwrap.dedent("""
    import sys
    sys.path.insert(0, {here!r})
    from campaign_fake import fake_task
    from campaign_helpers import fake_spec
    from ratescale.campaign.runner import run_campaign
    spec = fake_spec({store!r}, realizations=6, solver={{"sleep_s": 0.15}})
    run_campaign(spec, workers=2, task_fn=fake_task)
""")


def test_sigkill_mid_campaign_then_rerun_loses_nothing(spec_factory, tmp_path):
    store = tmp_path / "killed"
    proc = subprocess.Popen([sys.executable, "-c", DRIVER.format(here=str(HERE), store=str(store))],
                            start_new_session=True)
    try:
        deadline = time.monotonic() + 60
        while time.monotonic() < deadline:
            if len(list((store / "records").glob("*.json"))) >= 6:
                break
            time.sleep(0.02)
        os.kill(proc.pid, signal.SIGKILL)           # the campaign process, without warning
        proc.wait(10)
    finally:
        try:
            os.killpg(proc.pid, signal.SIGKILL)     # and its orphaned workers, if any remain
        except ProcessLookupError:
            pass
    survivors = record_contents(store)
    assert 6 <= len(survivors) < 24, "the kill should land in the middle of the campaign"
    before = {p.name: p.read_bytes() for p in (store / "records").iterdir()
              if not p.name.startswith(".")}
    spec = spec_factory(name="killed", realizations=6, solver={"sleep_s": 0.15})
    report = run_campaign(spec, workers=2, task_fn=fake_task)
    assert report.already_done == len(survivors) and report.succeeded == 24 - len(survivors)
    # Nothing that had finished was lost or rewritten ...
    for task_id in survivors:
        for name in (f"{task_id}.json", f"{task_id}.npz"):
            assert (store / "records" / name).read_bytes() == before[name], name
    # ... and the result equals an uninterrupted run.
    reference = spec_factory(name="uninterrupted", realizations=6)
    run_campaign(reference, workers=0, task_fn=fake_task)
    assert_same_records(record_contents(store), record_contents(reference.store))


def test_all_tasks_failing_still_writes_tables(spec_factory):
    spec = spec_factory(sizes=("50um",), rates=(1,), realizations=2,
                        solver={"fail_realizations": [0, 1]})
    report = run_campaign(spec, workers=0, task_fn=fake_task)
    assert report.failed == 2 and (spec.store / "summary.csv").read_text().count("\n") == 2


def test_interrupt_stops_the_workers_and_keeps_records(spec_factory):
    import multiprocessing

    # Realization 0 is quick; the others would sleep a minute each.
    spec = spec_factory(sizes=("50um",), rates=(1,), realizations=4,
                        solver={"slow_realizations": [1, 2, 3], "slow_s": 60})

    def interrupt(outcome):
        raise KeyboardInterrupt

    start = time.monotonic()
    with pytest.raises(KeyboardInterrupt):
        run_campaign(spec, workers=2, task_fn=fake_task, on_outcome=interrupt)
    assert time.monotonic() - start < 30          # the sleeping workers were terminated
    assert multiprocessing.active_children() == []
    assert sorted(record_contents(spec.store)) == ["d00-r00-n00000"]


def test_an_unstable_explicit_task_is_recorded_as_that_tasks_failure(tmp_path):
    # Real tasks, asked to run explicitly at a fixed Δt five times the stability limit: each is
    # refused by the stability check before it steps, recorded as that task's failure (that other tasks go on is what
    # test_failures_are_recorded_and_retried shows with the fake task).
    from ratescale.campaign.spec import load_spec

    toml = tmp_path / "c.toml"
    toml.write_text(textwrap.dedent(f"""
        [campaign]
        name = "unstable"
        root_seed = 3
        realizations = 1
        sizes = ["30um"]
        rates = [1e4, 2e4]
        thickness = "10um"
        l_min = "6um"
        store = "{(tmp_path / 'store').as_posix()}"
        [material]
        [field]
        [solver]
        integrator = "explicit"
        dt = 2e-9
        """))
    spec = load_spec(toml)
    report = run_campaign(spec, workers=0)
    assert (report.succeeded, report.failed) == (0, 2)
    table = open_store(spec.store).table()
    assert list(table["status"]) == ["failed", "failed"]
    errors = [f.read_text() for f in (pathlib.Path(spec.store) / "failures").glob("*.json")]
    assert len(errors) == 2 and all("exceeds the explicit stability limit" in e for e in errors)


def test_progress_into_a_log_is_one_line_at_the_start_and_one_per_task(spec_factory, capsys,
                                                                        monkeypatch):
    """Under pytest stdout is not a terminal, as under nohup or in a batch job: no bar, but
    plain lines on stderr with the counts, the last without an ETA; stdout stays empty. A
    FORCE_COLOR in the environment (rich then takes a pipe for a terminal) changes nothing."""
    monkeypatch.setenv("FORCE_COLOR", "1")
    spec = spec_factory(name="log")
    report = run_campaign(spec, workers=0, task_fn=fake_task, progress=True)
    out, err = capsys.readouterr()
    lines = err.strip().splitlines()
    assert out == "" and report.ran == 12
    assert lines[0] == f"{spec.name} (inline): 12 tasks to run"
    assert len(lines) == 1 + 12
    for k, line in enumerate(lines[1:], 1):
        assert line.startswith(f"{spec.name} (inline): {k} of 12 done, 0 failed; elapsed ")
        assert ("left" in line) == (k < 12)
    # A resumed run has nothing to do: no lines at all.
    run_campaign(spec, workers=0, task_fn=fake_task, progress=True)
    assert capsys.readouterr() == ("", "")


def test_progress_into_a_log_of_a_long_run_is_a_line_per_tenth_and_per_failure():
    """40 tasks: a line at the start, then at every 4th task, after the failure (task 6) and
    at the end; nothing in between (all within a minute here)."""
    import io

    from ratescale.campaign.runner import _Progress

    stream = io.StringIO()
    progress = _Progress(40, True, "long", stream=stream)
    for k in range(1, 41):
        progress.advance(ok=k != 6)
    progress.close()
    lines = stream.getvalue().splitlines()
    assert lines[0] == "long: 40 tasks to run"
    done = [int(line.split(": ")[1].split(" of ")[0]) for line in lines[1:]]
    assert done == [4, 6, 10, 14, 18, 22, 26, 30, 34, 38, 40]
    assert all(" 1 failed" in line for line in lines[2:]) and " 0 failed" in lines[1]
