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
