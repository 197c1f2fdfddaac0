"""Localisation measures against closed forms."""

import numpy as np
import pytest

from ratescale.discrete.localisation import band_width, localisation
from ratescale.errors import InputError


def test_uniform_weights_on_a_uniform_grid():
    x = np.linspace(0.0, 1.0, 10001)
    # 80 % of a uniform mass on [0, 1] needs an interval of length 0.8 (to the grid step).
    assert band_width(x, np.ones_like(x), 0.8) == pytest.approx(0.8, abs=2e-4)
    assert band_width(x, np.ones_like(x), 1.0) == pytest.approx(1.0)


def test_point_masses():
    x = np.array([0.0, 0.5, 0.51, 3.0])
    w = np.array([0.1, 0.45, 0.45, 0.0])
    assert band_width(x, w, 0.9) == pytest.approx(0.01)
    assert band_width(x, w, 0.95) == pytest.approx(0.51)
    assert np.isnan(band_width(x, np.zeros(4)))


def test_order_does_not_matter():
    rng = np.random.default_rng(0)
    x = rng.normal(size=500)
    w = rng.uniform(size=500)
    p = rng.permutation(500)
    assert band_width(x, w) == band_width(x[p], w[p])


def test_gaussian_band_width_is_its_central_interval():
    # Damage centred at x = 0.5 D with a Gaussian profile of sd s: the shortest 80 % interval of
    # a symmetric unimodal density is the central one, 2 * 1.2816 s.
    x = np.linspace(0, 1, 200001)
    s = 0.02
    w = np.exp(-0.5 * ((x - 0.5) / s) ** 2)
    assert band_width(x, w, 0.8) == pytest.approx(2 * 1.2815516 * s, rel=1e-3)


def test_localisation_fraction_and_relative_width():
    c = np.zeros((4, 3))
    c[:, 0] = [1e-6, 2e-6, 3e-6, 4e-6]
    loc = localisation(c, [0.0, 1.0, 1.0, 0.0], size=1e-5)
    assert loc.damaged_fraction == 0.5
    assert loc.band_width == pytest.approx(1e-6)
    assert loc.relative_band_width == pytest.approx(0.1)


def test_bad_shapes():
    with pytest.raises(InputError, match="must be"):
        localisation(np.zeros((3, 3)), np.zeros(4), 1e-4)
    with pytest.raises(InputError, match="mass"):
        band_width([0, 1], [1, 1], mass=0)


def test_crack_position_is_the_densest_window_of_cracked_facets():
    from ratescale.discrete.localisation import crack_position

    D = 200e-6
    rng = np.random.default_rng(3)
    crack = rng.uniform(0.42, 0.48, 31) * D          # a crack band narrower than a tenth
    scatter = (np.arange(6) * 0.15 + 0.02) * D        # isolated cracked facets, 0.15 D apart
    weak = rng.uniform(0, D, 200)                     # damaged below the threshold
    x1 = np.concatenate([crack, scatter, weak])
    omega = np.concatenate([np.full(37, 0.95), rng.uniform(0, 0.9, 200)])
    p = rng.permutation(x1.size)
    pos, cracked = crack_position(x1[p], omega[p], D)
    assert cracked == 37
    # the window of width 0.1 D holding the band holds at most one scattered facet (0.47 D),
    # and the median of 31 (or 32) points sorted in it is the band's median or next to it
    band = np.sort(crack / D)
    assert band[14] <= pos <= band[16]
    assert np.isnan(crack_position(x1, np.zeros_like(x1), D)[0])
    with pytest.raises(InputError):
        crack_position(x1, omega[:-1], D)
