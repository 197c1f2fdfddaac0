"""What a run will hold in memory, estimated before it starts, and the refusal of a run that
would not fit (``docs/solver.md``, "Memory").

Peak resident memory of one ``simulate`` process, measured (``ru_maxrss``, one thread, PARDISO,
seed 1; ``benchmarks/results/simulate_memory.json``, ``separation_check_phases.json`` and
``simulate.json``), grows about as the body count:

===========  ========  ===============  ===============
D            bodies    1/s (factors)    10⁴/s (explicit)
===========  ========  ===============  ===============
200 µm        2 119     0.33 GB          0.21 GB
400 µm        8 235     0.64 GB          0.31 GB
800 µm       32 073     1.98 GB          0.47 GB
1.6 mm      125 057     7.63 GB          —
===========  ========  ===============  ===============

(at 1.6 mm the peak of the phases up to and past a separation check). Above a 0.22 GB
interpreter-and-libraries base, the factor path's memory is at most 3.9·10⁻⁵ GB · n^1.04 (the
upper fit of these points, 1–7 % above them; the factor of a thin slab fills as n log n), the
explicit path's 1.3·10⁻⁵ GB · n. The estimate is a fit, not a bound: it leaves a fifth of the
available memory unclaimed. Runs with ``factor_precision="double"`` hold twice the factor: at
1.6 mm a double-precision separation check alone peaks at 9.0 GB
(``benchmarks/results/separation_check.json``), inside that fifth.
"""

from __future__ import annotations

import os

from ratescale.errors import InputError

_BASE_GB = 0.22
_FACTOR_GB, _FACTOR_EXPONENT = 3.9e-5, 1.04
_EXPLICIT_GB = 1.3e-5
#: The fraction of the available memory a run may claim.
USABLE_FRACTION = 0.8


def estimate_gb(n_bodies: int, factorizes: bool) -> float:
    """Estimated peak resident memory [GB] of a run over ``n_bodies`` bodies, with sparse
    factors (``factorizes``: implicit or quasi-static steps) or explicit steps only."""
    if factorizes:
        return _BASE_GB + _FACTOR_GB * float(n_bodies) ** _FACTOR_EXPONENT
    return _BASE_GB + _EXPLICIT_GB * float(n_bodies)


def available_gb() -> float | None:
    """Memory available to a new process [GB] (``MemAvailable`` of ``/proc/meminfo``; None
    where that is unknown)."""
    try:
        with open("/proc/meminfo", encoding="ascii") as handle:
            for line in handle:
                if line.startswith("MemAvailable:"):
                    return float(line.split()[1]) * 1024 / 1e9
    except OSError:
        return None
    return None


def check_fits(n_bodies: int, factorizes: bool, available: float | None = None) -> float:
    """Refuse (:class:`InputError`) a run whose estimated memory exceeds
    :data:`USABLE_FRACTION` of the available memory; returns the estimate [GB].

    ``RATESCALE_MEMORY_CHECK=0`` skips the refusal (a machine whose ``MemAvailable`` does not
    count what the run may use, e.g. reclaimable caches under a container limit).
    """
    estimate = estimate_gb(n_bodies, factorizes)
    if os.environ.get("RATESCALE_MEMORY_CHECK", "1") == "0":
        return estimate
    available = available_gb() if available is None else available
    if available is not None and estimate > USABLE_FRACTION * available:
        path = "sparse factors (implicit/quasi-static steps)" if factorizes else "explicit steps"
        raise InputError(
            f"a run over {n_bodies} bodies with {path} needs about {estimate:.1f} GB, more than "
            f"{USABLE_FRACTION:.0%} of the {available:.1f} GB available: use a machine with "
            "more memory, a smaller specimen, or a rate the explicit scheme runs "
            "(RATESCALE_MEMORY_CHECK=0 skips this check)")
    return estimate
