"""The claim measures against closed forms and synthetic grids with known exponents."""

from __future__ import annotations

import math

import numpy as np
import pytest

from ratescale.study.claims import ONE_CRACK_SLOPE
from ratescale.study.markdown import markdown_table
from ratescale.study.measures import softening_ratio
from ratescale.study.statistics import completeness, loglog_slope
from ratescale.study.verdicts import measure_claims

SIZES = np.array([50e-6, 100e-6, 200e-6, 400e-6, 800e-6])


def test_loglog_slope_of_a_power_law_is_its_exponent():
    y = 3.0 * SIZES ** -0.37
    assert loglog_slope(SIZES, y) == pytest.approx(-0.37, abs=1e-12)
    stacked = np.stack([y, y ** 2, np.where(SIZES > 1e-4, y, np.nan)])
    np.testing.assert_allclose(loglog_slope(SIZES, stacked), [-0.37, -0.74, -0.37],
                               atol=1e-12)
    assert math.isnan(loglog_slope(SIZES, np.r_[1.0, np.full(4, np.nan)]))


def test_softening_ratio_of_a_linear_drop():
    # Rise to the peak at e_p, then a straight drop to zero at e_p (1 + a): half the peak at
    # e_p (1 + a/2), so the ratio is a/2, exactly (linear interpolation is exact on lines).
    e_p, a = 2e-4, 0.8
    strain = np.r_[np.linspace(0, e_p, 20), np.linspace(e_p, e_p * (1 + a), 7)[1:]]
    stress = np.r_[np.linspace(0, 1e8, 20), np.linspace(1e8, 0, 7)[1:]]
    assert softening_ratio(strain, stress) == pytest.approx(a / 2, rel=1e-12)
    # Never down to half: right-censored, +inf (it softens more gradually than any measured).
    assert softening_ratio(strain[:22], stress[:22]) == math.inf
    assert math.isnan(softening_ratio(strain[:1], stress[:1]))


def _synthetic_table(n=200, seed=1):
    """Rate 1: mean 100 MPa (D/50 µm)^-0.2, CoV 5 %; rate 1e5: mean 200 MPa, std 4 MPa (50 µm/D)
    (Eq. 27's D^-1). Post-peak ratio 0.5 (D/50 µm)^-0.5 at rate 1, 0.8 at rate 1e5."""
    rng = np.random.default_rng(seed)
    rows = {k: [] for k in ("size_m", "rate_per_s", "nominal_strength_pa", "status")}
    soft = []
    for rate in (1.0, 1e5):
        for d in SIZES:
            x = d / 50e-6
            if rate == 1.0:
                s = 100e6 * x ** -0.2 * (1 + 0.05 * rng.standard_normal(n))
                r = 0.5 * x ** -0.5 * np.exp(0.1 * rng.standard_normal(n))
            else:
                s = 200e6 + 4e6 / x * rng.standard_normal(n)
                r = 0.8 * np.exp(0.1 * rng.standard_normal(n))
            rows["size_m"] += [d] * n
            rows["rate_per_s"] += [rate] * n
            rows["nominal_strength_pa"] += list(s)
            rows["status"] += ["done"] * n
            soft += list(r)
    table = {k: np.asarray(v) for k, v in rows.items()}
    table["initial_modulus_pa"] = np.full(len(soft), 3e11)
    return table, np.asarray(soft)


def test_synthetic_grid_gives_the_exponents_it_was_built_with():
    table, soft = _synthetic_table()
    claims = {c.number: c for c in measure_claims(table, soft, None, None)}
    # Claim 4: the mean's slope -0.2 at rate 1 (inside its 95 % interval), ~0 at 1e5.
    lo, hi = claims[4].values["ci"]
    assert lo[0] < -0.2 < hi[0] and lo[1] < 0 < hi[1]
    assert claims[4].verdict == "reproduced"
    # Claim 8: std slope -0.2 at rate 1 (CoV constant) and -1 at 1e5 (Eq. 27).
    lo, hi = claims[8].values["ci"]
    assert lo[0] < -0.2 < hi[0] and lo[1] < -1 < hi[1]
    assert claims[8].verdict == "reproduced"
    # Claim 3: post-peak slope -0.5 at rate 1, 0 at 1e5.
    lo, hi = claims[3].values["ci"]
    assert lo[0] < -0.5 < hi[0] and lo[1] < 0 < hi[1]
    assert claims[3].verdict == "reproduced"
    # Claim 10: DIF = 2 (D/50 µm)^0.2; claim 9: std ratio 4/5 (50/D)^0.8 < 1.
    x = SIZES / 50e-6
    for number, truth in ((10, 2 * x ** 0.2), (9, 0.8 * x ** -0.8)):
        lo, hi = claims[number].values["ci"]
        assert np.all((lo < truth) & (truth < hi)), number
        assert claims[number].verdict == "reproduced"
    # Claim 1: the 50 µm quasi-static mean is 100 MPa: -16.7 % from 120, "not reproduced".
    assert claims[1].values["mean_pa"] == pytest.approx(100e6, rel=0.01)
    assert claims[1].verdict == "not reproduced"
    # No calibration given: the model's claims say so instead of guessing.
    assert {claims[k].verdict for k in (5, 6, 7)} == {"not measurable yet"}


def test_thin_cells_do_not_count_as_evidence():
    """Cells of 3 realizations (below MIN_CELL) give no slope, hence no verdict, instead of a
    bootstrap interval wide enough to 'hold' any value."""
    table, soft = _synthetic_table(n=3)
    claims = {c.number: c for c in measure_claims(table, soft, None, None)}
    for k in (3, 4, 8, 9, 10):
        assert claims[k].verdict == "not measurable yet", k
    empty = {k: v[:0] for k, v in table.items()}
    assert {c.verdict for c in measure_claims(empty, soft[:0], None, None)} == {
        "not measurable yet"}


def test_an_empty_cell_keeps_the_claims_on_the_campaigns_grid():
    table, soft = _synthetic_table(n=20)
    keep = table["rate_per_s"] == 1.0
    part = {k: v[keep] for k, v in table.items()}
    claims = measure_claims(part, soft[keep], None, None, sizes=SIZES, rates=[1.0, 1e5])
    slope = {c.number: c for c in claims}[4].values["slope"]
    assert slope.shape == (2,) and np.isfinite(slope[0]) and np.isnan(slope[1])


def test_markdown_cells_escape_the_bar():
    assert markdown_table(["a"], [["abs |x|"]])[2] == "| abs \\|x\\| |"


def test_completeness_names_missing_and_thin_cells():
    table, _ = _synthetic_table(n=3)
    keep = ~((table["rate_per_s"] == 1e5) & (table["size_m"] == 800e-6))
    part = {k: v[keep] for k, v in table.items()}
    state = completeness(part, SIZES, [1.0, 1e5], expected=70)
    assert state["missing"] == [(1e5, 800e-6)]
    assert len(state["thin"]) == 9 and all(c == 3 for *_, c in state["thin"])
    assert state["count"].tolist() == [[3] * 5, [3] * 4 + [0]]


def _cracking_table(one_crack_at_low_rate: bool, n=40, seed=2):
    """Cracked fractions of one crack across each specimen (facets ∝ D of ∝ D²: 4 % (50 µm/D))
    at rate 1, or the same volume share at both rates (9 %), each with 10 % scatter."""
    rng = np.random.default_rng(seed)
    rows = {k: [] for k in ("size_m", "rate_per_s", "nominal_strength_pa", "status",
                            "band_width_at_peak_rel", "damaged_fraction_at_peak",
                            "cracked_fraction_final")}
    for rate in (1.0, 1e5):
        for d in SIZES:
            share = 0.04 * 50e-6 / d if (rate == 1.0 and one_crack_at_low_rate) else 0.09
            rows["cracked_fraction_final"] += list(share * np.exp(0.1 * rng.standard_normal(n)))
            rows["size_m"] += [d] * n
            rows["rate_per_s"] += [rate] * n
            rows["nominal_strength_pa"] += list(100e6 + rng.standard_normal(n))
            rows["status"] += ["done"] * n
            rows["band_width_at_peak_rel"] += [0.7] * n
            rows["damaged_fraction_at_peak"] += [0.1 if rate == 1.0 else 0.3] * n
    return {k: np.asarray(v) for k, v in rows.items()}


def test_one_crack_and_volume_cracking_are_told_apart_by_the_size_exponent():
    table = _cracking_table(one_crack_at_low_rate=True)
    claim = {c.number: c for c in measure_claims(table, np.full(400, np.nan), None, None)}[2]
    # The exponents built in, −1 and 0, to within the scatter: 10 % per specimen, 40 per
    # cell, so a cell mean is known to ~1.6 % and a slope over ln 16 to ~0.01.
    slope = claim.values["cracked_slope"]
    assert abs(slope[0] + 1.0) < 0.05 and abs(slope[1]) < 0.05
    assert claim.verdict == "reproduced"
    # The same volume share at both rates: not one crack at the low rate, cracking through the
    # volume at the high one: one of the two holds, so "partly".
    table = _cracking_table(one_crack_at_low_rate=False)
    claim = {c.number: c for c in measure_claims(table, np.full(400, np.nan), None, None)}[2]
    assert claim.values["cracked_ci"][0][0] > ONE_CRACK_SLOPE
    assert claim.verdict == "partly"
