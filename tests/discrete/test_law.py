"""Facet damage law (spec §3 Eqs. 13–19, §4 Eqs. 20–21, §8.C) checked against mathematics.

Single facets are driven along strain paths and the work ∫ t·de · l per unit facet area is
integrated with the trapezoid rule on grids that contain every kink of the response, so the
quadrature error is O(Δ²) ≈ 1e-5 relative; the assertions use 1e-3.
"""

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from ratescale.discrete.law import PARALLEL_MIN_FACETS, FacetLaw, FacetState
from ratescale.discrete.material import Material
from ratescale.errors import InputError

ALN = Material.aln()
E0, ALPHA = ALN.E0, ALN.alpha
PSI0 = -math.atan(ALN.zeta * math.sqrt(ALN.alpha))


def direction(psi, theta=0.0):
    """Unit-ε_eq strain direction (e_n, e_l, e_m) at loading angle ψ, in-plane angle θ."""
    psi, theta = np.broadcast_arrays(np.asarray(psi, float), np.asarray(theta, float))
    c = np.cos(psi) / math.sqrt(ALPHA)
    return np.stack([np.sin(psi), c * np.cos(theta), c * np.sin(theta)], axis=-1)


def drive(law, path):
    """Apply the strains ``path`` (N, m, 3) step by step, committing each step.

    Returns the tractions (N, m, 3), the damage (N, m) and the work per unit area (m,) [J/m²]
    done on the facets from the first to the last point (trapezoid rule).
    """
    state = law.initial_state()
    tractions = np.empty_like(path)
    omega = np.empty(path.shape[:2])
    for k in range(path.shape[0]):
        tractions[k], state = law.evaluate(path[k], state)
        omega[k] = state.omega
    de = np.diff(path, axis=0)
    t_mid = 0.5 * (tractions[1:] + tractions[:-1])
    work = law.lengths * np.einsum("kfi,kfi->f", t_mid, de)
    return tractions, omega, work


def monotone_path(breaks, n_per_segment=(200, 400), decay=None, n_decay=4000, span=40.0):
    """ε_eq grid (N, m): linear up to each break point, then ``span`` decay lengths."""
    pieces, start = [], np.zeros_like(breaks[0])
    for b, n in zip(breaks, n_per_segment):
        pieces.append(start + np.linspace(0.0, 1.0, n + 1)[:-1, None] * (b - start))
        start = b
    pieces.append(start + np.linspace(0.0, span, n_decay + 1)[:, None] * decay)
    return np.concatenate(pieces, axis=0)


LENGTHS = np.array([3e-6, 6e-6, 10e-6, 13.7e-6])
HS = np.array([0.5, 1.0, 1.7])


def grid_facets():
    lengths, hs = (a.ravel() for a in np.meshgrid(LENGTHS, HS, indexing="ij"))
    return lengths, hs


# --- energy: closed forms of spec §3 -------------------------------------------------------


def test_pure_tension_dissipates_gt_h2():
    lengths, hs = grid_facets()
    law = FacetLaw.build(ALN, lengths, hs)
    f = ALN.ft * hs
    eps = monotone_path([f / E0], (200,), decay=f / law.Kt)
    path = eps[:, :, None] * direction(np.pi / 2)[None, None, :]
    tractions, omega, work = drive(law, path)
    stored = 0.5 * law.lengths * np.einsum("fi,fi->f", tractions[-1], path[-1])
    assert np.all(stored < 1e-12 * work)
    np.testing.assert_allclose(work, ALN.Gt * hs**2, rtol=1e-3)
    # h scales the strength (Eq. 20): the peak traction is ft·h.
    np.testing.assert_allclose(tractions[..., 0].max(axis=0), f, rtol=1e-12)
    assert np.all(omega[-1] > 1 - 1e-12)


def test_pure_shear_dissipation_matches_eq19_energy_check():
    lengths, hs = grid_facets()
    keep = lengths < 15e-6  # Ks < Kt without the cap (spec §3: l < 15.0 um)
    lengths, hs = lengths[keep], hs[keep]
    law = FacetLaw.build(ALN, lengths, hs)
    assert law.n_shear_capped == 0
    fs = ALN.fs * hs
    # ε_eq = √α e_T; the peak is at f_eq/E0 = fs/(√α E0), the decay length f_eq/Ks.
    f_eq = fs / math.sqrt(ALPHA)
    eps = monotone_path([f_eq / E0], (200,), decay=f_eq / law.Ks)
    theta = np.linspace(0.0, 2.0, lengths.size)  # any in-plane direction
    path = eps[:, :, None] * direction(0.0, theta)[None, :, :]
    tractions, _, work = drive(law, path)
    expected = hs**2 * (
        ALN.Gs / ALPHA - lengths * ALN.fs**2 * (1 - ALPHA) / (2 * ALPHA**2 * E0)
    )
    np.testing.assert_allclose(work, expected, rtol=1e-3)
    t_t = np.hypot(tractions[..., 1], tractions[..., 2])
    np.testing.assert_allclose(t_t.max(axis=0), fs, rtol=1e-12)


def test_shear_energy_at_6um_is_the_spec_value():
    # spec §3: "For AlN at l = 6 um: about 155 J/m^2 against Gs = 32 J/m^2".
    law = FacetLaw.build(ALN, [6e-6])
    f_eq = ALN.fs / math.sqrt(ALPHA)
    eps = monotone_path([np.array([f_eq / E0])], (200,), decay=f_eq / law.Ks)
    _, _, work = drive(law, eps[:, :, None] * direction(0.0)[None, None, :])
    assert work[0] == pytest.approx(155.3, abs=0.2)


@pytest.mark.parametrize("psi", [np.pi / 3, np.pi / 7, 0.5 * PSI0, 0.9 * PSI0])
def test_proportional_path_dissipation_closed_form(psi):
    """Along a ray of angle ψ, t·de = σ_eq dε_eq, so the work has a closed form.

    For ψ ≥ 0, χ = ε_eq. For ψ0 ≤ ψ < 0 (with e_n,max = 0), e_max = ε_eq cos ψ and
    χ = c ε_eq with c = ψ/ψ0 + cos ψ (1 − ψ/ψ0) < 1: a plateau σ_eq = f from f/E0 to
    f/(c E0), then exponential decay with slope cK. Work per volume:
    f²/(2E0) + f²(1/c − 1)/E0 + f²/(c|K|).
    """
    lengths, hs = grid_facets()
    law = FacetLaw.build(ALN, lengths, hs)
    psi_arr = np.full(lengths.size, psi)
    f = law.f_eq(psi_arr)
    K = law.softening_slope(psi_arr)
    c = 1.0 if psi >= 0 else psi / PSI0 + math.cos(psi) * (1 - psi / PSI0)
    eps = monotone_path([f / E0, f / (c * E0)], (200, 400), decay=f / (c * np.abs(K)))
    path = eps[:, :, None] * direction(psi, 0.3)[None, None, :]
    _, omega, work = drive(law, path)
    expected = lengths * f**2 * (1 / (2 * E0) + (1 / c - 1) / E0 + 1 / (c * np.abs(K)))
    np.testing.assert_allclose(work, expected, rtol=1e-3)
    assert np.all(np.diff(omega, axis=0) >= 0)


# --- unloading, monotonicity, compression --------------------------------------------------


@pytest.mark.parametrize("psi", [np.pi / 2, np.pi / 4, 0.0])
def test_unloading_returns_to_origin_along_damaged_secant(psi):
    lengths, hs = grid_facets()
    law = FacetLaw.build(ALN, lengths, hs)
    psi_arr = np.full(lengths.size, psi)
    f = law.f_eq(psi_arr)
    turn = f / E0 + 2 * f / np.abs(law.softening_slope(psi_arr))
    s = np.concatenate([np.linspace(0, 1, 301), np.linspace(1, 0, 301)[1:],
                        np.linspace(0, 1, 301)[1:], 1 + np.linspace(0, 0.5, 51)[1:]])
    path = (s[:, None] * turn)[:, :, None] * direction(psi, 1.1)[None, None, :]
    tractions, omega, _ = drive(law, path)
    turn_step = 300
    w_turn = omega[turn_step]
    assert np.all(w_turn > 0.5)
    back = slice(turn_step, 3 * 300 + 1)  # unload to 0 and reload to the turning point
    np.testing.assert_array_equal(omega[back], np.broadcast_to(w_turn, omega[back].shape))
    secant = (1 - w_turn)[:, None] * law.stiffness[None, :]
    np.testing.assert_allclose(tractions[back], secant[None] * path[back], rtol=1e-12, atol=0)
    np.testing.assert_array_equal(tractions[600], 0.0)  # the origin
    assert np.all(omega[-1] > w_turn)  # beyond the turning point damage grows again


@settings(max_examples=150, deadline=None)
@given(
    steps=st.lists(
        st.tuples(*[st.floats(-2e-3, 2e-3, allow_subnormal=False)] * 3), min_size=1, max_size=25
    ),
    length=st.floats(3e-6, 14e-6),
    h=st.floats(0.3, 2.0),
)
def test_damage_and_maxima_never_decrease_along_random_paths(steps, length, h):
    law = FacetLaw.build(ALN, [length], [h])
    state = law.initial_state()
    for e in steps:
        strain = np.array([e])
        traction, trial = law.evaluate(strain, state)
        ref_traction, ref = law.evaluate_reference(strain, state)
        assert trial.omega[0] >= state.omega[0]
        assert 0.0 <= trial.omega[0] <= 1.0
        assert trial.e_n_max[0] >= max(state.e_n_max[0], e[0])
        assert trial.e_t_max[0] >= state.e_t_max[0]
        np.testing.assert_allclose(traction, (1 - trial.omega[0]) * law.stiffness * strain,
                                   rtol=1e-15, atol=0)
        assert abs(trial.omega[0] - ref.omega[0]) <= 1e-12
        state = trial


def _damaged_state(law, omega_target_strain=3.0):
    """State after pure tension to ``omega_target_strain`` × the peak strain (ω > 0.5)."""
    f = law.ft
    eps = np.linspace(0, omega_target_strain, 200)[:, None] * (f / E0)
    state = law.initial_state()
    for e in eps:
        _, state = law.evaluate(e[:, None] * direction(np.pi / 2)[None, :], state)
    return state


def test_no_damage_growth_in_compression_beyond_psi0():
    rng = np.random.default_rng(4)
    m = 2000
    law = FacetLaw.build(ALN, rng.uniform(4e-6, 14e-6, m), rng.uniform(0.5, 1.5, m))
    asym = -math.atan(math.sqrt(ALPHA) / ALN.mu)  # the hyperbola is undefined below this
    psi = rng.uniform(-np.pi / 2, PSI0 - 1e-9, m)
    assert psi.min() < asym < PSI0  # covers both sides of the asymptote
    mag = 10 ** rng.uniform(-6, -1, m)
    strain = mag[:, None] * direction(psi, rng.uniform(0, 2 * np.pi, m))
    for state in (law.initial_state(), _damaged_state(law)):
        for evaluate in (law.evaluate, law.evaluate_reference):
            traction, trial = evaluate(strain, state)
            np.testing.assert_array_equal(trial.omega, state.omega)
            np.testing.assert_array_equal(trial.e_n_max, state.e_n_max)
            assert np.all(np.isfinite(traction))
    # Just above ψ0 the same strains do damage the facet (the test above is not vacuous).
    strain_above = 10 * (law.f_eq(np.full(m, PSI0)) / E0)[:, None] * direction(PSI0 + 1e-6)
    _, trial = law.evaluate(strain_above, law.initial_state())
    assert np.all(trial.omega > 0.8)


def test_at_psi0_the_response_is_a_plateau_at_f_eq():
    # K(ψ0) = 0 and χ = ε_eq at ψ = ψ0: σ_eq = f_eq exactly, ω = 1 − f_eq/(E0 ε_eq).
    law = FacetLaw.build(ALN, [6e-6, 9e-6], [1.0, 1.3])
    f = law.f_eq(np.full(2, PSI0))
    eps = 4 * f / E0
    _, trial = law.evaluate(eps[:, None] * direction(PSI0), law.initial_state())
    np.testing.assert_allclose(trial.omega, 1 - f / (E0 * eps), rtol=1e-12)


def test_zero_strain_is_safe_and_keeps_damage():
    law = FacetLaw.build(ALN, [6e-6, 8e-6])
    state = _damaged_state(law)
    for evaluate in (law.evaluate, law.evaluate_reference):
        traction, trial = evaluate(np.zeros((2, 3)), state)
        np.testing.assert_array_equal(traction, 0.0)
        np.testing.assert_array_equal(trial.omega, state.omega)


def test_rotation_in_the_facet_plane_is_invariant():
    rng = np.random.default_rng(1)
    m = 500
    law = FacetLaw.build(ALN, rng.uniform(4e-6, 14e-6, m))
    strain = rng.normal(size=(m, 3)) * 5e-4
    phi = rng.uniform(0, 2 * np.pi, m)
    c, s = np.cos(phi), np.sin(phi)
    rotated = strain.copy()
    rotated[:, 1] = c * strain[:, 1] - s * strain[:, 2]
    rotated[:, 2] = s * strain[:, 1] + c * strain[:, 2]
    t1, s1 = law.evaluate(strain, law.initial_state())
    t2, s2 = law.evaluate(rotated, law.initial_state())
    np.testing.assert_allclose(s2.omega, s1.omega, rtol=0, atol=1e-14)
    np.testing.assert_allclose(t2[:, 1], c * t1[:, 1] - s * t1[:, 2], rtol=1e-12, atol=1e-3)


# --- the ingredients: hyperbola, slope, constants ------------------------------------------


def test_f_eq_end_points_scale_with_h():
    hs = np.array([0.4, 1.0, 2.5])
    law = FacetLaw.build(ALN, np.full(3, 6e-6), hs)
    np.testing.assert_allclose(law.f_eq(np.full(3, np.pi / 2)), ALN.ft * hs, rtol=1e-14)
    np.testing.assert_allclose(law.f_eq(np.zeros(3)), ALN.fs * hs / math.sqrt(ALPHA), rtol=1e-14)


def test_f_eq_lies_on_the_hyperbola_and_matches_the_unrationalised_form():
    law = FacetLaw.build(ALN, [6e-6])
    ft, mu, eta = ALN.ft, ALN.mu, ALN.fs / ALN.ft
    sigma_a = ft / 2 * (eta**2 / mu**2 - 1)
    asym = -math.atan(math.sqrt(ALPHA) / mu)
    psi = np.linspace(asym + 0.02, np.pi / 2, 2001)
    f = law.f_eq(psi)
    t_n, t_t = f * np.sin(psi), math.sqrt(ALPHA) * f * np.cos(psi)
    lhs, rhs = t_t**2, mu**2 * (ft - t_n) * (ft + 2 * sigma_a - t_n)
    # Near ψ = π/2 both sides carry the cancellation ft − t_n: compare on μ² ft (ft + 2σa).
    np.testing.assert_allclose(lhs, rhs, rtol=1e-10, atol=1e-12 * mu**2 * ft * (ft + 2 * sigma_a))
    # Eq. (16) as printed, away from its 0/0 point tan ψ = √α/μ.
    s, c = np.sin(psi), np.cos(psi)
    d = ALPHA * c**2 / mu**2 - s**2
    ok = np.abs(d) > 0.05
    b = ft + sigma_a
    raw = (-b * s + np.sqrt(b**2 * s**2 + d * (ft + 2 * sigma_a) * ft)) / d
    np.testing.assert_allclose(f[ok], raw[ok], rtol=1e-9)
    assert law.f_eq(np.array([asym + 1e-6]))[0] > 100 * ft  # asymptote |t_T| ≈ μ|t_n|


def test_softening_slope_end_points():
    law = FacetLaw.build(ALN, LENGTHS)
    np.testing.assert_allclose(law.softening_slope(np.full(4, np.pi / 2)), -law.Kt, rtol=1e-14)
    np.testing.assert_allclose(law.softening_slope(np.zeros(4)), -law.Ks, rtol=1e-12)
    np.testing.assert_allclose(law.softening_slope(np.full(4, law.psi0)), 0.0, atol=1e-6)
    assert law.psi0 == pytest.approx(math.radians(-21.39), abs=math.radians(0.005))


@pytest.mark.parametrize(
    ("length", "kt", "ks", "n_t"),
    [(3e-6, 0.0658, 0.0400, 4.40), (6e-6, 0.1360, 0.0908, 5.16), (10e-6, 0.2375, 0.1840, 6.99)],
)
def test_constants_match_the_spec_table(length, kt, ks, n_t):
    law = FacetLaw.build(ALN, [length])
    assert law.Kt[0] / E0 == pytest.approx(kt, abs=5e-5)
    assert law.Ks[0] / E0 == pytest.approx(ks, abs=5e-5)
    assert law.n_t[0] == pytest.approx(n_t, abs=5e-3)


def test_slopes_use_mean_values_independent_of_h():
    a = FacetLaw.build(ALN, LENGTHS, np.full(4, 1.0))
    b = FacetLaw.build(ALN, LENGTHS, np.array([0.3, 0.9, 1.4, 2.2]))
    for name in ("Kt", "Ks", "n_t"):
        np.testing.assert_array_equal(getattr(a, name), getattr(b, name))


def test_shear_slope_cap_is_counted():
    # 15.0 um < l < 28.5 um: Ks >= Kt, capped to 0.99 Kt (spec §8.C.6).
    law = FacetLaw.build(ALN, [6e-6, 20e-6, 25e-6])
    assert law.n_shear_capped == 2
    np.testing.assert_allclose(law.Ks[1:], 0.99 * law.Kt[1:], rtol=1e-15)
    assert np.all(np.isfinite(law.n_t)) and np.all(law.n_t > 0)


# --- kernel versus reference, purity -------------------------------------------------------


@pytest.mark.parametrize("m", [700, 2 * PARALLEL_MIN_FACETS + 1])
def test_numba_kernel_agrees_with_numpy_reference(m):
    rng = np.random.default_rng(m)
    law = FacetLaw.build(ALN, rng.uniform(3e-6, 14e-6, m), rng.uniform(0.3, 2.0, m))
    strain = rng.normal(size=(m, 3)) * 10 ** rng.uniform(-5, -2.5, (m, 1))
    strain[:5] = 0.0
    strain[5:10, 1:] = 0.0  # pure normal, e_T = 0
    state = FacetState(
        rng.uniform(0, 1e-3, m) * (rng.random(m) < 0.5),
        rng.uniform(0, 1e-3, m) * (rng.random(m) < 0.5),
        rng.uniform(0, 0.9, m) * (rng.random(m) < 0.5),
    )
    t, s = law.evaluate(strain, state)
    t_ref, s_ref = law.evaluate_reference(strain, state)
    assert 0.05 < np.mean(s.omega > state.omega) < 0.95  # both branches exercised
    np.testing.assert_allclose(t, t_ref, rtol=1e-12, atol=1e-12 * np.abs(t_ref).max())
    np.testing.assert_allclose(s.omega, s_ref.omega, rtol=0, atol=1e-12)
    np.testing.assert_array_equal(s.e_n_max, s_ref.e_n_max)
    np.testing.assert_array_equal(s.e_t_max, s_ref.e_t_max)


def test_evaluate_is_pure():
    law = FacetLaw.build(ALN, [6e-6, 7e-6])
    state = _damaged_state(law)
    copies = [a.copy() for a in (state.e_n_max, state.e_t_max, state.omega)]
    strain = np.array([[1e-3, 2e-4, -1e-4], [5e-4, 0.0, 3e-4]])
    first = law.evaluate(strain, state)
    second = law.evaluate(strain, state)
    for a, b in zip(copies, (state.e_n_max, state.e_t_max, state.omega)):
        np.testing.assert_array_equal(a, b)
    np.testing.assert_array_equal(first[0], second[0])
    np.testing.assert_array_equal(first[1].omega, second[1].omega)


def test_secant_diagonal():
    law = FacetLaw.build(ALN, [6e-6, 7e-6])
    state = FacetState(np.zeros(2), np.zeros(2), np.array([0.0, 0.25]))
    np.testing.assert_allclose(
        law.secant_diagonal(state),
        [[E0, ALPHA * E0, ALPHA * E0], [0.75 * E0, 0.75 * ALPHA * E0, 0.75 * ALPHA * E0]],
    )


# --- bad input -------------------------------------------------------------------------------


def test_snap_back_in_shear_names_length_and_limit():
    pattern = r"l_ij = 30 um snaps back in shear.*below 2 alpha l_s = .*= 28\.47"
    with pytest.raises(InputError, match=pattern):
        FacetLaw.build(ALN, [6e-6, 30e-6, 12e-6])


def test_snap_back_in_tension_names_length_and_limit():
    tough_in_shear = Material.from_mapping({"Gs": 1000.0}, base=ALN)
    with pytest.raises(InputError, match=r"l_ij = 100 um snaps back in tension.*2 l_t = .*= 94\.2"):
        FacetLaw.build(tough_in_shear, [100e-6])


@pytest.mark.parametrize(
    ("lengths", "h", "pattern"),
    [
        ([6e-6, 0.0], None, "facet length 0.0 m must be positive"),
        ([6e-6, np.nan], None, "facet length nan"),
        ([6e-6, 7e-6], [1.0, -0.5], "h = -0.5 must be positive"),
        ([6e-6, 7e-6], [1.0], "h has 1 values but there are 2"),
    ],
)
def test_bad_lengths_and_fields(lengths, h, pattern):
    with pytest.raises(InputError, match=pattern):
        FacetLaw.build(ALN, lengths, h)


def test_bad_strain_shape():
    law = FacetLaw.build(ALN, [6e-6, 7e-6])
    with pytest.raises(InputError, match=r"shape \(3, 3\), expected \(2, 3\)"):
        law.evaluate(np.zeros((3, 3)), law.initial_state())


def test_law_constants_are_read_only():
    law = FacetLaw.build(ALN, [6e-6, 7e-6])
    with pytest.raises(ValueError):
        law.Kt[0] = 0.0
    with pytest.raises(ValueError):
        law.stiffness[0] = 0.0
