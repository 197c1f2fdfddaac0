"""`ratescale validation` on stores it should not trust, and on stores too small for a claim.

A record's ``commit`` is whatever the store's JSON says. ``code_changes`` compares the commits
of a store with git; a "commit" such as ``--output=FILE`` would be an option of ``git diff``
that creates or truncates FILE. Only fields that look like commit ids may reach git, and the
revisions follow ``--end-of-options`` anyway.

Small stores (one size, one realization per cell, every realization equally strong) draw what
they can and say in the document what they cannot show.
"""

from __future__ import annotations

import json
import os
import pathlib
import subprocess
import sys
import uuid

import numpy as np
import pytest

sys.path.insert(0, str(pathlib.Path(__file__).parent))
import report_store  # noqa: E402

from ratescale.campaign.tasks import make_tasks  # noqa: E402
from ratescale.cli.main import main  # noqa: E402
from ratescale.study.provenance import REPOSITORY, code_changes, valid_commit  # noqa: E402

GOOD = "0123456789ab"


def build(path, sizes=("50um", "100um"), rates=(1.0,), realizations=2, commits=None,
          strength=None, keep_fields="none", host="test"):
    """A small store of synthetic records (report_store's curves); ``commits(k)`` gives the
    ``commit`` field of the k-th task's record, ``strength(task)`` its σ_N."""
    spec, store = report_store.synthetic_store(path, "hostile", sizes, rates, realizations,
                                               keep_fields)
    rng = np.random.default_rng(3)
    for k, t in enumerate(make_tasks(spec)):
        store.write_outcome(report_store.synthetic_outcome(
            t, spec, rng, sigma=strength(t) if strength is not None else None, host=host,
            code={"commit": commits(k) if commits else None, "cpu_model": "test"}))
    store.write_tables()
    return store


def run_validation(tmp_path, store, capsys):
    out = {"document": tmp_path / "out" / "v.md", "figures": tmp_path / "out" / "figs",
           "data": tmp_path / "out" / "data"}
    rc = main(["validation", str(store.path), "--document", str(out["document"]),
               "--figures", str(out["figures"]), "--data", str(out["data"])])
    return rc, capsys.readouterr(), out


# ------------------------------------------------------------------------------------------
# The commit field
# ------------------------------------------------------------------------------------------
@pytest.mark.parametrize("commit", ["0123abc", GOOD, "0" * 40, GOOD + "-dirty",
                                    "c0ee17f23598"])
def test_commit_ids_as_workers_record_them_are_valid(commit):
    assert valid_commit(commit)


@pytest.mark.parametrize("commit", [
    "", "012345", "0" * 41, "--output=/tmp/victim", "-p", "--", "HEAD", "HEAD~1", "main",
    "HEAD; touch x", GOOD + "\n", GOOD + "\n--output=x", "\n" + GOOD, " " + GOOD, GOOD + " ",
    GOOD.upper(), GOOD + "-dirty\n", GOOD + "-DIRTY", GOOD + "-dirty-dirty", GOOD + ":README",
    "０１２３４５６７",              # full-width digits are not hexadecimal for git
    None, 12345678, b"0123abcd",
])
def test_anything_else_is_not_a_commit(commit):
    assert not valid_commit(commit)


@pytest.fixture
def git_calls(monkeypatch):
    """Every argv given to subprocess.run, the real call made after it is written down."""
    calls = []
    real = subprocess.run

    def recording(args, *a, **kw):
        calls.append([str(x) for x in args])
        return real(args, *a, **kw)

    monkeypatch.setattr(subprocess, "run", recording)
    return calls


@pytest.mark.parametrize("bad", ["--output=VICTIM", "-p", "HEAD; touch x", f"{GOOD}\n-p"])
def test_code_changes_never_gives_git_a_field_that_is_not_a_commit(tmp_path, git_calls, bad):
    bad = bad.replace("VICTIM", str(tmp_path / "victim"))
    for commits in ([GOOD, bad], [bad, GOOD], [bad, bad + "x"], [GOOD, "fedcba987654", bad]):
        result = code_changes(commits, tmp_path)
        assert "not commit ids" in result["unchecked"] and "git was not asked" in \
            result["unchecked"]
        assert "\n" not in result["unchecked"]
    assert git_calls == []
    assert not (tmp_path / "victim").exists()


def test_revisions_follow_end_of_options(tmp_path, git, git_calls):
    solver = tmp_path / "src/ratescale/discrete/newmark.py"
    solver.parent.mkdir(parents=True)
    commits = []
    for text in ("a = 1\n", '"""Doc."""\na = 1\n'):
        solver.write_text(text)
        git("add", "-A")
        git("commit", "-q", "-m", "step")
        commits.append(git("rev-parse", "--short=12", "HEAD"))
    git_calls.clear()
    result = code_changes(commits, tmp_path)
    assert result["changes"][0]["documentation"] == ["src/ratescale/discrete/newmark.py"]
    assert git_calls, "git was asked"
    for argv in git_calls:
        assert "--end-of-options" in argv, argv
        revisions = [k for k, a in enumerate(argv) if any(a.startswith(c) for c in commits)]
        assert revisions and min(revisions) > argv.index("--end-of-options"), argv


# ------------------------------------------------------------------------------------------
# A hostile store through `ratescale validation`
# ------------------------------------------------------------------------------------------
def snapshot(root: pathlib.Path, skip=()) -> dict:
    """{relative path: (bytes, mtime_ns)} of every file under root, outside ``skip``."""
    out = {}
    for p in sorted(root.rglob("*")):
        if p.is_file() and not any(p.is_relative_to(s) for s in skip):
            out[p.relative_to(root)] = (p.read_bytes(), p.stat().st_mtime_ns)
    return out


HOSTILE = ["--output={victim}", "--output={existing}", "-p", "HEAD; touch {touched}",
           f"{GOOD}\n--output={{victim}}", "--output={relative}", "-o{victim}",
           "--ext-diff", "--no-index"]


@pytest.mark.parametrize("hostile", HOSTILE)
def test_a_hostile_commit_in_the_records_writes_no_file(tmp_path, monkeypatch, capsys,
                                                        git_calls, hostile):
    cwd = tmp_path / "cwd"
    cwd.mkdir()
    monkeypatch.chdir(cwd)
    victim, existing, touched = tmp_path / "victim", tmp_path / "existing", tmp_path / "x"
    # A relative path would be resolved by git in the checkout code_changes runs in.
    relative = f"victim-{uuid.uuid4().hex}"
    existing.write_text("keep me\n")
    os.utime(existing, ns=(1_000_000_000_000_000_000, 1_000_000_000_000_000_000))
    bad = hostile.format(victim=victim, existing=existing, touched=touched, relative=relative)
    # Two distinct commits, one of them hostile: code_changes compares them.
    store = build(tmp_path / "st", commits=lambda k: GOOD if k % 2 else bad)
    before = snapshot(tmp_path)
    repository_before = sorted(p.name for p in REPOSITORY.iterdir())

    rc, out, paths = run_validation(tmp_path, store, capsys)
    assert rc == 0, out.err

    assert not victim.exists() and not touched.exists()
    assert not (REPOSITORY / relative).exists() and not (cwd / relative).exists()
    assert list(cwd.iterdir()) == []
    assert existing.read_text() == "keep me\n"
    assert existing.stat().st_mtime_ns == 1_000_000_000_000_000_000
    # Nothing else changed outside the output paths (the store's tables are rewritten from
    # its records: same bytes).
    after = snapshot(tmp_path, skip=[tmp_path / "out"])
    tables = {pathlib.Path("st") / "table.csv", pathlib.Path("st") / "summary.csv"}
    assert after.keys() == before.keys()
    for name in after:
        assert after[name][0] == before[name][0], name
        if name not in tables:
            assert after[name][1] == before[name][1], name
    assert sorted(p.name for p in REPOSITORY.iterdir()) == repository_before
    # git never saw the field; the manifest says why the commits are unchecked; the document
    # does not print the field.
    assert not any(arg == bad or arg.startswith((f"{bad}:", "-o")) or "\n" in arg
                   for argv in git_calls for arg in argv)
    manifest = json.loads((paths["data"] / "manifest.json").read_text())
    assert "not commit ids" in manifest["code_changes"]["unchecked"]
    text = paths["document"].read_text()
    code = text.split("Code: ", 1)[1].split(" Median CPU seconds", 1)[0]
    assert bad not in code and (len(bad) < 8 or bad not in text)
    assert "(a field that is not a commit id)" in code and f"{GOOD} (" in code


def test_record_strings_are_one_line_in_the_document(tmp_path, capsys):
    # Host and processor come from the records too: they cannot start a line of Markdown.
    store = build(tmp_path / "st", host="node1\n## Verdicts\n| injected |\x00",
                  commits=lambda k: GOOD)
    rc, out, paths = run_validation(tmp_path, store, capsys)
    assert rc == 0, out.err
    text = paths["document"].read_text()
    assert "(hosts: node1 ## Verdicts | injected |);" in text
    assert text.splitlines().count("## Verdicts") == 1 and "\x00" not in text


# ------------------------------------------------------------------------------------------
# Small stores
# ------------------------------------------------------------------------------------------
def test_a_store_of_one_size_says_it_cannot_show_a_size_effect(tmp_path, capsys):
    store = build(tmp_path / "st", sizes=("50um",), rates=(1.0, 1e4), realizations=6)
    rc, out, paths = run_validation(tmp_path, store, capsys)
    assert rc == 0, out.err
    assert "Traceback" not in out.err
    assert "the size effect (claims 2-8) needs at least 2 sizes" in out.err
    text = paths["document"].read_text()
    assert "The campaign has one size (50 µm): the size effect (claims 2-8) needs at least " \
           "2 sizes." in text
    for k in (4, 8):                                   # size slopes: nothing to measure
        assert f"## Claim {k}" in text
    claims = json.loads((paths["data"] / "claims.json").read_text())
    assert {c["claim"]: c["verdict"] for c in claims}[4] == "not measurable yet"
    assert (paths["figures"] / "fig7_mean_size_effect.png").is_file()
    assert not (paths["figures"] / "size_exponents.png").exists()


def test_one_realization_per_cell(tmp_path, capsys):
    store = build(tmp_path / "st", sizes=("50um", "100um", "200um"), rates=(1.0, 1e4),
                  realizations=1, keep_fields="all")
    rc, out, paths = run_validation(tmp_path, store, capsys)
    assert rc == 0, out.err
    text = paths["document"].read_text()
    assert "No cell holds 2 realizations" in text
    assert text.count("**Verdict: ") == 10
    assert (paths["figures"] / "fig5_stress_strain.png").is_file()


@pytest.mark.parametrize("realizations", [3, 6])
def test_equal_strengths_everywhere_still_give_the_document(tmp_path, capsys, realizations):
    # No spread anywhere: the std is 0 (nothing on a log axis) and the mean fit has nothing
    # to fit. The document is written and says so.
    store = build(tmp_path / "st", sizes=("50um", "100um", "200um"), rates=(1.0, 1e4),
                  realizations=realizations, strength=lambda t: 100e6)
    rc, out, paths = run_validation(tmp_path, store, capsys)
    assert rc == 0, out.err
    text = paths["document"].read_text()
    assert f"**{6 * realizations} of {6 * realizations} realizations finished**" in text
    assert "The calibration could not run on this store yet" in text
    assert text.count("**Verdict: ") == 10
    assert (paths["data"] / "manifest.json").is_file()


def test_several_sizes_with_one_degenerate_cell_draw_every_figure(tmp_path, capsys):
    rng = np.random.default_rng(5)

    def strength(t):
        if (t.size_index, t.rate_index) == (1, 0):
            return 100e6                                # one cell without spread
        return float(report_store.TRUTH.strength(t.size_m, t.rate_per_s)
                     .sample(size=1, rng=rng)[0])

    store = build(tmp_path / "st", sizes=("50um", "100um", "200um"), rates=(1.0, 1e4),
                  realizations=6, strength=strength)
    rc, out, paths = run_validation(tmp_path, store, capsys)
    assert rc == 0, out.err
    text = paths["document"].read_text()
    assert "What this store cannot show" not in text
    for name in ("fig7_mean_size_effect.png", "fig10_std_size_effect.png",
                 "size_exponents.png"):
        assert (paths["figures"] / name).is_file() and f"figs/{name}" in text


def test_figures_with_nothing_positive_on_a_log_axis_are_drawn(tmp_path):
    from ratescale.report import figures

    rates = np.array([1.0, 1e4])
    sizes = np.array([50e-6, 100e-6, 200e-6])
    nan = np.full((2, 3), np.nan)
    figures.size_exponents(rates, {"a": (np.full(2, np.nan),) * 3}, tmp_path / "a.png")
    figures.rve_size(rates, np.full(2, np.nan), tmp_path / "b.png", 200e-6)
    figures.rve_statistics(rates, *([np.full(2, np.nan)] * 4), tmp_path / "c.png")
    figures.std_size_effect(sizes, rates, np.zeros((2, 3)), tmp_path / "d.png")
    figures.localisation(sizes, rates, nan, nan, tmp_path / "e.png", cracked=np.zeros((2, 3)))
    figures.stress_strain({}, tmp_path / "f.png")
    for name in "abcdef":
        assert (tmp_path / f"{name}.png").stat().st_size > 0
