"""Measures of damage localisation at peak load (what the paper's Fig. 6 only shows).

Two numbers per realization, from the facet centroids and the facet damage at peak:

* **damaged fraction** -- the fraction of facets with damage above ``threshold`` (default 0:
  any damage, the same definition as the solver's ``damaged_fraction_at_peak`` scalar);
* **band width** -- the length of the shortest interval along the loading axis x1 that holds
  ``mass`` (default 80 %) of the total damage sum_i omega_i. A single crack across the
  specimen gives a width of the order of the crack's tortuosity (a few grains); damage spread
  uniformly over the specimen gives ``mass * D``. ``band_width / D`` is the size-free version.

And, from the damage at the end of a run, the **main-crack position** (:func:`crack_position`):
the densest window of ``width`` · D along x1 among the facets with ω above ``threshold``
(default: the densest tenth of x1/D among facets with ω > 0.9), reported as the median x1/D
of the facets in it.

Pure numerics (no plotting, no files). The campaign's workers add :func:`localisation_summary`
to every record (:mod:`ratescale.campaign.tasks`); the report draws the measures
(:mod:`ratescale.report.html`).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ratescale.errors import InputError


@dataclass(frozen=True)
class Localisation:
    """Damage localisation of one realization.

    Attributes
    ----------
    damaged_fraction : float
        Fraction of facets with damage > threshold (-).
    band_width : float
        Shortest x1-interval holding ``mass`` of the total damage (m); NaN without damage.
    relative_band_width : float
        ``band_width / size`` (-).
    """

    damaged_fraction: float
    band_width: float
    relative_band_width: float


def band_width(x1: np.ndarray, weight: np.ndarray, mass: float = 0.8) -> float:
    """Length of the shortest interval of x1 holding the fraction ``mass`` of ``weight``.

    Parameters
    ----------
    x1 : ndarray, shape (m,)
        Positions along the loading axis (m).
    weight : ndarray, shape (m,)
        Non-negative weights (facet damage).
    mass : float
        Fraction in (0, 1].

    Returns
    -------
    float
        The width (m); NaN when the total weight is 0.
    """
    x1 = np.asarray(x1, dtype=float)
    w = np.asarray(weight, dtype=float)
    if not 0 < mass <= 1:
        raise InputError(f"mass={mass!r} must be in (0, 1]")
    total = w.sum()
    if not total > 0:
        return float("nan")
    order = np.argsort(x1, kind="stable")
    xs, ws = x1[order], w[order]
    cum = np.concatenate([[0.0], np.cumsum(ws)])        # cum[k] = weight of the first k points
    need = mass * total * (1.0 - 1e-12)
    # For each start i, the first end j with cum[j + 1] - cum[i] >= need.
    j = np.searchsorted(cum, cum[:-1] + need, side="left") - 1
    ok = j < xs.size
    i = np.flatnonzero(ok)
    return float(np.min(xs[j[ok]] - xs[i]))


def localisation(centroids, damage, size: float, threshold: float = 0.0,
                 mass: float = 0.8) -> Localisation:
    """Damaged fraction and band width of one realization at peak.

    Parameters
    ----------
    centroids : ndarray, shape (m, 3)
        Facet centroids (m); column 0 is the loading axis x1.
    damage : ndarray, shape (m,)
        Facet damage omega in [0, 1] at peak.
    size : float
        Specimen size D (m), for the relative width.
    """
    c = np.asarray(centroids, dtype=float)
    d = np.asarray(damage, dtype=float)
    if c.ndim != 2 or c.shape[0] != d.size or c.shape[1] < 1:
        raise InputError(f"centroids {c.shape} and damage {d.shape} must be (m, 3) and (m,)")
    if d.size == 0:
        raise InputError("no facets: cannot measure localisation")
    frac = float(np.mean(d > threshold))
    width = band_width(c[:, 0], np.clip(d, 0.0, None), mass)
    return Localisation(damaged_fraction=frac, band_width=width,
                        relative_band_width=width / size if np.isfinite(width) else float("nan"))


def crack_position(x1: np.ndarray, damage: np.ndarray, size: float, threshold: float = 0.9,
                   width: float = 0.1) -> tuple[float, int]:
    """Position of the main crack along x1, as a fraction of the specimen length.

    The window [s, s + width·D] that holds the most facets with damage above ``threshold``
    (the first such window in x1 on a tie); the position is the median x1/D of the facets in it.

    Parameters
    ----------
    x1 : ndarray, shape (m,)
        Facet centroid positions along the loading axis (m).
    damage : ndarray, shape (m,)
        Facet damage ω, e.g. at the end of the run.
    size : float
        Specimen length D along x1 (m).
    threshold : float
        Damage above which a facet counts as cracked.
    width : float
        Window width as a fraction of D, in (0, 1].

    Returns
    -------
    position : float
        Median x1/D of the cracked facets in the densest window; NaN when none is cracked.
    cracked : int
        Number of facets above the threshold.
    """
    x1 = np.asarray(x1, dtype=float)
    d = np.asarray(damage, dtype=float)
    if x1.shape != d.shape or x1.ndim != 1:
        raise InputError(f"x1 {x1.shape} and damage {d.shape} must be two (m,) arrays")
    if not (size > 0 and 0 < width <= 1):
        raise InputError(f"size={size!r} must be positive and width={width!r} in (0, 1]")
    s = np.sort(x1[d > threshold] / size)
    if s.size == 0:
        return float("nan"), 0
    end = np.searchsorted(s, s + width, side="right")  # window [s_k, s_k + width]
    k = int(np.argmax(end - np.arange(s.size)))
    return float(np.median(s[k:end[k]])), int(s.size)


#: The scalars :func:`localisation_summary` adds to a campaign record.
LOCALISATION_KEYS = ("band_width_at_peak_rel", "band_width_final_rel", "crack_position",
                     "cracked_facets")


def localisation_summary(fields, size: float) -> dict:
    """Localisation scalars of one run from its facet fields (``Result.fields()``).

    ``band_width_at_peak_rel`` and ``band_width_final_rel``: :func:`localisation`'s band width
    / D of the damage at peak and at the end; ``crack_position``: :func:`crack_position` of the
    final damage (x1/D, NaN without a facet above ω = 0.9); ``cracked_facets``: how many are.
    """
    centroids = np.asarray(fields["facet_centroid"], dtype=float)
    at_peak = localisation(centroids, fields["damage_at_peak"], size)
    final = localisation(centroids, fields["damage_final"], size)
    position, cracked = crack_position(centroids[:, 0], np.asarray(fields["damage_final"]), size)
    return {"band_width_at_peak_rel": at_peak.relative_band_width,
            "band_width_final_rel": final.relative_band_width,
            "crack_position": position, "cracked_facets": cracked}
