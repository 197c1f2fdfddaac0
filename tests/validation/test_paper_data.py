"""Integrity of the shipped reference data of the paper's grid (validation/paper/).

Every record of the store passes its checksums (a corrupt file is named), the manifest's counts
per cell are the store's, the derived files have the manifest's checksums, numbers in
docs/validation.md are recomputed from the store's records, and the current code, rerun on a few
records' seeds, gives their σ_N.
"""

from __future__ import annotations

import hashlib
import json
import pathlib

import numpy as np
import pytest

from ratescale.campaign.store import open_store
from ratescale.campaign.summary import cell_statistics

ROOT = pathlib.Path(__file__).resolve().parents[2]
PAPER = ROOT / "validation" / "paper"
DOC = ROOT / "docs" / "validation.md"


@pytest.fixture(scope="module")
def store():
    return open_store(PAPER / "store")


@pytest.fixture(scope="module")
def manifest():
    return json.loads((PAPER / "manifest.json").read_text())


def test_every_record_passes_its_checksums(store):
    states = store.states(arrays=True)
    corrupt = sorted(f"records/{tid}.json|.npz" for tid, s in states.items() if s == "corrupt")
    assert not corrupt, f"corrupt records in {PAPER / 'store'}: {', '.join(corrupt)}"
    assert sum(s == "done" for s in states.values()) > 0


def test_derived_files_have_the_manifests_checksums(manifest):
    bad = [name for name, digest in manifest["files"].items()
           if hashlib.sha256((PAPER / name).read_bytes()).hexdigest() != digest]
    assert not bad, f"files changed since `make validation-report`: {', '.join(bad)}"
    assert {"cells.csv", "mean_curves.csv", "claims.json"} <= set(manifest["files"])


def test_manifest_counts_are_the_stores(store, manifest):
    table = store.table()
    done = np.asarray(table["status"]).astype(str) == "done"
    assert manifest["records"] == int(done.sum())
    assert manifest["spec_digest"] == store.digest
    finished = done & np.isfinite(np.asarray(table["nominal_strength_pa"], float))
    for cell in manifest["cells"]:
        here = finished & np.isclose(table["size_m"], cell["size_m"]) & np.isclose(
            table["rate_per_s"], cell["rate_per_s"])
        assert cell["count"] == int(here.sum()), cell


def test_document_numbers_come_from_the_records(store, manifest):
    text = DOC.read_text()
    assert f"**{manifest['records']} of {manifest['expected']} realizations finished**" in text
    table = store.table()
    done = np.asarray(table["status"]).astype(str) == "done"
    static = done & np.isclose(table["size_m"], 50e-6) & np.isclose(table["rate_per_s"], 1.0)
    st = cell_statistics(np.asarray(table["nominal_strength_pa"])[static])
    assert (f"mean σ_N = **{st['mean'] / 1e6:.1f} MPa** (95 % CI {st['mean_ci_low'] / 1e6:.1f} … "
            f"{st['mean_ci_high'] / 1e6:.1f})") in text
    claims = json.loads((PAPER / "claims.json").read_text())
    for c in claims:
        section = text.split(f"## Claim {c['claim']}\n")[1].split("\n## ")[0]
        assert f"**Verdict: {c['verdict']}**" in section, c["claim"]


def test_the_shipped_data_stays_within_its_budget_at_the_full_grid(store, manifest):
    # The reference data lives in git (≤ 50 MB). Only realization 0 of a cell keeps its fields
    # (keep_fields = "first"); the others are alike in size. So the full grid's size is what
    # is there plus, per cell, the mean size of its other records times the realizations
    # still missing (a cell without such records counts at the largest cell mean).
    import subprocess

    listed = subprocess.run(["git", "-C", str(ROOT), "ls-files", "-co", "--exclude-standard",
                             "--", str(PAPER)], capture_output=True, text=True)
    if listed.returncode != 0:
        pytest.skip("not a git checkout")
    files = [ROOT / name for name in listed.stdout.split()]
    now = sum(f.stat().st_size for f in files if f.is_file())
    per_cell, missing = {}, {}
    for f in (PAPER / "store" / "records").glob("*.json"):
        cell, realization = f.stem.rsplit("-", 1)
        if realization == "n00000":
            continue
        size = f.stat().st_size + f.with_suffix(".npz").stat().st_size
        per_cell.setdefault(cell, []).append(size)
    realizations = manifest["spec"]["realizations"]
    largest = max(np.mean(v) for v in per_cell.values())
    cells = {f"d{i:02d}-r{j:02d}" for i in range(len(manifest["spec"]["sizes_m"]))
             for j in range(len(manifest["spec"]["rates_per_s"]))}
    for cell in cells:
        sizes = per_cell.get(cell, [])
        done = len(sizes) + (PAPER / "store" / "records" / f"{cell}-n00000.json").is_file()
        missing[cell] = (realizations - done) * (np.mean(sizes) if sizes else largest)
    projected = now + sum(missing.values())
    assert now <= 50e6, f"validation/paper holds {now / 1e6:.0f} MB"
    assert projected <= 50e6, f"the full grid would ship {projected / 1e6:.0f} MB"


#: Shipped records at explicit rates, rerun by the current code: 50 µm at 2×10⁵/s and 10⁴/s,
#: 100 µm at 10⁵/s (0.1–0.4 s each).
_RERUN = ("d00-r09-n00000", "d00-r05-n00001", "d01-r08-n00000")


def test_the_current_code_reproduces_shipped_records(store):
    """The shipped σ_N are what the current code computes from the records' seeds.

    The records at these rates are explicit central-difference runs at a fixed Δt: no linear
    solve, no iteration tolerance, one thread (deterministic summation order); Δt comes from a
    Lanczos estimate of ω_max to 1e-3 whose stopping test rounding could flip only in a
    near-tie. What a different CPU or compiler can change is rounding, ~1e-16 per operation,
    grown over the ~10²–10³ steps before the peak to far below 1e-9; a change of the
    simulation (law, field, geometry, seeds, loading) moves σ_N by 1e-4 or more. The bound
    1e-7 separates the two by orders of magnitude either way. The implicit path (iteration
    tolerance, step decisions) is not covered. The field's eigenvectors come from LAPACK's
    ``eigh``, whose signs are the library's choice: a numpy built on another LAPACK (MKL,
    Accelerate) than PyPI's OpenBLAS can draw another realization from the same seed.
    """
    from ratescale.campaign.tasks import make_tasks, simulate_task, simulation_parameters

    table = store.table()
    ids = list(np.asarray(table["task_id"]).astype(str))
    tasks = {t.task_id: t for t in make_tasks(store.spec)}
    params = simulation_parameters(store.spec)
    for tid in _RERUN:
        # Realizations 0 and 1 of every cell are shipped; a missing one is a defect of the data.
        assert tid in ids, f"{tid} is missing from {PAPER / 'store'}"
        shipped = float(table["nominal_strength_pa"][ids.index(tid)])
        again = float(simulate_task(tasks[tid], params).summary()["nominal_strength_pa"])
        assert abs(again / shipped - 1.0) <= 1e-7, (tid, shipped, again)
