"""The report of a fit: the ``fit`` record of the model file (JSON) and its Markdown text.

:func:`report_dict` gives, per rate, every parameter with its value, relative standard
error, status and reason, the agreement of the mean curve and of the *predicted* std curve
with the data, and the maximum-likelihood section (:func:`ml_dict`);
:func:`markdown_from_report` turns that record (or a model file's ``fit``) into Markdown
tables. Values that are not finite (a cell whose strengths do not scatter has no relative std
error) are written as null, "n/a" in the text: model files hold finite values.
"""

from __future__ import annotations

import numpy as np

from ratescale.stats.parameter_space import (
    L_INF,
    RATE_NAMES,
    SLOTS,
    STATIC_NAMES,
    model_values,
    parameter_key,
)


def _finite(x: float):
    return float(x) if np.isfinite(x) else None


def report_dict(result) -> dict:
    """Parameters, their uncertainty and status, residuals, R^2, std agreement (JSON-able) of
    a :class:`~ratescale.stats.fit_result.FitResult`: its ``fit`` record."""
    per_rate = []
    for i, rf in enumerate(result.rate_fits):
        names = STATIC_NAMES if i == 0 else RATE_NAMES
        values = model_values(rf.params, result.static, i == 0)
        per_rate.append({
            "rate_per_s": rf.rate,
            "parameters": {
                n: {"value": values[n],
                    "relative_se": _finite(rf.log_se.get(slot, float("nan"))),
                    "status": "fixed" if slot in rf.fixed else "fitted",
                    **({"reason": rf.fixed[slot]} if slot in rf.fixed else {})}
                for n, slot in zip(names, SLOTS)},
            "points": [{"size_m": float(d), "count": int(c), "mean_pa": float(m),
                        "se_pa": float(e), "model_mean_pa": float(mm),
                        "weighted_residual": float((mm - m) / e),
                        "std_pa": float(sd), "predicted_std_pa": float(ms),
                        "std_relative_error": _finite((ms - sd) / sd),
                        # normal-theory sampling error of a sample std, sd/sqrt(2(n-1))
                        "std_se_pa": float(sd / np.sqrt(2.0 * (c - 1))),
                        "std_error_over_se": _finite((ms - sd) / (sd / np.sqrt(2.0 * (c - 1))))}
                       for d, c, m, e, mm, sd, ms in zip(rf.sizes, rf.count, rf.mean, rf.se,
                                                         rf.model_mean, rf.std,
                                                         rf.model_std)],
            "chi2": rf.chi2, "dof": rf.dof, "r_squared": _finite(rf.r_squared),
            "mean_rms_relative_error": float(np.sqrt(np.mean(
                ((rf.model_mean - rf.mean) / rf.mean) ** 2))),
            "std_rms_relative_error": _finite(np.sqrt(np.mean(rf.std_relative_error ** 2))),
            "std_within_2se_fraction": float(np.mean(
                np.abs(rf.model_std - rf.std) <= 2.0 * rf.std / np.sqrt(2.0 * (rf.count - 1)))),
        })
    all_std = np.concatenate([rf.std_relative_error for rf in result.rate_fits])
    all_std = all_std[np.isfinite(all_std)]  # a cell without scatter has no relative error
    out = {"method": "weighted least squares of the mean size-effect curve (Eq. 9) per "
                     "rate, weights 1/SE; std curves (Eq. 10) predicted",
           "identifiability_threshold": result.options.identifiability_threshold,
           "bundle_count": result.options.bundle_count,
           "rates": per_rate,
           "std_prediction_rms_relative_error": (_finite(np.sqrt(np.mean(all_std ** 2)))
                                                 if all_std.size else None),
           "data": result.data,
           "identifiability": list(result.identifiability),
           "notes": list(result.notes)}
    if result.ml is not None:
        out["maximum_likelihood"] = ml_dict(result.ml)
        # The ML parameters' predictions of the same simulated means and stds.
        agree = []
        for i, rf in enumerate(result.rate_fits):
            m, sd = result.ml_moments(i, rf.sizes)
            agree.append({"rate_per_s": rf.rate,
                          "model_mean_pa": [float(v) for v in m],
                          "predicted_std_pa": [float(v) for v in sd],
                          "mean_rms_relative_error": float(np.sqrt(np.mean(
                              ((m - rf.mean) / rf.mean) ** 2))),
                          "std_rms_relative_error": _finite(np.sqrt(np.mean(
                              ((sd - rf.std) / rf.std) ** 2)))})
        out["maximum_likelihood"]["agreement"] = agree
    return out


def _parameter_entry(ml, i: int, k: int, value) -> dict:
    """One parameter (slot k at rate i) of the ``maximum_likelihood`` section."""
    key = parameter_key(i, k, ml.rates)
    entry = {"value": value, "status": "fitted" if ml.free[i][k] else "fixed"}
    if ml.fixed and SLOTS[k] in ml.fixed[i]:
        entry["reason"] = ml.fixed[i][SLOTS[k]]
    entry["interval"] = ml.interval.get(key)
    if key in ml.varied:
        entry["plausible_range"] = ml.varied[key]
    entry["relative_se_observed_information"] = (_finite(ml.log_se[i][SLOTS[k]])
                                                 if ml.log_se else None)
    entry["log_sd"] = ml.log_sd.get(key)
    return entry


def ml_dict(ml) -> dict:
    """The ``maximum_likelihood`` section of the fit record, from an
    :class:`~ratescale.stats.fit_result.MLFit`."""
    static = ml.params[0]
    rows = []
    for i, (rate, p) in enumerate(zip(ml.rates, ml.params)):
        vals = model_values(p, static, i == 0)
        names = STATIC_NAMES if i == 0 else RATE_NAMES
        rows.append({"rate_per_s": float(rate), "parameters": {
            n: _parameter_entry(ml, i, k, vals[n]) for k, n in enumerate(names)}})
    return {"method": "maximum likelihood over all realizations, rate by rate; censored "
                      "specimens by their survival probability",
            "log_likelihood": ml.log_likelihood, "bootstrap": ml.bootstrap,
            "uncertainty_method": ml.method,
            "confidence": ml.confidence, "bootstrap_failures": ml.failures,
            "draws_rejected": ml.rejected, "rates": rows}


def _num(v, spec: str) -> str:
    """``v`` formatted by ``spec``; "n/a" where the record holds null (not finite)."""
    return "n/a" if v is None else format(v, spec)


def _fmt(name: str, v: float) -> str:
    if name in ("l0s", "l0"):
        return "very large" if v >= 0.999 * L_INF else f"{v * 1e6:.4g} um"
    if name in ("mu0", "delta0"):
        return f"{v / 1e6:.4g} MPa"
    return f"{v:.4g}"


def markdown_from_report(report: dict) -> str:
    """The Markdown fit report from :func:`report_dict` (or a model file's ``fit``)."""
    lines = ["# Calibration report", "",
             "Mean size-effect curves fitted per strain rate (weighted least squares, weights "
             "1/SE); standard-deviation curves predicted.", ""]
    lines += _parameter_lines(report["rates"])
    lines += _agreement_lines(report)
    if "maximum_likelihood" in report:
        lines += _ml_lines(report["maximum_likelihood"])
    if report.get("data"):
        lines += _data_lines(report["data"])
    if report.get("identifiability"):
        lines += ["", "## What the data do not determine", ""]
        lines += [f"- {n}" for n in report["identifiability"]]
    if report.get("notes"):
        lines += ["", "## Notes", ""] + [f"- {n}" for n in report["notes"]]
    return "\n".join(lines) + "\n"


def _parameter_lines(rates: list) -> list[str]:
    lines = ["## Parameters", "",
             "| rate (1/s) | parameter | value | rel. SE | status |", "|---|---|---|---|---|"]
    for row in rates:
        for n, p in row["parameters"].items():
            se = "" if p["relative_se"] is None else f"{p['relative_se']:.2g}"
            status = p["status"] + (f": {p['reason']}" if "reason" in p else "")
            lines.append(f"| {row['rate_per_s']:g} | {n} | {_fmt(n, p['value'])} | {se} | "
                         f"{status} |")
    return lines


def _agreement_lines(report: dict) -> list[str]:
    lines = ["", "## Agreement", "",
             "| rate (1/s) | D (um) | n | mean (MPa) | model (MPa) | resid/SE | std (MPa) | "
             "predicted std (MPa) | std rel. err | err/SE(std) |",
             "|---|---|---|---|---|---|---|---|---|---|"]
    for row in report["rates"]:
        for pt in row["points"]:
            lines.append(f"| {row['rate_per_s']:g} | {pt['size_m'] * 1e6:.4g} | {pt['count']} | "
                         f"{pt['mean_pa'] / 1e6:.4g} | {pt['model_mean_pa'] / 1e6:.4g} | "
                         f"{pt['weighted_residual']:+.2f} | {pt['std_pa'] / 1e6:.3g} | "
                         f"{pt['predicted_std_pa'] / 1e6:.3g} | "
                         f"{_num(pt['std_relative_error'], '+.1%')} | "
                         f"{_num(pt['std_error_over_se'], '+.1f')} |")
    lines += ["", "| rate (1/s) | chi2 | dof | R^2 (mean) | RMS rel. err. mean | "
              "RMS rel. err. std (predicted) | std within 2 SE |", "|---|---|---|---|---|---|---|"]
    for row in report["rates"]:
        r2 = "n/a" if row["r_squared"] is None else f"{row['r_squared']:.4f}"
        lines.append(f"| {row['rate_per_s']:g} | {row['chi2']:.3g} | {row['dof']} | {r2} | "
                     f"{row['mean_rms_relative_error']:.2%} | "
                     f"{_num(row['std_rms_relative_error'], '.1%')} | "
                     f"{row['std_within_2se_fraction']:.0%} |")
    lines.append("")
    lines.append(f"Overall RMS relative error of the predicted std: "
                 f"{_num(report['std_prediction_rms_relative_error'], '.1%')}. SE(std) is the "
                 "normal-theory sampling error of a sample std, std/sqrt(2(n-1)).")
    return lines


def _ml_lines(ml: dict) -> list[str]:
    lines = ["", "## Maximum likelihood (all realizations)", "",
             f"log-likelihood {ml['log_likelihood']:.6g}; {ml['bootstrap']} bootstrap "
             f"resamples, {ml['confidence']:.0%} percentile intervals.", "",
             "| rate (1/s) | parameter | value | interval | bootstrap rel. SD | status |",
             "|---|---|---|---|---|---|"]
    for row in ml["rates"]:
        for n, p in row["parameters"].items():
            iv = p["interval"]
            ivs = "" if not iv or iv[0] is None else f"[{_fmt(n, iv[0])}, {_fmt(n, iv[1])}]"
            sd = p.get("log_sd")
            sds = "" if sd is None or p["status"] == "fixed" else f"{sd:.2g}"
            status = p["status"] + (f": {p['reason']}" if "reason" in p else "")
            lines.append(f"| {row['rate_per_s']:g} | {n} | {_fmt(n, p['value'])} | {ivs} | "
                         f"{sds} | {status} |")
    if "agreement" in ml:
        lines += ["", "| rate (1/s) | RMS rel. err. mean (ML) | RMS rel. err. std (ML) |",
                  "|---|---|---|"]
        for row in ml["agreement"]:
            lines.append(f"| {row['rate_per_s']:g} | {row['mean_rms_relative_error']:.2%} | "
                         f"{_num(row['std_rms_relative_error'], '.1%')} |")
    return lines


def _data_lines(data: dict) -> list[str]:
    series = data.get("series")
    return ["", "## Data", "",
            f"{data['specimens']} specimens ({data['censored']} did not break) at "
            f"{len(data['rates_per_s'])} rate(s) "
            f"{', '.join(f'{r:g}' for r in data['rates_per_s'])} /s and "
            f"{len(data['sizes_m'])} size(s) "
            f"{', '.join(f'{d * 1e6:.4g}' for d in data['sizes_m'])} um"
            + (f"; series {', '.join(f'{k} ({v})' for k, v in series.items())}"
               if series else "") + "."]
