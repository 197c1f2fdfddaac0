"""Figures of one mesostructure: the facets cut by the mid-plane, coloured by a facet value.

``midplane_segments`` is the geometry (pure numpy, used by the tests); ``draw_segments`` draws
such segments into a matplotlib axis (``plot_midplane`` here, the report's Fig. 6 in
:mod:`ratescale.report.figures`). Matplotlib is imported inside the functions with the Agg
backend (no display needed).
"""

from __future__ import annotations

import pathlib

import numpy as np

from ratescale.errors import InputError


def midplane_segments(meso, z: float | None = None) -> tuple[np.ndarray, np.ndarray]:
    """Intersections of the facet polygons with the plane x3 = z.

    Parameters
    ----------
    meso : Mesostructure
    z : float, optional
        Height of the cutting plane [m]; default b/2.

    Returns
    -------
    facets : (s,) int
        Facets that cross the plane.
    segments : (s, 2, 2) float
        Their cut segments, endpoints (x1, x2) [m].
    """
    if z is None:
        z = 0.5 * float(meso.size[2])
    off = np.asarray(meso.facet_vertex_offsets)
    V = meso.facet_vertices
    pid = np.repeat(np.arange(meso.n_facets), np.diff(off))
    nxt = np.arange(1, V.shape[0] + 1)
    nxt[off[1:] - 1] = off[:-1]
    # a vertex exactly on the plane counts as above: a convex polygon then crosses the plane
    # through exactly 0 or 2 of its edges
    above = V[:, 2] >= z
    cross = above != above[nxt]
    count = np.bincount(pid[cross], minlength=meso.n_facets)
    ok = count[pid[cross]] == 2
    e = np.flatnonzero(cross)[ok]
    a, b = V[e], V[nxt[e]]
    t = (z - a[:, 2]) / (b[:, 2] - a[:, 2])
    p = a[:, :2] + t[:, None] * (b[:, :2] - a[:, :2])
    facets = pid[e][::2]
    return facets, p.reshape(-1, 2, 2)


def plot_midplane(meso, facet_values, path, title: str = "", cmap: str = "viridis",
                  label: str = "facet value", vmin: float | None = None,
                  vmax: float | None = None) -> pathlib.Path:
    """Draw the facets that cut the mid-plane x3 = b/2 as segments coloured by a facet value.

    The segments are the cell walls in that plane, so the picture shows the cells and the
    field (h now, damage ω for the solver's Fig. 6 analogue) together.

    Parameters
    ----------
    meso : Mesostructure
    facet_values : (m,) float
        One value per facet.
    path : path-like
        Output PNG.
    title, cmap, label : str
        Figure title, matplotlib colour map, colour-bar label.
    vmin, vmax : float, optional
        Colour range (default: the range of the drawn values).

    Returns
    -------
    pathlib.Path
    """
    values = np.asarray(facet_values, dtype=float)
    if values.shape != (meso.n_facets,):
        raise InputError(f"facet_values has shape {values.shape}; expected ({meso.n_facets},)")
    import matplotlib

    matplotlib.use("Agg", force=False)
    from matplotlib.figure import Figure

    facets, seg = midplane_segments(meso)
    D, L = float(meso.size[0]) * 1e6, float(meso.size[1]) * 1e6
    width = 7.0
    height = max(2.5, min(9.0, width * L / D * 0.92 + 0.6))
    fig = Figure(figsize=(width, height), dpi=150, layout="constrained")
    ax = fig.add_subplot()
    lc = draw_segments(ax, seg, values[facets], meso.size[:2], width, cmap, vmin, vmax)
    ax.set_title(title or f"Facets on the mid-plane x₃ = {meso.size[2] * 0.5e6:g} µm",
                 fontsize=10)
    fig.colorbar(lc, ax=ax, label=label, shrink=0.9)
    path = pathlib.Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path)
    return path


def draw_segments(ax, segments, values, extent, width_in: float, cmap: str = "viridis",
                  vmin: float | None = None, vmax: float | None = None):
    """Draw mid-plane segments coloured by a value into ``ax``, with the specimen outline.

    Parameters
    ----------
    ax : matplotlib Axes
    segments : (s, 2, 2) float
        Endpoints (x1, x2) [m], as from :func:`midplane_segments`.
    values : (s,) float
        One value per segment; the largest are drawn last, on top (a crack stays visible
        where undamaged walls cross it).
    extent : (2,) float
        Specimen size (D, L) [m].
    width_in : float
        Drawn width of the specimen [inch]; sets the line width to a fixed fraction of the
        cell spacing, so that small and large specimens look alike.
    cmap : str
    vmin, vmax : float, optional
        Colour range (default: the range of the values).

    Returns
    -------
    matplotlib.collections.LineCollection
        For a colour bar.
    """
    from matplotlib.collections import LineCollection

    v = np.asarray(values, dtype=float)
    order = np.argsort(v, kind="stable")
    D, L = float(extent[0]) * 1e6, float(extent[1]) * 1e6
    # about 15 % of the spacing of cell walls (~8 um at l_min = 6 um)
    lw = float(np.clip(86.0 * width_in / max(D, L), 0.2, 2.5))
    lc = LineCollection(np.asarray(segments)[order] * 1e6, array=v[order], cmap=cmap,
                        linewidths=lw, capstyle="round")
    lc.set_clim(vmin if vmin is not None else (v.min() if v.size else 0.0),
                vmax if vmax is not None else (v.max() if v.size else 1.0))
    ax.add_collection(lc)
    ax.plot([0, D, D, 0, 0], [0, 0, L, L, 0], color="0.3", lw=0.8)
    pad = 0.02 * max(D, L)
    ax.set_xlim(-pad, D + pad)
    ax.set_ylim(-pad, L + pad)
    ax.set_aspect("equal")
    ax.set_xlabel("x₁ (µm), loading axis")
    ax.set_ylabel("x₂ (µm)")
    return lc
