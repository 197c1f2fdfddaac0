"""Helpers of the command-line tests in several folders: run ``ratescale`` in-process, and check
that an error is one line ``ratescale: error: …`` with exit status 2.

Not a test module; a test folder imports it after putting ``tests/`` on ``sys.path``.
"""

from ratescale.cli.main import main


def run_cli(args, capsys):
    """``main(args)`` (each argument as str): (exit status, stdout, stderr); never a traceback."""
    rc = main([str(a) for a in args])
    out = capsys.readouterr()
    assert "Traceback" not in out.out + out.err
    return rc, out.out, out.err


def one_error_line(rc, out, err, *fragments):
    """Exit 2, nothing on stdout, one line ``ratescale: error: …`` holding every fragment;
    returns that line."""
    assert rc == 2 and out == ""
    lines = err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("ratescale: error: "), err
    for f in fragments:
        assert f in lines[0], lines[0]
    return lines[0]
