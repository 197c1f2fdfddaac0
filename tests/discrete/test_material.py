"""Material parameters and the material TOML file (spec §7; bad input)."""

import math

import pytest

from ratescale.discrete.material import (
    MATERIAL_KEYS,
    Material,
    default_material,
    load_material,
)
from ratescale.errors import InputError, ModelFileError, RatescaleError


def _write_toml(path, mapping):
    path.write_text("".join(f"{k} = {v!r}\n" for k, v in mapping.items()))
    return path


def test_aln_values_are_the_papers():
    m = Material.aln()
    assert (m.E0, m.alpha, m.ft, m.mu, m.zeta, m.density) == (530e9, 0.17, 150e6, 0.2, 0.95, 3260.0)
    assert m.fs == pytest.approx(3 * m.ft, rel=1e-15)
    assert m.Gt == 2.0 and m.Gs == pytest.approx(16 * m.Gt, rel=1e-15)


def test_length_scales_match_spec_eq19():
    # spec §3, Eq. (19) limits: lt = 47.11 um, ls = 83.75 um, 2 alpha ls = 28.5 um.
    m = Material.aln()
    assert m.tensile_length == pytest.approx(47.11e-6, abs=0.005e-6)
    assert m.shear_length == pytest.approx(83.75e-6, abs=0.005e-6)
    assert m.max_facet_length == pytest.approx(28.5e-6, abs=0.05e-6)


def test_packaged_file_equals_aln_defaults():
    assert default_material() == Material.aln()


def test_file_round_trip(tmp_path):
    original = Material.from_mapping({"ft": 123e6, "Gs": 20.0}, base=Material.aln())
    loaded = load_material(_write_toml(tmp_path / "m.toml", original.to_mapping()))
    assert loaded == original


def test_material_table_is_accepted(tmp_path):
    items = Material.aln().to_mapping().items()
    body = "[material]\n" + "".join(f"{k} = {v!r}\n" for k, v in items)
    (tmp_path / "m.toml").write_text(body)
    assert load_material(tmp_path / "m.toml") == Material.aln()


def test_missing_keys_in_file_are_named(tmp_path):
    mapping = Material.aln().to_mapping()
    del mapping["Gs"], mapping["zeta"]
    path = _write_toml(tmp_path / "m.toml", mapping)
    with pytest.raises(ModelFileError, match=r"missing material key\(s\) Gs, zeta") as info:
        load_material(path)
    assert "m.toml" in str(info.value)


def test_unknown_key_is_named_with_allowed_keys(tmp_path):
    mapping = {**Material.aln().to_mapping(), "poisson": 0.2}
    with pytest.raises(ModelFileError, match="unknown material key.*poisson.*allowed: E0"):
        load_material(_write_toml(tmp_path / "m.toml", mapping))


def test_from_mapping_without_base_requires_every_key():
    with pytest.raises(InputError, match="missing material key"):
        Material.from_mapping({"E0": 1e9})


def test_from_mapping_base_overrides_only_given_keys():
    m = Material.from_mapping({"ft": 200e6}, base=Material.aln())
    assert m.ft == 200e6 and m.fs == Material.aln().fs


@pytest.mark.parametrize(
    ("key", "value", "pattern"),
    [
        ("E0", -1.0, "E0 = -1.0 must be > 0"),
        ("Gt", 0.0, "Gt = 0.0 must be > 0"),
        ("alpha", 1.5, r"alpha = 1.5 must be in \(0, 1\]"),
        ("mu", -0.1, "mu = -0.1 must be >= 0"),
        ("zeta", 6.0, "zeta = 6.0 must be below 1/mu"),
        ("fs", 20e6, "fs must exceed mu\\*ft"),
        ("ft", "150MPa", "ft = '150MPa' must be a number"),
        ("alpha", True, "alpha = True must be a number"),
        ("density", math.inf, "density = inf must be finite"),
    ],
)
def test_bad_values_name_the_value_and_the_limit(key, value, pattern):
    with pytest.raises(InputError, match=pattern):
        Material.from_mapping({key: value}, base=Material.aln())


def test_bad_value_in_file_is_a_model_file_error(tmp_path):
    mapping = {**Material.aln().to_mapping(), "E0": -5.0}
    with pytest.raises(ModelFileError, match="E0 = -5.0"):
        load_material(_write_toml(tmp_path / "m.toml", mapping))


def test_invalid_toml_and_missing_file(tmp_path):
    (tmp_path / "bad.toml").write_text("E0 = = 3\n")
    with pytest.raises(ModelFileError, match="not valid TOML"):
        load_material(tmp_path / "bad.toml")
    with pytest.raises(ModelFileError, match="cannot read"):
        load_material(tmp_path / "nope.toml")


def test_errors_are_user_errors_for_the_cli():
    # The CLI prints RatescaleError as one line with exit 2; both error types must be caught.
    assert issubclass(ModelFileError, RatescaleError) and issubclass(InputError, RatescaleError)


def test_every_key_is_documented_in_the_packaged_file():
    from importlib import resources

    text = (resources.files("ratescale") / "data" / "aln.toml").read_text()
    lines = text.splitlines()
    for key in MATERIAL_KEYS:
        i = next(n for n, line in enumerate(lines) if line.startswith(f"{key} ="))
        assert lines[i - 1].startswith("#"), f"key {key} has no comment above it"
