"""export-fe table: a valid cdf that is the model's element distribution."""

import numpy as np
import pytest

from ratescale.errors import InputError
from ratescale.stats import example_model
from ratescale.stats.fe_export import fe_table


@pytest.fixture(scope="module")
def table():
    return fe_table(example_model(), 1e-3, [1.0, 1e4, 1e5], points=61)


def test_valid_cdf_per_rate(table):
    assert table.stress.shape == table.cdf.shape == (3, 62)
    for s, c in zip(table.stress, table.cdf):
        assert s[0] == 0 and c[0] == 0
        assert np.all(np.diff(s) > 0) and np.all(np.diff(c) > 0)
        # Phi(-6) ~ 1e-9 and Phi(6) ~ 1 - 1e-9 at the ends of the grid
        assert c[1] == pytest.approx(9.8658765e-10, rel=1e-4)
        assert 1 - c[-1] == pytest.approx(9.8658765e-10, rel=1e-3)


def test_cdf_is_the_model_element_cdf(table):
    model = example_model()
    for r, s, c in zip(table.rates, table.stress, table.cdf):
        np.testing.assert_allclose(c[1:], model.strength(1e-3, r).cdf(s[1:]), rtol=1e-10)
        row = next(p for p in table.per_rate if p["rate_per_s"] == r)
        # The tabulated cdf integrates to the model mean (trapezoid on the quantile grid).
        mean = np.trapezoid(1 - c, s) + s[-1] * (1 - c[-1])
        assert mean == pytest.approx(row["mean_pa"], rel=2e-3)


def test_header_names_element_and_parameters(table):
    text = table.to_csv()
    assert "# element_size_m: 0.001" in text
    assert text.count("# rate {") == 3
    assert "rate_per_s,stress_pa,cdf" in text


@pytest.mark.parametrize("kw", [dict(element_size=0.0), dict(rates=[]), dict(rates=[-1.0]),
                                dict(points=2)])
def test_bad_input(kw):
    args = dict(element_size=1e-3, rates=[1.0], points=10)
    args.update(kw)
    with pytest.raises(InputError):
        fe_table(example_model(), args["element_size"], args["rates"], points=args["points"])
