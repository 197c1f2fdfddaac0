"""The explicit central-difference scheme: its conserved energy, its stability limit, the
accelerations of gripped bodies, the automatic choice, and its answers against the implicit
scheme. (Second-order convergence and the wave arrival are in test_newmark.py, for both.)"""

import numpy as np
import pytest
import scipy.sparse.linalg as spla

from ratescale.discrete.explicit import CentralDifference
from ratescale.discrete.law import FacetLaw
from ratescale.discrete.material import default_material
from ratescale.discrete.loading import loading
from ratescale.discrete.network import Network
from ratescale.discrete.newmark import Newmark
from ratescale.discrete.options import SolverOptions
from ratescale.discrete.simulate import simulate
from ratescale.errors import ConvergenceError, InputError
from ratescale.meso.geometry import generate
from ratescale.meso.lattice import cubic_lattice

from _discrete_elastic import ElasticLaw, free_vibration

E0, RHO = 530e9, 3260.0


def test_modified_energy_is_kept_and_bounds_the_energy():
    # For M ü + K u = 0, central differences keep H = ½vᵀMv + ½uᵀKu − (Δt²/8) aᵀMa exactly, and
    # 0 ≤ E − H = (Δt²/8) aᵀMa ≤ (Δt ω_max)²/4 · ½uᵀKu, since aᵀMa = uᵀK M⁻¹K u ≤ ω_max² uᵀKu.
    # So the true energy E stays in [H, H / (1 − (Δt ω_max)²/4)] for ever: bounded, no drift.
    meso = cubic_lattice((6, 5, 3), 5e-6)
    probe = CentralDifference(Network(meso, ElasticLaw(meso.n_facets),
                                      np.array([], dtype=np.int64), np.array([])))
    omega_max = probe.highest_frequency()
    dt = 0.9 * 2.0 / omega_max
    period = 2 * 25e-6 / np.sqrt(E0 / RHO)
    network, states = free_vibration(meso, dt, 20 * period, scheme="explicit")
    kinetic = np.array([network.kinetic_energy(s) for s in states])
    elastic = np.array([0.5 * float(s.u @ s.f_int) for s in states])
    correction = np.array([dt * dt / 8 * float(s.a @ (network.M @ s.a)) for s in states])
    energy = kinetic + elastic
    modified = energy - correction
    # Rounding: each sum over the n DOFs is exact to n·ε of the energy, once per step.
    rounding = len(states) * network.n_dof * np.finfo(float).eps
    assert np.ptp(modified) <= rounding * modified[0]
    # The Lanczos ω_max is within 1e-4 of the true one (from below), hence the 1e-3 margin.
    ratio = (dt * omega_max) ** 2 / 4 * (1 + 1e-3)
    assert np.all(energy >= modified * (1 - rounding))
    assert np.all(energy <= modified / (1 - ratio))
    assert np.all(elastic[1:] > 0)


def test_highest_frequency_matches_the_dense_eigenproblem():
    meso = generate((30e-6, 30e-6, 10e-6), 6e-6, np.random.default_rng(4))
    law = FacetLaw.build(default_material(), meso.facet_length)
    dofs, vel = loading(meso, 1e4)
    network = Network(meso, law, dofs, vel)
    f = network.free
    K = (network.BT @ (network.stiffness_weights(None)[:, None] * network.B.toarray()))[np.ix_(f, f)]
    M = network.M.toarray()[np.ix_(f, f)]
    import scipy.linalg

    exact = np.sqrt(scipy.linalg.eigh(K, M, eigvals_only=True)[-1])
    assert CentralDifference(network).highest_frequency() == pytest.approx(exact, rel=1e-4)


def test_gripped_body_accelerations_solve_the_constrained_equations():
    # u1 and the rotations of the gripped nuclei are prescribed (zero acceleration): the free
    # accelerations must solve M_ff a_f = −f_f of the global mass matrix, which couples a body's
    # translations and rotations through its consistent 6×6 block.
    meso = generate((40e-6, 40e-6, 10e-6), 6e-6, np.random.default_rng(2))
    law = FacetLaw.build(default_material(), meso.facet_length)
    dofs, vel = loading(meso, 1e4, "clamped")
    network = Network(meso, law, dofs, vel)
    f_int = np.random.default_rng(0).standard_normal(network.n_dof)
    a = CentralDifference(network).acceleration(f_int)
    free = network.free
    exact = spla.spsolve(network.M[free][:, free].tocsc(), -f_int[free])
    np.testing.assert_allclose(a[free], exact, rtol=1e-10, atol=1e-10 * np.abs(exact).max())
    assert np.all(a[dofs] == 0.0)


def _specimen(seed=8, size=40e-6):
    meso = generate((size, size, 10e-6), 6e-6, np.random.default_rng(seed))
    return meso, FacetLaw.build(default_material(), meso.facet_length)


def test_a_step_above_the_limit_is_refused_or_reported_not_silently_wrong(monkeypatch):
    meso, law = _specimen()
    dofs, vel = loading(meso, 1e4)
    dt_crit = CentralDifference(Network(meso, law, dofs, vel)).critical_time_step()
    # A fixed step beyond the limit is the options' doing: refused before the run, and so is
    # a dt_scale that puts the automatic explicit step beyond it.
    with pytest.raises(InputError, match=r"exceeds the explicit stability limit"):
        simulate(meso, law, 1e4, SolverOptions(integrator="explicit", dt=1.5 * dt_crit))
    with pytest.raises(InputError, match=r"dt_scale 1.5 .* dt_scale ≤ 1.11"):
        simulate(meso, law, 1e4, SolverOptions(integrator="explicit", dt_scale=1.5))
    # ... while 0.95 of it runs to the end.
    r = simulate(meso, law, 1e4, SolverOptions(integrator="explicit", dt=0.95 * dt_crit))
    assert r.summary()["stop_reason"] == "softened"
    # A limit that was wrong (here: twice the true one) lets the run start; the energy balance
    # then reports the instability instead of a wrong answer.
    monkeypatch.setattr(CentralDifference, "critical_time_step", lambda self: 2 * dt_crit)
    with pytest.raises(ConvergenceError, match=r"unstable.*energy balance.*dt_crit"):
        simulate(meso, law, 1e4, SolverOptions(integrator="explicit", dt=1.5 * dt_crit))


@pytest.mark.parametrize("rate", [1e3, 1e4, 1e5])
def test_explicit_and_implicit_give_the_same_strength(rate):
    # The two schemes integrate the same equations to second order in Δt with different steps,
    # so they differ by discretisation error, not rounding: the specification's bound for one
    # realization is 0.5 % (the 20-seed means: benchmarks/validate_explicit.py).
    meso, law = _specimen()
    implicit = simulate(meso, law, rate, SolverOptions(integrator="implicit"))
    explicit = simulate(meso, law, rate, SolverOptions(integrator="explicit"))
    s = explicit.summary()
    assert s["integrator"] == "explicit" and s["iterations"] == 0
    assert s["stop_reason"] == implicit.summary()["stop_reason"] == "softened"
    assert explicit.nominal_strength == pytest.approx(implicit.nominal_strength, rel=5e-3)


def test_auto_chooses_by_the_step_ratio():
    meso, law = _specimen()
    assert simulate(meso, law, 1e4, SolverOptions()).summary()["integrator"] == "explicit"
    slow = simulate(meso, law, 1.0, SolverOptions()).summary()
    assert slow["integrator"] in ("implicit", "mixed") and slow["dt_crit_s"] > 0
    # ... the base step of 1/s (2 µs) is thousands of explicit steps: implicit until cut.
    assert slow["explicit_steps"] < slow["steps"]
    assert simulate(meso, law, 1e4, SolverOptions(integrator="implicit")).summary()[
        "integrator"] == "implicit"


def test_a_quasi_static_run_hands_its_cut_steps_to_the_explicit_scheme():
    # This specimen snaps through after its peak: the step control cuts the implicit step, and
    # auto takes some of those steps as explicit sub-steps where the iteration counts say they
    # cost less.
    meso, law = _specimen()
    implicit = simulate(meso, law, 1.0, SolverOptions(integrator="implicit"))
    mixed = simulate(meso, law, 1.0, SolverOptions())
    s = mixed.summary()
    assert s["integrator"] == "mixed" and 0 < s["explicit_steps"] < s["steps"]
    assert s["stop_reason"] == implicit.summary()["stop_reason"] == "softened"
    # The specification's bound for one realization (discretisation, not rounding).
    assert mixed.nominal_strength == pytest.approx(implicit.nominal_strength, rel=5e-3)
    # The hand-over counts iterations, not seconds: the same run again is the same run.
    again = simulate(meso, law, 1.0, SolverOptions())
    for key, arr in mixed.curves().items():
        assert np.array_equal(arr, again.curves()[key]), key


def test_an_implicit_step_after_explicit_sub_steps_starts_from_the_macro_step(monkeypatch):
    # The implicit iterations start from u_n + (Δt/Δt_prev)·(u_n − u_prev). After explicit
    # sub-steps the previous step must be the whole macro step they made up, Δt0/2^level: the
    # last sub-step alone (Δt0/2^level/n), scaled up n times, would put the ringing the
    # sub-steps resolve into the first guess.
    meso, law = _specimen()
    calls = []
    implicit_step, explicit_step = Newmark.step, CentralDifference.step

    def spy_implicit(self, state, dt):
        calls.append(("implicit", state.dt))
        return implicit_step(self, state, dt)

    def spy_explicit(self, state, dt):
        calls.append(("explicit", dt))
        return explicit_step(self, state, dt)

    monkeypatch.setattr(Newmark, "step", spy_implicit)
    monkeypatch.setattr(CentralDifference, "step", spy_explicit)
    opts = SolverOptions()
    s = simulate(meso, law, 1.0, opts).summary()
    assert s["integrator"] == "mixed"
    dt0 = opts.strain_increment / 1.0
    sub_dts = {dt for kind, dt in calls if kind == "explicit"}
    assert any(not np.isclose(np.log2(dt0 / dt), np.round(np.log2(dt0 / dt)))
               for dt in sub_dts), "every sub-step a power-of-two fraction: nothing to test"
    after = [calls[i + 1][1] for i in range(len(calls) - 1)
             if calls[i][0] == "explicit" and calls[i + 1][0] == "implicit"]
    assert after, "no implicit step followed explicit sub-steps"
    levels = np.log2(dt0 / np.array(after))
    np.testing.assert_allclose(levels, np.round(levels), atol=1e-9)


def test_unknown_integrator_is_an_input_error():
    with pytest.raises(InputError, match="integrator"):
        SolverOptions(integrator="leapfrog")
    with pytest.raises(InputError, match="explicit_safety"):
        SolverOptions(explicit_safety=0)
