"""The quasi-static path to the peak (:mod:`ratescale.discrete.quasistatic`): static
equilibrium against a direct solve of the linear network, the hand-over to the dynamic schemes,
the refusal where inertia matters, and the memory refusal."""

import numpy as np
import pytest
import scipy.sparse as sp
import scipy.sparse.linalg as spla

from ratescale.cli.main import main
from ratescale.discrete import memory
from ratescale.discrete.handover import Schemes
from ratescale.discrete.loading import Grips, initial_velocity
from ratescale.discrete.network import Network
from ratescale.discrete.options import SolverOptions
from ratescale.discrete.quasistatic import QuasiStatic, factor_time_step
from ratescale.discrete.realization import build_realization
from ratescale.discrete.simulate import simulate
from ratescale.discrete.stepping import base_time_step
from ratescale.errors import InputError

pytestmark = pytest.mark.usefixtures("sparse_backend")

RATE = 1.0


@pytest.fixture(scope="module")
def specimen():
    meso, law, _ = build_realization(size=(60e-6, 60e-6, 10e-6), seed=4, l_min=6e-6)
    return meso, law


def _network(meso, law, options):
    grips = Grips.build(meso, RATE, options)
    network = Network(meso, law, grips.dofs, grips.velocity)
    return network, network.initial_state(initial_velocity(meso, RATE, options))


def test_elastic_step_is_the_static_solution(specimen):
    """Below the first damage the network is linear: a static step must give the solution of
    K_ff u_f = −K_fp u_p (the x2, x3 rigid translations, which the grips leave free, pinned at
    one body: the loads are self-equilibrated in them). The iteration stops at ‖R‖ ≤ tol·‖f‖
    (tol 1e-5), so u_f and each reaction are off by O(tol), but the pulling force — what σ_a
    is made of — is the energy's derivative along the grip motion, whose error is
    second order in the residual: the pulling force matches to ~1e-8, checked at 1e-6."""
    meso, law = specimen
    options = SolverOptions(integrator="quasistatic")
    network, state = _network(meso, law, options)
    dt0 = base_time_step(RATE, options)
    scheme = QuasiStatic(network, factor_time_step(dt0, options), options)
    dt = 0.1 * dt0  # strain 2e-7: far below the first damage (~1e-4)
    outcome = scheme.step(state, dt)
    assert outcome.state is not None
    assert np.all(outcome.state.law_state.omega == 0.0)

    K = network.BT @ sp.diags(network.stiffness_weights(None)) @ network.B
    K = K.tocsr()
    u = np.zeros(network.n_dof)
    u[network.prescribed] = dt * network.prescribed_velocity
    free = network.free
    pin_body = free[0] // 6
    pinned = np.array([6 * pin_body + 1, 6 * pin_body + 2])
    solve = np.setdiff1d(free, pinned)
    u[pinned] = outcome.state.u[pinned]
    rhs = -(K[solve][:, network.prescribed] @ u[network.prescribed]
            + K[solve][:, pinned] @ u[pinned])
    u[solve] = spla.spsolve(K[solve][:, solve].tocsc(), rhs)
    reaction_direct = (K @ u)[network.prescribed]
    reaction_static = network.reaction(outcome.state)
    pulled = (network.prescribed % 6 == 0) & (network.prescribed_velocity > 0)
    force_direct = reaction_direct[pulled].sum()
    assert abs(reaction_static[pulled].sum() - force_direct) <= 1e-6 * abs(force_direct)
    residual = outcome.state.f_int[free]
    assert np.linalg.norm(residual) <= options.tolerance * np.linalg.norm(outcome.state.f_int)
    # No inertia: the acceleration of a static state is zero, its velocity the path's rate.
    assert np.all(outcome.state.a == 0.0)
    np.testing.assert_allclose(outcome.state.v[free], (outcome.state.u - state.u)[free] / dt)


def test_run_hands_over_to_the_dynamic_schemes(specimen):
    """A forced quasi-static run takes its first steps statically and the rest, from a snap
    of the static path or the peak on, dynamically; σ_N lies within the spec's 0.5 % of
    today's ``auto`` (a 60 µm specimen at 1/s)."""
    meso, law = specimen
    auto = simulate(meso, law, RATE, SolverOptions())
    static = simulate(meso, law, RATE, SolverOptions(integrator="quasistatic"))
    info = static.summary()
    assert info["integrator"].startswith("quasistatic+")
    assert 0 < info["quasistatic_steps"] < info["steps"]
    # At the latest one base step after the peak: the step whose σ_a fell below it.
    one_step = SolverOptions().strain_increment
    assert 0 < info["handover_time_s"] * RATE <= info["strain_at_peak"] + 1.0001 * one_step
    assert auto.summary()["quasistatic_steps"] == 0
    assert static.nominal_strength == pytest.approx(auto.nominal_strength, rel=5e-3)


def test_quasistatic_refused_where_inertia_matters(specimen):
    meso, law = specimen
    with pytest.raises(InputError, match="does not apply at 100000/s"):
        simulate(meso, law, 1e5, SolverOptions(integrator="quasistatic"))


def test_cli_quasistatic_at_high_rate_is_one_line_exit_2(capsys):
    rc = main(["simulate", "--size", "30um", "--rate", "1e5", "--integrator", "quasistatic"])
    assert rc == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "quasistatic" in err[0] and "explicit" in err[0]


def test_auto_uses_the_static_path_only_below_its_rate(specimen):
    meso, law = specimen
    options = SolverOptions(quasistatic_rate_max=10.0)
    network, _ = _network(meso, law, options)
    assert Schemes(network, base_time_step(1.0, options), options, 1.0).quasistatic is not None
    assert Schemes(network, base_time_step(100.0, options), options, 100.0).quasistatic is None


#: Measured peaks of 1/s runs [GB] by body count (docs/solver.md, "Memory"): 200, 400, 800 µm
#: and 1.6 mm.
_MEASURED_PEAKS_GB = {2119: 0.33, 8235: 0.64, 32073: 1.98, 125057: 7.63}


def test_memory_refusal_names_the_estimate(monkeypatch, capsys):
    # The estimate is an upper fit of the measured peaks, not far above them.
    for bodies, peak in _MEASURED_PEAKS_GB.items():
        assert peak <= memory.estimate_gb(bodies, True) <= 1.1 * peak, bodies
    estimate = memory.estimate_gb(32073, True)
    with pytest.raises(InputError, match=rf"needs about {estimate:.1f} GB"):
        memory.check_fits(32073, True, available=estimate)  # 80 % of it is too little
    assert memory.check_fits(32073, True, available=16.0) == estimate
    monkeypatch.setattr(memory, "available_gb", lambda: 1e-6)
    rc = main(["simulate", "--size", "30um", "--rate", "1"])
    assert rc == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "GB" in err[0]
    monkeypatch.setenv("RATESCALE_MEMORY_CHECK", "0")
    assert memory.check_fits(32073, True, available=1e-6) == estimate


@pytest.mark.parametrize("changes", [dict(quasistatic_rate_max=-1.0),
                                     dict(quasistatic_rate_max=float("inf")),
                                     dict(quasistatic_iterations=-1),
                                     dict(quasistatic_iterations=2.5)])
def test_bad_quasistatic_options(changes):
    with pytest.raises(InputError):
        SolverOptions(**changes)
