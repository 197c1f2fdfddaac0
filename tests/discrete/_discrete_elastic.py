"""A throw-away linear-elastic facet law with the FacetLaw interface (tests only)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class ElasticState:
    omega: np.ndarray


class ElasticLaw:
    """t = D e with D = (E0, αE0, αE0); never damages."""

    def __init__(self, n_facets: int, E0: float = 530e9, alpha: float = 0.17):
        self.n_facets = n_facets
        self.stiffness = np.array([E0, alpha * E0, alpha * E0])

    def initial_state(self) -> ElasticState:
        return ElasticState(np.zeros(self.n_facets))

    def evaluate(self, strain, state):
        return strain * self.stiffness, state


def free_vibration(meso, dt, t_end, options=None, scheme="implicit"):
    """Free vibration of ``meso`` (no prescribed DOFs) from a smooth initial velocity, with the
    implicit Newmark step or the explicit central difference; returns (network, states)."""
    from ratescale.discrete.explicit import CentralDifference
    from ratescale.discrete.network import Network
    from ratescale.discrete.newmark import Newmark
    from ratescale.discrete.options import SolverOptions

    options = SolverOptions() if options is None else options
    law = ElasticLaw(meso.n_facets)
    network = Network(meso, law, np.array([], dtype=np.int64), np.array([]))
    v0 = np.zeros(6 * meso.n_bodies)
    x = meso.nuclei / meso.size
    # Smooth initial velocity exciting stretching, shear and rotation of the bodies.
    v0[0::6] = np.sin(np.pi * x[:, 0]) * np.cos(np.pi * x[:, 1])
    v0[1::6] = 0.5 * np.sin(np.pi * x[:, 1]) * x[:, 0]
    v0[5::6] = 1e4 * np.cos(np.pi * x[:, 0])
    stepper = Newmark(network, options) if scheme == "implicit" else CentralDifference(network)
    state = network.initial_state(v0)
    states = [state]
    for _ in range(int(round(t_end / dt))):
        out = stepper.step(state, dt)
        assert out.state is not None
        state = out.state
        states.append(state)
    return network, states
