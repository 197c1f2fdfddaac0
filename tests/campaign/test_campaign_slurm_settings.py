"""The [slurm] table, its job script, and the bad input of --slurm/--scheduler (no SLURM needed).

What a real SLURM does with the jobs is tested in test_campaign_slurm.py (make validate).
"""

from __future__ import annotations

import pickle

import pytest

from ratescale.campaign.environment import WORKER_ENV
from ratescale.campaign.runner import run_campaign
from ratescale.campaign.slurm import SlurmSettings, job_script, slurm_from_mapping
from ratescale.campaign.spec import load_spec
from ratescale.cli.main import main
from ratescale.errors import InputError

from campaign_fake import fake_task

CAMPAIGN = """
[campaign]
name = "paper grid"
root_seed = 3
realizations = 2
sizes = ["50um"]
rates = [1e4]
store = "st"
"""

SLURM = """
[slurm]
queue = "compute"
account = "myproject"
walltime = "12:00:00"
cores = 16
memory = "64GB"
jobs = 20
min_jobs = 1
prologue = ["source /opt/ratescale/.venv/bin/activate", "export NUMBA_CACHE_DIR=$TMPDIR/numba"]
directives = ["--qos=normal"]
python = "/opt/ratescale/.venv/bin/python"
interface = "ib0"
"""


def write(tmp_path, text, name="c.toml"):
    path = tmp_path / name
    path.write_text(text)
    return path


def test_the_table_is_read_but_not_part_of_what_the_records_mean(tmp_path):
    plain = load_spec(write(tmp_path, CAMPAIGN, "plain.toml"))
    spec = load_spec(write(tmp_path, CAMPAIGN + SLURM))
    assert plain.slurm == SlurmSettings()
    assert spec.slurm == SlurmSettings(
        queue="compute", account="myproject", walltime="12:00:00", cores=16, memory="64GB",
        jobs=20, min_jobs=1, prologue=("source /opt/ratescale/.venv/bin/activate",
                                       "export NUMBA_CACHE_DIR=$TMPDIR/numba"),
        directives=("--qos=normal",), python="/opt/ratescale/.venv/bin/python",
        interface="ib0")
    # Where the tasks run changes no record: same digest, same canonical spec (manifest).
    assert spec.digest == plain.digest and spec.canonical() == plain.canonical()
    assert pickle.loads(pickle.dumps(spec)) == spec


def test_job_script_maps_every_key_onto_slurmcluster(tmp_path):
    script = job_script(load_spec(write(tmp_path, CAMPAIGN + SLURM)).slurm, "paper grid",
                        "tcp://login1:8786")
    lines = script.splitlines()
    for directive in ("-J ratescale-paper_grid", "-p compute", "-A myproject", "-t 12:00:00",
                      "-n 1", "--cpus-per-task=16", "--qos=normal",
                      # dask-jobqueue's rounding of 64 GB up to whole GiB
                      "--mem=60G"):
        assert f"#SBATCH {directive}" in lines, directive
    exports, activate, numba, command = lines[-4:]
    assert exports.split()[0] == "export"
    assert dict(kv.split("=") for kv in exports.split()[1:]) == WORKER_ENV
    assert (activate, numba) == ("source /opt/ratescale/.venv/bin/activate",
                                 "export NUMBA_CACHE_DIR=$TMPDIR/numba")
    words = command.split()
    assert words[:4] == ["/opt/ratescale/.venv/bin/python", "-m", "distributed.cli.dask_worker",
                         "tcp://login1:8786"]
    # 16 single-threaded workers of 64 GB / 16 = 4e9 B = 3.73 GiB each, on the given interface
    for flag, value in (("--nworkers", "16"), ("--nthreads", "1"), ("--interface", "ib0"),
                        ("--memory-limit", "3.73GiB")):
        assert words[words.index(flag) + 1] == value, flag


def test_defaults_ask_for_one_core_and_4_gb_per_core():
    script = job_script(SlurmSettings(cores=2), "t").splitlines()
    assert "#SBATCH --cpus-per-task=2" in script and "#SBATCH -t 01:00:00" in script
    assert "#SBATCH --mem=8G" in script                  # 2 × 4 GB, rounded up to GiB
    assert not any(line.startswith(("#SBATCH -p", "#SBATCH -A")) for line in script)


@pytest.mark.parametrize("table, words", [
    ({"qeue": "x"}, ["unknown key 'qeue'", "[slurm]", "queue"]),
    ({"cores": 0}, ["slurm.cores", ">= 1"]),
    ({"jobs": 2.5}, ["slurm.jobs"]),
    ({"jobs": 2, "min_jobs": 3}, ["min_jobs = 3", "jobs = 2"]),
    ({"memory": "lots"}, ["slurm.memory", "16GB"]),
    ({"walltime": "soon"}, ["slurm.walltime", "HH:MM:SS"]),
    ({"prologue": "source x"}, ["slurm.prologue", "list of strings"]),
    ({"queue": ""}, ["slurm.queue", "non-empty"]),
])
def test_bad_table_names_key_and_reason(table, words):
    with pytest.raises(InputError) as info:
        slurm_from_mapping(table)
    for word in words:
        assert word in str(info.value)


def test_bad_table_in_a_file_is_one_line_exit_2(tmp_path, capsys):
    path = write(tmp_path, CAMPAIGN + "[slurm]\ncores = -1\n")
    assert main(["campaign", "run", str(path), "--slurm"]) == 2
    err = capsys.readouterr().err
    assert err.startswith("ratescale: error: ") and "slurm.cores" in err
    assert len(err.strip().splitlines()) == 1


def fake_sbatch(tmp_path, stderr: str, status: int):
    """An ``sbatch`` on PATH that answers like SLURM's when it refuses a job."""
    bin_dir = tmp_path / "bin"
    bin_dir.mkdir()
    sbatch = bin_dir / "sbatch"
    sbatch.write_text(f"#!/bin/sh\necho '{stderr}' >&2\nexit {status}\n")
    sbatch.chmod(0o755)
    return bin_dir


def existing_store(tmp_path):
    """A campaign file and its store with records, and a snapshot of the store's bytes."""
    path = write(tmp_path, CAMPAIGN)
    run_campaign(load_spec(path), workers=0, task_fn=fake_task)
    store = tmp_path / "st"
    return path, store, snapshot(store)


def snapshot(store):
    return {p.relative_to(store): p.read_bytes() for p in sorted(store.rglob("*")) if p.is_file()}


@pytest.mark.parametrize("case", ["no sbatch", "rejected", "no controller"])
@pytest.mark.parametrize("fresh", [True, False], ids=["new store", "existing store"])
def test_slurm_refusals_are_one_line_and_leave_the_store_untouched(tmp_path, monkeypatch,
                                                                    capsys, case, fresh):
    if fresh:
        path, store, before = write(tmp_path, CAMPAIGN), tmp_path / "st", None
    else:
        path, store, before = existing_store(tmp_path)
    if case == "no sbatch":
        bin_dir, expected = tmp_path / "empty", ["'sbatch' is not on PATH"]
        bin_dir.mkdir()
    elif case == "rejected":
        bin_dir = fake_sbatch(tmp_path, "sbatch: error: Batch job submission failed: Invalid "
                                        "account or account/partition combination specified", 1)
        expected = ["SLURM rejected the job script", "Invalid account or account/partition"]
    else:
        bin_dir = fake_sbatch(tmp_path, "sbatch: error: Batch job submission failed: Unable to "
                                        "contact slurm controller (connect failure)", 1)
        expected = ["cannot reach the SLURM controller", "Unable to contact slurm controller"]
    monkeypatch.setenv("PATH", str(bin_dir))
    rc = main(["campaign", "run", str(path), "--slurm", "--no-progress",
               "--task-fn", "campaign_fake:fake_task"])
    out, err = capsys.readouterr()
    assert rc == 2 and out == ""
    lines = err.strip().splitlines()
    assert lines[0].startswith("SLURM jobs of 1 core(s)")         # what it was about to ask
    assert len(lines) == 2 and lines[1].startswith("ratescale: error: --slurm: ")
    for word in expected:
        assert word in lines[1]
    if fresh:
        assert not store.exists()
    else:
        assert snapshot(store) == before


@pytest.mark.parametrize("fresh", [True, False], ids=["new store", "existing store"])
def test_unreachable_scheduler_leaves_the_store_untouched(tmp_path, fresh):
    if fresh:
        path, store, before = write(tmp_path, CAMPAIGN), tmp_path / "st", None
    else:
        path, store, before = existing_store(tmp_path)
    with pytest.raises(InputError, match="cannot reach the Dask scheduler 'tcp://127.0.0.1:9'"
                       ) as info:
        run_campaign(load_spec(path), scheduler="tcp://127.0.0.1:9", task_fn=fake_task,
                     connect_timeout_s=1.0)
    assert "\n" not in str(info.value)
    if fresh:
        assert not store.exists()
    else:
        assert snapshot(store) == before


def test_slurm_and_scheduler_together_is_an_error(tmp_path, capsys):
    rc = main(["campaign", "run", str(write(tmp_path, CAMPAIGN)), "--slurm", "--scheduler",
               "tcp://127.0.0.1:9"])
    err = capsys.readouterr().err.strip().splitlines()
    assert rc == 2 and err[-1] == "ratescale: error: give --slurm or --scheduler, not both"
    assert not (tmp_path / "st").exists()
