"""Per-step sums over facets and bodies in one pass each (numba): the observables and energy
bookkeeping of :mod:`ratescale.discrete.observe` and the body-wise products of the
explicit scheme. numpy would build several (m, 3) temporaries per step for each of these, which
at 800 µm costs as much as the explicit step itself."""

from __future__ import annotations

import numba
import numpy as np


@numba.njit(cache=True, fastmath=False)
def accept_facets(weight, w_sigma, t_old, t_new, e_old, e_new, omega, facet_work):
    """Add the trapezoidal work of a step to ``facet_work`` and sum the new state.

    Parameters
    ----------
    weight : (m,) float
        A·l of every facet [m³].
    w_sigma : (m, 3) float
        Weights of the fabric stress, σ_a = Σ w·t (Eq. 24).
    t_old, t_new, e_old, e_new : (m, 3) float
        Tractions [Pa] and strains before and after the step.
    omega : (m,) float
        Damage after the step.
    facet_work : (m,) float
        Work done on each facet so far [J], updated in place: += A l ½(t_old + t_new)·Δe.

    Returns
    -------
    sigma_a [Pa], elastic energy ½ Σ A l t·e [J], total facet work [J], max damage.
    """
    sigma = 0.0
    elastic = 0.0
    total = 0.0
    peak = 0.0
    for k in range(weight.shape[0]):
        work = 0.0
        energy = 0.0
        for a in range(3):
            work += 0.5 * (t_old[k, a] + t_new[k, a]) * (e_new[k, a] - e_old[k, a])
            energy += t_new[k, a] * e_new[k, a]
            sigma += w_sigma[k, a] * t_new[k, a]
        facet_work[k] += weight[k] * work
        total += facet_work[k]
        elastic += 0.5 * weight[k] * energy
        if omega[k] > peak:
            peak = omega[k]
    return sigma, elastic, total, peak


@numba.njit(cache=True, fastmath=False)
def largest_increase(old, new):
    """max(new − old, 0) over the entries."""
    out = 0.0
    for k in range(old.shape[0]):
        d = new[k] - old[k]
        if d > out:
            out = d
    return out


@numba.njit(cache=True, fastmath=False)
def body_products(blocks, x):
    """y_k = blocks_k x_k for every body: (n, 6, 6) times x (6n,) → (6n,)."""
    n = blocks.shape[0]
    y = np.empty(6 * n)
    for k in range(n):
        for i in range(6):
            acc = 0.0
            for j in range(6):
                acc += blocks[k, i, j] * x[6 * k + j]
            y[6 * k + i] = acc
    return y


def body_quadratic(blocks, x) -> float:
    """½ Σ_k x_kᵀ blocks_k x_k (kinetic energy with the body masses)."""
    return 0.5 * float(x @ body_products(blocks, x))
