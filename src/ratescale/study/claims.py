"""What the paper claims: the ten statements, the rule that decides each verdict and its
thresholds, and the :class:`Claim` a measurement of one returns.

Numbered as in ``docs/validation.md``. The rules are text (printed beside each verdict) and
the thresholds they name are constants here, so that the code testing a claim
(:mod:`ratescale.study.verdicts`, :mod:`ratescale.study.model_verdicts`) and the text say the
same thing.
"""

from __future__ import annotations

from dataclasses import dataclass, field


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

#: The size whose damage maps the paper shows (Fig. 6).
FIG6_SIZE = 400e-6

#: The random field's correlation length l_a (m) and point CoV where the store's campaign does
#: not say (the defaults of :class:`ratescale.meso.fields.FieldSpec`, the paper's values).
FIELD_CORRELATION_LENGTH = 24e-6
FIELD_COV = 0.2
#: Claim 8's D⁻¹ law (Eq. 27) is tested on the sizes at least this many correlation lengths
#: across (D ≥ 4 l_a): below, the field mean over the specimen is not yet averaged out and its
#: own std saturates (``ratescale.stats.field_average``).
WELL_ABOVE_FIELD = 4.0
#: Claim 6: "about constant" is l0 within this factor of l0s.
L0_FACTOR = 2.0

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
    6: "each of the three parts is a value against a 95 % interval of the calibration: (a) up "
       f"to 10⁴/s, l0/l0s within a factor {L0_FACTOR:g} (its interval, with the errors of l0 "
       f"and l0s combined, overlaps [1/{L0_FACTOR:g}, {L0_FACTOR:g}] and spans at most a factor "
       f"{L0_FACTOR ** 2:g}: holds; lies outside: fails); (b) l0(5×10⁴/s)/l0(3×10⁴/s) above 1 "
       "(interval above 1: holds; below 1: fails); (c) l0 above the largest size at every rate "
       "≥ 10⁵/s (interval above it: holds; below it: fails). A part whose l0 is not identified "
       "(held by the fit, or set very large: unbounded above, no interval) is not testable, "
       "and one whose interval straddles its boundary is undecided: neither counts. Reproduced "
       "when all three hold, partly when some hold, not reproduced when every decided part "
       "fails, not testable when none is decided",
    7: "reproduced when f (= m/m0) rises and g (= P_gr/P_gr0) falls with rate where fitted "
       "(Spearman), the tail is held (not identifiable) above 7,500/s, and q ≤ 1 where fitted; "
       "a part the fit cannot measure (too few fitted rates) counts for neither; partly when "
       "some hold",
    8: "reproduced when the std's size slope over every size is negative at every rate "
       "(interval below 0), at ≥ 10⁵/s the slope over the sizes well above the field's "
       f"correlation length (D ≥ {WELL_ABOVE_FIELD:g} l_a) has an interval holding −1 (Eq. 27) "
       f"with a half-width of at most {INFORMATIVE_HALF_WIDTH['std']}, and the model's std "
       "lies within 2 SE of the simulated one in ≥ 90 % of the cells; partly when some hold",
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
    verdict: str            # "reproduced", "partly", "not reproduced", "not testable" (the
                            # data are there, the calibration does not identify what the
                            # rule needs), "not measurable yet" (no data or no calibration)
    reason: str
    lines: tuple = ()       # Markdown lines of the measured numbers (tables, sentences)
    values: dict = field(default_factory=dict)   # the key numbers, for tests and JSON


def verdict_of(score: int, of: int) -> str:
    """The verdict of a claim whose rule has ``of`` parts, ``score`` of them holding."""
    return "reproduced" if score == of else ("partly" if score > 0 else "not reproduced")
