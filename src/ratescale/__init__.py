"""ratescale: rate-dependent size effect on the tensile strength of quasibrittle structures.

Two halves (see ``docs/``):

* ``ratescale.meso`` and ``ratescale.discrete`` -- a stochastic discrete (Voronoi rigid-body)
  dynamic fracture simulator that produces nominal strengths over a grid of sizes and rates;
* ``ratescale.stats`` -- the rate-dependent finite weakest-link model, calibrated on those
  simulations, that predicts the full strength distribution for any size and rate.

The public API is flat (:mod:`ratescale.api`)::

    import ratescale as rs
    result = rs.simulate(size=100e-6, rate=1e4, seed=7)
    fitted = rs.fit("lab.csv")
    rs.predict(fitted, size=1e-3, rate=1e4)
    rs.holdout("lab.csv", train_sizes=[50e-6, 100e-6, 200e-6])
    rs.Campaign("campaigns/demo.toml").run(workers=2)

Its names load on first use, so that ``import ratescale`` (and the CLI's ``--help``) stays
light. SI units everywhere inside (m, Pa, s, kg).
"""

from ratescale._version import __version__

__all__ = ["Campaign", "__version__", "example_model", "fit", "holdout", "load_model",
           "predict", "read_strengths", "save_model", "simulate", "specimen"]


def __getattr__(name: str):
    if name in __all__:
        from ratescale import api

        return getattr(api, name)
    raise AttributeError(f"module 'ratescale' has no attribute {name!r}")


def __dir__():
    return sorted(set(globals()) | set(__all__))
