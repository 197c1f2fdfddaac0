"""One prediction of the model as plain data: moments, design quantiles, their intervals.

:func:`point_prediction` is what ``ratescale predict --size --rate`` prints and what
:func:`ratescale.predict` returns: a JSON-ready dict at one (D, ε̇). A number the model cannot
give in double precision is an :class:`~ratescale.errors.InputError` naming the point, never a
NaN. Numerics only (no printing).
"""

from __future__ import annotations


def pf_key(p: float) -> str:
    """The key of a failure probability in the ``quantiles`` maps: ``%g``."""
    return f"{p:g}"


def check_finite(model, sizes, rates, values: dict) -> None:
    """InputError at the first (size, rate) where a prediction is not a finite number, or
    where the mean strength underflows to 0: the model cannot give that number in double
    precision. One line naming the point and the RVE there, instead of a NaN printed."""
    import warnings

    import numpy as np

    from ratescale.errors import InputError

    d, r = np.broadcast_arrays(np.asarray(sizes, float), np.asarray(rates, float))
    for name, value in values.items():
        a = np.broadcast_to(np.asarray(value, float), d.shape).ravel()
        bad = ~np.isfinite(a) | ((a <= 0) if name == "mean" else (a < 0))
        if not bad.any():
            continue
        k = int(np.flatnonzero(bad)[0])
        size, rate = float(d.ravel()[k]), float(r.ravel()[k])
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            par = model.rve_parameters(size, rate)
        why = "underflows to 0" if np.isfinite(a[k]) else "is not a finite number"
        raise InputError(
            f"no finite prediction at D = {size:g} m, {rate:g}/s: the {name} {why}; the model "
            f"cannot represent this size at this rate in double precision (RVE there: n = "
            f"{float(par.n):.4g}, m = {float(par.m):.4g}, ln P_gr = {float(par.log_p_gr):.4g}, "
            f"mu_G = {float(par.mu):.4g} Pa, delta_G = {float(par.delta):.4g} Pa)")


def interval_pair(band) -> list | None:
    """[low, high] for JSON, None where there is no interval."""
    import numpy as np

    lo, hi = (float(v) for v in np.asarray(band).reshape(2))
    return None if not (np.isfinite(lo) and np.isfinite(hi)) else [lo, hi]


def interval_record(iv, index=()) -> dict | None:
    """The JSON record of the intervals at one grid index, None where there is none."""
    import numpy as np

    if iv is None or not bool(np.asarray(iv.supported)[index]):
        return None
    out = {"confidence": iv.confidence, "method": iv.method, "draws": iv.count or None,
           "mean_pa": interval_pair(iv.mean[index]), "std_pa": interval_pair(iv.std[index]),
           "quantiles": {pf_key(p): interval_pair(b[index]) for p, b in iv.quantiles.items()}}
    if getattr(iv, "about", None):      # the joint calibration's intervals say what they hold
        out["about"] = iv.about
    return out


def point_prediction(model, size: float, rate: float, pfs: list[float], draws=None,
                     calibrated=None, warn=None) -> dict:
    """The JSON-ready summary of one (D, ε̇): moments, quantiles, their confidence intervals
    (where ``draws`` are given), RVE parameters, and where the point lies outside the
    ``calibrated`` range (:class:`ratescale.stats.model_file.CalibratedRange`) by how much.
    ``warn(text)`` gets the reason where the draws give no interval (a rate outside the data)."""
    import math

    from ratescale.errors import InputError
    from ratescale.stats.model_file import extrapolation, range_ratio
    from ratescale.stats.uncertainty import prediction_intervals

    s = model.strength(size=size, rate=rate)
    mean, std = s.mean(), s.std()
    quantiles = {pf_key(p): float(s.ppf(p)) for p in pfs}
    check_finite(model, size, rate, {"mean": mean, "std": std,
                                      **{f"quantile at P_f = {k}": v
                                         for k, v in quantiles.items()}})
    iv = None if draws is None else prediction_intervals(model, draws, size, rate, pfs)
    if iv is not None and iv.reason and warn is not None:
        warn(iv.reason)
    if draws is None and not getattr(model, "has_rve", True):
        note = (f"the {getattr(model, 'structure_name', 'joint')} structure's model file has no "
                "uncertainty record (not written by ratescale fit): no intervals")
    elif draws is None:
        note = "the model file has no uncertainty record (not written by ratescale fit with " \
               "its maximum-likelihood fit): no intervals"
    else:
        note = iv.reason
        lo, hi = draws.data_sizes
        if range_ratio(size, lo, hi) != 1.0:
            holds = ("the parameters the data do not determine" if getattr(model, "has_rve", True)
                     else "the model-form error measured out of sample, grown with the distance"
                     if size > hi and getattr(draws, "model_form", None) is not None
                     else "the parameter uncertainty only")
            note = ((note + "; ") if note else "") + (
                f"D = {size * 1e6:.6g} um lies outside the tested sizes "
                f"({lo * 1e6:.4g}-{hi * 1e6:.4g} um): the prediction extrapolates the model, "
                f"and the interval includes {holds}")
    outside = extrapolation(calibrated, [size], [rate])
    if outside is not None:
        outside = {"size_ratio": outside["size_ratio"][0],
                   "rate_ratio": outside["rate_ratio"][0], "note": outside["note"]}
    rep = {
        "size_m": size,
        "rate_per_s": rate,
        "mean_pa": mean,
        "std_pa": std,
        "cov": std / mean,
        "quantiles": quantiles,
        "n": s.n,
        "n_b": s.n_b,
        "n_f": s.n_f,
        "l0_m": s.l0,
        "m": s.m,
        "p_gr": s.p_gr,
        "log_p_gr": s.log_p_gr,
        "mu_pa": s.mu,
        "delta_pa": s.delta,
        "bundle_count": model.bundle_count,
        "tail": model.tail,
        "intervals": interval_record(iv),
        "intervals_note": note,
        "calibrated_range": None if calibrated is None else calibrated.to_dict(),
        "extrapolation": outside,
    }
    for key, value in rep.items():  # the last guard: nothing printed is a NaN or an infinity
        if isinstance(value, float) and not math.isfinite(value):
            raise InputError(f"no finite prediction at D = {size:g} m, {rate:g}/s: {key} is "
                             "not a finite number")
    return rep
