"""The held-out check: split by size, fit on one side, compare on the other (``ratescale
holdout``). The numbers it reports are recomputed here from the cells' own fields; the bad
requests are one line and exit 2."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from ratescale.cli.main import main
from ratescale.stats.holdout import HeldOutCell, _cell_statistics

from model_tables import RATES, write_model_table


@pytest.fixture(scope="module")
def table_csv(tmp_path_factory):
    """40 strengths per cell drawn from the bundled model."""
    return write_model_table(tmp_path_factory.mktemp("holdout") / "lab.csv", 40)


def _run(args, capsys):
    rc = main([str(a) for a in args])
    out, err = capsys.readouterr()
    assert "Traceback" not in out + err
    return rc, out, err


def _held_out_json(table_csv, capsys, *options) -> dict:
    """``holdout --json`` trained on 50-200 um: its one test size (400 um) at both rates, 40
    specimens each, and the relative mean error as defined, recomputed from the cell."""
    rc, out, err = _run(["holdout", table_csv, "--train", "50um,100um,200um", *options,
                         "--json"], capsys)
    assert rc == 0, err
    doc = json.loads(out)
    assert doc["test_sizes_m"] == [pytest.approx(400e-6)]
    assert sorted(c["rate_per_s"] for c in doc["cells"]) == list(RATES)
    for c in doc["cells"]:
        assert c["count"] == 40
        assert c["mean_error"] == pytest.approx(c["predicted_mean_pa"] / c["mean_pa"] - 1,
                                                rel=1e-12)  # rounding only
    return doc


def test_cells_are_the_held_out_sizes_and_their_numbers_add_up(table_csv, capsys):
    doc = _held_out_json(table_csv, capsys, "--calibration", "paper", "--parameters", "mean",
                         "--bootstrap", "0")
    cells = doc["cells"]
    for c in cells:
        # Definitions, recomputed from the cell's own fields (rounding only).
        assert c["mean_error_se"] == pytest.approx(
            (c["predicted_mean_pa"] - c["mean_pa"]) / c["mean_se_pa"], rel=1e-12)
        assert c["std_ratio"] == pytest.approx(c["predicted_std_pa"] / c["std_pa"], rel=1e-12)
    summary = doc["summary"]
    assert summary["cells"] == 2
    assert abs(summary["worst_mean_error"]) == pytest.approx(
        max(abs(c["mean_error"]) for c in cells), rel=1e-12)


def test_cell_statistics_are_the_sample_moments_of_the_broken_specimens():
    x = np.array([10.0, 12.0, 15.0, 11.0, 30.0])
    censored = np.array([False, False, False, False, True])
    n, mean, se, std, q = _cell_statistics(x, censored)
    assert (n, mean) == (4, 12.0)
    assert std == pytest.approx(math.sqrt(((10 - 12) ** 2 + 0 + 9 + 1) / 3), rel=1e-14)
    assert se == pytest.approx(std / 2, rel=1e-14)
    assert q[0.05] == pytest.approx(np.quantile([10, 11, 12, 15], 0.05), rel=1e-14)
    assert _cell_statistics(np.array([1.0, 2.0]), np.array([False, True])) is None


def test_coverage_and_half_width():
    cell = HeldOutCell(rate_per_s=1.0, size_m=1e-3, count=30, mean_pa=100.0, mean_se_pa=1.0,
                       std_pa=5.0, quantiles_pa={}, predicted_mean_pa=98.0,
                       predicted_std_pa=6.0, predicted_quantiles_pa={},
                       mean_interval_pa=(95.0, 101.0), std_interval_pa=(5.5, 7.0))
    assert cell.mean_covered is True and cell.std_covered is False
    assert cell.mean_half_width == pytest.approx(3.0 / 98.0)
    assert cell.mean_error == pytest.approx(-0.02) and cell.mean_error_se == pytest.approx(-2)


@pytest.mark.parametrize("args, expected", [
    (["--train", "50um,100um,200um,400um"], "needs at least one test size"),
    (["--train", "50um,100um", "--test", "100um"], "both a training and a test size"),
    (["--train", "50um"], "at 1/s the training data have 1 size"),
    (["--train", "50um,70um"], "training size 70 um is not in the data"),
    (["--train", "50um,100um", "--test", "3mm"], "test size 3000 um is not in the data"),
    (["--train", "50um,100um", "--parameters", "best"], "--parameters 'best'"),
])
def test_bad_requests_are_one_line(table_csv, args, expected, capsys, tmp_path):
    out_file = tmp_path / "h.json"
    rc, out, err = _run(["holdout", table_csv, *args, "--calibration", "paper", "--bootstrap",
                         "0", "--out", out_file], capsys)
    assert rc == 2
    lines = err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("ratescale: error: ") and expected in err, err
    assert not out_file.exists()


def test_chains_calibration_gives_the_same_table(table_csv, capsys):
    """``--calibration chains`` (the default): the joint calibration, judged by the same cells
    and summary, with intervals for the 5 % and 1 % quantiles too."""
    doc = _held_out_json(table_csv, capsys, "--calibration", "chains")
    assert _held_out_json(table_csv, capsys)["cells"] == doc["cells"]      # the default
    for c in doc["cells"]:
        for key, (lo, hi) in c["quantile_intervals_pa"].items():
            assert lo <= c["predicted_quantiles_pa"][key] <= hi
            assert c["quantiles_covered"][key] == (lo <= c["quantiles_pa"][key] <= hi)
    assert doc["parameters"] == "joint-chains"
    for c in doc["cells"]:
        lo, hi = c["mean_interval_pa"]
        assert lo <= c["predicted_mean_pa"] <= hi
    assert doc["summary"]["cells"] == 2 and doc["summary"]["intervals_judged"] == 4
    # the printed table: the header line, one row per cell, the summary line
    rc, out, err = _run(["holdout", table_csv, "--train", "50um,100um,200um", "--calibration",
                         "chains"], capsys)
    assert rc == 0, err
    assert "joint-chains parameters" in out and "worst mean error" in out
    assert len(out.strip().splitlines()) == 1 + 1 + 2 + 1


@pytest.mark.parametrize("args, expected", [
    (["--train", "50um,100um", "--calibration", "weibull"], "--calibration 'weibull'"),
    (["--train", "50um,100um", "--calibration", "chains", "--parameters", "ml"],
     "--parameters ml is for --calibration paper"),
    (["--train", "50um,100um", "--bootstrap", "3"], "--bootstrap is for --calibration paper"),
    (["--train", "50um", "--calibration", "chains"], "at 1/s the training data have 1 size"),
])
def test_bad_chains_requests_are_one_line(table_csv, args, expected, capsys):
    rc, out, err = _run(["holdout", table_csv, *args], capsys)
    assert rc == 2
    lines = err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("ratescale: error: ") and expected in err, err


def test_the_figure_beyond_the_grid_holds_the_cells_specimens_and_the_models_distribution(
        tmp_path):
    """``heldout.beyond_panels`` (the report's figure beyond the grid) on strengths drawn from
    the bundled model: the joint calibration of 50-200 um against 400 um, one censored
    specimen added on each side. Each panel holds exactly the broken specimens of its cell
    and of the largest training size at its rate (the censored ones counted in the title);
    its curve is the model file's P_f; its band is the distribution's quantile interval,
    which lies inside the held-out cell's (the same centre, without the cell's sampling
    scatter)."""
    import warnings

    from ratescale.stats.joint_fit import held_out_joint
    from ratescale.stats.model_file import model_from_dict
    from ratescale.stats.strength_csv import read_strength_csv
    from ratescale.stats.strength_table import StrengthTable
    from ratescale.study import heldout

    table = read_strength_csv(write_model_table(tmp_path / "t.csv", 12, seed=5))
    with warnings.catch_warnings(), np.errstate(all="ignore"):
        warnings.simplefilter("ignore")
        check, _ = held_out_joint(table, [50e-6, 100e-6, 200e-6], [400e-6])
    assert check.model is not None

    def side(keep, size):      # the rows of one side plus a censored specimen at 1/s
        part = table.subset(keep)
        return StrengthTable.from_arrays(np.append(part.size_m, size),
                                         np.append(part.rate_per_s, 1.0),
                                         np.append(part.strength_pa, 1e6),
                                         np.append(np.zeros(len(part), bool), True))

    sizes = np.asarray(table.size_m, float)
    grid, beyond = side(sizes < 300e-6, 200e-6), side(sizes > 300e-6, 400e-6)
    study = {"beyond": {"chains": check}}
    panels = heldout.beyond_panels(study, grid, beyond)
    model = model_from_dict(check.model)
    cells = {c.rate_per_s: c for c in check.cells}
    assert sorted(p["rate_per_s"] for p in panels) == list(RATES)
    for p in panels:
        rate = p["rate_per_s"]
        broken = np.isclose(beyond.rate_per_s, rate) & ~beyond.censored
        assert sorted(p["strength"]) == sorted(beyond.strength_pa[broken])
        assert ("1 censored left out" in p["title"]) == (rate == 1.0)
        broken = (np.isclose(grid.rate_per_s, rate) & np.isclose(grid.size_m, 200e-6)
                  & ~grid.censored)
        assert sorted(p["reference"]) == sorted(grid.strength_pa[broken])
        strength = model.strength(400e-6, rate)
        s, pf = np.asarray(p["model_strength"]), np.asarray(p["model_pf"])
        np.testing.assert_array_equal(pf, strength.cdf(s))
        assert np.all(np.diff(s) > 0) and np.all(np.diff(pf) >= 0)
        # The ends are the 0.1 % and 99.9 % quantiles or beyond: ppf is a bisection to 1e-10
        # relative in strength, which moves P_f by pdf * sigma * 1e-10, about
        # (mean / std) * 1e-10 < 1e-8 here.
        assert pf[0] <= 1e-3 + 1e-8 and pf[-1] >= 1 - 1e-3 - 1e-8
        # Linear interpolation on the 300-point grid at the median: an error of about
        # h^2/8 |f'|, below 1e-4 in P_f for these near-Gaussian distributions.
        assert np.interp(strength.ppf(0.5), s, pf) == pytest.approx(0.5, abs=1e-3)
        band = dict(zip(p["band_pf"], zip(p["band_low"], p["band_high"])))
        assert all(hi > lo for lo, hi in band.values())
        for q, (lo, hi) in cells[rate].quantile_intervals_pa.items():
            assert lo < band[q][0] < band[q][1] < hi
    assert heldout.beyond_figure(study, grid, beyond, tmp_path / "beyond.png")
    assert (tmp_path / "beyond.png").stat().st_size > 0
    assert heldout.beyond_panels({}, grid, beyond) == []
