"""The Markdown document (``docs/validation.md``): the data, the verdicts at a glance, each
claim with its rule, numbers, context and figures, where the project departs from the paper's
set-up, and how to reproduce it.
"""

from __future__ import annotations

import json
import math
import os
import pathlib

import numpy as np

from ratescale.study.claims import RULES
from ratescale.study.figures import ML_STD_FIGURE
from ratescale.study.markdown import format_rate, format_size, markdown_table
from ratescale.study.measures import OUTER
from ratescale.study.provenance import REPOSITORY, code_sentence
from ratescale.study.statistics import MIN_CELL, THIN


def store_lacks(spec, state) -> list[str]:
    """What a small store cannot show, one sentence each: a size effect needs at least two
    sizes, a rate effect two rates, a spread two realizations per cell (and a statistic over
    several cells :data:`~ratescale.study.statistics.MIN_CELL`). The document states them; the
    claims they concern read "not measurable yet"."""
    out = []
    if len(spec.sizes) < 2:
        out.append(f"the campaign has one size ({format_size(spec.sizes[0])}): the size "
                   "effect (claims 2-8) needs at least 2 sizes")
    if len(spec.rates) < 2:
        out.append(f"the campaign has one rate ({format_rate(spec.rates[0])}): the rate "
                   "effect (claims 2, 4 and 6-10) needs at least 2 rates")
    count = np.asarray(state["count"])
    if count.size and int(count.max()) < 2:
        out.append("no cell holds 2 realizations: a spread (std, confidence intervals) needs "
                   f"at least 2 per cell, a statistic over several cells (slopes, exponents) "
                   f"{MIN_CELL}")
    elif count.size and int(count.max()) < MIN_CELL:
        out.append(f"no cell holds {MIN_CELL} realizations, the least a cell needs to "
                   "enter a statistic over several cells (slopes, exponents)")
    return out


def _one_line(text) -> str:
    """A string from the store's records (host, processor, error) as one line of the
    document: its runs of whitespace and control characters become one space."""
    return " ".join("".join(ch if ch.isprintable() else " " for ch in str(text)).split())


_VERDICT_MARK = {"reproduced": "✅ reproduced", "partly": "◐ partly",
                 "not reproduced": "❌ not reproduced", "not testable": "⊘ not testable",
                 "not measurable yet": "… not measurable yet"}

_FIGURE_OF_CLAIM = {
    2: ["fig6_damage_maps.png", "fig6_damage_final.png", "localisation.png",
        "size_exponents.png"],
    3: ["fig5_stress_strain.png"],
    4: ["fig7_mean_size_effect.png", "size_exponents.png"],
    5: [],
    6: ["fig8_rve_size.png"],
    7: ["fig9_rve_statistics.png"],
    8: ["fig10_std_size_effect.png", ML_STD_FIGURE],
    10: ["rate_effect.png"],
}

#: Why the project may differ, per claim (stated whatever the verdict; the numbers decide it).
_CONTEXT = {
    1: ("The strength level does not come from the grips: with h = 1 (no random field) the "
        "50 µm quasi-static strength is 123.5 ± 0.9 MPa "
        "(`python benchmarks/validate_strength.py`), "
        "the paper's ≈ 120 MPa. The Gauss–Weibull field of facet strengths (CoV 20 %) takes "
        "some 10 % off the mean of a specimen this small; a calibration of the facet strength "
        "made with the field would have absorbed that, and the reconstruction of the law and "
        "its constants in `docs/equations.md` §7 keeps the paper's numbers without "
        "recalibrating. The modulus here is the nominal one (σ_a against u/D), which includes "
        "the grip layers: the gripped cells move rigidly, +3–6 % over the interior-gauge "
        "modulus at 100 µm. The interior-gauge modulus is 267–275 GPa at 100–200 µm, below "
        "AlN's 310–320 GPa: the relaxed random network is softer than the uniform-strain "
        "estimate (319 GPa), and the 10 µm (1.7 l_min) slab softer still, e.g. 272 GPa at "
        "b = 10 µm against 295 GPa at b = 20 µm (80 µm, static; `docs/decisions/solver.md`, "
        "\"Elastic constants and quasi-static strength\")."),
    2: ("What decides is how the cracks fill the specimen at the end of the run: one crack "
        "across a D × D slab holds a number of facets ∝ D out of ∝ D², so its share falls as "
        "D⁻¹, while cracking throughout the volume keeps the share fixed. The band width (the "
        "shortest interval along x₁ holding 80 % of Σω) weighs every damaged facet, so at peak "
        "it also counts the scattered microcracking that precedes the band (uniform damage "
        "gives 0.8), and the damaged fraction at peak counts how much of the specimen is "
        "involved at all; both are shown for the paper's reading of Fig. 6 but do not decide. "
        "The maps show one realization at 400 µm at peak and at the end of the run, where a "
        "quasi-static band has become one crack."),
    6: ("l0 is identified from five sizes per rate; with its relative standard error above 1 "
        "it is held (see the fit report), which is how the paper's 'very large' l0 appears "
        "here as well."),
}

#: The boundary-treatment study (``benchmarks/validate_boundary.py``), in a source checkout.
BOUNDARY_RESULTS = (REPOSITORY / "benchmarks" / "results"
                    / "validate_boundary.json")


def _treatments(path=BOUNDARY_RESULTS) -> list[str]:
    """σ_N and the size effect at 1/s under the spec's literal grips and under the chosen ones,
    side by side, from the boundary study's results (empty outside a source checkout)."""
    try:
        sections = json.loads(pathlib.Path(path).read_text())["sections"]
        old, new = sections["clamped"], sections["cells"]
    except (OSError, ValueError, KeyError):
        return []
    paired = {p["size_um"]: p for p in new.get("paired_vs_clamped") or []}
    rows = []
    for a, b in zip(old["cells"], new["cells"]):
        p = paired.get(a["size_um"])
        rows.append([f"{a['size_um']:g} µm ({a['runs']} seeds)",
                     f"{a['sigma_n_mean_pa'] / 1e6:.1f} ± {a['sigma_n_ci95_pa'] / 1e6:.1f}",
                     f"{b['sigma_n_mean_pa'] / 1e6:.1f} ± {b['sigma_n_ci95_pa'] / 1e6:.1f}",
                     "–" if p is None else
                     f"{100 * p['mean_relative_difference']:+.1f} ± {100 * p['ci95']:.1f} %",
                     f"{a['first_layer']['count']}/{a['first_layer']['n']} / "
                     f"{b['first_layer']['count']}/{b['first_layer']['n']}"])
    slopes = [f"{s['sizes_um'][0]:g} → {s['sizes_um'][1]:g} µm: {s['slope']:+.3f} / "
              f"{t['slope']:+.3f}"
              for s, t in zip(old["size_effect"], new["size_effect"])]
    lines = ["Side by side on the same seeds (1/s, random field; mean ± 95 % t half-width; "
             f"`{new.get('command', 'python benchmarks/validate_boundary.py')}` and the runs "
             "cited in `docs/decisions/solver.md`):", ""]
    lines += markdown_table(["size", "σ_N, on-face nuclei gripped (MPa)",
                        "σ_N, cells touching the face gripped (MPa)", "paired difference",
                        "cracks in the first cell layer"], rows)
    lines += ["", "Log–log slope of the mean over the sizes (nuclei / cells): "
              + "; ".join(slopes) + "."]
    return lines


def crack_section(cracks, grid) -> list[str]:
    """The crack-position subsection: per size, the histogram over the tenths of x₁/D at the
    lowest rate and pooled over the rates, with two-sided tests against uniform positions,
    and the outer-tenth count of every cell."""
    L = [f"Main crack: the densest tenth of x₁/D among the facets with final ω > 0.9. Uniform "
         f"positions put 20 % in the two outer tenths next to the loaded faces (x₁/D < {OUTER} "
         f"or ≥ {1 - OUTER}) and 10 % in each tenth. Per size, the count per tenth (from the "
         f"face at x₁ = 0), the outer tenths' count with the exact two-sided binomial test "
         f"against 20 % (`scipy.stats.binomtest`), and Pearson's chi-square test of all ten "
         f"tenths against uniform (9 degrees of freedom), at {format_rate(cracks['rate'])} and "
         "pooled over every rate:", ""]
    L += markdown_table(["size", "rate", "count per tenth", "outer tenths",
                         "p (outer, two-sided)", "p (χ², 10 tenths)"], cracks["rows"])
    notes = []
    for d in cracks["sizes"]:
        _, t = cracks["pooled"][d]
        if np.isfinite(t["p_outer"]) and t["p_outer"] < 0.05:
            notes.append(f"{format_size(d)}: {t['direction']} than uniform in the outer tenths "
                         f"({t['outer']}/{t['n']}, p = {t['p_outer']:.2g})")
    directions = {cracks["pooled"][d][1]["direction"] for d in cracks["sizes"]
                  if cracks["pooled"][d][1]["p_outer"] < 0.05}
    if notes:
        L += ["", "Departures from uniform over all rates (p < 0.05): " + "; ".join(notes)
              + (". A test pooled over the sizes would hide them: crowding at the grips at "
                 "some sizes and avoiding them at others cancel out."
                 if {"more", "fewer"} <= directions else ".")]
    cells = cracks.get("cells") or []
    if cells:
        tests = sum(1 for row in cells for t in row if t["n"])
        bonferroni = 0.05 / max(tests, 1)
        rows = []
        for i, r in enumerate(grid.rates):
            out = [format_rate(r)]
            for t in cells[i]:
                if not t["n"]:
                    out.append("–")
                    continue
                mark = ("**" if t["p_outer"] < bonferroni else
                        "*" if t["p_outer"] < 0.05 else "")
                out.append(f"{mark}{t['outer']}/{t['n']}{mark}")
            rows.append(out)
        L += ["", f"Outer-tenth count per cell (expected 20 %; * two-sided p < 0.05, ** below "
                  f"the Bonferroni bound {bonferroni:.1g} of these {tests} tests):", ""]
        L += markdown_table(["rate"] + [format_size(d) for d in grid.sizes], rows)
    L += ["", "The grips hold every body whose cell touches a loaded face (`grip_bodies = "
              "\"cells\"`, the default). Gripping only the nuclei on the face, as the spec "
              "reads literally, leaves 6–7 % of the face on cells that do not move with it, a "
              "boundary layer weaker than the bulk: on paired small samples it put 14 of 48 "
              "first-layer cracks where 7.7 are expected (p = 0.014) and flattened the 50 → "
              "100 µm size-effect slope from −0.170 to −0.118. That study, with σ_N under both "
              "treatments side by side, is `docs/decisions/solver.md`, \"Boundary layer at "
              "the grips\" (`python benchmarks/validate_boundary.py`). The smallest size's "
              "cells enter the model's claims once more without it (\"Claims 5–8 by "
              "calibration\")."]
    return L


def _img(figures_dir, document, name) -> str:
    rel = os.path.relpath(figures_dir / name, document.parent)
    return f"![{name}]({rel})"


def _pm(v) -> str:
    """"v (lo … hi) µm" of a (value, lo, hi[, why]) length, "–" for None."""
    if v is None:
        return "–"
    value, lo, hi = v[:3]
    if value >= 1.0:
        return "very large (> all sizes)"
    why = v[3] if len(v) > 3 else ""
    if not (np.isfinite(lo) and np.isfinite(hi)):
        return f"{value * 1e6:.0f} µm ({why or 'no interval'})"
    return f"{value * 1e6:.0f} ({lo * 1e6:.0f} … {hi * 1e6:.0f}) µm"


def calibration_section(measured, calibrations) -> list[str]:
    """"Claims 5–8 by calibration": the verdicts of every calibration side by side, their key
    numbers, and what moves without the smallest size (empty without other calibrations)."""
    from ratescale.study.model_verdicts import calibration_summary

    if len(calibrations) < 2:
        return []
    by = {c.number: c for c in measured}
    L = ["", "## Claims 5–8 by calibration", "",
         "The claims on the calibrated model are judged by one rule each (above); here the same "
         "rules under other calibrations of the same realizations: the joint fit of every rate "
         "at once (`ratescale.stats.joint_fit`, one parameter vector, smooth monotone rate "
         "functions of log ε̇, weighted least squares of the cell means and stds, so its std "
         "is fitted rather than predicted), with the paper's nesting (a chain of RVEs, each a "
         "bundle of static RVEs, `presets()[\"paper\"]`) and with the nesting reversed (a "
         "bundle of weakest-link chains whose length falls with rate, with the field-mean "
         "variance, `presets()[\"chains\"]`, what `ratescale fit --structure chains` "
         "writes), and the per-rate fit again without the smallest size's cells (a "
         "sensitivity fit: the grips bias the smallest size, see \"Where the crack forms\" "
         "below).", ""]
    header = ["claim"] + [cal.label for cal in calibrations]
    rows = []
    for k in (5, 6, 7, 8):
        c = by.get(k)
        if c is None:
            continue
        others = c.values.get("calibrations", {})
        rows.append([str(k), _VERDICT_MARK[c.verdict]] + [
            _VERDICT_MARK[others[cal.key]["verdict"]] if cal.key in others else "–"
            for cal in calibrations[1:]])
    L += markdown_table(header, rows)
    summaries = [(cal, calibration_summary(cal)) for cal in calibrations]
    rows = []
    for cal, sm in summaries:
        extra = ""
        if sm["chain_length_1e4"] is not None:
            b, lo, hi = sm["b_d"]
            extra = (f"chain length {sm['chain_length_1e4'] * 1e6:.0f} µm at 10⁴/s ∝ ε̇^−b_d, "
                     f"b_d = {b:.2f} ({lo:.2f} … {hi:.2f}); κ = {sm['kappa']:.2f}")
        rows.append([cal.label, _pm(sm["l0s"]), _pm(sm["l0_1e4"]), _pm(sm["l0_1e5"]),
                     f"{sm['mean_within_2se']}/{sm['cells']}",
                     f"{sm['std_within_2se']}/{sm['cells']}", extra or "–"])
    L += ["", "Key numbers (95 % intervals: the per-rate fit's standard errors; the joint "
              "fits' l0s its profile interval, the other lengths the delta method):", ""]
    L += markdown_table(["calibration", "l0s", "l0 at 10⁴/s", "l0 at 10⁵/s",
                         "means within 2 SE", "stds within 2 SE", "other"], rows)
    # What the sensitivity fit moves
    base = summaries[0][1]
    for cal, sm in summaries[1:]:
        if cal.min_size <= 0:
            continue
        changed = [f"claim {k}: {_VERDICT_MARK[by[k].verdict]} → "
                   f"{_VERDICT_MARK[by[k].values['calibrations'][cal.key]['verdict']]}"
                   for k in (5, 6, 7, 8) if k in by
                   and cal.key in by[k].values.get("calibrations", {})
                   and by[k].values["calibrations"][cal.key]["verdict"] != by[k].verdict]
        L += ["", f"Without the cells below {format_size(cal.min_size)} "
                  f"({sm['cells']} of {base['cells']} cells): l0s {_pm(base['l0s'])} → "
                  f"{_pm(sm['l0s'])}; l0 at 10⁴/s {_pm(base['l0_1e4'])} → {_pm(sm['l0_1e4'])}; "
                  f"l0 at 10⁵/s {_pm(base['l0_1e5'])} → {_pm(sm['l0_1e5'])}; the means within "
                  f"2 SE {base['mean_within_2se']}/{base['cells']} → "
                  f"{sm['mean_within_2se']}/{sm['cells']}, the stds "
                  f"{base['std_within_2se']}/{base['cells']} → "
                  f"{sm['std_within_2se']}/{sm['cells']}. "
                  + ("Verdicts that change: " + "; ".join(changed) + "." if changed else
                     "No verdict of claims 5–8 changes.")]
    # Why the paper's statements do not hold, from the numbers
    L += ["", "Where the paper's statements do not hold, and why (from the numbers above):", ""]
    joint = [(cal, sm) for cal, sm in summaries[1:] if cal.joint is not None and sm["cells"]]
    if joint and base["cells"]:
        L += ["- **Eq. (9) and the std at once.** The per-rate fit, with its own parameters at "
              f"every rate and the means only as data, puts {base['mean_within_2se']}/"
              f"{base['cells']} cell means within 2 SE; one calibration of every rate that "
              "must also meet the stds puts "
              + "; ".join(f"{sm['mean_within_2se']}/{sm['cells']} means and "
                          f"{sm['std_within_2se']}/{sm['cells']} stds ({cal.label})"
                          for cal, sm in joint)
              + " within 2 SE."]
    l0s = [(cal.label, sm["l0s"]) for cal, sm in summaries if sm["l0s"] is not None]
    parts = (by[6].values.get("parts") or []) if 6 in by else []
    if len(l0s) >= 2:
        untestable = [name for name, p in zip("abc", parts) if p == "not testable"]
        L += ["- **l0s depends on the calibration.** The static RVE size comes out as "
              + "; ".join(f"{_pm(v)} ({label})" for label, v in l0s)
              + ". Claim 6 measures l0 against l0s, so its part (a) is only as firm as l0s"
              + (f"; with the per-rate fit, part{'s' if len(untestable) > 1 else ''} "
                 f"({', '.join(untestable)}) cannot be tested: it holds l0 where freeing it "
                 "gains nothing and sets it very large where the size effect vanishes, and "
                 "neither has an interval" if untestable else "")
              + "."]
    c8 = by.get(8)
    ratio = None if c8 is None else c8.values.get("cov_over_field_mean_cov")
    if ratio is not None and np.isfinite(ratio).any() and base["cells"]:
        per_rate = calibrations[0].fit_report or {}
        pred = [p["predicted_std_pa"] / p["std_pa"] for rr in per_rate.get("rates", [])
                if rr["rate_per_s"] >= 1e5 for p in rr["points"] if p["std_pa"] > 0]
        lo_r, hi_r = float(np.nanmin(ratio)), float(np.nanmax(ratio))
        la = float(c8.values.get("correlation_length_m", math.nan))
        L += ["- **The std at high rates follows the random field, not independent fibres.** "
              f"At ≥ 10⁵/s the CoV of σ_N is {lo_r:.2f}–{hi_r:.2f} times the CoV of the field "
              "mean over the specimen (claim 8's table)"
              + (f", while the per-rate fit predicts {np.median(pred):.2f} of the simulated "
                 f"std (median over those cells): its bundle of independent static RVEs "
                 f"(l0s = {base['l0s'][0] * 1e6:.0f} µm"
                 + (", not larger than the field's correlation length "
                    f"{la * 1e6:g} µm" if base["l0s"][0] <= la else "")
                 + ") averages out scatter that the field keeps" if pred else "")
              + "."]
    return L


def document_text(store, table, grid, state, measured, fit_problem, drawn, cracks, cell_rows,
              figures_dir, document, data_dir, manifest, lacks=(), report_problem=None,
              sections=(), calibrations=()) -> str:
    spec = store.spec
    count = state["count"]
    n_done = int(manifest["records"])
    n_expected = int(manifest["expected"])
    rel_data = os.path.relpath(data_dir, document.parent)
    L = ["# Validation: the paper's study at full scale", "",
         "<!-- Generated by `make validation-report` (ratescale validation) from the store; "
         "edit src/ratescale/study/, not this file. -->", "",
         "The study of Le et al. (2018): AlN specimens of "
         + ", ".join(format_size(d) for d in spec.sizes) + " at "
         + ", ".join(format_rate(r) for r in spec.rates)
         + f", {spec.realizations} realizations per cell (`campaigns/paper.toml`: the paper's "
         "material and random field, the project's default solver; grips on every cell that "
         "touches a loaded face). Every claim of the paper below is measured on the shipped "
         f"realizations (`{rel_data}/store`), with 95 % confidence intervals and a verdict by a "
         "rule stated with it; nothing was tuned to match the paper.", ""]
    # --- state of the data
    L += ["## The data", ""]
    complete = n_done >= n_expected and not state["missing"] and not state["thin"]
    L.append(f"**{n_done} of {n_expected} realizations finished**"
             + (" (the grid is complete)." if complete else
                " — the grid is still running; `ratescale campaign run campaigns/paper.toml` "
                "resumes it, and this document is regenerated from whatever the store holds.")
             + f" Failed: {state['failed']}.")
    fails = store.failures()
    if fails:
        L += ["", "Failed realizations (rerun with `--retry-failed`):", ""]
        L += [f"- `{f['task_id']}`: {_one_line(f.get('error', '?'))}" for f in fails[:20]]
    L += ["", "Realizations per cell (rate × size):", ""]
    L += markdown_table(["rate"] + [format_size(d) for d in grid.sizes],
                   [[format_rate(r)] + [str(int(c)) for c in count[i]]
                    for i, r in enumerate(grid.rates)])
    if lacks:
        L += ["", "What this store cannot show:", ""]
        L += [f"- {line[0].upper()}{line[1:]}." for line in lacks]
    if state["missing"] or state["thin"]:
        L += ["", f"Missing cells: {len(state['missing'])}; thin cells (fewer than "
                  f"{min(THIN, state['expected'])} realizations): {len(state['thin'])}. "
                  "Intervals from thin cells are wide, and a verdict on them is provisional."]
    cpu_h = manifest["cpu_s_total"] / 3600
    per_real = manifest["cpu_s_total"] / max(n_done, 1) * len(grid.rates) * len(grid.sizes)
    cost = "Cost" if complete else "Cost so far"
    L += ["", f"{cost}: {cpu_h:.1f} CPU-hours ({manifest['wall_s_total'] / 3600:.1f} "
              f"worker-hours of wall time) on "
              f"{', '.join(map(_one_line, manifest['cpu_models'])) or '?'} "
              f"(hosts: {', '.join(map(_one_line, manifest['hosts'])) or '?'}); "
              f"that is {per_real:.0f} CPU-s per "
              f"realization of all {len(grid.rates) * len(grid.sizes)} cells. "
              f"{code_sentence(manifest)} Median CPU seconds per task:", ""]
    L += markdown_table(["rate"] + [format_size(d) for d in grid.sizes],
                   [[format_rate(r)] + [("–" if not math.isfinite(row[13]) else f"{row[13]:.1f}")
                                     for row in cell_rows if row[0] == r]
                    for r in grid.rates])
    # --- verdicts at a glance
    L += ["", "## Verdicts", ""]
    if state["thin"] or state["missing"]:
        low, high = int(count.min()), int(count.max())
        L += [f"**Provisional**: the cells hold {low}–{high} of {spec.realizations} "
              f"realizations; cells with fewer than {MIN_CELL} enter no statistic over "
              "several cells. The verdicts follow the data as the grid fills.", ""]
    L += markdown_table(["#", "claim", "verdict", "why"],
                           [[str(c.number), c.statement, _VERDICT_MARK[c.verdict], c.reason]
                            for c in measured])
    if fit_problem:
        L += ["", f"The calibration could not run on this store yet: {fit_problem}"]
    if report_problem:
        L += ["", f"The report's figures (Figs. 5-10, the rate effect) could not be drawn "
                  f"from this store: {report_problem}"]
    # --- claims
    for c in measured:
        L += ["", f"## Claim {c.number}", "", f"*{c.statement}*", "",
              f"**Verdict: {c.verdict}** — {c.reason}.", "",
              f"Rule: {RULES[c.number]}.", ""]
        L += list(c.lines)
        if c.number in _CONTEXT:
            L += ["", _CONTEXT[c.number]]
        for name in _FIGURE_OF_CLAIM.get(c.number, []):
            if name in drawn:
                L += ["", _img(figures_dir, document, name)]
        if c.number == 5:
            L += ["", f"The full fit report (parameters, their standard errors and status, "
                      f"residuals per cell): `{rel_data}/fit_report.md`."]
    L += calibration_section(measured, calibrations)
    # --- departures
    L += list(sections)
    L += ["", "## Where the project departs from the paper's set-up", "",
          "### Where the crack forms", ""]
    if cracks.get("rows"):
        L += crack_section(cracks, grid)
        treatments = _treatments()
        if treatments:
            L += [""] + treatments
        if "crack_positions.png" in drawn:
            L += ["", _img(figures_dir, document, "crack_positions.png")]
    else:
        L.append("No crack positions recorded yet.")
    L += ["", "### Strength and stiffness levels", "",
          "Claim 1 above gives the 50 µm quasi-static mean σ_N and network modulus with their "
          "intervals; its note says where the levels come from."]
    # --- reproduce
    L += ["", "## Reproduce", "",
          "- This document, its figures and the data files: `make validation-report` "
          "(reads the store only; no simulation).",
          "- The realizations: `ratescale campaign run campaigns/paper.toml --workers N` "
          "(resumes; records already in the store are kept).",
          f"- The data files and their format: `{rel_data}/README.md`; "
          "`tests/validation/test_paper_data.py` checks their integrity."]
    return "\n".join(L) + "\n"
