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


def test_compact_records_thin_the_curves_and_add_localisation(tmp_path):
    """curve_points and field_sizes: the record's curve follows the full one (the peak kept
    exactly, every full point within the thinned polyline's reach) and its fields are float32;
    the localisation scalars equal discrete.localisation's on the direct run's fields."""
    from ratescale.discrete.localisation import localisation_summary

    spec = spec_from_mapping({"campaign": {
        "name": "compact", "root_seed": 3, "realizations": 1, "sizes": ["50um", "100um"],
        "rates": [1e5], "store": str(tmp_path / "st"), "curve_points": 24,
        "field_sizes": ["50um"]}})
    report = run_campaign(spec, workers=1)
    assert report.succeeded == 2
    store = open_store(spec.store)
    table = store.table()
    row = int(np.flatnonzero(np.asarray(table["size_m"]) == 50e-6)[0])
    direct = realization.simulate_realization(size=50e-6, strain_rate=1e5,
                                              seed=int(table["seed"][row]),
                                              thickness=spec.thickness, l_min=spec.l_min)
    full = direct.curves()
    [curve] = store.curves(50e-6, 1e5)
    assert 3 <= curve["stress_pa"].size <= 24 < full["stress_pa"].size
    assert curve["stress_pa"].dtype == np.float32
    # float32 keeps 24 bits: the peak to a relative 2**-24 ≈ 6e-8.
    assert float(np.max(curve["stress_pa"])) == pytest.approx(np.max(full["stress_pa"]), rel=1e-7)
    assert curve["strain"][-1] == pytest.approx(full["strain"][-1], rel=1e-7)
    fields = store.fields(50e-6, 1e5, 0)
    assert fields["damage_final"].dtype == np.float32
    assert store.fields(100e-6, 1e5, 0) is None                     # not in field_sizes
    expected = localisation_summary(direct.fields(), 50e-6)
    for key, value in expected.items():
        assert table[key][row] == pytest.approx(value, nan_ok=True)
