"""The separation stop: the static stiffness bound of a damaged network, and the stop it allows.

The bound (``bounds.SeparationBound.static_stiffness_bound``) must equal the exact static stiffness of the
intact network (up to its ground springs), must never increase with damage (Loewner order of
the secant stiffness), and must vanish across a fully damaged cut. The stop it drives must end
a run that breaks through early, with the same nominal strength as the spec's stop rule.
"""

import numpy as np
import pytest
import scipy.sparse as sp
import scipy.sparse.linalg as spla

from ratescale.discrete import assemble
from ratescale.discrete.kinematics import strain_operator
from ratescale.discrete.law import FacetLaw
from ratescale.discrete.material import default_material
from ratescale.discrete.bounds import SeparationBound
from ratescale.discrete.kinematics import nominal_stress_weights
from ratescale.discrete.loading import loading
from ratescale.discrete.network import Network, State
from ratescale.discrete.newmark import Newmark
from ratescale.discrete.options import SolverOptions
from ratescale.discrete.simulate import simulate
from ratescale.meso.geometry import generate

# Once per available sparse back-end (conftest.py).
pytestmark = pytest.mark.usefixtures("sparse_backend")


@pytest.fixture(scope="module")
def specimen(sparse_backend):
    meso = generate((50e-6, 50e-6, 10e-6), 6e-6, np.random.default_rng(5))
    law = FacetLaw.build(default_material(), meso.facet_length)
    dofs, vel = loading(meso, 1.0)
    network = Network(meso, law, dofs, vel)
    n_lo, n_hi = len(meso.on_face["x1_min"]), len(meso.on_face["x1_max"])
    pulled = dofs[n_lo:n_lo + n_hi]
    bound = SeparationBound(network, pulled, nominal_stress_weights(meso), 1.0, SolverOptions())
    return meso, law, bound, dofs, pulled


def _exact_static_stiffness(meso, law, dofs, pulled, omega):
    """gᵀ S g by a direct solve without ground springs; the two rigid translations (x2, x3)
    are removed by pinning one interior body's u2, u3 (the force does not depend on them)."""
    B = strain_operator(meso)
    K = assemble.stiffness_matrix(B, assemble.stiffness_weights(meso, law.stiffness,
                                                                omega)).tocsc()
    n = 6 * meso.n_bodies
    interior = np.setdiff1d(np.arange(meso.n_bodies),
                            np.concatenate([meso.on_face["x1_min"], meso.on_face["x1_max"]]))[0]
    held = np.concatenate([dofs, [6 * interior + 1, 6 * interior + 2]])
    free = np.setdiff1d(np.arange(n), held)
    g = np.zeros(n)
    g[pulled] = 1.0
    u = g.copy()
    u[free] = spla.spsolve(K[free][:, free], -(K @ g)[free])
    return float(np.sum((K @ u)[pulled]))


def test_intact_bound_is_the_static_stiffness(specimen):
    meso, law, static, dofs, pulled = specimen
    omega = np.zeros(meso.n_facets)
    exact = _exact_static_stiffness(meso, law, dofs, pulled, omega)
    bound = static.static_stiffness_bound(omega, pulled)
    # Ground springs of 1e-8 of the median body's k/m add ~1e-8 (D/l)² ≈ 1e-6 of the axial
    # stiffness, and only ever add.
    assert bound >= exact
    assert bound == pytest.approx(exact, rel=1e-5)
    D, L, b = meso.size
    modulus = exact * D / (L * b)
    assert 240e9 < modulus < 319e9  # below the uniform-strain bound (docs/solver.md)


def test_bound_never_grows_with_damage(specimen):
    meso, law, static, dofs, pulled = specimen
    rng = np.random.default_rng(0)
    omega = np.zeros(meso.n_facets)
    previous = static.static_stiffness_bound(omega, pulled)
    for _ in range(4):
        omega = np.minimum(1.0, omega + rng.uniform(0, 0.3, meso.n_facets)
                           * (rng.random(meso.n_facets) < 0.3))
        bound = static.static_stiffness_bound(omega, pulled)
        assert bound <= previous * (1 + 1e-12)
        # ... and it bounds the exact static stiffness at that damage.
        assert bound >= _exact_static_stiffness(meso, law, dofs, pulled, omega) * (1 - 1e-9)
        previous = bound


def test_fully_damaged_cut_carries_nothing(specimen):
    meso, law, static, dofs, pulled = specimen
    x = meso.nuclei[:, 0][meso.facet_bodies]
    mid = 0.5 * meso.size[0]
    cut = (x.min(axis=1) < mid) & (x.max(axis=1) >= mid)
    intact = static.static_stiffness_bound(np.zeros(meso.n_facets), pulled)
    broken = static.static_stiffness_bound(np.where(cut, 1.0, 0.0), pulled)
    # What is left: the secant floor MIN_SECANT (1e-6) of the cut facets and the ground springs.
    assert broken < 1e-4 * intact


def test_bound_has_its_own_factor_and_frees_the_steps_meanwhile(specimen, monkeypatch):
    """The check factorises K(ω) + s·M for itself, in the run's factor precision, after
    freeing the implicit scheme's factor (the two never take memory together); the next step
    rebuilds that factor from the same matrix, not counted as a new factorisation, and
    converges exactly as the first step did: same iterations, the same displacements to the
    last bit (the same pattern gives the same ordering, the same values the same factor)."""
    from ratescale.discrete import bounds

    meso, law, static, dofs, pulled = specimen
    implicit = Newmark(static.network, SolverOptions())  # sharing the network and its pattern
    state = static.network.initial_state()
    first = implicit.step(state, 2e-6)
    assert first.state is not None
    count, own = implicit.stats.factorizations, static.counts.factorizations
    precisions = []
    real = bounds.counted_factorize

    def recording(factor, assemble_matrix, backend, precision, counts):
        precisions.append(precision)
        return real(factor, assemble_matrix, backend, precision, counts)

    monkeypatch.setattr(bounds, "counted_factorize", recording)
    monkeypatch.setattr(static, "release_others", implicit.factor.release)
    static.static_stiffness_bound(np.zeros(meso.n_facets), pulled)
    assert static.counts.factorizations == own + 1
    assert precisions == [SolverOptions().factor_precision]
    assert implicit.factor.factor is None  # freed during the check
    assert implicit.stats.factorizations == count
    again = implicit.step(state, 2e-6)
    assert implicit.stats.factorizations == count and implicit.stats.rebuilds == 1
    assert again.state is not None and again.iterations == first.iterations
    np.testing.assert_array_equal(again.state.u, first.state.u)


def _cut_states(meso):
    """Damage states from intact to a fully cut mid-plane, whose two halves the ground springs
    alone hold apart from the grips."""
    rng = np.random.default_rng(2)
    x = meso.nuclei[:, 0][meso.facet_bodies]
    mid = 0.5 * meso.size[0]
    cut = (x.min(axis=1) < mid) & (x.max(axis=1) >= mid)
    return {"intact": np.zeros(meso.n_facets),
            "random": rng.uniform(0, 0.9, meso.n_facets) * (rng.random(meso.n_facets) < 0.3),
            "nine tenths of a cut": np.where(cut & (rng.random(meso.n_facets) < 0.9), 1.0, 0.0),
            "cut": np.where(cut, 1.0, 0.0)}


def _direct_static_response(network, w, shift, pulled):
    """u with u = g on the prescribed DOFs (g: 1 on ``pulled``, 0 on the others) and
    (K + s·M)u = 0 on the free ones, by SuperLU in double on the matrix scaled to unit diagonal
    (translations and rotations differ by ~1e10 in it), and F = gᵀK u."""
    A = network.matrix(w, shift).tocsc()
    scale = sp.diags(1.0 / np.sqrt(A.diagonal()))
    g = np.zeros(network.n_dof)
    g[pulled] = 1.0

    def stiffness(x):
        return network.BT @ (w * (network.B @ x))

    u = g.copy()
    u[network.free] = scale @ spla.spsolve((scale @ A @ scale).tocsc(),
                                           scale @ -stiffness(g)[network.free])
    return u, float(np.sum(stiffness(u)[pulled]))


def test_bound_is_the_direct_solution_in_every_precision(specimen, sparse_backend):
    """The static response is refined in double by preconditioned CG on the check's factor, so
    a single-precision factor (PARDISO) gives the bound of a double-precision direct solve of
    the same matrix A = K(ω) + s·M (SuperLU here), taken the same way. The bound is the energy
    uᵀ(K + s·M)u, a sum of non-negative terms, which exceeds the exact F by eᵀAe = rᵀA⁻¹r ≥ 0
    for a solve's error e and residual r: at the stopping residual 1e-10‖b‖ at most
    κ·1e-20·bᵀA⁻¹b ≤ 1e8·1e-20·gᵀKg, and gᵀKg is up to ~1e5 F once the cut carries only
    springs: 1e-7 F for either solve. (Measured: within 1e-14.) A double factor takes two
    solves, a single one a few more."""
    from ratescale.discrete import bounds

    meso, law, static, dofs, pulled = specimen
    network = static.network
    shift = bounds._STATIC_SHIFT / static._mass_over_k
    precisions = ("single", "double") if sparse_backend == "pardiso" else ("double",)
    for name, omega in _cut_states(meso).items():
        w = network.stiffness_weights(omega)
        u, _ = _direct_static_response(network, w, shift, pulled)
        direct = bounds._grip_energy(network, w, shift, u)
        for precision in precisions:
            check = SeparationBound(network, pulled, static.w_sigma, 1.0,
                                    SolverOptions(factor_precision=precision))
            bound = check.static_stiffness_bound(omega, pulled)
            assert bound == pytest.approx(direct, rel=1e-7), (name, precision)
            assert check.counts.factorizations == 1, (name, precision)
            assert check.counts.solves <= (3 if precision == "double" else 10), (name, precision)


def test_grip_energy_is_least_at_the_static_response(specimen):
    # The static bound is uᵀ(K + s·M_ff)u: F = gᵀKu at the static response, more for any other
    # u with the grips' values, so an inexact solve can only raise it.
    from ratescale.discrete import bounds

    meso, law, static, dofs, pulled = specimen
    network = static.network
    shift = bounds._STATIC_SHIFT / static._mass_over_k
    rng = np.random.default_rng(4)
    for name, omega in _cut_states(meso).items():
        w = network.stiffness_weights(omega)
        u, force = _direct_static_response(network, w, shift, pulled)
        least = bounds._grip_energy(network, w, shift, u)
        # gᵀKu is first order in the direct solve's error and cancels gᵀKg, up to 1e5 F on the
        # cut specimen, the energy second order: they differ by the solve's accuracy, κ·ε ≈ 1e-8
        # at worst (measured: 5e-11).
        assert least == pytest.approx(force, rel=1e-8), name
        for scale in (1e-6, 1e-3):
            other = u.copy()
            other[network.free] += scale * rng.standard_normal(network.free.size) * np.abs(u).max()
            assert bounds._grip_energy(network, w, shift, other) > least, (name, scale)


def test_a_check_whose_solve_fails_falls_back_to_double_then_proves_nothing(specimen,
                                                                           monkeypatch):
    """A refinement that breaks down is redone on a double-precision factor; where that fails
    too the check is inconclusive (infinite parts: no stop), never an error."""
    from ratescale.discrete import bounds

    meso, law, static, dofs, pulled = specimen
    omega = _cut_states(meso)["random"]
    real = bounds._refined_solve
    precisions, failures = [], [1]

    def failing_once(A, precondition, b):
        if failures[0]:
            failures[0] -= 1
            return None, 1
        return real(A, precondition, b)

    recorded = bounds.counted_factorize

    def recording(factor, assemble_matrix, backend, precision, counts):
        made = recorded(factor, assemble_matrix, backend, precision, counts)
        precisions.append(made.precision)
        return made

    monkeypatch.setattr(bounds, "counted_factorize", recording)
    monkeypatch.setattr(bounds, "_refined_solve", failing_once)
    check = SeparationBound(static.network, pulled, static.w_sigma, 1.0, SolverOptions())
    expected = SeparationBound(static.network, pulled, static.w_sigma, 1.0,
                               SolverOptions(factor_precision="double"))
    bound = check.static_stiffness_bound(omega, pulled)
    if precisions[0] == "single":  # PARDISO: the double factor after the failed single one
        assert precisions == ["single", "double"]
        failures[0] = 0
        assert bound == pytest.approx(expected.static_stiffness_bound(omega, pulled), rel=1e-12)
    else:  # already double: nothing proven
        assert precisions == ["double"] and bound == np.inf
    monkeypatch.setattr(bounds, "_refined_solve", lambda A, precondition, b: (None, 1))
    state = static.network.initial_state()
    assert check.stresses(state, 1e-4) == (np.inf, np.inf)


def test_refined_solve_converges_to_the_solution_or_says_it_cannot():
    """The refinement against a dense solve: a float32 Cholesky factor of an SPD matrix with
    condition 1e6 as preconditioner gives x with the stopping residual 1e-10 of the updated
    residual; the true one drifts from it by ~κ·ε_double = 1e-10 at most, and the error of x is
    at most κ times the true relative residual (2e-4; measured far below). A preconditioner
    that is not positive definite makes it return None instead of a wrong x."""
    from ratescale.discrete.bounds import _refined_solve

    rng = np.random.default_rng(3)
    q, _ = np.linalg.qr(rng.standard_normal((60, 60)))
    A = (q * np.logspace(0, 6, 60)) @ q.T
    b = rng.standard_normal(60)
    exact = np.linalg.solve(A, b)
    chol = np.linalg.cholesky(A.astype(np.float32))

    def single(r):
        y = np.linalg.solve(chol, r.astype(np.float32))
        return np.linalg.solve(chol.T, y).astype(np.float64)

    x, solves = _refined_solve(A, single, b)
    assert x is not None and solves < 30
    assert np.linalg.norm(A @ x - b) <= 2e-10 * np.linalg.norm(b)
    np.testing.assert_allclose(x, exact, rtol=0, atol=2e-4 * np.max(np.abs(exact)))
    x, _ = _refined_solve(A, lambda r: -r, b)
    assert x is None


def _assert_later_stress_within_the_stop_bound(short, full):
    """What the run that went on did after the separated stop: σ_a stayed within the bound the
    stop certified (static part + ringing part), and that bound is below σ_N, so σ_N cannot
    change. The bound is exact arithmetic on the state at the stop (a static solve refined in
    double precision and two energy sums), with the damage frozen there; later damage only lowers
    both parts. Rounding of those sums is ~1e-12 relative, far inside the inequalities."""
    s = short.summary()
    sigma_n = s["nominal_strength_pa"]
    bound = s["separation_static_stress_pa"] + s["separation_ringing_stress_pa"]
    assert s["separation_static_stress_pa"] < 0.5 * sigma_n
    assert bound < sigma_n
    c = full.curves()
    later = c["time_s"] > short.curves()["time_s"][-1]
    assert later.any()
    assert np.max(np.abs(c["stress_pa"][later])) <= bound


def test_ringing_bound_is_cauchy_schwarz_on_the_fabric_stress(specimen):
    # |σ_a(u)| ≤ √(2 W_el(u) S(ω)) for any displacement and damage: with ĝ = 0 and v = 0 the
    # energy of ringing_stress is the elastic energy ½ uᵀK(ω)u, and σ_a the fabric stress of
    # the secant tractions t = (1 − ω) D e.
    meso, law, static, dofs, pulled = specimen
    rng = np.random.default_rng(1)
    w_sigma = static.w_sigma
    facet_weight = (meso.facet_area * meso.facet_length)[:, None]
    for _ in range(5):
        omega = rng.uniform(0, 1, meso.n_facets) * (rng.random(meso.n_facets) < 0.5)
        u = rng.standard_normal(6 * meso.n_bodies) * 1e-9
        zero = np.zeros_like(u)
        state = State(0.0, u, zero, zero, None, None, None, zero)
        bound = static.ringing_stress(state, zero, 0.0, 0.0, omega)
        stiffness = static.network.stiffness_weights(omega).reshape(-1, 3)
        strain = (static.network.B @ u).reshape(-1, 3)
        energy = 0.5 * float(np.sum(stiffness * strain**2))
        traction = stiffness / facet_weight * strain
        sigma = float(np.sum(w_sigma * traction))
        s_omega = float(np.sum(w_sigma**2 * stiffness / facet_weight**2))
        # (1e-12: the sums round at ~n·ε ≈ 1e-13 relative for these few thousand facets.)
        assert bound == pytest.approx(np.sqrt(2 * energy * s_omega), rel=1e-12)
        assert abs(sigma) <= bound * (1 + 1e-12)


def _weak_plane_bar():
    """A 300 × 20 × 10 µm bar whose facets across the mid-plane x1 = 150 µm have 0.7 of the
    strength: at 1/s it snaps through soon after the peak, long before ε_a reaches 1.2·ε(max).
    Returns (meso, law, plane), ``plane`` the mask of those facets."""
    meso = generate((300e-6, 20e-6, 10e-6), 6e-6, np.random.default_rng(3))
    x = meso.nuclei[:, 0][meso.facet_bodies]
    plane = (x.min(axis=1) < 150e-6) & (x.max(axis=1) >= 150e-6)
    law = FacetLaw.build(default_material(), meso.facet_length, np.where(plane, 0.7, 1.0))
    return meso, law, plane


def test_separated_stop_keeps_the_strength():
    meso, law, plane = _weak_plane_bar()
    short = simulate(meso, law, 1.0, SolverOptions())
    full = simulate(meso, law, 1.0, SolverOptions(stop_separated=False))
    assert short.summary()["stop_reason"] == "separated"
    assert full.summary()["stop_reason"] == "softened"
    assert short.summary()["steps"] < full.summary()["steps"]
    assert short.nominal_strength == full.nominal_strength
    _assert_later_stress_within_the_stop_bound(short, full)
    # The broken plane is where the damage is.
    assert np.mean(short.fields()["damage_final"][plane]) > 0.5


#: Realization d01-r00-n00010 of the paper grid (100 µm, 1/s, the default options), which the
#: grid's record shows stopped as separated.
_GRID_SEPARATED_SEED = 3383845866548537773


@pytest.mark.slow
def test_separated_stop_on_a_random_100um_specimen():
    # The case the stop was made for: a quasi-static run of a random-field specimen that breaks
    # through, with the default options (grips on every cell touching a loaded face).
    from ratescale.discrete.realization import simulate_realization

    short = simulate_realization(size=100e-6, strain_rate=1.0, seed=_GRID_SEPARATED_SEED)
    full = simulate_realization(size=100e-6, strain_rate=1.0, seed=_GRID_SEPARATED_SEED,
                                options=SolverOptions(stop_separated=False))
    assert short.summary()["stop_reason"] == "separated"
    assert short.nominal_strength == full.nominal_strength
    _assert_later_stress_within_the_stop_bound(short, full)


def test_separation_checks_are_spaced_by_work(monkeypatch):
    # Each check is a double-precision factorisation; in an explicit tail the step-count
    # doubling alone would check after 8, 16, 32 … sub-steps. Between two checks the run must
    # have done at least SEPARATION_CHECK_WORK of stepping (explicit sub-steps, an implicit
    # iteration counting handover_iteration_cost), and the stop must still come.
    from ratescale.discrete import stopping
    from ratescale.discrete.explicit import CentralDifference

    sub_steps = [0]
    implicit = []
    explicit_step, implicit_step = CentralDifference.step, Newmark.step

    def counted_step(self, state, dt):
        sub_steps[0] += 1
        return explicit_step(self, state, dt)

    def seen_step(self, state, dt):
        implicit[:] = [self]
        return implicit_step(self, state, dt)

    checks = []
    stresses = SeparationBound.stresses

    def recorded(self, *args, **kwargs):
        iterations = implicit[0].stats.iterations if implicit else 0
        checks.append(sub_steps[0] + SolverOptions().handover_iteration_cost * iterations)
        return stresses(self, *args, **kwargs)

    monkeypatch.setattr(CentralDifference, "step", counted_step)
    monkeypatch.setattr(Newmark, "step", seen_step)
    monkeypatch.setattr(SeparationBound, "stresses", recorded)
    meso, law, _ = _weak_plane_bar()
    # With the checks from 0.7·σ_N on, the first one comes while the bar still carries load
    # (with the default 0.5 the first check already stops it).
    result = simulate(meso, law, 1.0, SolverOptions(stop_drop=0.7))
    assert result.summary()["stop_reason"] == "separated"
    assert len(checks) >= 2
    assert np.all(np.diff(checks) >= stopping.SEPARATION_CHECK_WORK)
