"""`ratescale validation` on a partial store: it says what is missing and draws what it can."""

from __future__ import annotations

import hashlib
import json
import pathlib
import sys

import numpy as np

sys.path.insert(0, str(pathlib.Path(__file__).parent))
from report_store import build_store  # noqa: E402

from ratescale.cli.main import main  # noqa: E402


def test_validation_of_a_partial_store(tmp_path, capsys):
    store = build_store(tmp_path / "st", realizations=6, keep_fields="first")
    for f in (store.records_dir).glob("d02-r02-*"):       # 200 µm at 1e5/s: missing
        f.unlink()
    doc, figs, data = tmp_path / "validation.md", tmp_path / "figs", tmp_path / "data"
    code = main(["validation", str(store.path), "--document", str(doc), "--figures", str(figs),
                 "--data", str(data)])
    out = capsys.readouterr()
    assert code == 0, out.err
    # 6 realizations were asked for: none of the 8 others is thin, one cell is missing.
    assert "partial store: 1 cells missing, 0 with fewer than 6 realizations" in out.err
    text = doc.read_text()
    assert "**48 of 54 realizations finished**" in text
    assert "Missing cells: 1; thin cells (fewer than 6 realizations): 0." in text
    # Every claim has a verdict line; the figures it links exist.
    for k in range(1, 11):
        assert f"## Claim {k}" in text
    for name in ("fig7_mean_size_effect.png", "fig10_std_size_effect.png", "size_exponents.png"):
        assert (figs / name).is_file() and f"figs/{name}" in text
    manifest = json.loads((data / "manifest.json").read_text())
    counts = {(c["rate_per_s"], c["size_m"]): c["count"] for c in manifest["cells"]}
    assert counts[(1e5, 200e-6)] == 0 and counts[(1.0, 50e-6)] == 6
    for name, digest in manifest["files"].items():
        assert hashlib.sha256((data / name).read_bytes()).hexdigest() == digest, name
    cells = np.genfromtxt(data / "cells.csv", delimiter=",", names=True)
    assert cells.size == 9 and int(cells["count"].sum()) == 48


def test_validation_of_an_empty_store(tmp_path, capsys):
    """No finished realization yet: every claim is "not measurable yet", nothing raises."""
    store = build_store(tmp_path / "st", realizations=3, write_records=False)
    doc = tmp_path / "v.md"
    code = main(["validation", str(store.path), "--document", str(doc), "--figures",
                 str(tmp_path / "f"), "--data", str(tmp_path / "d")])
    out = capsys.readouterr()
    assert code == 0, out.err
    text = doc.read_text()
    assert "**0 of 27 realizations finished**" in text
    assert text.count("**Verdict: not measurable yet**") == 10
