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
                 "not reproduced": "❌ not reproduced", "not measurable yet": "… not measurable yet"}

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


def _img(figures_dir, document, name) -> str:
    rel = os.path.relpath(figures_dir / name, document.parent)
    return f"![{name}]({rel})"


def document_text(store, table, grid, state, measured, fit_problem, drawn, cracks, cell_rows,
              figures_dir, document, data_dir, manifest, lacks=(), report_problem=None,
              sections=()) -> str:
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
    # --- departures
    L += list(sections)
    L += ["", "## Where the project departs from the paper's set-up", "",
          "### Where the crack forms at quasi-static rates", ""]
    if cracks.get("rows"):
        k, n, p = cracks["total"]
        L += [f"Main crack: the densest tenth of x₁/D among the facets with final ω > 0.9. At "
              f"{format_rate(cracks['rate'])}, in the outer tenths next to the loaded faces "
              f"(x₁/D < {OUTER} or > {1 - OUTER}), where uniform positions give 20 %:", ""]
        L += markdown_table(["size", "outer tenths", "expected", "p (more than uniform)"],
                       cracks["rows"])
        L += ["", f"Overall {k}/{n} ({k / n:.0%}). The grips hold every body whose cell touches "
                  "a loaded face (`grip_bodies = \"cells\"`, the default). Gripping only the "
                  "nuclei on the face, as the spec reads literally, leaves 6–7 % of the face on "
                  "cells that do not move with it, a boundary layer weaker than the bulk: on "
                  "paired small samples it put 14 of 48 first-layer cracks where 7.7 are "
                  "expected (p = 0.014) and flattened the 50 → 100 µm size-effect slope from "
                  "−0.170 to −0.118. That study, with σ_N under both treatments side by side, is "
                  "`docs/decisions/solver.md`, \"Boundary layer at the grips\" "
                  "(`python benchmarks/validate_boundary.py`)."]
        if cracks.get("by_rate"):
            L += ["", "Over the whole grid, all sizes pooled per rate (uniform positions: 20 %):",
                  ""]
            L += markdown_table(["rate", "outer tenths", "share", "p (more than uniform)"],
                                   cracks["by_rate"])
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
