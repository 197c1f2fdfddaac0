"""The pieces of the nonlinear step iteration (Anderson acceleration, the fused facet kernel,
the factor's reuse and rebuild rules, the stall rule), checked against linear algebra."""

import numpy as np
import pytest

from ratescale.discrete import assemble
from ratescale.discrete.law import FacetLaw
from ratescale.discrete.material import default_material
from ratescale.discrete.anderson import Anderson
from ratescale.discrete.bounds import SeparationBound
from ratescale.discrete.kinematics import nominal_stress_weights
from ratescale.discrete.loading import loading
from ratescale.discrete.network import Network
from ratescale.discrete.newmark import BETA, Newmark
from ratescale.discrete.options import SolverOptions
from ratescale.discrete.simulate import simulate
from ratescale.meso.geometry import generate

from _tolerances import iteration_scatter

# Once per available sparse back-end (conftest.py).
pytestmark = pytest.mark.usefixtures("sparse_backend")


def _spd(n, rng, spread=100.0):
    Q, _ = np.linalg.qr(rng.standard_normal((n, n)))
    return Q @ np.diag(np.geomspace(1.0, spread, n)) @ Q.T


@pytest.mark.parametrize("depth", [12, 40])
def test_anderson_solves_a_linear_system_in_n_plus_one_steps(depth):
    # For x ↦ x + P⁻¹(b − A x), Anderson with unbounded memory is GMRES preconditioned by P: once
    # its Krylov space spans R^n (n differences, a few updates past n) the iterate solves the
    # n × n system exactly, up to rounding.
    rng = np.random.default_rng(3)
    n = 10
    A = _spd(n, rng)
    P = np.diag(np.diag(A))
    b = rng.standard_normal(n)
    exact = np.linalg.solve(A, b)
    acc = Anderson(depth)
    x = np.zeros(n)
    for _ in range(n + 3):
        x = acc.update(x, np.linalg.solve(P, b - A @ x))
    assert np.linalg.norm(x - exact) <= 1e-10 * np.linalg.norm(exact)


def test_anderson_restarted_memory_still_beats_plain_iteration():
    # With memory 3 < n the ring buffer overwrites old differences; the iteration must still
    # converge, and far faster than the plain (memory 0) Richardson iteration.
    rng = np.random.default_rng(5)
    n = 30
    A = _spd(n, rng, spread=20.0)
    b = rng.standard_normal(n)
    exact = np.linalg.solve(A, b)
    scale = 1.0 / np.max(np.linalg.eigvalsh(A))

    def error_after(depth, iterations=100):
        acc, x = Anderson(depth), np.zeros(n)
        for _ in range(iterations):
            x = acc.update(x, scale * (b - A @ x))
        return np.linalg.norm(x - exact) / np.linalg.norm(exact)

    assert error_after(3) < 1e-6
    assert error_after(3) < 1e-4 * error_after(0)


def _network(rate=1e4, seed=2):
    meso = generate((40e-6, 40e-6, 10e-6), 6e-6, np.random.default_rng(seed))
    law = FacetLaw.build(default_material(), meso.facet_length)
    dofs, vel = loading(meso, rate)
    return meso, law, Network(meso, law, dofs, vel)


def test_mass_over_stiffness_is_the_median_of_the_bodies_closed_form():
    # The scale of the static ground springs: per body, the trace of its translational mass
    # over the trace of its translational diagonal block of K = Bᵀ W B (intact weights).
    meso, law, network = _network()
    bound = SeparationBound(network, network.prescribed[:1], nominal_stress_weights(meso), 1e4,
                            SolverOptions())
    w = assemble.stiffness_weights(meso, law.stiffness)
    B = network.B.toarray()
    diag_k = np.einsum("ij,i,ij->j", B, w, B)  # diagonal of Bᵀ W B
    k_t = diag_k.reshape(-1, 6)[:, :3].sum(axis=1)
    m_t = np.trace(meso.mass[:, :3, :3], axis1=1, axis2=2)
    assert bound._mass_over_k == pytest.approx(float(np.median(m_t / k_t)), rel=1e-12)


@pytest.fixture(scope="module")
def breaking_specimen():
    meso = generate((40e-6, 40e-6, 10e-6), 6e-6, np.random.default_rng(8))
    return meso, FacetLaw.build(default_material(), meso.facet_length)


@pytest.fixture(scope="module")
def breaking_reference(breaking_specimen):
    """The same run with SuperLU in double precision: another library's factor of the same
    effective matrices, independent of the back-end under test."""
    return simulate(*breaking_specimen, 1.0, SolverOptions(backend="splu", max_steps=3000,
                                                           integrator="implicit"))


def test_a_factor_that_makes_no_progress_is_rebuilt(sparse_backend, breaking_specimen,
                                                    breaking_reference):
    # This specimen, once broken, used to be stepped at 2 ns until max_steps with a
    # single-precision factor: every longer step stalled at a residual of 1 on the factor of
    # the intact specimen, which the lowest-mode reuse rule still accepted. Every back-end and
    # each precision it has (single exists only with MKL PARDISO) now stops in ~680 steps with
    # the strength of the reference run. (Implicit only: the factor is what is tested; "auto"
    # would take the cut steps explicitly.)
    ref = breaking_reference
    assert ref.summary()["stop_reason"] == "softened" and ref.summary()["steps"] < 1000
    tol = SolverOptions().tolerance
    for precision in ("double", "single") if sparse_backend == "pardiso" else ("double",):
        r = simulate(*breaking_specimen, 1.0, SolverOptions(factor_precision=precision,
                                                             max_steps=3000,
                                                             integrator="implicit"))
        s = r.summary()
        assert s["stop_reason"] == "softened" and s["steps"] < 1000, precision
        assert r.nominal_strength == pytest.approx(ref.nominal_strength,
                                                   rel=iteration_scatter(tol, r, ref)), precision


def test_fused_kernel_equals_sparse_products_and_law():
    # One pass over the facets must give B u, the law and Bᵀ(A l t) of the separate path.
    from ratescale.discrete.kinematics import facet_geometry, strain_operator

    meso = generate((40e-6, 40e-6, 10e-6), 6e-6, np.random.default_rng(11))
    h = np.exp(0.3 * np.random.default_rng(1).standard_normal(meso.n_facets))
    law = FacetLaw.build(default_material(), meso.facet_length, h)
    rng = np.random.default_rng(2)
    u = 1e-9 * rng.standard_normal(6 * meso.n_bodies)
    u[3::6] *= 1e5  # rotations [rad] of a comparable strain
    u[4::6] *= 1e5
    u[5::6] *= 1e5
    state = law.initial_state()
    omega0 = rng.uniform(0.0, 0.5, meso.n_facets)
    state = type(state)(state.e_n_max + 2e-4, state.e_t_max + 1e-4, omega0)
    B = strain_operator(meso)
    geometry = facet_geometry(meso)
    weight = meso.facet_area * meso.facet_length
    strain_ref = (B @ u).reshape(-1, 3)
    traction_ref, trial_ref = law.evaluate(strain_ref, state)
    f_ref = B.T @ (weight[:, None] * traction_ref).ravel()
    strain, traction, trial, f_int = law.evaluate_with_forces(u, geometry, weight, state)
    assert np.allclose(strain, strain_ref, rtol=1e-12, atol=1e-12 * np.abs(strain_ref).max())
    assert np.allclose(traction, traction_ref, rtol=1e-9, atol=1e-9 * np.abs(traction_ref).max())
    assert np.allclose(trial.omega, trial_ref.omega, rtol=1e-9, atol=1e-12)
    assert np.any(trial.omega > omega0)  # the check covers damage growth, not only elasticity
    assert np.allclose(f_int, f_ref, rtol=1e-9, atol=1e-9 * np.abs(f_ref).max())
    # Split into ranges (one per thread): the same strains, tractions and history bit for bit,
    # the forces to the rounding of the changed summation order.
    from ratescale.discrete.law import _fused_kernel

    g = geometry
    args = (u, g.bodies, g.frame, g.arm_i, g.arm_j, g.inv_length, weight, state.e_n_max,
            state.e_t_max, state.omega, law.ft, law.Kt, law.n_t, law.E0, law.alpha, law.eta,
            law.mu, law.psi0, law.elastic_ratio)
    one = _fused_kernel(*args, 1)
    np.testing.assert_array_equal(one[5], f_int)
    for chunks in (2, 3):
        split = _fused_kernel(*args, chunks)
        for a, b in zip(split[:5], one[:5]):
            np.testing.assert_array_equal(a, b)
        assert np.allclose(split[5], one[5], rtol=0, atol=1e-14 * np.abs(one[5]).max())


def test_stall_rule_stops_flat_residuals_and_keeps_converging_ones():
    from ratescale.discrete.newmark import _stalled

    flat = [3e-4, 2e-4] + [2.2e-4, 1.9e-4, 2.5e-4] * 10
    linear = list(1e-3 * 0.8 ** np.arange(40))  # a factor 0.26 per window of 6
    slow_then_fast = [1e-3] * 8 + list(1e-3 * 0.3 ** np.arange(1, 10))
    first_stop = next(k for k in range(1, len(flat) + 1) if _stalled(flat[:k], 6, 0.5))
    assert first_stop == 13  # checked once 2·window + 1 residuals are known
    assert not any(_stalled(linear[:k], 6, 0.5) for k in range(1, 41))
    # A plateau shorter than the window followed by fast contraction is not cut.
    assert not any(_stalled(slow_then_fast[:k], 8, 0.5) for k in range(1, len(slow_then_fast)))
    assert not any(_stalled(flat[:k], 0, 0.5) for k in range(1, len(flat) + 1))


def _quasi_static_factor(seed=4):
    meso = generate((50e-6, 50e-6, 10e-6), 6e-6, np.random.default_rng(seed))
    law = FacetLaw.build(default_material(), meso.facet_length)
    dofs, vel = loading(meso, 1.0)
    implicit = Newmark(Network(meso, law, dofs, vel), SolverOptions())
    implicit.refactor(2e-6, np.zeros(meso.n_facets))
    return meso, implicit.factor


def test_lowest_mode_estimate_matches_the_dense_eigenproblem():
    # The inverse iteration run at each factorisation must find the lowest elastic mode of
    # K x = ω² M x on the free DOFs; the two rigid translations x2, x3 (ω = 0) are excluded.
    import scipy.linalg

    meso, factor = _quasi_static_factor()
    f = factor.network.free
    K = factor.effective(1.0, np.zeros(meso.n_facets)).toarray()  # c = 4: negligible
    K -= 4.0 * factor.free_mass.toarray()
    omega_sq = scipy.linalg.eigh(K, factor.free_mass.toarray(), eigvals_only=True)
    assert np.sum(omega_sq < 1e-6 * omega_sq[2]) == 2  # the rigid translations
    assert factor.omega1_sq == pytest.approx(omega_sq[2], rel=1e-3)
    assert f.size == K.shape[0]


def test_factor_reuse_rule_bounds_the_spread_of_the_preconditioned_spectrum():
    # K̂⁻¹ K_eff(Δt) with K̂ = K_eff(Δt_f) has, over the elastic modes, the extreme eigenvalue
    # (c + ω₁²)/(c_f + ω₁²): the quantity StoredFactor.fits keeps within refactor_dt_ratio².
    import scipy.linalg

    meso, factor = _quasi_static_factor()
    omega = np.zeros(meso.n_facets)
    dt_f = factor.dt
    T, _ = factor.rigid_translations
    # Project out the rigid translations: an orthonormal basis of their M-orthogonal complement.
    M = factor.free_mass.toarray()
    Q = scipy.linalg.null_space((M @ T).T)
    for dt in (dt_f / 64, dt_f / 512):
        A = Q.T @ factor.effective(dt, omega).toarray() @ Q
        A_f = Q.T @ factor.effective(dt_f, omega).toarray() @ Q
        spread = scipy.linalg.eigh(A, A_f, eigvals_only=True).max()
        c, c_f = 1 / (BETA * dt**2), 1 / (BETA * dt_f**2)
        w1 = factor.omega1_sq
        assert spread == pytest.approx((c + w1) / (c_f + w1), rel=2e-3)
        fits = spread <= factor.options.refactor_dt_ratio ** 2
        assert factor.fits(dt) == fits
