"""A store's results as pandas and xarray objects (the optional ``frames`` extra).

:meth:`Store.to_dataframe` gives one row per recorded realization, :meth:`Store.to_dataset`
the scalars over the full grid size × rate × realization; both come from
:meth:`Store.table` and carry the units of their columns and what the manifest says of the
campaign. pandas and xarray are imported here only, when asked for. The functions take a
:class:`~ratescale.campaign.store.Store` (its ``table()``, ``tasks()``, ``manifest`` and
``path``); the store module imports this one, not the other way round.
"""

from __future__ import annotations

import importlib
import json
from typing import Any

import numpy as np

#: Table columns that are not result scalars (the grid coordinates of a row and its status).
COORDINATE_COLUMNS = ("task_id", "size_index", "rate_index", "realization", "size_m",
                      "rate_per_s", "seed", "status")
#: Unit of a column from the end of its name (SI); other numbers are dimensionless ("1").
_SUFFIX_UNITS = (("_per_s", "1/s"), ("_pa", "Pa"), ("_j", "J"), ("_m", "m"), ("_s", "s"))
_LONG_NAMES = {
    "size_m": "specimen size D", "rate_per_s": "strain rate", "realization": "realization",
    "seed": "seed of the realization (numpy.random.default_rng)", "task_id": "task id",
    "status": "done, failed or remaining", "nominal_strength_pa": "nominal strength sigma_N",
    "strain_at_peak": "nominal strain at the peak", "initial_modulus_pa": "initial modulus",
    "task_wall_s": "wall time of the task in its worker",
    "task_cpu_s": "CPU time of the task in its worker",
}
_IDENTIFIERS = {"task_id", "size_index", "rate_index", "realization", "seed", "status"}
#: What a grid point holds where the table has no row (status) or no value (the rest).
_MISSING = {"status": "remaining"}


def _import(module: str):
    try:
        return importlib.import_module(module)
    except ImportError:
        raise ImportError(f"{module} is needed to read a store as {module} objects: "
                          "pip install 'ratescale[frames]'") from None


def units(column: str, values: np.ndarray) -> str | None:
    """SI unit of a table column from the end of its name (``"Pa"``, ``"m"``, ``"1/s"``,
    ``"J"``, ``"s"``, else ``"1"``); None for identifiers and text."""
    if column in _IDENTIFIERS or values.dtype.kind not in "biuf":
        return None
    for suffix, unit in _SUFFIX_UNITS:
        if column.endswith(suffix):
            return unit
    return "1"


def _attrs(column: str, values: np.ndarray) -> dict[str, str]:
    out = {}
    if column in _LONG_NAMES:
        out["long_name"] = _LONG_NAMES[column]
    unit = units(column, values)
    if unit is not None:
        out["units"] = unit
    return out


def campaign_attrs(store) -> dict[str, Any]:
    """What the manifest says of the campaign, as flat attributes (JSON for the tables)."""
    m = store.manifest
    spec = m["spec"]
    return {
        "campaign": spec["name"], "store": str(store.path), "format": m["format"],
        "format_version": m["format_version"], "spec_digest": m["spec_digest"],
        "package_version": m["package_version"], "created_utc": m.get("created_utc", ""),
        "updated_utc": m.get("updated_utc", ""), "root_seed": spec["root_seed"],
        "realizations": spec["realizations"], "thickness_m": spec["thickness_m"],
        "l_min_m": spec["l_min_m"], "keep_fields": spec["keep_fields"],
        "spec_json": json.dumps(spec, sort_keys=True),
    }


def to_dataframe(store):
    """One row per recorded realization (done or failed): the columns of :meth:`Store.table`
    in its order, a RangeIndex; ``attrs["units"]`` maps columns to SI units and the other
    ``attrs`` describe the campaign (:func:`campaign_attrs`)."""
    pd = _import("pandas")
    table = store.table()
    frame = pd.DataFrame(table)
    frame.attrs.update(campaign_attrs(store))
    frame.attrs["units"] = {k: u for k, v in table.items() if (u := units(k, v)) is not None}
    return frame


def to_dataset(store):
    """The scalars over the grid ``size_m × rate_per_s × realization`` (every task of the
    campaign; NaN and status ``"remaining"`` where nothing is recorded, NaN where a task
    failed), coordinates in m and 1/s, ``seed`` and ``task_id`` as coordinates of every
    point, units and long names as variable attributes, the campaign as dataset attributes."""
    xr = _import("xarray")
    spec = store.manifest["spec"]
    sizes, rates = spec["sizes_m"], spec["rates_per_s"]
    shape = (len(sizes), len(rates), spec["realizations"])
    tasks = store.tasks()  # grid order: size, rate, realization
    seeds = np.array([t.seed for t in tasks], dtype=np.int64).reshape(shape)
    ids = np.array([t.task_id for t in tasks], dtype=str).reshape(shape)
    table = store.table()
    where = (table["size_index"], table["rate_index"], table["realization"])
    dims = ("size_m", "rate_per_s", "realization")
    data = {}
    for name in ["status", *(c for c in table if c not in COORDINATE_COLUMNS)]:
        values = table[name]
        text = values.dtype.kind == "U"
        full = np.full(shape, _MISSING.get(name, "" if text else np.nan),
                       dtype=object if text else float)
        full[where] = values
        data[name] = (dims, full.astype(str) if text else full, _attrs(name, values))
    coords = {
        "size_m": ("size_m", np.asarray(sizes, dtype=float)),
        "rate_per_s": ("rate_per_s", np.asarray(rates, dtype=float)),
        "realization": ("realization", np.arange(shape[2])),
        "seed": (dims, seeds), "task_id": (dims, ids),
    }
    coords = {k: (*v, _attrs(k, v[1])) for k, v in coords.items()}
    return xr.Dataset(data, coords=coords, attrs=campaign_attrs(store))
