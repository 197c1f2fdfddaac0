"""CLI: ``ratescale holdout`` — does a calibration extrapolate to sizes it was not fitted on?

::

    ratescale holdout DATA --train 50um,100um,200um,400um [--test 800um]
                      [--calibration chains|paper] [--json] [--out FILE.json]
                      [--parameters auto|mean|ml] [--bootstrap 20] [--seed 0]   (paper)

DATA is a campaign store or a CSV table of measured strengths, as for ``ratescale fit``. The
model is calibrated on the training sizes as ``fit`` does; each held-out (rate, size) cell gets
its measured and predicted mean, std and 5 % / 1 % quantiles, the mean error in % and in
standard errors, the std ratio, and whether the 95 % intervals contain the held-out mean and
std (:mod:`ratescale.stats.holdout`). The default calibration, ``chains``, is the one ``fit``
makes by default (:func:`ratescale.stats.joint_fit.calibrate_joint`); ``--calibration paper``
judges the paper's model by the same table, and ``--parameters``, ``--bootstrap`` and
``--seed`` belong to that fit.
"""

from __future__ import annotations

from typing import Optional

import typer


def _table(check) -> str:
    mpa = 1e-6

    def band(iv) -> str:
        return "[      –      ]" if iv is None else f"[{iv[0] * mpa:6.2f}, {iv[1] * mpa:6.2f}]"

    def mark(v) -> str:
        return "–" if v is None else ("yes" if v else "NO")

    head = (f"{'rate /s':>9} {'D um':>6} {'n':>4}  {'held-out mean':>15} {'predicted':>8} "
            f"{'95 % interval':>16} {'error':>7} {'in SE':>6}  {'in?':>3}  {'std':>5} "
            f"{'pred.':>5} {'ratio':>5} {'95 % interval':>16} {'in?':>3}  "
            f"{'q5%':>6} {'pred.':>6}  {'q1%':>6} {'pred.':>6}")
    lines = [head]
    for c in check.cells:
        lines.append(
            f"{c.rate_per_s:9.4g} {c.size_m * 1e6:6.4g} {c.count:4d}  "
            f"{c.mean_pa * mpa:8.2f} ± {c.mean_se_pa * mpa:4.2f} {c.predicted_mean_pa * mpa:8.2f} "
            f"{band(c.mean_interval_pa):>16} {100 * c.mean_error:+6.2f}% {c.mean_error_se:+6.1f}"
            f"  {mark(c.mean_covered):>3}  {c.std_pa * mpa:5.2f} {c.predicted_std_pa * mpa:5.2f} "
            f"{c.std_ratio:5.2f} {band(c.std_interval_pa):>16} {mark(c.std_covered):>3}  "
            f"{c.quantiles_pa[0.05] * mpa:6.2f} {c.predicted_quantiles_pa[0.05] * mpa:6.2f}  "
            f"{c.quantiles_pa[0.01] * mpa:6.2f} {c.predicted_quantiles_pa[0.01] * mpa:6.2f}")
    s = check.summary()
    at = s["worst_mean_error_at"]
    width = ("no intervals (the fit has no uncertainty record)" if s["mean_half_width"] is None
             else f"mean half-width of the mean's interval {100 * s['mean_half_width']:.1f} %")
    lines.append(
        f"worst mean error {100 * s['worst_mean_error']:+.2f} % (at {at['rate_per_s']:g}/s, "
        f"{at['size_m'] * 1e6:g} um; worst {s['worst_mean_error_se']:.1f} SE); std ratio "
        f"{s['std_ratio_min']:.2f} … {s['std_ratio_max']:.2f}; intervals containing the "
        f"held-out value {s['intervals_containing']} of {s['intervals_judged']}; {width}")
    return "\n".join(lines)


def holdout_cmd(
    data: str = typer.Argument(..., help="Campaign store directory, or a CSV table of measured "
                                         "strengths (the format of `ratescale fit`)."),
    train: str = typer.Option(..., "--train", help="Training sizes, e.g. 50um,100um,200um."),
    test: Optional[str] = typer.Option(None, "--test",
                                       help="Test sizes (default: every other size)."),
    parameters: Optional[str] = typer.Option(
        None, "--parameters", show_default=False,
        help="--calibration paper: model parameters mean, ml or auto (default), as for `fit`."),
    bootstrap: Optional[int] = typer.Option(
        None, "--bootstrap", min=0, show_default=False,
        help="--calibration paper: bootstrap resamples of the intervals (default 20)."),
    seed: Optional[int] = typer.Option(None, "--seed", show_default=False,
                                       help="--calibration paper: seed of the bootstrap "
                                            "(default 0)."),
    as_json: bool = typer.Option(False, "--json", help="Print one JSON object instead."),
    out: Optional[str] = typer.Option(None, "--out", help="Also write the JSON to this file."),
    calibration: str = typer.Option("chains", "--calibration",
                                    help="Model judged: chains (default, as `fit`: the joint "
                                         "bundle-of-chains calibration, its intervals those "
                                         "its model file gives plus the held-out cell's "
                                         "sampling error) or paper (the paper's model, as "
                                         "`fit --structure paper`)."),
) -> None:
    """Fit on some sizes, predict the others: mean error, std ratio, quantiles and whether
    the 95 % intervals contain the held-out values, per rate."""
    import json
    import warnings

    import numpy as np

    from ratescale.cli.fit import read_data
    from ratescale.errors import InputError
    from ratescale.paths import check_output_file, write_text_atomic
    from ratescale.stats.fit_options import FitOptions
    from ratescale.stats.holdout import CALIBRATIONS
    from ratescale.stats.joint_fit import held_out_calibrated
    from ratescale.units import parse_size_list

    if parameters is not None and parameters not in ("auto", "mean", "ml"):
        raise InputError(f"--parameters {parameters!r}: allowed auto, mean, ml")
    if calibration not in CALIBRATIONS:
        raise InputError(f"--calibration {calibration!r}: allowed {', '.join(CALIBRATIONS)}")
    if calibration != "paper":
        for name, value in (("--parameters", parameters), ("--bootstrap", bootstrap),
                            ("--seed", seed)):
            if value is not None:
                shown = f" {value}" if name == "--parameters" else ""
                raise InputError(f"{name}{shown} is for --calibration paper; --calibration "
                                 f"{calibration} has its own parameters and intervals")
    parameters = "auto" if parameters is None else parameters
    bootstrap = 20 if bootstrap is None else bootstrap
    seed = 0 if seed is None else seed
    out_path = check_output_file(out, "--out") if out is not None else None
    train_sizes = parse_size_list(train)
    test_sizes = parse_size_list(test) if test is not None else None
    table, _ = read_data(data)
    # The fit's trial parameters overflow harmlessly on the way to the optimum (rejected
    # points); a user reads the comparison, not those.
    with np.errstate(all="ignore"), warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)
        check = held_out_calibrated(table, train_sizes, test_sizes, calibration,
                                    FitOptions(bootstrap=bootstrap, skip_incomplete=True),
                                    parameters=parameters, rng=np.random.default_rng(seed))
    doc = check.to_dict()
    if out_path is not None:
        write_text_atomic(out_path, json.dumps(doc, indent=2) + "\n")
    if as_json:
        typer.echo(json.dumps(doc))
        return
    typer.echo(f"trained on {', '.join(f'{s * 1e6:g}' for s in check.train_sizes_m)} um "
               f"({check.parameters} parameters), held out "
               f"{', '.join(f'{s * 1e6:g}' for s in check.test_sizes_m)} um; MPa")
    typer.echo(_table(check))
    if out_path is not None:
        typer.echo(f"written to {out_path}")


def register(app: typer.Typer) -> None:
    """Add this module's command to the application."""
    app.command("holdout")(holdout_cmd)
