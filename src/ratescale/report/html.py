"""``ratescale report``: figures of a campaign store (and its calibrated model) in one HTML page.

:func:`write_report` reads the store (strengths, curves, facet fields), uses a calibrated
model (a :class:`~ratescale.stats.calibrate.FitResult`, a ``ratescale-model/1`` document, or
-- when none is given -- a mean-curve fit made on the spot), draws the figures of
:mod:`ratescale.report.figures` into ``out_dir`` and writes ``index.html`` linking them: it
opens with what the store holds (:func:`store_description`) and ends with the summary table
and the fit report. Every figure that the data allow is drawn; one that
cannot be (no fields kept, no model) is listed with the reason instead of failing the report.
"""

from __future__ import annotations

import html
import json
import pathlib
import warnings

import numpy as np

from ratescale.discrete.localisation import localisation
from ratescale.errors import InputError
from ratescale.report import figures
from ratescale.report.midplane_maps import midplane_maps
from ratescale.stats.calibrate import fit_table
from ratescale.stats.fit_options import FitOptions
from ratescale.stats.fit_report import markdown_from_report
from ratescale.stats.fit_result import FitResult
from ratescale.stats.parameter_space import L_INF
from ratescale.stats.strength_table import summarise, table_from_store

#: Fields loaded per (size, rate) cell for the localisation measures (bounded for speed).
MAX_FIELDS_PER_CELL = 20


def mean_curve(curves: list, points: int = 200):
    """Mean stress-strain curve of several realizations on a common strain grid.

    The grid runs to the shortest run's last strain, so that every point is the mean of all
    realizations: past that point a mean over the runs still going would jump each time one of
    them ends (every run ends after its own drop below half its peak, so the post-peak branch
    is in the curve).

    Returns
    -------
    strain : (points,) ; stress : (points,) Pa
    """
    ends = [float(np.max(c["strain"])) for c in curves if np.size(c["strain"])]
    if not ends:
        raise InputError("no curve has any point")
    grid = np.linspace(0.0, float(np.min(ends)), points)
    stack = np.full((len(curves), points), np.nan)
    for i, c in enumerate(curves):
        e, s = np.asarray(c["strain"], float), np.asarray(c["stress_pa"], float)
        order = np.argsort(e, kind="stable")
        stack[i] = np.interp(grid, e[order], s[order], right=np.nan)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)
        return grid, np.nanmean(stack, axis=0)


def _model_from(model, table):
    """(document, fit report dict or None, notes) from whatever was given."""
    notes = []
    if isinstance(model, FitResult):
        doc = model.model_dict()
        return doc, doc.get("fit"), notes
    if isinstance(model, dict):
        return model, model.get("fit"), notes
    if hasattr(model, "model_dict"):     # the joint calibration's result (rs.fit's default)
        doc = model.model_dict()
        return doc, doc.get("fit"), notes
    if model is not None:
        raise InputError(f"model must be a FitResult, a model document or None, not "
                         f"{type(model).__name__}")
    try:
        res = fit_table(table, FitOptions(maximum_likelihood=False,
                                                  skip_incomplete=True))
    except InputError as err:
        notes.append(f"no model: the store cannot be fitted yet ({err})")
        return None, None, notes
    notes.append("model: mean-curve fit made for this report (no --model given; no "
                 "maximum-likelihood fit)")
    doc = res.model_dict()
    return doc, doc["fit"], notes


def _markdown_to_html(text: str) -> str:
    """The small Markdown subset of the fit report (headers, tables, lists, paragraphs)."""
    out, table = [], []

    def flush():
        if table:
            rows = [r for r in table if not set(r.replace("|", "").strip()) <= set("-: ")]
            cells = [[html.escape(c.strip()) for c in r.strip().strip("|").split("|")]
                     for r in rows]
            out.append("<table><tr>" + "".join(f"<th>{c}</th>" for c in cells[0]) + "</tr>"
                       + "".join("<tr>" + "".join(f"<td>{c}</td>" for c in r) + "</tr>"
                                 for r in cells[1:]) + "</table>")
            table.clear()

    for line in text.splitlines():
        if line.startswith("|"):
            table.append(line)
            continue
        flush()
        if line.startswith("#"):
            level = min(len(line) - len(line.lstrip("#")) + 1, 4)
            out.append(f"<h{level}>{html.escape(line.lstrip('#').strip())}</h{level}>")
        elif line.startswith("- "):
            out.append(f"<ul><li>{html.escape(line[2:])}</li></ul>")
        elif line.strip():
            out.append(f"<p>{html.escape(line)}</p>")
    flush()
    return "\n".join(out)


def write_report(store, model=None, out_dir="report") -> pathlib.Path:
    """Draw every figure and write ``out_dir/index.html``; return its path.

    Parameters
    ----------
    store : ratescale.campaign.store.Store
        An open campaign store.
    model : FitResult or dict or None
        The calibrated model (a fit result or a ``ratescale-model/1`` document); None fits
        the store's mean curves now (no maximum likelihood).
    out_dir : str or path
        Created if missing; existing figures are overwritten.

    Raises
    ------
    InputError
        The store has no finished realization.
    """
    from ratescale.stats.model_file import model_from_dict

    out = pathlib.Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    table = table_from_store(store)
    summary = summarise(table)
    doc, fit_report, notes = _model_from(model, table)
    sizes, rates = summary.sizes, summary.rates
    entries: list[tuple[str, str | None, str]] = []     # (title, file or None, caption/reason)

    model_obj = model_from_dict(doc) if doc is not None else None
    structure = doc is not None and "structure" in doc   # the joint chains calibration
    model_sizes = np.geomspace(sizes.min() / 1.5, sizes.max() * 1.5, 80)
    model_mean = model_std = None
    if model_obj is not None:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            ms = [model_obj.mean_std(model_sizes, r) for r in rates]
        model_mean = np.array([m for m, _ in ms])
        model_std = np.array([s for _, s in ms])

    # Fig. 5 -- mean stress-strain curves
    curves = {}
    for d in sizes:
        for r in rates:
            cs = [c for c in store.curves(float(d), float(r)) if "strain" in c]
            if cs:
                e, s = mean_curve(cs)
                curves[(float(d), float(r))] = (e, s, len(cs))
    if curves:
        figures.stress_strain(curves, out / "fig5_stress_strain.png")
        entries.append(("Mean nominal stress–strain curves (Fig. 5)", "fig5_stress_strain.png",
                        "Mean of σ_a(ε_a) over the realizations of each size and rate, on a "
                        "common strain grid up to the median end of the runs."))
    else:
        entries.append(("Mean nominal stress–strain curves (Fig. 5)", None,
                        "no curves in the store"))

    # Fields: localisation per cell and the mid-plane damage maps (Fig. 6)
    frac = np.full((rates.size, sizes.size), np.nan)
    width = np.full((rates.size, sizes.size), np.nan)
    cracked = np.full((rates.size, sizes.size), np.nan)
    first_field: dict = {}
    t = store.table()
    done = np.asarray(t["status"]).astype(str) == "done"
    # Records that carry the localisation scalars (every campaign record does) give the
    # measures of every realization; older ones are measured here from their kept fields.
    scalars = "band_width_at_peak_rel" in t and "damaged_fraction_at_peak" in t
    for i, r in enumerate(rates):
        for j, d in enumerate(sizes):
            sel = done & np.isclose(t["size_m"], d) & np.isclose(t["rate_per_s"], r)
            fr, wd = [], []
            if scalars:
                fr = list(np.asarray(t["damaged_fraction_at_peak"], float)[sel])
                wd = list(np.asarray(t["band_width_at_peak_rel"], float)[sel])
            if "cracked_fraction_final" in t and sel.any():
                cr = np.asarray(t["cracked_fraction_final"], float)[sel]
                cracked[i, j] = np.nanmean(cr) if np.isfinite(cr).any() else np.nan
            for k, seed in zip(np.asarray(t["realization"])[sel][:MAX_FIELDS_PER_CELL],
                               np.asarray(t["seed"])[sel]):
                if scalars and (i, j) in first_field:
                    break
                f = store.fields(float(d), float(r), int(k))
                if not f or "damage_at_peak" not in f:
                    continue
                if not scalars:
                    loc = localisation(f["facet_centroid"], f["damage_at_peak"], float(d))
                    fr.append(loc.damaged_fraction)
                    wd.append(loc.relative_band_width)
                first_field.setdefault((i, j), (f, int(seed)))
            if fr:
                frac[i, j] = np.nanmean(fr) if np.isfinite(fr).any() else np.nan
                width[i, j] = np.nanmean(wd) if np.isfinite(wd).any() else np.nan
    if first_field:
        _damage_maps(store, sizes, rates, first_field, out, entries, notes)
    if np.isfinite(frac).any():
        has_cracked = bool(np.isfinite(cracked).any())
        figures.localisation(sizes, rates, frac, width, out / "localisation.png",
                             cracked=cracked if has_cracked else None)
        entries.append(("Damage localisation against rate and size", "localisation.png",
                        "Left: fraction of facets with any damage at peak. "
                        + ("Middle" if has_cracked else "Right") + ": width of "
                        "the shortest band along the loading axis holding 80 % of the total "
                        "damage, relative to D (0.8 = uniform damage)."
                        + (" Right: fraction of facets cracked (ω > 0.99) at the end of the "
                           "run; one crack across the specimen gives a share ∝ 1/D, cracking "
                           "through the volume one independent of D." if has_cracked else "")
                        + " Means over "
                        + ("every realization of each cell (the records' localisation "
                           "scalars)." if scalars else
                           f"up to {MAX_FIELDS_PER_CELL} realizations per cell (their kept "
                           "fields).")))
    if not first_field:
        entries.append(("Damage at peak load (Fig. 6)", None, "no facet fields kept in the "
                        "store (campaign option keep_fields)"))
    if not np.isfinite(frac).any():
        entries.append(("Damage localisation against rate and size", None, "no facet fields "
                        "kept in the store (campaign option keep_fields)"))

    # Fig. 7 -- mean size effect with the fitted model
    figures.mean_size_effect(sizes, rates, summary.mean, summary.se, out / "fig7_mean_size_"
                             "effect.png", model_sizes, model_mean,
                             "the chains model" if structure else "fitted model (Eq. 9)")
    entries.append(("Mean size effect (Fig. 7)", "fig7_mean_size_effect.png",
                    "Simulated means (±2 standard errors) and the model's "
                    + ("curves (chains structure)." if structure else "Eq. (9) curves.")
                    + ("" if model_mean is not None else " No model available.")))

    # Figs. 8 and 9 -- fitted parameters against rate
    if structure:
        for title in ("RVE size against strain rate (Fig. 8)",
                      "Static-RVE statistics against strain rate (Fig. 9)"):
            entries.append((title, None, "the model has the chains structure, which has no "
                                         "RVE size or RVE statistics per rate (its rate effect "
                                         "is the chain length l_d, in the fit report)"))
    elif doc is not None:
        rf = doc["rate_functions"]
        st = doc["static_rve"]
        r_tab = np.asarray(rf["rate"], float)
        l0 = np.asarray(rf["l0"], float)
        big = l0 >= 0.999 * L_INF
        log_se, held = None, {}
        if fit_report and len(fit_report.get("rates", [])) == r_tab.size:
            rows = fit_report["rates"]
            params = [list(r["parameters"].values()) for r in rows]   # slot order
            log_se = [np.nan if p[0].get("relative_se") is None else p[0]["relative_se"]
                      for p in params]
            for k, key in enumerate(("l0", "m", "p_gr", "mu", "delta")):
                held[key] = np.array([p[k].get("status") == "fixed" for p in params])
        figures.rve_size(r_tab, l0, out / "fig8_rve_size.png", float(sizes.max()), big, log_se)
        entries.append(("RVE size against strain rate (Fig. 8)", "fig8_rve_size.png",
                        "Fitted l₀(ε̇); triangles: every specimen is smaller than the RVE, "
                        "l₀ set very large as in the paper."))
        figures.rve_statistics(r_tab, st["m"] * np.asarray(rf["f"]),
                               st["p_gr"] * np.asarray(rf["g"]), st["mu"] * np.asarray(rf["p"]),
                               st["delta"] * np.asarray(rf["q"]), out / "fig9_rve_statistics.png",
                               held)
        entries.append(("Static-RVE statistics against strain rate (Fig. 9)",
                        "fig9_rve_statistics.png",
                        "m = m₀f, P_gr = P_gr0 g, μ_G = μ_G0 p, δ_G = δ_G0 q of one fibre; "
                        "open symbols: fixed, not estimated (e.g. the tail where it is too "
                        "short to be determined, or q where l₀ → ∞)."))
    else:
        for title in ("RVE size against strain rate (Fig. 8)",
                      "Static-RVE statistics against strain rate (Fig. 9)"):
            entries.append((title, None, "no model"))

    # Fig. 10 -- std size effect, predicted, with the asymptotes
    weib = None
    high = {}
    if doc is not None and not structure:
        from ratescale.stats import asymptotes
        from ratescale.stats.grafted import GraftedGaussWeibull

        st = doc["static_rve"]
        g0 = GraftedGaussWeibull(m=st["m"], p_gr=st["p_gr"], mu=st["mu"], delta=st["delta"])
        weib = asymptotes.weibull_std(model_sizes, l0=st["l0"], s0=g0.s0, m=st["m"])
        rf = doc["rate_functions"]
        for r in rates:
            k = np.flatnonzero(np.isclose(rf["rate"], r))
            if k.size and rf["l0"][k[0]] >= 0.999 * L_INF:
                high[r] = asymptotes.high_rate_std(model_sizes, l0s=st["l0"],
                                                   delta0=st["delta"], q=rf["q"][k[0]])
    figures.std_size_effect(sizes, rates, summary.std, out / "fig10_std_size_effect.png",
                            model_sizes, model_std, weib, high,
                            title=("Std size effect: simulations and the chains model, fitted "
                                   "to means and stds (Fig. 10)") if structure else None)
    entries.append(("Standard-deviation size effect (Fig. 10)", "fig10_std_size_effect.png",
                    "Simulated std of σ_N and the model's curves of the chains structure "
                    "(fitted to the means and stds jointly; no asymptotes of the paper's model)."
                    if structure else
                    "Simulated std of σ_N and the model's Eq. (10) curves, predicted from the "
                    "mean fits (not fitted); dashed: Eq. (26) Weibull asymptote at the lowest "
                    "rate; dotted: Eq. (27) ∝ 1/D at rates where l₀ → ∞."))

    # Rate effect on the mean per size
    model_rates = model_rate_mean = None
    if model_obj is not None:
        # The model at the simulated rates only: between table rates the model file
        # interpolates l0 linearly, which jumps to "very large" right after a finite value.
        model_rates = rates
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            model_rate_mean = np.array([[model_obj.mean(float(d), float(r)) for r in rates]
                                        for d in sizes])
    figures.rate_effect(sizes, rates, summary.mean, summary.se, out / "rate_effect.png",
                        model_rates, model_rate_mean)
    entries.append(("Rate effect on the mean strength", "rate_effect.png",
                    "Means (±2 SE) against rate per size; crosses joined by dashed lines: the "
                    "model at the simulated rates."))

    # Text outputs
    fit_md = None
    if fit_report is not None:
        if structure:
            from ratescale.stats.chains_model import record_markdown

            fit_md = record_markdown(fit_report)
        else:
            fit_md = markdown_from_report(fit_report)
        (out / "fit_report.md").write_text(fit_md, encoding="utf-8")
        (out / "fit_report.json").write_text(json.dumps(fit_report, indent=2) + "\n",
                                             encoding="utf-8")
    if doc is not None:
        (out / "model.json").write_text(json.dumps(doc, indent=2) + "\n", encoding="utf-8")
    index = out / "index.html"
    index.write_text(_page(store_description(store.spec, store.manifest, t), summary, entries,
                           fit_md, notes, doc is not None, str(store.path)),
                     encoding="utf-8")
    return index


def _damage_maps(store, sizes, rates, first_field, out, entries, notes) -> None:
    """Fig. 6: the mid-plane damage of the smallest and largest size at every rate."""
    spec = store.spec
    maps, mismatched = midplane_maps(sizes, rates, first_field, spec.thickness, spec.l_min)
    title = "Damage at peak load (Fig. 6)"
    if mismatched:
        notes.append("Fig. 6 leaves out " + ", ".join(f"D = {d * 1e6:g} µm at {r:g}/s"
                                                      for d, r in mismatched)
                     + ": the mesostructure generated again from the record's seed does not "
                     "have the stored facets (a store of another version)")
    if not maps:
        entries.append((title, None, "no stored realization's mesostructure could be "
                                     "generated again from its seed"))
        return
    figures.damage_maps(maps, out / "fig6_damage_maps.png")
    shown = " and ".join(f"{d * 1e6:g} µm" for d in sorted({mp["size"] for mp in maps}))
    entries.append((title, "fig6_damage_maps.png",
                    f"One realization of D = {shown} per rate: the facets cut by the "
                    "mid-plane x₃ = b/2, i.e. the cell walls in that plane, coloured by their "
                    "damage ω at peak load (darker: more damaged), as in the paper's Fig. 6. "
                    "The mesostructure is generated again from the record's seed."))
    final = [dict(mp, damage=mp["damage_final"],
                  damaged_fraction=mp["damaged_fraction_final"]) for mp in maps
             if "damage_final" in mp]
    if final:
        figures.damage_maps(final, out / "fig6_damage_final.png", when="at the end of the run")
        entries.append(("Damage at the end of the run (Fig. 6, after the peak)",
                        "fig6_damage_final.png",
                        "The same realizations and facets, coloured by their damage when the "
                        "run stopped: at low rates the localised band of the peak has become "
                        "one macroscopic crack, at high rates the damage stays spread over the "
                        "specimen."))


_KEPT = {"first": "realization 0 of each cell", "all": "every realization",
         "none": "no realization"}


def _values(values, unit: str, scale: float = 1.0) -> str:
    return ", ".join(f"{v * scale:g}" for v in values) + f" {unit}"


def _when(iso: str | None) -> str:
    """ISO 8601 (as in the manifest) as "YYYY-MM-DD HH:MM UTC"."""
    from datetime import datetime, timezone

    try:
        t = datetime.fromisoformat(str(iso))
    except ValueError:
        return str(iso)
    if t.tzinfo is None:  # the store writes UTC
        t = t.replace(tzinfo=timezone.utc)
    return t.astimezone(timezone.utc).strftime("%Y-%m-%d %H:%M UTC")


def _duration(seconds: float) -> str:
    if seconds < 120:
        return f"{seconds:.0f} s"
    return f"{seconds / 60:.0f} min" if seconds < 7200 else f"{seconds / 3600:.1f} h"


def store_description(spec, manifest: dict, table: dict) -> list[str]:
    """Sentences saying what a store holds: its cells, realizations, writer and dates.

    Parameters
    ----------
    spec : CampaignSpec
    manifest : dict
        The store's ``manifest.json``.
    table : dict
        :meth:`Store.table` (one row per recorded task).
    """
    status = np.asarray(table["status"]).astype(str)
    n_cells = len(spec.sizes) * len(spec.rates)
    done = int(np.sum(status == "done"))
    failed = int(np.sum(status == "failed"))
    per_cell = np.zeros((len(spec.sizes), len(spec.rates)), int)
    np.add.at(per_cell, (np.asarray(table["size_index"])[status == "done"],
                         np.asarray(table["rate_index"])[status == "done"]), 1)
    complete = int(np.sum(per_cell >= spec.realizations))
    runs = manifest.get("runs") or []
    wall = sum(float(r.get("wall_s") or 0.0) for r in runs)
    return [
        f"Campaign “{spec.name}”: {len(spec.sizes)} sizes D = {_values(spec.sizes, 'µm', 1e6)}"
        f" × {len(spec.rates)} strain rates {_values(spec.rates, '/s')} = {n_cells} cells, "
        f"{spec.realizations} realizations per cell planned ({spec.n_tasks} simulations); "
        f"specimens D × D × {spec.thickness * 1e6:g} µm, l_min = {spec.l_min * 1e6:g} µm.",
        f"Recorded: {done} realizations done ({per_cell.min()}–{per_cell.max()} per cell, "
        f"{complete} of {n_cells} cells complete), {failed} failed; facet fields kept for "
        f"{_KEPT.get(spec.keep_fields, spec.keep_fields)}.",
        f"Written by ratescale {manifest.get('package_version', '?')}; created "
        f"{_when(manifest.get('created_utc'))}, last updated "
        f"{_when(manifest.get('updated_utc'))}; {len(runs)} campaign "
        f"run{'s' if len(runs) != 1 else ''}, "
        f"{_duration(wall)} of wall time in all.",
    ]


def _page(about, summary, entries, fit_md, notes, has_model, store_path) -> str:
    rows = []
    for i, r in enumerate(summary.rates):
        for j, d in enumerate(summary.sizes):
            n = summary.count[i, j]
            if n:
                m, s = summary.mean[i, j], summary.std[i, j]
                rows.append(f"<tr><td>{d * 1e6:g}</td><td>{r:g}</td><td>{n}</td>"
                            f"<td>{m / 1e6:.4g}</td><td>{s / 1e6:.3g}</td>"
                            f"<td>{s / m:.3f}</td></tr>")
    toc = "".join(f'<li><a href="#fig{k}">{html.escape(t)}</a></li>'
                  for k, (t, _, _) in enumerate(entries))
    body = []
    for k, (title, file, caption) in enumerate(entries):
        body.append(f'<h2 id="fig{k}">{html.escape(title)}</h2>')
        if file:
            body.append(f'<a href="{file}"><img src="{file}" alt="{html.escape(title)}"></a>')
            body.append(f"<p class=cap>{html.escape(caption)}</p>")
        else:
            body.append(f"<p class=missing>Not drawn: {html.escape(caption)}.</p>")
    links = ""
    if fit_md is not None:
        links += '<a href="fit_report.md">fit_report.md</a> · <a href="fit_report.json">' \
                 'fit_report.json</a>'
    if has_model:
        links += ' · <a href="model.json">model.json</a>'
    notes_html = "".join(f"<li>{html.escape(n)}</li>" for n in notes)
    about_html = "".join(f"<li>{html.escape(a)}</li>" for a in about)
    return f"""<!DOCTYPE html>
<html lang="en"><head><meta charset="utf-8">
<title>ratescale report</title>
<style>
body {{ font-family: sans-serif; max-width: 1100px; margin: 2em auto; line-height: 1.4; }}
img {{ max-width: 100%; border: 1px solid #ddd; }}
table {{ border-collapse: collapse; font-size: 0.85em; margin: 0.5em 0 1.5em; }}
td, th {{ border: 1px solid #ccc; padding: 2px 6px; text-align: right; }}
td:last-child {{ text-align: left; }}
.cap {{ color: #444; font-size: 0.9em; }} .missing {{ color: #a33; }}
</style></head><body>
<h1>ratescale report</h1>
<p>Store: <code>{html.escape(store_path)}</code></p>
<ul class=about>{about_html}</ul>
{f"<ul class=notes>{notes_html}</ul>" if notes_html else ""}
<h2>Contents</h2><ol>{toc}<li><a href="#summary">Summary table</a></li>
<li><a href="#fit">Fit report</a></li></ol>
{''.join(body)}
<h2 id="summary">Summary of the nominal strength per size and rate</h2>
<table><tr><th>D (µm)</th><th>rate (1/s)</th><th>n</th><th>mean (MPa)</th><th>std (MPa)</th>
<th>CoV</th></tr>{''.join(rows)}</table>
<h2 id="fit">Fit report</h2>
<p>{links}</p>
{_markdown_to_html(fit_md) if fit_md else '<p class=missing>No model.</p>'}
</body></html>
"""
