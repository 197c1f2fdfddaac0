"""ratescale: rate-dependent size effect on the tensile strength of quasibrittle structures.

Two halves (see ``docs/``):

* ``ratescale.meso`` and ``ratescale.discrete`` -- a stochastic discrete (Voronoi rigid-body)
  dynamic fracture simulator that produces nominal strengths over a grid of sizes and rates;
* ``ratescale.stats`` -- the rate-dependent finite weakest-link model, calibrated on those
  simulations, that predicts the full strength distribution for any size and rate.

SI units everywhere inside (m, Pa, s, kg).
"""

__version__ = "0.1.0"
