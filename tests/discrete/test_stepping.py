"""The time-step control's rules (cuts, rejections, growth and its back-off), the Δt-halving
check the CLI shares, and the stop rules' description."""

import numpy as np
import pytest

from ratescale.discrete.network import State, StepOutcome
from ratescale.discrete.options import SolverOptions
from ratescale.discrete.result import Result
from ratescale.discrete.stepping import (StepControl, base_time_step, check_time_step,
                                         halved_time_step, time_step_change)
from ratescale.discrete.stopping import SeparationChecks, describe
from ratescale.errors import ConvergenceError

_STATE = State(1e-6, *(np.zeros(6),) * 3, None, None, None, np.zeros(6))
_FAILED = StepOutcome(None, 40, 1e-3, "too many iterations")


def test_base_step_and_halving():
    opts = SolverOptions(dt_scale=0.5)
    assert base_time_step(10.0, opts) == 0.5 * opts.strain_increment / 10.0
    assert halved_time_step(opts).dt_scale == 0.25
    fixed = SolverOptions(dt=4e-9)
    assert base_time_step(10.0, fixed) == 4e-9 and halved_time_step(fixed).dt == 2e-9


def test_cuts_halve_the_step_until_max_cuts():
    control = StepControl(1e-6, True, SolverOptions(max_cuts=2))
    for level in (1, 2):
        control.cut(_STATE, 0, 1.0, control.dt, _FAILED)
        assert control.level == level and control.dt == 1e-6 / 2**level
    with pytest.raises(ConvergenceError, match=r"t = 1e-06 s \(step 1.*after 2 halvings"):
        control.cut(_STATE, 0, 1.0, control.dt, _FAILED)
    assert control.cuts == 3


def test_a_rejection_jumps_to_the_step_that_should_meet_the_damage_limit():
    control = StepControl(1e-6, True, SolverOptions())
    assert not control.rejects(0.4, 0.5)
    assert control.rejects(0.5 * 5.0, 0.5)  # 5 × the limit: ceil(log2 5) = 3 levels
    assert control.level == 3 and control.rejections == 1
    # Without adaptation (fixed or all-explicit steps) nothing is rejected.
    assert not StepControl(1e-6, False, SolverOptions()).rejects(10.0, 0.5)


def test_calm_steps_grow_the_step_and_a_failed_growth_backs_off():
    opts = SolverOptions(grow_after=1, grow_wait_max=4)
    control = StepControl(1e-6, True, opts)
    control.level = 3
    control.accepted(0.0, 0.5, True)  # calm (below a quarter of the limit): grows at once
    assert control.level == 2 and control.max_level == 3
    control.cut(_STATE, 1, 1.0, control.dt, _FAILED)  # the grown step failed: wait doubles
    control.accepted(0.0, 0.5, True)
    assert control.level == 3  # one calm step is no longer enough
    control.accepted(0.0, 0.5, True)
    assert control.level == 2
    # A step with damage above a quarter of the limit is not calm; an unfinished macro step
    # is not counted.
    control.accepted(0.2, 0.5, True)
    control.accepted(0.0, 0.5, False)
    assert control.level == 2


def test_time_step_change_is_relative_to_the_half_step_run():
    def result(sigma):
        curves = {"stress_pa": np.array([0.0, sigma]), "strain": np.array([0.0, 1e-4])}
        return Result(curves, {})

    runs = []

    def run(opts):
        runs.append(opts)
        return result(100.0 if len(runs) == 1 else 101.0)

    first, half, change = check_time_step(run, SolverOptions())
    assert [o.dt_scale for o in runs] == [1.0, 0.5]
    assert change == time_step_change(first, half) == pytest.approx(1.0 / 101.0)


def test_separation_checks_wait_for_steps_and_work():
    checks = SeparationChecks()
    assert checks.due(10, 0.0)  # the first step below the drop level
    assert not checks.due(17, 1e6)  # 8 steps at least
    assert not checks.due(18, 255.0)  # ... and the least work since the last check
    assert checks.due(18, 256.0)


def test_stop_reasons_are_described_with_the_options_numbers():
    text = describe("softened", SolverOptions(stop_drop=0.4, stop_strain_factor=1.5))
    assert "0.4 max" in text and "1.5 ε(max)" in text
    assert "0.5 max σ_a" in describe("separated", SolverOptions())
    assert describe("elsewhere", SolverOptions()) == "elsewhere"
