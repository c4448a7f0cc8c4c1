"""The packages' layout: data flows down, no module imports one that (directly or not) imports it back.

Every import counts, at module level or inside a function (a function-level import hides a circle, it does not
remove it). ``from pkg import sub`` counts as an import of ``pkg.sub``, not of ``pkg`` (a package is always loaded
before its modules). Version 0.1 keeps no forwarding of moved names (module ``__getattr__`` shims).
"""

from __future__ import annotations

import ast
from pathlib import Path

import networkx as nx
import pytest

ROOT = Path(__file__).resolve().parents[1]


def _module_name(path: Path) -> str:
    parts = path.relative_to(ROOT).with_suffix("").parts
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


def _imports(tree: ast.Module, module: str, is_package: bool, known: set[str]) -> set[str]:
    """The project modules that ``module`` imports anywhere."""
    found: set[str] = set()
    package = module if is_package else module.rpartition(".")[0]
    for node in tree.body:
        for child in ast.walk(node):
            if isinstance(child, ast.Import):
                found |= {alias.name for alias in child.names}
            elif isinstance(child, ast.ImportFrom):
                base = child.module or ""
                if child.level:
                    parts = package.split(".")[: len(package.split(".")) - child.level + 1]
                    base = ".".join(parts + ([base] if base else []))
                submodules = {f"{base}.{alias.name}" for alias in child.names} & known
                found |= submodules or {base}
    return found & known


def import_graph(package: str) -> nx.DiGraph:
    files = sorted((ROOT / package).rglob("*.py"))
    modules = {_module_name(p): p for p in files}
    graph = nx.DiGraph()
    graph.add_nodes_from(modules)
    for name, path in modules.items():
        tree = ast.parse(path.read_text())
        for target in _imports(tree, name, path.name == "__init__.py", set(modules)):
            if target != name:
                graph.add_edge(name, target)
    return graph


@pytest.mark.parametrize("package", ["alignability", "gama"])
def test_no_import_circle(package: str):
    graph = import_graph(package)
    assert graph.number_of_edges() > graph.number_of_nodes() / 2  # the walk does find the imports
    cycles = list(nx.simple_cycles(graph))
    assert not cycles, f"import circles in {package}: {cycles}"


def test_the_check_sees_a_circle(tmp_path: Path):
    """The walk on a made-up circle: a imports b, b imports a in a function."""
    graph = nx.DiGraph()
    modules = {"pkg.a": "from pkg import b\n", "pkg.b": "def f():\n    import pkg.a\n"}
    for name, text in modules.items():
        for target in _imports(ast.parse(text), name, False, set(modules)):
            graph.add_edge(name, target)
    assert list(nx.simple_cycles(graph))


def test_alignability_never_imports_gama():
    graph = import_graph("alignability")
    for path in (ROOT / "alignability").rglob("*.py"):
        assert "import gama" not in path.read_text() and "from gama" not in path.read_text(), path
    assert graph.number_of_nodes() > 5


@pytest.mark.parametrize("package", ["alignability", "gama"])
def test_no_module_forwards_moved_names(package: str):
    """No ``__getattr__`` shim: the one module-level ``__getattr__`` left is ``gama``'s lazy ``gama.Alignment``
    (it keeps ``import gama`` free of torch), which forwards nothing that moved."""
    shims = [
        path.relative_to(ROOT).as_posix()
        for path in (ROOT / package).rglob("*.py")
        for node in ast.parse(path.read_text()).body
        if isinstance(node, ast.FunctionDef) and node.name == "__getattr__"
    ]
    assert shims == (["gama/__init__.py"] if package == "gama" else []), shims


@pytest.mark.parametrize("package", ["alignability", "gama"])
def test_no_module_holds_more_than_one_idea_by_length(package: str):
    """The line count a module of one idea stays under (450): longer ones were split along their ideas."""
    lengths = {
        path.relative_to(ROOT).as_posix(): len(path.read_text().splitlines()) for path in (ROOT / package).rglob("*.py")
    }
    assert len(lengths) > 20 and max(lengths.values()) > 300  # the walk finds the modules
    assert not {name: n for name, n in lengths.items() if n > 450}


def test_no_file_holds_a_merge_conflict_marker():
    import subprocess

    files = subprocess.run(["git", "ls-files"], cwd=ROOT, capture_output=True, text=True, check=False).stdout.split()
    texts = [
        ROOT / f for f in files if f.endswith((".py", ".md", ".toml", ".csv", ".sh", ".json")) and (ROOT / f).is_file()
    ]
    if not texts:  # not a git checkout (an sdist): walk the tree instead
        texts = [p for p in ROOT.rglob("*") if p.suffix in (".py", ".md", ".toml") and ".git" not in p.parts]
    marked = [
        str(p)
        for p in texts
        if any(line.startswith(("<<<<<<< ", ">>>>>>> ")) for line in p.read_text(errors="replace").splitlines())
    ]
    assert len(texts) > 50 and not marked, marked


def test_a_pair_object_goes_where_a_name_does(tmp_path):
    """Below the command line a resolved Pair is passed on; every function that took a name takes it too."""
    from gama.config import GamaConfig
    from gama.datasets import episodes_for_transitions, load_task_set, make_task_set
    from gama.domains import get_pair

    pair = get_pair("pen-pen")
    assert get_pair(pair) is pair and pair.domains == (get_pair("pen-pen").domains)
    assert GamaConfig.for_pair(pair) == GamaConfig.for_pair("pen-pen")
    assert episodes_for_transitions(pair) == episodes_for_transitions("pen-pen")
    made = make_task_set(pair, n_tasks=1, episodes=1, target_episodes=0, root=tmp_path, progress=False)
    loaded = load_task_set(pair, root=tmp_path)
    assert made.pair == loaded.pair == "pen-pen" and loaded.spec is pair
