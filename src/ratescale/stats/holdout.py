"""Does a calibration extrapolate? Fit on some sizes, predict the others, compare.

:func:`held_out_check` splits a strength table (a campaign store's or a laboratory's) by
specimen size, calibrates the model on the training sizes exactly as ``ratescale fit`` does,
and compares its predictions at the test sizes with the strengths measured there, cell by
cell (rate, test size):

* the mean error, relative and in standard errors of the held-out cell mean;
* the std ratio (predicted / held-out);
* the 5 % and 1 % quantiles, empirical against predicted;
* whether the 95 % intervals of the predicted mean and std (the fit's parameter uncertainty,
  :mod:`ratescale.stats.uncertainty`) contain the held-out mean and std, and their half-widths.

:func:`held_out_check` judges the paper's model (``calibration="paper"``); the default
calibration, ``"chains"`` (:func:`ratescale.stats.joint_fit.held_out_calibrated`), is the
joint calibration of :mod:`ratescale.stats.joint_fit` (every rate at once, bundle-of-chains
structure), judged by the same cells; its intervals are those its model file gives
(parameter and, with three or more training sizes, model-form error) plus the held-out
cell's sampling error, with intervals for the 5 % and 1 % quantiles too.

Numerics only: the CLI (``ratescale holdout``) prints and writes.
"""

from __future__ import annotations

import dataclasses
import math
import warnings

import numpy as np

from ratescale.errors import InputError

#: Sizes (and rates) closer than this (relative) are the same (:func:`same_value`).
_SAME = 1e-9
EMPIRICAL_PF = (0.05, 0.01)
#: The calibrations the held-out check can judge: the joint one (the default of fit, predict
#: and holdout since the held-out comparison, docs/decisions/calibration.md) and the paper's
#: sequential fit.
CALIBRATIONS = ("chains", "paper")
DEFAULT_CALIBRATION = "chains"


@dataclasses.dataclass(frozen=True)
class HeldOutCell:
    """One held-out (rate, size) cell: what was measured there and what the model says."""

    rate_per_s: float
    size_m: float
    count: int
    mean_pa: float
    mean_se_pa: float
    std_pa: float
    quantiles_pa: dict           # {pf: empirical quantile}
    predicted_mean_pa: float
    predicted_std_pa: float
    predicted_quantiles_pa: dict  # {pf: model quantile}
    mean_interval_pa: tuple | None  # (low, high) or None where the model gives none
    std_interval_pa: tuple | None
    quantile_intervals_pa: dict | None = None  # {pf: (low, high)} where the model gives them

    @property
    def quantiles_covered(self) -> dict | None:
        """{pf: whether the interval contains the empirical quantile}, None without."""
        if not self.quantile_intervals_pa:
            return None
        return {p: _inside(self.quantiles_pa[p], iv)
                for p, iv in self.quantile_intervals_pa.items() if p in self.quantiles_pa}

    @property
    def mean_error(self) -> float:
        """(predicted − held-out) / held-out mean."""
        return self.predicted_mean_pa / self.mean_pa - 1.0

    @property
    def mean_error_se(self) -> float:
        """(predicted − held-out mean) in standard errors of the held-out mean."""
        return (self.predicted_mean_pa - self.mean_pa) / self.mean_se_pa

    @property
    def std_ratio(self) -> float:
        return self.predicted_std_pa / self.std_pa

    @property
    def mean_covered(self) -> bool | None:
        return _inside(self.mean_pa, self.mean_interval_pa)

    @property
    def std_covered(self) -> bool | None:
        return _inside(self.std_pa, self.std_interval_pa)

    @property
    def mean_half_width(self) -> float:
        """Half-width of the mean's interval relative to the predicted mean (NaN: none)."""
        return _half_width(self.mean_interval_pa, self.predicted_mean_pa)

    @property
    def std_half_width(self) -> float:
        return _half_width(self.std_interval_pa, self.predicted_std_pa)

    def to_dict(self) -> dict:
        out = dataclasses.asdict(self)
        out["quantiles_pa"] = {f"{p:g}": v for p, v in self.quantiles_pa.items()}
        out["predicted_quantiles_pa"] = {f"{p:g}": v
                                         for p, v in self.predicted_quantiles_pa.items()}
        if self.quantile_intervals_pa is not None:
            out["quantile_intervals_pa"] = {f"{p:g}": list(v)
                                            for p, v in self.quantile_intervals_pa.items()}
            out["quantiles_covered"] = {f"{p:g}": v for p, v in self.quantiles_covered.items()}
        else:
            out.pop("quantile_intervals_pa")
        for name in ("mean_error", "mean_error_se", "std_ratio", "mean_covered", "std_covered",
                     "mean_half_width", "std_half_width"):
            value = getattr(self, name)
            out[name] = None if isinstance(value, float) and math.isnan(value) else value
        return out


def _inside(value: float, interval) -> bool | None:
    if interval is None:
        return None
    return bool(interval[0] <= value <= interval[1])


def _half_width(interval, centre: float) -> float:
    if interval is None:
        return float("nan")
    return 0.5 * (interval[1] - interval[0]) / centre


@dataclasses.dataclass(frozen=True)
class HeldOutCheck:
    """The held-out comparison: the sizes on each side, the model's parameter source, cells."""

    train_sizes_m: tuple
    test_sizes_m: tuple
    parameters: str
    cells: tuple  # of HeldOutCell
    #: The model file (its JSON document) the predictions came from, where the calibration
    #: writes one of its own (the joint calibrations); None for the paper's fit, judged
    #: through its parameter sets. Left out of ``to_dict``: the cells are the comparison.
    model: dict | None = dataclasses.field(default=None, compare=False, repr=False)

    def summary(self) -> dict:
        """Worst |mean error|, the std ratio's range, the intervals' coverage and half-width."""
        cells = self.cells
        covered = [c.mean_covered for c in cells] + [c.std_covered for c in cells]
        judged = [v for v in covered if v is not None]
        widths = [c.mean_half_width for c in cells if not math.isnan(c.mean_half_width)]
        worst = max(cells, key=lambda c: abs(c.mean_error))
        ratios = [c.std_ratio for c in cells]
        return {"cells": len(cells),
                "worst_mean_error": worst.mean_error,
                "worst_mean_error_at": {"rate_per_s": worst.rate_per_s,
                                        "size_m": worst.size_m},
                "worst_mean_error_se": max(abs(c.mean_error_se) for c in cells),
                "std_ratio_min": min(ratios), "std_ratio_max": max(ratios),
                "intervals_containing": sum(judged), "intervals_judged": len(judged),
                "mean_half_width": float(np.mean(widths)) if widths else None}

    def to_dict(self) -> dict:
        return {"train_sizes_m": list(self.train_sizes_m),
                "test_sizes_m": list(self.test_sizes_m), "parameters": self.parameters,
                "summary": self.summary(), "cells": [c.to_dict() for c in self.cells]}


def same_value(values: np.ndarray, value: float) -> np.ndarray:
    """Where ``values`` equal ``value`` to the relative tolerance of a table's cells (sizes
    and rates read back from files carry rounding)."""
    return np.abs(np.asarray(values, float) - value) <= _SAME * value


def rows_of_sizes(sizes: np.ndarray, wanted, what: str) -> np.ndarray:
    """Boolean mask of the rows whose size is one of ``wanted``; each wanted size must occur."""
    mask = np.zeros(sizes.shape, bool)
    have = np.unique(sizes)
    for size in wanted:
        hit = same_value(sizes, size)
        if not hit.any():
            raise InputError(f"{what} size {size * 1e6:g} um is not in the data (sizes: "
                             f"{', '.join(f'{s * 1e6:g}' for s in have)} um)")
        mask |= hit
    return mask


def split_by_size(table, train_sizes, test_sizes=None):
    """(training table, test table, train sizes, test sizes): ``test_sizes`` default to every
    size of the table that is not a training size. InputError when a side is empty, when a
    size is on both sides, or when a rate has fewer than two training sizes (no size effect to
    fit there)."""
    sizes = np.asarray(table.size_m, float)
    train = sorted({float(s) for s in train_sizes})
    if not train:
        raise InputError("the held-out check needs at least one training size")
    train_mask = rows_of_sizes(sizes, train, "training")
    if test_sizes is None:
        test = sorted({float(s) for s in np.unique(sizes[~train_mask])})
    else:
        test = sorted({float(s) for s in test_sizes})
    if not test:
        raise InputError("the held-out check needs at least one test size: every size of the "
                         "data is a training size")
    test_mask = rows_of_sizes(sizes, test, "test")
    if (train_mask & test_mask).any():
        raise InputError("a size is both a training and a test size")
    rates = np.asarray(table.rate_per_s, float)
    for rate in np.unique(rates[test_mask]):
        at = train_mask & same_value(rates, rate)
        n_sizes = np.unique(sizes[at]).size
        if n_sizes < 2:
            raise InputError(f"at {rate:g}/s the training data have {n_sizes} size"
                             f"{'' if n_sizes == 1 else 's'}: a size effect needs at least 2")
    return table.subset(train_mask), table.subset(test_mask), tuple(train), tuple(test)


def _cell_statistics(strength: np.ndarray, censored: np.ndarray):
    broken = strength[~censored]
    if broken.size < 2:
        return None
    n = broken.size
    std = float(np.std(broken, ddof=1))
    quantiles = {p: float(np.quantile(broken, p)) for p in EMPIRICAL_PF}
    return n, float(np.mean(broken)), std / math.sqrt(n), std, quantiles


def held_out_check(table, train_sizes, test_sizes=None, options=None, parameters: str = "auto",
                   rng: np.random.Generator | None = None, progress=None) -> HeldOutCheck:
    """Calibrate on ``train_sizes`` (m), compare with the rows at ``test_sizes`` (m).

    ``options`` (:class:`ratescale.stats.fit_options.FitOptions`) and ``parameters`` ("auto",
    "mean", "ml") are those of ``ratescale fit``; the intervals come from the fit's parameter
    draws where the maximum-likelihood fit ran. A test cell with fewer than two broken
    specimens is left out.
    """
    return held_out_checks(table, train_sizes, test_sizes, options, (parameters,), rng,
                           progress)[0]


def held_out_checks(table, train_sizes, test_sizes=None, options=None,
                    parameters=("mean", "ml"), rng: np.random.Generator | None = None,
                    progress=None) -> list[HeldOutCheck]:
    """:func:`held_out_check` for several parameter sources of one fit (it runs once)."""
    from ratescale.stats.calibrate import fit_table
    from ratescale.stats.fit_options import FitOptions

    train, test, train_sizes, test_sizes = split_by_size(table, train_sizes, test_sizes)
    options = FitOptions() if options is None else options
    rng = np.random.default_rng(0) if rng is None else rng
    result = fit_table(train, options, rng=rng, progress=progress)
    return [compare(result, test, source, train_sizes, test_sizes) for source in parameters]


def compare(result, test, parameters: str, train_sizes=(), test_sizes=()) -> HeldOutCheck:
    """The cells of the table ``test`` against the model of the fit ``result``
    (:class:`~ratescale.stats.fit_result.FitResult`) with its ``parameters`` source."""
    from ratescale.stats.model_file import model_from_dict
    from ratescale.stats.uncertainty import draws_of, prediction_intervals

    doc = result.model_dict(parameters)
    model = model_from_dict(doc, source="held-out fit")
    draws = draws_of(doc, "held-out fit")
    cells = []
    rates = np.asarray(test.rate_per_s, float)
    sizes = np.asarray(test.size_m, float)
    for rate in np.unique(rates):
        for size in np.unique(sizes[rates == rate]):
            at = (rates == rate) & (sizes == size)
            stats = _cell_statistics(np.asarray(test.strength_pa)[at], test.censored[at])
            if stats is None:
                continue
            cells.append(_cell(model, draws, float(size), float(rate), stats,
                               prediction_intervals))
    if not cells:
        raise InputError("no test cell has two broken specimens to compare with")
    test_sizes = tuple(test_sizes) or tuple(float(s) for s in np.unique(sizes))
    return HeldOutCheck(train_sizes_m=tuple(train_sizes), test_sizes_m=test_sizes,
                        parameters=result.parameter_source(parameters), cells=tuple(cells))


def _cell(model, draws, size, rate, stats, prediction_intervals) -> HeldOutCell:
    n, mean, se, std, quantiles = stats
    from ratescale.stats.weakest_link import ExtrapolationWarning

    with warnings.catch_warnings():
        warnings.simplefilter("ignore", ExtrapolationWarning)
        strength = model.strength(size=size, rate=rate)
        predicted = {p: float(strength.ppf(p)) for p in EMPIRICAL_PF}
        mean_iv = std_iv = None
        if draws is not None:
            iv = prediction_intervals(model, draws, size, rate, ())
            if bool(np.asarray(iv.supported)):
                mean_iv = tuple(float(v) for v in np.asarray(iv.mean).reshape(2))
                std_iv = tuple(float(v) for v in np.asarray(iv.std).reshape(2))
    return HeldOutCell(rate_per_s=rate, size_m=size, count=n, mean_pa=mean, mean_se_pa=se,
                       std_pa=std, quantiles_pa=quantiles,
                       predicted_mean_pa=float(strength.mean()),
                       predicted_std_pa=float(strength.std()),
                       predicted_quantiles_pa=predicted, mean_interval_pa=mean_iv,
                       std_interval_pa=std_iv)
