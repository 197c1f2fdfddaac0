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


def run_in_read_only_directory(args_of):
    """Run ``ratescale`` as a user who may not write in a directory: (CompletedProcess, that
    directory). ``args_of(base, locked)`` gives the command's arguments; ``base`` is a folder
    that user may read (for input files), ``locked`` one without write permission.

    Root's writes pass every permission bit, so as root the command runs as ``nobody`` (uid and
    gid 65534, no supplementary groups): through ``setpriv`` where the system has it, else
    through ``subprocess``'s own ``user``/``group``. It is skipped only where that user cannot
    start this interpreter with ratescale at all (checked first: a virtual environment or
    Python under a directory only root may enter, such as a 0700 ``/root``, without
    ``setpriv``): no unprivileged run exists there, and as root no permission bit is checked.
    """
    import os
    import pathlib
    import shutil
    import subprocess
    import sys
    import tempfile

    import pytest

    prefix, drop = [], {}
    if os.geteuid() == 0:
        setpriv = shutil.which("setpriv")
        if setpriv is not None:
            prefix = [setpriv, "--reuid=65534", "--regid=65534", "--clear-groups"]
        else:
            drop = dict(user=65534, group=65534, extra_groups=[])
        try:
            probe = subprocess.run([*prefix, sys.executable, "-c", "import ratescale"],
                                   capture_output=True, text=True, timeout=120, **drop)
            why = probe.stderr[-200:] if probe.returncode else None
        except OSError as err:
            why = str(err)
        if why is not None:
            pytest.skip(f"user nobody (uid 65534) cannot start {sys.executable} with "
                        f"ratescale, so no unprivileged run exists here: {why}")
    # In the system's temporary directory (searchable by everyone), so that `nobody` reaches
    # it; pytest's tmp_path is private to its user.
    base = pathlib.Path(tempfile.mkdtemp(prefix="ratescale-ro-"))
    locked = base / "locked"
    try:
        base.chmod(0o755)
        locked.mkdir()
        caches = base / "caches"  # matplotlib and numba must not need root's home
        caches.mkdir()
        caches.chmod(0o777)
        args = [str(a) for a in args_of(base, locked)]
        locked.chmod(0o555)
        env = dict(os.environ, HOME=str(caches), MPLCONFIGDIR=str(caches),
                   NUMBA_CACHE_DIR=str(caches))
        done = subprocess.run([*prefix, sys.executable, "-m", "ratescale.cli.main", *args],
                              capture_output=True, text=True, timeout=120, env=env, **drop)
        return done, locked, sorted(p.name for p in locked.iterdir())
    finally:
        locked.chmod(0o755) if locked.exists() else None
        shutil.rmtree(base, ignore_errors=True)
