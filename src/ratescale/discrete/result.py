"""The outcome of one simulated specimen: curves, scalars, facet fields (no I/O here).

File round trips live in :mod:`ratescale.report.result_file`.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

CURVE_KEYS = ("time_s", "strain", "stress_pa", "reaction_stress_x1min_pa",
              "reaction_stress_x1max_pa", "kinetic_energy_j", "elastic_energy_j",
              "dissipated_energy_j", "external_work_j", "max_damage")
FIELD_KEYS = ("facet_centroid", "damage_at_peak", "damage_final")


@dataclass(frozen=True)
class Result:
    """One realization's simulation result.

    Attributes
    ----------
    curve_data : dict[str, (s,) float]
        Per accepted step (plus t = 0): ``time_s`` [s], ``strain`` ε_a = u/D [-], ``stress_pa``
        σ_a of Eq. (24) [Pa], ``reaction_stress_x1min_pa`` / ``reaction_stress_x1max_pa`` (force
        the prescribed DOFs need, inertia included, over L·b; positive in tension) [Pa], the
        energies [J] and the largest facet damage.
    field_data : dict[str, np.ndarray]
        ``facet_centroid`` (m, 3) [m], ``damage_at_peak`` (m,), ``damage_final`` (m,).
    info : dict
        JSON scalars: sizes, counts, solver statistics, stop reason, options.
    """

    curve_data: dict
    field_data: dict
    info: dict = field(default_factory=dict)

    # -- derived scalars -----------------------------------------------------------------
    @property
    def peak_index(self) -> int:
        return int(np.argmax(self.curve_data["stress_pa"]))

    @property
    def nominal_strength(self) -> float:
        """σ_N = max_t σ_a(t) over the whole run [Pa]."""
        return float(self.curve_data["stress_pa"][self.peak_index])

    @property
    def strain_at_peak(self) -> float:
        return float(self.curve_data["strain"][self.peak_index])

    def initial_modulus(self) -> float:
        """Slope of σ_a–ε_a over the rising part between 10 % and 40 % of σ_N [Pa].

        Least squares with an intercept, on the points before the peak; at high rates the
        first points carry the inertial start-up, which the lower cut-off skips. NaN when fewer
        than three points qualify or they share one strain.
        """
        s, e = self.curve_data["stress_pa"], self.curve_data["strain"]
        k = self.peak_index
        sn = self.nominal_strength
        sel = np.flatnonzero((s[: k + 1] >= 0.1 * sn) & (s[: k + 1] <= 0.4 * sn))
        if sel.size < 3:
            sel = np.flatnonzero(s[: k + 1] <= 0.4 * sn)
        if sel.size < 3 or np.ptp(e[sel]) == 0.0:  # a run stopped before it strained
            return float("nan")
        slope, _ = np.polyfit(e[sel], s[sel], 1)
        return float(slope)

    def summary(self) -> dict:
        """JSON-ready scalars (see the module docs of ``docs/solver.md`` for each key)."""
        c = self.curve_data
        k = self.peak_index
        out = dict(self.info)
        out.update(
            nominal_strength_pa=self.nominal_strength,
            strain_at_peak=self.strain_at_peak,
            time_at_peak_s=float(c["time_s"][k]),
            initial_modulus_pa=self.initial_modulus(),
            reaction_strength_x1min_pa=float(np.max(c["reaction_stress_x1min_pa"])),
            reaction_strength_x1max_pa=float(np.max(c["reaction_stress_x1max_pa"])),
            final_strain=float(c["strain"][-1]),
            damaged_fraction_at_peak=float(np.mean(self.field_data["damage_at_peak"] > 0.0)),
            damaged_fraction_final=float(np.mean(self.field_data["damage_final"] > 0.0)),
            cracked_fraction_final=float(np.mean(self.field_data["damage_final"] > 0.99)),
        )
        return out

    def curves(self) -> dict:
        """Curves (equal lengths): see :data:`CURVE_KEYS`."""
        return {k: np.asarray(v) for k, v in self.curve_data.items()}

    def fields(self) -> dict:
        """Facet fields: ``facet_centroid`` (m, 3), ``damage_at_peak`` (m,), ``damage_final``."""
        return {k: np.asarray(v) for k, v in self.field_data.items()}
