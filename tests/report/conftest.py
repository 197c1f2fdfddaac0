"""Fixtures of the report tests."""

import subprocess

import pytest


@pytest.fixture
def git(tmp_path):
    """``git(*args)`` run in a new repository at ``tmp_path`` (with a committer set): its
    stdout, stripped; a failing command raises."""
    def run(*args):
        return subprocess.run(["git", "-C", str(tmp_path), *args], check=True,
                              capture_output=True, text=True).stdout.strip()

    run("init", "-q")
    run("config", "user.email", "t@t")
    run("config", "user.name", "t")
    return run
