"""Campaign specification: a TOML file → a frozen, validated, SI-unit :class:`CampaignSpec`.

A campaign is the grid ``sizes × rates × realizations`` of independent simulations. The file::

    [campaign]
    name = "demo"
    root_seed = 20180521
    realizations = 20            # per (size, rate) cell
    sizes = ["50um", "100um"]    # strings with a unit, or floats in metres
    rates = [1, 1e4, "1e5/s"]    # 1/s
    thickness = "10um"           # optional, default 10 µm
    l_min = "6um"                # optional, default 6 µm
    store = "../stores/demo"     # optional, relative to this file; default <file stem>.store
    keep_fields = "first"        # "first" (realization 0 of each cell), "all" or "none"
    field_sizes = ["100um"]      # optional: only these sizes keep fields (default: every size)
    curve_points = 128           # optional: curves thinned to ≤ 128 points, float32 (default 0)

    [material]                   # inline keys for Material.from_mapping, or
    file = "aln.toml"            # a material file (relative to this file)

    [field]                      # keys for FieldSpec.from_mapping (optional)
    [solver]                     # keys for SolverOptions.from_mapping (optional)
    [slurm]                      # how ``--slurm`` submits jobs (ratescale.campaign.slurm)

Unknown keys raise :class:`~ratescale.errors.InputError` naming the key and its table. The
``material``, ``field`` and ``solver`` tables are checked by the solver's own ``from_mapping``
constructors at load time (not in a worker) and kept complete, defaults filled in; an inline
``[material]`` table overrides the packaged AlN values key by key. The ``[slurm]`` table says
where tasks run, not what they compute: it is kept apart from the canonical spec and the digest.

The :attr:`CampaignSpec.digest` identifies what the records of a store mean; see
``docs/decisions/campaign.md`` for what it covers.
"""

from __future__ import annotations

import hashlib
import json
import math
import pathlib
import tomllib
import dataclasses
from dataclasses import dataclass
from types import MappingProxyType
from typing import Any, Mapping

from ratescale._version import __version__
from ratescale.campaign.checks import check_keys, positive_int
from ratescale.campaign.slurm import SlurmSettings, slurm_from_mapping
from ratescale.errors import InputError, ModelFileError, read_text
from ratescale.units import parse_rate, parse_size

#: Tables and keys a campaign file may contain.
_TOP_TABLES = ("campaign", "material", "field", "solver", "slurm")
_CAMPAIGN_KEYS = (
    "name", "root_seed", "realizations", "sizes", "rates", "thickness", "l_min", "store",
    "keep_fields", "field_sizes", "curve_points",
)
_KEEP_FIELDS = ("first", "all", "none")


def _freeze(value: Any) -> Any:
    """Read-only, hashable-free deep copy of TOML data (dicts → MappingProxyType, lists → tuples)."""
    if isinstance(value, Mapping):
        return MappingProxyType({k: _freeze(v) for k, v in value.items()})
    if isinstance(value, (list, tuple)):
        return tuple(_freeze(v) for v in value)
    return value


def _thaw(value: Any) -> Any:
    """Plain ``dict``/``list`` copy of frozen data (for JSON and for the solver's constructors)."""
    if isinstance(value, Mapping):
        return {k: _thaw(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_thaw(v) for v in value]
    return value


@dataclass(frozen=True)
class CampaignSpec:
    """A validated campaign, SI units inside.

    Attributes
    ----------
    name : str
        Label of the campaign.
    root_seed : int
        Root of every task's seed (see :mod:`ratescale.campaign.seeds`), >= 0.
    realizations : int
        Realizations per (size, rate) cell, >= 1.
    sizes : tuple of float
        Specimen sizes D = L in m, strictly increasing, shape (n_sizes,).
    rates : tuple of float
        Strain rates in 1/s, strictly increasing, shape (n_rates,).
    thickness : float
        Specimen thickness b in m.
    l_min : float
        Minimum nucleus distance in m.
    store : pathlib.Path or None
        Store directory (absolute), or None when the spec does not name one.
    keep_fields : str
        Which realizations keep their facet fields: ``"first"``, ``"all"`` or ``"none"``.
    field_sizes : tuple of float or None
        The sizes (m, members of ``sizes``) whose records keep fields; None: every size.
    curve_points : int
        0: records keep every step of the curves; n ≥ 3: at most n points, chosen along the
        stress–strain curve (:func:`ratescale.campaign.tasks.thin_curves`), and every array of
        a record in single precision (compact stores).
    material, field, solver : Mapping
        Complete (read-only) tables for ``Material.from_mapping``, ``FieldSpec.from_mapping``
        and ``SolverOptions.from_mapping``; a material file is read into ``material`` so that
        the digest covers its content, not its path.
    slurm : SlurmSettings
        How ``run_campaign(..., slurm=True)`` submits SLURM jobs; not part of
        :meth:`canonical` nor of the digest (it does not change a record).
    """

    name: str
    root_seed: int
    realizations: int
    sizes: tuple[float, ...]
    rates: tuple[float, ...]
    thickness: float = 10e-6
    l_min: float = 6e-6
    store: pathlib.Path | None = None
    keep_fields: str = "first"
    field_sizes: tuple[float, ...] | None = None
    curve_points: int = 0
    material: Mapping[str, Any] = dataclasses.field(default_factory=lambda: MappingProxyType({}))
    field: Mapping[str, Any] = dataclasses.field(default_factory=lambda: MappingProxyType({}))
    solver: Mapping[str, Any] = dataclasses.field(default_factory=lambda: MappingProxyType({}))
    slurm: SlurmSettings = dataclasses.field(default_factory=SlurmSettings)

    @property
    def n_tasks(self) -> int:
        """Number of tasks, ``len(sizes) * len(rates) * realizations``."""
        return len(self.sizes) * len(self.rates) * self.realizations

    def canonical(self) -> dict:
        """JSON-ready description of the spec, the store path excluded (it is not content)."""
        return {
            "name": self.name,
            "root_seed": self.root_seed,
            "realizations": self.realizations,
            "sizes_m": list(self.sizes),
            "rates_per_s": list(self.rates),
            "thickness_m": self.thickness,
            "l_min_m": self.l_min,
            "keep_fields": self.keep_fields,
            **self._record_options(),
            "material": _thaw(self.material),
            "field": _thaw(self.field),
            "solver": _thaw(self.solver),
        }

    def _record_options(self) -> dict:
        # Only where set: stores written before these keys existed keep their digest.
        options = {}
        if self.field_sizes is not None:
            options["field_sizes_m"] = list(self.field_sizes)
        if self.curve_points:
            options["curve_points"] = self.curve_points
        return options

    @property
    def digest(self) -> str:
        """sha256 (hex) of what the records mean: the canonical spec and the package version.

        ``realizations`` and ``name`` are left out on purpose: a task's seed depends only on
        its coordinates, so raising the count extends a campaign without changing any record.
        """
        content = self.canonical()
        del content["realizations"], content["name"]
        content["package_version"] = __version__
        text = json.dumps(content, sort_keys=True, separators=(",", ":"), allow_nan=False)
        return hashlib.sha256(text.encode()).hexdigest()

    def __reduce__(self):
        # MappingProxyType does not pickle; rebuild from the canonical form instead.
        return (spec_from_canonical, (self.canonical(), self.store, self.slurm))

    def with_realizations(self, realizations: int) -> "CampaignSpec":
        """Copy with another realization count (same digest)."""
        return _replace(self, realizations=positive_int(realizations, "campaign.realizations"))

    def with_store(self, store: str | pathlib.Path) -> "CampaignSpec":
        """Copy that writes to another store directory."""
        return _replace(self, store=pathlib.Path(store).resolve())


def _replace(spec: CampaignSpec, **changes) -> CampaignSpec:
    return dataclasses.replace(spec, **changes)


def _decimal(value: float) -> float:
    """Round to 15 significant digits: ``"50um"`` parses to 50·1e-6 = 4.9999999999999996e-05,
    which must equal the 5e-05 of ``sizes = [5e-5]`` (same digest, clean tables)."""
    return float(f"{value:.15g}")


def _increasing(values: list[float], where: str, unit: str) -> tuple[float, ...]:
    values = [_decimal(v) for v in values]
    if not values:
        raise InputError(f"{where} is empty; give at least one value ({unit})")
    for a, b in zip(values, values[1:]):
        if not b > a:
            raise InputError(f"{where} must be strictly increasing; got {a:g} then {b:g} {unit}")
    return tuple(values)


def _resolve_section(name: str, table: dict, base_dir: pathlib.Path) -> dict:
    """The complete, validated ``[material]``/``[field]``/``[solver]`` table.

    The solver's own constructors judge the table (unknown keys, bad values) and fill in the
    defaults, so the error comes at load time, not in a worker, and the digest covers every
    value a simulation uses (a changed default changes the digest).
    """
    try:
        if name == "material":
            from ratescale.discrete.material import Material, default_material, load_material

            if "file" in table:
                if len(table) != 1:
                    extra = sorted(set(table) - {"file"})
                    raise InputError(f"[material] has 'file' and inline keys {extra}; "
                                     "give one or the other")
                path = base_dir / str(table["file"])
                if not path.is_file():
                    raise InputError(f"[material] file {str(path)!r} does not exist")
                return load_material(path).to_mapping()
            return Material.from_mapping(table, base=default_material()).to_mapping()
        if name == "field":
            from ratescale.meso.fields import FieldSpec

            return dataclasses.asdict(FieldSpec.from_mapping(table))
        from ratescale.discrete.options import SolverOptions

        return SolverOptions.from_mapping(table).to_dict()
    except InputError as err:
        raise InputError(f"[{name}] table: {err}") from None
    except TypeError as err:  # e.g. a string where a number is needed
        raise InputError(f"[{name}] table is not valid: {err}") from None


def spec_from_mapping(data: Mapping[str, Any], base_dir: str | pathlib.Path = ".",
                      *, resolve_sections: bool = True) -> CampaignSpec:
    """Build a :class:`CampaignSpec` from parsed TOML data.

    Parameters
    ----------
    data : Mapping
        The parsed file (tables ``campaign``, ``material``, ``field``, ``solver``).
    base_dir : path
        Directory that relative paths in the file (``store``, ``material.file``) refer to.
    resolve_sections : bool
        Validate ``material``/``field``/``solver`` with the solver's ``from_mapping`` and
        keep them complete (defaults filled in). False keeps the raw tables (tests of the
        campaign machinery with a fake task).

    Raises
    ------
    InputError
        Unknown table or key, a missing required key, or a value outside what is allowed.
    """
    base_dir = pathlib.Path(base_dir).resolve()
    for key, value in data.items():
        if key not in _TOP_TABLES:
            raise InputError(f"unknown table or key {key!r} at the top level of the campaign "
                             f"file; allowed tables: {', '.join(_TOP_TABLES)}")
        if not isinstance(value, Mapping):
            raise InputError(f"{key!r} must be a table ([{key}])")
    camp = data.get("campaign")
    if camp is None:
        raise InputError("the campaign file has no [campaign] table")
    check_keys(camp, _CAMPAIGN_KEYS, "campaign")
    for required in ("root_seed", "realizations", "sizes", "rates"):
        if required not in camp:
            raise InputError(f"[campaign] needs the key {required!r}")

    name = camp.get("name", "campaign")
    if not isinstance(name, str) or not name:
        raise InputError(f"campaign.name = {name!r} must be a non-empty string")
    root_seed = positive_int(camp["root_seed"], "campaign.root_seed", minimum=0)
    realizations = positive_int(camp["realizations"], "campaign.realizations")
    for key in ("sizes", "rates"):
        if not isinstance(camp[key], list):
            raise InputError(f"campaign.{key} must be a list, got {camp[key]!r}")
    sizes = _increasing([parse_size(s) for s in camp["sizes"]], "campaign.sizes", "m")
    rates = _increasing([parse_rate(r) for r in camp["rates"]], "campaign.rates", "1/s")
    thickness = _decimal(parse_size(camp.get("thickness", 10e-6)))
    l_min = _decimal(parse_size(camp.get("l_min", 6e-6)))
    keep_fields = camp.get("keep_fields", "first")
    if keep_fields not in _KEEP_FIELDS:
        raise InputError(f"campaign.keep_fields = {keep_fields!r}; allowed: "
                         f"{', '.join(_KEEP_FIELDS)}")
    field_sizes = camp.get("field_sizes")
    if field_sizes is not None:
        if not isinstance(field_sizes, list) or not field_sizes:
            raise InputError(f"campaign.field_sizes = {field_sizes!r} must be a non-empty list "
                             "of sizes")
        field_sizes = tuple(_decimal(parse_size(s)) for s in field_sizes)
        stray = [s for s in field_sizes if s not in sizes]
        if stray:
            raise InputError(f"campaign.field_sizes has {', '.join(f'{s:g} m' for s in stray)}, "
                             "not in campaign.sizes")
    curve_points = camp.get("curve_points", 0)
    if curve_points != 0:
        curve_points = positive_int(curve_points, "campaign.curve_points", minimum=3)
    store = camp.get("store")
    if store is not None:
        if not isinstance(store, str) or not store:
            raise InputError(f"campaign.store = {store!r} must be a path string")
        store = (base_dir / store).resolve()

    material = dict(data.get("material", {}))
    field_table = dict(data.get("field", {}))
    solver = dict(data.get("solver", {}))
    if resolve_sections:
        material = _resolve_section("material", material, base_dir)
        field_table = _resolve_section("field", field_table, base_dir)
        solver = _resolve_section("solver", solver, base_dir)
    # The JSON form must round-trip exactly, so reject what JSON cannot hold (NaN, dates).
    for section_name, table in (("material", material), ("field", field_table), ("solver", solver)):
        try:
            json.dumps(table, allow_nan=False)
        except (TypeError, ValueError) as err:
            raise InputError(f"[{section_name}] holds a value JSON cannot store: {err}") from None
    for value, where in ((thickness, "thickness"), (l_min, "l_min")):
        if not math.isfinite(value):
            raise InputError(f"campaign.{where} must be finite")
    return CampaignSpec(
        name=name, root_seed=root_seed, realizations=realizations, sizes=sizes, rates=rates,
        thickness=thickness, l_min=l_min, store=store, keep_fields=keep_fields,
        field_sizes=field_sizes, curve_points=curve_points, material=_freeze(material),
        field=_freeze(field_table), solver=_freeze(solver),
        slurm=slurm_from_mapping(data.get("slurm", {})),
    )


def load_spec(path: str | pathlib.Path, *, resolve_sections: bool = True) -> CampaignSpec:
    """Read a campaign TOML file (see the module docstring for its tables).

    A spec without ``store`` gets ``<file stem>.store`` next to the file.
    """
    path = pathlib.Path(path)
    if path.is_dir():
        if (path / "manifest.json").is_file():
            raise InputError(f"campaign file {str(path)!r} is a campaign store, not a file; "
                             "give the campaign TOML file (`ratescale campaign status` and "
                             "`summary` read a store)")
        raise InputError(f"campaign file {str(path)!r} is a directory, not a file; give the "
                         "campaign TOML file")
    if not path.exists():
        raise InputError(f"campaign file {str(path)!r} does not exist")
    if not path.is_file():
        raise InputError(f"campaign file {str(path)!r} is not a regular file; give the "
                         "campaign TOML file")
    try:
        data = tomllib.loads(read_text(path, "campaign file"))
    except (tomllib.TOMLDecodeError, UnicodeDecodeError) as err:
        raise InputError(f"campaign file {str(path)!r} is not valid TOML: {err}") from None
    except RecursionError:  # tomllib parses nested arrays recursively
        raise InputError(f"campaign file {str(path)!r} nests its values too deeply to be "
                         "read") from None
    spec = spec_from_mapping(data, path.parent, resolve_sections=resolve_sections)
    if spec.store is None:
        spec = spec.with_store(path.parent / f"{path.stem}.store")
    return spec


def spec_from_canonical(content: Mapping[str, Any], store: str | pathlib.Path | None = None,
                        slurm: SlurmSettings | None = None) -> CampaignSpec:
    """Rebuild a spec from :meth:`CampaignSpec.canonical` (as kept in a store's manifest)."""
    try:
        return CampaignSpec(
            name=content["name"], root_seed=int(content["root_seed"]),
            realizations=int(content["realizations"]),
            sizes=tuple(float(s) for s in content["sizes_m"]),
            rates=tuple(float(r) for r in content["rates_per_s"]),
            thickness=float(content["thickness_m"]), l_min=float(content["l_min_m"]),
            store=None if store is None else pathlib.Path(store).resolve(),
            keep_fields=content["keep_fields"],
            field_sizes=(None if content.get("field_sizes_m") is None
                         else tuple(float(s) for s in content["field_sizes_m"])),
            curve_points=int(content.get("curve_points", 0)),
            material=_freeze(content["material"]), field=_freeze(content["field"]),
            solver=_freeze(content["solver"]), slurm=slurm or SlurmSettings(),
        )
    except (KeyError, TypeError, ValueError) as err:
        raise ModelFileError(f"the store's manifest has no valid campaign spec: {err}") from None
