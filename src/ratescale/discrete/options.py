"""Solver options of the dynamic fracture simulation (spec §8.E, §9 resolution 4).

All fields are plain scalars so that a campaign TOML ``[solver]`` table maps onto them through
:meth:`SolverOptions.from_mapping`, which rejects unknown keys.

Time-step rule (documented in ``docs/solver.md``)
-------------------------------------------------
The base step is ``dt0 = dt_scale * strain_increment / strain_rate``: the applied strain grows by
``strain_increment`` per step (default 2e-6, about 1/140 of the elastic strain at the facet
strength f_t/E0 = 2.8e-4). Steps are then halved (in powers of two) whenever a converged step
raised the damage of some facet by more than ``damage_increment``, or did not converge, and doubled
back towards ``dt0`` after ``grow_after`` calm steps (max Δω below a quarter of the target). Once
σ_a has dropped below ``stop_drop`` times its maximum, the target is ``damage_increment_after_drop``.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from typing import Any, Mapping

from ratescale.errors import InputError

#: Sparse back-ends and factor precisions (validated here and by ``linsolve.factorize``).
BACKENDS = ("auto", "pardiso", "cholmod", "splu")
PRECISIONS = ("auto", "double", "single")
_ITERATIONS = ("modified_newton", "pcg")
_INITIAL = ("strain_rate", "rest")
_ENERGY = ("step", "first")
_START = ("extrapolate", "predictor")
_GRIPS = ("clamped", "free", "fixed")
_GRIP_BODIES = ("nuclei", "cells")
INTEGRATORS = ("auto", "implicit", "explicit", "quasistatic")
#: Options that came after the paper grid's store; their defaults reproduce its runs.
_ADDED_AFTER_STORES = ("quasistatic_rate_max", "quasistatic_iterations")


@dataclass(frozen=True)
class SolverOptions:
    """Numerical settings of :func:`ratescale.discrete.simulate.simulate`.

    Attributes
    ----------
    tolerance : float
        Relative residual norm and relative energy norm that end the iterations of a step.
    max_iterations : int
        Iterations allowed in one step before it is cut.
    refactor_iterations : int
        After this many iterations without convergence the effective matrix is refactorised at
        the current secant stiffness and Δt, unless the factor was already built at the step's
        committed damage and Δt (at the step's start, or by the previous step's rebuild).
    refactor_dt_ratio : float
        The stored factor (built at Δt_f) is reused while (1 + c/ω₁²)/(1 + c_f/ω₁²) stays
        within this factor squared, with c = 1/(βΔt²) and ω₁ the lowest elastic eigenfrequency
        of the free DOFs (estimated by inverse iteration at each factorisation): that ratio is
        the spread of the spectrum of K̂⁻¹K_eff. Any Δt while Δt ≪ 1/ω₁ (quasi-static steps),
        Δt within this factor once the mass term dominates.
    stall_window, stall_ratio : int, float
        A step gives up (and is cut) once its residual has not fallen below ``stall_ratio`` times
        its earlier best within the last ``stall_window`` iterations, after at least
        2·``stall_window`` iterations (``stall_window`` 0: only ``max_iterations`` ends it).
    anderson_depth : int
        Memory of the Anderson acceleration of the modified-Newton iteration (0: plain).
    energy_reference : str
        What the energy norm |ΔU·R| is compared with: ``"step"`` (the larger of the first
        iteration's value and ‖f‖·‖u_{n+1} − u_n‖) or ``"first"`` (the first iteration's only,
        the OAS convention).
    blas_threads : int
        Threads of the sparse factorisation and solves (MKL/OpenMP, CHOLMOD's BLAS) and of the
        fused facet pass inside the run; numpy's own BLAS stays at one thread (its idle threads
        would spin beside the solver's). 0 leaves every pool as it is. Campaigns run one
        realization per core with 1; a single large run alone on the machine may take 2
        (``docs/decisions/solver.md``, "Threads").
    start : str
        Where the iterations of a step start: ``"extrapolate"`` (u_n plus the last increment
        scaled to Δt) or ``"predictor"`` (the Newmark predictor ũ).
    max_cuts : int
        How many times the step may be halved below ``dt0``; a step that fails at that size
        raises :class:`ratescale.errors.ConvergenceError`.
    dt_scale : float
        Multiplies the automatic base step, implicit or explicit (``check_dt`` reruns with half
        of it).
    strain_increment : float
        Applied strain per base step (dimensionless).
    damage_increment : float
        Largest damage increase of one facet in one accepted step; larger ones are redone with
        a shorter step. 0.5: against 0.2, σ_N within 8e-5 at 50 and 100 µm over seeds and
        unchanged at 200 µm, runs 20–35 % shorter at 1/s from 100 µm on
        (``docs/decisions/solver.md``, "Damage limit per step").
    damage_increment_after_drop : float
        The same limit once σ_a < ``stop_drop`` · max σ_a (until σ_a climbs back): the peak is
        behind and the run only has to reach the stop strain. 1.0 lifts the damage control
        there (steps are then limited by convergence alone); 200 µm, 1/s: 934 steps against
        1 628 with the limit kept, same σ_N (``docs/decisions/solver.md``, "Damage control
        after the drop").
    grow_after : int
        Calm steps after which the step is doubled again (never above ``dt0``). 1: with
        stalled steps given up early a failed growth is cheap, while growing back from a
        localisation event takes ~30 steps at 4 per level (``docs/decisions/solver.md``,
        "Growth of Δt").
    grow_wait_max : int
        Each failed attempt to grow doubles the calm steps required before the next one, up
        to this many. A cap of 1024 keeps a broken 800 µm specimen at sub-nanosecond steps
        for thousands of steps; one cheap failed attempt per 64 steps costs a few per cent
        (``docs/decisions/solver.md``, "Growth of Δt").
    dt : float or None
        Fixed time step [s]; disables the automatic rule and the damage control (tests, studies).
    max_strain : float
        Stop when the applied strain ε̇·t reaches this value.
    max_steps : int
        Hard limit on accepted steps (stop reason ``"max_steps"``).
    stop_drop : float
        Stop when σ_a < ``stop_drop`` · max σ_a ...
    stop_strain_factor : float
        ... and ε_a > ``stop_strain_factor`` · (strain at the maximum) (spec §9 resolution 4).
    stop_separated : bool
        Also stop (reason ``"separated"``) once σ_a < ``stop_drop`` · max σ_a and the damaged
        network provably cannot carry that stress again before the stop strain: the static
        stiffness bound (:mod:`ratescale.discrete.bounds`) times the grip displacement at
        ``stop_strain_factor`` · ε(max) stays below ``stop_drop`` · max σ_a · L·b, and the
        ringing of the broken specimen about its static response cannot lift σ_a back to σ_N
        (energy bound; ``docs/solver.md``, "Separation stop"). σ_N is then the one the spec's
        rule would report; without this a broken quasi-static specimen rings for
        tens of µs at nanosecond steps (``docs/decisions/solver.md``, "Separation stop").
    backend : str
        Sparse factorisation: ``"auto"`` (MKL PARDISO when ``libmkl_rt`` loads, else CHOLMOD
        when importable, else SuperLU), ``"pardiso"``, ``"cholmod"`` or ``"splu"``
        (:mod:`ratescale.discrete.linsolve`).
    factor_precision : str
        Precision of the stored factor of K_eff and its solves: ``"auto"`` (single with PARDISO,
        double otherwise), ``"double"`` or ``"single"`` (PARDISO only). The residual stays in
        double, so single precision can cost iterations, not accuracy: 400 µm, 1/s, 8 998
        against 8 854 iterations, 199 against 286 s, σ_N 85.53 against 85.51 MPa
        (``docs/decisions/solver.md``, "Factor precision"). The static bound of
        ``stop_separated`` factorises in the same precision and refines its solve in double
        (``bounds.SeparationBound``).
    iteration : str
        ``"modified_newton"`` (default: reuse the factor of an older, stiffer effective
        matrix, accelerated by Anderson mixing) or ``"pcg"`` (conjugate gradients on the
        current secant system, preconditioned by the factor). Steps whose mass term dominates
        (Δt of a few ns) are taken by the explicit scheme under ``integrator="auto"``
        (docs/decisions/solver.md, "Tried and not kept": block Jacobi).
    integrator : str
        Time integration: ``"auto"`` (default), ``"implicit"``, ``"explicit"`` or ``"quasistatic"``
        (:mod:`ratescale.discrete.explicit`). ``"auto"`` runs the whole specimen explicitly when
        Δt0 ≤ ``explicit_step_ratio`` · Δt_explicit (every rate from ~640/s on for AlN), and
        otherwise implicit steps, each taken as explicit sub-steps instead when these cost less
        than the iterations the implicit steps of its level have been taking
        (``handover_iteration_cost``; docs/decisions/solver.md, "Explicit or implicit").
        ``"quasistatic"`` (:mod:`ratescale.discrete.quasistatic`) takes the first steps as
        static equilibrium without inertia, sharing the implicit scheme's stored factor, and
        the run from the first step whose static iteration fails twice, or whose σ_a falls
        below its maximum, as ``"auto"`` does; refused where ``"auto"`` runs explicitly
        (inertia shapes the response there). σ_N within 0.5 % of ``"auto"`` at 1/s, no faster
        (``docs/decisions/solver.md``, "A quasi-static path to the peak").
    quasistatic_rate_max : float
        ``"auto"`` takes the static path too at rates up to this one [1/s]; 0 (default):
        never, as it buys no time (``docs/solver.md``, "Quasi-static path to the peak").
    quasistatic_iterations : int
        Iterations of the second, patient try of a static step that stalled (factor rebuilt at
        the step's damage, no stall stop): 200; 0 hands over at the first stall.
    explicit_safety : float
        The explicit step Δt_explicit is this fraction of Δt_crit = 2/ω_max of the intact
        network (< 1 for stability).
    explicit_step_ratio : float
        How many explicit steps an implicit base step may span for ``"auto"`` to run the whole
        specimen explicitly: 8 (an implicit step costs at least a few iterations, each a force
        pass and a solve; 100 µm, 10³/s, 5.2 explicit steps per base step: 0.81 s against
        4.45 s, median of 20 seeds).
    handover_substeps : int
        The most explicit sub-steps one implicit step of an ``"auto"`` run may be replaced by:
        1024 (≈ 340 ns for AlN, a sixth of the quasi-static base step). It bounds what a
        stale estimate can cost: a level's implicit cost is only re-counted on implicit steps.
    handover_iteration_cost : float
        What one implicit iteration (a force pass, a solve with the stored factor, the
        Anderson update, factorisations spread over them) costs in explicit sub-steps (a force
        pass and a 6×6 product per body): 7, measured at 200–800 µm on one thread. An implicit
        step is taken as ``n`` explicit sub-steps when ``n`` < 7 × the iterations the implicit
        steps of its level have been taking (docs/decisions/solver.md, "Explicit or
        implicit").
    initial_velocity : str
        ``"strain_rate"`` (v1 = ε̇·x1 on every nucleus, spec §5) or ``"rest"`` (wave tests).
    grip : str
        Rotations of the loaded nuclei (those on the faces x1 = 0 and x1 = D):
        ``"clamped"`` holds them at zero (default), ``"free"`` leaves them free as spec §5 reads
        literally. With free grips the half- and quarter-cells on the loaded edges rotate and
        concentrate strain: nominal modulus ≈ 220 GPa instead of ≈ 280 and a quasi-static
        strength of ≈ 80 MPa instead of the paper's ≈ 120 at 50 µm
        (``docs/decisions/solver.md``, "Grips"). ``"fixed"`` also holds u2 and u3 of the
        gripped bodies at zero: rigid plates glued to the loaded faces (no lateral contraction
        there).
    grip_bodies : str
        Which bodies the grips hold: ``"cells"`` (default), every body whose cell touches the
        face x1 = 0 or x1 = D (``meso.boundaries``), i.e. everything a rigid plate on the face
        would hold: the on-face nuclei and the cells of nearby inner nuclei that reach the face
        between them, or, on a face without nuclei (``generate(bare_faces=...)``), the cut
        cells there; ``"nuclei"``, only the bodies whose nucleus lies on the face (spec §5
        read literally), which leaves 6–7 % of the face on cells that do not move with it: a
        weak boundary layer that draws quasi-static cracks (``docs/decisions/solver.md``,
        "Boundary layer at the grips").
    """

    tolerance: float = 1e-5
    max_iterations: int = 40
    refactor_iterations: int = 25
    refactor_dt_ratio: float = 4.0
    anderson_depth: int = 16
    stall_window: int = 10
    stall_ratio: float = 0.9
    energy_reference: str = "step"
    start: str = "extrapolate"
    blas_threads: int = 1
    max_cuts: int = 24
    dt_scale: float = 1.0
    strain_increment: float = 2e-6
    damage_increment: float = 0.5
    damage_increment_after_drop: float = 1.0
    grow_after: int = 1
    grow_wait_max: int = 64
    dt: float | None = None
    max_strain: float = 0.02
    max_steps: int = 100_000
    stop_drop: float = 0.5
    stop_strain_factor: float = 1.2
    stop_separated: bool = True
    backend: str = "auto"
    factor_precision: str = "auto"
    iteration: str = "modified_newton"
    integrator: str = "auto"
    quasistatic_rate_max: float = 0.0
    quasistatic_iterations: int = 200
    explicit_safety: float = 0.9
    explicit_step_ratio: float = 8.0
    handover_substeps: int = 1024
    handover_iteration_cost: float = 7.0
    initial_velocity: str = "strain_rate"
    grip: str = "clamped"
    grip_bodies: str = "cells"

    def __post_init__(self) -> None:
        positive = ("tolerance", "dt_scale", "strain_increment", "damage_increment",
                "damage_increment_after_drop", "max_strain", "explicit_safety",
                "explicit_step_ratio", "handover_iteration_cost")
        for name in positive:
            value = getattr(self, name)
            if not (isinstance(value, (int, float)) and 0 < value < float("inf")):
                raise InputError(f"solver option {name}={value!r} must be a positive finite "
                                 "number")
        if not (isinstance(self.stall_window, int) and self.stall_window >= 0):
            raise InputError(
                f"solver option stall_window={self.stall_window!r} must be an integer >= 0")
        if not (isinstance(self.stall_ratio, (int, float)) and 0 < self.stall_ratio <= 1):
            raise InputError(f"solver option stall_ratio={self.stall_ratio!r} must lie in (0, 1]")
        for name in ("max_iterations", "refactor_iterations", "grow_after", "grow_wait_max",
                     "max_steps", "handover_substeps"):
            value = getattr(self, name)
            if not (isinstance(value, int) and value >= 1):
                raise InputError(f"solver option {name}={value!r} must be an integer >= 1")
        if not (isinstance(self.quasistatic_rate_max, (int, float))
                and 0 <= self.quasistatic_rate_max < float("inf")):
            raise InputError(f"solver option quasistatic_rate_max={self.quasistatic_rate_max!r} "
                             "must be a finite rate >= 0 (1/s)")
        if not (isinstance(self.quasistatic_iterations, int) and self.quasistatic_iterations >= 0):
            raise InputError(f"solver option quasistatic_iterations="
                             f"{self.quasistatic_iterations!r} must be an integer >= 0 (0: no second try)")
        if not (isinstance(self.blas_threads, int) and self.blas_threads >= 0):
            raise InputError(
                f"solver option blas_threads={self.blas_threads!r} must be an integer >= 0")
        if not (isinstance(self.anderson_depth, int) and 0 <= self.anderson_depth <= 50):
            raise InputError(
                f"solver option anderson_depth={self.anderson_depth!r} must be an integer in 0..50")
        if not (isinstance(self.refactor_dt_ratio, (int, float)) and self.refactor_dt_ratio >= 1):
            raise InputError(
                f"solver option refactor_dt_ratio={self.refactor_dt_ratio!r} must be >= 1")
        if not (isinstance(self.max_cuts, int) and 0 <= self.max_cuts <= 60):
            raise InputError(f"solver option max_cuts={self.max_cuts!r} must be an integer in 0..60")
        if self.dt is not None and not (isinstance(self.dt, (int, float)) and self.dt > 0):
            raise InputError(f"solver option dt={self.dt!r} must be a positive time step [s] or None")
        if not 0 < self.stop_drop < 1:
            raise InputError(f"solver option stop_drop={self.stop_drop!r} must lie in (0, 1)")
        if not self.stop_strain_factor >= 1:
            raise InputError(
                f"solver option stop_strain_factor={self.stop_strain_factor!r} must be >= 1")
        for name, allowed in (("backend", BACKENDS), ("factor_precision", PRECISIONS),
                              ("iteration", _ITERATIONS),
                              ("initial_velocity", _INITIAL), ("energy_reference", _ENERGY), ("start", _START),
                              ("grip", _GRIPS), ("grip_bodies", _GRIP_BODIES),
                              ("integrator", INTEGRATORS)):
            if getattr(self, name) not in allowed:
                raise InputError(
                    f"solver option {name}={getattr(self, name)!r}; allowed: {', '.join(allowed)}")

    @classmethod
    def from_mapping(cls, mapping: Mapping[str, Any]) -> "SolverOptions":
        """Build from a dict (e.g. a TOML table); unknown keys raise :class:`InputError`."""
        known = {f.name for f in dataclasses.fields(cls)}
        unknown = sorted(set(mapping) - known)
        if unknown:
            raise InputError(
                f"unknown solver option(s) {', '.join(unknown)}; allowed: {', '.join(sorted(known))}")
        return cls(**dict(mapping))

    def replace(self, **changes: Any) -> "SolverOptions":
        """A copy with some fields changed (validated again)."""
        return dataclasses.replace(self, **changes)

    def to_dict(self) -> dict:
        """The options as a JSON-ready dict; options added after stores were written are left
        out where they hold their defaults, which reproduce the older runs (the quasi-static path
        off), so those stores keep their digest (``ratescale.campaign.spec``)."""
        data = dataclasses.asdict(self)
        defaults = {f.name: f.default for f in dataclasses.fields(self)}
        for name in _ADDED_AFTER_STORES:
            if data[name] == defaults[name]:
                del data[name]
        return data
