"""Model files (``ratescale-model/1``): round trip, the bundled example, validation errors."""

import copy
import json

import numpy as np
import pytest

from ratescale.errors import ModelFileError
from ratescale.stats import (
    RateDependentWeakestLink,
    RateFunctions,
    StaticRVE,
    example_model,
    example_model_path,
    load_model,
    model_from_dict,
    model_to_dict,
    save_model,
)
from ratescale.stats.model_file import load_document
from stats_docs import FORMAT_EXAMPLE_DOC  # the model-format example (shared)

pytestmark = pytest.mark.filterwarnings("error")



def test_issue_example_document_loads_and_round_trips(tmp_path):
    model = model_from_dict(FORMAT_EXAMPLE_DOC)
    assert model.static_rve == StaticRVE(l0=2e-5, m=30, p_gr=5e-4, mu=1.3e8, delta=2.6e7)
    path = save_model(model, tmp_path / "m.json", note="test")
    again = load_model(path)
    assert model_to_dict(again) == model_to_dict(model)
    assert load_document(path)["note"] == "test"
    for size, rate in ((5e-5, 1.0), (1e-3, 2e4)):
        assert again.mean(size, rate) == model.mean(size, rate)


def test_options_default_and_continuous_switch():
    doc = copy.deepcopy(FORMAT_EXAMPLE_DOC)
    del doc["options"]
    assert model_from_dict(doc).bundle_count == "ceil"
    doc["options"] = {"bundle_count": "continuous", "tail": "weibull"}
    m = model_from_dict(doc)
    assert (m.bundle_count, m.tail) == ("continuous", "weibull")


def test_example_model_is_illustrative_and_plausible():
    doc = json.loads(example_model_path().read_text())
    assert "illustrative" in doc["note"].lower()
    model = example_model()
    assert isinstance(model, RateDependentWeakestLink)
    assert 20e-6 <= model.static_rve.l0 <= 40e-6
    assert model.mean(50e-6, 1.0) == pytest.approx(110e6, rel=0.02)
    means = model.mean(50e-6, np.array(model.rate_functions.rate))
    assert np.all(np.diff(means) > 0)  # strength rises with rate
    sizes = np.array([50e-6, 100e-6, 200e-6, 400e-6, 800e-6])
    assert np.all(np.diff(model.mean(sizes, 1.0)) < 0)  # size effect at low rate


def _broken(path_keys, value):
    doc = copy.deepcopy(FORMAT_EXAMPLE_DOC)
    target = doc
    for k in path_keys[:-1]:
        target = target[k]
    if value is KeyError:
        del target[path_keys[-1]]
    else:
        target[path_keys[-1]] = value
    return doc


@pytest.mark.parametrize("keys, value, message", [
    (["format"], "ratescale-model/2", r"format='ratescale-model/2' is not supported"),
    (["static_rve", "m"], -3, r"static_rve.m=-3 must be positive"),
    (["static_rve", "p_gr"], 1.2, r"static_rve.p_gr=1.2 must lie in the open interval \(0, 1\)"),
    (["static_rve", "delta"], 0, r"static_rve.delta=0 must be positive"),
    (["static_rve", "mu"], "big", r"static_rve.mu='big' must be a number"),
    (["static_rve", "l0"], KeyError, r"missing key static_rve.l0"),
    (["static_rve", "mm"], 3, r"unknown key static_rve.mm"),
    (["rate_functions", "rate"], [1, 1e5, 1e4],
     r"rate_functions.rate must be strictly increasing: rate\[1\]=100000.0"),
    (["rate_functions", "f"], [1, 1.2], r"rate_functions.f has 2 values but rate has 3"),
    (["rate_functions", "q"], 0.9, r"rate_functions.q=0.9 must be a list of numbers"),
    (["options", "bundle_count"], "floor", r"options.bundle_count='floor' is not allowed"),
    (["options", "tail"], "exp", r"options.tail='exp' is not allowed"),
    (["rate_functions"], KeyError, r"missing section 'rate_functions'"),
])
def test_validation_errors_name_key_and_value(keys, value, message):
    with pytest.raises(ModelFileError, match=message):
        model_from_dict(_broken(keys, value), source="model file 'x.json'")


def test_file_level_errors(tmp_path):
    with pytest.raises(ModelFileError, match="does not exist"):
        load_model(tmp_path / "missing.json")
    bad = tmp_path / "bad.json"
    bad.write_text('{"format": "ratescale-model/1", ')
    with pytest.raises(ModelFileError, match="is not valid JSON"):
        load_model(bad)
    nan = tmp_path / "nan.json"
    nan.write_text(json.dumps(FORMAT_EXAMPLE_DOC).replace("30", "NaN", 1))
    with pytest.raises(ModelFileError, match="NaN is not a finite number"):
        load_model(nan)
    arr = tmp_path / "list.json"
    arr.write_text("[1, 2]")
    with pytest.raises(ModelFileError, match="one JSON object"):
        load_model(arr)


def test_model_in_code_equals_model_from_file():
    model = RateDependentWeakestLink(
        static_rve=StaticRVE(l0=2e-5, m=30, p_gr=5e-4, mu=1.3e8, delta=2.6e7),
        rate_functions=RateFunctions(**FORMAT_EXAMPLE_DOC["rate_functions"]))
    assert model_to_dict(model) == model_to_dict(model_from_dict(FORMAT_EXAMPLE_DOC))
