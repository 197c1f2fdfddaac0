"""Figures of the weakest-link model: size-effect curves of mean, std and a design quantile
(log–log), with the confidence bands of a calibration where it has them.

Uses ``matplotlib.figure.Figure`` directly (no pyplot state, no GUI backend), so it is safe
in worker processes and tests.
"""

from __future__ import annotations

import pathlib

import numpy as np

__all__ = ["check_figure_path", "plot_size_effect", "size_effect_figure"]


def size_effect_figure(sizes_m, rates_per_s, mean_pa, std_pa, title: str | None = None,
                       quantile=None, intervals=None, tested=None):
    """Log–log panels versus size, one line per rate: mean, std and (optionally) a design
    quantile, with confidence bands where ``intervals`` are given.

    Parameters
    ----------
    sizes_m : array_like, shape (s,)
        Specimen sizes D, m (plotted in µm).
    rates_per_s : array_like, shape (r,)
        Strain rates, 1/s.
    mean_pa, std_pa : array_like, shape (s, r)
        Mean and standard deviation of strength, Pa (plotted in MPa).
    title : str, optional
        Figure title.
    quantile : (float, array_like (s, r)), optional
        A failure probability P_f and the strength at it, Pa: a third panel.
    intervals : :class:`ratescale.stats.uncertainty.PredictionIntervals`, optional
        Bands (arrays (s, r, 2), NaN where there is none) of the mean, the std and, with
        ``quantile``, of the quantile.
    tested : (float, float), optional
        Smallest and largest size of the calibration data, m: shaded, so that what lies
        outside reads as an extrapolation.

    Returns
    -------
    matplotlib.figure.Figure
    """
    from matplotlib.figure import Figure

    d = np.asarray(sizes_m, float) * 1e6
    rates = np.asarray(rates_per_s, float)
    shape = (d.size, rates.size)
    panels = [("mean strength [MPa]", mean_pa, None if intervals is None else intervals.mean),
              ("std of strength [MPa]", std_pa, None if intervals is None else intervals.std)]
    if quantile is not None:
        pf, values = quantile
        panels.append((f"strength at P_f = {pf:g} [MPa]", values,
                       None if intervals is None else intervals.quantiles.get(pf)))
    fig = Figure(figsize=(5 * len(panels), 4.2), layout="constrained")
    axes = fig.subplots(1, len(panels))
    for ax, (label, values, band) in zip(axes, panels):
        v = np.asarray(values, float).reshape(shape) * 1e-6
        b = None if band is None else np.asarray(band, float).reshape(shape + (2,)) * 1e-6
        for j, r in enumerate(rates):
            (line,) = ax.loglog(d, v[:, j], "-o", ms=3, label=f"{r:g} /s")
            if b is not None:
                ax.fill_between(d, b[:, j, 0], b[:, j, 1], color=line.get_color(), alpha=0.2,
                                lw=0)
        if tested is not None:
            ax.axvspan(tested[0] * 1e6, tested[1] * 1e6, color="0.85", alpha=0.5, lw=0,
                       label="tested sizes" if ax is axes[0] else None)
        ax.set_xlabel("specimen size D [µm]")
        ax.set_ylabel(label)
        ax.grid(True, which="both", alpha=0.3)
    axes[0].legend(title="strain rate", fontsize="small")
    if intervals is not None:
        fig.supxlabel(f"bands: {intervals.confidence:.0%} intervals {intervals.description}",
                      fontsize="small")
    if title:
        fig.suptitle(title, fontsize="medium")
    return fig


def check_figure_path(path) -> pathlib.Path:
    """Validate a figure path (a file we may write, suffix .png/.pdf/.svg, existing folder)
    before any work."""
    from ratescale.errors import InputError
    from ratescale.paths import check_output_file

    path = check_output_file(path, "--plot")
    if path.suffix.lower() not in (".png", ".pdf", ".svg"):
        raise InputError(f"--plot {str(path)!r}: the figure format must be .png, .pdf or .svg")
    if not path.parent.is_dir():
        raise InputError(f"--plot {str(path)!r}: the folder {str(path.parent)!r} does not exist")
    return path


def plot_size_effect(sizes_m, rates_per_s, mean_pa, std_pa, path, title: str | None = None,
                     dpi: int = 150, quantile=None, intervals=None,
                     tested=None) -> pathlib.Path:
    """Write :func:`size_effect_figure` to ``path`` (format from the suffix); returns it."""
    path = check_figure_path(path)
    fig = size_effect_figure(sizes_m, rates_per_s, mean_pa, std_pa, title=title,
                             quantile=quantile, intervals=intervals, tested=tested)
    fig.savefig(path, dpi=dpi)
    return path
