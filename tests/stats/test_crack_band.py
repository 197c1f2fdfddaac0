"""The "crack_band" field part of the chains structure (``Structure.field_average``) and its
model-file key.

Oracles: the closed form of the field-mean variance (``side_variance``) and adaptive
quadrature of the defining double integrals (``rectangle_variance_numeric``) for the band of
one crack; its limits (one chain: the band of the whole specimen; many chains: 1/n_p; never
below the whole-specimen mean); the specimen variance of the chains structure, Var_c / n_p +
(kappa cov_h mu_c)^2 V_f, from the chain's own moments; the model file written and read back;
a record without the key (written before it existed) read as the whole-specimen field.
"""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from ratescale.errors import ModelFileError
from ratescale.stats.chains_model import ChainsModel
from ratescale.stats.field_average import (
    crack_band_variance,
    rectangle_variance_numeric,
    side_variance,
    square_variance,
)
from ratescale.stats.joint_fit import presets

from joint_tables import sample_table
from ratescale.stats.joint_model import JointModel, Structure
from ratescale.stats.model_file import model_from_dict, model_to_dict

LA = 24e-6
L0S = 25e-6


# ---------------------------------------------------------------- the band variance
@pytest.mark.parametrize("size", [30e-6, 100e-6, 800e-6])
def test_one_chain_is_the_band_of_the_whole_specimen(size):
    """D_c = D: n_p = 1 and the variance is that of the D x w band, v(D/l) v(w/l), by the
    closed form and by quadrature of its defining integrals."""
    w = min(L0S, size)
    got = float(crack_band_variance(size, size, w, LA))
    assert got == pytest.approx(float(side_variance(size / LA) * side_variance(w / LA)),
                                rel=1e-14)
    assert got == pytest.approx(rectangle_variance_numeric(size, w, LA), rel=1e-8)
    # the band is narrower than the specimen: more variable than the whole-specimen mean
    assert got >= float(square_variance(size, LA))


def test_one_chain_band_std_falls_as_d_to_the_minus_half():
    """w fixed, D >> l_a: v(D/l) ~ sqrt(pi) l / D, so the band's std falls as D^-1/2 (and the
    whole-specimen mean's as D^-1)."""
    sizes = np.array([2e-3, 4e-3, 8e-3])
    v = crack_band_variance(sizes, sizes, L0S, LA)
    slope = np.diff(np.log(np.sqrt(v))) / np.diff(np.log(sizes))
    assert slope == pytest.approx(-0.5, abs=0.01)
    asym = math.sqrt(math.pi) * LA / sizes * side_variance(L0S / LA)
    assert v == pytest.approx(asym, rel=0.01)


def test_many_chains_fall_as_one_over_the_chain_count():
    """Fixed chain side and band: while the band term is the larger, the variance times n_p
    is the band of one chain, v(D_c/l) v(w/l)."""
    # the band term is the larger where v(D_c/l) v(w/l) > pi l^2 / D_c^2 (large D >> l), i.e.
    # D_c > sqrt(pi) l / v(w/l): chains well above l_a (the low rates)
    side_c, w, la = 400e-6, L0S, LA
    sizes = side_c * np.array([1.0, 2.0, 3.0, 5.0, 10.0])
    n_p = (sizes / side_c) ** 2
    v = crack_band_variance(sizes, side_c, w, la)
    one = float(side_variance(side_c / la) * side_variance(w / la))
    assert np.all(v > square_variance(sizes, la))      # the band term is the one taken
    assert v * n_p == pytest.approx(np.full(sizes.shape, one), rel=1e-13)


def test_never_below_the_whole_specimen_mean():
    """max(v(D/l)^2, band / n_p): where the chains are small and many (high rates), the
    whole-specimen mean bounds it, exactly."""
    rng = np.random.default_rng(3)
    sizes = 10 ** rng.uniform(-5, -2.5, 400)
    side_c = sizes * 10 ** rng.uniform(-2, 0, 400)
    w = np.minimum(L0S, side_c)
    v = crack_band_variance(sizes, side_c, w, LA)
    whole = square_variance(sizes, LA)
    band = side_variance(side_c / LA) * side_variance(w / LA) * (side_c / sizes) ** 2
    assert np.all(v >= whole)
    assert np.allclose(v, np.maximum(whole, band), rtol=1e-14, atol=0)   # (D_c/D)^2 vs 1/n_p: ulps
    # small chains far below l_a, many of them: the whole-specimen mean is the one taken
    assert float(crack_band_variance(1e-3, 5e-6, 5e-6, LA)) == float(square_variance(1e-3, LA))


def test_band_variance_rejects_a_bad_correlation_length():
    with pytest.raises(ValueError):
        crack_band_variance(1e-4, 1e-4, 1e-5, 0.0)


# ---------------------------------------------------------------- the structure
def _model(**kw):
    st = Structure("chains", **kw)
    base = {"ln_l0s": math.log(L0S), "ln_mu0": math.log(135e6), "ln_delta0": math.log(20e6),
            "ln_ld4": math.log(150e-6), "b_d": 0.55, "ln_kappa": math.log(0.9)}
    return JointModel(st, np.array([base[n] for n in st.names]), 0.0)


def test_the_default_chains_structure_is_the_crack_band():
    assert Structure("chains").field_average == "crack_band"
    assert presets()["chains"].structure.field_average == "crack_band"
    assert presets()["chains-specimen"].structure.field_average == "specimen"
    with pytest.raises(ValueError, match="field_average"):
        Structure("chains", field_average="area")


@pytest.mark.parametrize("field_average", ["crack_band", "specimen"])
@pytest.mark.parametrize("rate", [1.0, 1e3, 2e5])
def test_specimen_variance_is_the_chains_plus_the_field_part(field_average, rate):
    """Var = Var_c / n_p + (kappa cov_h mu_c)^2 V_f, V_f the band (or whole-specimen) variance
    of the chain side the cell uses; the mean is the chain's in both."""
    model = _model(field_average=field_average)
    s = model.structure
    sizes = np.array([50e-6, 200e-6, 800e-6, 1600e-6])
    cd = model.cell(sizes, rate)
    mean, std = cd.moments()
    side_c = np.sqrt(np.asarray(cd.chain.n, float)) * model.l0s
    n_p = np.maximum((sizes / side_c) ** 2, 1.0)
    if field_average == "crack_band":
        v_f = crack_band_variance(sizes, side_c, np.minimum(model.l0s, side_c), LA)
    else:
        v_f = square_variance(sizes, LA)
    expected = cd.chain_std ** 2 / n_p + (model.kappa * s.field_cov * cd.chain_mean) ** 2 * v_f
    assert std ** 2 == pytest.approx(expected, rel=1e-10)
    other = _model(field_average="specimen" if field_average == "crack_band" else "crack_band")
    assert np.allclose(other.moments(sizes, rate)[0], mean, rtol=1e-14, atol=0)


def test_crack_band_only_adds_scatter():
    """V_f(crack_band) >= V_f(specimen) for every cell, so the std is never smaller, and it
    is larger where the specimen is one chain (the low rates)."""
    sizes = np.array([50e-6, 200e-6, 800e-6, 1600e-6])
    band, whole = _model(), _model(field_average="specimen")
    for rate in (1.0, 1e2, 1e4, 2e5):
        sb, sw = band.moments(sizes, rate)[1], whole.moments(sizes, rate)[1]
        assert np.all(sb >= sw * (1 - 1e-13))
    sb, sw = band.moments(sizes, 1.0)[1], whole.moments(sizes, 1.0)[1]
    assert np.all(sb[1:] > sw[1:] * 1.01)


# ---------------------------------------------------------------- the model file
@pytest.mark.parametrize("field_average", ["crack_band", "specimen"])
def test_model_file_round_trip_keeps_the_field_average(field_average):
    model = ChainsModel(_model(field_average=field_average))
    doc = json.loads(json.dumps(model_to_dict(model)))
    assert doc["structure"]["settings"]["field_average"] == field_average
    back = model_from_dict(doc, source="m.json")
    assert back.joint.structure == model.joint.structure
    sizes, rates = np.array([100e-6, 800e-6, 1.6e-3]), np.array([1.0, 1e3, 1e5])
    m0, s0 = model.mean_std(sizes[:, None], rates[None, :])
    m1, s1 = back.mean_std(sizes[:, None], rates[None, :])
    assert np.array_equal(m0, m1) and np.array_equal(s0, s1)


def test_a_record_without_the_key_is_the_whole_specimen_field():
    """A file written before the key existed predicts what it did: field over the specimen."""
    old = ChainsModel(_model(field_average="specimen"))
    doc = json.loads(json.dumps(model_to_dict(old)))
    del doc["structure"]["settings"]["field_average"]
    back = model_from_dict(doc, source="old.json")
    assert back.joint.structure.field_average == "specimen"
    new = model_from_dict(json.loads(json.dumps(model_to_dict(ChainsModel(_model())))))
    size, rate = 800e-6, 1.0
    assert back.strength(size, rate).std() == old.strength(size, rate).std()
    assert new.strength(size, rate).std() > 1.01 * back.strength(size, rate).std()


@pytest.mark.parametrize("value, expected", [("area", "field_average='area'"),
                                             (1, "must be a text")])
def test_a_bad_field_average_is_one_line(value, expected):
    doc = json.loads(json.dumps(model_to_dict(ChainsModel(_model()))))
    doc["structure"]["settings"]["field_average"] = value
    with pytest.raises(ModelFileError) as err:
        model_from_dict(doc, source="m.json")
    assert expected in str(err.value) and "\n" not in str(err.value)


# ---------------------------------------------------------------- the fit
def test_crack_band_fit_contains_the_generating_l0s():
    """A table sampled from the crack-band model (4 rates, 50-400 um, 40 per cell), fitted
    with it: the WLS optimum is below the objective at the truth (the optimiser is not the
    limit), the profile 95 % interval of l0s contains the generating 25 um (here l0s is less
    well identified than with the whole-specimen field: the band width is min(l0s, D_c)), and
    the means extrapolated to 800 um are within 2 %."""
    import warnings

    from ratescale.stats.joint_fit import JointData, JointOptions, _objective_value, joint_fit
    from ratescale.stats.joint_fit import profile_l0s

    truth = _model()
    rates = (1.0, 3e3, 3e4, 2e5)
    table = sample_table(truth, (50e-6, 100e-6, 200e-6, 400e-6), rates)
    opts = JointOptions(Structure("chains"), max_starts=2, max_nfev=60)
    with warnings.catch_warnings(), np.errstate(all="ignore"):
        warnings.simplefilter("ignore")
        fit = joint_fit(table, opts)
        assert fit.objective <= _objective_value(truth, JointData.from_table(table), opts)
        lo, hi = profile_l0s(fit, points=9).interval
    assert lo <= truth.l0s <= hi
    for r in rates:
        m = fit.model.moments(np.array([800e-6]), r)[0][0]
        m0 = truth.moments(np.array([800e-6]), r)[0][0]
        assert m == pytest.approx(m0, rel=0.02)
