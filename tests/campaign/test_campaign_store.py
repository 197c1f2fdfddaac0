"""The store: atomic checksummed records, corruption detection, digest refusal, reading API."""

from __future__ import annotations

import csv
import json
import os

import numpy as np
import pytest

from ratescale.campaign.runner import run_campaign
from ratescale.campaign.store import atomic_write_bytes, open_store, prepare_store
from ratescale.campaign.tasks import execute_task, make_tasks, simulation_parameters
from ratescale.errors import InputError

from campaign_fake import fake_task
from campaign_helpers import assert_same_records, record_contents


def run_inline(spec, **kw):
    return run_campaign(spec, workers=0, task_fn=fake_task, **kw)


def test_reading_api(spec_factory):
    spec = spec_factory(solver={"fail_realizations": [2]})
    report = run_inline(spec)
    assert (report.ran, report.succeeded, report.failed) == (12, 8, 4)
    store = open_store(spec.store)
    assert store.spec.digest == spec.digest and store.spec.sizes == spec.sizes
    table = store.table()
    assert len(table["task_id"]) == 12
    for name in ("size_m", "rate_per_s", "realization", "seed", "status", "nominal_strength_pa",
                 "strain_at_peak", "initial_modulus_pa", "n_bodies"):
        assert table[name].shape == (12,)
    done = table["status"] == "done"
    assert done.sum() == 8 and np.all(np.isnan(table["nominal_strength_pa"][~done]))
    assert np.all(table["nominal_strength_pa"][done] > 0)
    assert list(table["stop_reason"][:3]) == ["peak_passed", "peak_passed", ""]
    assert np.all(np.isnan(table["energy_error"])) and "options" not in table
    # Values are those of the task function for the recorded seed.
    tasks = {t.task_id: t for t in make_tasks(spec)}
    t0 = tasks[table["task_id"][0]]
    assert table["seed"].dtype == np.int64 and table["seed"][0] == t0.seed
    expected = fake_task(t0, simulation_parameters(spec)).summary()["nominal_strength_pa"]
    assert table["nominal_strength_pa"][0] == expected

    curves = store.curves(100e-6, 1e4)
    assert [c["realization"] for c in curves] == [0, 1]
    assert set(curves[0]) >= {"time_s", "strain", "stress_pa", "seed"}
    fields = store.fields(100e-6, 1e4, 0)
    assert fields["facet_centroid"].shape == (40, 3) and fields["damage_at_peak"].shape == (40,)
    assert store.fields(100e-6, 1e4, 1) is None          # keep_fields = "first"
    with pytest.raises(InputError, match="not in the campaign"):
        store.curves(70e-6, 1.0)

    failures = store.failures()
    assert len(failures) == 4 and all(f["realization"] == 2 for f in failures)
    assert "ConvergenceError" in failures[0]["error"] and "Traceback" in failures[0]["traceback"]
    status = store.status()
    assert all((r["done"], r["failed"], r["remaining"]) == (2, 1, 0) for r in status)
    log = (spec.store / "logs" / f"{t0.task_id}.log").read_text()
    assert "fake task" in log and "stdout line" in log and str(t0.seed) in log


def test_readable_without_the_package(spec_factory):
    spec = spec_factory()
    run_inline(spec)
    # json + numpy + csv only: the format documented in docs/store-format.md.
    manifest = json.loads((spec.store / "manifest.json").read_text())
    assert manifest["format"] == "ratescale-campaign-store" and manifest["spec_digest"] == spec.digest
    sidecar = json.loads((spec.store / "records" / "d01-r00-n00000.json").read_text())
    with np.load(spec.store / "records" / "d01-r00-n00000.npz") as npz:
        assert {"curve__strain", "curve__stress_pa", "field__damage_at_peak"} <= set(npz.files)
        assert np.max(npz["curve__stress_pa"]) == sidecar["summary"]["nominal_strength_pa"]
    with open(spec.store / "table.csv") as fh:
        rows = list(csv.DictReader(fh))
    assert len(rows) == 12 and float(rows[0]["size_m"]) == 50e-6
    with open(spec.store / "summary.csv") as fh:
        cells = list(csv.DictReader(fh))
    assert len(cells) == 4 and all(int(c["count"]) == 3 for c in cells)


def test_corrupt_and_truncated_records_are_redone(spec_factory):
    spec = spec_factory()
    run_inline(spec)
    reference = record_contents(spec.store)
    rec = spec.store / "records"
    untouched = (rec / "d01-r01-n00002.npz").stat().st_mtime_ns
    # truncated arrays, one flipped byte in the arrays, an edited scalar, a truncated sidecar
    data = (rec / "d00-r00-n00000.npz").read_bytes()
    (rec / "d00-r00-n00000.npz").write_bytes(data[: len(data) // 2])
    data = bytearray((rec / "d00-r01-n00001.npz").read_bytes())
    data[len(data) // 3] ^= 0x01
    (rec / "d00-r01-n00001.npz").write_bytes(bytes(data))
    content = json.loads((rec / "d01-r00-n00000.json").read_text())
    content["summary"]["nominal_strength_pa"] *= 1.01
    (rec / "d01-r00-n00000.json").write_text(json.dumps(content))
    text = (rec / "d01-r00-n00001.json").read_text()
    (rec / "d01-r00-n00001.json").write_text(text[: len(text) // 2])
    store = open_store(spec.store)
    states = store.states(arrays=True)
    assert sorted(k for k, v in states.items() if v == "corrupt") == [
        "d00-r00-n00000", "d00-r01-n00001", "d01-r00-n00000", "d01-r00-n00001"]
    report = run_inline(spec)
    assert report.corrupt == 4 and report.ran == 4 and report.already_done == 8
    assert_same_records(record_contents(spec.store), reference)
    assert len(list((spec.store / "quarantine").iterdir())) == 8   # kept for inspection
    assert (rec / "d01-r01-n00002.npz").stat().st_mtime_ns == untouched


def test_interrupted_write_leaves_no_record(spec_factory):
    spec = spec_factory(realizations=1, sizes=("50um",), rates=(1,))
    store, _ = prepare_store(spec)
    task = make_tasks(spec)[0]
    outcome = execute_task(task, simulation_parameters(spec), fake_task)
    # A kill after the arrays but before the commit marker, plus a stray temporary file.
    store.write_outcome(outcome)
    (spec.store / "records" / f"{task.task_id}.json").unlink()
    (spec.store / "records" / f".{task.task_id}.json.123.abcd.tmp").write_text("{")
    assert store.check_record(task) == "absent"
    report = run_inline(spec)
    assert report.ran == 1 and store.check_record(task) == "done"
    assert not list((spec.store / "records").glob(".*.tmp"))


def test_atomic_write_replaces_whole_file(tmp_path):
    target = tmp_path / "f.bin"
    atomic_write_bytes(target, b"old")
    atomic_write_bytes(target, b"new contents")
    assert target.read_bytes() == b"new contents" and os.listdir(tmp_path) == ["f.bin"]


def test_changed_spec_is_refused_unless_new_store(spec_factory):
    spec = spec_factory()
    run_inline(spec)
    changed = spec_factory(root_seed=8)
    with pytest.raises(InputError, match="different campaign spec.*--new-store"):
        run_inline(changed)
    report = run_inline(changed, new_store=True)
    assert report.superseded is not None and report.superseded.exists()
    assert open_store(report.superseded).digest == spec.digest     # old records kept aside
    assert open_store(spec.store).digest == changed.digest and report.ran == 12


def test_more_realizations_extend_the_store(spec_factory):
    small = spec_factory(realizations=2)
    run_inline(small)
    before = record_contents(small.store)
    report = run_inline(spec_factory(realizations=3))
    assert report.already_done == 8 and report.ran == 4
    after = record_contents(small.store)
    assert {k: after[k] for k in before}.keys() == before.keys()
    assert_same_records({k: after[k] for k in before}, before)
    assert open_store(small.store).spec.realizations == 3


def test_not_a_store_and_locked_store(tmp_path, spec_factory):
    (tmp_path / "junk").mkdir()
    (tmp_path / "junk" / "a.txt").write_text("x")
    with pytest.raises(InputError, match="not a campaign store"):
        open_store(tmp_path / "junk")
    with pytest.raises(InputError, match="not empty and is not a campaign store"):
        run_inline(spec_factory(name="junk"))
    spec = spec_factory()
    store, _ = prepare_store(spec)
    store.lock()
    try:
        with pytest.raises(InputError, match="another campaign process"):
            run_inline(spec)
    finally:
        store.unlock()


class _NoStrength:
    def summary(self):
        return {"x": 1.0}

    def curves(self):
        return {"a": np.zeros(2)}

    def fields(self):
        return {}


def no_strength_task(task, params):
    return _NoStrength()


def test_task_without_nominal_strength_does_not_break_the_end_of_a_run(spec_factory):
    spec = spec_factory(sizes=("50um",), rates=(1,), realizations=2)
    report = run_campaign(spec, workers=0, task_fn=no_strength_task)
    assert report.succeeded == 2 and (spec.store / "table.csv").exists()
    assert open_store(spec.store).table()["x"].tolist() == [1.0, 1.0]


def test_a_store_without_its_empty_directories_resumes(spec_factory):
    """A store checked out of git lacks its empty failures/ and logs/: the writer makes them."""
    import shutil

    spec = spec_factory()
    first = run_inline(spec.with_realizations(1))
    for sub in ("failures", "logs"):
        shutil.rmtree(spec.store / sub)
    again = run_inline(spec)
    assert again.succeeded == spec.n_tasks - first.succeeded
    assert (spec.store / "logs").is_dir() and open_store(spec.store).states()
