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


def test_the_grid_calibration_predicts_the_blind_cells_within_its_intervals(tmp_path):
    """The blind check (docs/decisions/calibration.md): the default calibration fitted on the
    whole paper grid, written as a model file and read back, against the 1.6 mm cells that
    no choice of the model saw. Measured (crack-band field, the default):
    mean errors +0.09 % (10^4/s) and +0.41 % (10^5/s), std ratios 1.00 and 0.91 (with the
    whole-specimen field: -0.00 %, +0.41 %, 0.95, 0.97), and the file's 95 % intervals with
    each cell's sampling error
    (what ``ratescale holdout`` judges) contain the simulated mean and std at both rates. A
    change that breaks one of these changes the decision record's numbers."""
    import json
    import math
    import warnings

    from scipy import stats

    import ratescale as rs
    from ratescale.stats.holdout import _cell_statistics

    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        result = rs.fit(ROOT / "validation" / "paper" / "store")
    doc = result.model_dict()
    path = tmp_path / "grid.json"
    rs.save_model(result.model(), path, fit=doc["fit"], uncertainty=doc["uncertainty"])
    beyond = rs.read_strengths(BEYOND)[0]
    z = stats.norm.ppf(0.975)
    for rate in (1e4, 1e5):
        at = np.asarray(beyond.rate_per_s) == rate
        n, mean, se, std, _ = _cell_statistics(np.asarray(beyond.strength_pa)[at],
                                               np.asarray(beyond.censored)[at])
        p = json.loads(json.dumps(rs.predict(path, 1.6e-3, rate)))
        assert abs(p["mean_pa"] / mean - 1) < 0.01
        assert 0.75 < p["std_pa"] / std < 1.33
        for key, value, var in (("mean_pa", mean, (p["std_pa"] / p["mean_pa"]) ** 2 / n),
                                ("std_pa", std, 1 / (2 * (n - 1)))):
            centre = p[key]
            half = math.sqrt(math.log(p["intervals"][key][1] / centre) ** 2 + z * z * var)
            assert abs(math.log(value / centre)) <= half, (rate, key)


LOW_RATE = ROOT / "validation" / "beyond" / "low_rate_store"


def test_the_low_rate_store_is_its_campaign_files_so_far():
    """validation/beyond/low_rate_store is what ``ratescale campaign run
    campaigns/beyond_low_rate.toml`` writes (1.6 mm at 1/s, 16 realizations when complete; a
    run resumes it): the campaign file's digest, every record present passes its checksums and
    is done (none failed), at most the campaign's count, in its one cell."""
    store = open_store(LOW_RATE)
    spec = load_spec(ROOT / "campaigns" / "beyond_low_rate.toml")
    assert store.digest == spec.digest
    states = store.states(arrays=True)
    assert len(states) == spec.realizations
    # "absent": not run yet (the campaign resumes there); nothing failed or corrupt.
    assert "done" in states.values() and set(states.values()) <= {"done", "absent"}, states
    paper = load_spec(ROOT / "campaigns" / "paper.toml")
    assert min(spec.sizes) > max(paper.sizes) and set(spec.rates) <= set(paper.rates)
