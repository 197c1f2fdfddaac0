"""The options that change how a run or a step's iteration starts and ends, each against the
default: ``start="predictor"``, ``energy_reference="first"``, ``initial_velocity="rest"``."""

import numpy as np
import pytest

from ratescale.discrete.law import FacetLaw
from ratescale.discrete.loading import initial_velocity, loading
from ratescale.discrete.material import default_material
from ratescale.discrete.network import Network
from ratescale.discrete.newmark import BETA, Newmark
from ratescale.discrete.options import SolverOptions
from ratescale.discrete.simulate import simulate
from ratescale.meso.geometry import generate

from _tolerances import iteration_scatter

# Once per available sparse back-end (conftest.py).
pytestmark = pytest.mark.usefixtures("sparse_backend")


@pytest.fixture(scope="module")
def specimen():
    meso = generate((40e-6, 40e-6, 10e-6), 6e-6, np.random.default_rng(8))
    return meso, FacetLaw.build(default_material(), meso.facet_length)


@pytest.fixture(scope="module")
def reference(sparse_backend, specimen):
    """The default (extrapolated start, "step" energy reference), implicit at 1/s."""
    return simulate(*specimen, 1.0, SolverOptions(integrator="implicit"))


def _same_strength(result, reference):
    tol = SolverOptions().tolerance
    assert result.summary()["stop_reason"] == reference.summary()["stop_reason"] == "softened"
    assert result.nominal_strength == pytest.approx(
        reference.nominal_strength, rel=iteration_scatter(tol, result, reference))


def test_the_iterations_start_from_the_extrapolated_increment_or_the_predictor(specimen):
    meso, law = specimen
    dofs, vel = loading(meso, 1.0, "clamped", "cells")
    network = Network(meso, law, dofs, vel)
    state = network.initial_state(initial_velocity(meso, 1.0, SolverOptions()))
    state = Newmark(network).step(state, 2e-6).state  # a state with an increment
    dt = 1e-6
    u_tilde = state.u + dt * state.v + (0.5 - BETA) * dt * dt * state.a
    grip = state.u[dofs] + dt * vel
    starts = {}
    for start in ("extrapolate", "predictor"):
        starts[start] = Newmark(network, SolverOptions(start=start))._start(state, dt, u_tilde)
        np.testing.assert_array_equal(starts[start][dofs], grip)
    free = network.free
    np.testing.assert_array_equal(starts["predictor"][free], u_tilde[free])
    extrapolated = state.u + (dt / state.dt) * state.increment
    np.testing.assert_array_equal(starts["extrapolate"][free], extrapolated[free])


def test_predictor_start_gives_the_same_strength_at_a_higher_cost(specimen, reference):
    # In slow loading the undamped Newmark velocity alternates from step to step and the
    # predictor carries that noise into the first guess (docs/decisions/solver.md): the same
    # answer, several times the iterations (here ~4x).
    r = simulate(*specimen, 1.0, SolverOptions(integrator="implicit", start="predictor"))
    _same_strength(r, reference)
    assert r.summary()["iterations"] > 2 * reference.summary()["iterations"]


def test_first_energy_reference_is_the_stricter_test(specimen, reference):
    # |ΔU·R| against the first correction's energy alone ("first", the OAS convention) or
    # against the larger of it and the step's work scale ("step", default).
    meso, law = specimen
    dofs, vel = loading(meso, 1.0)
    network = Network(meso, law, dofs, vel)
    tol = SolverOptions().tolerance
    R, last_step = np.array([1.0, 0.0]), np.array([1.0, 5.0])  # energy |ΔU·R| = 1
    energy0, work_scale = 1e-2 / tol, 1e2 / tol
    step = Newmark(network, SolverOptions(energy_reference="step"))
    first = Newmark(network, SolverOptions(energy_reference="first"))
    assert step._energy_converged(R, last_step, energy0, work_scale)
    assert not first._energy_converged(R, last_step, energy0, work_scale)
    r = simulate(meso, law, 1.0, SolverOptions(integrator="implicit", energy_reference="first"))
    _same_strength(r, reference)
    assert r.summary()["iterations"] > reference.summary()["iterations"]


def test_rest_start_moves_only_the_grips(specimen):
    # "rest": the nuclei start at rest but for the grips' own velocities (a wave test), against
    # v1 = ε̇·x1 everywhere (spec §5).
    meso, law = specimen
    rate = 1e4
    grips = loading(meso, rate, "clamped", "cells")
    network = Network(meso, law, *grips)
    runs = {}
    for start in ("strain_rate", "rest"):
        opts = SolverOptions(initial_velocity=start)
        state = network.initial_state(initial_velocity(meso, rate, opts))
        runs[start] = simulate(meso, law, rate, opts).summary(), state
        assert runs[start][0]["initial_kinetic_energy_j"] == pytest.approx(
            network.kinetic_energy(state), rel=1e-12)
        assert runs[start][0]["stop_reason"] == "softened"
    rest = runs["rest"][1]
    assert np.all(rest.v[network.free] == 0.0)
    np.testing.assert_array_equal(rest.v[network.prescribed], network.prescribed_velocity)
    assert np.any(runs["strain_rate"][1].v[network.free] != 0.0)
    assert (runs["rest"][0]["initial_kinetic_energy_j"]
            < runs["strain_rate"][0]["initial_kinetic_energy_j"])
    assert runs["rest"][0]["nominal_strength_pa"] != runs["strain_rate"][0]["nominal_strength_pa"]
