"""Why the chains model under-predicted the 800 um std at low rates, and three variants of it.

The chains calibration with the field mean over the whole specimen (``specimen``:
``Structure("chains", field_average="specimen")``: a plastic
bundle of weakest-link chains of side l_d(rate), plus the field mean over the specimen,
``src/ratescale/stats/joint_model.py``) predicts, held out (train 50-400 um), the 800 um std
at 0.68 of the simulated one at 1e3/s, 0.78 at 2.5e3/s and 0.83 at 1/s. Three variants, each
motivated by the mechanics, each judged ONLY by the held-out numbers of
``benchmarks/heldout_from_file.py`` (rs.fit on the training sizes, model file written and
read back, rs.predict at the test sizes). ``crack-band`` met the targets of issue 29 and is
now the default chains structure (``field_average="crack_band"``); ``specimen`` is kept here
as the comparison:

* ``kappa-rate``: the field-average coefficient rate-dependent, monotone in log rate with one
  extra parameter, ln kappa(x) = ln kappa + s_kappa (x - 4), |s_kappa| <= 1 per decade.
* ``crack-band``: where one crack forms (a chain), it averages the field over its band, not
  over the chain's area: the field part of a chain of side D_c is the variance of the field
  mean over a D_c x w band (w = min(l0s, D_c), one link wide), v(D_c/l_a) v(w/l_a), the bands
  of the n_p chains independent, and never less than the mean over the whole specimen:
  Var_field = (kappa cov_h mu_c)^2 max(v(D/l_a)^2, v(D_c/l_a) v(w/l_a) / n_p). No extra
  parameter; its std falls as D^-1/2 where the specimen is one chain (the weakest-link regime
  of the low rates) and as D^-1 where it is many small chains (the high rates). Now the
  package's default: ``Structure("chains")``, no patch.
* ``tail-m0``: the weakest-link (Weibull) tail modulus m0 fitted instead of held at its prior
  30 (one extra parameter; ``Structure(tail="m0")``, an existing option): where a specimen is
  one long chain its large-size scatter is the tail's.

``specimen``, ``crack-band`` and ``tail-m0`` are Structure settings (written into and read
from the model file); ``kappa-rate`` is installed by patching ``JointModel.cell`` /
``Structure.names`` / ``Structure.bounds`` in this process only, on top of ``specimen``; each
variant's structure replaces ``joint_fit.presets()["chains"]`` (what ``rs.fit`` uses) here.

Cases: A train 50-400 -> 800 um; B train 50-200 -> 400, 800 um; blind: the whole grid ->
1.6 mm (``validation/beyond/store``, 30 per rate at 1e4 and 1e5/s). NOTE: the 800 um cells
have been looked at (this study was started because of them), so cases A and B are not blind
for any variant; only the 1.6 mm comparison is.

Run: ``.venv/bin/python benchmarks/chains_std_variants.py [--variants a,b]``. One thread.
Writes ``benchmarks/results/chains_std_variants_<date>.json``.
"""

from __future__ import annotations

import os

for _v in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_v, "1")

import argparse  # noqa: E402
import datetime  # noqa: E402
import math  # noqa: E402
import pathlib  # noqa: E402
import sys  # noqa: E402
import tempfile  # noqa: E402
import time  # noqa: E402
import warnings  # noqa: E402
from dataclasses import replace  # noqa: E402

import numpy as np  # noqa: E402

sys.path.insert(0, str(pathlib.Path(__file__).resolve().parent))
from _common import save  # noqa: E402
from heldout_from_file import CASES, run_case, summary  # noqa: E402

import ratescale as rs  # noqa: E402
from ratescale.stats import joint_fit as jf  # noqa: E402
from ratescale.stats import joint_model as jm  # noqa: E402
from ratescale.stats import likelihood as lk  # noqa: E402
from ratescale.stats.field_average import square_variance  # noqa: E402
from ratescale.study.heldout import concatenate as _concatenate  # noqa: E402

ROOT = pathlib.Path(__file__).resolve().parents[1]
UM = 1e-6
VARIANTS = ("specimen", "kappa-rate", "crack-band", "tail-m0")
#: The chains structure of each variant (kappa-rate: plus the patched cell and names).
STRUCTURES = {"specimen": jm.Structure("chains", field_average="specimen"),
              "kappa-rate": jm.Structure("chains", field_average="specimen"),
              "crack-band": jm.Structure("chains"),
              "tail-m0": jm.Structure("chains", tail="m0", field_average="specimen")}
#: (size m, rate 1/s) predicted by each variant calibrated on the whole grid, written before
#: any specimen there is compared: the low-rate 1.6 mm cells would test the variants blind.
PREREGISTERED = ((1.6e-3, 1.0), (1.6e-3, 1e3))
TARGETS = {"A": {"worst_mean_error": 0.015, "std_ratio": (0.75, 1.33), "covered": 18,
                 "half_width": 0.03},
           "B": {"worst_mean_error": 0.03, "std_ratio": (0.65, 1.5), "covered": 17}}

_ORIG = {"cell": jm.JointModel.cell, "names": jm.Structure.names,
         "bounds": jm.Structure.bounds, "presets": jf.presets}
_STATE = {"variant": "crack-band"}


def _kappa_at(model, rate):
    k = model.kappa
    if _STATE["variant"] == "kappa-rate":
        k *= math.exp(model.values["s_kappa"] * (math.log10(rate) - 4.0))
    return k


def _cell(self, sizes, rate):
    """JointModel.cell of the chains structure (chain_field=True, transition r, field over
    the specimen) with the rate-dependent kappa of ``kappa-rate``; otherwise the package's."""
    s = self.structure
    if s.variant != "chains" or _STATE["variant"] != "kappa-rate":
        return _ORIG["cell"](self, sizes, rate)
    sizes = np.atleast_1d(np.asarray(sizes, float))
    fp = self.fibre(rate)
    l0s = self.l0s
    la = s.correlation_length
    r = float(s.transition)
    side_c = np.maximum((sizes ** -r + fp.l0 ** -r) ** (-1.0 / r), np.minimum(sizes, l0s))
    chain_rp = lk.RateParameters(l0s, fp.m, fp.p_gr, fp.mu, fp.delta)
    sp = lk.specimen_parameters(side_c, chain_rp, l0s, s.bundle_count)
    mu_c, s_c = lk.specimen_moments(sp, jm._SIMPSON_POINTS)
    n_p = np.maximum((sizes / side_c) ** 2, 1.0)
    kc = _kappa_at(self, rate) * s.field_cov
    fld = (kc * mu_c) ** 2 * square_variance(sizes, la)
    ind = s_c ** 2 / n_p
    a = n_p ** (-1.0 / 6.0)
    alpha = np.sqrt(ind) * a / s_c
    beta = np.sqrt(np.maximum(ind * (1.0 - a * a) + fld, 0.0))
    return jm.CellDistribution(sizes=sizes, chain=sp, chain_mean=mu_c, chain_std=s_c,
                               alpha=alpha, beta=beta)


def _names(self):
    out = _ORIG["names"].fget(self)
    if _STATE["variant"] == "kappa-rate" and self.variant == "chains":
        out = out + ("s_kappa",)
    return out


def _bounds(self, x_ref, x_max, d_min, d_max, level):
    if _STATE["variant"] == "kappa-rate" and self.variant == "chains":
        _STATE["variant"] = "specimen"        # the original table without s_kappa
        try:
            lo, hi = _ORIG["bounds"](self, x_ref, x_max, d_min, d_max, level)
        finally:
            _STATE["variant"] = "kappa-rate"
        return np.append(lo, -1.0), np.append(hi, 1.0)
    return _ORIG["bounds"](self, x_ref, x_max, d_min, d_max, level)


def _presets():
    out = _ORIG["presets"]()
    out["chains"] = replace(out["chains"], structure=STRUCTURES[_STATE["variant"]])
    return out


def install(variant: str) -> None:
    _STATE["variant"] = variant
    jm.JointModel.cell = _cell
    jm.Structure.names = property(_names)
    jm.Structure.bounds = _bounds
    jf.presets = _presets


def _meets(case, s):
    t = TARGETS.get(case)
    if t is None:
        return None
    lo, hi = t["std_ratio"]
    ok = (s["worst_abs_mean_error"] <= t["worst_mean_error"] and lo <= s["std_ratio"][0]
          and s["std_ratio"][1] <= hi and s["covered_with_cell_sampling"] >= t["covered"])
    if "half_width" in t:
        ok = ok and s["mean_half_width_with_sampling"] <= t["half_width"]
    return bool(ok)


def run_variant(variant, grid, beyond):
    install(variant)
    out = {"cases": {}}
    t0 = time.perf_counter()
    for name, (train, test) in CASES.items():
        table = _concatenate(grid, beyond) if name == "blind" else grid
        with tempfile.TemporaryDirectory() as tmp:
            cells = run_case(table, train, test, tmp)
        sizes = sorted({c["size_m"] for c in cells})
        per = {f"{s / UM:g}": summary([c for c in cells if c["size_m"] == s]) for s in sizes}
        s_all = summary(cells)
        # case B's targets are stated for 800 um
        judged = per["800"] if name == "B" else s_all
        out["cases"][name] = {
            "train_um": train, "test_um": test, "summary": s_all, "per_size": per,
            "meets_targets": _meets(name, judged),
            "cells": [{k: c[k] for k in ("rate_per_s", "size_m", "mean_error", "mean_error_se",
                                         "std_ratio", "mean_in_with_sampling",
                                         "std_in_with_sampling", "mean_half_width")}
                      for c in cells]}
    # pre-registered: the whole-grid calibration's prediction where no specimen has been
    # compared yet (1.6 mm at the low rates; the low-rate 1.6 mm campaign was not read)
    with tempfile.TemporaryDirectory() as tmp:
        path = pathlib.Path(tmp) / "model.json"
        result = rs.fit(grid)
        doc = result.model_dict()
        rs.save_model(result.model(), path, fit=doc["fit"], uncertainty=doc["uncertainty"])
        out["preregistered"] = []
        for size, rate in PREREGISTERED:
            p = rs.predict(path, size, rate, pf=[0.05, 0.01])
            out["preregistered"].append({
                "size_m": size, "rate_per_s": rate, "mean_pa": p["mean_pa"],
                "std_pa": p["std_pa"], "mean_interval_pa": p["intervals"]["mean_pa"],
                "std_interval_pa": p["intervals"]["std_pa"]})
    full = jf.joint_fit(grid, jf.presets()["chains"], covariance=False)
    out["full_grid_fit"] = {"objective_chi2": full.objective, "points": full.n_points,
                            "parameters": {n: float(v) for n, v in
                                           zip(full.names, full.model.x)},
                            "kappa": full.model.kappa, "l0s_um": full.model.l0s / UM}
    out["seconds"] = time.perf_counter() - t0
    return out


def _line(name, s):
    return (f"{name}: worst |mean err| {100 * s['worst_abs_mean_error']:.2f} %, std ratio "
            f"{s['std_ratio'][0]:.2f}-{s['std_ratio'][1]:.2f}, covered "
            f"{s['covered_with_cell_sampling']}/{s['judged']} (as printed "
            f"{s['covered_as_predicted']}), half-width "
            f"{100 * s['mean_half_width_with_sampling']:.2f} %")


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--variants", default=",".join(VARIANTS))
    args = ap.parse_args()
    warnings.simplefilter("ignore")
    np.seterr(all="ignore")
    grid = rs.read_strengths(ROOT / "validation" / "paper" / "store")[0]
    beyond = rs.read_strengths(ROOT / "validation" / "beyond" / "store")[0]
    res = {"variants": {}, "targets": TARGETS,
           "note": "cases A and B are not blind (the 800 um cells motivated this study); "
                   "the 1.6 mm cells (blind) were used in no choice"}
    for v in args.variants.split(","):
        r = run_variant(v, grid, beyond)
        res["variants"][v] = r
        print(f"\n### {v}  ({r['seconds']:.0f} s; full grid chi2 "
              f"{r['full_grid_fit']['objective_chi2']:.1f} / {r['full_grid_fit']['points']})")
        print("  ", {k: round(x, 4) for k, x in r["full_grid_fit"]["parameters"].items()})
        for name, c in r["cases"].items():
            print("  " + _line(name, c["summary"]), "| meets:", c["meets_targets"])
            if name == "B":
                for k, s in c["per_size"].items():
                    print("     " + _line(k + " um", s))
            print("     std ratio per rate: " + " ".join(
                f"{x['rate_per_s']:g}@{x['size_m'] / UM:g}:{x['std_ratio']:.2f}"
                for x in c["cells"]))
            if name == "blind":
                for x in c["cells"]:
                    print(f"     {x['rate_per_s']:g}/s mean {100 * x['mean_error']:+.2f} % "
                          f"({x['mean_error_se']:+.1f} SE) std ratio {x['std_ratio']:.2f}")
        for x in r["preregistered"]:
            print(f"   predicted {x['size_m'] / UM:g} um at {x['rate_per_s']:g}/s: mean "
                  f"{x['mean_pa'] / 1e6:.2f} MPa [{x['mean_interval_pa'][0] / 1e6:.2f}, "
                  f"{x['mean_interval_pa'][1] / 1e6:.2f}], std {x['std_pa'] / 1e6:.2f} MPa "
                  f"[{x['std_interval_pa'][0] / 1e6:.2f}, {x['std_interval_pa'][1] / 1e6:.2f}]")
    install("crack-band")
    date = datetime.datetime.now(datetime.timezone.utc).date().isoformat()
    print(f"\nwritten {save(f'chains_std_variants_{date}', res)}")


if __name__ == "__main__":
    main()
