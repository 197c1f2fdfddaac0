"""The package's imports point down, and no module reaches itself through others.

Every module under ``src/ratescale`` is parsed (not imported) with :mod:`ast`, and every
``import ratescale...`` and ``from ratescale... import ...`` in it counts: at module level, inside
functions and under ``if TYPE_CHECKING:`` alike, since an import deferred into a function hides
a dependency from the reader, not from the design. ``from P import X`` is an arrow to the
module ``P.X`` when there is one, else to ``P``; relative imports are resolved.

The floors, bottom first. A module may import from its own floor and the floors below it,
never from one above (an upward arrow), and no set of modules may import each other in a
circle (a cycle), within a floor included. Floors of the package (``__init__`` is
``ratescale`` itself, the version)::

    _version errors
    units paths
    stats
    meso
    discrete
    campaign
    report
    study
    api
    cli
    __init__

``meso`` sits above ``stats`` because the random field's marginal is the grafted Gauss–Weibull
distribution (``meso.fields`` -> ``stats.grafted``); ``stats`` and ``campaign`` import neither
each other nor anything above ``units``/``paths``, and ``cli.fit`` reads data with both.
``study`` draws ``report``'s figures and ``report`` knows nothing of the study. ``api`` is the
flat public API over all of them, and the package itself (``__init__``) only hands out its
names, on first use.

Floors inside a package, bottom first, ``|`` between floors; ``__init__`` is the package's
own module, on its top floor when not named. A module not named fails the test, so that a new
one gets its place here::

    stats:    asymptotes field_average fit_options grafted likelihood strength_table
              | parameter_space strength_csv weakest_link joint_model | chains_model
              | fit_report model_file uncertainty | fe_export fitted_model prediction
              | fit_result
              | identifiability mean_curve_fit ml_fit | calibrate | holdout | joint_fit
    meso:     _nuclei _polyhedra fields structure | geometry lattice
    discrete: anderson kinematics localisation material memory options pardiso result sums
              | assemble law linsolve loading | network
              | bounds explicit newmark observe stepping | quasistatic | handover stopping
              | simulate
              | realization
    campaign: checks environment frames jobqueue seeds summary | slurm | spec | tasks | store
              | runner | __init__
    report:   figures_meso figures_model figures_sim result_file vtk | figures midplane_maps
              | html
    study:    claims figures markdown provenance statistics | heldout measures model_verdicts
              | data_files document verdicts | validation
    cli:      usage fit mesh predict simulate | campaign root holdout | demo | main
"""

from __future__ import annotations

import ast
import pathlib
import re

SRC = pathlib.Path(__file__).resolve().parents[1] / "src"
PACKAGE = "ratescale"

def modules(src: pathlib.Path = SRC) -> dict[str, pathlib.Path]:
    """Dotted name -> file of every module of the package (a package is its ``__init__``)."""
    out = {}
    for path in sorted((src / PACKAGE).rglob("*.py")):
        parts = list(path.relative_to(src).with_suffix("").parts)
        if parts[-1] == "__init__":
            parts = parts[:-1]
        out[".".join(parts)] = path
    return out


def imports_of(name: str, source: str, known, is_package: bool = False) -> dict[str, int]:
    """The package's modules that the module ``name`` (its text ``source``) imports, each with
    the line of its first import; ``known`` holds every module name."""

    def module_of(dotted: str) -> str | None:
        while dotted and dotted not in known:
            dotted = dotted.rpartition(".")[0]
        return dotted or None

    here = name if is_package else name.rpartition(".")[0]
    found: dict[str, int] = {}
    for node in ast.walk(ast.parse(source)):
        targets: list[str | None] = []
        if isinstance(node, ast.Import):
            targets = [module_of(alias.name) for alias in node.names]
        elif isinstance(node, ast.ImportFrom):
            base = node.module or ""
            if node.level:
                parts = here.split(".")[: len(here.split(".")) - node.level + 1]
                base = ".".join(parts + ([base] if base else []))
            for alias in node.names:
                sub = f"{base}.{alias.name}"
                targets.append(sub if sub in known else module_of(base))
        for target in targets:
            if target and target != name and (target == PACKAGE
                                               or target.startswith(PACKAGE + ".")):
                found.setdefault(target, node.lineno)
    return found


def import_graph(src: pathlib.Path = SRC) -> dict[str, dict[str, int]]:
    """Module -> {imported module: line} over the whole package."""
    files = modules(src)
    return {name: imports_of(name, path.read_text(encoding="utf-8"), files,
                             path.name == "__init__.py")
            for name, path in files.items()}


def floors(doc: str = __doc__) -> tuple[dict[str, int], dict[str, dict[str, int]]]:
    """The floors this docstring states: {package part: floor} and, per package,
    {module: floor}."""
    blocks = re.findall(r"::\n\n((?:    .*\n|\n)+)", doc)
    top = {}
    for level, line in enumerate(line for line in blocks[0].splitlines() if line.strip()):
        top.update({part: level for part in line.split()})
    inside: dict[str, dict[str, int]] = {}
    text = re.sub(r"\n\s+\|", " |", blocks[1])          # continuation lines start with |
    for line in filter(str.strip, text.splitlines()):
        package, _, rest = line.partition(":")
        inside[package.strip()] = {module: level
                                   for level, names in enumerate(rest.split("|"))
                                   for module in names.split()}
    return top, inside


def _part(name: str) -> str:
    """The package part of a module: ``ratescale.campaign.store`` -> ``campaign``."""
    return (name.split(".")[1:] or ["__init__"])[0]


def _place(name: str, top, inside) -> tuple[int, int | None]:
    """(floor of its package part, floor inside the package or None) of a module; a KeyError
    names a module the docstring does not place."""
    part = _part(name)
    if part not in top:
        raise KeyError(f"{name}: no floor for {part!r} in the package's floors")
    if part not in inside:
        return top[part], None
    levels = inside[part]
    module = name.split(".")[2] if name.count(".") >= 2 else "__init__"
    if module in levels:
        return top[part], levels[module]
    if module == "__init__":
        return top[part], max(levels.values()) + 1
    raise KeyError(f"{name}: no floor in the line of {part!r}")


def upward_arrows(graph, top, inside) -> list[str]:
    """Every import from a lower floor to a higher one, and every module without a floor."""
    problems = []
    for name in sorted(graph):
        try:
            here = _place(name, top, inside)
        except KeyError as err:
            problems.append(str(err.args[0]))
            continue
        for target, line in sorted(graph[name].items()):
            if _part(target) != _part(name):
                up = top.get(_part(target), -1) > here[0]
            else:
                try:
                    there = _place(target, top, inside)
                except KeyError:
                    continue                 # reported as the target's own problem
                up = here[1] is not None and there[1] > here[1]
            if up:
                problems.append(f"{name} (line {line}) imports {target}, a higher floor")
    return problems


def cycles(graph) -> list[frozenset]:
    """The strongly connected components of more than one module (Tarjan)."""
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    on_stack: set[str] = set()
    found = []

    def visit(v: str) -> None:
        index[v] = low[v] = len(index)
        stack.append(v)
        on_stack.add(v)
        for w in graph.get(v, ()):
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in on_stack:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            component = set()
            while True:
                w = stack.pop()
                on_stack.discard(w)
                component.add(w)
                if w == v:
                    break
            if len(component) > 1:
                found.append(frozenset(component))

    for v in sorted(graph):
        if v not in index:
            visit(v)
    return found


def test_every_import_points_down():
    top, inside = floors()
    problems = upward_arrows(import_graph(), top, inside)
    assert not problems, "imports against the floors of tests/test_import_graph.py:\n  " + (
        "\n  ".join(problems))


def test_no_module_imports_itself_through_others():
    graph = import_graph()
    found = cycles(graph)
    unknown = found

    def show(component) -> str:
        return "{" + ", ".join(f"{a} -> {b} (line {graph[a][b]})" for a in sorted(component)
                               for b in sorted(graph[a]) if b in component) + "}"

    assert not unknown, "import cycles:\n  " + "\n  ".join(show(c) for c in unknown)


def test_the_graph_sees_imports_inside_functions_and_relative_ones():
    known = {"ratescale", "ratescale.a", "ratescale.a.low", "ratescale.a.high", "ratescale.b"}
    source = ("from ratescale.a import low\n"
              "if False:\n    import ratescale.b\n"
              "def f():\n    from . import high\n    from ratescale.a.low import thing\n")
    assert imports_of("ratescale.a.mid", source, known) == {
        "ratescale.a.low": 1, "ratescale.b": 3, "ratescale.a.high": 5}
    graph = {"x": {"y": 1}, "y": {"z": 1}, "z": {"x": 1}, "w": {"x": 1}}
    assert cycles(graph) == [frozenset({"x", "y", "z"})]


def test_the_floors_are_read_from_the_docstring():
    top, inside = floors()
    assert top["errors"] < top["stats"] < top["meso"] < top["discrete"] < top["campaign"]
    assert top["campaign"] < top["report"] < top["study"] < top["api"] < top["cli"]
    assert top["__init__"] > top["cli"] and top["_version"] == top["errors"]
    assert inside["discrete"]["localisation"] < inside["discrete"]["realization"]
    assert inside["campaign"]["__init__"] > inside["campaign"]["runner"]
    assert inside["stats"]["calibrate"] > inside["stats"]["ml_fit"] > inside["stats"]["likelihood"]
