"""Grips: which bodies and DOFs they hold, against the exact uniform-strain states of lattices."""

from __future__ import annotations

import numpy as np
import pytest
import scipy.sparse as sp

from _discrete_elastic import ElasticLaw
from ratescale.discrete import assemble, kinematics
from ratescale.discrete.linsolve import factorize
from ratescale.discrete.loading import gripped_bodies, loading
from ratescale.discrete.options import SolverOptions
from ratescale.discrete.simulate import simulate
from ratescale.errors import InputError
from ratescale.meso.geometry import generate, tessellate
from ratescale.meso.lattice import cubic_lattice

E0 = 530e9
A = 5e-6  # lattice spacing [m]


def bare_lattice(shape=(6, 3, 2)):
    """Cubic lattice whose nuclei sit half a spacing inside the x1 faces (none on them): the
    cells there are whole cubes cut by nothing, touching the face; x2 and x3 faces keep theirs."""
    n1, n2, n3 = shape
    g = np.stack(np.meshgrid(np.arange(n1), np.arange(n2), np.arange(n3), indexing="ij"), -1)
    nuclei = (g.reshape(-1, 3) + np.array([0.5, 0.0, 0.0])) * A
    size = np.array([n1, n2 - 1, n3 - 1]) * A
    return tessellate(nuclei, size)


def static_solution(meso, dofs, values):
    """u of the linear-elastic network (t = D e, D = (E0, αE0, αE0)) with u[dofs] = values and
    every other DOF in static equilibrium; a vanishing mass shift fixes the free rigid modes."""
    B = kinematics.strain_operator(meso)
    K = assemble.stiffness_matrix(B, assemble.stiffness_weights(
        meso, np.array([E0, 0.17 * E0, 0.17 * E0])))
    M = assemble.mass_matrix(meso)
    free = np.setdiff1d(np.arange(K.shape[0]), dofs)
    u = np.zeros(K.shape[0])
    u[dofs] = values
    shifted = (K + 1e-12 * K.diagonal().max() / M.diagonal().max() * M)[free][:, free]
    u[free] = factorize(sp.csc_matrix(shifted)).solve(-(K @ u)[free])
    return u, K @ u, B


def test_grips_hold_the_named_dofs():
    meso = cubic_lattice((4, 3, 2), A)
    lo, hi = gripped_bodies(meso)
    n = lo.size + hi.size
    body = np.concatenate([lo, hi])
    for grip, held in (("free", [0]), ("clamped", [0, 3, 4, 5]), ("fixed", [0, 1, 2, 3, 4, 5])):
        dofs, vel = loading(meso, 2.0, grip)
        assert dofs.size == len(held) * n and np.unique(dofs).size == dofs.size
        assert set(dofs) == {6 * b + c for b in body for c in held}
        np.testing.assert_array_equal(dofs[:n], 6 * body)  # u1 first, reactions read there
        assert np.all(vel[lo.size:n] == 2.0 * meso.size[0]) and np.all(vel[:lo.size] == 0)
        assert np.all(vel[n:] == 0)
    with pytest.raises(InputError, match="grip"):
        loading(meso, 1.0, "glued")


def test_cells_grip_holds_every_body_touching_the_face():
    meso = bare_lattice()
    assert all(meso.on_face[f].size == 0 for f in ("x1_min", "x1_max"))
    with pytest.raises(InputError, match="grip_bodies='cells'"):
        gripped_bodies(meso, "nuclei")
    lo, hi = gripped_bodies(meso, "cells")
    x1 = meso.nuclei[:, 0]
    np.testing.assert_array_equal(lo, np.flatnonzero(np.isclose(x1, 0.5 * A)))
    np.testing.assert_array_equal(hi, np.flatnonzero(np.isclose(x1, meso.size[0] - 0.5 * A)))


@pytest.mark.parametrize("grip", ["clamped", "fixed"])
def test_lattice_uniform_strain_with_nuclei_on_the_faces(grip):
    # ν = 0 lattice: u1 = ε x1 with u2 = u3 = 0 is the exact static state, with and without the
    # lateral DOFs held: every facet strain is that of the uniform field (ε on the x1 facets,
    # 0 elsewhere), and the reaction is E0 ε L b. The rotations have a zero-energy checkerboard
    # mode in a cubic lattice and the clamped specimen may translate in x2, x3, so the state is
    # compared through u1 and the strains. Tolerances: the rounding of a direct solve of a
    # system with condition ~1e8.
    meso = cubic_lattice((5, 3, 3), A)
    eps = 1e-4
    dofs, vel = loading(meso, 1.0, grip)
    u, f, B = static_solution(meso, dofs, vel * eps)
    U = u.reshape(-1, 6)
    scale = eps * meso.size[0]
    np.testing.assert_allclose(U[:, 0], eps * meso.nuclei[:, 0], atol=1e-10 * scale)
    uniform = np.zeros_like(u)
    uniform[0::6] = eps * meso.nuclei[:, 0]
    np.testing.assert_allclose(B @ u, B @ uniform, atol=1e-10 * eps)
    lo, hi = gripped_bodies(meso)
    n_lo, n_u1 = lo.size, lo.size + hi.size
    area = meso.size[1] * meso.size[2]
    assert f[dofs[n_lo:n_u1]].sum() / area == pytest.approx(E0 * eps, rel=1e-10)


def test_cut_cells_grip_gauge_and_fabric_stress():
    # Nuclei half a spacing inside the faces, the touching cells gripped: the springs between
    # the gripped nuclei span D - a, so u1 = ε D (x1 - a/2)/(D - a) and the reaction is
    # E0 ε D/(D - a) L b. Eq. (24) over the facets alone, Σ_f A l t n1 / V, is E0 ε, below the
    # reaction by (D - a)/D; with the gripped bodies' lever arms taken to their faces (the
    # boundary virial of the grip forces) it equals the reaction, as static equilibrium says.
    meso = bare_lattice()
    D = meso.size[0]
    eps = 1e-4
    dofs, vel = loading(meso, 1.0, "clamped", "cells")
    u, f, B = static_solution(meso, dofs, vel * eps)
    U = u.reshape(-1, 6)
    true = eps * D / (D - A)
    np.testing.assert_allclose(U[:, 0], true * (meso.nuclei[:, 0] - 0.5 * A), atol=1e-12 * eps * D)
    lo, hi = gripped_bodies(meso, "cells")
    area = meso.size[1] * meso.size[2]
    assert f[6 * hi].sum() / area == pytest.approx(E0 * true, rel=1e-10)
    traction = (B @ u).reshape(-1, 3) * np.array([E0, 0.17 * E0, 0.17 * E0])
    sigma = float(np.sum(kinematics.nominal_stress_weights(meso) * traction))
    assert sigma == pytest.approx(E0 * eps, rel=1e-10)
    held = float(np.sum(kinematics.nominal_stress_weights(meso, (lo, hi)) * traction))
    assert held == pytest.approx(E0 * true, rel=1e-10)


def test_gripped_nuclei_on_the_faces_leave_the_fabric_stress_weights_unchanged():
    # The boundary virial of a gripped body is (x_face − x_k)·f_k: zero, exactly, for the
    # default grips, whose nuclei lie on the faces.
    meso = generate((50e-6, 50e-6, 10e-6), 6e-6, np.random.default_rng(3))
    lo, hi = gripped_bodies(meso)
    np.testing.assert_array_equal(kinematics.nominal_stress_weights(meso, (lo, hi)),
                                  kinematics.nominal_stress_weights(meso))


def test_simulate_reads_the_reactions_of_the_gripped_cells():
    # The same state through simulate(): 1/s is quasi-static (the velocity mismatch of the
    # initial field ε̇ x1 rings at ~1e-5 of the displacement), so the x1 = D reaction stress over
    # the strain u/D and Eq. (24) (the gripped lever arms to the faces) over it are both
    # E0 D/(D - a), to 1e-4.
    meso = bare_lattice()
    D = meso.size[0]
    r = simulate(meso, ElasticLaw(meso.n_facets), 1.0,
                 SolverOptions(grip_bodies="cells", max_steps=20, integrator="implicit"))
    c = r.curves()
    k = len(c["strain"]) - 1
    assert c["reaction_stress_x1max_pa"][k] / c["strain"][k] == pytest.approx(E0 * D / (D - A),
                                                                              rel=1e-4)
    assert c["stress_pa"][k] / c["strain"][k] == pytest.approx(E0 * D / (D - A), rel=1e-4)
