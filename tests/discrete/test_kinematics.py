"""Kinematics and assembly: patch tests, virtual work, mass matrix, fabric stress."""

import numpy as np
import pytest
import scipy.sparse as sp

from ratescale.discrete import assemble, kinematics as kin
from ratescale.discrete.linsolve import factorize
from ratescale.meso.lattice import cubic_lattice

RNG = np.random.default_rng(20261212)


@pytest.fixture(scope="module")
def voronoi():
    from ratescale.meso.geometry import generate

    return generate((40e-6, 30e-6, 10e-6), 6e-6, np.random.default_rng(5))


@pytest.fixture(params=["lattice", "voronoi"])
def meso(request, voronoi):
    if request.param == "lattice":
        return cubic_lattice((5, 4, 3), 5e-6)
    return voronoi


def test_rigid_motion_gives_zero_strain(meso):
    B = kin.strain_operator(meso)
    for _ in range(3):
        c = RNG.normal(size=3) * 1e-6
        theta = RNG.normal(size=3) * 1e-3
        U = kin.rigid_motion(meso, c, theta, origin=RNG.uniform(size=3) * meso.size)
        e = kin.facet_strains(B, U)
        # Strains of order 1e-3 would appear for any wrong sign or lever arm.
        assert np.max(np.abs(e)) <= 1e-12


def test_uniform_strain_gives_projected_strain(meso):
    B = kin.strain_operator(meso)
    G = RNG.normal(size=(3, 3)) * 1e-4
    G = 0.5 * (G + G.T)
    e = kin.facet_strains(B, kin.uniform_strain_motion(meso, G))
    frame = meso.facet_frame
    expected = np.einsum("fi,ij,faj->fa", frame[:, 0], G, frame)
    np.testing.assert_allclose(e, expected, atol=1e-12 * np.abs(G).max() + 1e-20)


def test_uniform_strain_same_fabric_stress_in_interior_bodies():
    # On the lattice every interior body sees the same facets, so σ^k must be identical.
    meso = cubic_lattice((6, 6, 6), 4e-6)
    B = kin.strain_operator(meso)
    G = np.diag([1e-4, -2e-5, 3e-5])
    G[0, 1] = G[1, 0] = 2e-5
    e = kin.facet_strains(B, kin.uniform_strain_motion(meso, G))
    D = np.array([530e9, 0.17 * 530e9, 0.17 * 530e9])
    sigma = kin.body_fabric_stress(meso, e * D)
    grid = np.rint(meso.nuclei / 4e-6).astype(int)
    interior = np.all((grid > 0) & (grid < 5), axis=1)
    s = sigma[interior]
    np.testing.assert_allclose(s, np.broadcast_to(s[0], s.shape), rtol=1e-12, atol=1e-3)
    # Cubic lattice, normal spring E0 and shear αE0: σ11 = E0 ε11, σ12 = αE0 γ12/2·2 = αE0·2ε12.
    assert s[0, 0, 0] == pytest.approx(530e9 * 1e-4, rel=1e-12)
    assert s[0, 0, 1] == pytest.approx(0.17 * 530e9 * 2e-5, rel=1e-12)


def test_virtual_work_and_stiffness(meso):
    B = kin.strain_operator(meso)
    D = np.array([530e9, 90e9, 90e9])
    U = RNG.normal(size=6 * meso.n_bodies) * 1e-8
    dU = RNG.normal(size=U.size) * 1e-8
    t = kin.facet_strains(B, U) * D
    f = assemble.internal_force(B, meso, t)
    # δW_int = Σ A l t·δe must equal f·δU.
    de = kin.facet_strains(B, dU)
    work = np.sum(meso.facet_area * meso.facet_length * np.sum(t * de, axis=1))
    assert f @ dU == pytest.approx(work, rel=1e-12)
    K = assemble.stiffness_matrix(B, assemble.stiffness_weights(meso, D))
    np.testing.assert_allclose(K @ U, f, rtol=1e-10, atol=1e-12 * np.abs(f).max())
    # Fixed-pattern assembly equals the sparse product on the free DOFs.
    free = np.arange(6, 6 * meso.n_bodies)
    pat = assemble.EffectivePattern(meso, free)
    omega = RNG.uniform(size=meso.n_facets)
    w = assemble.stiffness_weights(meso, D, omega)
    A1 = pat.matrix(w, 3.0).toarray()
    M = assemble.mass_matrix(meso)
    A2 = (assemble.stiffness_matrix(B, w) + 3.0 * M)[free][:, free].toarray()
    np.testing.assert_allclose(A1, A2, rtol=1e-10, atol=1e-12 * np.abs(A2).max())


def test_lattice_mass_matrix_kinetic_energy():
    # T = ½ ∫ ρ |v + ω × r|² dV of a half box, checked by Monte Carlo-free quadrature (Gauss 3).
    meso = cubic_lattice((2, 2, 2), 2e-6, density=1000.0)
    lo, hi = meso.cells["box_lo"][0], meso.cells["box_hi"][0]
    v, w = np.array([1.0, -2.0, 0.5]), np.array([3e5, 1e5, -2e5])
    g, gw = np.polynomial.legendre.leggauss(3)
    pts = [0.5 * (lo[k] + hi[k]) + 0.5 * (hi[k] - lo[k]) * g for k in range(3)]
    X = np.stack(np.meshgrid(*pts, indexing="ij"), -1).reshape(-1, 3)
    W = np.einsum("i,j,k->ijk", gw, gw, gw).ravel() * np.prod(hi - lo) / 8
    vel = v + np.cross(w, X - meso.nuclei[0])
    T_exact = 0.5 * 1000.0 * np.sum(W * np.sum(vel**2, axis=1))
    V = np.concatenate([v, w])
    assert 0.5 * V @ meso.mass[0] @ V == pytest.approx(T_exact, rel=1e-12)


def test_nominal_stress_equals_volume_average_of_fabric_stress(meso):
    t = RNG.normal(size=(meso.n_facets, 3)) * 1e8
    w = kin.nominal_stress_weights(meso)
    sigma = kin.body_fabric_stress(meso, t)
    expected = np.sum(meso.volume * sigma[:, 0, 0]) / np.sum(meso.volume)
    assert np.sum(w * t) == pytest.approx(expected, rel=1e-10)


def _skip_unless_available(backend):
    from ratescale.discrete import pardiso
    from ratescale.discrete.linsolve import cholmod_available

    if backend == "cholmod" and not cholmod_available():
        # CHOLMOD is optional by design: the Makefile installs it only where apt is usable
        # (root); elsewhere the solver falls back to SuperLU, which the other cases still test.
        pytest.skip("optional CHOLMOD back-end (scikit-sparse) not installed on this machine")
    if backend == "pardiso" and not pardiso.available():
        # MKL is a dependency on x86-64 only (no wheel elsewhere); there the solver falls back
        # to CHOLMOD or SuperLU, which the other cases still test.
        pytest.skip("MKL PARDISO back-end absent: the mkl wheel exists for x86-64 only")


def _lattice_matrix():
    meso = cubic_lattice((4, 4, 3), 5e-6)
    free = np.arange(6 * meso.n_bodies)
    return assemble.EffectivePattern(meso, free).matrix(
        assemble.stiffness_weights(meso, np.array([530e9, 90e9, 90e9])), 1e16)


@pytest.mark.parametrize("backend", ["splu", "cholmod", "pardiso", "auto"])
def test_factorize_backends_solve(backend):
    _skip_unless_available(backend)
    A = _lattice_matrix()
    x = RNG.normal(size=A.shape[0])
    b = A @ x
    fac = factorize(A, backend, "double")
    # Backward error (what a stable factorisation guarantees), then the forward error that the
    # condition number of this mixed translation/rotation matrix allows.
    r = A @ fac.solve(b) - b
    assert np.linalg.norm(r) <= 1e-12 * np.linalg.norm(b)
    np.testing.assert_allclose(fac.solve(b), x, rtol=0, atol=1e-5 * np.abs(x).max())
    fac.refactor(A * 2.0)
    assert np.linalg.norm(A @ (2.0 * fac.solve(b)) - b) <= 1e-12 * np.linalg.norm(b)
    # Several right-hand sides at once: each column solved to the same backward error.
    B = np.column_stack([b, -3.0 * b, A @ RNG.normal(size=b.size)])
    X = fac.solve(B)
    assert X.shape == B.shape
    for k in range(B.shape[1]):
        assert np.linalg.norm(2.0 * A @ X[:, k] - B[:, k]) <= 1e-12 * np.linalg.norm(B[:, k])


def test_single_precision_factor_is_a_float32_solve():
    # Backward error of a float32 Cholesky: a small multiple of n·ε32 ‖A‖‖x‖ on the scaled
    # (unit-diagonal) matrix; ε32 = 6e-8, n = 288 here. Far above double's, far below what a
    # preconditioner of the Newmark iteration tolerates.
    _skip_unless_available("pardiso")
    A = _lattice_matrix()
    x = RNG.normal(size=A.shape[0])
    b = A @ x
    single = factorize(A, "pardiso", "single")
    double = factorize(A, "pardiso", "double")
    assert single.precision == "single" and single.solve(b).dtype == np.float64
    rel = np.linalg.norm(A @ single.solve(b) - b) / np.linalg.norm(b)
    rel_double = np.linalg.norm(A @ double.solve(b) - b) / np.linalg.norm(b)
    assert rel_double < 1e-13 < 1e-9 < rel < 288 * 6e-8
    assert factorize(A, "pardiso", "auto").precision == "single"
    assert factorize(A, "pardiso").precision == "double"  # the default of the function


def test_single_precision_needs_pardiso():
    from ratescale.errors import InputError

    A = _lattice_matrix()
    with pytest.raises(InputError, match="single"):
        factorize(A, "splu", "single")
    with pytest.raises(InputError, match="precision"):
        factorize(A, "splu", "half")
    assert factorize(A, "splu").precision == "double"


def test_pardiso_rejects_an_indefinite_matrix():
    _skip_unless_available("pardiso")
    A = _lattice_matrix().tolil()
    A[0, 1] = A[1, 0] = 2.0 * np.sqrt(A[0, 0] * A[1, 1])  # |a01| > sqrt(a00 a11)
    for precision in ("double", "single"):  # single first retries in double, then fails too
        with pytest.raises(np.linalg.LinAlgError, match="PARDISO"):
            factorize(A.tocsc(), "pardiso", precision)


def test_single_precision_falls_back_to_double_on_a_nearly_singular_matrix():
    # A nearly static network (mass term ~1e-10 of the stiffness scale, c = 1e9): float32
    # meets a zero pivot in the nearly free rigid modes; the factor is redone in double.
    _skip_unless_available("pardiso")
    meso = cubic_lattice((4, 4, 3), 5e-6)
    free = np.arange(6 * meso.n_bodies)
    A = assemble.EffectivePattern(meso, free).matrix(
        assemble.stiffness_weights(meso, np.array([530e9, 90e9, 90e9])), 1e9)
    fac = factorize(A, "pardiso", "single")
    x = RNG.normal(size=A.shape[0])
    b = A @ x
    assert np.linalg.norm(A @ fac.solve(b) - b) <= 1e-12 * np.linalg.norm(b)
    assert fac.precision == "double"


def test_factorize_rejects_unknown_backend():
    from ratescale.errors import InputError

    with pytest.raises(InputError, match="allowed"):
        factorize(cubic_lattice((2, 2, 2), 1e-6).mass[0:1, 0, 0:1], "umfpack")


def test_effective_pattern_incremental_assembly_equals_a_fresh_one(meso):
    # Re-adding only the facets whose weights changed must give the matrix of a full assembly.
    D = np.array([530e9, 90e9, 90e9])
    free = np.arange(6, 6 * meso.n_bodies)
    pat = assemble.EffectivePattern(meso, free)
    omega = RNG.uniform(0.0, 0.5, meso.n_facets)
    pat.matrix(assemble.stiffness_weights(meso, D, omega), 2.0)
    omega = omega.copy()
    changed = RNG.choice(meso.n_facets, 7, replace=False)
    omega[changed] += 0.3
    w = assemble.stiffness_weights(meso, D, omega)
    updated = pat.matrix(w, 5.0)
    fresh = assemble.EffectivePattern(meso, free).matrix(w, 5.0)
    assert np.array_equal(updated.indptr, fresh.indptr)
    assert np.array_equal(updated.indices, fresh.indices)
    np.testing.assert_allclose(updated.data, fresh.data, rtol=1e-12,
                               atol=1e-12 * np.abs(fresh.data).max())


def test_effective_pattern_is_the_body_graph_times_the_free_dofs(meso):
    # Every facet block couples all twelve DOFs of its two bodies and every mass block the six
    # of one, so the pattern is the body adjacency (self included) expanded to 6×6 blocks and
    # restricted to the free DOFs, built here by scipy, independently of the assembly.
    free = np.setdiff1d(np.arange(6 * meso.n_bodies), [0, 4, 6 * 3 + 2, 6 * 5 + 5])
    pat = assemble.EffectivePattern(meso, free)
    a, b = meso.facet_bodies[:, 0], meso.facet_bodies[:, 1]
    n = meso.n_bodies
    adjacency = sp.coo_matrix((np.ones(2 * a.size + n),
                               (np.concatenate([a, b, np.arange(n)]),
                                np.concatenate([b, a, np.arange(n)]))), shape=(n, n))
    expected = sp.kron(adjacency.tocsr(), np.ones((6, 6))).tocsc()[free][:, free]
    expected.sort_indices()
    assert np.array_equal(pat.indptr, expected.indptr)
    assert np.array_equal(pat.indices, expected.indices)


def test_full_assembly_in_chunks_is_the_assembly_in_one(meso, monkeypatch):
    # The full build adds the facet blocks in chunks, each entry in facet order: the same
    # floating-point sums, to the last bit, as one np.bincount over all facets.
    D = np.array([530e9, 90e9, 90e9])
    free = np.arange(6, 6 * meso.n_bodies)
    w = assemble.stiffness_weights(meso, D, RNG.uniform(0.0, 0.9, meso.n_facets))
    monkeypatch.setattr(assemble, "_FACET_CHUNK", 7)
    pat = assemble.EffectivePattern(meso, free)
    pat.matrix(w, 2.0)
    local = assemble.block_products(pat.blocks, w.reshape(-1, 3)).reshape(-1, 144)
    keep = pat._slot >= 0
    one_pass = np.bincount(pat._slot[keep], weights=local[keep], minlength=pat.nnz)
    assert np.array_equal(pat._stiffness_data, one_pass)
