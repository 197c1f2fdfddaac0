"""The paper's claims, measured on a campaign's realizations: numbers, intervals and verdicts.

Pure numerics (no files, no plots). Input: the store's table (one row per realization, the
columns of :meth:`ratescale.campaign.store.Store.table`), a post-peak measure per row
(:func:`softening_ratio` of its curve) and the calibration's report
(:meth:`ratescale.stats.calibrate.FitResult.report_dict`) and model document. Output: one
:class:`Claim` per claim of the paper, numbered as in ``docs/validation.md``, each with its
measured numbers, 95 % intervals and a verdict from a rule stated in :data:`RULES`, so that the
verdict follows the data as the campaign grows and nobody has to edit it by hand.

Intervals: a cell mean has the Student-t interval (``campaign.summary.cell_statistics``);
every statistic built from several cells (a log-log slope over the sizes, a ratio of two
cells) has the percentile interval of a stratified bootstrap: each cell's realizations are
resampled with replacement, independently of the other cells (cells are independent
simulations), ``BOOTSTRAP`` times with a fixed seed.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field

import numpy as np

from ratescale.campaign.summary import cell_statistics

#: Bootstrap replicates of the multi-cell statistics, and their seed (results reproducible).
BOOTSTRAP = 2000
BOOTSTRAP_SEED = 20180521
#: A cell with fewer finished realizations is "thin" (the issue's bar for a reliable std).
THIN = 30
#: Fewest realizations of a cell for it to enter a statistic over several cells (the
#: calibration's ``min_realizations``): with two or three, most bootstrap resamples of a
#: std repeat one value and give 0.
MIN_CELL = 5
#: An interval counts as evidence that a slope is 0 (or −1) only when it is this narrow
#: (half-width); a wider one says nothing either way.
INFORMATIVE_HALF_WIDTH = {"mean": 0.05, "std": 0.5, "softening": 0.5}
#: Paper's calibration target: 50 µm, quasi-static mean σ_N (Pa), and the band counted as a match.
PAPER_STATIC_MEAN_PA = 120e6
MATCH_TOLERANCE = 0.05
#: The highest rate that counts as quasi-static (the paper's lowest rate is 1/s).
QUASI_STATIC_RATE = 10.0
#: Size exponent of the cracked fraction halfway between one crack across the specimen (its
#: facets ∝ D of all ∝ D²: −1) and cracking through the volume (0): below it, one band.
ONE_CRACK_SLOPE = -0.5
_ONE_CRACK_TEXT = f"{ONE_CRACK_SLOPE:.1f}".replace("-", "\N{MINUS SIGN}")
#: A slope whose interval lies within ± this is "no size effect" (a 3 % change over 16×).
FLAT_SLOPE = 0.01

#: What the paper claims, numbered as in ``docs/validation.md``.
STATEMENTS = {
    1: "50 µm, quasi-static: mean σ_N ≈ 120 MPa (the paper's calibration target).",
    2: 'Damage localised in one band at low rates, diffuse at high rates (Fig. 6).',
    3: ('At low rates the post-peak softening steepens with size; at high rates the size '
        'dependence of the post-peak fades (Fig. 5).'),
    4: ('The mean size effect diminishes as the rate increases and vanishes at high rates '
        '(Fig. 7).'),
    5: 'Eq. (9) fits the mean size-effect curve at every rate.',
    6: ('l0(ε̇) about constant at low rates, a mild rise over 3×10⁴–5×10⁴/s, a steep rise '
        'above 5×10⁴/s; at high rates every specimen is smaller than the RVE (Fig. 8).'),
    7: ('m rises (f > 1) and P_gr falls (g < 1) with rate; the tail is not identifiable above'
        ' 7,500/s; the static-RVE std falls mildly with rate (Fig. 9).'),
    8: ('The std falls with size at every rate: at low rates an intricate size effect ending '
        'at the Weibull asymptote (Eq. 26), at ≥ 10⁵/s a power law ∝ D⁻¹ (Eq. 27); the model '
        'predicts the simulated std (Fig. 10).'),
    9: 'For a given size, a higher rate lowers the std.',
    10: 'The mean strength rises with rate (dynamic increase factor per size).',
}

#: The verdict rules, as printed in the document.
RULES = {
    1: f"reproduced when the mean lies within 120 MPa ± {MATCH_TOLERANCE:.0%}, partly within "
       "± 15 %, else not (the interval says whether the difference is beyond sampling error)",
    2: "reproduced when the fraction of facets cracked at the end of the run (ω > 0.99) "
       "scales with size as one crack across the specimen at the lowest rate and as cracking "
       "through the volume at the highest: its log–log size slope (one crack: −1, its facets "
       "growing as D and all facets as D²; the volume: 0) has an interval below "
       f"{_ONE_CRACK_TEXT} at the lowest rate and above it at the highest; partly when one of "
       "the two holds, or when the band width or the damaged fraction at peak grows with rate "
       "at the size of Fig. 6 (Spearman ρ > 0)",
    3: "reproduced when, at the lowest rate, the post-peak strain (peak to half the peak, / "
       "strain at peak) falls with size (slope interval below 0) and at the highest rate its "
       "size slope is less than half as steep, or its interval holds 0 with a half-width of at "
       f"most {INFORMATIVE_HALF_WIDTH['softening']}; partly when one holds",
    4: "reproduced when the mean's size slope is negative at the lowest rate (interval below "
       "0), at the highest rate its interval holds 0 with a half-width of at most "
       f"{INFORMATIVE_HALF_WIDTH['mean']} or lies within ± {FLAT_SLOPE}, and the slope's "
       "magnitude falls with rate (Spearman ρ < 0); partly when two of these hold",
    5: "reproduced when R² ≥ 0.9 at every rate whose means vary beyond their errors and ≥ 90 % "
       "of the cells lie within 2 SE of Eq. (9); partly when one holds",
    6: "reproduced when l0 stays within a factor 2 of l0s up to 10⁴/s, is larger at 5×10⁴/s "
       "than at 3×10⁴/s, and every rate ≥ 10⁵/s has l0 above the largest size; partly when "
       "one or two hold",
    7: "reproduced when f (= m/m0) rises and g (= P_gr/P_gr0) falls with rate where fitted "
       "(Spearman), the tail is held (not identifiable) above 7,500/s, and q ≤ 1 where fitted; "
       "a part the fit cannot measure (too few fitted rates) counts for neither; partly when "
       "some hold",
    8: "reproduced when the std's size slope is negative at every rate (interval below 0), its "
       "interval at ≥ 10⁵/s holds −1 (Eq. 27) with a half-width of at most "
       f"{INFORMATIVE_HALF_WIDTH['std']}, and the model's std lies within 2 SE of the simulated "
       "one in ≥ 90 % of the cells; partly when some hold",
    9: "reproduced when, at every size, the std at the highest rate is below that at the "
       "lowest (ratio interval below 1); partly when that holds at some sizes, or when every "
       "size's estimate is below 1 without its interval; else not",
    10: "reproduced when the mean at the highest rate exceeds that at the lowest at every size "
        "(dynamic increase factor interval above 1); partly when that holds at some sizes, or "
        "when every size's estimate is above 1 without its interval; else not",
}


@dataclass(frozen=True)
class Claim:
    """One claim: what the paper says, what was measured, the verdict and why."""

    number: int
    statement: str
    verdict: str            # "reproduced", "partly", "not reproduced", "not measurable yet"
    reason: str
    lines: tuple = ()       # Markdown lines of the measured numbers (tables, sentences)
    values: dict = field(default_factory=dict)   # the key numbers, for tests and JSON


@dataclass(frozen=True)
class Grid:
    """The finished realizations arranged by cell: ``rows[i][j]`` are the table rows of rate
    ``rates[i]`` and size ``sizes[j]``."""

    sizes: np.ndarray
    rates: np.ndarray
    rows: tuple

    def count(self) -> np.ndarray:
        return np.array([[len(r) for r in row] for row in self.rows])


def grid_of(table: dict, sizes=None, rates=None) -> Grid:
    """Arrange the table's finished rows (status ``done``, finite σ_N) by (rate, size)."""
    status = np.asarray(table["status"]).astype(str)
    sigma = np.asarray(table.get("nominal_strength_pa", np.full(status.size, np.nan)), float)
    ok = (status == "done") & np.isfinite(sigma)
    d = np.asarray(table["size_m"], dtype=float)
    r = np.asarray(table["rate_per_s"], dtype=float)
    sizes = np.unique(d[ok]) if sizes is None else np.asarray(sizes, dtype=float)
    rates = np.unique(r[ok]) if rates is None else np.asarray(rates, dtype=float)
    same = lambda a, b: np.isclose(a, b, rtol=1e-6, atol=0.0)  # noqa: E731  (as Store._cell)
    rows = tuple(tuple(np.flatnonzero(ok & same(r, rate) & same(d, size)) for size in sizes)
                 for rate in rates)
    return Grid(sizes=sizes, rates=rates, rows=rows)


def softening_ratio(strain, stress, peak: float | None = None) -> float:
    """Post-peak strain to half the peak, over the strain at peak: (ε_½ − ε_p) / ε_p.

    ε_½ is the first strain after the peak where σ_a falls to half the peak (linear
    interpolation between the two points around it); +inf when the curve never gets there
    (a run stopped at its maximum strain: right-censored, the most gradual softening), NaN
    without a curve. Small: a steep, brittle drop; large: a gradual softening.
    """
    e = np.asarray(strain, dtype=float)
    s = np.asarray(stress, dtype=float)
    if e.size < 2:
        return math.nan
    k = int(np.argmax(s))
    top = float(s[k]) if peak is None else float(peak)
    if not (top > 0 and e[k] > 0):
        return math.nan
    after = np.flatnonzero(s[k:] <= 0.5 * top)
    if after.size == 0:
        return math.inf
    j = k + int(after[0])
    e0, e1, s0, s1 = e[j - 1], e[j], s[j - 1], s[j]
    e_half = e1 if s0 == s1 else e0 + (0.5 * top - s0) * (e1 - e0) / (s1 - s0)
    return float((e_half - e[k]) / e[k])


# ------------------------------------------------------------------------------------------
# Statistics
# ------------------------------------------------------------------------------------------
def _boot_indices(grid: Grid, rng) -> list:
    """Per cell, B resamples (B, n) of positions 0..n-1 (empty where n = 0)."""
    return [[rng.integers(0, len(rows), size=(BOOTSTRAP, len(rows))) if len(rows) else None
             for rows in row] for row in grid.rows]


def _cell_values(grid: Grid, column: np.ndarray):
    return [[np.asarray(column, dtype=float)[list(rows)] for rows in row] for row in grid.rows]


def _statistic(values, boot, stat):
    """(R, S) statistic of each cell and (B, R, S) of the bootstrap replicates; NaN for cells
    with fewer than ``MIN_CELL`` realizations."""
    R = len(values)
    S = len(values[0]) if R else 0
    point = np.full((R, S), np.nan)
    reps = np.full((BOOTSTRAP, R, S), np.nan)
    for i in range(R):
        for j in range(S):
            x = values[i][j]
            if x.size >= MIN_CELL:
                point[i, j] = stat(x[None, :])[0]
                reps[:, i, j] = stat(x[boot[i][j]])
    return point, reps


def _nanmean(a):
    with np.errstate(invalid="ignore"):
        return np.nanmean(a, axis=1) if np.isfinite(a).any() else np.full(a.shape[0], np.nan)


def _mean(a):
    return np.mean(a, axis=1)


def _std(a):
    return np.std(a, axis=1, ddof=1)


def _median(a):
    """Median over the realizations, +inf (censored runs) kept: a cell where half or more
    never fell to half the peak has an infinite median, which no slope uses."""
    import warnings

    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)
        return np.nanmedian(a, axis=1)


def loglog_slope(sizes, values) -> np.ndarray:
    """Least-squares slope of ln(values) on ln(sizes) along the last axis (NaN-aware: the
    points with a finite positive value; NaN with fewer than two)."""
    x = np.log(np.asarray(sizes, dtype=float))
    y = np.asarray(values, dtype=float)
    with np.errstate(invalid="ignore", divide="ignore"):
        ly = np.where(y > 0, np.log(np.where(y > 0, y, 1.0)), np.nan)
    ok = np.isfinite(ly)
    n = ok.sum(axis=-1)
    xs = np.where(ok, x, 0.0)
    mx = xs.sum(axis=-1) / np.maximum(n, 1)
    my = np.where(ok, ly, 0.0).sum(axis=-1) / np.maximum(n, 1)
    dx = np.where(ok, x - mx[..., None], 0.0)
    dy = np.where(ok, ly - my[..., None], 0.0)
    with np.errstate(invalid="ignore", divide="ignore"):
        slope = (dx * dy).sum(axis=-1) / (dx * dx).sum(axis=-1)
    return np.where(n >= 2, slope, np.nan)


def _interval(reps: np.ndarray, axis: int = 0) -> tuple[np.ndarray, np.ndarray]:
    import warnings

    # Order statistics, not interpolation: a replicate of +inf (a ratio over a resampled std
    # of 0) gives an unbounded end instead of inf − inf = NaN.
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)
        return (np.nanquantile(reps, 0.025, axis=axis, method="lower"),
                np.nanquantile(reps, 0.975, axis=axis, method="higher"))


def slope_interval(sizes, point: np.ndarray, reps: np.ndarray):
    """Log–log size slope per rate of ``point`` (R, S) and its 95 % bootstrap interval from
    ``reps`` (B, R, S).

    A replicate counts only where it has every size the point estimate has (a resample whose
    std is 0 or median infinite would otherwise be fitted over fewer sizes than the slope it
    is meant to vary); with fewer than half the replicates valid the interval is NaN.
    """
    slope = loglog_slope(sizes, point)
    with np.errstate(invalid="ignore", divide="ignore"):
        usable = np.isfinite(point) & (point > 0)
        valid = np.all(~usable[None] | (np.isfinite(reps) & (reps > 0)), axis=-1)
    rep_slopes = np.where(valid, loglog_slope(sizes, np.where(usable[None], reps, np.nan)),
                          np.nan)
    lo, hi = _interval(rep_slopes)
    enough = valid.mean(axis=0) >= 0.5
    return slope, np.where(enough, lo, np.nan), np.where(enough, hi, np.nan)


def _holds(value: float, lo: float, hi: float, half_width: float) -> bool:
    """The interval holds ``value`` and is narrow enough to say so."""
    return bool(np.isfinite(lo) and lo <= value <= hi and (hi - lo) / 2 <= half_width)


def spearman(x, y) -> float:
    """Spearman rank correlation of the finite pairs: the sign of the change for two (±1, 0),
    NaN for fewer."""
    x, y = np.asarray(x, float), np.asarray(y, float)
    ok = np.isfinite(x) & np.isfinite(y)
    if ok.sum() < 2:
        return math.nan
    if ok.sum() == 2:
        (x0, x1), (y0, y1) = x[ok], y[ok]
        return float(np.sign((x1 - x0) * (y1 - y0)))
    from scipy.stats import spearmanr

    return float(spearmanr(x[ok], y[ok]).statistic)


# ------------------------------------------------------------------------------------------
# Formatting
# ------------------------------------------------------------------------------------------
def format_rate(r: float) -> str:
    if r < 10:
        return f"{r:g}/s"
    exp = int(math.floor(math.log10(r)))
    mant = r / 10 ** exp
    return (f"10^{exp}/s" if abs(mant - 1) < 1e-9 else f"{mant:g}×10^{exp}/s").replace(
        "10^3/s", "10³/s").replace("10^4/s", "10⁴/s").replace("10^5/s", "10⁵/s")


def format_size(d: float) -> str:
    return f"{d * 1e6:g} µm"


def _ci(v, lo, hi, fmt="{:.3f}") -> str:
    if not np.isfinite(v):
        return "–"
    return f"{fmt.format(v)} ({fmt.format(lo)} … {fmt.format(hi)})"


def markdown_cell(text: str) -> str:
    """Text safe inside a Markdown table cell (a bare | would start a new cell)."""
    return str(text).replace("|", "\\|")


def markdown_table(header: list[str], rows: list[list[str]]) -> list[str]:
    out = ["| " + " | ".join(markdown_cell(h) for h in header) + " |", "|" + "---|" * len(header)]
    out += ["| " + " | ".join(markdown_cell(c) for c in r) + " |" for r in rows]
    return out


def _verdict(score: int, of: int) -> str:
    return "reproduced" if score == of else ("partly" if score > 0 else "not reproduced")


# ------------------------------------------------------------------------------------------
# The claims
# ------------------------------------------------------------------------------------------
def measure_claims(table: dict, softening: np.ndarray, fit_report: dict | None,
                   model: dict | None, field_size: float | None = None, sizes=None,
                   rates=None) -> list[Claim]:
    """Every claim of the paper (1–10), measured on ``table``.

    Parameters
    ----------
    table : dict of ndarray
        :meth:`Store.table` of the campaign.
    softening : ndarray, shape (rows,)
        :func:`softening_ratio` of each row's curve (NaN where none).
    fit_report, model : dict or None
        The calibration's report and model document (None: claims 5–8's model parts are
        "not measurable yet").
    field_size : float, optional
        The size of the damage-map figure (Fig. 6: 400 µm); default the middle size.
    sizes, rates : array_like, optional
        The campaign's grid (default: the sizes and rates that have finished rows); the
        claims' arrays are on it, NaN where a cell has too few realizations.
    """
    grid = grid_of(table, sizes, rates)
    if not any(len(cell) for row in grid.rows for cell in row):
        return [Claim(k, STATEMENTS[k], "not measurable yet", "no finished realization")
                for k in range(1, 11)]
    rng = np.random.default_rng(BOOTSTRAP_SEED)
    boot = _boot_indices(grid, rng)
    sigma = _cell_values(grid, table["nominal_strength_pa"])
    mean, mean_b = _statistic(sigma, boot, _mean)
    std, std_b = _statistic(sigma, boot, _std)
    claims = [
        _claim_static(table, grid, sigma),
        _claim_localisation(table, grid, boot, field_size),
        _claim_softening(grid, boot, softening),
        _claim_mean_size_effect(grid, mean, mean_b),
        _claim_eq9(fit_report),
        _claim_l0(fit_report, model, grid),
        _claim_tail(fit_report, model),
        _claim_std_size_effect(grid, std, std_b, fit_report),
        _claim_std_rate(grid, std, std_b),
        _claim_dif(grid, mean, mean_b),
    ]
    # Every claim's arrays are on this grid: (rates,) or (rates, sizes).
    return [dataclasses.replace(c, values={**c.values, "rates": grid.rates, "sizes": grid.sizes})
            for c in claims]


def _claim_static(table, grid, sigma) -> Claim:
    statement = STATEMENTS[1]
    i, j = 0, 0
    if not (np.isclose(grid.sizes[0], 50e-6) and grid.rates[0] <= QUASI_STATIC_RATE):
        return Claim(1, statement, "not measurable yet", "no quasi-static 50 µm cell")
    x = sigma[i][j]
    st = cell_statistics(x)
    modulus = np.asarray(table.get("initial_modulus_pa", np.full(len(table["status"]), np.nan)),
                         float)[list(grid.rows[i][j])]
    em = cell_statistics(modulus)
    stiffness = ("" if not np.isfinite(em["mean"]) else
                 f"; network modulus {em['mean'] / 1e9:.0f} GPa ({em['mean_ci_low'] / 1e9:.0f} … "
                 f"{em['mean_ci_high'] / 1e9:.0f}; the paper matched AlN's ≈ 310–320 GPa)")
    lines = [f"At {format_size(grid.sizes[j])}, {format_rate(grid.rates[i])}, "
             f"{int(st['count'])} realizations: "
             f"mean σ_N = **{st['mean'] / 1e6:.1f} MPa** (95 % CI {st['mean_ci_low'] / 1e6:.1f} … "
             f"{st['mean_ci_high'] / 1e6:.1f}), std {st['std'] / 1e6:.1f} MPa{stiffness}."]
    lo, hi = st["mean_ci_low"], st["mean_ci_high"]
    target = PAPER_STATIC_MEAN_PA
    gap = st["mean"] / target - 1
    if not np.isfinite(lo):
        return Claim(1, statement, "not measurable yet", "fewer than two realizations",
                     tuple(lines))
    matches = abs(gap) <= MATCH_TOLERANCE
    verdict = ("reproduced" if matches else
               "partly" if abs(gap) <= 0.15 else "not reproduced")
    reason = (f"the mean is {gap:+.2%} from 120 MPa, {'within' if matches else 'beyond'} the "
              f"±{MATCH_TOLERANCE:.0%} match tolerance (120 MPa lies "
              f"{'inside' if lo <= target <= hi else 'outside'} the 95 % interval)")
    return Claim(1, statement, verdict, reason, tuple(lines),
                 {"mean_pa": st["mean"], "ci_pa": (lo, hi), "count": int(st["count"]),
                  "modulus_pa": em["mean"]})


def _claim_localisation(table, grid, boot, field_size) -> Claim:
    """Claim 2. One band or many: a crack across the specimen holds facets ∝ D of the ∝ D²
    facets, so the cracked fraction falls as D⁻¹; cracking through the volume keeps it
    constant. The band width at peak and the damaged fraction at peak are shown beside it:
    they count the scattered microcracking before the band forms."""
    statement = STATEMENTS[2]
    if "band_width_at_peak_rel" not in table or "cracked_fraction_final" not in table:
        return Claim(2, statement, "not measurable yet", "no localisation scalars in the records")
    width = _cell_values(grid, table["band_width_at_peak_rel"])
    frac = _cell_values(grid, table["damaged_fraction_at_peak"])
    cracked = _cell_values(grid, table["cracked_fraction_final"])
    w, w_b = _statistic(width, boot, _nanmean)
    f, _ = _statistic(frac, boot, _nanmean)
    c, c_b = _statistic(cracked, boot, _nanmean)
    w_lo, w_hi = _interval(w_b)
    slope, s_lo, s_hi = slope_interval(grid.sizes, c, c_b)
    header = ["rate"] + [format_size(d) for d in grid.sizes]
    rows = [[format_rate(r)] + [("–" if not np.isfinite(c[i, j]) else f"{c[i, j]:.2%}")
                                for j in range(grid.sizes.size)] + [_ci(slope[i], s_lo[i],
                                                                       s_hi[i])]
            for i, r in enumerate(grid.rates)]
    lines = ["Fraction of the facets cracked (ω > 0.99) at the end of the run (mean per cell) "
             "and its log–log slope against D (95 % stratified bootstrap CI): −1 is one crack "
             "across the specimen, 0 cracking through the volume:", ""]
    lines += markdown_table(header + ["slope"], rows)
    rows = [[format_rate(r)] + [("–" if not np.isfinite(w[i, j]) else
                           f"{w[i, j]:.2f} ({w_lo[i, j]:.2f} … {w_hi[i, j]:.2f}); {f[i, j]:.0%}")
                          for j in range(grid.sizes.size)] for i, r in enumerate(grid.rates)]
    lines += ["", "Band width at peak / D (mean, 95 % bootstrap CI) and the fraction of facets "
                  "with any damage at peak, per cell:", ""] + markdown_table(header, rows)
    if field_size is None:
        field_size = float(grid.sizes[grid.sizes.size // 2])
    j = int(np.argmin(np.abs(grid.sizes - field_size)))
    ok = np.flatnonzero(np.isfinite(slope))
    if ok.size < 2:
        return Claim(2, statement, "not measurable yet", "fewer than two rates measured",
                     tuple(lines))
    low, high = ok[0], ok[-1]
    localised = bool(s_hi[low] < ONE_CRACK_SLOPE)
    diffuse = bool(s_lo[high] > ONE_CRACK_SLOPE)
    at_size = np.flatnonzero(np.isfinite(w[:, j]))
    rho = spearman(grid.rates[at_size], w[at_size, j])
    rho_f = spearman(grid.rates[at_size], f[at_size, j])
    if localised and diffuse:
        verdict = "reproduced"
    elif rho > 0 or rho_f > 0 or localised or diffuse:
        verdict = "partly"
    else:
        verdict = "not reproduced"
    reason = (f"cracked fraction ∝ D^{slope[low]:.2f} at {format_rate(grid.rates[low])} "
              f"({'one crack' if localised else 'not shown to be one crack'}), "
              f"D^{slope[high]:.2f} at {format_rate(grid.rates[high])} "
              f"({'through the volume' if diffuse else 'not shown to be diffuse'})")
    if at_size.size >= 2:
        first, last = at_size[0], at_size[-1]
        reason += (f"; at {format_size(grid.sizes[j])} the damaged fraction at peak goes from "
                   f"{f[first, j]:.0%} to {f[last, j]:.0%} over the rates (ρ = {rho_f:+.2f}), "
                   f"the band width at peak has ρ = {rho:+.2f}")
    return Claim(2, statement, verdict, reason, tuple(lines),
                 {"cracked_slope": slope, "cracked_ci": (s_lo, s_hi), "cracked_fraction": c,
                  "width": w, "fraction": f, "size_index": j})


def _claim_softening(grid, boot, softening) -> Claim:
    statement = STATEMENTS[3]
    vals = _cell_values(grid, softening)
    med, med_b = _statistic(vals, boot, _median)
    slope, lo, hi = slope_interval(grid.sizes, med, med_b)
    rows = [[format_rate(r)] + [("–" if not np.isfinite(med[i, j]) else f"{med[i, j]:.2f}")
                          for j in range(grid.sizes.size)] + [_ci(slope[i], lo[i], hi[i])]
            for i, r in enumerate(grid.rates)]
    lines = ["Post-peak strain from the peak to half the peak, over the strain at peak "
             "(median per cell), and its log–log slope against D (95 % bootstrap CI):", ""]
    lines += markdown_table(["rate"] + [format_size(d) for d in grid.sizes] + ["slope"], rows)
    ok = np.flatnonzero(np.isfinite(slope))
    if ok.size < 2:
        return Claim(3, statement, "not measurable yet", "fewer than two rates with a slope",
                     tuple(lines), {"slope": slope, "ci": (lo, hi), "median": med})
    low, high = ok[0], ok[-1]
    steepens = hi[low] < 0
    fades = (abs(slope[high]) < 0.5 * abs(slope[low])
             or _holds(0.0, lo[high], hi[high], INFORMATIVE_HALF_WIDTH["softening"]))
    verdict = _verdict(int(steepens) + int(fades), 2)
    reason = (f"slope {slope[low]:+.3f} at {format_rate(grid.rates[low])} "
              f"({'below 0' if steepens else 'interval not below 0'}), {slope[high]:+.3f} at "
              f"{format_rate(grid.rates[high])} ({'fades' if fades else 'does not fade'})")
    return Claim(3, statement, verdict, reason, tuple(lines),
                 {"slope": slope, "ci": (lo, hi), "median": med})


def _slope_table(grid, slope, lo, hi, what) -> list[str]:
    rows = [[format_rate(r), _ci(slope[i], lo[i], hi[i])] for i, r in enumerate(grid.rates)]
    return markdown_table(["rate", what], rows)


def _claim_mean_size_effect(grid, mean, mean_b) -> Claim:
    statement = STATEMENTS[4]
    slope, lo, hi = slope_interval(grid.sizes, mean, mean_b)
    lines = [f"Log–log slope d ln σ̄_N / d ln D over {format_size(grid.sizes[0])}–"
             f"{format_size(grid.sizes[-1])} "
             "(least squares over the sizes; 95 % stratified bootstrap CI):", ""]
    lines += _slope_table(grid, slope, lo, hi, "slope of the mean")
    ok = np.flatnonzero(np.isfinite(slope))
    if ok.size < 2:
        return Claim(4, statement, "not measurable yet", "fewer than two rates", tuple(lines),
                     {"slope": slope, "ci": (lo, hi)})
    low, high = ok[0], ok[-1]
    negative = hi[low] < 0
    vanishes = (_holds(0.0, lo[high], hi[high], INFORMATIVE_HALF_WIDTH["mean"])
                or (-FLAT_SLOPE <= lo[high] and hi[high] <= FLAT_SLOPE))
    rho = spearman(grid.rates[ok], np.abs(slope[ok]))
    falls = rho < 0
    verdict = _verdict(int(negative) + int(vanishes) + int(falls), 3)
    if verdict == "partly" and int(negative) + int(vanishes) + int(falls) < 2:
        verdict = "not reproduced"
    reason = (f"slope {slope[low]:+.3f} at {format_rate(grid.rates[low])}"
              f"{'' if negative else ' (interval not below 0)'}, {slope[high]:+.3f} "
              f"({lo[high]:+.3f} … {hi[high]:+.3f}) at {format_rate(grid.rates[high])}"
              f"{'' if vanishes else ' (not shown to be zero)'}; Spearman ρ(rate, abs(slope)) = "
              f"{rho:+.2f}")
    return Claim(4, statement, verdict, reason, tuple(lines),
                 {"slope": slope, "ci": (lo, hi)})


def _claim_eq9(fit_report) -> Claim:
    statement = STATEMENTS[5]
    if not fit_report:
        return Claim(5, statement, "not measurable yet", "no calibration")
    rows, within, total, r2_ok = [], 0, 0, True
    for rr in fit_report["rates"]:
        res = np.array([p["weighted_residual"] for p in rr["points"]])
        means = np.array([p["mean_pa"] for p in rr["points"]])
        se = np.array([p["se_pa"] for p in rr["points"]])
        varies = np.ptp(means) > 2 * np.max(se) if means.size else False
        r2 = rr.get("r_squared")
        if varies and (r2 is None or r2 < 0.9):
            r2_ok = False
        within += int(np.sum(np.abs(res) <= 2))
        total += res.size
        rows.append([format_rate(rr["rate_per_s"]), "–" if r2 is None else f"{r2:.3f}",
                     f"{np.max(np.abs(res)):.2f}" if res.size else "–",
                     f"{int(np.sum(np.abs(res) <= 2))}/{res.size}",
                     "yes" if varies else "no"])
    lines = ["Per rate: R² of Eq. (9) against the cell means, the largest |model − mean| / SE, "
             "the cells within 2 SE, and whether the means vary beyond 2 SE at all:", ""]
    lines += markdown_table(["rate", "R²", "max residual / SE", "within 2 SE", "means vary"], rows)
    share = within / total if total else math.nan
    score = int(r2_ok) + int(share >= 0.9)
    reason = (f"{within}/{total} cells ({share:.0%}) within 2 SE; R² "
              f"{'≥ 0.9' if r2_ok else 'below 0.9 at some rate'} where the means vary")
    return Claim(5, statement, _verdict(score, 2), reason, tuple(lines),
                 {"within_2se": within, "cells": total})


def _param(rr, name):
    p = rr["parameters"].get(name) or {}
    return p.get("value"), p.get("status"), p.get("relative_se")


def _log_interval(value: float, entry: dict | None, scale: float = 1.0, fmt: str = "{:.3g}"
                  ) -> str:
    """"v (lo … hi)" with the 95 % interval v·exp(∓1.96 SE(ln v)) of a fitted parameter;
    "v (held)" for one the fit fixed (not identifiable)."""
    text = fmt.format(value * scale)
    if not entry:
        return text
    if entry.get("status") == "fixed":
        return text + " (held)"
    se = entry.get("relative_se")
    if se is None or not np.isfinite(se):
        return text
    lo, hi = value * np.exp(-1.96 * se), value * np.exp(1.96 * se)
    return f"{text} ({fmt.format(lo * scale)} … {fmt.format(hi * scale)})"


def _fit_entries(fit_report, names_static, names_rate) -> list[dict]:
    """Per fitted rate, {quantity: its parameter entry} (static names at the first rate)."""
    out = []
    for i, rr in enumerate((fit_report or {}).get("rates", [])):
        names = names_static if i == 0 else names_rate
        out.append({key: rr["parameters"].get(name) for key, name in zip(names_rate, names)})
    return out


def _ratio_entry(rate_entry: dict | None, static_entry: dict | None) -> dict | None:
    """The entry of a rate function f = m/m0 (likewise g, q): SE(ln f)² = SE(ln m)² +
    SE(ln m0)², the two fitted at different rates on independent realizations; a held m0
    contributes nothing."""
    if not rate_entry:
        return rate_entry
    se = rate_entry.get("relative_se")
    se0 = (static_entry or {}).get("relative_se")
    se0 = se0 if (se0 is not None and np.isfinite(se0)
                  and (static_entry or {}).get("status") != "fixed") else 0.0
    combined = None if se is None or not np.isfinite(se) else float(np.hypot(se, se0))
    return {**rate_entry, "relative_se": combined}


def _claim_l0(fit_report, model, grid) -> Claim:
    statement = STATEMENTS[6]
    if not model:
        return Claim(6, statement, "not measurable yet", "no calibration")
    from ratescale.stats.calibrate import L_INF

    rates = np.asarray(model["rate_functions"]["rate"], float)
    l0 = np.asarray(model["rate_functions"]["l0"], float)
    l0s = float(model["static_rve"]["l0"])
    entries = _fit_entries(fit_report, ("l0s",), ("l0",))
    entries += [{}] * (rates.size - len(entries))
    rows = [[format_rate(r), ("very large (> all sizes)" if v >= 0.999 * L_INF else
                              _log_interval(v, e.get("l0"), 1e6, "{:.0f}") + " µm")]
            for r, v, e in zip(rates, l0, entries)]
    lines = ["Fitted RVE size per rate (the mean-curve fit; 95 % interval from the fit's "
             "standard error of ln l0, or held where the five sizes cannot determine it):", ""]
    lines += markdown_table(["rate", "l0"], rows)
    low = rates <= 1e4
    if low.sum() < 2 or not np.any(np.isclose(rates, 3e4)) or not np.any(np.isclose(rates, 5e4)):
        return Claim(6, statement, "not measurable yet", "the fit lacks rates ≤ 10⁴/s, 3×10⁴/s "
                     "or 5×10⁴/s", tuple(lines))
    constant = bool(np.all((l0[low] <= 2 * l0s) & (l0[low] >= l0s / 2)))
    k3, k5 = np.flatnonzero(np.isclose(rates, 3e4)), np.flatnonzero(np.isclose(rates, 5e4))
    rise = bool(l0[k5[0]] > l0[k3[0]])
    high = rates >= 1e5
    beyond = bool(high.any() and np.all(l0[high] > grid.sizes.max()))
    score = int(constant) + int(rise) + int(beyond)
    reason = (f"l0 {'within' if constant else 'not within'} a factor 2 of l0s = "
              f"{l0s * 1e6:.0f} µm up to 10⁴/s; {'rises' if rise else 'does not rise'} from "
              f"3×10⁴ to 5×10⁴/s; {'above' if beyond else 'not above'} the largest size at "
              "≥ 10⁵/s")
    return Claim(6, statement, _verdict(score, 3), reason, tuple(lines),
                 {"l0_m": l0, "rates": rates})


def _claim_tail(fit_report, model) -> Claim:
    statement = STATEMENTS[7]
    if not model or not fit_report:
        return Claim(7, statement, "not measurable yet", "no calibration")
    rf = model["rate_functions"]
    rates = np.asarray(rf["rate"], float)
    f, g, q = (np.asarray(rf[k], float) for k in ("f", "g", "q"))
    status = []
    for rr in fit_report["rates"]:
        names = list(rr["parameters"])
        status.append({n: rr["parameters"][n].get("status") for n in names})
    fitted_m = np.array([any(s.get(k) == "fitted" for k in ("m0", "f")) for s in status])
    fitted_p = np.array([any(s.get(k) == "fitted" for k in ("p_gr0", "g")) for s in status])
    entries = _fit_entries(fit_report, ("m0", "p_gr0", "delta0"), ("f", "g", "q"))
    entries += [{}] * (rates.size - len(entries))
    rows = [[format_rate(r)] + [
        _log_interval(v[i], _ratio_entry(entries[i].get(k), entries[0].get(k)) if i else None)
        for v, k in ((f, "f"), (g, "g"), (q, "q"))] for i, r in enumerate(rates)]
    lines = ["Rate functions of the static-RVE statistics (the first rate defines them: 1; "
             "95 % intervals from the fit's standard errors of the rate's parameter and of the "
             "static one, m, P_gr or δ_G, combined; held: not identifiable, fixed):", ""]
    lines += markdown_table(["rate", "f = m/m0", "g = P_gr/P_gr0", "q = δ/δ0"], rows)
    rho_f = spearman(rates[fitted_m], f[fitted_m])
    rho_g = spearman(rates[fitted_p], g[fitted_p])
    above = rates > 7500
    held_above = bool(above.any() and not np.any(fitted_m[above] | fitted_p[above]))
    fitted_q = np.array([s.get("q") == "fitted" for s in status] + [False] * (rates.size
                                                                             - len(status)))
    q_ok = bool(np.all(q[fitted_q] <= 1.0 + 1e-9)) if fitted_q.any() else None
    # A part the fit cannot measure (no fitted rate above the static one) is neither passed nor
    # failed: the verdict is "reproduced" only when all four were measured and hold.
    parts = [None if not np.isfinite(rho_f) else rho_f > 0,
             None if not np.isfinite(rho_g) else rho_g < 0, held_above, q_ok]
    measured = [p for p in parts if p is not None]
    def trend(name: str, value: float) -> str:
        if np.isfinite(value):
            return f"ρ(rate, {name}) = {value:+.2f} over the rates where it is fitted"
        return f"{name} fitted at fewer than two rates (no trend to measure)"

    q_text = ("not fitted at any rate" if q_ok is None else
              "≤ 1 where fitted" if q_ok else "exceeds 1 somewhere")
    reason = (f"{trend('f', rho_f)}; {trend('g', rho_g)}; the tail is "
              f"{'held' if held_above else 'fitted somewhere'} above 7,500/s; q {q_text}")
    if not measured:
        verdict = "not measurable yet"
    elif len(measured) == len(parts):
        verdict = _verdict(sum(measured), len(parts))
    else:
        verdict = "partly" if any(measured) else "not reproduced"
    return Claim(7, statement, verdict, reason, tuple(lines), {"f": f, "g": g, "q": q})


def _claim_std_size_effect(grid, std, std_b, fit_report) -> Claim:
    statement = STATEMENTS[8]
    slope, lo, hi = slope_interval(grid.sizes, std, std_b)
    lines = ["Log–log slope of the std of σ_N against D (95 % stratified bootstrap CI):", ""]
    lines += _slope_table(grid, slope, lo, hi, "slope of the std")
    ok = np.isfinite(slope)
    if ok.sum() < 1:
        return Claim(8, statement, "not measurable yet", "no std yet", tuple(lines),
                     {"slope": slope, "ci": (lo, hi)})
    falls = bool(np.all(hi[ok] < 0))
    high = np.flatnonzero(ok & (grid.rates >= 1e5))
    minus_one = bool(high.size) and all(
        _holds(-1.0, lo[k], hi[k], INFORMATIVE_HALF_WIDTH["std"]) for k in high)
    checks = [falls, minus_one]
    model_part = ""
    if fit_report:
        errs = np.array([p["std_error_over_se"] for rr in fit_report["rates"]
                         for p in rr["points"]])
        errs = errs[np.isfinite(errs)]
        if errs.size:
            share = float(np.mean(np.abs(errs) <= 2))
            checks.append(share >= 0.9)
            rms = float(fit_report.get("std_prediction_rms_relative_error", math.nan))
            model_part = (f"; the model's std within 2 SE of the simulated one in "
                          f"{share:.0%} of {errs.size} cells (RMS relative error {rms:.0%})")
            lines += ["", f"Model against simulation: (predicted − simulated std) / SE of the "
                          f"simulated std, over {errs.size} cells: median |error| "
                          f"{np.median(np.abs(errs)):.2f} SE, {share:.0%} within 2 SE."]
        ml_errs = _ml_std_errors(fit_report)
        if ml_errs.size:
            lines += ["", "The same model calibrated by maximum likelihood over every "
                          "realization (the default of `ratescale fit`), whose std curves are "
                          "fitted rather than predicted, since that fit uses the spread of the "
                          f"realizations: median |error| {np.median(np.abs(ml_errs)):.2f} SE, "
                          f"{np.mean(np.abs(ml_errs) <= 2):.0%} of {ml_errs.size} cells within "
                          "2 SE. The mean curve alone leaves the std parameter δ and its rate "
                          "function q weakly determined (the fit report's q); the spread "
                          "determines them. The verdict follows the paper's method, the "
                          "prediction from the mean fit. The model's curves step where the "
                          "fibres of a bundle, ⌈n_b⌉ with n_b = min(D², l0²) / l0s² (Eqs. 5–6), "
                          "grow by one: the spec's whole-number bundle count."]
    if not np.isfinite(lo[ok]).all():
        lines += ["", "An interval of “–” had fewer than half its bootstrap replicates usable "
                      "(cells too thin for a std)."]
    reason = (f"std slope interval {'' if falls else 'not '}below 0 at every rate"
              f"; {'holds' if minus_one else 'does not hold'} −1 at ≥ 10⁵/s" + model_part)
    values = {"slope": slope, "ci": (lo, hi)}
    if fit_report:
        values["ml_std_error_over_se"] = _ml_std_cells(fit_report)
    return Claim(8, statement, _verdict(sum(bool(c) for c in checks), len(checks)), reason,
                 tuple(lines), values)


def _ml_std_cells(fit_report: dict) -> list[dict]:
    """Per cell of the fit, (ML std − simulated std) / SE of the simulated std, from the fit
    report's maximum-likelihood agreement (empty when the report has none); NaN where the
    simulated std is 0 (a cell of equal strengths)."""
    ml = fit_report.get("maximum_likelihood") or {}
    cells = []
    for agreement, rate in zip(ml.get("agreement", ()), fit_report["rates"]):
        for predicted, point in zip(agreement["predicted_std_pa"], rate["points"]):
            with np.errstate(divide="ignore", invalid="ignore"):
                error = np.float64(predicted - point["std_pa"]) / np.float64(point["std_se_pa"])
            cells.append({"rate_per_s": rate["rate_per_s"], "size_m": point["size_m"],
                          "error_over_se": float(error) if np.isfinite(error) else math.nan})
    return cells


def _ml_std_errors(fit_report: dict) -> np.ndarray:
    """The finite errors of :func:`_ml_std_cells`."""
    errors = np.array([c["error_over_se"] for c in _ml_std_cells(fit_report)], dtype=float)
    return errors[np.isfinite(errors)]


def _ratio_claim(number, statement, grid, stat, stat_b, what, above: bool) -> Claim:
    ok_rates = np.flatnonzero(np.isfinite(stat).any(axis=1))
    if ok_rates.size < 2:
        return Claim(number, statement, "not measurable yet", "fewer than two rates")
    low, high = ok_rates[0], ok_rates[-1]
    with np.errstate(divide="ignore", invalid="ignore"):   # a zero std in a tiny resample
        ratio = stat[high] / stat[low]
        lo, hi = _interval(stat_b[:, high] / stat_b[:, low])
    rows = [[format_size(d), _ci(ratio[j], lo[j], hi[j])] for j, d in enumerate(grid.sizes)]
    lines = [f"{what}, {format_rate(grid.rates[high])} over {format_rate(grid.rates[low])}, "
             "per size "
             "(95 % stratified bootstrap CI):", ""] + markdown_table(["size", what], rows)
    ok = np.isfinite(ratio)
    if not ok.any():
        return Claim(number, statement, "not measurable yet", "no size has both rates",
                     tuple(lines))
    passed = (lo[ok] > 1) if above else (hi[ok] < 1)
    leaning = (ratio[ok] > 1) if above else (ratio[ok] < 1)
    n_pass, n_lean = int(np.sum(passed)), int(np.sum(leaning))
    if n_pass == ok.sum():
        verdict = "reproduced"
    elif n_pass or n_lean == ok.sum():
        verdict = "partly"
    else:
        verdict = "not reproduced"
    side = "above" if above else "below"
    reason = (f"{n_pass} of {int(ok.sum())} sizes with the interval {side} 1, "
              f"{n_lean} with the estimate {side} 1")
    return Claim(number, statement, verdict, reason, tuple(lines),
                 {"ratio": ratio, "ci": (lo, hi)})


def _claim_std_rate(grid, std, std_b) -> Claim:
    return _ratio_claim(9, STATEMENTS[9], grid, std, std_b,
                        "std ratio", above=False)


def _claim_dif(grid, mean, mean_b) -> Claim:
    return _ratio_claim(10, STATEMENTS[10], grid, mean, mean_b, "dynamic increase factor",
                        above=True)


def completeness(table: dict, sizes, rates, expected: int) -> dict:
    """Counts per cell and the cells that are missing (none finished) or thin (< ``THIN``,
    or fewer than ``expected`` when that is smaller), and the failures."""
    grid = grid_of(table, sizes, rates)
    count = grid.count()
    bar = min(THIN, expected)
    status = np.asarray(table["status"]).astype(str) if len(table.get("status", ())) else []
    failed = int(np.sum(status == "failed")) if len(status) else 0
    missing = [(float(r), float(d)) for i, r in enumerate(grid.rates)
               for j, d in enumerate(grid.sizes) if count[i, j] == 0]
    thin = [(float(r), float(d), int(count[i, j])) for i, r in enumerate(grid.rates)
            for j, d in enumerate(grid.sizes) if 0 < count[i, j] < bar]
    return {"count": count, "missing": missing, "thin": thin, "failed": failed,
            "expected": expected, "sizes": grid.sizes, "rates": grid.rates}
