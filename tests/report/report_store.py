"""A tiny synthetic campaign store for the report tests, written with the campaign's writer.

Strengths are sampled from a known model (the statistics module); each record carries a
stress-strain curve (linear to the peak, then softening) and facet fields whose damage sits in
a band of known width around x1 = D/2 (wider at higher rates, as in the paper's Fig. 6).
Realization 0 of each cell has the facets of its real mesostructure (generated from the task's
seed, as the solver does), so that the report can draw it; the others have 600 random
centroids (cheap, enough for the localisation measures).
"""

from __future__ import annotations

import numpy as np

from ratescale.campaign.spec import spec_from_mapping
from ratescale.campaign.store import create_store
from ratescale.campaign.tasks import TaskOutcome, make_tasks
from ratescale.meso.geometry import generate
from ratescale.stats.weakest_link import RateDependentWeakestLink, RateFunctions, StaticRVE

TRUTH = RateDependentWeakestLink(
    StaticRVE(l0=50e-6, m=30.0, p_gr=5e-4, mu=130e6, delta=26e6),
    RateFunctions(rate=[1.0, 1e4, 1e5], l0=[50e-6, 100e-6, 1e3], f=[1, 1.2, 1.33],
                  g=[1, 0.5, 0.2], p=[1, 1.3, 2.0], q=[1, 0.92, 0.846]))
#: Damage band width relative to D per rate (the test reads it back).
BAND = {1.0: 0.1, 1e4: 0.3, 1e5: 1.0}
E_MOD = 300e9


def _centroids(task, spec, rng, n=600):
    if task.realization == 0:
        meso = generate((task.size_m, task.size_m, spec.thickness), spec.l_min,
                        np.random.default_rng(task.seed))
        return meso.facet_centroid
    return rng.uniform(0, 1, (n, 3)) * [task.size_m, task.size_m, spec.thickness]


def _fields(c, size, rate, rng):
    n = c.shape[0]
    half = 0.5 * BAND[rate] * size
    inside = np.abs(c[:, 0] - size / 2) <= half
    damage = np.where(inside, rng.uniform(0.2, 1.0, n), 0.0)
    return {"facet_centroid": c, "damage_at_peak": damage, "damage_final": damage}


def synthetic_store(path, name, sizes, rates, realizations, keep_fields):
    """(spec, store): a new store at ``path`` for the campaign of these cells."""
    spec = spec_from_mapping({"campaign": {"name": name, "root_seed": 1,
                                           "realizations": realizations, "sizes": list(sizes),
                                           "rates": list(rates), "store": str(path),
                                           "keep_fields": keep_fields}},
                             resolve_sections=False)
    return spec, create_store(path, spec)


def synthetic_outcome(t, spec, rng, sigma=None, host="test", code=None):
    """The outcome of task ``t``: σ_N ``sigma`` (drawn from TRUTH with ``rng`` when None), its
    curve, and its fields (drawn with ``rng``) when the task keeps them."""
    if sigma is None:
        sigma = float(TRUTH.strength(t.size_m, t.rate_per_s).sample(size=1, rng=rng)[0])
    e_peak = sigma / E_MOD
    strain = np.linspace(0, 2.0 * e_peak, 60)
    stress = np.where(strain <= e_peak, E_MOD * strain,
                      sigma * np.exp(-(strain - e_peak) / (0.3 * e_peak)))
    curves = {"time_s": strain / t.rate_per_s, "strain": strain, "stress_pa": stress}
    fields = (_fields(_centroids(t, spec, rng), t.size_m, t.rate_per_s, rng)
              if t.keep_fields else None)
    return TaskOutcome(task=t, ok=True,
                       summary={"nominal_strength_pa": sigma, "strain_at_peak": e_peak},
                       curves=curves, fields=fields, error=None, traceback=None, log="",
                       wall_s=0.01, cpu_s=0.01, host=host, pid=1,
                       started_utc="2026-12-12T00:00:00+00:00",
                       code={} if code is None else code)


def build_store(path, sizes=("50um", "100um", "200um"), rates=(1.0, 1e4, 1e5),
                realizations=8, seed=3, keep_fields="all",
                write_records=True):
    spec, store = synthetic_store(path, "report-test", sizes, rates, realizations, keep_fields)
    rng = np.random.default_rng(seed)
    for t in make_tasks(spec) if write_records else []:
        store.write_outcome(synthetic_outcome(t, spec, rng))
    return store
