"""Campaign TOML → CampaignSpec: units, unknown keys, digest, the shipped campaign files."""

from __future__ import annotations

import pathlib
import pickle

import pytest

from ratescale.campaign.spec import load_spec, spec_from_mapping
from ratescale.errors import InputError

ROOT = pathlib.Path(__file__).resolve().parents[2]

GOOD = """
[campaign]
name = "t"
root_seed = 11
realizations = 4
sizes = ["50um", 0.0001, "0.2mm"]
rates = [1, "1e4/s", 1e5]
thickness = "10um"
l_min = "6um"
store = "out/store"

[material]
ft = 200e6

[field]
correlation_length = "24um"

[solver]
max_iterations = 20
"""


def write(tmp_path, text, name="c.toml"):
    path = tmp_path / name
    path.write_text(text)
    return path


def test_units_defaults_and_relative_store(tmp_path):
    spec = load_spec(write(tmp_path, GOOD))
    assert spec.sizes == pytest.approx((50e-6, 100e-6, 200e-6), rel=1e-15)
    assert spec.rates == (1.0, 1e4, 1e5)
    assert spec.thickness == pytest.approx(10e-6) and spec.l_min == pytest.approx(6e-6)
    assert spec.store == (tmp_path / "out" / "store").resolve()
    assert spec.n_tasks == 3 * 3 * 4
    # Sections are complete: the inline override plus every default of the solver's classes.
    assert spec.material["ft"] == 200e6 and spec.material["E0"] == 530e9
    assert spec.field["correlation_length"] == pytest.approx(24e-6)
    assert spec.solver["max_iterations"] == 20 and "tolerance" in spec.solver


def test_default_store_next_to_file(tmp_path):
    spec = load_spec(write(tmp_path, GOOD.replace('store = "out/store"\n', ""), "grid.toml"))
    assert spec.store == (tmp_path / "grid.store").resolve()


@pytest.mark.parametrize("text, words", [
    (GOOD.replace("l_min =", "lmin ="), ["'lmin'", "[campaign]"]),
    (GOOD.replace("ft = 200e6", "fT = 200e6"), ["fT", "[material]"]),
    (GOOD.replace("max_iterations", "max_iter"), ["max_iter", "[solver]"]),
    (GOOD.replace('correlation_length = "24um"', "la = 1"), ["la", "[field]"]),
    (GOOD + "\n[extra]\nx = 1\n", ["'extra'", "top level"]),
])
def test_unknown_key_names_key_and_table(tmp_path, text, words):
    with pytest.raises(InputError) as info:
        load_spec(write(tmp_path, text))
    for word in words:
        assert word in str(info.value)


@pytest.mark.parametrize("change, words", [
    (("realizations = 4", "realizations = 0"), ["realizations", ">= 1"]),
    (("root_seed = 11", "root_seed = -1"), ["root_seed"]),
    (('sizes = ["50um", 0.0001, "0.2mm"]', 'sizes = ["100um", "50um"]'), ["increasing"]),
    (('sizes = ["50um", 0.0001, "0.2mm"]', 'sizes = ["50 parsecs"]'), ["unit"]),
    (('rates = [1, "1e4/s", 1e5]', "rates = [-1]"), ["positive"]),
    (('rates = [1, "1e4/s", 1e5]', "rates = []"), ["empty"]),
    (('name = "t"', 'keep_fields = "some"'), ["keep_fields", "first"]),
    (("root_seed = 11\n", ""), ["root_seed"]),
    (("ft = 200e6", "ft = -1.0"), ["[material]"]),
    (("ft = 200e6", 'file = "nope.toml"'), ["nope.toml", "does not exist"]),
])
def test_bad_values_raise_input_error(tmp_path, change, words):
    with pytest.raises(InputError) as info:
        load_spec(write(tmp_path, GOOD.replace(*change)))
    for word in words:
        assert word in str(info.value)


def test_not_toml_and_missing_file(tmp_path):
    with pytest.raises(InputError, match="not valid TOML"):
        load_spec(write(tmp_path, "[campaign\n"))
    with pytest.raises(InputError, match="does not exist"):
        load_spec(tmp_path / "missing.toml")


def test_digest_covers_content_not_store_name_or_count(tmp_path):
    base = load_spec(write(tmp_path, GOOD))
    same = [
        GOOD.replace('store = "out/store"', 'store = "elsewhere"'),
        GOOD.replace('name = "t"', 'name = "renamed"'),
        GOOD.replace("realizations = 4", "realizations = 70"),
        GOOD.replace('sizes = ["50um", 0.0001, "0.2mm"]', "sizes = [5e-5, 1e-4, 2e-4]"),
        GOOD.replace("max_iterations = 20", "max_iterations = 20\ntolerance = 1e-5"),  # default
    ]
    for text in same:
        assert load_spec(write(tmp_path, text)).digest == base.digest, text
    different = [
        GOOD.replace("root_seed = 11", "root_seed = 12"),
        GOOD.replace('"0.2mm"', '"0.4mm"'),
        GOOD.replace("ft = 200e6", "ft = 210e6"),
        GOOD.replace("max_iterations = 20", "max_iterations = 21"),
        GOOD.replace('thickness = "10um"', 'thickness = "20um"'),
    ]
    digests = {load_spec(write(tmp_path, text)).digest for text in different}
    assert base.digest not in digests and len(digests) == len(different)


def test_material_file_same_digest_as_inline_content(tmp_path):
    (tmp_path / "m.toml").write_text((ROOT / "src/ratescale/data/aln.toml").read_text()
                                     .replace("ft = 150e6", "ft = 200e6"))
    from_file = load_spec(write(tmp_path, GOOD.replace("ft = 200e6", 'file = "m.toml"')))
    inline = load_spec(write(tmp_path, GOOD))
    assert from_file.material == inline.material
    assert from_file.digest == inline.digest


def test_spec_is_frozen_and_pickles(tmp_path):
    spec = load_spec(write(tmp_path, GOOD))
    with pytest.raises(AttributeError):
        spec.root_seed = 3
    with pytest.raises(TypeError):
        spec.material["ft"] = 1.0
    again = pickle.loads(pickle.dumps(spec))
    assert again == spec and again.digest == spec.digest


def test_raw_sections_when_not_resolved():
    spec = spec_from_mapping({"campaign": {"root_seed": 0, "realizations": 1, "sizes": [1e-4],
                                           "rates": [1.0]}, "solver": {"anything": 1}},
                             resolve_sections=False)
    assert dict(spec.solver) == {"anything": 1} and spec.store is None


def test_shipped_campaign_files():
    paper = load_spec(ROOT / "campaigns" / "paper.toml")
    assert paper.sizes == pytest.approx((50e-6, 100e-6, 200e-6, 400e-6, 800e-6))
    assert paper.rates == pytest.approx((1, 1e3, 2.5e3, 5e3, 7.5e3, 1e4, 3e4, 5e4, 1e5, 2e5))
    assert paper.realizations == 70 and paper.n_tasks == 3500
    assert paper.thickness == pytest.approx(10e-6) and paper.l_min == pytest.approx(6e-6)
    demo = load_spec(ROOT / "campaigns" / "demo.toml")
    assert demo.rates == pytest.approx((1, 1e4, 1e5))
    assert len(demo.sizes) == 3 and demo.sizes[0] == paper.sizes[0] and demo.realizations >= 10
    assert demo.material == paper.material and demo.field == paper.field


@pytest.mark.parametrize("extra, words", [
    ({"curve_points": 2}, ["curve_points", ">= 3"]),
    ({"curve_points": "many"}, ["curve_points"]),
    ({"field_sizes": ["70um"]}, ["field_sizes", "not in campaign.sizes"]),
    ({"field_sizes": []}, ["field_sizes", "non-empty"]),
])
def test_compact_record_keys_are_checked(extra, words):
    from ratescale.campaign.spec import spec_from_mapping

    data = {"campaign": {"name": "t", "root_seed": 1, "realizations": 2,
                         "sizes": ["50um", "100um"], "rates": [1], **extra}}
    with pytest.raises(InputError) as err:
        spec_from_mapping(data, resolve_sections=False)
    for word in words:
        assert word in str(err.value)


def test_compact_record_keys_enter_the_digest_only_when_set():
    from ratescale.campaign.spec import spec_from_mapping

    base = {"name": "t", "root_seed": 1, "realizations": 2, "sizes": ["50um", "100um"],
            "rates": [1]}
    plain = spec_from_mapping({"campaign": base}, resolve_sections=False)
    assert "curve_points" not in plain.canonical() and "field_sizes_m" not in plain.canonical()
    compact = spec_from_mapping({"campaign": {**base, "curve_points": 64,
                                              "field_sizes": ["100um"]}}, resolve_sections=False)
    assert compact.digest != plain.digest
    assert compact.field_sizes == (100e-6,) and compact.curve_points == 64
    again = type(compact).__reduce__(compact)
    rebuilt = again[0](*again[1])
    assert rebuilt.digest == compact.digest and rebuilt.field_sizes == (100e-6,)
