"""Tests of the Gauss–Weibull random field (spec §4, §8.D).

The mathematics checked:

* the factored EOLE projection equals the dense formula ĥ = Σ ξ_r/√λ_r φ_rᵀ C_{x,grid};
* the Kronecker spectrum of 1-D eigenpairs is the spectrum of the full grid matrix, and the
  truncation is the smallest one that keeps ``trace_fraction`` of the trace;
* EOLE is the conditional expectation of the exact field given the kept modes, so with the
  residual R ⊥ ĥ: Var ĥ(x) = 1 − ε(x) and |ρ(x, y) − Cov[ĥ(x), ĥ(y)]| ≤ √(ε(x) ε(y));
  at grid nodes the mean of ε is exactly 1 − kept_fraction;
* Monte-Carlo: correlation at lags 0.5 l_a, l_a, 2 l_a (Fisher z, 3 σ), Gaussian and grafted
  marginals (Kolmogorov–Smirnov), mean and CoV of h, on pooled points ≥ 3 l_a apart
  (correlation ≤ e⁻⁹ ≈ 1e-4, treated as independent) from independent seeds.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy import stats

from ratescale.errors import InputError
from ratescale.meso import fields as F

LA = 24e-6
SIZE_200 = np.array([200e-6, 200e-6, 10e-6])


@pytest.fixture(scope="module")
def spec():
    return F.FieldSpec()


@pytest.fixture(scope="module")
def basis_200(spec):
    return F.field_basis(SIZE_200, spec)


def _box_points(rng, m, size):
    return rng.uniform(0.0, 1.0, (m, 3)) * size


def _dense_eole(x, basis, xi):
    """The textbook EOLE with the full grid and Kronecker eigenvectors (small grids only)."""
    la = basis.correlation_length
    d = basis.dimension
    mesh = np.meshgrid(*basis.axes, indexing="ij")
    grid = np.stack([g.ravel() for g in mesh], axis=1)
    diff = x[:, None, :d] - grid[None, :, :]
    c = np.exp(-np.sum(diff**2, axis=2) / la**2)
    cols = []
    for mode in basis.modes:
        v = np.ones(1)
        for k in range(d):
            v = np.kron(v, basis.eigenvectors[k][:, mode[k]])
        cols.append(v)
    phi = np.stack(cols, axis=1)
    return c @ phi @ (xi / np.sqrt(basis.mode_eigenvalues))


# --- spectral basis -------------------------------------------------------------------------


@pytest.mark.parametrize(
    "dimension, length",
    # 60 µm: every axis shorter than the projection window (full 1-D products);
    # 320, 400 µm: the x1 axis (63, 75 nodes) uses the windowed, grouped projection.
    [(2, 60e-6), (3, 60e-6), (2, 400e-6), (3, 320e-6)],
)
def test_factored_projection_equals_dense_eole(dimension, length):
    size = np.array([length, 50e-6, 10e-6])
    spec = F.FieldSpec(dimension=dimension)
    basis = F.field_basis(size, spec)
    x = _box_points(np.random.default_rng(3), 300, size)
    g = F.gaussian_field(x, size, spec, np.random.default_rng(7), basis=basis)
    xi = np.random.default_rng(7).standard_normal(basis.n_modes)
    dense = _dense_eole(x, basis, xi)
    np.testing.assert_allclose(g, dense, rtol=0, atol=1e-11 * np.abs(dense).max())


def test_windowed_axis_projection_equals_full_product():
    la = LA
    nodes = -la + (la / 4) * np.arange(200)  # 200 nodes: far longer than the window
    phi = np.linalg.eigh(F._corr_1d(nodes, nodes, la))[1][:, ::-1][:, :60].copy()
    xk = np.random.default_rng(1).uniform(nodes[0], nodes[-1], 5000)
    xk[:4] = [nodes[0], nodes[-1], nodes[1] + 1e-9, nodes[-2] - 1e-9]  # the clipped ends
    full = F._corr_1d(xk, nodes, la) @ phi
    np.testing.assert_allclose(F._project_axis(xk, nodes, phi, la), full, rtol=0, atol=1e-14)


def test_kronecker_spectrum_is_the_grid_spectrum_and_truncation_is_minimal(spec):
    size = np.array([40e-6, 30e-6, 10e-6])
    basis = F.field_basis(size, spec)
    n1, n2 = basis.grid_shape
    mesh = np.meshgrid(*basis.axes, indexing="ij")
    grid = np.stack([g.ravel() for g in mesh], axis=1)
    dist2 = np.sum((grid[:, None, :] - grid[None, :, :]) ** 2, axis=2)
    full = np.sort(np.linalg.eigvalsh(np.exp(-dist2 / LA**2)))[::-1]
    trace = n1 * n2
    np.testing.assert_allclose(full.sum(), trace, rtol=1e-12)
    r = basis.n_modes
    np.testing.assert_allclose(basis.mode_eigenvalues, full[:r], rtol=1e-9, atol=1e-12)
    assert basis.kept_fraction >= spec.trace_fraction
    assert full[: r - 1].sum() / trace < spec.trace_fraction
    np.testing.assert_allclose(basis.kept_fraction, full[:r].sum() / trace, rtol=1e-12)


@pytest.mark.parametrize("fraction", [0.9, 0.99, 0.999, 1.0])
def test_truncation_keeps_the_requested_trace(fraction):
    basis = F.field_basis(SIZE_200, F.FieldSpec(trace_fraction=fraction))
    assert basis.kept_fraction >= fraction * (1 - 1e-12)
    lam = basis.mode_eigenvalues
    assert np.all(np.diff(lam) <= 0)
    trace = float(np.prod(basis.grid_shape))
    if fraction < 1:
        assert (lam.sum() - lam[-1]) / trace < fraction


def test_grid_covers_specimen_plus_margin_at_the_spacing(spec, basis_200):
    for k, ax in enumerate(basis_200.axes):
        np.testing.assert_allclose(np.diff(ax), LA / 4, rtol=1e-12)
        assert ax[0] <= -LA + 1e-15 and ax[-1] >= SIZE_200[k] + LA - 1e-15
        # Centred: equal overhang on both sides.
        np.testing.assert_allclose(-ax[0], ax[-1] - SIZE_200[k], rtol=1e-12)
    assert basis_200.dimension == 2


def test_point_variance_error_mean_at_nodes_equals_lost_trace(spec, basis_200):
    mesh = np.meshgrid(*basis_200.axes, indexing="ij")
    nodes = np.stack([mesh[0].ravel(), mesh[1].ravel(), np.zeros(mesh[0].size)], axis=1)
    eps = F.point_variance_error(nodes, SIZE_200, spec, basis=basis_200)
    np.testing.assert_allclose(eps.mean(), 1 - basis_200.kept_fraction, rtol=1e-9)
    assert np.all(eps >= -1e-12)


def test_eole_covariance_within_the_projection_bound(spec, basis_200):
    rng = np.random.default_rng(11)
    a = rng.uniform(0.25, 0.75, (500, 3)) * SIZE_200
    eps_a = F.point_variance_error(a, SIZE_200, spec, basis=basis_200)
    np.testing.assert_allclose(
        F.gaussian_covariance(a, a, SIZE_200, spec, basis=basis_200), 1 - eps_a, atol=1e-12
    )
    assert eps_a.max() < 0.02  # a 99 % truncation loses about 1 % of the point variance
    for lag in (0.5, 1.0, 2.0, 3.0):
        theta = rng.uniform(0, 2 * np.pi, a.shape[0])
        b = a + lag * LA * np.stack([np.cos(theta), np.sin(theta), 0 * theta], axis=1)
        eps_b = F.point_variance_error(b, SIZE_200, spec, basis=basis_200)
        cov = F.gaussian_covariance(a, b, SIZE_200, spec, basis=basis_200)
        bound = np.sqrt(np.clip(eps_a, 0, None) * np.clip(eps_b, 0, None))
        assert np.all(np.abs(cov - math.exp(-(lag**2))) <= bound + 1e-12)


def test_three_dimensional_covariance_along_thickness():
    size = np.array([100e-6, 100e-6, 100e-6])
    spec = F.FieldSpec(dimension=3)
    basis = F.field_basis(size, spec)
    assert basis.dimension == 3 and len(basis.grid_shape) == 3
    rng = np.random.default_rng(5)
    a = rng.uniform(0.3, 0.5, (200, 3)) * size
    for lag in (0.5, 1.0, 2.0):
        b = a + np.array([0.0, 0.0, lag * LA])
        cov = F.gaussian_covariance(a, b, size, spec, basis=basis)
        eps_a = F.point_variance_error(a, size, spec, basis=basis)
        eps_b = F.point_variance_error(b, size, spec, basis=basis)
        assert np.all(np.abs(cov - math.exp(-(lag**2))) <= np.sqrt(eps_a * eps_b) + 1e-12)


def test_two_dimensional_field_is_constant_through_the_thickness(spec):
    x = _box_points(np.random.default_rng(2), 100, SIZE_200)
    top = x.copy()
    top[:, 2] = SIZE_200[2]
    bottom = x.copy()
    bottom[:, 2] = 0.0
    g_top = F.gaussian_field(top, SIZE_200, spec, np.random.default_rng(9))
    g_bottom = F.gaussian_field(bottom, SIZE_200, spec, np.random.default_rng(9))
    np.testing.assert_array_equal(g_top, g_bottom)


# --- reproducibility ------------------------------------------------------------------------


def test_same_seed_bit_identical_other_seed_different(spec):
    size = np.array([150e-6, 150e-6, 10e-6])
    x = _box_points(np.random.default_rng(0), 20000, size)  # more than one projection block
    a = F.gaussian_field(x, size, spec, np.random.default_rng(123))
    b = F.gaussian_field(x, size, spec, np.random.default_rng(123))
    c = F.gaussian_field(x, size, spec, np.random.default_rng(124))
    assert a.tobytes() == b.tobytes()
    assert np.mean(a == c) < 1e-3


def test_value_at_a_point_does_not_depend_on_the_other_points(spec, basis_200):
    x = _box_points(np.random.default_rng(4), 10000, SIZE_200)
    full = F.gaussian_field(x, SIZE_200, spec, np.random.default_rng(5), basis=basis_200)
    part = F.gaussian_field(x[::7], SIZE_200, spec, np.random.default_rng(5), basis=basis_200)
    np.testing.assert_allclose(part, full[::7], rtol=0, atol=1e-12)


def test_empty_centroids_give_empty_field(spec):
    out = F.gaussian_field(np.zeros((0, 3)), SIZE_200, spec, np.random.default_rng(0))
    assert out.shape == (0,)


# --- Monte-Carlo ----------------------------------------------------------------------------

N_SEEDS = 300
LAGS = (0.5, 1.0, 2.0)
SIZE_MC = np.array([300e-6, 300e-6, 10e-6])


def _anchors():
    # Anchors 5 l_a apart: points of different anchors (lags ≤ 2 l_a) stay ≥ 3 l_a apart.
    side = np.arange(10e-6, SIZE_MC[0] - 2 * LA, 5 * LA)
    a1, a2 = np.meshgrid(side, side, indexing="ij")
    return np.stack([a1.ravel(), a2.ravel(), np.full(a1.size, 5e-6)], axis=1)


@pytest.fixture(scope="module")
def pooled_pairs(spec):
    """For each seed: the field at every anchor and at anchor + lag·(cos θ, sin θ)."""
    basis = F.field_basis(SIZE_MC, spec)
    anchors = _anchors()
    at_anchor, at_lag = [], {lag: [] for lag in LAGS}
    for seed in range(N_SEEDS):
        rng = np.random.default_rng([2024, seed])
        theta = rng.uniform(0, np.pi / 2, anchors.shape[0])
        unit = np.stack([np.cos(theta), np.sin(theta), 0 * theta], axis=1)
        pts = np.concatenate([anchors] + [anchors + lag * LA * unit for lag in LAGS])
        g = F.gaussian_field(pts, SIZE_MC, spec, rng, basis=basis)
        n = anchors.shape[0]
        at_anchor.append(g[:n])
        for i, lag in enumerate(LAGS):
            at_lag[lag].append(g[n * (i + 1) : n * (i + 2)])
    return np.concatenate(at_anchor), {k: np.concatenate(v) for k, v in at_lag.items()}


@pytest.mark.parametrize("lag", LAGS)
def test_empirical_correlation_matches_model(pooled_pairs, lag):
    a, by_lag = pooled_pairs
    b = by_lag[lag]
    n = a.size
    r = np.corrcoef(a, b)[0, 1]
    # Fisher z: atanh(r) ~ N(atanh(ρ), 1/(n − 3)); 3 σ is a two-sided 0.27 % test per lag.
    z_err = abs(np.arctanh(r) - np.arctanh(math.exp(-(lag**2))))
    assert z_err < 3 / math.sqrt(n - 3), (lag, r, n)


def test_gaussian_marginal_is_standard_normal(pooled_pairs):
    a, _ = pooled_pairs
    # KS at significance 0.001 on ~2700 independent values; the truncation (Var = 1 − ε,
    # ε ≈ 0.01) shifts the CDF by ≤ 0.002, far below the KS critical distance ~0.037.
    assert stats.kstest(a, "norm").pvalue > 1e-3


@pytest.fixture(scope="module")
def marginal(spec):
    return F.marginal(spec)


@pytest.fixture(scope="module")
def pooled_h(spec, marginal):
    """h at the anchors (≥ 5 l_a apart) of N_SEEDS independent realizations, via sample()."""
    basis = F.field_basis(SIZE_MC, spec)
    anchors = _anchors()
    out = [
        F.sample(anchors, SIZE_MC, spec, np.random.default_rng([77, seed]), basis=basis).h
        for seed in range(N_SEEDS)
    ]
    return np.concatenate(out)


def test_marginal_has_the_spec_parameters(marginal):
    # Spec §1 table, power-law tail: μ_G, δ_G, σ_gr, s_0, r_f (printed to 6 digits).
    assert marginal.mu == pytest.approx(0.998862, abs=1e-6)
    assert marginal.delta == pytest.approx(0.201666, abs=1e-6)
    assert marginal.sigma_gr == pytest.approx(0.426261, abs=1e-6)
    assert marginal.s0 == pytest.approx(0.549174, abs=1e-6)
    assert marginal.r_f == pytest.approx(1.001764, abs=1e-6)


def test_empirical_marginal_matches_grafted_cdf(pooled_h, marginal):
    # KS at significance 0.001 over N_SEEDS × 9 effectively independent facets.
    assert pooled_h.size == N_SEEDS * 9
    assert stats.kstest(pooled_h, marginal.cdf).pvalue > 1e-3


def test_mean_and_cov_of_h(pooled_h):
    n = pooled_h.size
    mean, std = pooled_h.mean(), pooled_h.std(ddof=1)
    # 3 σ Monte-Carlo bounds: SE(mean) = σ/√n; SE(s) ≈ σ √((κ − 1)/(4n)) with the sample
    # kurtosis κ. The truncation bias of the std (factor √(1 − ε) ≈ 0.996) is below 1/3 of it.
    kurt = stats.kurtosis(pooled_h, fisher=False)
    assert abs(mean - 1.0) < 3 * 0.2 / math.sqrt(n)
    assert abs(std - 0.2) < 3 * 0.2 * math.sqrt((kurt - 1) / (4 * n))


def test_sample_is_the_transformed_gaussian_field_and_reproducible(spec, marginal):
    x = _box_points(np.random.default_rng(8), 3000, SIZE_200)
    s1 = F.sample(x, SIZE_200, spec, np.random.default_rng(42))
    s2 = F.sample(x, SIZE_200, spec, np.random.default_rng(42))
    assert s1.h.tobytes() == s2.h.tobytes()
    g = F.gaussian_field(x, SIZE_200, spec, np.random.default_rng(42))
    assert s1.gaussian.tobytes() == g.tobytes()
    np.testing.assert_array_equal(s1.h, F.to_marginal(g, spec))
    assert s1.h.shape == (3000,) and np.all(s1.h > 0)
    assert s1.kept_fraction >= 0.99 and s1.n_modes > 0 and len(s1.grid_shape) == 2


def test_transform_is_accurate_in_both_tails(spec, marginal):
    g = np.concatenate([np.linspace(-60, 60, 1201), [0.0]])
    h = F.to_marginal(g, spec)
    assert np.all(np.isfinite(h)) and np.all(h > 0)
    assert np.all(np.diff(h[:-1]) > 0)
    lo = g < 0
    # Round trip in log space: ln F(h) = ln Φ(ĥ) below the median, ln(1 − F(h)) = ln Φ(−ĥ)
    # above, to 1e-9 relative — the accuracy a naive ppf(Φ(ĥ)) loses beyond |ĥ| ≈ 8.
    from scipy.special import log_ndtr

    np.testing.assert_allclose(marginal.logcdf(h[lo]), log_ndtr(g[lo]), rtol=1e-9)
    np.testing.assert_allclose(marginal.logsf(h[~lo]), log_ndtr(-g[~lo]), rtol=1e-9)
    # Weibull tail, Eq. (2a) power law: h = s_0 Φ(ĥ)^{1/m} below the graft.
    deep = g < -10
    np.testing.assert_allclose(
        h[deep], marginal.s0 * np.exp(log_ndtr(g[deep]) / spec.weibull_modulus), rtol=1e-12
    )


# --- bad input ------------------------------------------------------------------------------


@pytest.mark.parametrize(
    "kwargs, word",
    [
        ({"correlation_length": -1e-6}, "correlation_length"),
        ({"correlation_length": float("nan")}, "correlation_length"),
        ({"grid_spacing": 0.0}, "grid_spacing"),
        ({"margin": -1e-6}, "margin"),
        ({"trace_fraction": 0.0}, "trace_fraction"),
        ({"trace_fraction": 1.5}, "trace_fraction"),
        ({"dimension": 4}, "dimension"),
        ({"dimension": 1}, "dimension"),
        ({"dimension": 2.0}, "dimension"),
        ({"cov": 0.0}, "cov"),
        ({"weibull_modulus": -3.0}, "weibull_modulus"),
        ({"grafting_probability": 1.0}, "grafting_probability"),
        ({"grafting_probability": 0.0}, "grafting_probability"),
        ({"method": "gstools"}, "gstools"),
        ({"sampling": "sobol"}, "sobol"),
        ({"correlation_length": "24um"}, "correlation_length"),
    ],
)
def test_bad_spec_values_raise_input_error_naming_them(kwargs, word):
    with pytest.raises(InputError, match=word):
        F.FieldSpec(**kwargs)


def test_from_mapping_rejects_unknown_keys_and_parses_units():
    with pytest.raises(InputError, match="correlation_lenght"):
        F.FieldSpec.from_mapping({"correlation_lenght": 24e-6})
    spec = F.FieldSpec.from_mapping({"correlation_length": "30um", "grid_spacing": "5um"})
    assert spec.correlation_length == pytest.approx(30e-6)
    assert spec.spacing == pytest.approx(5e-6)
    assert spec.grid_margin == pytest.approx(30e-6)
    assert F.FieldSpec.from_mapping({}) == F.FieldSpec()
    # The campaign store records dataclasses.asdict(spec) (None for the derived lengths).
    import dataclasses

    other = F.FieldSpec(dimension=3, trace_fraction=0.995, margin=0.0)
    assert F.FieldSpec.from_mapping(dataclasses.asdict(other)) == other
    with pytest.raises(InputError, match="mapping"):
        F.FieldSpec.from_mapping([("dimension", 3)])


def test_bad_geometry_inputs(spec):
    rng = np.random.default_rng(0)
    with pytest.raises(InputError, match="shape"):
        F.gaussian_field(np.zeros((5, 2)), SIZE_200, spec, rng)
    with pytest.raises(InputError, match="size"):
        F.gaussian_field(np.zeros((5, 3)), [1e-4, -1e-4, 1e-5], spec, rng)
    with pytest.raises(InputError, match="outside the field grid"):
        # Micrometres passed where metres are expected.
        F.gaussian_field(np.full((5, 3), 150.0), SIZE_200, spec, rng)
    with pytest.raises(InputError, match="non-finite"):
        F.gaussian_field(np.full((5, 3), np.nan), SIZE_200, spec, rng)
    with pytest.raises(InputError, match="Generator"):
        F.gaussian_field(np.zeros((5, 3)), SIZE_200, spec, 42)
    with pytest.raises(InputError, match="nodes"):
        F.field_basis([1.0, 1.0, 1e-5], spec)  # 1 m at 6 µm: far beyond the node limit


@pytest.mark.slow
def test_empirical_covariance_matches_exact_generator_covariance_tightly(spec):
    """3000 realizations × 9 pairs per lag: Fisher-z 3 σ ≈ 0.018, against the exact
    Cov/√(Var Var) of the generator (not the model, whose difference ≤ ε ≈ 0.01 would be at
    the resolution of this test)."""
    basis = F.field_basis(SIZE_MC, spec)
    anchors = _anchors()
    n = anchors.shape[0]
    lags = (0.25, 0.5, 1.0, 1.5, 2.0)
    unit = np.array([[math.cos(0.3), math.sin(0.3), 0.0]])
    pts = np.concatenate([anchors] + [anchors + lag * LA * unit for lag in lags])
    values = np.stack(
        [
            F.gaussian_field(pts, SIZE_MC, spec, np.random.default_rng([99, s]), basis=basis)
            for s in range(3000)
        ]
    )
    eps = F.point_variance_error(pts, SIZE_MC, spec, basis=basis)
    for i, lag in enumerate(lags):
        a = values[:, :n].ravel()
        b = values[:, n * (i + 1) : n * (i + 2)].ravel()
        cov = F.gaussian_covariance(anchors, pts[n * (i + 1) : n * (i + 2)], SIZE_MC, spec,
                                    basis=basis)
        exact = np.mean(cov / np.sqrt((1 - eps[:n]) * (1 - eps[n * (i + 1) : n * (i + 2)])))
        r = np.corrcoef(a, b)[0, 1]
        assert abs(np.arctanh(r) - np.arctanh(exact)) < 3 / math.sqrt(a.size - 3), (lag, r, exact)
