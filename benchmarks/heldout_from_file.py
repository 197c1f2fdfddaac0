"""Held-out coverage of the intervals a model file gives: the default (chains) calibration.

For each case the model is calibrated on the training sizes of ``validation/paper/store`` with
``rs.fit`` (what ``ratescale fit`` does), written as a model file, read back, and
``rs.predict(file, size, rate)`` (what ``ratescale predict --json`` prints) is compared with
the held-out cells of the store:

* case A: train 50-400 um, test 800 um;
* case B: train 50-200 um, test 400 and 800 um;
* blind: train on the whole grid (50-800 um), test the 1.6 mm specimens of
  ``validation/beyond/store`` (simulated after the chains structure was chosen).

Per cell: mean error %, std ratio, and whether the 95 % intervals contain the held-out mean,
std and 5 % / 1 % quantiles, (1) as ``predict`` prints them (the distribution's own mean and
std: parameter and model-form error) and (2) with the held-out cell's sampling error added in
log space (s²/(n m²) for the mean, 1/(2(n-1)) for the std; what ``ratescale holdout``
judges). Mean half-width of the mean's interval beside each. Writes
``benchmarks/results/heldout_from_file_<date>.json``.

Run: ``.venv/bin/python benchmarks/heldout_from_file.py``. One thread.
"""

from __future__ import annotations

import os

for _v in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_v, "1")

import datetime  # noqa: E402
import math  # noqa: E402
import pathlib  # noqa: E402
import sys  # noqa: E402
import tempfile  # noqa: E402
import warnings  # noqa: E402

import numpy as np  # noqa: E402
from scipy import stats  # noqa: E402

sys.path.insert(0, str(pathlib.Path(__file__).resolve().parent))
from _common import save  # noqa: E402

import ratescale as rs  # noqa: E402
from ratescale.stats.holdout import _cell_statistics, split_by_size  # noqa: E402
from ratescale.study.heldout import concatenate as _concatenate  # noqa: E402

ROOT = pathlib.Path(__file__).resolve().parents[1]
UM = 1e-6
CASES = {"A": ([50, 100, 200, 400], [800]), "B": ([50, 100, 200], [400, 800]),
         "blind": ([50, 100, 200, 400, 800], [1600])}


def _inside(v, band):
    return bool(band[0] <= v <= band[1])


def _widen(band, centre, var):
    """The interval with a variance ``var`` of the log added (same z)."""
    z = stats.norm.ppf(0.975)
    h = math.log(band[1] / centre)
    h2 = math.sqrt(h * h + z * z * var)
    return (centre * math.exp(-h2), centre * math.exp(h2))


def run_case(table, train_um, test_um, folder):
    train, test, _, _ = split_by_size(table, [d * UM for d in train_um],
                                      [d * UM for d in test_um])
    path = pathlib.Path(folder) / "model.json"
    result = rs.fit(train)
    doc = result.model_dict()
    rs.save_model(result.model(), path, fit=doc["fit"], uncertainty=doc["uncertainty"])
    cells = []
    rates, sizes = np.asarray(test.rate_per_s), np.asarray(test.size_m)
    for rate in np.unique(rates):
        for size in np.unique(sizes[rates == rate]):
            at = (rates == rate) & (sizes == size)
            n, mean, se, std, q = _cell_statistics(np.asarray(test.strength_pa)[at],
                                                   np.asarray(test.censored)[at])
            p = rs.predict(path, float(size), float(rate), pf=[0.05, 0.01])
            iv = p["intervals"]
            m_iv, s_iv = iv["mean_pa"], iv["std_pa"]
            m_cell = _widen(m_iv, p["mean_pa"], (p["std_pa"] / p["mean_pa"]) ** 2 / n)
            s_cell = _widen(s_iv, p["std_pa"], 1.0 / (2.0 * (n - 1)))
            cells.append({
                "rate_per_s": float(rate), "size_m": float(size), "count": n,
                "mean_pa": mean, "predicted_mean_pa": p["mean_pa"],
                "mean_error": p["mean_pa"] / mean - 1, "mean_error_se": (p["mean_pa"] - mean) / se,
                "std_ratio": p["std_pa"] / std,
                "mean_interval_pa": m_iv, "std_interval_pa": s_iv,
                "mean_in": _inside(mean, m_iv), "std_in": _inside(std, s_iv),
                "mean_in_with_sampling": _inside(mean, m_cell),
                "std_in_with_sampling": _inside(std, s_cell),
                "quantiles_in": {k: _inside(q[float(k)], b)
                                 for k, b in iv["quantiles"].items()},
                "mean_half_width": 0.5 * (m_iv[1] - m_iv[0]) / p["mean_pa"],
                "mean_half_width_with_sampling": 0.5 * (m_cell[1] - m_cell[0]) / p["mean_pa"]})
    return cells


def summary(cells):
    k = len(cells)
    return {"cells": k,
            "worst_abs_mean_error": max(abs(c["mean_error"]) for c in cells),
            "std_ratio": [min(c["std_ratio"] for c in cells), max(c["std_ratio"] for c in cells)],
            "covered_as_predicted": sum(c["mean_in"] + c["std_in"] for c in cells),
            "covered_with_cell_sampling": sum(c["mean_in_with_sampling"]
                                              + c["std_in_with_sampling"] for c in cells),
            "judged": 2 * k,
            "quantiles_covered": sum(sum(c["quantiles_in"].values()) for c in cells),
            "quantiles_judged": sum(len(c["quantiles_in"]) for c in cells),
            "mean_half_width": float(np.mean([c["mean_half_width"] for c in cells])),
            "mean_half_width_with_sampling": float(np.mean(
                [c["mean_half_width_with_sampling"] for c in cells]))}


def main():
    warnings.simplefilter("ignore")
    np.seterr(all="ignore")
    grid = rs.read_strengths(ROOT / "validation" / "paper" / "store")[0]
    beyond = rs.read_strengths(ROOT / "validation" / "beyond" / "store")[0]
    out = {"cases": {}}
    for name, (train, test) in CASES.items():
        table = _concatenate(grid, beyond) if name == "blind" else grid
        with tempfile.TemporaryDirectory() as tmp:
            cells = run_case(table, train, test, tmp)
        sizes = sorted({c["size_m"] for c in cells})
        out["cases"][name] = {"train_um": train, "test_um": test, "cells": cells,
                              "summary": summary(cells),
                              "per_size": {f"{s / UM:g}": summary([c for c in cells
                                                                  if c["size_m"] == s])
                                           for s in sizes}}
        print(f"\n## {name}: train {train} um -> {test} um")
        for key, s in [("all", out["cases"][name]["summary"])] + list(
                out["cases"][name]["per_size"].items()):
            print(f"{key}: worst |mean error| {100 * s['worst_abs_mean_error']:.2f} %, std ratio "
                  f"{s['std_ratio'][0]:.2f}-{s['std_ratio'][1]:.2f}, mean+std intervals "
                  f"containing: {s['covered_as_predicted']}/{s['judged']} as predict prints "
                  f"them, {s['covered_with_cell_sampling']}/{s['judged']} with the cell's "
                  f"sampling; quantiles (5 %, 1 %) {s['quantiles_covered']}/"
                  f"{s['quantiles_judged']}; mean half-width {100 * s['mean_half_width']:.2f} "
                  f"% ({100 * s['mean_half_width_with_sampling']:.2f} % with sampling)")
        if name == "blind":
            for c in cells:
                print(f"  {c['rate_per_s']:g}/s: mean error {100 * c['mean_error']:+.2f} % "
                      f"({c['mean_error_se']:+.1f} SE), std ratio {c['std_ratio']:.2f}, mean in "
                      f"{c['mean_in']}/{c['mean_in_with_sampling']}, std in {c['std_in']}/"
                      f"{c['std_in_with_sampling']}")
    date = datetime.datetime.now(datetime.timezone.utc).date().isoformat()
    print(f"\nwritten {save(f'heldout_from_file_{date}', out)}")


if __name__ == "__main__":
    main()
