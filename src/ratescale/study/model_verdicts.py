"""How the claims on the calibrated model are tested (claims 5–8): Eq. (9) against the cell
means, the fitted RVE size l0, the rate functions of the tail, the std size effect and the
model's std against the simulated one.

Input: the calibration's report (:meth:`ratescale.stats.calibrate.FitResult.report_dict`) and
model document; claim 8 also takes the std of every cell and its bootstrap replicates
(:mod:`ratescale.study.statistics`). Without a calibration a claim is "not measurable yet".
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ratescale.study.claims import (FIELD_CORRELATION_LENGTH, FIELD_COV, INFORMATIVE_HALF_WIDTH,
                                    STATEMENTS, WELL_ABOVE_FIELD, Claim, verdict_of)
from ratescale.study.markdown import ci_text, format_rate, format_size, markdown_table
from ratescale.study.statistics import holds, loglog_slope, slope_interval, spearman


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


# --------------------------------------------------------------------------------------------
# Claim 6: values against intervals
# --------------------------------------------------------------------------------------------
#: Two-sided 95 % normal quantile of the intervals built from standard errors.
_Z95 = 1.959963984540054


def two_sided_outcome(lo: float, hi: float, band: tuple, max_span: float | None = None) -> str:
    """A value claimed to lie in ``band`` = (a, b), against its interval (lo, hi): "fails" when
    the interval lies outside the band, "holds" when it overlaps it and (``max_span``) spans
    at most that factor (hi/lo), else "undecided"; "not testable" without a finite interval."""
    if not (np.isfinite(lo) and np.isfinite(hi)):
        return "not testable"
    if hi < band[0] or lo > band[1]:
        return "fails"
    if max_span is not None and hi / lo > max_span:
        return "undecided"
    return "holds"


def one_sided_outcome(lo: float, hi: float, threshold: float) -> str:
    """A value claimed to exceed ``threshold``, against its interval: "holds" when the interval
    lies above it, "fails" when below, "undecided" when it straddles it; "not testable"
    without a finite interval."""
    if not (np.isfinite(lo) and np.isfinite(hi)):
        return "not testable"
    return "holds" if lo > threshold else ("fails" if hi < threshold else "undecided")


def combine_outcomes(outcomes) -> str:
    """One part over several rates: "fails" if any fails, "holds" if every testable one holds
    (at least one testable), "undecided" if some are undecided and none fails, else "not
    testable"."""
    outcomes = list(outcomes)
    if "fails" in outcomes:
        return "fails"
    testable = [o for o in outcomes if o != "not testable"]
    if not testable:
        return "not testable"
    return "holds" if all(o == "holds" for o in testable) else "undecided"


def verdict_of_parts(parts) -> str:
    """The verdict of a claim whose parts are outcomes: reproduced when all hold, partly when
    some hold, not reproduced when every decided part fails, not testable when none is
    decided (not testable or undecided: neither counts)."""
    parts = list(parts)
    decided = [p for p in parts if p in ("holds", "fails")]
    if not decided:
        return "not testable"
    if all(p == "holds" for p in parts):
        return "reproduced"
    return "partly" if "holds" in decided else "not reproduced"


@dataclass(frozen=True)
class RveSizes:
    """The RVE size per rate of a calibration, with what claim 6 needs to test it.

    ``l0[0]`` is l0s (the static rate); ``cov`` the covariance of ln l0 over the rates (the
    per-rate fit: diagonal, its rates fitted on independent realizations; the joint fit: the
    delta method from its parameter covariance); ``why[i]`` is "" where l0 is identified, else
    why not ("held", "set very large"). ``l0s_interval`` (m) is the interval the document
    quotes for l0s (the joint fit: its profile interval)."""

    rates: np.ndarray
    l0: np.ndarray
    why: tuple
    cov: np.ndarray
    l0s_interval: tuple
    source: str

    def identified(self, i: int) -> bool:
        return not self.why[i] and np.isfinite(self.cov[i, i])

    def ratio_interval(self, i: int, j: int) -> tuple[float, float, float]:
        """l0_i / l0_j and its 95 % interval (NaN where either is not identified)."""
        r = float(self.l0[i] / self.l0[j])
        if not (self.identified(i) and self.identified(j)):
            return r, math.nan, math.nan
        var = self.cov[i, i] + self.cov[j, j] - 2.0 * self.cov[i, j]
        half = _Z95 * math.sqrt(max(float(var), 0.0))
        return r, r * math.exp(-half), r * math.exp(half)

    def interval(self, i: int) -> tuple[float, float]:
        if not self.identified(i):
            return math.nan, math.nan
        half = _Z95 * math.sqrt(max(float(self.cov[i, i]), 0.0))
        return float(self.l0[i] * math.exp(-half)), float(self.l0[i] * math.exp(half))


def rve_sizes_per_rate(fit_report, model) -> RveSizes:
    """:class:`RveSizes` of the paper's per-rate fit (its report and model document): the SE of
    ln l0 per rate from the report, held or very large l0 not identified."""
    from ratescale.stats.parameter_space import L_INF

    rates = np.asarray(model["rate_functions"]["rate"], float)
    l0 = np.asarray(model["rate_functions"]["l0"], float).copy()
    l0[0] = float(model["static_rve"]["l0"])
    entries = _fit_entries(fit_report, ("l0s",), ("l0",))
    entries += [{}] * (rates.size - len(entries))
    var, why = np.full(rates.size, np.nan), []
    for i, (v, e) in enumerate(zip(l0, entries)):
        entry = e.get("l0") or {}
        se = entry.get("relative_se")
        if v >= 0.999 * L_INF:
            why.append("set very large: unbounded above, no interval")
        elif entry.get("status") == "fixed":
            why.append("held at the previous rate's value")
        elif se is None or not np.isfinite(se):
            why.append("no standard error")
        else:
            why.append("")
            var[i] = float(se) ** 2
    cov = np.diag(var)
    lo, hi = (l0[0] * math.exp(-_Z95 * math.sqrt(var[0])),
              l0[0] * math.exp(_Z95 * math.sqrt(var[0]))) if np.isfinite(var[0]) else (
        math.nan, math.nan)
    return RveSizes(rates=rates, l0=l0, why=tuple(why), cov=cov, l0s_interval=(lo, hi),
                    source="the per-rate fit's standard errors of ln l0 (rates fitted on "
                           "independent realizations: errors combined in quadrature)")


def _um(v: float) -> str:
    return f"{v * 1e6:.0f}"


def _ratio_text(r, lo, hi) -> str:
    return f"{r:.2f} ({lo:.2f} … {hi:.2f})" if np.isfinite(lo) else f"{r:.2f} (no interval)"


def claim_l0_sizes(rve: RveSizes, grid, label: str = "") -> Claim:
    """Claim 6 on the RVE sizes of any calibration (:class:`RveSizes`), by the rule of
    :data:`~ratescale.study.claims.RULES` [6]: three parts, each a value against an interval."""
    from ratescale.study.claims import L0_FACTOR

    statement = STATEMENTS[6]
    rates = rve.rates
    rows = []
    for i, r in enumerate(rates):
        if i == 0:
            lo, hi = rve.l0s_interval
            text = (f"l0s = {_um(rve.l0[0])} ({_um(lo)} … {_um(hi)}) µm" if np.isfinite(lo)
                    else f"l0s = {_um(rve.l0[0])} µm (no interval)")
            rows.append([format_rate(r), text, "1"])
            continue
        if rve.why[i].startswith("set very large"):
            rows.append([format_rate(r), "very large (> all sizes; not identified)", "–"])
            continue
        lo, hi = rve.interval(i)
        text = (f"{_um(rve.l0[i])} ({_um(lo)} … {_um(hi)}) µm" if np.isfinite(lo)
                else f"{_um(rve.l0[i])} µm ({rve.why[i] or 'no interval'})")
        rows.append([format_rate(r), text, _ratio_text(*rve.ratio_interval(i, 0))])
    lines = [f"RVE size per rate{label} and l0/l0s (95 % intervals from {rve.source}):", ""]
    lines += markdown_table(["rate", "l0", "l0 / l0s"], rows)
    low = [i for i in range(1, rates.size) if rates[i] <= 1e4]
    k3, k5 = np.flatnonzero(np.isclose(rates, 3e4)), np.flatnonzero(np.isclose(rates, 5e4))
    if not low or not k3.size or not k5.size:
        return Claim(6, statement, "not measurable yet", "the fit lacks rates ≤ 10⁴/s, "
                     "3×10⁴/s or 5×10⁴/s", tuple(lines), {"l0_m": rve.l0, "rates": rates})
    d_max = float(grid.sizes.max())
    band = (1.0 / L0_FACTOR, L0_FACTOR)
    # (a) l0/l0s within a factor 2 up to 1e4/s
    out_a, bad_a, open_a = [], [], []
    for i in low:
        r, lo, hi = rve.ratio_interval(i, 0)
        o = two_sided_outcome(lo, hi, band, max_span=L0_FACTOR ** 2)
        out_a.append(o)
        if o == "fails":
            bad_a.append(f"{_ratio_text(r, lo, hi)} at {format_rate(rates[i])}")
        elif o == "undecided":
            open_a.append(f"{_ratio_text(r, lo, hi)} at {format_rate(rates[i])}")
    part_a = combine_outcomes(out_a)
    held_a = [format_rate(rates[i]) for i, o in zip(low, out_a) if o == "not testable"]
    if part_a == "fails":
        text_a = f"(a) fails: l0/l0s = {'; '.join(bad_a)}, outside [1/{L0_FACTOR:g}, {L0_FACTOR:g}]"
    elif part_a == "holds":
        text_a = f"(a) holds: l0/l0s within a factor {L0_FACTOR:g} up to 10⁴/s"
    elif part_a == "undecided":
        text_a = f"(a) undecided: l0/l0s = {'; '.join(open_a)} (too wide to tell)"
    else:
        text_a = "(a) not testable: l0 is not identified at any rate ≤ 10⁴/s"
    if held_a and part_a != "not testable":
        text_a += f" (not identified at {', '.join(held_a)})"
    # (b) l0 rises from 3e4 to 5e4/s
    i3, i5 = int(k3[0]), int(k5[0])
    r, lo, hi = rve.ratio_interval(i5, i3)
    part_b = one_sided_outcome(lo, hi, 1.0)
    if part_b == "not testable":
        which = [format_rate(rates[i]) for i in (i3, i5) if not rve.identified(i)]
        whys = sorted({rve.why[i] for i in (i3, i5) if rve.why[i]})
        text_b = (f"(b) not testable: l0 is not identified at {' and '.join(which)} "
                  f"({'; '.join(whys)})")
    else:
        text_b = f"(b) {part_b}: l0(5×10⁴/s)/l0(3×10⁴/s) = {_ratio_text(r, lo, hi)}"
    # (c) l0 above the largest size at every rate >= 1e5/s
    high = [i for i in range(rates.size) if rates[i] >= 1e5]
    out_c, notes_c = [], []
    for i in high:
        lo, hi = rve.interval(i)
        o = one_sided_outcome(lo, hi, d_max)
        out_c.append(o)
        notes_c.append(f"{format_rate(rates[i])}: " + (
            f"{_um(rve.l0[i])} ({_um(lo)} … {_um(hi)}) µm {o}" if o != "not testable" else
            f"not identified ({rve.why[i] or 'no interval'})"))
    part_c = combine_outcomes(out_c) if high else "not testable"
    text_c = (f"(c) {part_c}: l0 against the largest size {_um(d_max)} µm at "
              + "; ".join(notes_c)) if high else "(c) not testable: no rate ≥ 10⁵/s"
    parts = [part_a, part_b, part_c]
    reason = "; ".join([text_a, text_b, text_c])
    return Claim(6, statement, verdict_of_parts(parts), reason, tuple(lines),
                 {"l0_m": rve.l0, "rates": rates, "parts": parts})


def claim_l0(fit_report, model, grid) -> Claim:
    """Claim 6 on the paper's per-rate fit (:func:`rve_sizes_per_rate`)."""
    if not model:
        return Claim(6, STATEMENTS[6], "not measurable yet", "no calibration")
    return claim_l0_sizes(rve_sizes_per_rate(fit_report, model), grid,
                          " (the per-rate mean-curve fit)")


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


def field_mean_slopes(sizes, correlation_length: float, cov: float = FIELD_COV) -> dict:
    """What the random field alone predicts for claim 8: the log–log slope against D of the
    std of the field's mean over a D × D specimen (:func:`ratescale.stats.field_average.
    field_mean_cov`, exact for the Gaussian correlation), least squares over ``sizes`` and over
    those ≥ :data:`~ratescale.study.claims.WELL_ABOVE_FIELD` l_a, and the local slope
    d ln std / d ln D at each size (central difference in ln D). −1 only for D ≫ l_a: the
    field mean's variance is π l_a²/D² (1 − l_a/(√π D))², so its std saturates towards a point's
    as D approaches l_a."""
    from ratescale.stats.field_average import field_mean_cov

    sizes = np.asarray(sizes, float)
    large = sizes >= WELL_ABOVE_FIELD * correlation_length
    c = field_mean_cov(sizes, correlation_length, cov)
    h = 1e-4
    local = (np.log(field_mean_cov(sizes * math.exp(h), correlation_length, cov))
             - np.log(field_mean_cov(sizes * math.exp(-h), correlation_length, cov))) / (2 * h)
    return {"cov": c, "all": float(loglog_slope(sizes, c)),
            "large": (float(loglog_slope(sizes[large], c[large])) if large.sum() >= 2
                      else math.nan),
            "local": local, "large_mask": large}


def claim_std_size_effect(grid, std, std_b, fit_report, mean=None,
                          correlation_length: float = FIELD_CORRELATION_LENGTH,
                          field_cov: float = FIELD_COV) -> Claim:
    """Claim 8: the std's size slope at every rate over every size, and at ≥ 10⁵/s over the
    sizes well above the field's correlation length (D ≥ WELL_ABOVE_FIELD l_a), where Eq. 27's
    D⁻¹ is tested; beside it the slope the field mean alone gives (:func:`field_mean_slopes`)
    and, with the cell means, the simulated CoV against the field mean's CoV; then the model's
    std against the simulated one (``fit_report``)."""
    statement = STATEMENTS[8]
    slope, lo, hi = slope_interval(grid.sizes, std, std_b)
    large = grid.sizes >= WELL_ABOVE_FIELD * correlation_length
    if large.sum() >= 2:
        slope_l, lo_l, hi_l = slope_interval(grid.sizes[large], std[:, large],
                                             std_b[:, :, large])
    else:
        slope_l = lo_l = hi_l = np.full(grid.rates.size, np.nan)
    field = field_mean_slopes(grid.sizes, correlation_length, field_cov)
    span = (f"{format_size(grid.sizes[large][0])}–{format_size(grid.sizes[large][-1])}"
            if large.any() else "–")
    la = f"l_a = {correlation_length * 1e6:g} µm"
    lines = [f"Log–log slope of the std of σ_N against D (95 % stratified bootstrap CI), over "
             f"every size and over the sizes well above the field's correlation length "
             f"(D ≥ {WELL_ABOVE_FIELD:g} l_a, {la}: {span}):", ""]
    rows = [[format_rate(r), ci_text(slope[i], lo[i], hi[i]),
             ci_text(slope_l[i], lo_l[i], hi_l[i])] for i, r in enumerate(grid.rates)]
    lines += markdown_table(["rate", "slope, every size", f"slope, D ≥ {WELL_ABOVE_FIELD:g} l_a"],
                            rows)
    local = ", ".join(f"{format_size(d)} {v:+.2f}" for d, v in zip(grid.sizes, field["local"]))
    lines += ["", f"Why the two differ: at ≥ 10⁵/s the strength follows the mean of the "
                  f"random field h over the specimen, and the std of that mean "
                  f"(`ratescale.stats.field_average.field_mean_cov`, exact for the field's "
                  f"Gaussian correlation, {la}) falls as D⁻¹ only for D ≫ l_a. Its own "
                  f"log–log slope is {field['all']:+.3f} over every size and "
                  f"{field['large']:+.3f} over D ≥ {WELL_ABOVE_FIELD:g} l_a; locally "
                  f"(d ln std / d ln D) {local}: the smallest specimens average the field "
                  "over too few correlation lengths, their std saturates towards a point's, "
                  "and a slope through them is flatter than −1."]
    high_rates = np.flatnonzero(grid.rates >= 1e5)
    ratio = None
    if mean is not None and high_rates.size:
        with np.errstate(invalid="ignore", divide="ignore"):
            ratio = (std / mean) / field["cov"][None, :]
        rows = [[format_rate(grid.rates[i])] + [
            ("–" if not np.isfinite(ratio[i, j]) else
             f"{std[i, j] / mean[i, j]:.2%} / {field['cov'][j]:.2%} = {ratio[i, j]:.2f}")
            for j in range(grid.sizes.size)] for i in high_rates]
        lines += ["", "At ≥ 10⁵/s, per size: CoV of σ_N / CoV of the field mean over the "
                      f"specimen (point CoV {field_cov:.0%}) = their ratio (1: the strength "
                      "scales with the field mean):", ""]
        lines += markdown_table(["rate"] + [format_size(d) for d in grid.sizes], rows)
    ok = np.isfinite(slope)
    if ok.sum() < 1:
        return Claim(8, statement, "not measurable yet", "no std yet", tuple(lines),
                     {"slope": slope, "ci": (lo, hi)})
    falls = bool(np.all(hi[ok] < 0))
    high = np.flatnonzero(np.isfinite(slope_l) & (grid.rates >= 1e5))
    minus_one = bool(high.size) and all(
        holds(-1.0, lo_l[k], hi_l[k], INFORMATIVE_HALF_WIDTH["std"]) for k in high)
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
    at = "; ".join(f"{ci_text(slope_l[k], lo_l[k], hi_l[k])} at {format_rate(grid.rates[k])}"
                   for k in high)
    at_all = "; ".join(f"{ci_text(slope[k], lo[k], hi[k])}" for k in high)
    if high.size and large.all():
        minus_text = (f"over D ≥ {WELL_ABOVE_FIELD:g} l_a ({span}, every size here) the slope at "
                      f"≥ 10⁵/s {'holds' if minus_one else 'does not hold'} −1: {at}")
    elif high.size:
        minus_text = (f"over D ≥ {WELL_ABOVE_FIELD:g} l_a ({span}) the slope at ≥ 10⁵/s "
                      f"{'holds' if minus_one else 'does not hold'} −1: {at} (over every size "
                      f"{at_all}, flatter because the field mean's own std saturates at the "
                      f"smallest sizes: its exact slope is {field['all']:+.2f} over every size, "
                      f"{field['large']:+.2f} over D ≥ {WELL_ABOVE_FIELD:g} l_a)")
    else:
        minus_text = (f"no slope at ≥ 10⁵/s over D ≥ {WELL_ABOVE_FIELD:g} l_a (fewer than two "
                      "such sizes)")
    reason = (f"std slope interval {'' if falls else 'not '}below 0 at every rate; "
              + minus_text + model_part)
    values = {"slope": slope, "ci": (lo, hi), "slope_large": slope_l, "ci_large": (lo_l, hi_l),
              "large_sizes": grid.sizes[large], "correlation_length_m": correlation_length,
              "field_mean_slope": {"all": field["all"], "large": field["large"]},
              "field_mean_local_slope": field["local"]}
    if ratio is not None:
        values["cov_over_field_mean_cov"] = ratio[high_rates]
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


# --------------------------------------------------------------------------------------------
# Claims 5–8 under other calibrations: the joint fit, and the per-rate fit without a size
# --------------------------------------------------------------------------------------------
@dataclass(frozen=True)
class Calibration:
    """A calibration whose claims 5–8 the document shows beside the per-rate fit's.

    ``fit_report`` has the layout of :meth:`ratescale.stats.calibrate.FitResult.report_dict`
    (for a joint fit: :func:`joint_report`); ``model`` the per-rate fit's model document;
    ``joint`` a :class:`ratescale.stats.joint_fit.JointFit` and ``profile`` its
    :class:`~ratescale.stats.joint_fit.Profile` of l0s; ``min_size`` (m): the cells below it
    were left out of the fit, and out of the claims' size slopes."""

    key: str
    label: str
    fit_report: dict | None = None
    model: dict | None = None
    joint: object = None
    profile: object = None
    min_size: float = 0.0


def joint_report(fit) -> dict:
    """The per-cell agreement of a joint fit in the layout of the per-rate fit's report (the
    entries :func:`claim_eq9` and :func:`claim_std_size_effect` read): per rate its points
    (mean, SE, (model − mean)/SE, std, SE of the std = std/√(2(n − 1)), (model std − std)/that)
    and R² = 1 − SS_res/SS_tot of the means (None where they do not vary)."""
    data = fit.data
    rates, all_rel = [], []
    for i, rate in enumerate(data.rates):
        m, s = fit.model.moments(data.sizes[i], float(rate))
        mean, std, n = data.mean[i], data.std[i], data.count[i]
        se = data.se(i)
        std_se = std / np.sqrt(2.0 * (n - 1))
        with np.errstate(divide="ignore", invalid="ignore"):
            std_err = (s - std) / std_se
            rel = (s - std) / std
        ss_tot = float(np.sum((mean - mean.mean()) ** 2))
        r2 = 1.0 - float(np.sum((mean - m) ** 2)) / ss_tot if ss_tot > 0 else None
        all_rel.append(rel[np.isfinite(rel)])
        rates.append({"rate_per_s": float(rate), "r_squared": r2, "points": [
            {"size_m": float(d), "count": int(c), "mean_pa": float(a), "se_pa": float(e),
             "model_mean_pa": float(b), "weighted_residual": float((b - a) / e),
             "std_pa": float(sd), "predicted_std_pa": float(ms), "std_se_pa": float(sse),
             "std_error_over_se": float(er) if np.isfinite(er) else None}
            for d, c, a, e, b, sd, ms, sse, er in zip(data.sizes[i], n, mean, se, m, std, s,
                                                      std_se, std_err)]})
    rel = np.concatenate(all_rel) if all_rel else np.array([])
    return {"rates": rates, "std_prediction_rms_relative_error":
            float(np.sqrt(np.mean(rel ** 2))) if rel.size else None}


def _log_gradient(fit, quantity) -> np.ndarray:
    """d ln quantity(model) / d x (central differences) over the parameters with a positive
    variance; ``quantity(model)`` a positive number."""
    from ratescale.stats.joint_model import JointModel

    x = fit.model.x
    g = np.zeros(x.size)
    for j in np.flatnonzero(np.diag(fit.covariance) > 0):
        h = 1e-5 * max(1.0, abs(x[j]))
        vals = []
        for sign in (1.0, -1.0):
            xx = x.copy()
            xx[j] += sign * h
            vals.append(math.log(quantity(JointModel(fit.model.structure, xx, fit.model.x_ref))))
        g[j] = (vals[0] - vals[1]) / (2 * h)
    return g


def rve_sizes_joint(fit, profile=None) -> RveSizes | None:
    """:class:`RveSizes` of a joint fit of the paper's nesting (l0 a smooth monotone function of
    the rate): ln l0 per rate with the delta-method covariance of the fit's parameter
    covariance; l0s with its profile interval where given. None for the "chains" structure,
    which has no RVE size."""
    if fit.model.structure.variant == "chains":
        return None
    rates = np.asarray(fit.data.rates, float)
    cov_x = np.where(np.isfinite(fit.covariance), fit.covariance, 0.0)
    grads = np.array([_log_gradient(fit, lambda m, r=float(r): m.fibre(r).l0) for r in rates])
    cov = grads @ cov_x @ grads.T
    l0 = np.array([fit.model.fibre(float(r)).l0 for r in rates])
    l0[0] = fit.model.l0s
    if profile is not None:
        interval = tuple(float(v) for v in profile.scaled_interval)
        source = ("the joint fit's parameter covariance (delta method); l0s: its profile "
                  "chi-square interval, scaled by the fit's χ²/dof")
    else:
        half = _Z95 * math.sqrt(max(float(cov[0, 0]), 0.0))
        interval = (l0[0] * math.exp(-half), l0[0] * math.exp(half))
        source = "the joint fit's parameter covariance (delta method)"
    return RveSizes(rates=rates, l0=l0, why=("",) * rates.size, cov=cov,
                    l0s_interval=interval, source=source)


def _joint_interval(fit, name: str) -> tuple[float, float, float]:
    """A parameter of a joint fit, its 95 % interval from the covariance."""
    j = fit.names.index(name)
    v = float(fit.model.x[j])
    se = math.sqrt(max(float(fit.covariance[j, j]), 0.0)) if np.isfinite(
        fit.covariance[j, j]) else math.nan
    return v, v - _Z95 * se, v + _Z95 * se


def claim_tail_joint(fit) -> Claim:
    """Claim 7 on a joint fit: f rises (a_f > 0) and g falls (a_g < 0) where the tail has rate
    functions, q ≤ 1 at the highest rate (interval of ln q by the delta method); parts a
    structure holds by construction are not testable."""
    statement = STATEMENTS[7]
    s = fit.model.structure
    names = fit.names
    parts, texts = [], []
    if "a_f" in names:
        for name, sign, what in (("a_f", 1.0, "f rises"), ("a_g", -1.0, "g falls")):
            v, lo, hi = _joint_interval(fit, name)
            o = one_sided_outcome(lo, hi, 0.0) if sign > 0 else one_sided_outcome(-hi, -lo, 0.0)
            parts.append(o)
            texts.append(f"{what}: {name} = {v:+.2f} ({lo:+.2f} … {hi:+.2f}) per decade, {o}")
    else:
        parts += ["not testable", "not testable"]
        texts.append(f"f and g not testable: this calibration holds the tail at its priors "
                     f"(m0 = {s.prior_m0:g}, P_gr0 = {s.prior_p_gr0:g}) at every rate")
    parts.append("not testable")
    texts.append("the tail above 7,500/s: not testable (the rate functions are smooth in "
                 "log rate, nothing is held at some rates only)")
    if "a_q" in names:
        rate = float(fit.data.rates[-1])
        ref = 10.0 ** fit.model.x_ref
        q = fit.model.fibre(rate).delta / fit.model.fibre(ref).delta
        g = _log_gradient(fit, lambda m: m.fibre(rate).delta / m.fibre(ref).delta)
        cov = np.where(np.isfinite(fit.covariance), fit.covariance, 0.0)
        half = _Z95 * math.sqrt(max(float(g @ cov @ g), 0.0))
        lo, hi = q * math.exp(-half), q * math.exp(half)
        o = "holds" if hi <= 1.0 else ("fails" if lo > 1.0 else "undecided")
        parts.append(o)
        texts.append(f"q = δ/δ0 at {format_rate(rate)} = {q:.2f} ({lo:.2f} … {hi:.2f}): q ≤ 1 "
                     f"{o}")
    else:
        parts.append("not testable")
        texts.append("q not testable: δ_G does not vary with rate in this structure (q ≡ 1)")
    return Claim(7, statement, verdict_of_parts(parts), "; ".join(texts), (),
                 {"parts": parts})


def _subgrid(grid, std, std_b, mean, min_size: float):
    from ratescale.study.statistics import Grid

    keep = grid.sizes >= min_size * (1 - 1e-9)
    sub = Grid(sizes=grid.sizes[keep], rates=grid.rates,
               rows=tuple(tuple(r for r, k in zip(row, keep) if k) for row in grid.rows))
    return sub, std[:, keep], std_b[:, :, keep], (None if mean is None else mean[:, keep])


def calibration_claims(cal: Calibration, grid, std, std_b, mean=None,
                       correlation_length: float = FIELD_CORRELATION_LENGTH,
                       field_cov: float = FIELD_COV) -> list[Claim]:
    """Claims 5–8 under the calibration ``cal``, by the same rules as the per-rate fit's."""
    if cal.min_size > 0:
        grid, std, std_b, mean = _subgrid(grid, std, std_b, mean, cal.min_size)
    c8 = claim_std_size_effect(grid, std, std_b, cal.fit_report, mean, correlation_length,
                               field_cov)
    if cal.joint is None:
        return [claim_eq9(cal.fit_report), claim_l0(cal.fit_report, cal.model, grid),
                claim_tail(cal.fit_report, cal.model), c8]
    fit = cal.joint
    rve = rve_sizes_joint(fit, cal.profile)
    if rve is None:
        v = fit.parameters()
        ld4 = math.exp(v["ln_ld4"][0])
        b, b_lo, b_hi = _joint_interval(fit, "b_d")
        c6 = Claim(6, STATEMENTS[6], "not testable",
                   f"not testable: the chains structure has no RVE size l0 that grows with "
                   f"rate; its counterpart, the length of the weakest-link chains, falls with "
                   f"rate: l_d = {ld4 * 1e6:.0f} µm at 10⁴/s ∝ ε̇^−b_d, b_d = {b:.2f} "
                   f"({b_lo:.2f} … {b_hi:.2f})")
    else:
        c6 = claim_l0_sizes(rve, grid, " (the joint fit)")
    return [claim_eq9(cal.fit_report), c6, claim_tail_joint(fit), c8]


def calibration_summary(cal: Calibration) -> dict:
    """The key numbers of a calibration, for the document's comparison: the cells and how many
    of their means and stds lie within 2 SE of the model; l0s, l0 at 10⁴/s and 10⁵/s with
    their intervals (None where the structure has none: "chains", whose chain length and κ are
    given instead)."""
    points = [p for rr in (cal.fit_report or {}).get("rates", []) for p in rr["points"]]
    std_err = np.array([math.nan if p["std_error_over_se"] is None else p["std_error_over_se"]
                        for p in points], float)
    out = {"cells": len(points),
           "mean_within_2se": int(sum(abs(p["weighted_residual"]) <= 2 for p in points)),
           "std_within_2se": int(np.sum(np.abs(std_err[np.isfinite(std_err)]) <= 2)),
           "l0s": None, "l0_1e4": None, "l0_1e5": None, "chain_length_1e4": None,
           "b_d": None, "kappa": None}
    if cal.joint is not None:
        rve = rve_sizes_joint(cal.joint, cal.profile)
        if rve is None:
            v = cal.joint.parameters()
            lo, hi = (cal.profile.scaled_interval if cal.profile is not None
                      else (math.nan, math.nan))
            out["l0s"] = (cal.joint.model.l0s, float(lo), float(hi))
            out["chain_length_1e4"] = math.exp(v["ln_ld4"][0])
            out["b_d"] = _joint_interval(cal.joint, "b_d")
            out["kappa"] = cal.joint.model.kappa
            return out
    elif cal.model:
        rve = rve_sizes_per_rate(cal.fit_report, cal.model)
    else:
        return out
    out["l0s"] = (float(rve.l0[0]), *map(float, rve.l0s_interval))
    for key, rate in (("l0_1e4", 1e4), ("l0_1e5", 1e5)):
        k = np.flatnonzero(np.isclose(rve.rates, rate))
        if k.size:
            i = int(k[0])
            out[key] = (float(rve.l0[i]), *rve.interval(i), rve.why[i])
    return out
