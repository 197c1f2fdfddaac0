"""Calibrated-model files, format ``ratescale-model/1`` (documented in ``docs/model-format.md``).

The numerics (:mod:`ratescale.stats.weakest_link`) never touch files; this module is the one
place that turns a JSON document into a :class:`RateDependentWeakestLink` and back. Every
problem raises :class:`ratescale.errors.ModelFileError` naming the file, the key and the
value, and what is allowed.

::

    {"format": "ratescale-model/1",
     "static_rve": {"l0": 2.0e-5, "m": 30, "p_gr": 5e-4, "mu": 1.3e8, "delta": 2.6e7},
     "rate_functions": {"rate": [1, 1e4, 1e5], "l0": [2e-5, 3e-5, 1e3],
                        "f": [1, 1.2, 1.5], "g": [1, 0.5, 0.1], "p": [1, 1.3, 1.8],
                        "q": [1, 0.95, 0.9]},
     "options": {"bundle_count": "ceil", "tail": "power"}}

A file may instead hold a ``structure`` record (``{"name": "chains", ...}``, the joint
calibration of :mod:`ratescale.stats.joint_fit`, read into a
:class:`ratescale.stats.chains_model.ChainsModel`) and then no ``static_rve``,
``rate_functions`` or ``options``.

SI units throughout (m, Pa, 1/s). Other top-level keys (``note``, ``material``,
``calibration``, …) are allowed and kept by :func:`load_document`; unknown keys *inside*
``static_rve``, ``rate_functions`` and ``options`` are rejected, because there they are
almost always typos. Parameters must lie in the ranges of :data:`PARAMETER_RANGES`, where the
model's numbers stay within double precision.

:func:`calibrated_range` reads the sizes and rates a fitted model was calibrated on (the
``fit`` or ``uncertainty`` record), and :func:`extrapolation` says whether, and by how much,
a prediction lies outside them: the one place that decides it, for ``predict`` and
``export-fe``.
"""

from __future__ import annotations

import json
import math
import pathlib
from dataclasses import dataclass
from importlib import resources

from ratescale.errors import InputError, ModelFileError, read_text
from ratescale.stats.weakest_link import RateDependentWeakestLink, RateFunctions, StaticRVE

__all__ = [
    "FORMAT",
    "PARAMETER_RANGES",
    "CalibratedRange",
    "calibrated_range",
    "extrapolation",
    "range_ratio",
    "example_model",
    "example_model_path",
    "load_document",
    "load_model",
    "model_from_dict",
    "model_to_dict",
    "save_model",
]

FORMAT = "ratescale-model/1"
_STATIC_KEYS = ("l0", "m", "p_gr", "mu", "delta")
_RATE_KEYS = ("rate", "l0", "f", "g", "p", "q")
_OPTION_DEFAULTS = {"bundle_count": "ceil", "tail": "power"}
_EXAMPLE = "aln_example_model.json"

#: Allowed [low, high] of the parameters of one static-size RVE at each table rate (SI):
#: RVE size l0s and l0(rate) in m; Weibull modulus m0 and m0·f; Gaussian mean mu0 and mu0·p
#: and std delta0 and delta0·q in Pa. Wider than any material (a picometre to 1000 km, 1 mPa
#: to 10 TPa); beyond them the graft equation and the moments leave double precision
#: (mu = 1e308 has no solvable graft point).
PARAMETER_RANGES = {"l0": (1e-12, 1e6), "m": (1e-4, 1e6), "mu": (1e-3, 1e13),
                    "delta": (1e-3, 1e13)}
_RANGE_WHAT = {"l0": ("RVE size", "m"), "m": ("Weibull modulus", ""),
               "mu": ("Gaussian mean", "Pa"), "delta": ("Gaussian std", "Pa")}
# rate function -> (the static parameter it multiplies, or None for l0 itself)
_RATE_OF = {"l0": None, "f": "m", "p": "mu", "q": "delta"}


def _section(doc: dict, name: str, keys, source: str, required: bool = True) -> dict:
    sec = doc.get(name, None if required else {})
    if sec is None:
        raise ModelFileError(f"{source}: missing section {name!r}; "
                             f"it needs the keys {', '.join(keys)}")
    if not isinstance(sec, dict):
        raise ModelFileError(f"{source}: {name} must be an object with the keys "
                             f"{', '.join(keys)}, not {type(sec).__name__}")
    unknown = sorted(set(sec) - set(keys))
    if unknown:
        raise ModelFileError(f"{source}: unknown key {name}.{unknown[0]}; "
                             f"allowed: {', '.join(keys)}")
    if required:
        missing = [k for k in keys if k not in sec]
        if missing:
            raise ModelFileError(f"{source}: missing key {name}.{missing[0]}")
    return sec


def _short(value) -> str:
    """repr of a value for a one-line message, cut to 60 characters."""
    text = repr(value)
    return text if len(text) <= 60 else text[:57] + "..."


def _as_float(value, name: str, source: str) -> float:
    try:
        return float(value)
    except OverflowError:  # an integer literal beyond the double range (10**400)
        raise ModelFileError(f"{source}: {name}={_short(value)} is beyond the double range; "
                             "model files hold finite SI values") from None


def _check_ranges(static: dict, rates: dict, source: str) -> None:
    """Each parameter of :data:`PARAMETER_RANGES` within its range: the static value, and its
    product with the rate function at every table rate (the RVE of static size there)."""
    def check(value, name, key, rate=None):
        lo, hi = PARAMETER_RANGES[key]
        if math.isfinite(value) and lo <= value <= hi:
            return
        what, unit = _RANGE_WHAT[key]
        where = "" if rate is None else f" at {rate:g}/s"
        unit = f" {unit}" if unit else ""
        raise ModelFileError(f"{source}: {name} is outside the allowed range of the {what}"
                             f"{where}, {lo:g} to {hi:g}{unit}")

    values = {k: _as_float(static[k], f"static_rve.{k}", source) for k in _STATIC_KEYS}
    for key in PARAMETER_RANGES:
        check(values[key], f"static_rve.{key}={values[key]!r}", key)
    table = {k: [_as_float(x, f"rate_functions.{k}[{i}]", source) for i, x in enumerate(v)]
             for k, v in rates.items()}
    for fn, base in _RATE_OF.items():
        for i, (x, rate) in enumerate(zip(table[fn], table["rate"])):
            if base is None:
                check(x, f"rate_functions.{fn}[{i}]={x!r}", fn, rate)
            else:
                product = values[base] * x
                check(product, f"rate_functions.{fn}[{i}]={x!r} (with static_rve.{base}: "
                               f"{base}·{fn} = {product:.4g})", base, rate)


def model_from_dict(doc, source: str = "model") -> RateDependentWeakestLink:
    """Build the model from a parsed ``ratescale-model/1`` document.

    Parameters
    ----------
    doc : dict
        The parsed JSON document.
    source : str
        Name used in error messages (the file name).

    Raises
    ------
    ModelFileError
        Wrong format tag, missing or unknown keys, or a value outside what is allowed.
    """
    if not isinstance(doc, dict):
        raise ModelFileError(f"{source}: a model file holds one JSON object, "
                             f"not {type(doc).__name__}")
    fmt = doc.get("format")
    if fmt != FORMAT:
        raise ModelFileError(f"{source}: format={_short(fmt)} is not supported; expected "
                             f"{FORMAT!r}")
    if "structure" in doc:
        return _structure_model(doc, source)
    static = _section(doc, "static_rve", _STATIC_KEYS, source)
    rates = _section(doc, "rate_functions", _RATE_KEYS, source)
    options = {**_OPTION_DEFAULTS,
               **_section(doc, "options", tuple(_OPTION_DEFAULTS), source, required=False)}
    for key in _STATIC_KEYS:
        v = static[key]
        if isinstance(v, bool) or not isinstance(v, (int, float)):
            raise ModelFileError(f"{source}: static_rve.{key}={_short(v)} must be a number")
    for key in _RATE_KEYS:
        v = rates[key]
        if not isinstance(v, list) or any(isinstance(x, bool) or not isinstance(x, (int, float))
                                          for x in v):
            raise ModelFileError(f"{source}: rate_functions.{key}={_short(v)} must be a list "
                                 "of numbers")
        for i, x in enumerate(v):
            _as_float(x, f"rate_functions.{key}[{i}]", source)
    for key in _STATIC_KEYS:
        _as_float(static[key], f"static_rve.{key}", source)
    try:
        static_rve = StaticRVE(**{k: static[k] for k in _STATIC_KEYS})
    except InputError as err:
        raise ModelFileError(f"{source}: static_rve.{err}") from None
    try:
        rate_functions = RateFunctions(**{k: rates[k] for k in _RATE_KEYS})
        model = RateDependentWeakestLink(static_rve=static_rve, rate_functions=rate_functions,
                                         bundle_count=options["bundle_count"],
                                         tail=options["tail"])
    except InputError as err:
        text = str(err)
        if not text.startswith("rate_functions."):
            text = f"options.{text}" if text.split("=")[0] in _OPTION_DEFAULTS else text
        raise ModelFileError(f"{source}: {text}") from None
    # After the checks of each value (sign, finiteness, order): the ranges of the RVE.
    _check_ranges(static, rates, source)
    return model


def _structure_model(doc: dict, source: str):
    """The model of a file with a ``structure`` record (the joint "chains" calibration,
    :mod:`ratescale.stats.chains_model`); it has no ``static_rve``, ``rate_functions`` or
    ``options`` of the paper's model."""
    from ratescale.stats.chains_model import ChainsModel

    for key in ("static_rve", "rate_functions", "options"):
        if key in doc:
            raise ModelFileError(f"{source}: a model with a structure record has no {key} "
                                 "section (the structure holds the whole model)")
    return ChainsModel.from_record(doc["structure"], source)


def model_to_dict(model: RateDependentWeakestLink, **extra) -> dict:
    """The ``ratescale-model/1`` document of a model: the one function that lays it out.

    ``extra`` adds top-level keys after the model's own sections (those that are None are
    left out): a fitted model's ``fit`` and ``uncertainty`` records
    (:func:`ratescale.stats.fitted_model.fit_records`), or a ``note``.
    """
    for k in ("format", "static_rve", "rate_functions", "options", "structure"):
        if k in extra:
            raise InputError(f"extra key {k!r} would overwrite the model itself")
    if getattr(model, "structure_name", None) is not None:  # the chains model's record
        return {"format": FORMAT, "structure": model.to_record(),
                **{k: v for k, v in extra.items() if v is not None}}
    s, r = model.static_rve, model.rate_functions
    return {
        "format": FORMAT,
        "static_rve": {k: float(getattr(s, k)) for k in _STATIC_KEYS},
        "rate_functions": {k: [float(x) for x in getattr(r, k)] for k in _RATE_KEYS},
        "options": {"bundle_count": model.bundle_count, "tail": model.tail},
        **{k: v for k, v in extra.items() if v is not None},
    }


def load_document(path) -> dict:
    """Parse a model file and validate it; returns the JSON document (with extra keys)."""
    path = pathlib.Path(path)
    text = read_text(path, "model file", ModelFileError)
    try:
        doc = json.loads(text, parse_constant=_reject_constant)
    except json.JSONDecodeError as err:
        raise ModelFileError(f"model file {str(path)!r} is not valid JSON: {err}") from None
    except ValueError as err:
        raise ModelFileError(f"model file {str(path)!r}: {err}") from None
    except RecursionError:
        raise ModelFileError(f"model file {str(path)!r} nests its JSON too deeply to be a model "
                             "file (a model file is an object of objects and lists of numbers)"
                             ) from None
    model_from_dict(doc, source=f"model file {str(path)!r}")
    return doc


def _reject_constant(name: str):
    raise ValueError(f"{name} is not a finite number; model files hold finite SI values")


@dataclass(frozen=True)
class CalibratedRange:
    """Lowest and highest size (m) and strain rate (1/s) of the data a model was fitted on.

    ``record`` names where the file holds them: ``"fit.data"`` (every tested size and rate,
    written by ``ratescale fit``) or ``"uncertainty.data"`` (their ends, with the ML fit).
    """

    sizes: tuple
    rates: tuple
    record: str

    def to_dict(self) -> dict:
        """JSON-ready: ``{"sizes_m": [low, high], "rates_per_s": [low, high], "record"}``."""
        return {"sizes_m": list(self.sizes), "rates_per_s": list(self.rates),
                "record": self.record}


def _ends(node, record: str, key: str, source: str) -> tuple:
    values = node.get(key) if isinstance(node, dict) else None
    ok = (isinstance(values, list) and values
          and all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in values))
    if ok:
        try:
            values = [float(v) for v in values]
        except OverflowError:
            ok = False
    if not ok or not all(math.isfinite(v) and v > 0 for v in values):
        raise ModelFileError(f"{source}: {record}.{key}={_short(values)} must be a list of "
                             "positive numbers (the tested values)")
    return (min(values), max(values))


def calibrated_range(doc: dict, source: str = "model") -> CalibratedRange | None:
    """The sizes and rates the model of ``doc`` was calibrated on, or None where the file has
    no record of them (the bundled example, a hand-written model).

    Read from ``fit.data`` (``sizes_m``, ``rates_per_s``) or else ``uncertainty.data``; a
    record that is there but malformed raises :class:`ModelFileError` naming the key.
    """
    for name in ("fit", "uncertainty"):
        section = doc.get(name) if isinstance(doc, dict) else None
        data = section.get("data") if isinstance(section, dict) else None
        if isinstance(data, dict) and ("sizes_m" in data or "rates_per_s" in data):
            record = f"{name}.data"
            return CalibratedRange(sizes=_ends(data, record, "sizes_m", source),
                                   rates=_ends(data, record, "rates_per_s", source),
                                   record=record)
    return None


def range_ratio(value: float, low: float, high: float) -> float:
    """``value`` over the nearest end of [low, high]: 1.0 inside (to 1e-9 relative), above 1
    beyond ``high``, below 1 short of ``low``. How far a prediction extrapolates."""
    if value > high * (1 + 1e-9):
        return value / high
    if value < low * (1 - 1e-9):
        return value / low
    return 1.0


def _beyond(ratio: float) -> str:
    return (f"{ratio:.3g} times the largest" if ratio > 1
            else f"1/{1 / ratio:.3g} of the smallest")


def _outside_text(values, ratios, what: str, span: str, one: str) -> str | None:
    out = [(v, r) for v, r in zip(values, ratios) if r != 1.0]
    if not out:
        return None
    if len(values) == 1:
        return f"{one} lies outside the calibrated {what} {span} ({_beyond(out[0][1])})"
    ends = [_beyond(r) for r in (min(r for _, r in out), max(r for _, r in out))]
    how = ends[0] if ends[0] == ends[1] else f"{ends[0]} to {ends[1]}"
    verb = "lies" if len(out) == 1 else "lie"
    return (f"{len(out)} of {len(values)} {what} {verb} outside the calibrated {what} {span} "
            f"({how})")


def extrapolation(cal: CalibratedRange | None, sizes=(), rates=(),
                  size_name: str = "D =") -> dict | None:
    """Where predictions at ``sizes`` (m) and ``rates`` (1/s) lie outside the calibrated range.

    None inside it, or where ``cal`` is None (nothing recorded). Otherwise
    ``{"size_ratio": [...], "rate_ratio": [...], "note": "..."}``: per size and per rate its
    :func:`range_ratio` (1 inside; e.g. 12.5 = 12.5 times the largest calibrated size, 0.01 =
    a hundredth of the smallest), and one sentence saying which lie outside and by how much
    (a single size is introduced by ``size_name``: "D = 5000 um").
    """
    if cal is None:
        return None
    sizes = [float(v) for v in sizes]
    rates = [float(v) for v in rates]
    size_ratio = [range_ratio(v, *cal.sizes) for v in sizes]
    rate_ratio = [range_ratio(v, *cal.rates) for v in rates]
    lo, hi = cal.sizes
    parts = [
        _outside_text(sizes, size_ratio, "sizes", f"{lo * 1e6:.4g}-{hi * 1e6:.4g} um",
                      f"{size_name} {sizes[0] * 1e6:.6g} um" if sizes else ""),
        _outside_text(rates, rate_ratio, "rates", f"{cal.rates[0]:g}-{cal.rates[1]:g}/s",
                      f"the rate {rates[0]:g}/s" if rates else ""),
    ]
    parts = [p for p in parts if p]
    if not parts:
        return None
    many = len(sizes) * len(rates) > 1
    note = "; ".join(parts) + (": those predictions extrapolate the model" if many
                               else ": the prediction extrapolates the model")
    return {"size_ratio": size_ratio, "rate_ratio": rate_ratio, "note": note}


def load_model(path) -> RateDependentWeakestLink:
    """Read a ``ratescale-model/1`` JSON file into a :class:`RateDependentWeakestLink`."""
    return model_from_dict(load_document(path), source=f"model file {str(path)!r}")


def save_model(model: RateDependentWeakestLink, path, **extra) -> pathlib.Path:
    """Write ``model`` as ``ratescale-model/1`` JSON (``extra``: more top-level keys, see
    :func:`model_to_dict`): the one writer of model files (``ratescale fit`` included).

    The path is checked first (:func:`ratescale.paths.check_output_file`: not a directory,
    its directory writable or creatable), and the file is written to a temporary name beside
    it and renamed, so a reader never sees half a file and a failed write leaves nothing.
    """
    from ratescale.paths import check_output_file, write_text_atomic

    path = check_output_file(path, "model file")
    doc = model_to_dict(model, **extra)
    for k, v in extra.items():
        if isinstance(v, float) and not math.isfinite(v):
            raise InputError(f"extra key {k}={v!r} is not a finite number")
    try:
        text = json.dumps(doc, indent=2, allow_nan=False) + "\n"
    except ValueError:
        raise InputError("an extra key holds a NaN or an infinity; model files hold finite "
                         "values") from None
    return write_text_atomic(path, text)


def example_model_path() -> pathlib.Path:
    """Path of the bundled, illustrative AlN example model."""
    return pathlib.Path(str(resources.files("ratescale").joinpath("data", _EXAMPLE)))


def example_model() -> RateDependentWeakestLink:
    """The bundled AlN example model (illustrative numbers, not a calibration)."""
    return load_model(example_model_path())
