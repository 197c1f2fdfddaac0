"""simulate / simulate_realization with the real facet law: determinism, energy balance,
stop rule, Δt halving, solver options, bad input; elastic constants of Voronoi specimens."""

import numpy as np
import pytest

from ratescale.discrete.options import SolverOptions
from ratescale.discrete.realization import simulate_realization
from ratescale.discrete.simulate import check_time_step, simulate
from ratescale.errors import ConvergenceError, InputError
from ratescale.meso.lattice import cubic_lattice

from _discrete_elastic import ElasticLaw
from _tolerances import iteration_scatter

# Once per available sparse back-end (conftest.py).
pytestmark = pytest.mark.usefixtures("sparse_backend")


@pytest.fixture(scope="module")
def fast_run(sparse_backend):
    # 50 µm at 1e4/s: a few hundred steps, well under a second.
    return simulate_realization(size=50e-6, strain_rate=1e4, seed=11)


def test_same_seed_same_result_bit_for_bit(fast_run):
    again = simulate_realization(size=50e-6, strain_rate=1e4, seed=11)
    for key, arr in fast_run.curves().items():
        assert np.array_equal(arr, again.curves()[key]), key
    for key, arr in fast_run.fields().items():
        assert np.array_equal(arr, again.fields()[key]), key
    other = simulate_realization(size=50e-6, strain_rate=1e4, seed=12)
    assert other.nominal_strength != fast_run.nominal_strength


def test_contract_of_summary_curves_fields(fast_run):
    import json

    s = fast_run.summary()
    for key in ("nominal_strength_pa", "strain_at_peak", "initial_modulus_pa",
                "reaction_strength_x1min_pa", "reaction_strength_x1max_pa", "n_bodies",
                "n_facets", "steps", "iterations", "factorizations", "cuts", "wall_s",
                "energy_error", "damaged_fraction_at_peak"):
        assert key in s
    json.dumps(s)  # JSON scalars only
    c = fast_run.curves()
    lengths = {len(v) for v in c.values()}
    assert len(lengths) == 1 and lengths.pop() == s["steps"] + 1
    f = fast_run.fields()
    assert f["facet_centroid"].shape == (s["n_facets"], 3)
    assert f["damage_at_peak"].shape == f["damage_final"].shape == (s["n_facets"],)
    # Damage never decreases between peak and end.
    assert np.all(f["damage_final"] >= f["damage_at_peak"])


def test_energy_balance_with_damage(fast_run):
    s = fast_run.summary()
    # W_ext + T0 = T + Σ W_facets holds exactly for average-acceleration Newmark with
    # trapezoidal work; what is left is the 1e-5 iteration tolerance.
    assert s["energy_error_max"] < 1e-3
    assert s["dissipated_energy_j"] > 0


def test_stop_rule_and_peak(fast_run):
    c = fast_run.curves()
    s = fast_run.summary()
    assert s["stop_reason"] == "softened"
    assert c["stress_pa"][-1] < 0.5 * s["nominal_strength_pa"]
    assert c["strain"][-1] > 1.2 * s["strain_at_peak"]
    assert s["nominal_strength_pa"] == pytest.approx(np.max(c["stress_pa"]))
    # Applied strain is exact: u/D = ε̇ t.
    np.testing.assert_allclose(c["strain"], 1e4 * c["time_s"], rtol=1e-12, atol=1e-18)


def test_halving_dt_changes_peak_little():
    from ratescale.discrete.law import FacetLaw
    from ratescale.discrete.material import default_material
    from ratescale.meso.geometry import generate

    meso = generate((50e-6, 50e-6, 10e-6), 6e-6, np.random.default_rng(4))
    law = FacetLaw.build(default_material(), meso.facet_length)
    _, _, change = check_time_step(meso, law, 1e4, SolverOptions())
    assert change <= 0.01  # the paper's criterion for a converged time step


def test_pcg_iteration_gives_same_peak():
    from ratescale.discrete.law import FacetLaw
    from ratescale.discrete.material import default_material
    from ratescale.meso.geometry import generate

    meso = generate((40e-6, 40e-6, 10e-6), 6e-6, np.random.default_rng(8))
    law = FacetLaw.build(default_material(), meso.facet_length)
    a = simulate(meso, law, 1e4, SolverOptions(integrator="implicit"))
    b = simulate(meso, law, 1e4, SolverOptions(integrator="implicit", iteration="pcg"))
    tol = SolverOptions().tolerance
    assert b.nominal_strength == pytest.approx(a.nominal_strength, rel=iteration_scatter(tol, a, b))


def test_convergence_error_says_where():
    from ratescale.discrete.law import FacetLaw
    from ratescale.discrete.material import default_material

    meso = cubic_lattice((6, 6, 3), 6e-6)
    h = np.exp(0.2 * np.random.default_rng(1).standard_normal(meso.n_facets))
    law = FacetLaw.build(default_material(), meso.facet_length, h)
    opts = SolverOptions(max_iterations=1, max_cuts=0, anderson_depth=0)
    with pytest.raises(ConvergenceError, match=r"t = .* s \(step \d+.*residual"):
        simulate(meso, law, 1.0, opts)


@pytest.mark.parametrize("rate", [0.0, -1.0, float("nan"), float("inf")])
def test_bad_rate(rate):
    meso = cubic_lattice((3, 3, 2), 5e-6)
    with pytest.raises(InputError, match="strain rate"):
        simulate(meso, ElasticLaw(meso.n_facets), rate)


def test_options_reject_unknown_and_bad_values():
    with pytest.raises(InputError, match="unknown solver option.*tolerence"):
        SolverOptions.from_mapping({"tolerence": 1e-5})
    with pytest.raises(InputError, match="tolerance"):
        SolverOptions(tolerance=0)
    with pytest.raises(InputError, match="backend"):
        SolverOptions(backend="mumps")
    for name, value in (("stall_window", -1), ("stall_ratio", 0.0), ("stall_ratio", 1.5),
                        ("grow_wait_max", 0)):
        with pytest.raises(InputError, match=name):
            SolverOptions(**{name: value})
    assert SolverOptions.from_mapping({"dt_scale": 0.5}).dt_scale == 0.5


def test_law_size_mismatch_and_missing_faces():
    meso = cubic_lattice((3, 3, 2), 5e-6)
    with pytest.raises(InputError, match="facets"):
        simulate(meso, ElasticLaw(meso.n_facets + 1), 1.0)


def test_bad_size_in_realization():
    with pytest.raises(InputError):
        simulate_realization(size=(50e-6, 50e-6), strain_rate=1.0, seed=1)
    with pytest.raises(InputError):
        simulate_realization(size=-1.0, strain_rate=1.0, seed=1)


# -- elastic constants of real Voronoi specimens (slow) ----------------------------------------

def _static_moduli(D, seed, bodies="nuclei", with_meso=False):
    """Static uniaxial tension with clamped grips on ``bodies`` (see ``loading``): nominal E
    (reaction), interior-gauge E, ν (and the mesostructure with ``with_meso``)."""
    import scipy.sparse as sp

    from ratescale.discrete import assemble, kinematics as kin
    from ratescale.discrete.linsolve import factorize
    from ratescale.discrete.loading import gripped_bodies, loading
    from ratescale.meso.geometry import generate

    meso = generate((D, D, 10e-6), 6e-6, np.random.default_rng(seed))
    B = kin.strain_operator(meso)
    Dm = np.array([530e9, 0.17 * 530e9, 0.17 * 530e9])
    K = assemble.stiffness_matrix(B, assemble.stiffness_weights(meso, Dm))
    dofs, vel = loading(meso, 1.0, bodies=bodies)
    eps = 1e-4
    up = np.zeros(K.shape[0])
    up[dofs] = vel * eps
    free = np.setdiff1d(np.arange(K.shape[0]), dofs)
    # A vanishing mass term removes the free rigid modes (u2, u3, rotation about x1).
    M = assemble.mass_matrix(meso)
    A = (K + 1e-12 * K.diagonal().max() / M.diagonal().max() * M)[free][:, free]
    u = up.copy()
    u[free] = factorize(sp.csc_matrix(A)).solve(-(K @ up)[free])
    f = K @ u
    area = meso.size[1] * meso.size[2]
    n_lo, n_hi = (len(g) for g in gripped_bodies(meso, bodies))
    E_nom = np.sum(f[dofs[n_lo:n_lo + n_hi]]) / area / eps  # u1 reactions of the x1 = D face
    U = u.reshape(-1, 6)
    x = meso.nuclei
    inner = np.all((x[:, :2] > 0.25 * D) & (x[:, :2] < 0.75 * D), axis=1)
    e11 = np.polyfit(x[inner, 0], U[inner, 0], 1)[0]
    e22 = np.polyfit(x[inner, 1], U[inner, 1], 1)[0]
    moduli = (E_nom, E_nom * eps / e11, -e22 / e11)
    return (*moduli, meso) if with_meso else moduli


def test_voronoi_elastic_constants():
    bound = 530e9 * (2 + 3 * 0.17) / (4 + 0.17)  # uniform-strain estimate, 319 GPa
    rows = [_static_moduli(D, s) for D in (100e-6, 200e-6) for s in (1, 2, 3)]
    E_nom, E_gauge, nu = (np.array(r) for r in zip(*rows))
    print("E_nom GPa", E_nom / 1e9, "E_gauge GPa", E_gauge / 1e9, "nu", nu)
    assert np.all(E_gauge < bound) and np.all(E_nom < bound)
    # Measured with this geometry and clamped grips (docs/decisions/solver.md, "Grips"):
    # nominal 270-273 GPa, interior gauge 268-275 GPa, ν 0.19-0.22 (D = 100, 200 µm, seeds
    # 1-3); the §9 prototype's relaxed network gave 290 GPa / 0.245. The band is ±20 GPa
    # about the measured values, the ν band ±0.07.
    assert np.all((E_gauge > 250e9) & (E_gauge < 300e9))
    assert np.all((nu > 0.12) & (nu < 0.28))


def test_voronoi_nominal_and_gauge_modulus_agree():
    # With nuclei on the faces and clamped grips, ε_a = u/D is the strain of the whole specimen:
    # the nominal modulus equals the interior-gauge one (measured within 1.2 %).
    for D, seed in ((100e-6, 1), (200e-6, 3)):
        E_nom, E_gauge, _ = _static_moduli(D, seed)
        assert E_nom == pytest.approx(E_gauge, rel=0.03)


def _grip_depth(meso, bodies):
    """How far the gripped cells reach into the specimen from x1 = 0 and from x1 = D [m]."""
    from ratescale.discrete.loading import gripped_bodies

    c = meso.cells
    depth = []
    for side, group in zip((0, 1), gripped_bodies(meso, bodies)):
        x1 = []
        for k in group:
            for f in c["cell_faces"][c["cell_offsets"][k]:c["cell_offsets"][k + 1]]:
                ids = c["face_vertices"][c["face_offsets"][f]:c["face_offsets"][f + 1]]
                x1.append(c["vertices"][ids, 0])
        x1 = np.concatenate(x1)
        depth.append(x1.max() if side == 0 else meso.size[0] - x1.min())
    return depth


def test_gripped_cells_stiffen_the_nominal_modulus_by_at_most_their_depth():
    # With every cell touching a loaded face gripped (the default), those cells move rigidly
    # with the plates: u/D spreads the plate displacement over D although only the part between
    # the gripped layers deforms, so E_nom ≥ E_gauge, by at most D / (D − a0 − aD) with a the
    # reach of the gripped cells. The interior gauge (middle half) scatters by ~1 % (the
    # on-face-nuclei grips above, where the ratio is 1 in the mean: 0.99–1.01 on these seeds).
    for D, seed in ((100e-6, 1), (200e-6, 3)):
        E_nom, E_gauge, _, meso = _static_moduli(D, seed, bodies="cells", with_meso=True)
        a0, aD = _grip_depth(meso, "cells")
        assert 0.99 <= E_nom / E_gauge <= D / (D - a0 - aD) + 0.01


def test_clamped_grip_adds_the_rotations_of_the_loaded_nuclei():
    # "free" is the spec's literal reading (only u1 prescribed); "clamped" (default) also holds
    # θ1..θ3 of the same nuclei at zero, after the u1 entries that the reactions are read from.
    from ratescale.discrete.loading import loading
    from ratescale.meso.lattice import cubic_lattice

    meso = cubic_lattice((4, 3, 2), 5e-6, 3260.0)
    free_dofs, _ = loading(meso, 1.0, "free")
    clamped_dofs, clamped_vel = loading(meso, 1.0, "clamped")
    n_grip = len(meso.on_face["x1_min"]) + len(meso.on_face["x1_max"])
    assert free_dofs.size == n_grip and clamped_dofs.size == 4 * n_grip
    np.testing.assert_array_equal(clamped_dofs[:n_grip], free_dofs)
    assert np.all(clamped_dofs[n_grip:] % 6 >= 3) and np.all(clamped_vel[n_grip:] == 0)


def test_quasi_static_strength_h1_matches_prototype():
    # §9 prototype: 122 ± 3 MPa at 50 µm with h = 1; validate_strength.py measured 123.0 MPa,
    # std 2.7 MPa over seeds 0–9. One seed must lie within ±4 std of that.
    r = simulate_realization(size=50e-6, strain_rate=1.0, seed=2, uniform_field=True)
    assert 111e6 < r.nominal_strength < 134e6
    s = r.summary()
    # Quasi-static: fabric and reaction strengths agree (no inertia).
    assert s["reaction_strength_x1max_pa"] == pytest.approx(s["nominal_strength_pa"], rel=1e-3)


@pytest.mark.slow
def test_quasi_static_mean_strength_over_seeds():
    # Mean over 10 realizations with h = 1 (prototype 122 ± 3) and with the field (106–109).
    h1 = [simulate_realization(size=50e-6, strain_rate=1.0, seed=s, uniform_field=True)
          .nominal_strength for s in range(10)]
    field = [simulate_realization(size=50e-6, strain_rate=1.0, seed=s).nominal_strength
             for s in range(10)]
    assert np.mean(h1) == pytest.approx(122e6, abs=3 * np.std(h1, ddof=1) / np.sqrt(10) + 2e6)
    se = np.std(field, ddof=1) / np.sqrt(10)
    assert 106e6 - 3 * se < np.mean(field) < 109e6 + 3 * se
