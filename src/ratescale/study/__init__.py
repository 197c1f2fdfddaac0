"""The paper's study: its claims measured on a campaign store, with verdicts, and the
document, figures and reference data that report them (``ratescale validation``).

What the paper claims:

* :mod:`~ratescale.study.claims` -- the ten statements, the rule of each verdict and its
  thresholds, :class:`~ratescale.study.claims.Claim`.

How each claim is tested (pure numerics):

* :mod:`~ratescale.study.statistics` -- the realizations by cell, the stratified bootstrap,
  log–log slopes and their intervals, rank correlations, the grid's completeness;
* :mod:`~ratescale.study.measures` -- the post-peak softening of a curve, the main-crack
  positions;
* :mod:`~ratescale.study.verdicts` -- :func:`~ratescale.study.verdicts.measure_claims` and the
  claims on the simulations (1–4, 9, 10);
* :mod:`~ratescale.study.model_verdicts` -- the claims on the calibrated model (5–8);
* :mod:`~ratescale.study.heldout` -- the model judged out of sample: fitted on some sizes of
  the grid and compared at the others, and calibrated on the grid and compared beyond it.

How it is reported:

* :mod:`~ratescale.study.markdown` -- numbers and tables as the Markdown writes them;
* :mod:`~ratescale.study.figures` -- the study's figures beyond the report's;
* :mod:`~ratescale.study.provenance` -- which commits computed the records, and whether they
  ran one simulation;
* :mod:`~ratescale.study.data_files` -- ``cells.csv``, ``mean_curves.csv``, ``claims.json``,
  ``manifest.json``;
* :mod:`~ratescale.study.document` -- ``docs/validation.md``;
* :mod:`~ratescale.study.validation` -- :func:`~ratescale.study.validation.write_validation`,
  the whole run: calibrate, draw, measure, write.

The study sits above :mod:`ratescale.report` (it draws the report's figures) and below the
command line.
"""
