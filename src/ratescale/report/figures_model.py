"""Figures of the weakest-link model: size-effect curves of mean and std (log–log).

Uses ``matplotlib.figure.Figure`` directly (no pyplot state, no GUI backend), so it is safe
in worker processes and tests.
"""

from __future__ import annotations

import pathlib

import numpy as np

__all__ = ["check_figure_path", "plot_size_effect", "size_effect_figure"]


def size_effect_figure(sizes_m, rates_per_s, mean_pa, std_pa, title: str | None = None):
    """Two log–log panels: mean and std of strength versus size, one line per rate.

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

    Returns
    -------
    matplotlib.figure.Figure
    """
    from matplotlib.figure import Figure

    d = np.asarray(sizes_m, float) * 1e6
    rates = np.asarray(rates_per_s, float)
    mean = np.asarray(mean_pa, float).reshape(d.size, rates.size) * 1e-6
    std = np.asarray(std_pa, float).reshape(d.size, rates.size) * 1e-6
    fig = Figure(figsize=(10, 4.2), layout="constrained")
    ax_m, ax_s = fig.subplots(1, 2)
    for j, r in enumerate(rates):
        label = f"{r:g} /s"
        ax_m.loglog(d, mean[:, j], "-o", ms=3, label=label)
        ax_s.loglog(d, std[:, j], "-o", ms=3, label=label)
    ax_m.set_xlabel("specimen size D [µm]")
    ax_m.set_ylabel("mean strength [MPa]")
    ax_s.set_xlabel("specimen size D [µm]")
    ax_s.set_ylabel("std of strength [MPa]")
    for ax in (ax_m, ax_s):
        ax.grid(True, which="both", alpha=0.3)
    ax_m.legend(title="strain rate", fontsize="small")
    if title:
        fig.suptitle(title, fontsize="medium")
    return fig


def check_figure_path(path) -> pathlib.Path:
    """Validate a figure path (suffix .png/.pdf/.svg, existing folder) before any work."""
    from ratescale.errors import InputError

    path = pathlib.Path(path)
    if path.suffix.lower() not in (".png", ".pdf", ".svg"):
        raise InputError(f"--plot {str(path)!r}: the figure format must be .png, .pdf or .svg")
    if not path.parent.is_dir():
        raise InputError(f"--plot {str(path)!r}: the folder {str(path.parent)!r} does not exist")
    return path


def plot_size_effect(sizes_m, rates_per_s, mean_pa, std_pa, path, title: str | None = None,
                     dpi: int = 150) -> pathlib.Path:
    """Write :func:`size_effect_figure` to ``path`` (format from the suffix); returns it."""
    path = check_figure_path(path)
    fig = size_effect_figure(sizes_m, rates_per_s, mean_pa, std_pa, title=title)
    fig.savefig(path, dpi=dpi)
    return path
