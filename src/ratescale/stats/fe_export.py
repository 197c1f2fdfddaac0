"""Strength distribution of one finite element (Gauss point) per strain rate, as a table.

The paper's closing point: the input strength distribution of each Gauss point of a stochastic
finite-element model depends on the element size and on the strain rate. For an element of
size h (loaded area A = h**2, as for the square specimens of the calibration) and each rate,
the table lists P_f(sigma) of the calibrated rate-dependent weakest-link model, Eq. (1).

Each rate gets its own stress grid, placed at the probabilities Phi(z) for z uniform in
[-z_max, z_max] (default 6: P_f from 1e-9 to 1 - 1e-9), so that both tails are resolved
whatever the width of the distribution; a first row (0 Pa, 0) anchors the cdf. No file I/O
here: :meth:`FETable.to_csv` returns the text, the CLI writes it.

At most :data:`MAX_POINTS` stress points per rate and :data:`MAX_ROWS` rows in all. An element
size or rate outside the sizes and rates the model was calibrated on (the model document's
record, :func:`ratescale.stats.model_file.extrapolation`), or an element below the static RVE
size, is stated in :attr:`FETable.notes` and the header.
"""

from __future__ import annotations

import json
import warnings
from dataclasses import dataclass

import numpy as np
from scipy import special

from ratescale.errors import InputError

#: Most stress points per rate (``--points``), and most rows of a table in all.
MAX_POINTS = 10_000
MAX_ROWS = 1_000_000


@dataclass(frozen=True)
class FETable:
    """The exported table.

    Attributes
    ----------
    element_size : float
        Element size h (m); area h**2.
    rates : ndarray, shape (R,)
        Strain rates (1/s).
    stress : ndarray, shape (R, k)
        Stress grid per rate (Pa), increasing, first value 0.
    cdf : ndarray, shape (R, k)
        P_f at those stresses, increasing from 0 to 1 - Phi(-z_max).
    per_rate : tuple of dict
        n, n_b, m, p_gr, mu_pa, delta_pa, mean_pa, std_pa of the element at each rate.
    header : tuple of str
        Lines of the ``#`` header (model parameters, units, notes).
    notes : tuple of str
        What the user should know about this table: the element size or rates outside the
        calibrated range (and by how much), an element below the static RVE size. Also in the
        header, as ``note:`` lines.
    """

    element_size: float
    rates: np.ndarray
    stress: np.ndarray
    cdf: np.ndarray
    per_rate: tuple
    header: tuple
    notes: tuple = ()

    def to_csv(self) -> str:
        """CSV text: ``#`` header, then ``rate_per_s,stress_pa,cdf`` rows (long format)."""
        lines = [f"# {h}" for h in self.header]
        lines.append("rate_per_s,stress_pa,cdf")
        for r, s_row, c_row in zip(self.rates, self.stress, self.cdf):
            lines += [f"{r:.6g},{s:.9g},{c:.12g}" for s, c in zip(s_row, c_row)]
        return "\n".join(lines) + "\n"


def fe_table(model, element_size: float, rates, points: int = 121, z_max: float = 6.0,
             model_doc: dict | None = None, source: str = "model") -> FETable:
    """Tabulate the element strength cdf per rate.

    Parameters
    ----------
    model : ratescale.stats.RateDependentWeakestLink
        The calibrated model.
    element_size : float
        Element size h (m), > 0.
    rates : sequence of float
        Strain rates (1/s), > 0.
    points : int
        Stress points per rate besides the (0, 0) anchor (3 to :data:`MAX_POINTS`; at most
        :data:`MAX_ROWS` rows in all).
    z_max : float
        The grid spans P_f = Phi(-z_max) .. Phi(z_max).
    model_doc : dict, optional
        The model document, copied into the header (static set, rate functions, options).
    source : str
        Where the model came from, for the header.
    """
    if not (np.isfinite(element_size) and element_size > 0):
        raise InputError(f"element size {element_size!r} must be a positive length (m)")
    rates = np.atleast_1d(np.asarray(rates, dtype=float))
    if rates.size == 0 or np.any(~np.isfinite(rates) | (rates <= 0)):
        raise InputError(f"rates {rates.tolist()!r} must be one or more positive numbers (1/s)")
    if points < 3:
        raise InputError(f"points={points}: need at least 3 stress points per rate")
    if points > MAX_POINTS:
        raise InputError(f"points={points}: at most {MAX_POINTS} stress points per rate")
    if rates.size * (points + 1) > MAX_ROWS:
        raise InputError(f"{rates.size} rates x {points + 1} rows = {rates.size * (points + 1)} "
                         f"rows; at most {MAX_ROWS} in one table")
    z = np.linspace(-z_max, z_max, points)
    log_cdf = special.log_ndtr(z)
    log_sf = special.log_ndtr(-z)
    stresses, cdfs, per_rate, notes = [], [], [], []
    for rate in rates:
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always")
            s = model.strength(size=float(element_size), rate=float(rate))
        notes += [str(w.message) for w in caught]
        # ppf from whichever side is more accurate (the Weibull tail sits at low P_f).
        q = np.exp(log_cdf)
        x = np.where(z < 0, s.ppf(q), s.isf(np.exp(log_sf)))
        x = np.maximum.accumulate(x)
        c = s.cdf(x)
        if getattr(model, "has_rve", True):
            row = {"rate_per_s": float(rate), "n": float(s.n), "n_b": float(s.n_b),
                   "m": float(s.m), "p_gr": float(s.p_gr), "mu_pa": float(s.mu),
                   "delta_pa": float(s.delta), "mean_pa": float(s.mean()),
                   "std_pa": float(s.std())}
        else:   # the chains structure: a bundle of chains of static RVEs (its own numbers)
            row = {"rate_per_s": float(rate), "chain_length_m": float(s.chain_length),
                   "chain_side_m": float(s.chain_side), "chains": float(s.chains),
                   "links": float(s.links), "m": float(s.fibre.m),
                   "p_gr": float(s.fibre.p_gr), "mu_pa": float(s.fibre.mu),
                   "delta_pa": float(s.fibre.delta), "mean_pa": float(s.mean()),
                   "std_pa": float(s.std())}
        bad = [k for k, v in row.items() if not np.isfinite(v)]
        if not (np.all(np.isfinite(x)) and np.all(np.isfinite(c))):
            bad.append("stress grid")
        if bad or row["mean_pa"] <= 0:
            raise InputError(f"no finite element distribution at element size "
                             f"{float(element_size):g} m, {float(rate):g}/s: "
                             f"{', '.join(bad) or 'the mean underflows to 0'}; the model cannot "
                             "represent this element at this rate in double precision")
        stresses.append(np.concatenate([[0.0], x]))
        cdfs.append(np.concatenate([[0.0], c]))
        per_rate.append(row)
    header = [
        "ratescale export-fe: strength cdf P_f(stress) of one finite element (Gauss point)",
        f"model: {source}",
        f"element_size_m: {element_size:.9g}  (loaded area A = element_size^2 = "
        f"{element_size * element_size:.6g} m^2)",
        "columns: rate_per_s (1/s), stress_pa (Pa), cdf (failure probability, -)",
        f"grid: per rate, (0, 0) then {points} stresses at P_f = Phi(z), z uniform in "
        f"[-{z_max:g}, {z_max:g}]",
    ]
    for row in per_rate:
        header.append("rate " + json.dumps(row))
    if model_doc is not None:
        for key in ("static_rve", "rate_functions", "options", "structure"):
            if key in model_doc:
                header.append(f"{key}: {json.dumps(model_doc[key])}")
    for n in dict.fromkeys(notes):
        header.append(f"warning: {n}")
    told = _notes(model, float(element_size), rates, model_doc, source)
    header += [f"note: {n}" for n in told]
    return FETable(element_size=float(element_size), rates=rates, stress=np.array(stresses),
                   cdf=np.array(cdfs), per_rate=tuple(per_rate), header=tuple(header),
                   notes=tuple(told))


def _notes(model, element_size: float, rates, model_doc, source: str) -> list[str]:
    """The element size or rates outside the calibrated range, and a sub-RVE element."""
    from ratescale.stats.model_file import calibrated_range, extrapolation

    out = []
    l0s = model.static_rve.l0 if getattr(model, "has_rve", True) else model.l0s
    if element_size < l0s:
        out.append(f"element size {element_size * 1e6:.6g} um is below the static RVE size "
                   f"l0s = {l0s * 1e6:.6g} um: each row is the strength of one RVE, the same "
                   "for any smaller element (the model's small-size asymptote)")
    if model_doc is not None:
        outside = extrapolation(calibrated_range(model_doc, source), [element_size],
                                list(rates), size_name="element size")
        if outside is not None:
            out.append(outside["note"].replace("those predictions extrapolate",
                                               "those rows extrapolate"))
    return out
