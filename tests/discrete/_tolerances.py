"""Tolerances that come from the solver's numerics (tests only)."""

from __future__ import annotations


def iteration_scatter(tolerance: float, *results) -> float:
    """Relative difference allowed between the nominal strengths of runs that solve the same
    step equations to the same iteration tolerance by different means (another factor, its
    precision, another iteration).

    Each accepted step leaves a residual of at most ``tolerance`` relative to the force scale,
    so each step's stress may differ by that fraction; carried along the loading path without
    amplification, these add up to at most n·tolerance over the n steps before the peak (the
    larger n of the runs compared). Two valid runs typically differ far less (random signs).
    """
    return tolerance * max(r.peak_index for r in results)
