"""What a run records at every accepted step: stresses, strain and the energy balance.

* σ_a, the fabric stress of Eq. (24), Σ_f w_f·t_f (the gripped bodies' lever arms to the faces,
  ``kinematics.nominal_stress_weights``);
* the reaction stresses of both loaded faces, (M a + f_int) on the prescribed u1 over L·b;
* ε_a = mean u1 of the x1 = D grip over D;
* the energy balance W_ext + T_0 = T + Σ_f W_f, where W_f = ∫ t·de A l is the work done on
  facet f and W_ext = ∫ r·du_p the work of the grips, both by the trapezoidal rule (the rule
  under which Newmark's average acceleration balances exactly); dissipation = Σ W_f − elastic
  energy ½ Σ A l t·e.
"""

from __future__ import annotations

import numpy as np

from ratescale.discrete.kinematics import nominal_stress_weights
from ratescale.discrete.loading import Grips
from ratescale.discrete.network import Network, State
from ratescale.discrete.result import CURVE_KEYS
from ratescale.discrete.sums import accept_facets

class Observations:
    """The curves of one run and its energy bookkeeping, from the initial ``state`` on.

    Attributes
    ----------
    w_sigma : (m, 3) float
        Weights of σ_a (Eq. 24).
    sigma, strain : float
        σ_a [Pa] and ε_a of the last recorded state.
    energy_error, energy_error_max : float
        |W_ext + T_0 − T − Σ W_f| / (W_ext + T_0) at the last step and its maximum.
    """

    def __init__(self, network: Network, grips: Grips, state: State):
        meso = network.meso
        self.network = network
        self.grips = grips
        D, L, b = (float(x) for x in meso.size)
        self._D, self._area = D, L * b
        self.w_sigma = nominal_stress_weights(meso, (grips.lo, grips.hi))
        self.kinetic0 = network.kinetic_energy(state)
        self.facet_work = np.zeros(meso.n_facets)
        self.external_work = 0.0
        self._reaction = network.reaction(state)
        self.energy_error = 0.0
        self.energy_error_max = 0.0
        self._rows = []
        self._record(state, state)

    def _record(self, state: State, previous: State) -> tuple[float, float]:
        """Add the row of ``state``; facet_work += the step's trapezoidal work from
        ``previous``. Returns the kinetic energy and the total facet work [J]."""
        sigma, elastic, total_work, max_damage = accept_facets(
            self.network.facet_weight, self.w_sigma, previous.traction, state.traction,
            previous.strain, state.strain, state.law_state.omega, self.facet_work)
        r_lo, r_hi = self.grips.reaction_stresses(self._reaction, self._area)
        strain = float(np.mean(state.u[self.grips.pulled])) / self._D
        kinetic = self.network.kinetic_energy(state)
        self._rows.append((state.t, strain, sigma, r_lo, r_hi, kinetic, elastic,
                           total_work - elastic, self.external_work, max_damage))
        self.sigma, self.strain = sigma, strain
        return kinetic, total_work

    def accepted(self, previous: State, state: State) -> None:
        """Record the step from ``previous`` to ``state``: the grips' work, the row, and the
        energy balance."""
        dofs = self.grips.dofs
        reaction = self.network.reaction(state)
        self.external_work += float(0.5 * (self._reaction + reaction)
                                    @ (state.u[dofs] - previous.u[dofs]))
        self._reaction = reaction
        kinetic, total_work = self._record(state, previous)
        scale = max(self.external_work + self.kinetic0, 1e-300)
        self.energy_error = abs(self.external_work + self.kinetic0 - kinetic - total_work) / scale
        self.energy_error_max = max(self.energy_error_max, self.energy_error)

    def curves(self) -> dict[str, np.ndarray]:
        """The curves, one value per recorded state (``result.CURVE_KEYS``)."""
        arr = np.array(self._rows)
        return {k: arr[:, i].copy() for i, k in enumerate(CURVE_KEYS)}

    def energies(self) -> dict[str, float]:
        """The energy scalars of the run's summary."""
        last = self._rows[-1]
        final_scale = max(self.external_work + self.kinetic0, 1e-300)
        error = (abs(self.external_work + self.kinetic0 - last[5] - float(np.sum(self.facet_work)))
                 / final_scale)
        return dict(energy_error=error, energy_error_max=self.energy_error_max,
                    initial_kinetic_energy_j=self.kinetic0, external_work_j=self.external_work,
                    dissipated_energy_j=last[7])
