"""The public API, flat: ``import ratescale as rs``.

One specimen, a fit, a prediction, a held-out check, a campaign::

    rs.simulate(size=100e-6, rate=1e4, seed=7)          # -> Result (σ_N, curves, fields)
    rs.fit("lab.csv")                                   # -> ChainsFit (a store works too)
    rs.predict(model, size=1e-3, rate=1e4)              # -> dict: mean, std, quantiles, ...
    rs.holdout("lab.csv", train_sizes=[50e-6, 100e-6])  # -> HeldOutCheck
    rs.Campaign("campaigns/demo.toml").run(workers=2)   # -> RunReport

SI units throughout (m, 1/s, Pa). Every name here is a thin entry to the module that does the
work; the modules stay importable for what this page does not cover.
"""

from __future__ import annotations

import pathlib

__all__ = ["Campaign", "example_model", "fit", "holdout", "load_model", "predict",
           "read_strengths", "save_model", "simulate", "specimen"]


def specimen(size, *, seed=0, thickness: float = 10e-6, l_min: float = 6e-6, material=None,
             field=None, uniform_field: bool = False):
    """The geometry, facet law and provenance of one random specimen, as a campaign builds it.

    ``size`` is D (a D × D × ``thickness`` slab) or (D, L, b) in m; ``seed`` an int or a
    ``numpy.random.SeedSequence`` that drives the nuclei and then the random field.

    >>> import ratescale as rs
    >>> meso, law, info = rs.specimen(size=30e-6, seed=1)
    >>> meso.n_bodies > 20, law.n_facets == meso.n_facets
    (True, True)
    """
    from ratescale.discrete.realization import build_realization

    return build_realization(size=size, seed=seed, thickness=thickness, l_min=l_min,
                             material=material, field=field, uniform_field=uniform_field)


def simulate(size, rate: float, *, seed=0, thickness: float = 10e-6, l_min: float = 6e-6,
             material=None, field=None, options=None, uniform_field: bool = False,
             progress=None):
    """Pull one random specimen at the constant strain rate ``rate`` (1/s): its
    :class:`~ratescale.discrete.result.Result` (``nominal_strength``, ``summary()``,
    ``curves()``, ``fields()``). ``options``: :class:`ratescale.discrete.options.SolverOptions`.

    >>> import ratescale as rs
    >>> result = rs.simulate(size=30e-6, rate=1e5, seed=1)
    >>> 50e6 < result.nominal_strength < 300e6
    True
    >>> result.summary()["integrator"]
    'explicit'
    """
    from ratescale.discrete.realization import simulate_realization

    return simulate_realization(size=size, strain_rate=rate, seed=seed, thickness=thickness,
                                l_min=l_min, material=material, field=field, options=options,
                                progress=progress, uniform_field=uniform_field)


def read_strengths(data):
    r"""(StrengthTable, "store" or "table") of a campaign store's directory or a CSV table of
    measured strengths (``docs/calibration.md``); InputError where ``data`` is neither.

    >>> import pathlib, tempfile, ratescale as rs
    >>> csv = pathlib.Path(tempfile.mkdtemp()) / "lab.csv"
    >>> _ = csv.write_text("size_mm,rate_per_s,strength_MPa\n2,1e-3,312.5\n2,1e4,401.2\n")
    >>> table, kind = rs.read_strengths(csv)
    >>> len(table), kind
    (2, 'table')
    """
    from ratescale.errors import InputError

    path = pathlib.Path(data)
    if path.is_dir():
        from ratescale.campaign.store import open_store
        from ratescale.stats.strength_table import table_from_store

        return table_from_store(open_store(path)), "store"
    if path.is_file():
        from ratescale.stats.strength_csv import read_strength_csv

        return read_strength_csv(path), "table"
    raise InputError(f"{str(data)!r} does not exist: give a campaign store (directory) or a "
                     "CSV table of measured strengths (file)")


def _table(data):
    """A StrengthTable from a table, an open campaign Store or a path (:func:`read_strengths`)."""
    from ratescale.stats.strength_table import StrengthTable, table_from_store

    if isinstance(data, StrengthTable):
        return data
    if hasattr(data, "table") and hasattr(data, "manifest"):  # an open campaign Store
        return table_from_store(data)
    return read_strengths(data)[0]


def fit(data, *, structure: str = "chains", options=None, seed: int = 0, progress=None):
    """Calibrate the rate-dependent weakest-link model on ``data``: a campaign store (its
    directory or an open ``Store``), a CSV table of measured strengths
    (``docs/calibration.md``) or a :class:`~ratescale.stats.strength_table.StrengthTable`.

    ``structure="chains"`` (the default, chosen by the held-out comparison,
    ``docs/decisions/calibration.md``) is the joint calibration of every rate at once
    (:func:`ratescale.stats.joint_fit.calibrate_joint`): a
    :class:`~ratescale.stats.joint_fit.ChainsFit`, whose ``model()`` is the calibrated
    :class:`~ratescale.stats.chains_model.ChainsModel` and ``model_dict()`` its model file
    with the prediction intervals' record (parameter covariance and the model-form error
    measured out of sample). ``structure="paper"`` is the paper's model fitted rate by rate
    (:func:`ratescale.stats.calibrate.fit_table`): a
    :class:`~ratescale.stats.fit_result.FitResult` (``model("auto" | "mean" | "ml")``, its
    RVE parameters); ``options`` (:class:`ratescale.stats.fit_options.FitOptions`), ``seed``
    (the bootstrap) and ``progress`` belong to it. Both have ``report_markdown()``.

    >>> import numpy as np, ratescale as rs
    >>> from ratescale.stats.strength_table import StrengthTable
    >>> truth = rs.example_model()
    >>> u = np.random.default_rng(1).uniform(0.02, 0.98, 60)
    >>> sizes = np.repeat([50e-6, 100e-6, 200e-6], 20)
    >>> strengths = [truth.strength(size=d, rate=1.0).ppf(p) for d, p in zip(sizes, u)]
    >>> table = StrengthTable.from_arrays(sizes, np.ones(60), strengths)
    >>> model = rs.fit(table).model()                      # the joint "chains" calibration
    >>> ratio = float(model.mean_std(100e-6, 1.0)[0] / truth.mean_std(100e-6, 1.0)[0])
    >>> 0.9 < ratio < 1.1   # 60 specimens: the mean within a few % of the truth
    True
    >>> from ratescale.stats.fit_options import FitOptions
    >>> paper = rs.fit(table, structure="paper", options=FitOptions(maximum_likelihood=False))
    >>> paper_ratio = float(paper.model().mean_std(100e-6, 1.0)[0]
    ...                     / truth.mean_std(100e-6, 1.0)[0])
    >>> 0.9 < paper_ratio < 1.1, paper.model().static_rve.l0 > 0   # its RVE parameters
    (True, True)
    """
    import numpy as np

    from ratescale.errors import InputError
    from ratescale.stats.holdout import CALIBRATIONS

    if structure not in CALIBRATIONS:
        raise InputError(f"structure={structure!r}: allowed {', '.join(CALIBRATIONS)}")
    if structure == "paper":
        from ratescale.stats.calibrate import fit_table

        return fit_table(_table(data), options, rng=np.random.default_rng(seed),
                         progress=progress)
    if options is not None:
        raise InputError(f"options are those of the paper's fit; give structure='paper' to "
                         f"use them (the {structure} calibration has its own)")
    from ratescale.stats.joint_fit import calibrate_joint

    return calibrate_joint(_table(data), structure)


def predict(model, size: float, rate: float, *, pf=(1e-6, 1e-3)) -> dict:
    """Strength statistics at one size ``size`` (m) and rate ``rate`` (1/s): the dict that
    ``ratescale predict --json`` prints (``mean_pa``, ``std_pa``, ``cov``, ``quantiles``
    {P_f: stress}, the RVE parameters, ``intervals`` where the model file carries the fit's
    uncertainty, ``extrapolation`` where the point lies outside the calibrated sizes or rates).

    ``model``: a model file's path, the result of :func:`fit` (a ``ChainsFit`` or a
    ``FitResult``: its model file, without writing it) or a model object (then without
    intervals).

    >>> import ratescale as rs
    >>> p = rs.predict(rs.example_model(), size=1e-3, rate=1e4, pf=[1e-6])
    >>> bool(p["quantiles"]["1e-06"] < p["mean_pa"]), bool(p["cov"] < 0.2)
    (True, True)
    """
    from ratescale.stats.model_file import calibrated_range, load_document, model_from_dict
    from ratescale.stats.prediction import point_prediction
    from ratescale.stats.uncertainty import draws_of

    pfs = [float(p) for p in pf]
    if hasattr(model, "model_dict"):      # a fit's result: its model file, without writing it
        doc, source = model.model_dict(), "fit"
    elif isinstance(model, (str, pathlib.Path)):
        doc, source = load_document(model), f"model file {str(model)!r}"
    else:
        return point_prediction(model, float(size), float(rate), pfs)
    return point_prediction(model_from_dict(doc, source=source), float(size), float(rate), pfs,
                            draws_of(doc, source), calibrated_range(doc, source))


def holdout(data, train_sizes, test_sizes=None, *, options=None, parameters: str = "auto",
            seed: int = 0, progress=None, calibration: str = "chains"):
    """Fit on ``train_sizes`` (m), compare with the strengths at ``test_sizes`` (default:
    every other size of ``data``): the :class:`~ratescale.stats.holdout.HeldOutCheck` that
    ``ratescale holdout`` prints (``summary()``, ``cells``). ``data`` as for :func:`fit`.
    ``calibration``: "chains" (the default of :func:`fit`; its intervals are those of its
    model file plus the held-out cell's sampling error) or "paper" (``options``,
    ``parameters``, ``seed`` are that fit's).

    >>> import numpy as np, ratescale as rs
    >>> from ratescale.stats.strength_table import StrengthTable
    >>> from ratescale.stats.fit_options import FitOptions
    >>> truth, rng = rs.example_model(), np.random.default_rng(2)
    >>> sizes = np.repeat([50e-6, 100e-6, 200e-6, 400e-6], 30)
    >>> s = [truth.strength(size=d, rate=1.0).ppf(p) for d, p in zip(sizes, rng.uniform(size=120))]
    >>> check = rs.holdout(StrengthTable.from_arrays(sizes, np.ones(120), s),
    ...                    train_sizes=[50e-6, 100e-6, 200e-6])
    >>> check.parameters, [round(c.size_m * 1e6) for c in check.cells]
    ('joint-chains', [400])
    >>> paper = rs.holdout(StrengthTable.from_arrays(sizes, np.ones(120), s),
    ...                    train_sizes=[50e-6, 100e-6, 200e-6], calibration="paper",
    ...                    options=FitOptions(maximum_likelihood=False))
    >>> [round(c.size_m * 1e6) for c in paper.cells]
    [400]
    """
    import numpy as np

    from ratescale.stats.joint_fit import held_out_calibrated

    return held_out_calibrated(_table(data), train_sizes, test_sizes, calibration, options,
                               parameters, rng=np.random.default_rng(seed),
                               progress=progress)


class Campaign:
    r"""A campaign file (``docs/campaign.md``) and its store: run it, resume it, read it.

    >>> import pathlib, tempfile, ratescale as rs
    >>> folder = pathlib.Path(tempfile.mkdtemp())
    >>> _ = (folder / "tiny.toml").write_text(
    ...     '[campaign]\nname = "tiny"\nroot_seed = 1\nrealizations = 2\n'
    ...     'sizes = ["30um"]\nrates = [1e5]\nthickness = "10um"\nl_min = "6um"\n')
    >>> c = rs.Campaign(folder / "tiny.toml")
    >>> c.run(workers=0, progress=False).succeeded
    2
    >>> c.summary()["count"].tolist()
    [2]
    """

    def __init__(self, spec, store=None):
        from ratescale.campaign.spec import CampaignSpec, load_spec

        self.spec = spec if isinstance(spec, CampaignSpec) else load_spec(spec)
        if store is not None:
            self.spec = self.spec.with_store(pathlib.Path(store))

    def run(self, workers: int | None = None, **options):
        """Run (or resume) every task not yet in the store; ``options`` as
        :func:`ratescale.campaign.runner.run_campaign` (``scheduler``, ``slurm``,
        ``retry_failed``, ``new_store``, ``progress``). Returns its ``RunReport``."""
        from ratescale.campaign.runner import run_campaign

        return run_campaign(self.spec, workers=workers, **options)

    @property
    def store(self):
        """The campaign's :class:`~ratescale.campaign.store.Store` (it must exist)."""
        from ratescale.campaign.store import open_store

        return open_store(self.spec.store)

    def table(self):
        """One row per task: ``Store.table()``."""
        return self.store.table()

    def summary(self):
        """Per (size, rate): count, mean, std, CoV and their intervals."""
        from ratescale.campaign.summary import summarize

        return summarize(self.table())


def load_model(path):
    """The calibrated model of a ``ratescale-model/1`` file (``docs/model-format.md``).

    >>> import ratescale as rs
    >>> from ratescale.stats import example_model_path
    >>> rs.load_model(example_model_path()).tail
    'power'
    """
    from ratescale.stats.model_file import load_model as load

    return load(path)


def save_model(model, path, **extra):
    """Write ``model`` as a ``ratescale-model/1`` file (checked path, atomic write)."""
    from ratescale.stats.model_file import save_model as save

    return save(model, path, **extra)


def example_model():
    """The bundled, illustrative AlN model (not a calibration: ``docs/model.md``)."""
    from ratescale.stats.model_file import example_model as example

    return example()
