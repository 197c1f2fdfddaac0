"""Which code computed a store's records: its commits, whether they ran one simulation
(``git diff`` between them, syntax trees compared without docstrings), and the document's
sentence saying so.

A record's ``commit`` is whatever the store's JSON says: only a field that looks like a commit
id (:data:`COMMIT_ID`) reaches git's command line.
"""

from __future__ import annotations

import pathlib
import re


#: The source checkout this module lives in (git history, benchmark results).
REPOSITORY = pathlib.Path(__file__).resolve().parents[3]

#: The source that computes a record's numbers (specimen, field, solver, seeds), and the source
#: that writes it (which summary scalars, how the curves are thinned). Records made by commits
#: that agree on the first are one simulation, whatever else changed between them.
SIMULATION_SOURCES = ("src/ratescale/discrete", "src/ratescale/meso", "src/ratescale/stats",
                      "src/ratescale/campaign/seeds.py")
#: The localisation scalars of a record are computed in ``discrete/localisation.py``, which
#: was ``report/localisation.py`` in the commits of earlier records: both paths are listed, and
#: neither counts as simulation source.
RECORD_SOURCES = ("src/ratescale/campaign/tasks.py", "src/ratescale/discrete/localisation.py",
                  "src/ratescale/report/localisation.py")


def _code_without_docs(source: str) -> str | None:
    """The syntax tree of Python ``source`` without its docstrings, as text (comments are not
    in the tree); None when it does not parse."""
    import ast

    try:
        tree = ast.parse(source)
    except SyntaxError:
        return None
    for node in ast.walk(tree):
        body = getattr(node, "body", None)
        if (isinstance(node, (ast.Module, ast.ClassDef, ast.FunctionDef, ast.AsyncFunctionDef))
                and body and isinstance(body[0], ast.Expr)
                and isinstance(body[0].value, ast.Constant)
                and isinstance(body[0].value.value, str)):
            node.body = body[1:] or [ast.Pass()]
    return ast.dump(tree, include_attributes=False)


#: What a record's ``commit`` may hold: an abbreviated or full hexadecimal object name (the
#: workers write 12 digits, :func:`ratescale.campaign.tasks.code_provenance`) and ``-dirty``
#: when the source differed from it. Anything else (a store written by other means, or edited)
#: is not a commit and never reaches git's command line, where ``--output=FILE`` would be an
#: option that writes a file.
COMMIT_ID = re.compile(r"[0-9a-f]{7,40}(-dirty)?")


def valid_commit(value) -> bool:
    """Whether ``value`` is a commit as records hold it (:data:`COMMIT_ID`)."""
    return isinstance(value, str) and COMMIT_ID.fullmatch(value) is not None


def _commit_text(commit: str) -> str:
    """A record's commit for the document: as is when valid, otherwise a mark (a field that
    is not a commit may hold anything, Markdown or line breaks included)."""
    return commit if valid_commit(commit) else "(a field that is not a commit id)"


def code_changes(commits: list[str], repository: pathlib.Path) -> dict:
    """What differs between the first of ``commits`` and each other one (``git diff``).

    Returns ``{"against": first, "changes": [{"commit", "simulation": [files], "record":
    [files], "documentation": [files]}]}``, or ``{"unchecked": reason}`` when there is nothing
    to compare or git cannot (not a checkout, a commit unknown to it, a ``-dirty`` one, a
    record's field that is not a commit id by :data:`COMMIT_ID`: that one is never given to
    git). Revisions follow ``--end-of-options`` on git's command line as well (git >= 2.24;
    an older git fails the call, which leaves the commits unchecked).
    A Python file whose syntax tree is the same once docstrings are dropped (it differs in
    docstrings, comments or layout only) is listed under "documentation", not as a change of
    the simulation or of the record writing. A record source (:data:`RECORD_SOURCES`) is never
    a simulation source, even inside one of :data:`SIMULATION_SOURCES`' directories.
    """
    import subprocess

    def show(commit: str, path: str) -> str | None:
        done = subprocess.run(["git", "-C", str(repository), "show", "--end-of-options",
                               f"{commit}:{path}"],
                              capture_output=True, text=True, encoding="utf-8",
                              errors="replace", timeout=30)
        return done.stdout if done.returncode == 0 else None

    def same_code(a: str, b: str, path: str) -> bool:
        if not path.endswith(".py"):
            return False
        old, new = show(a, path), show(b, path)
        if old is None or new is None:
            return False
        old, new = _code_without_docs(old), _code_without_docs(new)
        return old is not None and old == new

    commits = [c for c in commits if c]
    invalid = [c for c in commits if not valid_commit(c)]
    if invalid:
        return {"unchecked": f"{len(invalid)} record commit field(s) are not commit ids "
                             f"(e.g. {invalid[0][:40]!r}); git was not asked"}
    if len(commits) < 2:
        return {"unchecked": "one commit"}
    if any(c.endswith("-dirty") for c in commits):
        return {"unchecked": "a record was computed with uncommitted changes"}

    def changed(a: str, b: str, paths) -> list[str]:
        done = subprocess.run(["git", "-C", str(repository), "diff", "--name-only",
                               "--end-of-options", a, b, "--", *paths], capture_output=True,
                              text=True,
                              encoding="utf-8", errors="replace", timeout=30)
        if done.returncode != 0:
            lines = done.stderr.strip().splitlines()
            raise OSError(lines[0] if lines else f"git diff {a} {b} failed")
        return sorted(done.stdout.split())

    first = commits[0]
    simulation = (*SIMULATION_SOURCES, *(f":(exclude){p}" for p in RECORD_SOURCES))
    try:
        changes = []
        for c in commits[1:]:
            entry = {"commit": c, "documentation": []}
            for key, paths in (("simulation", simulation), ("record", RECORD_SOURCES)):
                files = changed(first, c, paths)
                docs = [f for f in files if same_code(first, c, f)]
                entry[key] = [f for f in files if f not in docs]
                entry["documentation"] += docs
            entry["documentation"].sort()
            changes.append(entry)
    except (OSError, subprocess.SubprocessError) as exc:
        return {"unchecked": f"git: {exc}"}
    return {"against": first, "changes": changes}


def code_sentence(manifest: dict) -> str:
    """One sentence on whether the records' commits ran the same simulation."""
    per = manifest.get("records_per_commit", {})
    listed = ", ".join(f"{_commit_text(c)} ({n} records)" for c, n in per.items()) or "?"
    check = manifest.get("code_changes", {})
    if "changes" not in check:
        return f"Code: {listed}."
    sim = sorted({f for ch in check["changes"] for f in ch["simulation"]})
    rec = sorted({f for ch in check["changes"] for f in ch["record"]})
    if sim:
        what = ("the simulation differs between them, in " + ", ".join(f"`{f}`" for f in sim)
                + ": the records are not one simulation")
    else:
        what = ("the simulation source (" + ", ".join(f"`{p}`" for p in SIMULATION_SOURCES)
                + ") is the same in all of them")
        if rec:
            what += ("; what differs is how a record is written (" +
                     ", ".join(f"`{f}`" for f in rec) + ")")
    docs = sorted({f for ch in check["changes"] for f in ch.get("documentation", ())}
                  - set(sim) - set(rec))
    if docs:
        what += ("; " + ", ".join(f"`{f}`" for f in docs) + " differ in docstrings and "
                 "comments only")
    return f"Code: {listed}; {what} (`git diff`, syntax trees compared without docstrings)."
