"""Helpers of the campaign tests: specs for the fake task, and record comparison."""

from __future__ import annotations

import json
import pathlib

import numpy as np

from ratescale.campaign.spec import spec_from_mapping

#: Scalars of a record that measure the run, not the result.
TIMING_KEYS = {"wall_s"}


def fake_spec(store, *, sizes=("50um", "100um"), rates=(1, 1e4), realizations=3, root_seed=7,
              solver=None, keep_fields="first", name="t", slurm=None):
    """A campaign for :func:`campaign_fake.fake_task` (raw, unresolved sections)."""
    data = {"campaign": {"name": name, "root_seed": root_seed, "realizations": realizations,
                         "sizes": list(sizes), "rates": list(rates), "store": str(store),
                         "keep_fields": keep_fields},
            "solver": dict(solver or {}), "slurm": dict(slurm or {})}
    return spec_from_mapping(data, resolve_sections=False)


def campaign_toml(name, *, root_seed, realizations, l_min=None, store="st") -> str:
    """The text of a campaign file of one cell, 30 um at 1e4/s (``l_min`` only when given)."""
    lines = ["[campaign]", f'name = "{name}"', f"root_seed = {root_seed}",
             f"realizations = {realizations}", 'sizes = ["30um"]', "rates = [1e4]"]
    if l_min is not None:
        lines.append(f'l_min = "{l_min}"')
    lines.append(f'store = "{store}"')
    return "\n".join(lines) + "\n"


def record_contents(store_path) -> dict:
    """{task_id: (summary without timings, {array name: array})} of every finished record."""
    out = {}
    records = pathlib.Path(store_path) / "records"
    for sidecar in sorted(records.glob("*.json")):
        content = json.loads(sidecar.read_text())
        summary = {k: v for k, v in content["summary"].items() if k not in TIMING_KEYS}
        with np.load(records / f"{sidecar.stem}.npz") as npz:
            arrays = {k: npz[k] for k in npz.files}
        out[sidecar.stem] = (content["seed"], summary, arrays)
    return out


def assert_same_records(a: dict, b: dict) -> None:
    assert sorted(a) == sorted(b)
    for task in a:
        seed_a, summary_a, arrays_a = a[task]
        seed_b, summary_b, arrays_b = b[task]
        assert seed_a == seed_b, task
        assert summary_a == summary_b, task
        assert sorted(arrays_a) == sorted(arrays_b), task
        for name in arrays_a:
            np.testing.assert_array_equal(arrays_a[name], arrays_b[name], err_msg=f"{task} {name}")
