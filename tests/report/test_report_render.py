"""The report renders from a tiny store written with the campaign's own writer: every figure
exists, is a non-empty PNG and is linked from index.html; the localisation measures recover the
damage bands the store was built with."""

import json
import re
import sys
import pathlib

import numpy as np
import pytest

sys.path.insert(0, str(pathlib.Path(__file__).parent))
from report_store import BAND, build_store  # noqa: E402

from ratescale.report.html import mean_curve, write_report  # noqa: E402
from ratescale.stats.calibrate import fit_store  # noqa: E402
from ratescale.stats.fit_options import FitOptions  # noqa: E402

FIGURES = ("fig5_stress_strain.png", "fig6_damage_maps.png", "fig6_damage_final.png",
           "fig7_mean_size_effect.png",
           "fig8_rve_size.png", "fig9_rve_statistics.png", "fig10_std_size_effect.png",
           "rate_effect.png", "localisation.png")


@pytest.fixture(scope="module")
def store(tmp_path_factory):
    return build_store(tmp_path_factory.mktemp("store") / "s")


@pytest.fixture(scope="module")
def rendered(store, tmp_path_factory):
    out = tmp_path_factory.mktemp("report")
    return write_report(store, None, out)


def test_every_figure_exists_is_a_png_and_is_linked(rendered):
    page = rendered.read_text()
    for name in FIGURES:
        path = rendered.parent / name
        assert path.stat().st_size > 5000, name
        assert path.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n", name
        assert f'src="{name}"' in page, name
    assert "Not drawn" not in page
    assert (rendered.parent / "fit_report.md").read_text().startswith("# Calibration report")
    doc = json.loads((rendered.parent / "model.json").read_text())
    assert doc["format"] == "ratescale-model/1"


def test_summary_table_lists_every_cell(rendered, store):
    page = rendered.read_text().split('id="summary"')[1].split("</table>")[0]
    rows = re.findall(r"<tr><td>([0-9.]+)</td><td>([0-9e+.]+)</td><td>(\d+)</td>", page)
    assert len(rows) == 9 and all(int(n) == 8 for _, _, n in rows)


def test_report_with_a_given_model_document(store, tmp_path):
    res = fit_store(store, FitOptions(maximum_likelihood=False))
    index = write_report(store, res.model_dict(), tmp_path)
    assert all((tmp_path / f).exists() for f in FIGURES)
    assert "mean-curve fit made for this report" not in index.read_text()


def test_report_without_fields_says_why(tmp_path):
    store = build_store(tmp_path / "s", sizes=("50um", "100um"), rates=(1.0,), realizations=6,
                        keep_fields="none")
    page = write_report(store, None, tmp_path / "out").read_text()
    assert page.count("Not drawn: no facet fields kept") == 2
    assert 'src="fig7_mean_size_effect.png"' in page and 'src="fig5_stress_strain.png"' in page


def test_report_of_an_empty_store_is_an_input_error(tmp_path):
    from ratescale.errors import InputError

    store = build_store(tmp_path / "s", sizes=("50um", "100um"), rates=(1.0,), realizations=1,
                        write_records=False)
    with pytest.raises(InputError, match="no finished realizations"):
        write_report(store, None, tmp_path / "out")


def test_localisation_recovers_the_built_band_widths(store):
    from ratescale.discrete.localisation import localisation

    for rate, band in BAND.items():
        f = store.fields(100e-6, rate, 0)
        loc = localisation(f["facet_centroid"], f["damage_at_peak"], 100e-6)
        # Damage uniform in a band of width band*D: 80 % of it lies in 0.8*band*D, up to the
        # sampling of n facets (binomial sd of the count in the band ~ sqrt(n p)).
        n = f["damage_at_peak"].size
        assert loc.relative_band_width == pytest.approx(0.8 * band, rel=0.25, abs=0.03)
        assert loc.damaged_fraction == pytest.approx(band, abs=4 * np.sqrt(band / n) + 1e-9)


def test_mean_curve_of_identical_curves_is_that_curve():
    e = np.linspace(0, 1e-3, 50)
    s = 3e11 * e * np.exp(-e / 5e-4)
    grid, mean = mean_curve([{"strain": e, "stress_pa": s}] * 3, points=40)
    np.testing.assert_allclose(mean, np.interp(grid, e, s), rtol=1e-12)


def test_mean_curve_averages_every_realization_and_stops_with_the_shortest():
    e = np.linspace(0, 1e-3, 50)
    long = {"strain": e, "stress_pa": 2e11 * e}
    short = {"strain": e[:30], "stress_pa": 4e11 * e[:30]}
    grid, mean = mean_curve([long, short], points=20)
    assert grid[-1] == pytest.approx(e[29])
    np.testing.assert_allclose(mean, 3e11 * grid, rtol=1e-12)  # no jump: both runs everywhere


def test_report_of_an_unfittable_store_draws_the_data_and_says_why(tmp_path):
    store = build_store(tmp_path / "s", sizes=("50um",), rates=(1.0, 1e4), realizations=4)
    page = write_report(store, None, tmp_path / "out").read_text()
    assert page.count("Not drawn: no model.") == 2          # Figs. 8 and 9
    assert "no model: the store cannot be fitted yet (only one specimen size" in page
    for name in ("fig5_stress_strain.png", "fig6_damage_maps.png", "fig7_mean_size_effect.png",
                 "fig10_std_size_effect.png", "rate_effect.png", "localisation.png"):
        assert f'src="{name}"' in page and (tmp_path / "out" / name).stat().st_size > 5000
