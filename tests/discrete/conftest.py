"""Solver tests run once under each sparse back-end this machine has.

``backend="auto"`` (the default of :class:`SolverOptions`) resolves through
:func:`ratescale.discrete.linsolve.default_backend`: PARDISO where MKL loads, else CHOLMOD, else
SuperLU. A user's machine may lack MKL (it is x86-64 only) or SuiteSparse, so the tests that
integrate in time (modules marked with ``pytestmark = pytest.mark.usefixtures("sparse_backend")``)
are repeated with ``default_backend`` pointing at each available back-end in turn; their ids end
in ``[pardiso]``, ``[cholmod]`` or ``[splu]`` (slow tests: the default back-end only). With
PARDISO the K_eff factor is single precision (``factor_precision="auto"``), as in a default run,
so every tolerance there must hold for a factor that solves the step equations to the iteration
tolerance, not to rounding.
"""

from __future__ import annotations

import pytest

from ratescale.discrete import linsolve, pardiso


def available_backends() -> list[str]:
    """The concrete back-ends that load here, in the order ``auto`` prefers them."""
    found = []
    if pardiso.available():
        found.append("pardiso")
    if linsolve.cholmod_available():
        found.append("cholmod")
    found.append("splu")  # scipy: always there
    return found


def pytest_generate_tests(metafunc):
    # Slow statistical runs (make validate) take the default back-end only: they test the
    # physics, and the fast tests already cover every back-end.
    if "sparse_backend" in metafunc.fixturenames:
        backends = available_backends()
        if metafunc.definition.get_closest_marker("slow"):
            backends = backends[:1]
        metafunc.parametrize("sparse_backend", backends, indirect=True, scope="module")


@pytest.fixture(scope="module")
def sparse_backend(request):
    """The back-end that ``backend="auto"`` resolves to for this module's tests (module scope,
    so module fixtures that hold an integrator are rebuilt per back-end)."""
    with pytest.MonkeyPatch.context() as patch:
        patch.setattr(linsolve, "default_backend", lambda: request.param)
        yield request.param
