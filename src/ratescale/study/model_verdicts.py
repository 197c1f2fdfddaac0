"""How the claims on the calibrated model are tested (claims 5–8): Eq. (9) against the cell
means, the fitted RVE size l0, the rate functions of the tail, the std size effect and the
model's std against the simulated one.

Input: the calibration's report (:meth:`ratescale.stats.calibrate.FitResult.report_dict`) and
model document; claim 8 also takes the std of every cell and its bootstrap replicates
(:mod:`ratescale.study.statistics`). Without a calibration a claim is "not measurable yet".
"""

from __future__ import annotations

import math

import numpy as np

from ratescale.study.claims import INFORMATIVE_HALF_WIDTH, STATEMENTS, Claim, verdict_of
from ratescale.study.markdown import format_rate, markdown_table, slope_table
from ratescale.study.statistics import holds, slope_interval, spearman


def claim_eq9(fit_report) -> Claim:
    statement = STATEMENTS[5]
    if not fit_report:
        return Claim(5, statement, "not measurable yet", "no calibration")
    rows, within, total, r2_ok = [], 0, 0, True
    for rr in fit_report["rates"]:
        res = np.array([p["weighted_residual"] for p in rr["points"]])
        means = np.array([p["mean_pa"] for p in rr["points"]])
        se = np.array([p["se_pa"] for p in rr["points"]])
        varies = np.ptp(means) > 2 * np.max(se) if means.size else False
        r2 = rr.get("r_squared")
        if varies and (r2 is None or r2 < 0.9):
            r2_ok = False
        within += int(np.sum(np.abs(res) <= 2))
        total += res.size
        rows.append([format_rate(rr["rate_per_s"]), "–" if r2 is None else f"{r2:.3f}",
                     f"{np.max(np.abs(res)):.2f}" if res.size else "–",
                     f"{int(np.sum(np.abs(res) <= 2))}/{res.size}",
                     "yes" if varies else "no"])
    lines = ["Per rate: R² of Eq. (9) against the cell means, the largest |model − mean| / SE, "
             "the cells within 2 SE, and whether the means vary beyond 2 SE at all:", ""]
    lines += markdown_table(["rate", "R²", "max residual / SE", "within 2 SE", "means vary"], rows)
    share = within / total if total else math.nan
    score = int(r2_ok) + int(share >= 0.9)
    reason = (f"{within}/{total} cells ({share:.0%}) within 2 SE; R² "
              f"{'≥ 0.9' if r2_ok else 'below 0.9 at some rate'} where the means vary")
    return Claim(5, statement, verdict_of(score, 2), reason, tuple(lines),
                 {"within_2se": within, "cells": total})


def _log_interval(value: float, entry: dict | None, scale: float = 1.0, fmt: str = "{:.3g}"
                  ) -> str:
    """"v (lo … hi)" with the 95 % interval v·exp(∓1.96 SE(ln v)) of a fitted parameter;
    "v (held)" for one the fit fixed (not identifiable)."""
    text = fmt.format(value * scale)
    if not entry:
        return text
    if entry.get("status") == "fixed":
        return text + " (held)"
    se = entry.get("relative_se")
    if se is None or not np.isfinite(se):
        return text
    lo, hi = value * np.exp(-1.96 * se), value * np.exp(1.96 * se)
    return f"{text} ({fmt.format(lo * scale)} … {fmt.format(hi * scale)})"


def _fit_entries(fit_report, names_static, names_rate) -> list[dict]:
    """Per fitted rate, {quantity: its parameter entry} (static names at the first rate)."""
    out = []
    for i, rr in enumerate((fit_report or {}).get("rates", [])):
        names = names_static if i == 0 else names_rate
        out.append({key: rr["parameters"].get(name) for key, name in zip(names_rate, names)})
    return out


def _ratio_entry(rate_entry: dict | None, static_entry: dict | None) -> dict | None:
    """The entry of a rate function f = m/m0 (likewise g, q): SE(ln f)² = SE(ln m)² +
    SE(ln m0)², the two fitted at different rates on independent realizations; a held m0
    contributes nothing."""
    if not rate_entry:
        return rate_entry
    se = rate_entry.get("relative_se")
    se0 = (static_entry or {}).get("relative_se")
    se0 = se0 if (se0 is not None and np.isfinite(se0)
                  and (static_entry or {}).get("status") != "fixed") else 0.0
    combined = None if se is None or not np.isfinite(se) else float(np.hypot(se, se0))
    return {**rate_entry, "relative_se": combined}


def claim_l0(fit_report, model, grid) -> Claim:
    statement = STATEMENTS[6]
    if not model:
        return Claim(6, statement, "not measurable yet", "no calibration")
    from ratescale.stats.parameter_space import L_INF

    rates = np.asarray(model["rate_functions"]["rate"], float)
    l0 = np.asarray(model["rate_functions"]["l0"], float)
    l0s = float(model["static_rve"]["l0"])
    entries = _fit_entries(fit_report, ("l0s",), ("l0",))
    entries += [{}] * (rates.size - len(entries))
    rows = [[format_rate(r), ("very large (> all sizes)" if v >= 0.999 * L_INF else
                              _log_interval(v, e.get("l0"), 1e6, "{:.0f}") + " µm")]
            for r, v, e in zip(rates, l0, entries)]
    lines = ["Fitted RVE size per rate (the mean-curve fit; 95 % interval from the fit's "
             "standard error of ln l0, or held where the five sizes cannot determine it):", ""]
    lines += markdown_table(["rate", "l0"], rows)
    low = rates <= 1e4
    if low.sum() < 2 or not np.any(np.isclose(rates, 3e4)) or not np.any(np.isclose(rates, 5e4)):
        return Claim(6, statement, "not measurable yet", "the fit lacks rates ≤ 10⁴/s, 3×10⁴/s "
                     "or 5×10⁴/s", tuple(lines))
    constant = bool(np.all((l0[low] <= 2 * l0s) & (l0[low] >= l0s / 2)))
    k3, k5 = np.flatnonzero(np.isclose(rates, 3e4)), np.flatnonzero(np.isclose(rates, 5e4))
    rise = bool(l0[k5[0]] > l0[k3[0]])
    high = rates >= 1e5
    beyond = bool(high.any() and np.all(l0[high] > grid.sizes.max()))
    score = int(constant) + int(rise) + int(beyond)
    reason = (f"l0 {'within' if constant else 'not within'} a factor 2 of l0s = "
              f"{l0s * 1e6:.0f} µm up to 10⁴/s; {'rises' if rise else 'does not rise'} from "
              f"3×10⁴ to 5×10⁴/s; {'above' if beyond else 'not above'} the largest size at "
              "≥ 10⁵/s")
    return Claim(6, statement, verdict_of(score, 3), reason, tuple(lines),
                 {"l0_m": l0, "rates": rates})


def claim_tail(fit_report, model) -> Claim:
    statement = STATEMENTS[7]
    if not model or not fit_report:
        return Claim(7, statement, "not measurable yet", "no calibration")
    rf = model["rate_functions"]
    rates = np.asarray(rf["rate"], float)
    f, g, q = (np.asarray(rf[k], float) for k in ("f", "g", "q"))
    status = []
    for rr in fit_report["rates"]:
        names = list(rr["parameters"])
        status.append({n: rr["parameters"][n].get("status") for n in names})
    fitted_m = np.array([any(s.get(k) == "fitted" for k in ("m0", "f")) for s in status])
    fitted_p = np.array([any(s.get(k) == "fitted" for k in ("p_gr0", "g")) for s in status])
    entries = _fit_entries(fit_report, ("m0", "p_gr0", "delta0"), ("f", "g", "q"))
    entries += [{}] * (rates.size - len(entries))
    rows = [[format_rate(r)] + [
        _log_interval(v[i], _ratio_entry(entries[i].get(k), entries[0].get(k)) if i else None)
        for v, k in ((f, "f"), (g, "g"), (q, "q"))] for i, r in enumerate(rates)]
    lines = ["Rate functions of the static-RVE statistics (the first rate defines them: 1; "
             "95 % intervals from the fit's standard errors of the rate's parameter and of the "
             "static one, m, P_gr or δ_G, combined; held: not identifiable, fixed):", ""]
    lines += markdown_table(["rate", "f = m/m0", "g = P_gr/P_gr0", "q = δ/δ0"], rows)
    rho_f = spearman(rates[fitted_m], f[fitted_m])
    rho_g = spearman(rates[fitted_p], g[fitted_p])
    above = rates > 7500
    held_above = bool(above.any() and not np.any(fitted_m[above] | fitted_p[above]))
    fitted_q = np.array([s.get("q") == "fitted" for s in status] + [False] * (rates.size
                                                                             - len(status)))
    q_ok = bool(np.all(q[fitted_q] <= 1.0 + 1e-9)) if fitted_q.any() else None
    # A part the fit cannot measure (no fitted rate above the static one) is neither passed nor
    # failed: the verdict is "reproduced" only when all four were measured and hold.
    parts = [None if not np.isfinite(rho_f) else rho_f > 0,
             None if not np.isfinite(rho_g) else rho_g < 0, held_above, q_ok]
    measured = [p for p in parts if p is not None]
    def trend(name: str, value: float) -> str:
        if np.isfinite(value):
            return f"ρ(rate, {name}) = {value:+.2f} over the rates where it is fitted"
        return f"{name} fitted at fewer than two rates (no trend to measure)"

    q_text = ("not fitted at any rate" if q_ok is None else
              "≤ 1 where fitted" if q_ok else "exceeds 1 somewhere")
    reason = (f"{trend('f', rho_f)}; {trend('g', rho_g)}; the tail is "
              f"{'held' if held_above else 'fitted somewhere'} above 7,500/s; q {q_text}")
    if not measured:
        verdict = "not measurable yet"
    elif len(measured) == len(parts):
        verdict = verdict_of(sum(measured), len(parts))
    else:
        verdict = "partly" if any(measured) else "not reproduced"
    return Claim(7, statement, verdict, reason, tuple(lines), {"f": f, "g": g, "q": q})


def claim_std_size_effect(grid, std, std_b, fit_report) -> Claim:
    statement = STATEMENTS[8]
    slope, lo, hi = slope_interval(grid.sizes, std, std_b)
    lines = ["Log–log slope of the std of σ_N against D (95 % stratified bootstrap CI):", ""]
    lines += slope_table(grid, slope, lo, hi, "slope of the std")
    ok = np.isfinite(slope)
    if ok.sum() < 1:
        return Claim(8, statement, "not measurable yet", "no std yet", tuple(lines),
                     {"slope": slope, "ci": (lo, hi)})
    falls = bool(np.all(hi[ok] < 0))
    high = np.flatnonzero(ok & (grid.rates >= 1e5))
    minus_one = bool(high.size) and all(
        holds(-1.0, lo[k], hi[k], INFORMATIVE_HALF_WIDTH["std"]) for k in high)
    checks = [falls, minus_one]
    model_part = ""
    if fit_report:
        # None: a cell without scatter, where the error has no finite value
        errs = np.array([np.nan if p["std_error_over_se"] is None else p["std_error_over_se"]
                         for rr in fit_report["rates"] for p in rr["points"]], dtype=float)
        errs = errs[np.isfinite(errs)]
        if errs.size:
            share = float(np.mean(np.abs(errs) <= 2))
            checks.append(share >= 0.9)
            rms = fit_report.get("std_prediction_rms_relative_error")
            rms = math.nan if rms is None else float(rms)
            model_part = (f"; the model's std within 2 SE of the simulated one in "
                          f"{share:.0%} of {errs.size} cells (RMS relative error {rms:.0%})")
            lines += ["", f"Model against simulation: (predicted − simulated std) / SE of the "
                          f"simulated std, over {errs.size} cells: median |error| "
                          f"{np.median(np.abs(errs)):.2f} SE, {share:.0%} within 2 SE."]
        ml_errs = _ml_std_errors(fit_report)
        if ml_errs.size:
            lines += ["", "The same model calibrated by maximum likelihood over every "
                          "realization (the default of `ratescale fit`), whose std curves are "
                          "fitted rather than predicted, since that fit uses the spread of the "
                          f"realizations: median |error| {np.median(np.abs(ml_errs)):.2f} SE, "
                          f"{np.mean(np.abs(ml_errs) <= 2):.0%} of {ml_errs.size} cells within "
                          "2 SE. The mean curve alone leaves the std parameter δ and its rate "
                          "function q weakly determined (the fit report's q); the spread "
                          "determines them. The verdict follows the paper's method, the "
                          "prediction from the mean fit. The model's curves step where the "
                          "fibres of a bundle, ⌈n_b⌉ with n_b = min(D², l0²) / l0s² (Eqs. 5–6), "
                          "grow by one: the spec's whole-number bundle count."]
    if not np.isfinite(lo[ok]).all():
        lines += ["", "An interval of “–” had fewer than half its bootstrap replicates usable "
                      "(cells too thin for a std)."]
    reason = (f"std slope interval {'' if falls else 'not '}below 0 at every rate"
              f"; {'holds' if minus_one else 'does not hold'} −1 at ≥ 10⁵/s" + model_part)
    values = {"slope": slope, "ci": (lo, hi)}
    if fit_report:
        values["ml_std_error_over_se"] = _ml_std_cells(fit_report)
    return Claim(8, statement, verdict_of(sum(bool(c) for c in checks), len(checks)), reason,
                 tuple(lines), values)


def _ml_std_cells(fit_report: dict) -> list[dict]:
    """Per cell of the fit, (ML std − simulated std) / SE of the simulated std, from the fit
    report's maximum-likelihood agreement (empty when the report has none); NaN where the
    simulated std is 0 (a cell of equal strengths)."""
    ml = fit_report.get("maximum_likelihood") or {}
    cells = []
    for agreement, rate in zip(ml.get("agreement", ()), fit_report["rates"]):
        for predicted, point in zip(agreement["predicted_std_pa"], rate["points"]):
            with np.errstate(divide="ignore", invalid="ignore"):
                error = np.float64(predicted - point["std_pa"]) / np.float64(point["std_se_pa"])
            cells.append({"rate_per_s": rate["rate_per_s"], "size_m": point["size_m"],
                          "error_over_se": float(error) if np.isfinite(error) else math.nan})
    return cells


def _ml_std_errors(fit_report: dict) -> np.ndarray:
    """The finite errors of :func:`_ml_std_cells`."""
    errors = np.array([c["error_over_se"] for c in _ml_std_cells(fit_report)], dtype=float)
    return errors[np.isfinite(errors)]
