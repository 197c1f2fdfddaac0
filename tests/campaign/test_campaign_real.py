"""One tiny campaign with the real discrete simulation (50 µm, 1e5 /s, one realization)."""

from __future__ import annotations

import numpy as np
import pytest

from ratescale.campaign.runner import run_campaign
from ratescale.campaign.spec import spec_from_mapping
from ratescale.campaign.store import open_store
from ratescale.discrete import realization


def test_real_simulation_through_the_campaign_equals_a_direct_call(tmp_path):
    spec = spec_from_mapping({"campaign": {
        "name": "real", "root_seed": 3, "realizations": 1, "sizes": ["50um"], "rates": [1e5],
        "store": str(tmp_path / "st")}})
    report = run_campaign(spec, workers=1)
    store = open_store(spec.store)
    [failure] = store.failures() or [None]
    assert report.succeeded == 1, failure and failure["traceback"]
    table = store.table()
    seed = int(table["seed"][0])
    direct = realization.simulate_realization(size=50e-6, strain_rate=1e5, seed=seed,
                                              thickness=spec.thickness, l_min=spec.l_min)
    summary = direct.summary()
    # Same seed → same specimen, field and run, whether in a worker process or here.
    assert table["nominal_strength_pa"][0] == summary["nominal_strength_pa"]
    assert table["n_bodies"][0] == summary["n_bodies"] and table["n_facets"][0] == summary["n_facets"]
    [curve] = store.curves(50e-6, 1e5)
    np.testing.assert_array_equal(curve["stress_pa"], direct.curves()["stress_pa"])
    assert np.max(curve["stress_pa"]) == pytest.approx(summary["nominal_strength_pa"])
    fields = store.fields(50e-6, 1e5, 0)
    assert fields["damage_at_peak"].shape == (summary["n_facets"],)
    assert fields["facet_centroid"].shape == (summary["n_facets"], 3)
    assert np.all((fields["damage_at_peak"] >= 0) & (fields["damage_at_peak"] <= 1))
    log = (spec.store / "logs" / f"{table['task_id'][0]}.log").read_text()
    assert "# done" in log
