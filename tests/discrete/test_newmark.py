"""Elastic dynamics of the two schemes (implicit Newmark, explicit central differences): energy,
wave speed, order of accuracy."""

import numpy as np
import pytest

from ratescale.discrete.explicit import CentralDifference
from ratescale.discrete.network import Network
from ratescale.discrete.newmark import Newmark
from ratescale.discrete.options import SolverOptions
from ratescale.discrete.simulate import simulate
from ratescale.meso.lattice import cubic_lattice

from _discrete_elastic import ElasticLaw, free_vibration as _free_vibration

# Once per available sparse back-end (conftest.py).
pytestmark = pytest.mark.usefixtures("sparse_backend")

E0, RHO = 530e9, 3260.0


def _energy(network, st):
    m = network.meso
    elastic = 0.5 * np.sum(m.facet_area * m.facet_length * np.sum(st.traction * st.strain, axis=1))
    return network.kinetic_energy(st) + elastic


@pytest.mark.parametrize("iteration", ["modified_newton", "pcg"])
def test_elastic_energy_conserved_over_long_run(iteration):
    meso = cubic_lattice((6, 5, 3), 5e-6)
    period = 2 * 25e-6 / np.sqrt(E0 / RHO)  # two transits of the longest dimension
    dt = period / 40
    options = SolverOptions(iteration=iteration)
    network, states = _free_vibration(meso, dt, 20 * period, options)
    energies = np.array([_energy(network, s) for s in states])
    drift = np.abs(energies - energies[0]) / energies[0]
    # Average acceleration conserves the energy of a linear system exactly when each step's
    # equations are solved exactly. What a step leaves is the residual r = M a + K u (no
    # prescribed DOFs here), and then, exactly (from u₁ − u₀ = ½Δt (v₀ + v₁) and
    # v₁ − v₀ = ½Δt (a₀ + a₁)),
    #     E₁ − E₀ = ½ (u₁ − u₀)·(r₀ + r₁).
    # How small r is depends on the iteration and the factor: to rounding with a double
    # factor, to the iteration tolerance with a single-precision factor (PARDISO's default) or
    # with PCG's inexact solves. So the test checks the identity, which holds for every
    # back-end, precision and iteration, and the specified 0.1 % bound.
    residuals = [network.M @ s.a + s.f_int for s in states]
    residual_work = np.concatenate([[0.0], np.cumsum(
        [0.5 * (b.u - a.u) @ (ra + rb)
         for a, b, ra, rb in zip(states, states[1:], residuals, residuals[1:])])])
    # Rounding of the energies and of the residual work: each is a sum over the n DOFs or
    # facets, accurate to n·ε of the energy (the dot-product bound γ_n), once per step.
    n_steps, n = len(states) - 1, network.n_dof
    rounding = n_steps * n * np.finfo(float).eps
    assert np.max(np.abs(energies - energies[0] - residual_work)) <= rounding * energies[0]
    # Each accepted step met ‖r‖ ≤ tol·F_ref, F_ref = max(‖f_int‖, ‖M a‖).
    for s, r in zip(states[1:], residuals[1:]):
        f_ref = max(np.linalg.norm(s.f_int), np.linalg.norm(network.M @ s.a))
        assert np.linalg.norm(r) <= options.tolerance * f_ref
    assert drift.max() <= 1e-3


@pytest.mark.parametrize("scheme", ["implicit", "explicit"])
def test_time_step_halving_converges_at_second_order(scheme):
    # Average acceleration and central differences are both second order. (The largest step,
    # t_end/10 = 1.6e-10 s, is below this lattice's explicit limit 2/ω_max.)
    meso = cubic_lattice((5, 4, 3), 5e-6)
    t_end = 20e-6 / np.sqrt(E0 / RHO)
    dts = t_end / np.array([10, 20, 40, 80])
    finals = [_free_vibration(meso, dt, t_end, scheme=scheme)[1][-1].u for dt in dts]
    ref = _free_vibration(meso, t_end / 640, t_end, scheme=scheme)[1][-1].u
    err = np.array([np.linalg.norm(u - ref) for u in finals])
    slope = np.polyfit(np.log(dts), np.log(err), 1)[0]
    assert slope == pytest.approx(2.0, abs=0.15)


@pytest.mark.parametrize("scheme", ["implicit", "explicit"])
def test_wave_arrival_matches_elastic_wave_speed(scheme):
    a = 5e-6
    meso = cubic_lattice((81, 2, 2), a)
    c = np.sqrt(E0 / RHO)  # longitudinal waves along a chain of cubes: modulus E0
    D = meso.size[0]
    v0 = 0.1
    # Only u1 is free: a longitudinal chain (the face nuclei of this 2x2 cross-section sit
    # off the facet centroids, so free rotations would add eccentric-spring bending).
    n = meso.n_bodies
    x1 = np.rint(meso.nuclei[:, 0] / a).astype(int)
    hi = np.flatnonzero(x1 == 80)
    lo = np.flatnonzero(x1 == 0)
    others = np.setdiff1d(np.arange(6 * n), 6 * np.arange(n))
    prescribed = np.concatenate([6 * lo, 6 * hi, others])
    vel = np.concatenate([np.zeros(lo.size), np.full(hi.size, v0), np.zeros(others.size)])
    network = Network(meso, ElasticLaw(meso.n_facets), prescribed, vel)
    stepper = Newmark(network) if scheme == "implicit" else CentralDifference(network)
    state = network.initial_state()
    dt = 0.05 * a / c
    times, reaction = [0.0], [0.0]
    area = meso.size[1] * meso.size[2]
    while state.t < 1.6 * D / c:
        state = stepper.step(state, dt).state
        times.append(state.t)
        reaction.append(-np.sum(network.reaction(state)[: lo.size]) / area)
    times, reaction = np.array(times), np.array(reaction)
    sigma = RHO * c * v0
    # The step velocity launches σ = ρ c v0; the fixed end doubles it, so the front reaches
    # x1 = 0 (half of the doubled plateau) at t = D/c.
    t_arrival = times[np.flatnonzero(reaction >= sigma)[0]]
    assert t_arrival == pytest.approx(D / c, rel=0.05)
    assert np.max(np.abs(reaction[times < 0.8 * D / c])) < 0.02 * sigma
    late = (times > 1.2 * D / c)
    assert np.mean(reaction[late]) == pytest.approx(2 * sigma, rel=0.1)


def test_quasi_static_elastic_lattice_modulus_and_reactions():
    meso = cubic_lattice((5, 4, 3), 5e-6)
    law = ElasticLaw(meso.n_facets)
    res = simulate(meso, law, 1.0, SolverOptions(max_strain=2e-5))
    cur = res.curves()
    # Uniform strain is the exact solution: σ = E0 ε on the fabric and at both faces.
    np.testing.assert_allclose(cur["stress_pa"][1:], E0 * cur["strain"][1:], rtol=1e-9)
    np.testing.assert_allclose(cur["reaction_stress_x1min_pa"][1:], E0 * cur["strain"][1:], rtol=1e-9)
    np.testing.assert_allclose(cur["reaction_stress_x1max_pa"][1:], E0 * cur["strain"][1:], rtol=1e-9)
    s = res.summary()
    assert s["stop_reason"] == "max_strain"
    assert s["energy_error"] < 1e-9
