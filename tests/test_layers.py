"""The import graph of rmm, read from the source with `ast` (function-level imports included),
against the layer order of the README's design section.

Fails on (1) an import cycle between modules, (2) an import from a later layer into an earlier
one, (3) an import of another package's private name (`_x`, or a name reached through a private
module) in src/rmm, bench/ or scripts/. Tests may reach into internals (they test them); bench and
scripts see rmm as a user does. Also (4): every tests/, bench/ or scripts/ path that src/rmm names
exists. The checks are plain functions over `Import` records, so the tests at the bottom feed them
synthetic graphs and watch them fail.
"""

from __future__ import annotations

import ast
import re
from dataclasses import dataclass
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
SRC = ROOT / "src"

# The layers, bottom first: a module may import from its own layer and the layers before it.
# The ground floor holds what every layer may use (errors, constants, settings, number formats,
# atomic files); rmm.cli is the top, and nothing imports rmm.api (the library's front door).
LAYERS = [
    ("rmm", "rmm.errors", "rmm.constants", "rmm.config", "rmm.fmt", "rmm.fsutil",
     "rmm.procs"),
    ("rmm.cdm",),
    ("rmm.geometry",),
    ("rmm.risk",),
    ("rmm.maneuver",),
    ("rmm.assess",),
    ("rmm.report",),
    ("rmm.pipeline",),
    ("rmm.api",),
    ("rmm.cli", "rmm.__main__"),
]


@dataclass(frozen=True)
class Import:
    importer: str  # module name, e.g. "rmm.assess.steps2d"
    target: str  # the module imported (a package's __init__ is the package name)
    name: str | None  # the name taken from it (`from target import name`), None for `import`
    line: int
    local: bool  # inside a function or class body


def module_name(path: Path, root: Path) -> str:
    parts = list(path.relative_to(root).with_suffix("").parts)
    if parts[-1] == "__init__":
        parts.pop()
    return ".".join(parts)


def source_modules(root: Path = SRC) -> dict[str, Path]:
    return {module_name(p, root): p for p in sorted(root.rglob("*.py"))}


def imports_of(module: str, path: Path, modules: dict[str, Path]) -> list[Import]:
    """Every `rmm` import of one file, at any depth. `from P import x` is an edge to module P.x
    when that is a module of rmm, else to P."""
    tree = ast.parse(path.read_text(encoding="utf-8"), str(path))
    package = module if path.name == "__init__.py" else module.rpartition(".")[0]
    top = {id(n) for n in tree.body}
    out = []
    for node in ast.walk(tree):
        local = id(node) not in top and not _under_type_checking(node, tree)
        if isinstance(node, ast.Import):
            out += [Import(module, a.name, None, node.lineno, local)
                    for a in node.names if a.name.split(".")[0] == "rmm"]
        elif isinstance(node, ast.ImportFrom):
            base = node.module or ""
            if node.level:
                up = package.split(".")[: len(package.split(".")) - node.level + 1]
                base = ".".join(up + ([node.module] if node.module else []))
            if base.split(".")[0] != "rmm":
                continue
            for a in node.names:
                sub = f"{base}.{a.name}"
                if sub in modules:
                    out.append(Import(module, sub, None, node.lineno, local))
                else:
                    out.append(Import(module, base, a.name, node.lineno, local))
    return out


def _under_type_checking(node, tree) -> bool:
    for n in tree.body:
        if (isinstance(n, ast.If) and isinstance(n.test, ast.Name) and n.test.id == "TYPE_CHECKING"
                and any(c is node for s in n.body for c in ast.walk(s))):
            return True
    return False


def import_graph(root: Path = SRC) -> list[Import]:
    modules = source_modules(root)
    return [i for m, p in modules.items() for i in imports_of(m, p, modules)]


def layer_of(module: str, layers=LAYERS) -> int:
    """Index of the layer holding `module` (the longest listed prefix)."""
    best = None
    for k, names in enumerate(layers):
        for n in names:
            if (module == n or module.startswith(n + ".")) and (best is None or len(n) > best[1]):
                best = (k, len(n))
    if best is None:
        raise AssertionError(f"{module} is in no layer of test_layers.LAYERS: add it")
    return best[0]


def upward_edges(graph: list[Import], layers=LAYERS) -> list[str]:
    return [f"{i.importer}:{i.line} imports {i.target} (layer {layer_of(i.target, layers)} "
            f"above layer {layer_of(i.importer, layers)})"
            for i in graph if layer_of(i.target, layers) > layer_of(i.importer, layers)]


def cycles(graph: list[Import]) -> list[list[str]]:
    """The strongly connected components of more than one module (Tarjan's algorithm)."""
    edges: dict[str, set[str]] = {}
    for i in graph:
        if i.target != i.importer:
            edges.setdefault(i.importer, set()).add(i.target)
    index, low, stack, on, out = {}, {}, [], set(), []

    def visit(v: str) -> None:
        index[v] = low[v] = len(index)
        stack.append(v)
        on.add(v)
        for w in sorted(edges.get(v, ())):
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in on:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            comp = []
            while True:
                w = stack.pop()
                on.discard(w)
                comp.append(w)
                if w == v:
                    break
            if len(comp) > 1:
                out.append(sorted(comp))

    for v in sorted(edges):
        if v not in index:
            visit(v)
    return out


def _package(module: str, modules: dict[str, Path] | None) -> str:
    if modules is not None and module in modules and modules[module].name == "__init__.py":
        return module
    return module.rpartition(".")[0]


def private_imports(graph: list[Import], modules: dict[str, Path] | None = None) -> list[str]:
    """Imports of a private name (`_x`, or anything inside a private module `_m`) from outside
    the package that holds it (its subpackages count as inside)."""
    bad = []
    for i in graph:
        parts = i.target.split(".") + ([i.name] if i.name else [])
        for k, part in enumerate(parts):
            if part.startswith("_") and not (part.startswith("__") and part.endswith("__")):
                holder = ".".join(parts[:k])  # the package or module that holds the private name
                home = holder if (modules is None or holder not in modules
                                  or modules[holder].name == "__init__.py") \
                    else holder.rpartition(".")[0]
                own = _package(i.importer, modules)
                if not (own == home or own.startswith(home + ".")):
                    bad.append(f"{i.importer}:{i.line} takes {'.'.join(parts[:k + 1])}, private "
                               f"to {home}")
                break
    return bad


def outside_imports(folder: Path) -> list[Import]:
    """The rmm imports of the scripts in bench/ or scripts/ (each file is its own importer)."""
    modules = source_modules()
    out = []
    for p in sorted(folder.glob("*.py")):
        out += imports_of(f"{folder.name}.{p.stem}", p, modules)
    return out


# --------------------------------------------------------------------------- the checks on rmm


def test_no_import_cycle():
    assert cycles(import_graph()) == []


def test_imports_only_go_down_the_layers():
    assert upward_edges(import_graph()) == []


def test_every_module_is_in_a_layer():
    for m in source_modules():
        layer_of(m)


def test_no_private_name_crosses_a_package():
    assert private_imports(import_graph(), source_modules()) == []


# Benchmarks that measure a module's internals on purpose, excepted by name (as the compiled-vs-
# pure twin tests are in tests/): they time what a public call hides.
INTERNALS_BENCHES = {
    "bench.pc2d": "times each of pc2d's series orders and its quadrature class on its own",
    "bench.maxpc": "times maxpc's maximiser against the old grid search, on pc2d's prepared cases",
}


@pytest.mark.parametrize("folder", ["bench", "scripts"])
def test_bench_and_scripts_use_public_names_only(folder):
    graph = outside_imports(ROOT / folder)
    private = {i.importer for i in graph
               if any(p.startswith("_") and not p.startswith("__")
                      for p in i.target.split(".") + [i.name or ""])}
    named = {m for m in INTERNALS_BENCHES if m.startswith(folder + ".")}
    assert private == named  # a new private import fails, and so does a stale exception


def test_bench_imports_no_test_module_and_tests_import_no_bench():
    """bench/ reaches tests/ only through tests/support; nothing in tests/ loads bench/."""
    for p in sorted((ROOT / "bench").glob("*.py")):
        for m in re.finditer(r"^\s*(?:from|import) ([\w.]+)", p.read_text(encoding="utf-8"), re.M):
            assert not m.group(1).startswith(("test_", "tests", "conftest")), \
                f"bench/{p.name} imports {m.group(1)}"
    for p in sorted((ROOT / "tests").rglob("*.py")):
        if p.name == "test_layers.py":
            continue
        text = p.read_text(encoding="utf-8")
        assert not re.search(r"""["']bench["']|["']bench/|^\s*from bench\b|^\s*import bench\b""",
                             text, re.M), f"{p.relative_to(ROOT)} loads bench/"


def test_the_report_is_a_sink():
    """rmm.report draws and writes what it is given: it imports no CDM reader, no assessment
    step, no maneuver planner and no Pc method, only the drawing maths of its figures (the
    covariance ellipse's axes, the small-HBR contour field) and, for type hints only, the shape
    of the maneuver products."""
    allowed = {"rmm.geometry.encounter", "rmm.risk.maxpc"}
    bad = [f"{i.importer}:{i.line} {i.target}" for i in import_graph()
           if i.importer.startswith("rmm.report") and layer_of(i.target) > 0
           and not i.target.startswith("rmm.report") and i.target not in allowed
           and not (i.target == "rmm.assess.products" and i.name == "ManeuverProducts")]
    assert bad == []


def test_paths_named_in_src_exist():
    """A file of tests/, bench/ or scripts/ that a docstring or comment of src/rmm names exists
    (no references to files that are gone)."""
    missing = []
    for p in sorted((SRC / "rmm").rglob("*.py")):
        for m in re.finditer(r"\b((?:tests|bench|scripts)/[\w/.-]*\w\.(?:py|json|md|kvn|xml))",
                             p.read_text(encoding="utf-8")):
            if not (ROOT / m.group(1)).exists():
                missing.append(f"{p.relative_to(ROOT)}: {m.group(1)}")
    assert missing == []


# --------------------------------------------------------------------------- the checks can fail


def _edge(a: str, b: str, name: str | None = None) -> Import:
    return Import(a, b, name, 1, False)


def test_a_synthetic_upward_edge_is_found():
    graph = import_graph() + [_edge("rmm.risk.pc2d", "rmm.assess.steps2d")]
    assert upward_edges(graph) == [
        "rmm.risk.pc2d:1 imports rmm.assess.steps2d (layer 5 above layer 3)"]


def test_a_synthetic_cycle_is_found_even_through_a_function_level_import():
    graph = [_edge("rmm.cdm.model", "rmm.cdm.keywords"),
             Import("rmm.cdm.keywords", "rmm.cdm.builder", None, 7, True),
             _edge("rmm.cdm.builder", "rmm.cdm.model"), _edge("rmm.cdm.builder", "rmm.errors")]
    assert cycles(graph) == [["rmm.cdm.builder", "rmm.cdm.keywords", "rmm.cdm.model"]]


def test_a_synthetic_private_import_across_packages_is_found():
    modules = source_modules()
    graph = [_edge("rmm.maneuver.gsoc", "rmm.assess.steps2d", "_assess_chunk"),
             _edge("rmm.risk.maxpc", "rmm.risk.pc2d", "_gl"),  # same package: allowed
             _edge("rmm.risk.nc3d.params", "rmm.risk._ndtr", "erfcinv"),  # subpackage: allowed
             _edge("rmm.assess.steps3d", "rmm.risk._ndtr", "erfcinv")]
    assert private_imports(graph, modules) == [
        "rmm.maneuver.gsoc:1 takes rmm.assess.steps2d._assess_chunk, private to rmm.assess",
        "rmm.assess.steps3d:1 takes rmm.risk._ndtr, private to rmm.risk"]


def test_the_parser_sees_function_level_and_relative_imports(tmp_path: Path):
    pkg = tmp_path / "rmm" / "risk"
    pkg.mkdir(parents=True)
    (tmp_path / "rmm" / "__init__.py").write_text("")
    (pkg / "__init__.py").write_text("")
    (pkg / "a.py").write_text("def f():\n    from rmm.assess import steps2d\n    from . import b\n")
    (pkg / "b.py").write_text("from .a import f\n")
    modules = source_modules(tmp_path)
    got = {(i.importer, i.target, i.name, i.local)
           for m, p in modules.items() for i in imports_of(m, p, modules)}
    assert got == {("rmm.risk.a", "rmm.assess", "steps2d", True),
                   ("rmm.risk.a", "rmm.risk.b", None, True),
                   ("rmm.risk.b", "rmm.risk.a", "f", False)}
