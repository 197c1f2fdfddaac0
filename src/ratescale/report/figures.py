"""Figures of the report: analogues of the paper's Figs. 5-10, the rate effect on the mean
strength and the damage-localisation measures.

Each function takes plain arrays (SI units), writes one PNG and returns its path. Axes are
labelled with units (MPa, um, 1/s) and use log scales where the paper does (size-effect curves
log-log, quantities against rate on a log rate axis). Matplotlib is imported inside the
functions with the non-interactive Agg backend.
"""

from __future__ import annotations

import pathlib

import numpy as np

DPI = 130


def _plt():
    import matplotlib

    matplotlib.use("Agg", force=False)
    import matplotlib.pyplot as plt

    return plt


def _colors(k: int):
    plt = _plt()
    cmap = plt.get_cmap("viridis")
    return [cmap(0.9 * i / max(k - 1, 1)) for i in range(k)]


def _rate_label(rate: float) -> str:
    if rate <= 0:
        return f"{rate:g}/s"
    e = int(np.floor(np.log10(rate) + 1e-9))
    mant = rate / 10**e
    if abs(mant - 1) < 1e-9:
        return f"$10^{{{e}}}$/s" if e > 1 else f"{rate:g}/s"
    return f"${mant:g}\\times10^{{{e}}}$/s"


def _frame_empty_log_axes(fig) -> None:
    """Give a log axis that holds no positive data a frame of its own (1 to 10) and say so in
    the panel: a small store (one realization per cell, equal strengths, a quantity measured
    at no rate) leaves such panels, and matplotlib's log locator raises on them when drawing
    ("Data cannot be log-scaled"). Axes whose limits were set explicitly are left alone."""
    for ax in fig.axes:
        if not ax.get_visible():
            continue
        empty = False
        for name in ("x", "y"):
            scale = ax.get_xscale() if name == "x" else ax.get_yscale()
            auto = ax.get_autoscalex_on() if name == "x" else ax.get_autoscaley_on()
            if scale != "log" or not auto:
                continue
            lo, hi = ax.dataLim.intervalx if name == "x" else ax.dataLim.intervaly
            if np.isfinite(lo) and np.isfinite(hi) and hi > 0:
                continue
            (ax.set_xlim if name == "x" else ax.set_ylim)(1.0, 10.0)
            empty = True
        if empty:
            ax.text(0.5, 0.5, "nothing to draw on this log axis\n(no positive values)",
                    transform=ax.transAxes, ha="center", va="center", fontsize=8,
                    color="0.4")


def _save(fig, path) -> pathlib.Path:
    path = pathlib.Path(path)
    _frame_empty_log_axes(fig)
    fig.savefig(path, dpi=DPI, bbox_inches="tight")
    _plt().close(fig)
    return path


def _log_um_axis(ax, sizes_m):
    """Log size axis in um with the simulated sizes as ticks."""
    from matplotlib.ticker import FixedLocator, NullFormatter, NullLocator

    ax.set_xscale("log")
    ticks = np.unique(np.asarray(sizes_m) * 1e6)
    ax.xaxis.set_major_locator(FixedLocator(ticks))
    ax.set_xticklabels([f"{t:g}" for t in ticks])
    ax.xaxis.set_minor_locator(NullLocator())
    ax.xaxis.set_minor_formatter(NullFormatter())
    ax.set_xlabel("specimen size D (µm)")


def stress_strain(curves: dict, path) -> pathlib.Path:
    """Fig. 5: mean nominal stress-strain curves, one panel per rate, one line per size.

    Parameters
    ----------
    curves : dict
        ``{(size_m, rate_per_s): (strain (k,), mean stress (k,) Pa, count)}``.
    """
    plt = _plt()
    rates = sorted({r for _, r in curves})
    sizes = sorted({d for d, _ in curves})
    ncol = max(1, min(len(rates), 4))                    # one empty panel when no curves
    nrow = max(1, int(np.ceil(len(rates) / ncol)))
    fig, axes = plt.subplots(nrow, ncol, figsize=(3.6 * ncol, 3.0 * nrow), squeeze=False,
                             constrained_layout=True)
    colors = _colors(len(sizes))
    for ax, rate in zip(axes.flat, rates):
        for d, c in zip(sizes, colors):
            if (d, rate) in curves:
                e, s, n = curves[(d, rate)]
                ax.plot(np.asarray(e) * 1e3, np.asarray(s) / 1e6, color=c,
                        label=f"D = {d * 1e6:g} µm (n={n})")
        ax.set_title(f"strain rate {_rate_label(rate)}", fontsize=10)
        ax.set_xlabel("average strain ε_a (10⁻³)")
        ax.set_ylabel("mean nominal stress σ_a (MPa)")
        ax.set_ylim(bottom=0)
        ax.set_xlim(left=0)
        ax.grid(alpha=0.3)
    for ax in list(axes.flat)[max(len(rates), 1):]:
        ax.set_visible(False)
    if curves:
        axes.flat[0].legend(fontsize=7, loc="lower right")
    fig.suptitle("Mean nominal stress–strain curves (Fig. 5)", fontsize=11)
    return _save(fig, path)


def damage_maps(maps: list, path, max_columns: int = 5, when: str = "at peak") -> pathlib.Path:
    """Fig. 6: damage on the mid-plane, one row of panels per size, one panel per rate.

    Parameters
    ----------
    maps : list of dict
        Each with ``size`` (m), ``rate`` (1/s), ``segments`` (s, 2, 2) endpoints (x1, x2) in m
        of the facets cut by the mid-plane x3 = b/2, ``damage`` (s,) their damage at peak,
        ``extent`` (D, L) in m and ``damaged_fraction`` (of all facets).
    max_columns : int
        Rates per row; more rates continue on the next row of the same size.
    when : str
        Which damage the maps hold, for the titles ("at peak", "at the end of the run").
    """
    from ratescale.report.figures_meso import draw_segments

    plt = _plt()
    sizes = sorted({mp["size"] for mp in maps})
    rates = sorted({mp["rate"] for mp in maps})
    ncol = min(len(rates), max_columns)
    rows_per_size = int(np.ceil(len(rates) / ncol))
    panel = 3.0
    fig, axes = plt.subplots(rows_per_size * len(sizes), ncol,
                             figsize=(panel * ncol + 0.9, (panel + 0.35) * rows_per_size
                                      * len(sizes)), squeeze=False, constrained_layout=True)
    for ax in axes.flat:
        ax.set_visible(False)
    lc = None
    for mp in maps:
        k = rates.index(mp["rate"])
        ax = axes[sizes.index(mp["size"]) * rows_per_size + k // ncol, k % ncol]
        ax.set_visible(True)
        lc = draw_segments(ax, mp["segments"], mp["damage"], mp["extent"], panel,
                           cmap="magma_r", vmin=0.0, vmax=1.0)
        ax.set_title(f"D = {mp['size'] * 1e6:g} µm, {_rate_label(mp['rate'])}  "
                     f"(damaged {mp['damaged_fraction']:.0%})", fontsize=9)
    if lc is not None:
        fig.colorbar(lc, ax=axes, shrink=0.6, label=f"facet damage ω {when} (-)")
    fig.suptitle(f"Damage {when} on the mid-plane x₃ = b/2 (Fig. 6)", fontsize=11)
    return _save(fig, path)


def mean_size_effect(sizes, rates, mean, se, path, model_sizes=None, model_mean=None,
                     model_label: str = "fitted model (Eq. 9)") -> pathlib.Path:
    """Fig. 7: simulated mean strength vs size per rate (+- 2 SE) and the fitted model
    (``model_label`` names it in the title).

    Parameters
    ----------
    sizes : (S,) m; rates : (R,) 1/s; mean, se : (R, S) Pa (NaN where missing)
    model_sizes : (k,) m, optional; model_mean : (R, k) Pa, optional
    """
    plt = _plt()
    fig, ax = plt.subplots(figsize=(6.4, 4.8), constrained_layout=True)
    colors = _colors(len(rates))
    for i, (r, c) in enumerate(zip(rates, colors)):
        ok = np.isfinite(mean[i])
        ax.errorbar(sizes[ok] * 1e6, mean[i, ok] / 1e6, yerr=2 * np.nan_to_num(se[i, ok]) / 1e6,
                    fmt="o", color=c, ms=5, capsize=3, label=_rate_label(r))
        if model_mean is not None:
            ax.plot(np.asarray(model_sizes) * 1e6, model_mean[i] / 1e6, "-", color=c, lw=1.4)
    ax.set_yscale("log")
    _log_um_axis(ax, sizes)
    ax.set_ylabel("mean nominal strength σ̄_N (MPa)")
    _log_ticks_y(ax)
    ax.grid(alpha=0.3, which="major")
    ax.legend(fontsize=8, title="strain rate", title_fontsize=8, ncol=2)
    ax.set_title(f"Mean size effect: simulations (±2 SE) and {model_label} (Fig. 7)",
                 fontsize=10)
    return _save(fig, path)


def _log_ticks_y(ax):
    """Plain numbers (100, 200, 500) on a log y axis instead of 10^k labels."""
    from matplotlib.ticker import LogLocator, NullFormatter, ScalarFormatter

    ax.yaxis.set_major_locator(LogLocator(base=10, subs=(1.0, 2.0, 5.0)))
    fmt = ScalarFormatter()
    fmt.set_scientific(False)
    ax.yaxis.set_major_formatter(fmt)
    ax.yaxis.set_minor_formatter(NullFormatter())


def rve_size(rates, l0, path, d_max: float, fixed_large=None, log_se=None) -> pathlib.Path:
    """Fig. 8: RVE size against strain rate; RVEs larger than every specimen as arrows."""
    plt = _plt()
    rates = np.asarray(rates, float)
    l0 = np.asarray(l0, float)
    big = np.zeros(rates.size, bool) if fixed_large is None else np.asarray(fixed_large)
    fig, ax = plt.subplots(figsize=(6.0, 4.2), constrained_layout=True)
    ok = ~big
    if log_se is not None:
        se = np.nan_to_num(np.asarray(log_se, float))
        yerr = np.vstack([l0 * (1 - np.exp(-2 * se)), l0 * (np.exp(2 * se) - 1)]) * 1e6
        ax.errorbar(rates[ok], l0[ok] * 1e6, yerr=yerr[:, ok], fmt="o-", color="C0",
                    capsize=3, label="fitted l₀ (±2 SE)")
    else:
        ax.plot(rates[ok], l0[ok] * 1e6, "o-", color="C0", label="fitted l₀")
    top = 2.0 * d_max * 1e6
    if big.any():
        ax.scatter(rates[big], np.full(big.sum(), top), marker="^", s=70, color="C3",
                   label="larger than every specimen (l₀ → ∞)")
    ax.axhline(d_max * 1e6, color="0.5", ls="--", lw=1, label=f"largest specimen "
                                                                   f"{d_max * 1e6:g} µm")
    ax.set_xscale("log")
    ax.set_yscale("log")
    _log_ticks_y(ax)
    ax.set_xlabel("strain rate ε̇ (1/s)")
    ax.set_ylabel("RVE size l₀ (µm)")
    ax.grid(alpha=0.3, which="major")
    ax.legend(fontsize=8)
    ax.set_title("RVE size against strain rate (Fig. 8)", fontsize=10)
    return _save(fig, path)


def rve_statistics(rates, m, p_gr, mu, delta, path, held=None) -> pathlib.Path:
    """Fig. 9: m, P_gr, mu_G, delta_G of the static RVE (fibre) against rate.

    ``held`` maps "m", "p_gr", "mu", "delta" to (R,) bool arrays marking the rates where the
    value was fixed (held or set by rule), not estimated: drawn as open symbols.
    """
    plt = _plt()
    rates = np.asarray(rates, float)
    held = held or {}
    fig, axes = plt.subplots(2, 2, figsize=(8.4, 6.0), constrained_layout=True)
    panels = [("m", m, "Weibull modulus m₀f (-)", False),
              ("p_gr", p_gr, "grafting probability P_gr0 g (-)", True),
              ("mu", np.asarray(mu) / 1e6, "Gaussian mean μ_G0 p (MPa)", False),
              ("delta", np.asarray(delta) / 1e6, "Gaussian std δ_G0 q (MPa)", False)]
    for ax, (key, y, label, logy) in zip(axes.flat, panels):
        y = np.asarray(y, float)
        h = np.asarray(held.get(key, np.zeros(rates.size, bool)), bool)
        ax.plot(rates, y, "-", color="0.6", lw=1)
        ax.plot(rates[~h], y[~h], "o", color="C0", label="fitted")
        if h.any():
            ax.plot(rates[h], y[h], "o", mfc="white", color="C0",
                    label="fixed (not identifiable)")
            ax.legend(fontsize=7)
        ax.set_xscale("log")
        if logy:
            ax.set_yscale("log")
        ax.set_xlabel("strain rate ε̇ (1/s)")
        ax.set_ylabel(label)
        ax.grid(alpha=0.3, which="major")
    fig.suptitle("Strength statistics of the static RVE against strain rate (Fig. 9)",
                 fontsize=11)
    return _save(fig, path)


def std_size_effect(sizes, rates, std, path, model_sizes=None, model_std=None,
                    weibull=None, high_rate=None, title=None) -> pathlib.Path:
    """Fig. 10: simulated std vs size per rate, the model's curves and the asymptotes.

    Parameters
    ----------
    std : (R, S) Pa; model_std : (R, k) Pa (by default predicted from the mean fits, not
        fitted; ``title`` says otherwise when they are)
    weibull : (k,) Pa, optional -- Eq. (26) asymptote at the lowest rate
    high_rate : dict rate -> (k,) Pa, optional -- Eq. (27) at rates with l0 -> inf
    """
    plt = _plt()
    fig, ax = plt.subplots(figsize=(6.4, 4.8), constrained_layout=True)
    colors = _colors(len(rates))
    ms = np.asarray(model_sizes) * 1e6 if model_sizes is not None else None
    for i, (r, c) in enumerate(zip(rates, colors)):
        ok = np.isfinite(std[i])
        ax.plot(sizes[ok] * 1e6, std[i, ok] / 1e6, "o", color=c, ms=5, label=_rate_label(r))
        if model_std is not None:
            ax.plot(ms, model_std[i] / 1e6, "-", color=c, lw=1.4)
        if high_rate and r in high_rate:
            ax.plot(ms, high_rate[r] / 1e6, ":", color=c, lw=1.4)
    if weibull is not None:
        ax.plot(ms, weibull / 1e6, "--", color="k", lw=1.0, label="Eq. (26) Weibull asymptote")
    if high_rate:
        ax.plot([], [], ":", color="k", label="Eq. (27) ∝ 1/D (l₀ → ∞)")
    ax.set_yscale("log")
    _log_ticks_y(ax)
    _log_um_axis(ax, sizes)
    ax.set_ylabel("std of nominal strength δ_N (MPa)")
    ax.grid(alpha=0.3, which="major")
    ax.legend(fontsize=7, ncol=2)
    ax.set_title(title or "Std size effect: simulations and PREDICTED curves (Eq. 10) (Fig. 10)",
                 fontsize=10)
    return _save(fig, path)


def rate_effect(sizes, rates, mean, se, path, model_rates=None, model_mean=None
                ) -> pathlib.Path:
    """Rate effect on the mean strength, one line per size (log rate axis).

    ``model_mean`` (S, k) at ``model_rates`` (k,) -- the model at the fitted rates,
    interpolated as the model file defines it.
    """
    plt = _plt()
    fig, ax = plt.subplots(figsize=(6.4, 4.6), constrained_layout=True)
    colors = _colors(len(sizes))
    for j, (d, c) in enumerate(zip(sizes, colors)):
        ok = np.isfinite(mean[:, j])
        ax.errorbar(rates[ok], mean[ok, j] / 1e6, yerr=2 * np.nan_to_num(se[ok, j]) / 1e6,
                    fmt="o", color=c, capsize=3, label=f"D = {d * 1e6:g} µm")
        if model_mean is not None:
            ax.plot(model_rates, model_mean[j] / 1e6, "x--", color=c, lw=1.0, ms=7)
    return _save_rate_plot(fig, ax, path, "mean nominal strength σ̄_N (MPa)",
                           "Rate effect on the mean strength per size (±2 SE; ×: model)")


def _save_rate_plot(fig, ax, path, ylabel: str, title: str) -> pathlib.Path:
    """A quantity against the strain rate: log rate axis, grid, legend, title; saved."""
    ax.set_xscale("log")
    ax.set_xlabel("strain rate ε̇ (1/s)")
    ax.set_ylabel(ylabel)
    ax.grid(alpha=0.3, which="major")
    ax.legend(fontsize=8)
    ax.set_title(title, fontsize=10)
    return _save(fig, path)


def localisation(sizes, rates, fraction, width, path, cracked=None) -> pathlib.Path:
    """Damaged fraction and relative band width at peak against rate, one line per size, and
    (``cracked`` given) the fraction cracked at the end of the run on a log axis.

    ``fraction``, ``width`` and ``cracked`` are (R, S) means over realizations (width relative
    to D).
    """
    plt = _plt()
    panels = (fraction, width) if cracked is None else (fraction, width, cracked)
    fig, axes = plt.subplots(1, len(panels), figsize=(5.0 * len(panels), 4.0),
                             constrained_layout=True)
    colors = _colors(len(sizes))
    for j, (d, c) in enumerate(zip(sizes, colors)):
        for k, (ax, y) in enumerate(zip(axes, panels)):
            # The cracked fraction is drawn on a log axis, where a cell without cracks has no
            # place.
            ok = np.isfinite(y[:, j]) & ((y[:, j] > 0) if k == 2 else True)
            if ok.any():
                ax.plot(rates[ok], y[ok, j], "o-", color=c, label=f"D = {d * 1e6:g} µm")
    axes[0].set_ylabel("damaged fraction of facets at peak (-)")
    axes[1].set_ylabel("damage band width / D (-)  [80 % of Σω]")
    axes[1].axhline(0.8, color="0.5", ls="--", lw=1)
    axes[1].text(rates.min(), 0.81, "uniform damage", fontsize=7, color="0.4")
    for ax in axes:
        ax.set_xscale("log")
        ax.set_xlabel("strain rate ε̇ (1/s)")
        ax.grid(alpha=0.3, which="major")
    for ax in axes[:2]:
        ax.set_ylim(0, 1.05)
    if cracked is not None:
        axes[2].set_yscale("log")
        _log_ticks_y(axes[2])
        axes[2].set_ylabel("cracked fraction at the end, ω > 0.99 (-)")
        axes[2].set_title("one crack: ∝ 1/D; through the volume: flat in D", fontsize=9)
    axes[0].legend(fontsize=8)
    fig.suptitle("Damage localisation against strain rate and size (at peak; right: at the "
                 "end of the run)" if cracked is not None else
                 "Damage localisation at peak load against strain rate and size", fontsize=11)
    return _save(fig, path)


def size_exponents(rates, series: dict, path, reference: dict | None = None,
                   limits=(-3.0, 2.0)) -> pathlib.Path:
    """Log–log size slopes against rate with their intervals, one panel per quantity.

    ``series``: label -> (slope (R,), low (R,), high (R,)); ``reference``: label -> (panel
    label, value) of a dashed line (e.g. Eq. 27's D⁻¹ in the std panel). Interval ends beyond
    ``limits`` are clipped to the frame (thin cells give bootstrap intervals of ±10); within
    them each panel spans its own intervals.
    """
    plt = _plt()
    fig, axes = plt.subplots(1, len(series), figsize=(5.2 * len(series), 4.2),
                             constrained_layout=True, squeeze=False)
    rates = np.asarray(rates, dtype=float)
    for ax, (label, (slope, lo, hi)) in zip(axes[0], series.items()):
        slope, lo, hi = (np.asarray(a, dtype=float) for a in (slope, lo, hi))
        ok = np.isfinite(slope)
        # Each panel spans its intervals, 0 and its reference lines, within ``limits``.
        refs = [value for panel, value in (reference or {}).values() if panel == label]
        ends = np.concatenate([lo[np.isfinite(lo)], hi[np.isfinite(hi)], [0.0], refs])
        lo_lim = max(limits[0], float(ends.min()) - 0.05)
        hi_lim = min(limits[1], float(ends.max()) + 0.05)
        lo_c, hi_c = np.clip(lo, lo_lim, hi_lim), np.clip(hi, lo_lim, hi_lim)
        ax.errorbar(rates[ok], np.clip(slope[ok], lo_lim, hi_lim),
                    yerr=[np.clip(slope[ok], lo_lim, hi_lim) - lo_c[ok],
                          hi_c[ok] - np.clip(slope[ok], lo_lim, hi_lim)],
                    fmt="o-", color="C0", capsize=3, ms=5)
        ax.axhline(0.0, color="0.3", lw=0.8)
        for ref_label, (panel, value) in (reference or {}).items():
            if panel == label:
                ax.axhline(value, color="0.5", ls="--", lw=1.0)
                ax.text(rates.min(), value + 0.05, ref_label, fontsize=7, color="0.35")
        ax.set_ylim(lo_lim, hi_lim)
        ax.set_xscale("log")
        ax.set_xlabel("strain rate ε̇ (1/s)")
        ax.set_ylabel("log–log slope against D (-)")
        ax.grid(alpha=0.3, which="major")
        ax.set_title(label, fontsize=10)
    fig.suptitle("Size-effect exponents over the simulated sizes (95 % stratified bootstrap "
                 "CI; clipped to the frame)", fontsize=10)
    return _save(fig, path)


def crack_positions(positions: dict, path, bins: int = 10) -> pathlib.Path:
    """Main-crack positions x1/D, all sizes stacked (``positions``: size m -> array), against
    what uniform positions give: the expected count per bin and its 95 % binomial range."""
    from scipy.stats import binom

    plt = _plt()
    fig, ax = plt.subplots(figsize=(6.4, 4.0), constrained_layout=True)
    colors = _colors(len(positions))
    edges = np.linspace(0.0, 1.0, bins + 1)
    centres = 0.5 * (edges[1:] + edges[:-1])
    bottom = np.zeros(bins)
    total = 0
    for (d, x), c in zip(sorted(positions.items()), colors):
        x = np.asarray(x, dtype=float)
        x = x[np.isfinite(x)]
        total += x.size
        counts, _ = np.histogram(x, edges)
        ax.bar(centres, counts, width=0.9 / bins, bottom=bottom, color=c,
               label=f"D = {d * 1e6:g} µm (n = {x.size})")
        bottom += counts
    if total:
        lo, hi = binom.ppf([0.025, 0.975], total, 1.0 / bins)
        ax.axhspan(lo, hi, color="0.85", zorder=0, label="uniform: 95 % range per bin")
        ax.axhline(total / bins, color="0.4", ls="--", lw=1.0)
    ax.set_xlim(0, 1)
    ax.set_xticks(edges)
    ax.set_xlabel("main-crack position x₁ / D (loaded faces at 0 and 1)")
    ax.set_ylabel("realizations (all sizes)")
    ax.legend(fontsize=7, loc="upper center", bbox_to_anchor=(0.5, -0.16), ncol=3)
    ax.set_title("Where the main crack forms (final ω > 0.9, densest tenth of x₁/D)",
                 fontsize=10)
    return _save(fig, path)


def held_out(series: dict, path, title: str, mean_band: float = 0.015,
             ratio_band=(0.75, 1.33)) -> pathlib.Path:
    """Predictions against held-out cells, per rate: the relative error of the mean (left) and
    the std ratio (right), each with the prediction's 95 % interval as an error bar and the
    band a calibration that extrapolates should stay in.

    ``series``: {label: {"rate", "mean_error", "mean_low", "mean_high", "std_ratio",
    "ratio_low", "ratio_high"}} of arrays (relative errors as fractions; NaN: no interval).
    """
    plt = _plt()
    fig, axes = plt.subplots(1, 2, figsize=(10.0, 4.0), constrained_layout=True)
    colors = _colors(len(series) + 1)
    for k, (label, s) in enumerate(series.items()):
        shift = 1.0 + 0.06 * (k - 0.5 * (len(series) - 1))  # side by side on the log axis
        x = np.asarray(s["rate"], float) * shift
        for ax, value, lo, hi, scale in (
                (axes[0], s["mean_error"], s["mean_low"], s["mean_high"], 100.0),
                (axes[1], s["std_ratio"], s["ratio_low"], s["ratio_high"], 1.0)):
            v, lo, hi = (np.asarray(a, float) * scale for a in (value, lo, hi))
            err = np.vstack([np.where(np.isfinite(lo), v - lo, 0.0),
                             np.where(np.isfinite(hi), hi - v, 0.0)])
            ax.errorbar(x, v, yerr=err, fmt="o", color=colors[k], capsize=3, label=label)
    axes[0].axhspan(-100 * mean_band, 100 * mean_band, color="0.85", zorder=0)
    axes[0].axhline(0.0, color="0.4", lw=0.8)
    axes[0].set_ylabel("predicted − held-out mean (% of the held-out mean)")
    axes[1].axhspan(*ratio_band, color="0.85", zorder=0)
    axes[1].axhline(1.0, color="0.4", lw=0.8)
    axes[1].set_ylabel("predicted std / held-out std")
    for ax in axes:
        ax.set_xscale("log")
        ax.set_xlabel("strain rate (1/s)")
        ax.grid(True, which="both", alpha=0.3)
    axes[0].legend(fontsize=8)
    fig.suptitle(title)
    return _save(fig, path)


def _plotting_positions(n: int) -> np.ndarray:
    """P_f of the n sorted specimens of a cell: (i − ½)/n."""
    return (np.arange(n) + 0.5) / max(n, 1)


def predicted_distributions(panels: list, path, title: str) -> pathlib.Path:
    """Simulated strengths against the predicted distribution, one panel per rate: the
    specimens of the predicted cell as points at the plotting positions (i − ½)/n, the
    predicted P_f(σ) as a line with its 95 % band (the intervals of its quantiles, one per
    P_f of ``band_pf``), and grey the specimens of a reference cell (e.g. the largest
    calibrated size), which shows how far the prediction carried the distribution.

    ``panels``: [{"title", "label", "strength" (Pa), "simulated_label",
    "model_strength" (Pa, increasing),
    "model_pf", "band_pf", "band_low", "band_high" (Pa; may be empty), "reference" (Pa, may
    be empty), "reference_label"}].
    """
    plt = _plt()
    k = max(len(panels), 1)
    fig, axes = plt.subplots(1, k, figsize=(4.0 * k, 3.8), constrained_layout=True,
                             squeeze=False)
    blue, green = _colors(3)[:2]
    for ax, p in zip(axes[0], panels):
        reference = np.sort(np.asarray(p.get("reference", ()), float)) / 1e6
        if reference.size:
            ax.plot(reference, _plotting_positions(reference.size), "s",
                    ms=3, color="0.7", label=p.get("reference_label", "reference"))
        band_low = np.asarray(p.get("band_low", ()), float) / 1e6
        if band_low.size:
            ax.fill_betweenx(np.asarray(p["band_pf"], float), band_low,
                             np.asarray(p["band_high"], float) / 1e6, color=green, alpha=0.25,
                             lw=0, label="95 % band of the prediction")
        ax.plot(np.asarray(p["model_strength"], float) / 1e6, p["model_pf"], "-", color=green,
                label=p["label"])
        simulated = np.sort(np.asarray(p["strength"], float)) / 1e6
        ax.plot(simulated, _plotting_positions(simulated.size), "o",
                ms=4, color=blue, label=p.get("simulated_label", "simulated"))
        ax.set_ylim(0.0, 1.0)
        ax.set_xlabel("nominal strength σ_N (MPa)")
        ax.set_title(p["title"], fontsize=10)
        ax.grid(True, alpha=0.3)
    axes[0][0].set_ylabel("failure probability P_f")
    axes[0][0].legend(fontsize=7, loc="lower right")
    fig.suptitle(title)
    return _save(fig, path)
