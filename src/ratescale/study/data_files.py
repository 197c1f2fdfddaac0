"""The reference data written beside the store: ``cells.csv`` (per cell: count, mean and std
with their intervals, localisation, softening, cost), ``mean_curves.csv``, ``claims.json`` and
``manifest.json`` (what the records are, which code computed them, and the checksums of every
data file; ``model.json`` and ``fit_report.md``/``.json`` are the report's, copied beside them).
"""

from __future__ import annotations

import csv
import hashlib
import io
import json
import math
import os
import pathlib
import warnings

import numpy as np

from ratescale.study.claims import RULES
from ratescale.study.measures import softening_ratio
from ratescale.study.provenance import REPOSITORY, code_changes


#: Files written beside the store, covered by the manifest's checksums.
DATA_FILES = ("cells.csv", "mean_curves.csv", "model.json", "fit_report.md", "fit_report.json",
              "claims.json")


def sha256(path: pathlib.Path) -> str:
    return hashlib.sha256(path.read_bytes()).hexdigest()


def cell_rows(table, grid, softening) -> tuple[list[str], list[list]]:
    from ratescale.campaign.summary import cell_statistics

    cpu = np.asarray(table["task_cpu_s"], float)
    wall = np.asarray(table["task_wall_s"], float)
    width = np.asarray(table.get("band_width_at_peak_rel", np.full(cpu.size, np.nan)), float)
    frac = np.asarray(table.get("damaged_fraction_at_peak", np.full(cpu.size, np.nan)), float)
    header = ["rate_per_s", "size_m", "count", "mean_pa", "mean_ci_low_pa", "mean_ci_high_pa",
              "std_pa", "std_ci_low_pa", "std_ci_high_pa", "band_width_at_peak_rel_mean",
              "damaged_fraction_at_peak_mean", "softening_ratio_median", "cpu_s_total",
              "cpu_s_median", "wall_s_median"]
    rows = []
    sigma = np.asarray(table.get("nominal_strength_pa", np.full(cpu.size, np.nan)), float)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)
        for i, r in enumerate(grid.rates):
            for j, d in enumerate(grid.sizes):
                sel = list(grid.rows[i][j])
                st = cell_statistics(sigma[sel])
                rows.append([float(r), float(d), len(sel), st["mean"], st["mean_ci_low"],
                             st["mean_ci_high"], st["std"], st["std_ci_low"], st["std_ci_high"],
                             float(np.nanmean(width[sel])) if sel else math.nan,
                             float(np.nanmean(frac[sel])) if sel else math.nan,
                             float(np.nanmedian(softening[sel])) if sel else math.nan,
                             float(np.sum(cpu[sel])), float(np.median(cpu[sel])) if sel else
                             math.nan, float(np.median(wall[sel])) if sel else math.nan])
    return header, rows


def curve_measures(store, table: dict, grid) -> tuple[np.ndarray, str]:
    """One pass over every cell's curves (read, checksums verified, by the store): the
    :func:`~ratescale.study.measures.softening_ratio` of each table row (NaN where none) and
    the mean stress–strain curve of each cell as CSV text."""
    from ratescale.report.html import mean_curve

    softening = np.full(len(table["task_id"]), np.nan)
    realization = np.asarray(table["realization"])
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(["rate_per_s", "size_m", "realizations", "strain", "stress_pa"])
    for i, r in enumerate(grid.rates):
        for j, d in enumerate(grid.sizes):
            row_of = {int(realization[k]): k for k in grid.rows[i][j]}
            cs = [c for c in store.curves(float(d), float(r))
                  if "strain" in c and c["realization"] in row_of]
            for c in cs:
                softening[row_of[c["realization"]]] = softening_ratio(c["strain"],
                                                                         c["stress_pa"])
            if not cs:
                continue
            e, s = mean_curve(cs)
            for a, b in zip(e, s):
                w.writerow([f"{r:g}", f"{d:g}", len(cs), f"{a:.8g}", f"{b:.8g}"])
    return softening, buf.getvalue()


def jsonable(value):
    if isinstance(value, dict):
        return {str(k): jsonable(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [jsonable(v) for v in value]
    if isinstance(value, np.ndarray):
        return jsonable(value.tolist())
    if isinstance(value, (float, np.floating)):
        return float(value) if math.isfinite(value) else None
    if isinstance(value, (np.integer,)):
        return int(value)
    return value


def build_manifest(store, table, grid, state, data_dir, written) -> dict:
    from ratescale._version import __version__
    from ratescale.campaign.tasks import code_provenance

    done = np.asarray(table["status"]).astype(str) == "done"
    cpu = np.asarray(table["task_cpu_s"], float)
    wall = np.asarray(table["task_wall_s"], float)
    cells = []
    for i, r in enumerate(grid.rates):
        for j, d in enumerate(grid.sizes):
            sel = list(grid.rows[i][j])
            cells.append({"rate_per_s": float(r), "size_m": float(d), "count": len(sel),
                          "cpu_s_total": float(np.nansum(cpu[sel])),
                          "wall_s_total": float(np.nansum(wall[sel]))})
    distinct = lambda key: sorted({str(v) for v in np.asarray(table.get(key, []))  # noqa: E731
                                   [done] if str(v)})
    # the commits that computed the records, most records first
    commit_of = np.asarray(table.get("commit", [""] * len(done))).astype(str)[done]
    names, counts = np.unique(commit_of, return_counts=True)
    per_commit = {str(names[k]): int(counts[k]) for k in np.argsort(-counts, kind="stable")
                  if names[k]}
    return {
        "format": "ratescale-validation/1",
        "store": os.path.relpath(store.path, data_dir),
        "spec": store.manifest["spec"],
        "spec_digest": store.digest,
        "package_version": store.manifest.get("package_version"),
        "records": int(done.sum()),
        "failed": int(state["failed"]),
        "expected": int(len(grid.rates) * len(grid.sizes) * state["expected"]),
        "commits": distinct("commit"),
        "records_per_commit": per_commit,
        "code_changes": code_changes(list(per_commit), REPOSITORY),
        "cpu_models": distinct("cpu_model"),
        "hosts": distinct("host"),
        "cpu_s_total": float(np.nansum(cpu[done])),
        "wall_s_total": float(np.nansum(wall[done])),
        "cells": cells,
        "files": {n: sha256(data_dir / n) for n in written},
        "produced_by": "make validation-report (ratescale validation)",
        "produced_with": {"package_version": __version__, **code_provenance()},
    }


def write_reference_data(store, table, grid, state, cells, mean_curves_csv, measured,
                         data_dir: pathlib.Path) -> tuple[list[str], dict]:
    """Write ``cells.csv`` (``cells``: the header and rows of :func:`cell_rows`),
    ``mean_curves.csv``, ``claims.json`` (the measured claims) and last ``manifest.json``, with
    the checksums of the data files then present; returns (those files' names, the manifest).
    """
    from ratescale.campaign.store import table_to_csv

    header, rows = cells
    columns = {name: np.array([row[k] for row in rows]) for k, name in enumerate(header)}
    (data_dir / "cells.csv").write_text(table_to_csv(columns), encoding="utf-8")
    (data_dir / "mean_curves.csv").write_text(mean_curves_csv, encoding="utf-8")
    claims_doc = [{"claim": c.number, "statement": c.statement, "verdict": c.verdict,
                   "reason": c.reason, "rule": RULES[c.number],
                   "values": jsonable(c.values)} for c in measured]
    (data_dir / "claims.json").write_text(json.dumps(claims_doc, indent=1, allow_nan=False)
                                          + "\n", encoding="utf-8")
    written = [n for n in DATA_FILES if (data_dir / n).is_file()]
    manifest = build_manifest(store, table, grid, state, data_dir, written)
    (data_dir / "manifest.json").write_text(
        json.dumps(jsonable(manifest), indent=1, allow_nan=False) + "\n", encoding="utf-8")
    return written, manifest
