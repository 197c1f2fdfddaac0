"""Output paths that cannot be written: one line naming the path, exit 2, nothing created.

Every command that writes checks its output path before its work (a simulation, a fit) and
the CLI reports what the system still refuses as one line; these tests feed each command an
existing file where a directory belongs, a directory where a file belongs, a path under a
regular file, and a directory it may not write in.
"""

from __future__ import annotations

import pathlib

import pytest

from ratescale.cli.main import main

from cli_checks import run_in_read_only_directory  # tests/cli_checks.py, beside this file


def _tree(root: pathlib.Path) -> dict:
    """Every path below ``root`` with its size and modification time."""
    return {p: (p.stat().st_size, p.stat().st_mtime_ns) for p in root.rglob("*")}


def _run(args, capsys):
    rc = main([str(a) for a in args])
    out, err = capsys.readouterr()
    return rc, out, err


def _assert_one_line(rc, out, err, *expected):
    assert "Traceback" not in out + err
    assert rc == 2, (out, err)
    lines = err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("ratescale: error: "), err
    for text in expected:
        assert text in lines[0], lines[0]


def _commands(target: pathlib.Path) -> dict:
    """The writing commands with ``target`` as their output directory (or file)."""
    return {
        "simulate": ["simulate", "--size", "50um", "--rate", "1e5", "--out", target],
        "mesh": ["mesh", "--size", "50um", "--out", target],
        "report": ["report", "no-such-store", "--out", target],
        "validation --figures": ["validation", "no-such-store", "--figures", target,
                                 "--document", target.parent / "doc.md"],
        "validation --data": ["validation", "no-such-store", "--data", target,
                              "--document", target.parent / "doc.md",
                              "--figures", target.parent / "figs"],
    }


EXAMPLES = pathlib.Path(__file__).parents[1] / "examples" / "measured_strengths"
MODEL = pathlib.Path(__file__).parents[1] / "src" / "ratescale" / "data" / "aln_example_model.json"


def _file_commands(target: pathlib.Path) -> dict:
    """The commands that write one file, with ``target`` as that file."""
    return {
        "fit": ["fit", EXAMPLES / "synthetic_strengths.csv", "--structure", "paper", "--no-ml",
                "--out", target],
        "export-fe": ["export-fe", "--model", MODEL, "--element-size", "1mm", "--rates", "1e4",
                      "--out", target],
        "validation --document": ["validation", "no-such-store", "--document", target,
                                  "--figures", target.parent / "figs"],
        "predict --plot": ["predict", "--sizes", "50um:1mm:5", "--rates", "1", "--plot",
                           target],
    }


def _a_file(root: pathlib.Path) -> pathlib.Path:
    path = root / "a-file"
    path.write_text("keep me")
    return path


def _a_directory(root: pathlib.Path) -> pathlib.Path:
    path = root / "a-dir"
    path.mkdir()
    return path


#: situation -> (the commands, what exists, the output path given, what the line says)
SITUATIONS = {
    "a file where a directory belongs": (_commands, _a_file, lambda p: p,
                                         ("is a file, not a directory",)),
    "a directory under a regular file": (_commands, _a_file, lambda p: p / "sub" / "dir",
                                         ("cannot be created", "is a file, not a directory")),
    "a directory where a file belongs": (_file_commands, _a_directory, lambda p: p,
                                         ("is a directory",)),
    "a file under a regular file": (_file_commands, _a_file, lambda p: p / "out.csv",
                                    ("not a directory",)),
}


@pytest.mark.parametrize("situation, command", [
    (situation, command) for situation, (table, *_) in SITUATIONS.items()
    for command in table(pathlib.Path("x"))])
def test_an_output_path_that_cannot_be_written(situation, command, tmp_path, capsys):
    table, make, output_of, expected = SITUATIONS[situation]
    existing = make(tmp_path)
    before = _tree(tmp_path)
    _assert_one_line(*_run(table(output_of(existing))[command], capsys), str(existing),
                     *expected)
    assert _tree(tmp_path) == before


def test_read_only_directory():
    """A directory without write permission (as root, run as `nobody`)."""
    done, locked, left = run_in_read_only_directory(
        lambda base, locked: ["mesh", "--size", "50um", "--out", locked / "mesh"])
    _assert_one_line(done.returncode, done.stdout, done.stderr, str(locked),
                     "no permission to write")
    assert left == []
