"""The separation stop: the static stiffness bound of a damaged network, and the stop it allows.

The bound (``bounds.SeparationBound.static_stiffness_bound``) must equal the exact static stiffness of the
intact network (up to its ground springs), must never increase with damage (Loewner order of
the secant stiffness), and must vanish across a fully damaged cut. The stop it drives must end
a run that breaks through early, with the same nominal strength as the spec's stop rule.
"""

import numpy as np
import pytest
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
    """The check factorises K(ω) + s·M in double precision for itself, after freeing the
    implicit scheme's factor (the two never take memory together); the next step rebuilds
    that factor from the same matrix, not counted as a new factorisation, and converges
    exactly as the first step did: same iterations, the same displacements to the last bit
    (the same pattern gives the same ordering, the same values the same factor)."""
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
    assert static.counts.factorizations == own + 1 and precisions == ["double"]
    assert implicit.factor.factor is None  # freed during the check
    assert implicit.stats.factorizations == count
    again = implicit.step(state, 2e-6)
    assert implicit.stats.factorizations == count and implicit.stats.rebuilds == 1
    assert again.state is not None and again.iterations == first.iterations
    np.testing.assert_array_equal(again.state.u, first.state.u)


def _assert_later_stress_within_the_stop_bound(short, full):
    """What the run that went on did after the separated stop: σ_a stayed within the bound the
    stop certified (static part + ringing part), and that bound is below σ_N, so σ_N cannot
    change. The bound is exact arithmetic on the state at the stop (a static solve in double
    precision and two energy sums), with the damage frozen there; later damage only lowers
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
