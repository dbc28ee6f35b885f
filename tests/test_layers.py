"""The package's structure: folders as layers (import-linter's contract in pyproject.toml), no
import cycle between modules, and no module using another module's underscore names."""

import ast
import subprocess
import sys
from pathlib import Path

import grimp
import pytest

ROOT = Path(__file__).resolve().parents[1]
SRC = ROOT / "src" / "hopperlab"


def test_the_layer_contracts_hold():
    # in its own process: import-linter configures logging with dictConfig, which disables
    # every logger that already exists in the process running it
    run = subprocess.run([str(Path(sys.executable).with_name("lint-imports")),
                          str(ROOT / "pyproject.toml"), "--no-cache"],
                         capture_output=True, text=True, cwd=ROOT)
    assert run.returncode == 0, run.stdout + run.stderr


def _cycles(graph) -> list[list[str]]:
    """Strongly connected components with more than one module (Tarjan's algorithm)."""
    index, low, on, stack, out = {}, {}, set(), [], []
    counter = [0]

    def visit(v):
        index[v] = low[v] = counter[0]
        counter[0] += 1
        stack.append(v)
        on.add(v)
        for w in graph.find_modules_directly_imported_by(v):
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

    for m in sorted(graph.modules):
        if m not in index:
            visit(m)
    return out


def test_no_import_cycle():
    graph = grimp.build_graph("hopperlab", cache_dir=None)  # every import, those inside functions too
    assert len(graph.modules) > 40
    assert _cycles(graph) == []


def test_the_cycle_finder_finds_a_cycle():
    """The check above can fail: a graph with a planted cycle has one component."""
    graph = grimp.ImportGraph()
    for a, b in (("p.a", "p.b"), ("p.b", "p.c"), ("p.c", "p.a"), ("p.c", "p.d")):
        graph.add_import(importer=a, imported=b)
    assert _cycles(graph) == [["p.a", "p.b", "p.c"]]


def _private_uses(path: Path) -> list[str]:
    """Underscore names a module takes from another hopperlab module: imported by name, or
    read as an attribute of a module it imported."""
    tree = ast.parse(path.read_text())
    found, modules = [], set()
    for node in ast.walk(tree):
        if isinstance(node, ast.ImportFrom) and (node.level or (node.module or "").startswith(
                "hopperlab")):
            for al in node.names:  # a dunder (__version__) is public, not private
                if al.name.startswith("_") and not al.name.startswith("__"):
                    found.append(f"{path.name}:{node.lineno} imports {al.name}")
                modules.add(al.asname or al.name)  # a module, when it is one
        elif isinstance(node, ast.Import):
            modules.update(al.asname or al.name for al in node.names
                           if al.name.startswith("hopperlab"))
    for node in ast.walk(tree):
        if (isinstance(node, ast.Attribute) and isinstance(node.value, ast.Name)
                and node.value.id in modules and node.attr.startswith("_")
                and not node.attr.startswith("__")):
            found.append(f"{path.name}:{node.lineno} reads {node.value.id}.{node.attr}")
    return found


def test_no_module_uses_another_modules_underscore_names():
    found = [use for p in sorted(SRC.rglob("*.py")) for use in _private_uses(p)]
    assert found == []


@pytest.mark.parametrize("text, what", [("from .stride import _buffers\n", "imports _buffers"),
                                        ("from . import stance as st\nst._locate(1)\n",
                                         "reads st._locate")])
def test_the_private_name_finder_finds_one(tmp_path, text, what):
    p = tmp_path / "m.py"
    p.write_text(text)
    assert [u.split(" ", 1)[1] for u in _private_uses(p)] == [what]


def test_every_folder_is_a_package_in_the_contract():
    """A new folder must be a package (setuptools ships it) and a layer of the contract."""
    import tomllib

    layers = tomllib.loads((ROOT / "pyproject.toml").read_text())["tool"]["importlinter"][
        "contracts"][0]["layers"]
    named = {name.strip() for layer in layers for name in layer.split("|")}
    folders = {f"hopperlab.{d.name}" for d in SRC.iterdir()
               if d.is_dir() and d.name != "__pycache__"}
    assert folders == named
    assert all((SRC / name.split(".")[1] / "__init__.py").exists() for name in named)


def test_no_folder_hides_a_public_name():
    """Importing a folder sets it as an attribute of the package: a folder named like a public
    name (``atlas``) would replace the function. Every public name keeps working after every
    module is imported."""
    import importlib
    import pkgutil

    import hopperlab as hl

    folders = {d.name for d in SRC.iterdir() if (d / "__init__.py").exists()}
    assert not folders & set(hl.__all__)
    for m in pkgutil.walk_packages(hl.__path__, "hopperlab."):
        if m.name != "hopperlab.__main__":
            importlib.import_module(m.name)
    assert callable(hl.atlas) and callable(hl.find_gait) and isinstance(hl.PRESETS, dict)
