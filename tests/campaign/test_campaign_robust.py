"""`ratescale campaign`: exit status of failed tasks, honest messages, status agreeing with run,
output paths checked before the work."""

from __future__ import annotations

import fcntl
import os
import pathlib
import sys

import pytest

from ratescale.campaign.runner import run_campaign
from ratescale.campaign.store import open_store, prepare_store
from ratescale.cli.main import main
from ratescale.errors import ConvergenceError, InputError

from campaign_fake import fake_task
from campaign_helpers import campaign_toml

sys.path.insert(0, str(pathlib.Path(__file__).resolve().parents[1]))
from cli_checks import run_in_read_only_directory  # noqa: E402  (tests/cli_checks.py)

#: A campaign file with ``{l_min}`` to fill in.
CAMPAIGN = campaign_toml("robust", root_seed=3, realizations=2, l_min="{l_min}")


def run(args, capsys):
    rc = main(args)
    out, err = capsys.readouterr()
    return rc, out, err


def one_line(err: str) -> str:
    lines = err.strip().splitlines()
    assert len(lines) == 1 and "Traceback" not in err, err
    return lines[0]


@pytest.fixture
def campaign_file(tmp_path):
    path = tmp_path / "c.toml"
    path.write_text(CAMPAIGN.format(l_min="6um"))
    return path


# Task functions for --task-fn (this module is importable: tests/campaign is on sys.path).
def not_converging_task(task, params):
    if task.realization == 1:
        raise ConvergenceError(f"no convergence in {task.task_id}")
    return fake_task(task, {})


def refusing_task(task, params):
    raise InputError(f"specimen of {task.task_id} is impossible")


def mixed_task(task, params):
    if task.realization == 0:
        raise InputError("impossible")
    raise ConvergenceError("no convergence")


def marker_task(task, params):
    pathlib.Path(os.environ["ROBUST_TEST_MARKER"]).write_text("ran")
    return fake_task(task, {})


# ---- exit status when tasks fail ----------------------------------------------------------------
def test_every_real_task_failing_because_of_the_spec_exits_2(tmp_path, capsys):
    path = tmp_path / "c.toml"
    path.write_text(CAMPAIGN.format(l_min="1mm"))          # l_min far beyond the specimen
    rc, out, err = run(["campaign", "run", str(path), "--workers", "0", "--no-progress"], capsys)
    line = one_line(err)
    assert rc == 2 and "ran 2 (0 ok, 2 failed)" in out
    assert "2 of the 2 tasks run failed" in line and "first error: InputError: l_min" in line
    # The failures are recorded as before; a rerun that does not retry them still says so.
    assert len(open_store(tmp_path / "st").failures()) == 2
    rc, out, err = run(["campaign", "run", str(path), "--workers", "0", "--no-progress"], capsys)
    line = one_line(err)
    assert rc == 2 and "2 failed earlier, not retried" in line and "InputError: l_min" in line


def test_tasks_failing_otherwise_exit_1(campaign_file, capsys):
    rc, out, err = run(["campaign", "run", str(campaign_file), "--workers", "0", "--no-progress",
                        "--task-fn", "test_campaign_robust:not_converging_task"], capsys)
    line = one_line(err)
    assert rc == 1 and "ran 2 (1 ok, 1 failed)" in out
    assert "1 of the 2 tasks run failed" in line
    assert "first error: ConvergenceError: no convergence in d00-r00-n00001" in line


def test_a_mix_of_user_errors_and_other_failures_exits_1(campaign_file, capsys):
    args = ["campaign", "run", str(campaign_file), "--workers", "0", "--no-progress"]
    rc, _, err = run(args + ["--task-fn", "test_campaign_robust:mixed_task"], capsys)
    assert rc == 1 and "2 of the 2 tasks run failed" in one_line(err)
    # Retried: the one that did not converge now succeeds; the user error is left (exit 2).
    rc, _, err = run(args + ["--retry-failed", "--task-fn", "test_campaign_robust:refusing_task"],
                     capsys)
    assert rc == 2 and "2 of the 2 tasks run failed" in one_line(err)
    assert run(args + ["--retry-failed", "--task-fn", "campaign_fake:fake_task"], capsys)[0] == 0
    assert run(args + ["--task-fn", "campaign_fake:fake_task"], capsys)[0] == 0


def test_the_report_names_the_first_error(spec_factory):
    spec = spec_factory(sizes=("50um",), rates=(1,), realizations=3,
                        solver={"fail_realizations": [1, 2]})
    report = run_campaign(spec, workers=0, task_fn=fake_task)
    assert report.n_failed == 2 and not report.input_errors_only
    assert report.first_error.startswith("ConvergenceError: fake non-convergence at d00-r00-n0000")
    report = run_campaign(spec, workers=0, task_fn=fake_task)
    assert (report.ran, report.skipped_failed, report.n_failed) == (0, 2, 2)
    assert report.first_error == "ConvergenceError: fake non-convergence at d00-r00-n00001"
    clean = spec_factory(name="clean", sizes=("50um",), rates=(1,), realizations=1)
    report = run_campaign(clean, workers=0, task_fn=fake_task)
    assert report.n_failed == 0 and report.first_error is None


def test_help_documents_the_exit_status(capsys):
    rc, out, _ = run(["campaign", "run", "--help"], capsys)
    assert rc == 0 and "Exit status: 0" in out and "1 when tasks failed" in " ".join(out.split())


# ---- messages that say what is the case ---------------------------------------------------------
def test_run_given_a_directory_or_a_store(tmp_path, campaign_file, capsys):
    rc, _, err = run(["campaign", "run", str(tmp_path)], capsys)
    assert rc == 2 and "is a directory, not a file; give the campaign TOML file" in one_line(err)
    assert "does not exist" not in err
    assert run(["campaign", "run", str(campaign_file), "--workers", "0", "--no-progress",
                "--task-fn", "campaign_fake:fake_task"], capsys)[0] == 0
    rc, _, err = run(["campaign", "run", str(tmp_path / "st")], capsys)
    assert rc == 2 and "is a campaign store, not a file" in one_line(err)
    rc, _, err = run(["campaign", "run", str(tmp_path / "missing.toml")], capsys)
    assert rc == 2 and "does not exist" in one_line(err)


@pytest.mark.parametrize("command", ["status", "summary"])
def test_status_and_summary_given_what_is_not_a_store(tmp_path, campaign_file, capsys, command):
    rc, _, err = run(["campaign", command, str(tmp_path)], capsys)
    assert rc == 2 and "is a directory but not a campaign store" in one_line(err)
    rc, _, err = run(["campaign", command, str(campaign_file)], capsys)
    line = one_line(err)
    assert rc == 2 and "is a file, not a campaign store; give the store directory" in line
    assert repr(str(tmp_path / "st")) in line              # the campaign file's own store
    rc, _, err = run(["campaign", command, str(tmp_path / "nothing")], capsys)
    assert rc == 2 and "campaign store" in err and "does not exist" in one_line(err)


def _hold_lock(directory: pathlib.Path) -> int:
    """Take a store directory's lock as another campaign run does while it creates it."""
    fd = os.open(directory / ".lock", os.O_RDWR | os.O_CREAT, 0o644)
    fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
    return fd


def test_a_store_being_created_by_another_run(tmp_path, campaign_file, capsys):
    store = tmp_path / "st"
    store.mkdir()
    fd = _hold_lock(store)                # the other run: lock taken, no manifest yet
    (store / "records").mkdir()
    try:
        rc, _, err = run(["campaign", "run", str(campaign_file), "--workers", "0",
                          "--no-progress", "--task-fn", "campaign_fake:fake_task"], capsys)
        line = one_line(err)
        assert rc == 2 and "is being created by another campaign run" in line
        assert "not a campaign store" not in line
        rc, _, err = run(["campaign", "status", str(store)], capsys)
        assert rc == 2 and "is being created by another campaign run" in one_line(err)
    finally:
        os.close(fd)                      # the other run died before writing its manifest
    rc, _, err = run(["campaign", "status", str(store)], capsys)
    assert rc == 2 and "unfinished" in one_line(err)
    rc, out, _ = run(["campaign", "run", str(campaign_file), "--workers", "0", "--no-progress",
                      "--task-fn", "campaign_fake:fake_task"], capsys)
    assert rc == 0 and "ran 2 (2 ok, 0 failed)" in out


def test_the_lock_is_held_from_the_creation_of_the_store(spec_factory):
    spec = spec_factory(sizes=("50um",), rates=(1,), realizations=1)
    store, _ = prepare_store(spec, lock=True)
    try:
        assert (spec.store / "manifest.json").is_file()
        with pytest.raises(InputError, match="another campaign process"):
            run_campaign(spec, workers=0, task_fn=fake_task)
        with pytest.raises(InputError, match="another campaign process"):
            prepare_store(spec)
    finally:
        store.unlock()
    assert run_campaign(spec, workers=0, task_fn=fake_task).succeeded == 1


def test_a_busy_store_is_not_moved_aside(spec_factory):
    spec = spec_factory(sizes=("50um",), rates=(1,), realizations=1)
    store, _ = prepare_store(spec, lock=True)
    try:
        other = spec_factory(sizes=("50um",), rates=(1,), realizations=1, root_seed=99)
        with pytest.raises(InputError, match="another campaign process"):
            run_campaign(other, workers=0, task_fn=fake_task, new_store=True)
        assert open_store(spec.store).digest == spec.digest
    finally:
        store.unlock()


# ---- status agrees with run ---------------------------------------------------------------------
def test_status_counts_a_truncated_record_as_run_does(spec_factory, capsys):
    spec = spec_factory(realizations=3)                     # 2 sizes × 2 rates × 3
    run_campaign(spec, workers=0, task_fn=fake_task)
    npz = spec.store / "records" / "d01-r00-n00002.npz"
    npz.write_bytes(b"")                                    # truncated to zero bytes
    rows = open_store(spec.store).status()
    assert sum(r["done"] for r in rows) == 11
    assert sum(r["remaining"] for r in rows) == 1 and sum(r["damaged"] for r in rows) == 1
    rc, out, _ = run(["campaign", "status", str(spec.store)], capsys)
    assert rc == 0 and "damaged" in out and "damaged records: 1 (" in out
    assert "│       all │            │   11 │      0 │         1 │       1 │" in out
    # run agrees: one corrupt record, redone; then status has nothing left.
    report = run_campaign(spec, workers=0, task_fn=fake_task)
    assert (report.already_done, report.corrupt, report.ran) == (11, 1, 1)
    rows = open_store(spec.store).status()
    assert sum(r["done"] for r in rows) == 12 and not any(r["damaged"] for r in rows)
    rc, out, _ = run(["campaign", "status", str(spec.store)], capsys)
    assert rc == 0 and "damaged" not in out


def test_status_counts_a_record_with_altered_arrays_as_run_does(spec_factory):
    spec = spec_factory(sizes=("50um",), rates=(1,), realizations=2)
    run_campaign(spec, workers=0, task_fn=fake_task)
    npz = spec.store / "records" / "d00-r00-n00001.npz"
    data = bytearray(npz.read_bytes())
    data[len(data) // 2] ^= 0xFF                             # same size, another checksum
    npz.write_bytes(bytes(data))
    [row] = open_store(spec.store).status()
    assert (row["done"], row["remaining"], row["damaged"]) == (1, 1, 1)
    assert run_campaign(spec, workers=0, task_fn=fake_task).corrupt == 1


# ---- output paths checked before the work -------------------------------------------------------
@pytest.fixture
def marker(tmp_path, monkeypatch):
    path = tmp_path / "task-ran"
    monkeypatch.setenv("ROBUST_TEST_MARKER", str(path))
    return path


def _run_to(store, campaign_file, capsys):
    return run(["campaign", "run", str(campaign_file), "--store", str(store), "--workers", "0",
                "--no-progress", "--task-fn", "test_campaign_robust:marker_task"], capsys)


def test_store_path_that_is_a_file(tmp_path, campaign_file, marker, capsys):
    (tmp_path / "f").write_text("x")
    rc, _, err = _run_to(tmp_path / "f", campaign_file, capsys)
    assert rc == 2 and "--store" in err and "is a file, not a directory" in one_line(err)
    assert not marker.exists() and (tmp_path / "f").read_text() == "x"


def test_store_path_under_a_file(tmp_path, campaign_file, marker, capsys):
    (tmp_path / "f").write_text("x")
    rc, _, err = _run_to(tmp_path / "f" / "st", campaign_file, capsys)
    assert rc == 2 and "cannot be created" in one_line(err) and "is a file" in err
    assert not marker.exists()


def test_store_of_the_campaign_file_under_a_file(tmp_path, marker, capsys):
    (tmp_path / "f").write_text("x")
    path = tmp_path / "c.toml"
    path.write_text(CAMPAIGN.format(l_min="6um").replace('store = "st"', 'store = "f/st"'))
    rc, _, err = run(["campaign", "run", str(path), "--workers", "0", "--no-progress",
                      "--task-fn", "test_campaign_robust:marker_task"], capsys)
    assert rc == 2 and "store" in err and "cannot be created" in one_line(err)
    assert not marker.exists()


@pytest.mark.parametrize("store", ["locked/st", "locked"])
def test_store_path_not_writable(store):
    """A store path in a directory without write permission (as root, run as `nobody`):
    one line, exit 2, and nothing written there."""
    def args(base, locked):
        spec = base / "c.toml"
        spec.write_text(CAMPAIGN.format(l_min="6um"))
        spec.chmod(0o644)
        return ["campaign", "run", spec, "--store", base / store, "--workers", "0",
                "--no-progress"]

    done, _, left = run_in_read_only_directory(args)
    assert done.returncode == 2 and "no permission" in one_line(done.stderr)
    assert left == []
