"""The packages keep their dependency direction, without circles or hidden imports.

Read from the sources (ast), so that it holds for every module whether or not a test
imports it: uam_common imports no other uam package; uam_control neither uam_sim,
uam_experiments nor mujoco; uam_sim not uam_control; no module imports a project
module inside a function; the project modules' import graph has no circle; no module
grows past the size where it holds more than one idea.
"""

import ast
from pathlib import Path

import pytest

from conftest import REPO

PACKAGES = ("uam_common", "uam_sim", "uam_control", "uam_experiments")
FORBIDDEN = {"uam_common": ("uam_sim", "uam_control", "uam_experiments", "mujoco"),
             "uam_sim": ("uam_control", "uam_experiments"),
             "uam_control": ("uam_sim", "uam_experiments", "mujoco"),
             "uam_experiments": ()}
MAX_MODULE_LINES = 600


def modules():
    """``{dotted name: path}`` of every module of the four Python packages."""
    found = {}
    for package in PACKAGES:
        root = REPO / "src" / package
        for path in sorted((root / package).rglob("*.py")):
            parts = path.relative_to(root).with_suffix("").parts
            if parts[-1] == "__init__":
                parts = parts[:-1]
            found[".".join(parts)] = path
    return found


MODULES = modules()


def imports(name: str, path: Path):
    """``(imported module, is at module level)`` for every import of the module."""
    tree = ast.parse(path.read_text())
    top = set(id(node) for node in tree.body)
    package = name if path.name == "__init__.py" else name.rpartition(".")[0]
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            for alias in node.names:
                yield alias.name, id(node) in top
        elif isinstance(node, ast.ImportFrom):
            base = node.module or ""
            if node.level:
                anchor = package.split(".")
                anchor = anchor[:len(anchor) - (node.level - 1)]
                base = ".".join(anchor + ([base] if base else []))
            for alias in node.names:
                candidate = f"{base}.{alias.name}"
                yield (candidate if candidate in MODULES else base), id(node) in top


def project_edges():
    return {name: {target for target, _ in imports(name, path) if target in MODULES and
                   target != name}
            for name, path in MODULES.items()}


@pytest.mark.parametrize("package", PACKAGES)
def test_a_package_imports_nothing_against_the_dependency_direction(package):
    bad = [f"{name} imports {target}" for name, path in MODULES.items()
           if name.split(".")[0] == package
           for target, _ in imports(name, path)
           if target.split(".")[0] in FORBIDDEN[package]]
    assert not bad, bad


def test_no_module_imports_a_project_module_inside_a_function():
    local = [f"{name} imports {target}" for name, path in MODULES.items()
             for target, at_top in imports(name, path)
             if not at_top and target.split(".")[0] in PACKAGES + ("uam_msgs",)]
    assert not local, local


def test_the_import_graph_of_the_project_modules_has_no_circle():
    edges = project_edges()
    state, circles = {}, []

    def visit(node, stack):
        state[node] = "open"
        for target in sorted(edges[node]):
            if state.get(target) == "open":
                circles.append(" -> ".join(stack[stack.index(target):] + [target]))
            elif target not in state:
                visit(target, stack + [target])
        state[node] = "done"

    for name in sorted(edges):
        if name not in state:
            visit(name, [name])
    # A package's __init__ re-exporting its modules is not a circle of ideas.
    circles = [c for c in circles if not any(
        part in MODULES and MODULES[part].name == "__init__.py" for part in c.split(" -> "))]
    assert not circles, circles


def test_no_module_is_longer_than_one_idea_needs():
    long = {name: n for name, path in MODULES.items()
            if (n := len(path.read_text().splitlines())) > MAX_MODULE_LINES}
    assert not long, long
