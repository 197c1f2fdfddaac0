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
from ratescale.study.provenance import code_changes, code_sentence  # noqa: E402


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
    for name in ("fig7_mean_size_effect.png", "fig10_std_size_effect.png", "size_exponents.png",
                 "fig10_std_ml_fit.png"):
        assert (figs / name).is_file() and f"figs/{name}" in text
    # The shipped model is the paper's mean-curve fit; the ML fit only adds claim 8's curves.
    model = json.loads((data / "model.json").read_text())
    assert model["fit"]["model_parameters_from"] == "mean" and "uncertainty" not in model
    assert "calibrated by maximum likelihood over every realization" in text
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


def test_code_changes_between_the_commits_of_a_store(tmp_path, git):
    # Records of two commits are one simulation when the solver, specimen, field and seed
    # sources agree; a change in how records are written does not split them, one in the
    # solver does.
    solver = tmp_path / "src/ratescale/discrete/newmark.py"
    writer = tmp_path / "src/ratescale/campaign/tasks.py"
    for path in (solver, writer):
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_text("a = 1\n")
    commits = []
    for path in (None, writer, solver):
        if path is not None:
            path.write_text(path.read_text() + "b = 2\n")
        git("add", "-A")
        git("commit", "-q", "--allow-empty", "-m", "step")
        commits.append(git("rev-parse", "--short=12", "HEAD"))
    same = code_changes(commits[:2], tmp_path)
    assert same == {"against": commits[0], "changes": [
        {"commit": commits[1], "simulation": [], "record": ["src/ratescale/campaign/tasks.py"],
         "documentation": []}]}
    sentence = code_sentence({"records_per_commit": {commits[0]: 3, commits[1]: 1},
                               "code_changes": same})
    assert "is the same in all of them" in sentence and "tasks.py" in sentence
    split = code_changes(commits, tmp_path)
    assert split["changes"][1]["simulation"] == ["src/ratescale/discrete/newmark.py"]
    assert "not one simulation" in code_sentence({"records_per_commit": {},
                                                   "code_changes": split})
    # A docstring, a comment and a blank line change no syntax tree: documentation only.
    solver.write_text('"""The solver."""\n\n# why\na = 1\nb = 2\n')
    git("commit", "-q", "-am", "docs")
    documented = code_changes([commits[2], git("rev-parse", "--short=12", "HEAD")], tmp_path)
    assert documented["changes"][0]["simulation"] == []
    assert documented["changes"][0]["documentation"] == ["src/ratescale/discrete/newmark.py"]
    assert "docstrings and comments only" in code_sentence({"records_per_commit": {},
                                                             "code_changes": documented})
    # Nothing to compare, or nothing git can compare: said, not guessed.
    assert code_changes(commits[:1], tmp_path) == {"unchecked": "one commit"}
    assert "unchecked" in code_changes([commits[0], commits[1] + "-dirty"], tmp_path)
    assert "unchecked" in code_changes([commits[0], "0" * 12], tmp_path)


def test_the_localisation_scalars_are_record_writing_not_simulation(tmp_path, git):
    """discrete/localisation.py (report/localisation.py before it moved) computes a record's
    localisation scalars: a change there, or the move, splits no simulation."""
    old = tmp_path / "src/ratescale/report/localisation.py"
    new = tmp_path / "src/ratescale/discrete/localisation.py"
    old.parent.mkdir(parents=True)
    new.parent.mkdir(parents=True)
    old.write_text("a = 1\n")
    commits = []
    for step in ("start", "move", "change"):
        if step == "move":
            old.rename(new)
        elif step == "change":
            new.write_text("a = 2\n")
        git("add", "-A")
        git("commit", "-q", "-m", step)
        commits.append(git("rev-parse", "--short=12", "HEAD"))
    changes = code_changes(commits, tmp_path)["changes"]
    assert [c["simulation"] for c in changes] == [[], []]
    assert all(c["record"] for c in changes)
    assert "is the same in all of them" in code_sentence({"records_per_commit": {},
                                                          "code_changes": {"changes": changes}})


def test_ml_std_errors_are_in_units_of_the_sample_std_standard_error():
    """(ML std − sample std) / SE with SE = s/√(2(n−1)), the normal-theory standard error of a
    sample std: a prediction 2 SE above reads +2, one equal to the sample std reads 0."""
    from ratescale.study.model_verdicts import _ml_std_errors

    s, n = 10e6, 9
    se = s / np.sqrt(2 * (n - 1))
    report = {"rates": [{"points": [{"std_pa": s, "std_se_pa": se, "count": n}] * 2}],
              "maximum_likelihood": {"agreement": [{"predicted_std_pa": [s + 2 * se, s]}]}}
    report["rates"][0]["rate_per_s"] = 1.0
    report["rates"][0]["points"] = [dict(p, size_m=d) for p, d in
                                    zip(report["rates"][0]["points"], (50e-6, 100e-6))]
    np.testing.assert_allclose(_ml_std_errors(report), [2.0, 0.0], atol=1e-12)
    assert _ml_std_errors({"rates": []}).size == 0
    # A cell of equal strengths (std 0, SE 0) has no error in SE units: left out, no raise.
    report["rates"][0]["points"][1] = dict(report["rates"][0]["points"][1], std_pa=0.0,
                                           std_se_pa=0.0)
    np.testing.assert_allclose(_ml_std_errors(report), [2.0], atol=1e-12)
