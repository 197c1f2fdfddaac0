"""CLI: ``ratescale predict`` — strength statistics of a calibrated model.

One point::

    ratescale predict --model model.json --size 100um --rate 1e4 --pf 1e-6 [--json]

Size-effect curves (table, optional log–log figure, optional JSON)::

    ratescale predict --model model.json --sizes 50um:10mm --rates 1,1e4,1e5 --plot curves.png

Without ``--model`` the bundled, illustrative AlN example model is used (and said so on
stderr). A model written by ``ratescale fit`` carries the uncertainty of the fit (the default
chains structure: its parameter covariance and the model-form error measured out of sample;
``--structure paper`` with its maximum-likelihood fit: parameter draws); then the mean, std
and design quantiles come with their 95 % intervals (:mod:`ratescale.stats.uncertainty`) in
the table, the JSON and the figure.
A prediction outside the sizes or rates the model was calibrated on (recorded by ``ratescale
fit`` in the model file) says so and by how much: a ``note:`` line, ``extrapolation`` in the
JSON (:func:`ratescale.stats.model_file.extrapolation`). A number the model cannot give in
double precision is a one-line error, never a NaN. Parsing only; the numbers come from
:mod:`ratescale.stats`.
"""

from __future__ import annotations

import json
import sys
from typing import Optional

import typer

DEFAULT_PF = (1e-6, 1e-3)
#: Most (size, rate) points of one grid of curves (each list holds at most
#: ratescale.units.MAX_LIST_VALUES = 10 000): about 1 GB and a few seconds of work.
MAX_GRID_POINTS = 20_000
#: Smallest --pf: the smallest normal double. Below it the probability itself has lost digits
#: (1e-320 reads back as 9.99989e-321).
PF_MIN = sys.float_info.min
# Notes and warnings for stderr, held until the command has succeeded: a run that fails prints
# its one error line only.
_PENDING: list[str] = []


def _stderr(line: str) -> None:
    _PENDING.append(line)


def _flush_stderr() -> None:
    for line in _PENDING:
        typer.echo(line, err=True)
    _PENDING.clear()


def _probability_list(values: list[str] | None) -> list[float]:
    """The --pf values, each once; the default where the option is not given. An option that
    names no probability (``--pf ""``, ``--pf ,``) is an error, not the default."""
    from ratescale.errors import InputError
    from ratescale.stats.prediction import pf_key

    out, seen = [], {}
    for text in values or []:
        found = False
        for part in str(text).split(","):
            if not part.strip():
                continue
            try:
                p = float(part)
            except ValueError:
                raise InputError(f"--pf {part!r} is not a number; allowed: 0 < pf < 1") from None
            if not (0.0 < p < 1.0):
                raise InputError(f"--pf {part!r} is outside the allowed range 0 < pf < 1")
            if p < PF_MIN:
                raise InputError(f"--pf {part!r} is below the smallest normal double "
                                 f"({PF_MIN:.4g}), where it has lost its digits; allowed: "
                                 f"{PF_MIN:.4g} <= pf < 1")
            key = pf_key(p)
            if key in seen:
                same = (f"{part.strip()!r} is given twice" if seen[key] == part.strip()
                        else f"{part.strip()!r} repeats {seen[key]!r}")
                raise InputError(f"--pf {same} (both {key}); "
                                 "give each probability once")
            seen[key] = part.strip()
            out.append(p)
            found = True
        if not found:
            raise InputError(f"--pf {text!r} names no probability; give e.g. --pf 1e-6")
    return out or list(DEFAULT_PF)


def _load(model_path: str | None):
    """(model, its name, its parameter draws or None, its calibrated range or None)."""
    from ratescale.errors import ModelFileError, RatescaleError
    from ratescale.stats import example_model
    from ratescale.stats.model_file import calibrated_range, load_document, model_from_dict
    from ratescale.stats.uncertainty import draws_of

    if model_path is None:
        _stderr("ratescale: note: no --model given; using the bundled ILLUSTRATIVE AlN "
                "example model")
        return example_model(), "example:aln_example_model.json", None, None
    doc = load_document(model_path)
    source = f"model file {model_path!r}"
    try:
        draws = draws_of(doc, source)
    except RatescaleError:
        raise
    except (TypeError, ValueError, KeyError, AttributeError, OverflowError) as err:
        # A hand-edited record the reader does not catch itself (a count that is text).
        raise ModelFileError(f"{source}: the uncertainty record is malformed "
                             f"({type(err).__name__}: {err})") from None
    return (model_from_dict(doc, source=source), model_path, draws,
            calibrated_range(doc, source))


def _intervals(model, draws, sizes, rates, pfs):
    """PredictionIntervals, or None without draws; a rate beyond the data warns once."""
    if draws is None:
        return None
    from ratescale.stats.uncertainty import prediction_intervals

    iv = prediction_intervals(model, draws, sizes, rates, pfs)
    if iv.reason:
        _stderr(f"ratescale: warning: {iv.reason}")
    return iv


def _with_warnings(fn):
    """Run fn, keeping each warning (e.g. rates beyond the table) as one stderr line."""
    import warnings

    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        result = fn()
    seen = set()
    for w in caught:
        text = str(w.message)
        if text not in seen:
            seen.add(text)
            _stderr(f"ratescale: warning: {text}")
    return result


def _with_interval(text: str, band) -> str:
    """A table line, with its [low, high] in MPa where there is an interval."""
    if band is None:
        return text
    return f"{text:<30} [{band[0] * 1e-6:.5g}, {band[1] * 1e-6:.5g}]"


def _print_point(rep: dict, source: str) -> None:
    mpa = 1e-6
    iv = rep.get("intervals") or {}
    q_iv = iv.get("quantiles", {})
    lines = [
        f"model            {source}",
        f"size D           {rep['size_m'] * 1e6:.6g} um",
        f"strain rate      {rep['rate_per_s']:.6g} /s",
        _with_interval(f"mean strength    {rep['mean_pa'] * mpa:.6g} MPa", iv.get("mean_pa")),
        _with_interval(f"std              {rep['std_pa'] * mpa:.6g} MPa", iv.get("std_pa")),
        f"CoV              {rep['cov']:.4g}",
    ]
    for key, value in rep["quantiles"].items():
        lines.append(_with_interval(f"P_f = {key:<10} {value * mpa:.6g} MPa", q_iv.get(key)))
    if iv:
        where = iv.get("about") or f"from {iv['draws']} {iv['method']} draws of the fit"
        lines.append(f"intervals        [low, high] in MPa: {iv['confidence']:.0%} confidence, "
                     f"{where}")
    if rep.get("intervals_note"):
        lines.append(f"note             {rep['intervals_note']}")
    if rep.get("extrapolation"):
        lines.append(f"note: {rep['extrapolation']['note']}")
    if rep["n"] is None:  # a model without the paper's RVE (the chains structure)
        lines.append("RVE              none (the model's structure has no RVE parameters)")
        typer.echo("\n".join(lines))
        return
    p_gr = (f"{rep['p_gr']:.4g}" if rep["p_gr"] > 0
            else f"exp({rep['log_p_gr']:.6g}) (below the smallest double)")
    lines += [
        f"n = A/l0^2       {rep['n']:.6g}   (l0 = {rep['l0_m'] * 1e6:.6g} um)",
        f"n_b              {rep['n_b']:.6g}   (fibres {rep['n_f']})",
        f"m                {rep['m']:.6g}",
        f"p_gr             {p_gr}",
        f"mu_G             {rep['mu_pa'] * mpa:.6g} MPa",
        f"delta_G          {rep['delta_pa'] * mpa:.6g} MPa",
    ]
    typer.echo("\n".join(lines))


def _print_curves_with_intervals(sizes, rates, means, stds, quant, iv, source: str) -> None:
    """One line per (rate, size): mean, std and the first design quantile, each with its
    interval (blank where there is none)."""
    import numpy as np

    pf, q = quant

    def cell(v, band):
        b = "" if not np.all(np.isfinite(band)) else f"[{band[0] * 1e-6:.4g}, {band[1] * 1e-6:.4g}]"
        return f"{v * 1e-6:10.5g} {b:>20}"

    typer.echo(f"model {source}; strength in MPa, [low, high] the {iv.confidence:.0%} "
               f"interval {iv.description}")
    typer.echo(f"{'rate [1/s]':>10} {'D [um]':>10} | {'mean':>10} {'':>20} | {'std':>10} "
               f"{'':>20} | {'P_f=' + format(pf, 'g'):>10} {'':>20}")
    for j, r in enumerate(rates):
        for i, d in enumerate(sizes):
            typer.echo(f"{r:10g} {d * 1e6:10.5g} | {cell(means[i, j], iv.mean[i, j])} | "
                       f"{cell(stds[i, j], iv.std[i, j])} | "
                       f"{cell(q[i, j], iv.quantiles[pf][i, j])}")


def _print_curves(sizes, rates, means, stds, source: str) -> None:
    typer.echo(f"model {source}; mean and std of strength in MPa")
    typer.echo(f"{'':>10}" + "".join(f" | {'rate ' + format(r, 'g') + '/s':^21}" for r in rates))
    typer.echo(f"{'D [um]':>10}" + "".join(f" | {'mean':>10} {'std':>10}" for _ in rates))
    for i, d in enumerate(sizes):
        typer.echo(f"{d * 1e6:10.5g}" + "".join(
            f" | {means[i, j] * 1e-6:10.5g} {stds[i, j] * 1e-6:10.4g}" for j in range(len(rates))))


def predict(
    model: Optional[str] = typer.Option(
        None, "--model", help="Calibrated model JSON (ratescale-model/1). Default: the "
        "bundled illustrative AlN example."),
    size: Optional[str] = typer.Option(None, "--size", help="Specimen size D: 100um, 0.1mm, "
                                       "1e-4 (m)."),
    rate: Optional[str] = typer.Option(None, "--rate", help="Strain rate, 1/s (e.g. 1e4)."),
    sizes: Optional[str] = typer.Option(None, "--sizes", help="Sizes for curves: 50um:10mm "
                                        "(30 log-spaced), 50um:10mm:100, or 50um,100um; at "
                                        "most 10000 sizes, each once, and at most 20000 "
                                        "(size, rate) points in all."),
    rates: Optional[str] = typer.Option(None, "--rates", help="Rates for curves: 1,1e4,1e5; "
                                        "each once."),
    pf: Optional[list[str]] = typer.Option(None, "--pf", help="Failure probability of a design "
                                           "quantile, 2.2e-308 <= pf < 1; repeat or "
                                           "comma-separate, each once. Default 1e-6 and "
                                           "1e-3."),
    plot: Optional[str] = typer.Option(None, "--plot", help="Write the size-effect figure "
                                       "(PNG/PDF/SVG) of the curves: mean, std and the first "
                                       "--pf quantile, with confidence bands."),
    as_json: bool = typer.Option(False, "--json", help="Print one JSON object instead."),
) -> None:
    """Predict strength statistics: mean, std, CoV, design quantiles (with their confidence
    intervals where the model file carries the uncertainty of its fit) and RVE parameters.

    A prediction outside the sizes or rates the model was calibrated on gets a 'note:' line
    saying by how much ('extrapolation' in the JSON)."""
    import numpy as np

    from ratescale.errors import InputError
    from ratescale.stats.model_file import extrapolation
    from ratescale.stats.prediction import check_finite, interval_pair, pf_key, point_prediction
    from ratescale.units import parse_rate, parse_rate_list, parse_size, parse_size_list

    _PENDING.clear()
    if size is not None and sizes is not None:
        raise InputError("give either --size (one point) or --sizes (curves), not both")
    if size is None and sizes is None:
        raise InputError("give --size D (one point) or --sizes RANGE (size-effect curves)")
    if rate is not None and rates is not None:
        raise InputError("give either --rate or --rates, not both")
    if rate is None and rates is None:
        raise InputError("give --rate (1/s) or --rates R1,R2,...")
    pfs = _probability_list(pf)

    if size is not None:
        if rates is not None:
            raise InputError("--rates is for curves with --sizes; use --rate with --size")
        if plot is not None:
            raise InputError("--plot draws curves: use it with --sizes")
        d, r = parse_size(size), parse_rate(rate)
        m, source, draws, calibrated = _load(model)
        rep = _with_warnings(lambda: point_prediction(
            m, d, r, pfs, draws, calibrated,
            warn=lambda text: _stderr(f"ratescale: warning: {text}")))
        _flush_stderr()
        if as_json:
            typer.echo(json.dumps({"model": source, **rep}, allow_nan=False))
        else:
            _print_point(rep, source)
        return

    size_list = parse_size_list(sizes)
    rate_list = [parse_rate(rate)] if rate is not None else parse_rate_list(rates)
    if not size_list or not rate_list:
        raise InputError("--sizes and --rates need at least one value each")
    if len(size_list) * len(rate_list) > MAX_GRID_POINTS:
        raise InputError(f"{len(size_list)} sizes x {len(rate_list)} rates = "
                         f"{len(size_list) * len(rate_list)} points; at most "
                         f"{MAX_GRID_POINTS} (size, rate) points in one run")
    d = np.array(size_list)
    r = np.array(rate_list)
    if plot is not None:
        # Before loading and computing: a bad path must be the only line on stderr.
        from ratescale.report.figures_model import check_figure_path

        check_figure_path(plot)
    m, source, draws, calibrated = _load(model)
    # The quantiles only for what shows them (the plot, JSON, the table with intervals), under
    # the same warning handler as the moments (rates beyond the table warn once, as one line).
    need_quantiles = plot is not None or as_json or draws is not None

    def predictions():
        means, stds = m.mean_std(d[:, None], r[None, :])
        quant = ({p: m.quantile(d[:, None], r[None, :], p) for p in pfs} if need_quantiles
                 else {})
        check_finite(m, d[:, None], r[None, :],
                      {"mean": means, "std": stds,
                       **{f"quantile at P_f = {pf_key(p)}": q for p, q in quant.items()}})
        return means, stds, quant

    means, stds, quant = _with_warnings(predictions)
    iv = _intervals(m, draws, d[:, None], r[None, :], pfs)
    outside = extrapolation(calibrated, d, r)
    if plot is not None:
        from ratescale.report.figures_model import plot_size_effect

        tested = (draws.data_sizes if draws is not None
                  else None if calibrated is None else calibrated.sizes)
        out = plot_size_effect(d, r, means, stds, plot, title=source,
                               quantile=(pfs[0], quant[pfs[0]]), intervals=iv, tested=tested)
        _stderr(f"ratescale: wrote {out}")
    _flush_stderr()
    if as_json:
        curves = []
        for j in range(r.size):
            c = {"rate_per_s": float(r[j]), "mean_pa": means[:, j].tolist(),
                 "std_pa": stds[:, j].tolist(),
                 "quantiles": {pf_key(p): q[:, j].tolist() for p, q in quant.items()}}
            if iv is not None:
                c["intervals"] = ({"mean_pa": [interval_pair(b) for b in iv.mean[:, j]],
                                   "std_pa": [interval_pair(b) for b in iv.std[:, j]],
                                   "quantiles": {pf_key(p): [interval_pair(x) for x in b[:, j]]
                                                 for p, b in iv.quantiles.items()}}
                                  if iv.supported[0, j] else None)
            curves.append(c)
        doc = {"model": source, "sizes_m": d.tolist(), "rates_per_s": r.tolist(),
               "curves": curves}
        if iv is not None:
            doc["intervals"] = {"confidence": iv.confidence, "method": iv.method,
                                "draws": iv.count or None, "note": iv.reason}
            if iv.about:
                doc["intervals"]["about"] = iv.about
        doc["calibrated_range"] = None if calibrated is None else calibrated.to_dict()
        doc["extrapolation"] = outside
        typer.echo(json.dumps(doc, allow_nan=False))
        return
    if iv is not None:
        _print_curves_with_intervals(d, r, means, stds, (pfs[0], quant[pfs[0]]), iv, source)
    else:
        _print_curves(d, r, means, stds, source)
    if outside is not None:
        typer.echo(f"note: {outside['note']}")


def register(app: typer.Typer) -> None:
    """Add ``predict`` to the application."""
    app.command("predict")(predict)
