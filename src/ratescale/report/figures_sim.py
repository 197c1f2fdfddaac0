"""Figures of one simulation: the σ_a–ε_a curve with both reaction stresses."""

from __future__ import annotations

import pathlib

import numpy as np


def plot_stress_strain(result, path, title: str = "") -> pathlib.Path:
    """PNG of σ_a (Eq. 24) and the two reaction stresses against ε_a = u/D, peak marked."""
    import matplotlib

    matplotlib.use("Agg", force=False)
    import matplotlib.pyplot as plt

    c = result.curves()
    s = result.summary()
    fig, ax = plt.subplots(figsize=(5.5, 4.0))
    ax.plot(c["strain"] * 1e3, c["stress_pa"] / 1e6, lw=1.6, label=r"$\sigma_a$ (fabric, Eq. 24)")
    ax.plot(c["strain"] * 1e3, c["reaction_stress_x1min_pa"] / 1e6, lw=0.8, alpha=0.8,
            label="reaction, x1 = 0")
    ax.plot(c["strain"] * 1e3, c["reaction_stress_x1max_pa"] / 1e6, lw=0.8, alpha=0.8,
            label="reaction, x1 = D")
    ax.plot([s["strain_at_peak"] * 1e3], [s["nominal_strength_pa"] / 1e6], "ko", ms=4,
            label=rf"$\sigma_N$ = {s['nominal_strength_pa'] / 1e6:.1f} MPa")
    ax.set_xlabel(r"$\varepsilon_a$ [$10^{-3}$]")
    ax.set_ylabel("stress [MPa]")
    ax.set_title(title)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    path = pathlib.Path(path)
    fig.savefig(path, dpi=130, bbox_inches="tight")
    plt.close(fig)
    return path


def write_curve_csv(result, path) -> pathlib.Path:
    """CSV of all curves (header = keys, SI units)."""
    c = result.curves()
    keys = list(c)
    data = np.column_stack([c[k] for k in keys])
    path = pathlib.Path(path)
    np.savetxt(path, data, delimiter=",", header=",".join(keys), comments="", fmt="%.10g")
    return path
