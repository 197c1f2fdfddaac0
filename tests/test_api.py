"""The flat public API: every name of ``ratescale.__all__`` resolves, and the runnable
example in each docstring of :mod:`ratescale.api` gives what it shows (doctest)."""

from __future__ import annotations

import doctest

import ratescale
import ratescale.api


def test_every_public_name_resolves_to_the_api():
    for name in ratescale.__all__:
        assert getattr(ratescale, name) is getattr(ratescale.api, name, ratescale.__version__)
    assert set(ratescale.api.__all__) == set(ratescale.__all__) - {"__version__"}


def test_the_docstring_examples_run(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)  # the campaign example writes its store beside its file
    failed, attempted = doctest.testmod(ratescale.api, optionflags=doctest.ELLIPSIS)
    assert attempted >= 15 and failed == 0
