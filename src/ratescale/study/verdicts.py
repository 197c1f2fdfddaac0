"""How each claim of the paper is tested: :func:`measure_claims`, and the claims measured on
the simulations themselves (1–4, 9 and 10); those on the calibrated model (5–8) are in
:mod:`ratescale.study.model_verdicts`.

Pure numerics (no files, no plots). Input: the store's table (one row per realization, the
columns of :meth:`ratescale.campaign.store.Store.table`), a post-peak measure per row
(:func:`~ratescale.study.measures.softening_ratio` of its curve) and the calibration's report
(:meth:`ratescale.stats.calibrate.FitResult.report_dict`) and model document. Output: one
:class:`~ratescale.study.claims.Claim` per claim of the paper, numbered as in
``docs/validation.md``, each with its measured numbers, 95 % intervals and a verdict from the
rule stated in :data:`~ratescale.study.claims.RULES`, so that the verdict follows the data as the
campaign grows and nobody has to edit it by hand.
"""

from __future__ import annotations

import dataclasses

import numpy as np

from ratescale.campaign.summary import cell_statistics
from ratescale.study.claims import (FIELD_CORRELATION_LENGTH, FIELD_COV, FLAT_SLOPE,
                                    INFORMATIVE_HALF_WIDTH, MATCH_TOLERANCE,
                                    ONE_CRACK_SLOPE, PAPER_STATIC_MEAN_PA, QUASI_STATIC_RATE,
                                    STATEMENTS, Claim, verdict_of)
from ratescale.study.markdown import (ci_text, format_rate, format_size, markdown_table,
                                      slope_table)
from ratescale.study.model_verdicts import (calibration_claims, claim_eq9, claim_l0,
                                            claim_std_size_effect, claim_tail)
from ratescale.study.statistics import (BOOTSTRAP_SEED, boot_indices, cell_values, grid_of,
                                        holds, interval, mean_of, median_of, nanmean_of,
                                        slope_interval, spearman, statistic, std_of)


def measure_claims(table: dict, softening: np.ndarray, fit_report: dict | None,
                   model: dict | None, field_size: float | None = None, sizes=None,
                   rates=None, calibrations=(),
                   correlation_length: float = FIELD_CORRELATION_LENGTH,
                   field_cov: float = FIELD_COV) -> list[Claim]:
    """Every claim of the paper (1–10), measured on ``table``.

    Parameters
    ----------
    table : dict of ndarray
        :meth:`Store.table` of the campaign.
    softening : ndarray, shape (rows,)
        :func:`~ratescale.study.measures.softening_ratio` of each row's curve (NaN where
        none).
    fit_report, model : dict or None
        The calibration's report and model document (None: claims 5–8's model parts are
        "not measurable yet").
    field_size : float, optional
        The size of the damage-map figure (Fig. 6: 400 µm); default the middle size.
    sizes, rates : array_like, optional
        The campaign's grid (default: the sizes and rates that have finished rows); the
        claims' arrays are on it, NaN where a cell has too few realizations.
    """
    grid = grid_of(table, sizes, rates)
    if not any(len(cell) for row in grid.rows for cell in row):
        return [Claim(k, STATEMENTS[k], "not measurable yet", "no finished realization")
                for k in range(1, 11)]
    rng = np.random.default_rng(BOOTSTRAP_SEED)
    boot = boot_indices(grid, rng)
    sigma = cell_values(grid, table["nominal_strength_pa"])
    mean, mean_b = statistic(sigma, boot, mean_of)
    std, std_b = statistic(sigma, boot, std_of)
    claims = [
        _claim_static(table, grid, sigma),
        _claim_localisation(table, grid, boot, field_size),
        _claim_softening(grid, boot, softening),
        _claim_mean_size_effect(grid, mean, mean_b),
        claim_eq9(fit_report),
        claim_l0(fit_report, model, grid),
        claim_tail(fit_report, model),
        claim_std_size_effect(grid, std, std_b, fit_report, mean, correlation_length,
                              field_cov),
        _claim_std_rate(grid, std, std_b),
        _claim_dif(grid, mean, mean_b),
    ]
    if calibrations:
        claims = _beside(claims, calibrations, [
            calibration_claims(cal, grid, std, std_b, mean, correlation_length, field_cov)
            for cal in calibrations])
    # Every claim's arrays are on this grid: (rates,) or (rates, sizes).
    return [dataclasses.replace(c, values={**c.values, "rates": grid.rates, "sizes": grid.sizes})
            for c in claims]


def _beside(claims, calibrations, others) -> list[Claim]:
    """Claims 5–8 with the other calibrations' verdicts appended: a table (calibration,
    verdict, why) in the lines and ``values["calibrations"]``."""
    out = list(claims)
    for k in range(4, 8):
        main = out[k]
        rows = [[cal.label, alt[k - 4].verdict, alt[k - 4].reason]
                for cal, alt in zip(calibrations, others)]
        lines = list(main.lines) + ["", "The same rule under the other calibrations (section "
                                        "“Claims 5–8 by calibration”):", ""]
        lines += markdown_table(["calibration", "verdict", "why"], rows)
        for cal, alt in zip(calibrations, others):
            if alt[k - 4].lines and k in (5, 6):      # claims 6 and 7: their own tables
                lines += ["", f"{cal.label}:", ""] + list(alt[k - 4].lines)
        values = {**main.values, "calibrations": {
            cal.key: {"label": cal.label, "verdict": alt[k - 4].verdict,
                      "reason": alt[k - 4].reason}
            for cal, alt in zip(calibrations, others)}}
        out[k] = dataclasses.replace(main, lines=tuple(lines), values=values)
    return out


def _claim_static(table, grid, sigma) -> Claim:
    statement = STATEMENTS[1]
    i, j = 0, 0
    if not (np.isclose(grid.sizes[0], 50e-6) and grid.rates[0] <= QUASI_STATIC_RATE):
        return Claim(1, statement, "not measurable yet", "no quasi-static 50 µm cell")
    x = sigma[i][j]
    st = cell_statistics(x)
    modulus = np.asarray(table.get("initial_modulus_pa", np.full(len(table["status"]), np.nan)),
                         float)[list(grid.rows[i][j])]
    em = cell_statistics(modulus)
    stiffness = ("" if not np.isfinite(em["mean"]) else
                 f"; network modulus {em['mean'] / 1e9:.0f} GPa ({em['mean_ci_low'] / 1e9:.0f} … "
                 f"{em['mean_ci_high'] / 1e9:.0f}; the paper matched AlN's ≈ 310–320 GPa)")
    lines = [f"At {format_size(grid.sizes[j])}, {format_rate(grid.rates[i])}, "
             f"{int(st['count'])} realizations: "
             f"mean σ_N = **{st['mean'] / 1e6:.1f} MPa** (95 % CI {st['mean_ci_low'] / 1e6:.1f} … "
             f"{st['mean_ci_high'] / 1e6:.1f}), std {st['std'] / 1e6:.1f} MPa{stiffness}."]
    lo, hi = st["mean_ci_low"], st["mean_ci_high"]
    target = PAPER_STATIC_MEAN_PA
    gap = st["mean"] / target - 1
    if not np.isfinite(lo):
        return Claim(1, statement, "not measurable yet", "fewer than two realizations",
                     tuple(lines))
    matches = abs(gap) <= MATCH_TOLERANCE
    verdict = ("reproduced" if matches else
               "partly" if abs(gap) <= 0.15 else "not reproduced")
    reason = (f"the mean is {gap:+.2%} from 120 MPa, {'within' if matches else 'beyond'} the "
              f"±{MATCH_TOLERANCE:.0%} match tolerance (120 MPa lies "
              f"{'inside' if lo <= target <= hi else 'outside'} the 95 % interval)")
    return Claim(1, statement, verdict, reason, tuple(lines),
                 {"mean_pa": st["mean"], "ci_pa": (lo, hi), "count": int(st["count"]),
                  "modulus_pa": em["mean"]})


def _claim_localisation(table, grid, boot, field_size) -> Claim:
    """Claim 2. One band or many: a crack across the specimen holds facets ∝ D of the ∝ D²
    facets, so the cracked fraction falls as D⁻¹; cracking through the volume keeps it
    constant. The band width at peak and the damaged fraction at peak are shown beside it:
    they count the scattered microcracking before the band forms."""
    statement = STATEMENTS[2]
    if "band_width_at_peak_rel" not in table or "cracked_fraction_final" not in table:
        return Claim(2, statement, "not measurable yet", "no localisation scalars in the records")
    width = cell_values(grid, table["band_width_at_peak_rel"])
    frac = cell_values(grid, table["damaged_fraction_at_peak"])
    cracked = cell_values(grid, table["cracked_fraction_final"])
    w, w_b = statistic(width, boot, nanmean_of)
    f, _ = statistic(frac, boot, nanmean_of)
    c, c_b = statistic(cracked, boot, nanmean_of)
    w_lo, w_hi = interval(w_b)
    slope, s_lo, s_hi = slope_interval(grid.sizes, c, c_b)
    header = ["rate"] + [format_size(d) for d in grid.sizes]
    rows = [[format_rate(r)] + [("–" if not np.isfinite(c[i, j]) else f"{c[i, j]:.2%}")
                                for j in range(grid.sizes.size)] + [ci_text(slope[i], s_lo[i],
                                                                       s_hi[i])]
            for i, r in enumerate(grid.rates)]
    lines = ["Fraction of the facets cracked (ω > 0.99) at the end of the run (mean per cell) "
             "and its log–log slope against D (95 % stratified bootstrap CI): −1 is one crack "
             "across the specimen, 0 cracking through the volume:", ""]
    lines += markdown_table(header + ["slope"], rows)
    rows = [[format_rate(r)] + [("–" if not np.isfinite(w[i, j]) else
                           f"{w[i, j]:.2f} ({w_lo[i, j]:.2f} … {w_hi[i, j]:.2f}); {f[i, j]:.0%}")
                          for j in range(grid.sizes.size)] for i, r in enumerate(grid.rates)]
    lines += ["", "Band width at peak / D (mean, 95 % bootstrap CI) and the fraction of facets "
                  "with any damage at peak, per cell:", ""] + markdown_table(header, rows)
    if field_size is None:
        field_size = float(grid.sizes[grid.sizes.size // 2])
    j = int(np.argmin(np.abs(grid.sizes - field_size)))
    ok = np.flatnonzero(np.isfinite(slope))
    if ok.size < 2:
        return Claim(2, statement, "not measurable yet", "fewer than two rates measured",
                     tuple(lines))
    low, high = ok[0], ok[-1]
    localised = bool(s_hi[low] < ONE_CRACK_SLOPE)
    diffuse = bool(s_lo[high] > ONE_CRACK_SLOPE)
    at_size = np.flatnonzero(np.isfinite(w[:, j]))
    rho = spearman(grid.rates[at_size], w[at_size, j])
    rho_f = spearman(grid.rates[at_size], f[at_size, j])
    if localised and diffuse:
        verdict = "reproduced"
    elif rho > 0 or rho_f > 0 or localised or diffuse:
        verdict = "partly"
    else:
        verdict = "not reproduced"
    reason = (f"cracked fraction ∝ D^{slope[low]:.2f} at {format_rate(grid.rates[low])} "
              f"({'one crack' if localised else 'not shown to be one crack'}), "
              f"D^{slope[high]:.2f} at {format_rate(grid.rates[high])} "
              f"({'through the volume' if diffuse else 'not shown to be diffuse'})")
    if at_size.size >= 2:
        first, last = at_size[0], at_size[-1]
        reason += (f"; at {format_size(grid.sizes[j])} the damaged fraction at peak goes from "
                   f"{f[first, j]:.0%} to {f[last, j]:.0%} over the rates (ρ = {rho_f:+.2f}), "
                   f"the band width at peak has ρ = {rho:+.2f}")
    return Claim(2, statement, verdict, reason, tuple(lines),
                 {"cracked_slope": slope, "cracked_ci": (s_lo, s_hi), "cracked_fraction": c,
                  "width": w, "fraction": f, "size_index": j})


def _claim_softening(grid, boot, softening) -> Claim:
    statement = STATEMENTS[3]
    vals = cell_values(grid, softening)
    med, med_b = statistic(vals, boot, median_of)
    slope, lo, hi = slope_interval(grid.sizes, med, med_b)
    rows = [[format_rate(r)] + [("–" if not np.isfinite(med[i, j]) else f"{med[i, j]:.2f}")
                          for j in range(grid.sizes.size)] + [ci_text(slope[i], lo[i], hi[i])]
            for i, r in enumerate(grid.rates)]
    lines = ["Post-peak strain from the peak to half the peak, over the strain at peak "
             "(median per cell), and its log–log slope against D (95 % bootstrap CI):", ""]
    lines += markdown_table(["rate"] + [format_size(d) for d in grid.sizes] + ["slope"], rows)
    ok = np.flatnonzero(np.isfinite(slope))
    if ok.size < 2:
        return Claim(3, statement, "not measurable yet", "fewer than two rates with a slope",
                     tuple(lines), {"slope": slope, "ci": (lo, hi), "median": med})
    low, high = ok[0], ok[-1]
    steepens = hi[low] < 0
    fades = (abs(slope[high]) < 0.5 * abs(slope[low])
             or holds(0.0, lo[high], hi[high], INFORMATIVE_HALF_WIDTH["softening"]))
    verdict = verdict_of(int(steepens) + int(fades), 2)
    reason = (f"slope {slope[low]:+.3f} at {format_rate(grid.rates[low])} "
              f"({'below 0' if steepens else 'interval not below 0'}), {slope[high]:+.3f} at "
              f"{format_rate(grid.rates[high])} ({'fades' if fades else 'does not fade'})")
    return Claim(3, statement, verdict, reason, tuple(lines),
                 {"slope": slope, "ci": (lo, hi), "median": med})


def _claim_mean_size_effect(grid, mean, mean_b) -> Claim:
    statement = STATEMENTS[4]
    slope, lo, hi = slope_interval(grid.sizes, mean, mean_b)
    lines = [f"Log–log slope d ln σ̄_N / d ln D over {format_size(grid.sizes[0])}–"
             f"{format_size(grid.sizes[-1])} "
             "(least squares over the sizes; 95 % stratified bootstrap CI):", ""]
    lines += slope_table(grid, slope, lo, hi, "slope of the mean")
    ok = np.flatnonzero(np.isfinite(slope))
    if ok.size < 2:
        return Claim(4, statement, "not measurable yet", "fewer than two rates", tuple(lines),
                     {"slope": slope, "ci": (lo, hi)})
    low, high = ok[0], ok[-1]
    negative = hi[low] < 0
    vanishes = (holds(0.0, lo[high], hi[high], INFORMATIVE_HALF_WIDTH["mean"])
                or (-FLAT_SLOPE <= lo[high] and hi[high] <= FLAT_SLOPE))
    rho = spearman(grid.rates[ok], np.abs(slope[ok]))
    falls = rho < 0
    verdict = verdict_of(int(negative) + int(vanishes) + int(falls), 3)
    if verdict == "partly" and int(negative) + int(vanishes) + int(falls) < 2:
        verdict = "not reproduced"
    reason = (f"slope {slope[low]:+.3f} at {format_rate(grid.rates[low])}"
              f"{'' if negative else ' (interval not below 0)'}, {slope[high]:+.3f} "
              f"({lo[high]:+.3f} … {hi[high]:+.3f}) at {format_rate(grid.rates[high])}"
              f"{'' if vanishes else ' (not shown to be zero)'}; Spearman ρ(rate, abs(slope)) = "
              f"{rho:+.2f}")
    return Claim(4, statement, verdict, reason, tuple(lines),
                 {"slope": slope, "ci": (lo, hi)})


def _ratio_claim(number, statement, grid, stat, stat_b, what, above: bool) -> Claim:
    ok_rates = np.flatnonzero(np.isfinite(stat).any(axis=1))
    if ok_rates.size < 2:
        return Claim(number, statement, "not measurable yet", "fewer than two rates")
    low, high = ok_rates[0], ok_rates[-1]
    with np.errstate(divide="ignore", invalid="ignore"):   # a zero std in a tiny resample
        ratio = stat[high] / stat[low]
        lo, hi = interval(stat_b[:, high] / stat_b[:, low])
    rows = [[format_size(d), ci_text(ratio[j], lo[j], hi[j])] for j, d in enumerate(grid.sizes)]
    lines = [f"{what}, {format_rate(grid.rates[high])} over {format_rate(grid.rates[low])}, "
             "per size "
             "(95 % stratified bootstrap CI):", ""] + markdown_table(["size", what], rows)
    ok = np.isfinite(ratio)
    if not ok.any():
        return Claim(number, statement, "not measurable yet", "no size has both rates",
                     tuple(lines))
    passed = (lo[ok] > 1) if above else (hi[ok] < 1)
    leaning = (ratio[ok] > 1) if above else (ratio[ok] < 1)
    n_pass, n_lean = int(np.sum(passed)), int(np.sum(leaning))
    if n_pass == ok.sum():
        verdict = "reproduced"
    elif n_pass or n_lean == ok.sum():
        verdict = "partly"
    else:
        verdict = "not reproduced"
    side = "above" if above else "below"
    reason = (f"{n_pass} of {int(ok.sum())} sizes with the interval {side} 1, "
              f"{n_lean} with the estimate {side} 1")
    return Claim(number, statement, verdict, reason, tuple(lines),
                 {"ratio": ratio, "ci": (lo, hi)})


def _claim_std_rate(grid, std, std_b) -> Claim:
    return _ratio_claim(9, STATEMENTS[9], grid, std, std_b,
                        "std ratio", above=False)


def _claim_dif(grid, mean, mean_b) -> Claim:
    return _ratio_claim(10, STATEMENTS[10], grid, mean, mean_b, "dynamic increase factor",
                        above=True)
