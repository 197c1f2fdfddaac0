"""Strength distribution of one finite element (Gauss point) per strain rate, as a table.

The paper's closing point: the input strength distribution of each Gauss point of a stochastic
finite-element model depends on the element size and on the strain rate. For an element of
size h (loaded area A = h**2, as for the square specimens of the calibration) and each rate,
the table lists P_f(sigma) of the calibrated rate-dependent weakest-link model, Eq. (1).

Each rate gets its own stress grid, placed at the probabilities Phi(z) for z uniform in
[-z_max, z_max] (default 6: P_f from 1e-9 to 1 - 1e-9), so that both tails are resolved
whatever the width of the distribution; a first row (0 Pa, 0) anchors the cdf. No file I/O
here: :meth:`FETable.to_csv` returns the text, the CLI writes it.
"""

from __future__ import annotations

import json
import warnings
from dataclasses import dataclass

import numpy as np
from scipy import special

from ratescale.errors import InputError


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
    """

    element_size: float
    rates: np.ndarray
    stress: np.ndarray
    cdf: np.ndarray
    per_rate: tuple
    header: tuple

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
        Stress points per rate besides the (0, 0) anchor (>= 3).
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
        stresses.append(np.concatenate([[0.0], x]))
        cdfs.append(np.concatenate([[0.0], s.cdf(x)]))
        per_rate.append({"rate_per_s": float(rate), "n": float(s.n), "n_b": float(s.n_b),
                         "m": float(s.m), "p_gr": float(s.p_gr), "mu_pa": float(s.mu),
                         "delta_pa": float(s.delta), "mean_pa": float(s.mean()),
                         "std_pa": float(s.std())})
    header = [
        "ratescale export-fe: strength cdf P_f(stress) of one finite element (Gauss point)",
        f"model: {source}",
        f"element_size_m: {element_size:.9g}  (loaded area A = element_size^2 = "
        f"{element_size ** 2:.6g} m^2)",
        "columns: rate_per_s (1/s), stress_pa (Pa), cdf (failure probability, -)",
        f"grid: per rate, (0, 0) then {points} stresses at P_f = Phi(z), z uniform in "
        f"[-{z_max:g}, {z_max:g}]",
    ]
    for row in per_rate:
        header.append("rate " + json.dumps(row))
    if model_doc is not None:
        for key in ("static_rve", "rate_functions", "options"):
            if key in model_doc:
                header.append(f"{key}: {json.dumps(model_doc[key])}")
    for n in dict.fromkeys(notes):
        header.append(f"warning: {n}")
    return FETable(element_size=float(element_size), rates=rates, stress=np.array(stresses),
                   cdf=np.array(cdfs), per_rate=tuple(per_rate), header=tuple(header))
