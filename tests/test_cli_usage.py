"""Usage errors of every command: a usage line (or the help) on stderr, exit 2, no traceback.

The commands are discovered from the application itself, so a new command or option is
covered without editing this file; an explicit table adds cases found by hand.
"""

from __future__ import annotations

import inspect
import pathlib
import subprocess
import sys
import typing

import pytest
import typer.main

import ratescale.cli.main as cli_main
import ratescale.cli.root as cli_root
from ratescale.cli.main import main

ROOT = typer.main.get_command(cli_main.app)


def _walk(command, path=()):
    """(path, command) for the root, every group and every command below it."""
    yield path, command
    for name, sub in sorted(getattr(command, "commands", {}).items()):
        yield from _walk(sub, (*path, name))


def _is_group(command) -> bool:
    return hasattr(command, "commands")


def _name(path) -> str:
    return " ".join(("ratescale", *path))


def _value_options(command) -> list:
    return [p for p in command.params
            if p.param_type_name == "option" and not p.is_flag and not p.count]


def _is_number(annotation) -> bool:
    """int or float, also inside Optional[...]."""
    return annotation in (int, float) or any(_is_number(a) for a in typing.get_args(annotation))


def _numeric_options(command) -> list:
    hints = typing.get_type_hints(inspect.unwrap(command.callback))
    return [p for p in _value_options(command) if _is_number(hints.get(p.name))]


def _discovered_cases():
    for path, command in _walk(ROOT):
        name = _name(path)
        yield pytest.param([*path, "--bogus", "1"], "No such option: --bogus",
                           id=f"{name} --bogus 1")
        yield pytest.param([*path, "--help=1"], "Option '--help' does not take a value",
                           id=f"{name} --help=1")
        if _is_group(command):
            yield pytest.param(list(path), "Commands:", id=f"{name} (no sub-command)")
            yield pytest.param([*path, "bogus"], "No such command 'bogus'", id=f"{name} bogus")
            continue
        if any(p.required for p in command.params):
            yield pytest.param(list(path), "Missing", id=f"{name} (required missing)")
        for option in _value_options(command)[:1]:
            yield pytest.param([*path, option.opts[0]], "requires an argument",
                               id=f"{name} {option.opts[0]} (value missing)")
        for option in _numeric_options(command):
            yield pytest.param([*path, option.opts[0], "abc"], "Invalid value",
                               id=f"{name} {option.opts[0]} abc")


HAND_CASES = [
    (["campaign"], "Commands:"),
    (["mesh", "--size", "200um"], "Missing option '--out'"),
    (["simulate", "--bogus", "1"], "No such option: --bogus"),
    ([], "Commands:"),
    (["dmeo"], "No such command 'dmeo'"),
    (["demo", "--bogus"], "No such option: --bogus"),
    (["demo", "--workers", "abc"], "Invalid value for '--workers'"),
    (["campaign", "run"], "Missing argument 'file'"),
    (["fit", "store", "--bootstrap", "-1"], "Invalid value for '--bootstrap'"),
    (["export-fe", "--model", "m.json", "--rates", "1"], "Missing option"),
    (["simulate", "--json", "yes"], "Got unexpected extra argument(s) (yes)"),
    (["simulate", "--json=yes"], "Option '--json' does not take a value"),
    (["campaign", "run", "c.toml", "--workers"], "Option '--workers' requires an argument"),
]

# Values that the commands parse themselves (sizes, rates): the project's one-line error.
BAD_VALUE_CASES = [
    ["mesh", "--size", "abc"],
    ["simulate", "--size", "abc"],
    ["simulate", "--rate", "fast"],
    ["predict", "--size", "abc", "--rate", "1"],
    ["predict", "--sizes", "abc", "--rates", "1"],
    ["demo", "--spec", "no-such-campaign.toml"],
]


def _run(args, capsys):
    rc = main(list(args))
    out, err = capsys.readouterr()
    return rc, out, err


def _assert_usage_error(rc, out, err, expected):
    assert "Traceback" not in out + err
    assert rc == 2
    assert out == ""
    assert [line for line in err.splitlines() if line.startswith("Usage: ratescale")], err
    assert sum(line.startswith("Usage:") for line in err.splitlines()) == 1, err
    assert expected in err


@pytest.mark.parametrize("args, expected", list(_discovered_cases()))
def test_every_command_reports_usage_errors(args, expected, capsys):
    _assert_usage_error(*_run(args, capsys), expected)


@pytest.mark.parametrize("args, expected", HAND_CASES, ids=lambda v: " ".join(v)
                         if isinstance(v, list) else None)
def test_cases_found_by_hand(args, expected, capsys):
    _assert_usage_error(*_run(args, capsys), expected)


@pytest.mark.parametrize("args", BAD_VALUE_CASES, ids=" ".join)
def test_bad_values_are_one_line_exit_2(args, tmp_path, capsys):
    out_dir = tmp_path / "out"
    rc, out, err = _run([*args, "--out", str(out_dir)] if args[0] == "mesh" else args, capsys)
    assert "Traceback" not in out + err
    assert rc == 2
    assert err.startswith("ratescale: error: ") and len(err.strip().splitlines()) == 1, err
    assert not out_dir.exists()


def test_discovery_sees_every_command():
    names = {_name(path) for path, _ in _walk(ROOT)}
    assert {"ratescale campaign run", "ratescale mesh", "ratescale demo",
            "ratescale export-fe"} <= names


@pytest.mark.parametrize("path", [path for path, _ in _walk(ROOT)], ids=_name)
def test_help_shows_flags_without_a_value(path, capsys):
    rc, out, _ = _run([*path, "--help"], capsys)
    assert rc == 0 and "Usage: ratescale" in out
    assert "<bool>" not in out
    assert any(line.split() == ["--help", "Show", "this", "message", "and", "exit."]
               for line in out.splitlines()), out


def _entry_point() -> list[str]:
    """The installed console script; the module where the package is not installed."""
    script = pathlib.Path(sys.executable).with_name("ratescale")
    return [str(script)] if script.exists() else [sys.executable, "-m", "ratescale.cli.main"]


@pytest.mark.parametrize("args, expected", HAND_CASES[:3], ids=lambda v: " ".join(v)
                         if isinstance(v, list) else None)
def test_console_script(args, expected):
    done = subprocess.run(_entry_point() + args, capture_output=True, text=True, timeout=60)
    _assert_usage_error(done.returncode, done.stdout, done.stderr, expected)


def test_demo_stops_at_a_step_that_exits(tmp_path, monkeypatch, capsys):
    """A step ending with typer.Exit (an interrupted campaign: 130) ends the demo with it."""
    spec = tmp_path / "demo.toml"
    spec.write_text("")
    real_app = cli_root.app

    def app(args=None, standalone_mode=True, **kwargs):
        if args[0] == "demo":
            return real_app(args=args, standalone_mode=standalone_mode, **kwargs)
        return 130  # the status of a step run with standalone_mode=False that exited

    monkeypatch.setattr(cli_root, "app", app)  # the app demo runs its steps through
    rc, out, _ = _run(["demo", "--spec", str(spec), "--out", str(tmp_path / "out")], capsys)
    assert rc == 130
    assert "[1/5]" in out and "[2/5]" not in out
