"""The damage of stored realizations on the specimen mid-plane (the report's Fig. 6).

A store keeps facet centroids and damage, not the facet polygons. The mesostructure is the
first draw of ``numpy.random.default_rng(seed)`` (see
:func:`ratescale.discrete.realization.build_realization`), so it is generated again from the
record's seed, and used only when its facet centroids are the stored ones: a store written by
a version with another geometry generator is then reported, not drawn wrongly.
"""

from __future__ import annotations

import numpy as np

from ratescale.report.figures_meso import midplane_segments


def map_sizes(sizes, cells) -> list[int]:
    """Indices of the smallest and the largest size that have fields (one if they coincide).

    Parameters
    ----------
    sizes : (n,) float
        Specimen sizes [m].
    cells : iterable of (rate index, size index)
        The cells with fields.
    """
    have = sorted({j for _, j in cells}, key=lambda j: sizes[j])
    return sorted({have[0], have[-1]}, key=lambda j: sizes[j]) if have else []


def regenerate(size_m: float, thickness: float, l_min: float, seed: int):
    """The mesostructure of a D x D x b realization with this seed."""
    from ratescale.meso.geometry import generate

    return generate((size_m, size_m, thickness), l_min, np.random.default_rng(int(seed)))


def midplane_map(meso, centroid, damage) -> dict | None:
    """Mid-plane segments of ``meso`` coloured by the stored damage, or None if they differ.

    Parameters
    ----------
    meso : Mesostructure
    centroid : (m, 3) float
        Stored facet centroids [m].
    damage : (m,) float
        Stored facet damage.

    Returns
    -------
    dict or None
        ``segments`` (s, 2, 2) [m], ``damage`` (s,) of the cut facets, ``extent`` (D, L) [m],
        ``damaged_fraction`` (of all facets, damage > 0); None when the stored centroids are
        not the facet centroids of ``meso``.
    """
    stored = np.asarray(centroid)
    # A compact record keeps float32 centroids: rounded to half a unit in the last place,
    # at most eps/2 · D (eps = 1.2e-7 for float32), so 4 eps · D tells a rounded copy from
    # another mesostructure (whose facets are microns apart).
    precision = np.finfo(stored.dtype).eps if stored.dtype.kind == "f" else 0.0
    centroid = stored.astype(float)
    damage = np.asarray(damage, dtype=float)
    if centroid.shape != meso.facet_centroid.shape or damage.shape != (meso.n_facets,):
        return None
    # the same generator on the same seed gives the same floats; a tolerance of 1e-9 of the
    # size only absorbs a different summation order in the centroids
    tolerance = max(1e-9, 4.0 * precision) * float(meso.size[0])
    if not np.allclose(centroid, meso.facet_centroid, rtol=0, atol=tolerance):
        return None
    facets, seg = midplane_segments(meso)
    return {"segments": seg, "damage": damage[facets], "extent": np.asarray(meso.size[:2]),
            "damaged_fraction": float(np.mean(damage > 0))}


def midplane_maps(sizes, rates, fields: dict, thickness: float, l_min: float,
                  damage_key: str = "damage_at_peak", final_key: str | None = "damage_final"):
    """Fig. 6 maps: the smallest and the largest size with fields, at every rate.

    Parameters
    ----------
    sizes, rates : (n,) float
        The store's sizes [m] and rates [1/s].
    fields : dict
        ``{(rate index, size index): (fields dict, seed)}`` with ``facet_centroid`` and
        ``damage_at_peak`` (one realization per cell).
    thickness, l_min : float
        The campaign's b and l_min [m].
    damage_key, final_key : str
        The damage drawn (``damage``), and the field also kept as ``damage_final`` on the same
        segments when the record has it (the crack after the peak; None: not kept).

    Returns
    -------
    maps : list of dict
        :func:`midplane_map` output plus ``size`` [m] and ``rate`` [1/s] (and
        ``damage_final``, ``damaged_fraction_final``), by size then rate.
    mismatched : list of (size, rate)
        Cells whose stored centroids are not those of the regenerated mesostructure.
    """
    maps, mismatched = [], []
    for j in map_sizes(sizes, fields):
        for i in range(len(rates)):
            if (i, j) not in fields:
                continue
            f, seed = fields[(i, j)]
            meso = regenerate(float(sizes[j]), thickness, l_min, seed)
            mp = midplane_map(meso, f["facet_centroid"], f[damage_key])
            if mp is None:
                mismatched.append((float(sizes[j]), float(rates[i])))
                continue
            mp.update(size=float(sizes[j]), rate=float(rates[i]))
            if final_key is not None and final_key in f:
                final = midplane_map(meso, f["facet_centroid"], f[final_key])
                mp.update(damage_final=final["damage"],
                          damaged_fraction_final=final["damaged_fraction"])
            maps.append(mp)
    return maps, mismatched
