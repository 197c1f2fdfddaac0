"""From a fit to the calibrated model: its :class:`RateDependentWeakestLink` and model file.

:func:`model_from_fit` builds the model from the fitted parameters per rate (the static set
and the rate functions l0, f, g, p, q); :func:`fit_records` gives the records a fitted model
file carries beside it (``fit``: the fit report; ``uncertainty``: the parameter draws of the
prediction intervals, where the ML fit ran); :func:`model_document` is the whole
``ratescale-model/1`` document. The document itself is laid out by one function,
:func:`ratescale.stats.model_file.model_to_dict`, and written by one,
:func:`ratescale.stats.model_file.save_model`. No file I/O here.
"""

from __future__ import annotations

from ratescale.stats import fit_report
from ratescale.stats.model_file import model_to_dict
from ratescale.stats.parameter_space import RATE_NAMES, model_values
from ratescale.stats.uncertainty import ParameterDraws
from ratescale.stats.weakest_link import RateDependentWeakestLink, RateFunctions, StaticRVE


def model_from_fit(result, source: str = "auto") -> RateDependentWeakestLink:
    """The calibrated model of a :class:`~ratescale.stats.fit_result.FitResult`.

    ``source``: "mean" (the paper's mean-curve fit), "ml" (maximum likelihood) or "auto"
    (:meth:`~ratescale.stats.fit_result.FitResult.parameter_source`).
    """
    ps = result.parameter_sets(result.parameter_source(source))
    s = ps[0]
    static = StaticRVE(l0=float(s.l0), m=float(s.m), p_gr=float(s.p_gr), mu=float(s.mu),
                       delta=float(s.delta))
    values = [model_values(p, s, static=False) for p in ps]
    rate_functions = RateFunctions(rate=[float(r) for r in result.rates],
                                   **{k: [float(v[k]) for v in values] for k in RATE_NAMES})
    return RateDependentWeakestLink(static_rve=static, rate_functions=rate_functions,
                                    bundle_count=result.options.bundle_count, tail="power")


def fit_records(result, source: str = "auto", **provenance) -> dict:
    """``{"fit": ..., "uncertainty": ...}``, the records of a fitted model file.

    ``fit`` is the fit report (:func:`ratescale.stats.fit_report.report_dict`) with
    ``model_parameters_from`` (the resolved ``source``) and ``provenance`` (e.g.
    ``store=`` or ``table=``, the data's path); ``uncertainty`` the parameter draws of the ML
    fit, None where it did not run.
    """
    fit = fit_report.report_dict(result)
    fit["model_parameters_from"] = result.parameter_source(source)
    fit.update(provenance)
    ml = result.ml
    drawn = ml is not None and ml.draws is not None and len(ml.draws)
    return {"fit": fit,
            "uncertainty": ParameterDraws.from_fit(result).to_dict() if drawn else None}


def model_document(result, source: str = "auto", **provenance) -> dict:
    """The ``ratescale-model/1`` document of a fit, with its ``fit`` (and ``uncertainty``)
    record: what :func:`ratescale.stats.model_file.save_model` writes for it."""
    return model_to_dict(model_from_fit(result, source),
                         **fit_records(result, source, **provenance))
