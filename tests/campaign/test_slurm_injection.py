"""Hostile ``[slurm]`` values: refused when the campaign file is read, before any script exists.

Every string of the table is written into the batch script (``#SBATCH -p QUEUE``, ``#SBATCH
DIRECTIVE``, the prologue's lines, ``PYTHON -m distributed.cli.dask_worker ... --interface IF``),
so a line break in one would end the ``#SBATCH`` header and add shell lines to every job. No
SLURM is needed: a fake ``sbatch`` on PATH records whether it was ever called.
"""

from __future__ import annotations

import json
import pathlib

import pytest

from ratescale.campaign.slurm import SlurmSettings, job_script, slurm_from_mapping
from ratescale.campaign.spec import load_spec
from ratescale.cli.main import main
from ratescale.errors import InputError

CAMPAIGN = """
[campaign]
name = "hostile"
root_seed = 3
realizations = 2
sizes = ["50um"]
rates = [1e4]
store = "st"
"""

#: (key, value, words of the error). Values that hold a line break, a carriage return, a NUL
#: or another control character, and values that are not what sbatch/the shell should see.
HOSTILE = [
    ("queue", "compute\ntouch /tmp/pwned", "control character"),
    ("queue", "compute\n#SBATCH --wrap=id", "control character"),
    ("queue", "compute\rtouch x", "control character"),
    ("queue", "compute x", "partition name"),
    ("queue", "compute;id", "partition name"),
    ("account", "proj\x00x", "control character"),
    ("account", "proj\u2028x", "control character"),
    ("account", "proj\u0085x", "control character"),
    ("account", "$(id)", "account name"),
    ("walltime", "12:00:00\ntouch x", "control character"),
    ("walltime", "12:00:00\n", "control character"),
    ("walltime", "soon", "HH:MM:SS"),
    ("walltime", "1-2-3", "HH:MM:SS"),
    ("walltime", "1:00:00:00", "HH:MM:SS"),
    ("walltime", "\u0661:00", "HH:MM:SS"),            # an Arabic-Indic digit is not SLURM's
    ("memory", "16GB\n", "control character"),
    ("memory", "16\u00a0GB", "16GB"),
    ("directives", ["--qos=normal\ntouch x"], "control character"),
    ("directives", ["--qos=normal --wrap=id"], "one sbatch option token"),
    ("directives", ["--qos normal"], "one sbatch option token"),
    ("directives", ["-q normal"], "one sbatch option token"),
    ("directives", ["touch x"], "one sbatch option token"),
    ("directives", ["--qos=normal", ""], "one sbatch option token"),
    ("prologue", ["source x\ntouch y"], "control character"),
    ("prologue", ["source x\rtouch y"], "control character"),
    ("prologue", ["source x\x00"], "control character"),
    ("python", "/opt/py\ntouch x", "control character"),
    ("python", "/opt/py; touch x", "a path to Python"),
    ("python", "$(touch x)", "a path to Python"),
    ("python", "/opt/py  -X", "a path to Python"),
    ("interface", "ib0\nid", "control character"),
    ("interface", "ib0 --nthreads 99", "network interface"),
    ("log_directory", "logs\n#SBATCH --wrap=id", "control character"),
    ("log_directory", "my logs", "no spaces"),
    ("log_directory", "logs/%j", "no spaces"),
]

IDS = [f"{key}-{k}" for k, (key, _, _) in enumerate(HOSTILE)]


def toml_value(value) -> str:
    # JSON strings are TOML basic strings, with \n, \r and \u0000 written as escapes.
    return json.dumps(value, ensure_ascii=True)


def write(tmp_path, table: dict, name="c.toml") -> pathlib.Path:
    path = tmp_path / name
    path.write_text(CAMPAIGN + "[slurm]\n" + "".join(f"{k} = {toml_value(v)}\n"
                                                      for k, v in table.items()))
    return path


@pytest.mark.parametrize("key, value, words", HOSTILE, ids=IDS)
def test_hostile_value_is_refused_naming_the_key(key, value, words):
    with pytest.raises(InputError) as info:
        slurm_from_mapping({key: value})
    message = str(info.value)
    assert f"slurm.{key}" in message and words in message, message
    # One line: the value is quoted with its escapes, never echoed raw.
    assert not any(ch in message for ch in "\n\r\x00\u2028\u0085"), repr(message)


@pytest.mark.parametrize("key, value, words", HOSTILE, ids=IDS)
def test_the_settings_cannot_be_built_with_it_either(key, value, words):
    # Whoever builds the settings (not only the table's reader), dask-jobqueue never sees it.
    value = tuple(value) if isinstance(value, list) else value
    with pytest.raises(InputError, match=f"slurm\\.{key}"):
        SlurmSettings(**{key: value})


def fake_sbatch(tmp_path) -> tuple[pathlib.Path, pathlib.Path]:
    """An ``sbatch`` on PATH that writes down each call (and refuses the job, so that a
    regression fails here instead of starting a cluster that waits for jobs)."""
    bin_dir = tmp_path / "bin"
    bin_dir.mkdir()
    calls = tmp_path / "sbatch-calls"
    sbatch = bin_dir / "sbatch"
    sbatch.write_text(f"#!/bin/sh\necho \"$@\" >> '{calls}'\n"
                      "echo 'sbatch: error: Batch job submission failed: fake' >&2\nexit 1\n")
    sbatch.chmod(0o755)
    return bin_dir, calls


@pytest.mark.parametrize("key, value, words", HOSTILE, ids=IDS)
def test_campaign_run_slurm_is_one_line_exit_2_and_writes_nothing(tmp_path, monkeypatch,
                                                                  capsys, key, value, words):
    import tempfile

    table = {"log_directory": str(tmp_path / "slurm-logs"), key: value}
    path = write(tmp_path, table)
    bin_dir, calls = fake_sbatch(tmp_path)
    monkeypatch.setenv("PATH", str(bin_dir))
    scripts = tmp_path / "tmp"                      # where a job script would be written
    scripts.mkdir()
    monkeypatch.setattr(tempfile, "tempdir", str(scripts))
    before = sorted(p.relative_to(tmp_path) for p in tmp_path.rglob("*"))
    rc = main(["campaign", "run", str(path), "--slurm", "--no-progress",
               "--task-fn", "campaign_fake:fake_task"])
    out, err = capsys.readouterr()
    assert rc == 2 and out == ""
    lines = err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("ratescale: error: "), err
    assert f"slurm.{key}" in lines[0] and words in lines[0]
    # Nothing was written or submitted: no store, no log directory, no script, no sbatch call.
    assert not (tmp_path / "st").exists()
    assert not (tmp_path / "slurm-logs").exists()
    assert list(scripts.iterdir()) == []
    assert not calls.exists()
    assert sorted(p.relative_to(tmp_path) for p in tmp_path.rglob("*")) == before


def test_reading_the_spec_refuses_a_multi_line_value(tmp_path):
    # A TOML multi-line string is the other way to write a line break into the file.
    path = tmp_path / "c.toml"
    path.write_text(CAMPAIGN + '[slurm]\nqueue = """compute\ntouch /tmp/pwned"""\n')
    with pytest.raises(InputError, match=r"slurm\.queue = 'compute\\ntouch /tmp/pwned' holds "
                                         r"the control character '\\n'"):
        load_spec(path)


@pytest.mark.parametrize("walltime", ["30", "30:00", "12:00:00", "2-0", "2-12", "2-12:30",
                                      "2-12:30:00", "100:00:00"])
def test_every_slurm_time_form_is_accepted(walltime):
    assert slurm_from_mapping({"walltime": walltime}).walltime == walltime
    assert f"#SBATCH -t {walltime}" in job_script(SlurmSettings(walltime=walltime),
                                                  "t").splitlines()


def test_valid_values_give_the_script_they_gave_before(tmp_path):
    table = {"queue": "compute,debug", "account": "my-project_1.x", "walltime": "1-12:00:00",
             "cores": 4, "memory": "16 GB", "jobs": 3,
             "prologue": ["source /opt/rs/.venv/bin/activate",
                          "export NUMBA_CACHE_DIR=$TMPDIR/numba\t# a tab is fine here"],
             "directives": ["--qos=normal", "--constraint=ib&haswell", "--exclusive"],
             "python": "/opt/rs/.venv/bin/python", "interface": "ib0",
             "log_directory": str(tmp_path / "logs")}
    settings = load_spec(write(tmp_path, table)).slurm
    lines = job_script(settings, "hostile", "tcp://login1:8786").splitlines()
    for line in ("#SBATCH -J ratescale-hostile", "#SBATCH -p compute,debug",
                 "#SBATCH -A my-project_1.x", "#SBATCH -t 1-12:00:00", "#SBATCH --qos=normal",
                 "#SBATCH --constraint=ib&haswell", "#SBATCH --exclusive",
                 f"#SBATCH -e {tmp_path / 'logs'}/ratescale-hostile-%J.err",
                 "source /opt/rs/.venv/bin/activate",
                 "export NUMBA_CACHE_DIR=$TMPDIR/numba\t# a tab is fine here"):
        assert line in lines, line
    header = [line for line in lines if line.startswith("#SBATCH")]
    assert len(header) == 12                # -J -e -o -p -A -n --cpus --mem -t and the three
    command = lines[-1].split()
    assert command[:2] == ["/opt/rs/.venv/bin/python", "-m"]
    assert command[command.index("--interface") + 1] == "ib0"
