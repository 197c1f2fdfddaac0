"""The joint "chains" calibration as a model ``predict`` can use, and its model-file record.

A ``ratescale-model/1`` file may hold, instead of ``static_rve`` and ``rate_functions``, the
record ``"structure": {"name": "chains", ...}`` (``docs/model-format.md``): the parameter
vector of :class:`ratescale.stats.joint_model.JointModel` by name, the log10 of its reference
(lowest) rate and the settings of its :class:`~ratescale.stats.joint_model.Structure`.
:class:`ChainsModel` gives what ``ratescale predict`` calls on a model: ``strength(size=,
rate=)`` (``mean()``, ``std()``, ``ppf(p)``), ``mean_std`` and ``quantile`` on grids. What the
chains structure has no counterpart for (the RVE parameters of the paper's model, the static
RVE ``export-fe`` tabulates) is None or a one-line :class:`~ratescale.errors.InputError`.

SI units (m, Pa, 1/s). No I/O.
"""

from __future__ import annotations

import math

import numpy as np

from ratescale.errors import InputError, ModelFileError
from ratescale.stats.joint_model import JointModel, Structure

__all__ = ["STRUCTURE_NAME", "ChainsModel", "ChainsStrength"]

STRUCTURE_NAME = "chains"
#: The Structure settings a record carries, and their JSON types.
_SETTINGS = {"tail": str, "prior_m0": float, "prior_p_gr0": float, "kappa": (float, None),
             "correlation_length": float, "field_cov": float, "hinge_width": float,
             "bundle_count": str, "transition": (float, None), "chain_field": bool,
             "max_ld_slope": float, "core_functions": list, "field_average": str}
#: Settings a record written before they existed may lack, and what their absence means (not
#: the Structure default where that changed): the field part over the whole specimen.
_ABSENT = {"field_average": "specimen"}
_RECORD_KEYS = ("name", "x_ref", "parameters", "settings")
_NO_RVE = ("the chains structure has no RVE of the paper's model (n, n_b, m, P_gr, mu_G, "
           "delta_G)")


class ChainsStrength:
    """The strength distribution of one specimen (size, rate) of a :class:`ChainsModel`.

    ``mean()``, ``std()``, ``ppf(p)``, ``isf(q)``, ``cdf(s)``, ``sf(s)`` as the paper model's;
    the RVE attributes (``n``, ``n_b``, ``n_f``, ``l0``, ``m``, ``p_gr``, ``log_p_gr``,
    ``mu``, ``delta``) are None: the chains structure has none. Its own structure:
    ``chain_length`` (l_d at the rate), ``chain_side`` (D_c), ``chains`` (n_p = A/D_c^2, at
    least 1), ``links`` (static RVEs per chain, D_c^2/l0s^2) and ``fibre`` (the static RVE's
    grafted parameters at the rate, :class:`ratescale.stats.likelihood.RateParameters`)."""

    n = n_b = n_f = l0 = m = p_gr = log_p_gr = mu = delta = None

    def __init__(self, model: JointModel, size: float, rate: float):
        self.size, self.rate = float(size), float(rate)
        self._cell = model.cell(np.array([self.size]), self.rate)
        mean, std = self._cell.moments()
        self._mean, self._std = float(mean[0]), float(std[0])
        self.fibre = model.fibre(self.rate)
        self.chain_length = float(self.fibre.l0)
        sp = self._cell.chain
        self.links = float(np.asarray(sp.n).reshape(-1)[0])
        self.chain_side = math.sqrt(self.links) * model.l0s
        self.chains = max((self.size / self.chain_side) ** 2, 1.0)

    def mean(self) -> float:
        return self._mean

    def std(self) -> float:
        return self._std

    def _from_log_sf(self, log_sf):
        log_sf = np.asarray(log_sf, float)
        out = self._cell.quantiles_from_log_sf(0, log_sf.ravel()).reshape(log_sf.shape)
        return float(out) if out.ndim == 0 else out

    def ppf(self, p):
        """The strength at failure probability ``p``."""
        return self._from_log_sf(np.log1p(-np.asarray(p, float)))

    def isf(self, q):
        """The strength at survival probability ``q`` (accurate in the upper tail)."""
        return self._from_log_sf(np.log(np.asarray(q, float)))

    def sf(self, s):
        s = np.asarray(s, float)
        out = np.exp(self._cell.log_sf(0, s.ravel())).reshape(s.shape)
        return float(out) if out.ndim == 0 else out

    def cdf(self, s):
        """P_f(s) = -expm1(log sf): accurate in the lower tail."""
        s = np.asarray(s, float)
        out = -np.expm1(self._cell.log_sf(0, s.ravel())).reshape(s.shape)
        return float(out) if out.ndim == 0 else out


class ChainsModel:
    """A calibrated "chains" :class:`JointModel` behind the interface ``predict`` uses."""

    structure_name = STRUCTURE_NAME
    has_rve = False

    def __init__(self, joint: JointModel):
        if joint.structure.variant != STRUCTURE_NAME:
            raise InputError(f"structure {joint.structure.variant!r}: a ChainsModel holds the "
                             f"{STRUCTURE_NAME!r} structure")
        self.joint = joint

    @property
    def bundle_count(self) -> str:
        return self.joint.structure.bundle_count

    @property
    def tail(self) -> str:
        return self.joint.structure.tail

    def strength(self, size: float, rate: float) -> ChainsStrength:
        size, rate = float(size), float(rate)
        if not (math.isfinite(size) and size > 0 and math.isfinite(rate) and rate > 0):
            raise InputError(f"size {size!r} m and rate {rate!r}/s must be positive numbers")
        return ChainsStrength(self.joint, size, rate)

    def _grid(self, sizes, rates, fn):
        d, r = np.broadcast_arrays(np.asarray(sizes, float), np.asarray(rates, float))
        out = np.empty(d.shape)
        flat_d, flat_r, flat = d.ravel(), r.ravel(), out.reshape(-1)
        for k in range(flat.size):
            flat[k] = fn(self.strength(flat_d[k], flat_r[k]))
        return out

    def mean_std(self, sizes, rates):
        """Mean and std (Pa) on the broadcast grid of ``sizes`` (m) and ``rates`` (1/s)."""
        d, r = np.broadcast_arrays(np.asarray(sizes, float), np.asarray(rates, float))
        means, stds = np.empty(d.shape), np.empty(d.shape)
        for rate in np.unique(r):
            at = r == rate
            m, s = self.joint.moments(d[at], float(rate))
            means[at], stds[at] = m, s
        return means, stds

    def mean(self, size: float, rate: float) -> float:
        """The mean strength (Pa) of one specimen."""
        return self.strength(size, rate).mean()

    def quantile(self, sizes, rates, p: float):
        """The strength (Pa) at failure probability ``p`` on the broadcast grid."""
        return self._grid(sizes, rates, lambda s: s.ppf(p))

    def rve_parameters(self, size, rate):
        raise InputError(f"{_NO_RVE}: at D = {float(np.max(size)):g} m, "
                         f"{float(np.max(rate)):g}/s")

    @property
    def static_rve(self):
        raise InputError(f"{_NO_RVE}: the chains structure's static RVE is the link of its "
                         f"chains, l0s = {self.l0s * 1e6:.4g} um")

    @property
    def l0s(self) -> float:
        """The static RVE size (the link of the chains), m."""
        return self.joint.l0s

    # ------------------------------------------------------------------ the file record
    def to_record(self) -> dict:
        s = self.joint.structure
        settings = {k: getattr(s, k) for k in _SETTINGS}
        settings["core_functions"] = list(s.core_functions)
        for k in ("prior_m0", "prior_p_gr0", "correlation_length", "field_cov", "hinge_width",
                  "max_ld_slope", "kappa", "transition"):
            if settings[k] is not None:
                settings[k] = float(settings[k])
        return {"name": STRUCTURE_NAME, "x_ref": float(self.joint.x_ref),
                "parameters": {n: float(v) for n, v in zip(s.names, self.joint.x)},
                "settings": settings}

    @classmethod
    def from_record(cls, record, source: str = "model") -> "ChainsModel":
        """The model of a ``structure`` record; ModelFileError (one line) naming the key."""
        where = f"{source}: structure"
        if not isinstance(record, dict):
            raise ModelFileError(f"{where} must be an object, not {type(record).__name__}")
        _only(record, _RECORD_KEYS, "structure", source)
        if record.get("name") != STRUCTURE_NAME:
            raise ModelFileError(f"{where}.name={record.get('name')!r} is not supported; "
                                 f"allowed: {STRUCTURE_NAME!r}")
        for key in _RECORD_KEYS[1:]:
            if key not in record:
                raise ModelFileError(f"{where}: missing key structure.{key}")
        x_ref = _number(record["x_ref"], "structure.x_ref", source)
        settings = record["settings"]
        if not isinstance(settings, dict):
            raise ModelFileError(f"{where}.settings must be an object")
        _only(settings, _SETTINGS, "structure.settings", source)
        kw = {k: v for k, v in _ABSENT.items() if k not in settings}
        for key, value in settings.items():
            kind = _SETTINGS[key]
            name = f"structure.settings.{key}"
            if isinstance(kind, tuple) and value is None:
                kw[key] = None
            elif kind is str or kind is bool:
                if not isinstance(value, kind):
                    raise ModelFileError(f"{source}: {name}={value!r} must be a "
                                         f"{'text' if kind is str else 'true or false'}")
                kw[key] = value
            elif kind is list:
                if not isinstance(value, list) or not all(isinstance(v, str) for v in value):
                    raise ModelFileError(f"{source}: {name}={value!r} must be a list of names")
                kw[key] = tuple(value)
            else:
                kw[key] = _number(value, name, source)
        try:
            structure = Structure(STRUCTURE_NAME, **kw)
        except (ValueError, TypeError) as err:
            raise ModelFileError(f"{source}: structure.settings: {err}") from None
        params = record["parameters"]
        if not isinstance(params, dict):
            raise ModelFileError(f"{where}.parameters must be an object of numbers")
        names = structure.names
        for n in names:
            if n not in params:
                raise ModelFileError(f"{source}: missing key structure.parameters.{n} (the "
                                     f"settings need {', '.join(names)})")
        _only(params, names, "structure.parameters", source)
        x = [_number(params[n], f"structure.parameters.{n}", source) for n in names]
        model = cls(JointModel(structure, np.array(x), x_ref))
        # a parameter vector that gives no finite moments is not a model
        with np.errstate(all="ignore"):
            m, s = model.joint.moments(np.array([10.0 ** max(math.log10(model.joint.l0s), -9)]),
                                       10.0 ** x_ref)
        if not (np.all(np.isfinite(m)) and np.all(np.isfinite(s)) and np.all(m > 0)):
            raise ModelFileError(f"{source}: structure.parameters give no finite strength at "
                                 f"the reference rate {10.0 ** x_ref:g}/s")
        return model


def _only(table: dict, allowed, prefix: str, source: str) -> None:
    """ModelFileError naming the first key of ``table`` that is not ``allowed``."""
    unknown = sorted(set(table) - set(allowed))
    if unknown:
        raise ModelFileError(f"{source}: unknown key {prefix}.{unknown[0]}; allowed: "
                             f"{', '.join(allowed)}")


def _number(value, name: str, source: str) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise ModelFileError(f"{source}: {name}={value!r} must be a number")
    try:
        out = float(value)
    except OverflowError:
        raise ModelFileError(f"{source}: {name} is beyond the double range") from None
    if not math.isfinite(out):
        raise ModelFileError(f"{source}: {name}={value!r} must be a finite number")
    return out


def fit_record(fit, model_form=None, **provenance) -> dict:
    """The ``fit`` record of a model file written from a joint "chains" fit
    (:class:`ratescale.stats.joint_fit.JointFit`): the calibrated sizes and rates
    (``data.sizes_m``, ``data.rates_per_s``, read by ``calibrated_range``), the fit's summary,
    the parameters' standard errors and, where measured, the model-form error's
    leave-the-largest-size-out log errors (``model_form``); ``provenance`` (``table=``,
    ``store=``) added."""
    data = fit.data
    summary = fit.summary()
    rec = {"calibration": "joint", "structure": STRUCTURE_NAME,
           "data": {"sizes_m": [float(v) for v in data.all_sizes],
                    "rates_per_s": [float(v) for v in data.rates],
                    "specimens": int(sum(int(np.sum(c)) for c in data.count)),
                    "censored": int(sum(int(c.size) for cc in data.censored for c in cc))},
           "objective": summary["objective"], "objective_value": float(summary["value"]),
           "points": int(summary["points"]), "kappa": float(summary["kappa"]),
           "l0s_m": float(summary["l0s_m"]),
           "parameters": {n: {"value": v, "se": (s if math.isfinite(s) else None)}
                          for n, (v, s) in fit.parameters().items()},
           "chain_length_m": {f"{float(r):g}": float(v) for r, v in
                              zip(data.rates, fit.model.rate_functions(data.rates)["length"])},
           "model_form": None}
    if model_form is not None:
        rec["model_form"] = {
            "left_out_size_m": float(model_form.left_out_size),
            "rates_per_s": [float(v) for v in model_form.rates],
            "mean_error_percent": [100.0 * math.expm1(float(v))
                                   for v in model_form.mean_log_error],
            "std_ratio": [math.exp(float(v)) for v in model_form.std_log_error]}
    rec.update({k: v for k, v in provenance.items() if v is not None})
    return rec


def record_markdown(rec: dict, out_path=None) -> str:
    """A short report of a joint "chains" fit (its ``fit`` record) for ``ratescale fit``."""
    lines = [f"# Joint calibration, structure {STRUCTURE_NAME}", "",
             f"{rec['data']['specimens']} specimens, sizes "
             f"{', '.join(f'{d * 1e6:g}' for d in rec['data']['sizes_m'])} um, rates "
             f"{', '.join(f'{r:g}' for r in rec['data']['rates_per_s'])} /s; objective "
             f"{rec['objective']} = {rec['objective_value']:.6g} over {rec['points']} points",
             "", "| parameter | value | standard error |", "|---|---|---|"]
    for n, p in rec["parameters"].items():
        se = "–" if p["se"] is None else f"{p['se']:.4g}"
        lines.append(f"| {n} | {p['value']:.6g} | {se} |")
    lines += ["", f"l0s = {rec['l0s_m'] * 1e6:.4g} um, kappa = {rec['kappa']:.4g}; chain "
                  "length l_d " + ", ".join(f"{v * 1e6:.4g} um at {r}/s"
                                            for r, v in rec.get("chain_length_m", {}).items())]
    mf = rec.get("model_form")
    if mf:
        lines += ["", f"## Model-form error (refit without {mf['left_out_size_m'] * 1e6:g} um, "
                      "predicted there)", "", "| rate (1/s) | mean error % | std ratio |",
                  "|---|---|---|"]
        lines += [f"| {r:g} | {e:+.2f} | {q:.2f} |"
                  for r, e, q in zip(mf["rates_per_s"], mf["mean_error_percent"],
                                     mf["std_ratio"])]
        lines += ["", "The prediction intervals (`ratescale predict`) add this error, pooled "
                      "over neighbouring rates, beyond the largest calibrated size."]
    else:
        lines += ["", "No model-form error measured (it needs three calibrated sizes): the "
                      "prediction intervals hold the parameter uncertainty only."]
    if out_path is not None:
        lines += ["", f"model file {out_path}"]
    return "\n".join(lines) + "\n"


def fit_markdown(fit, out_path, model_form=None) -> str:
    """:func:`record_markdown` of a :class:`~ratescale.stats.joint_fit.JointFit`."""
    return record_markdown(fit_record(fit, model_form), out_path)
