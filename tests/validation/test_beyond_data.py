"""Integrity of the strengths shipped beyond the paper's grid (validation/beyond/store).

The store is what ``ratescale campaign run campaigns/beyond.toml`` writes: every record passes
its checksums, it holds the campaign file's spec (same digest) with every realization done and
none failed, and its cells hold the sizes and rates the campaign names.
"""

from __future__ import annotations

import pathlib

import numpy as np
import pytest

from ratescale.campaign.spec import load_spec
from ratescale.campaign.store import open_store

ROOT = pathlib.Path(__file__).resolve().parents[2]
BEYOND = ROOT / "validation" / "beyond" / "store"


@pytest.fixture(scope="module")
def store():
    return open_store(BEYOND)


def test_every_record_passes_its_checksums(store):
    states = store.states(arrays=True)
    assert sorted(set(states.values())) == ["done"], {k: v for k, v in states.items()
                                                       if v != "done"}


def test_the_store_is_the_campaign_files_and_complete(store):
    spec = load_spec(ROOT / "campaigns" / "beyond.toml")
    assert store.digest == spec.digest
    table = store.table()
    done = np.asarray(table["status"]).astype(str) == "done"
    assert done.all() and done.size == len(spec.sizes) * len(spec.rates) * spec.realizations
    assert set(np.unique(table["size_m"])) == set(spec.sizes)
    assert set(np.unique(table["rate_per_s"])) == set(spec.rates)


def test_the_beyond_sizes_lie_above_the_paper_grid(store):
    paper = load_spec(ROOT / "campaigns" / "paper.toml")
    assert min(store.spec.sizes) > max(paper.sizes)
    assert set(store.spec.rates) <= set(paper.rates)
