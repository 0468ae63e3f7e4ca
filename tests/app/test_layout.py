"""The layout is a contract: layers, no import cycles, short functions, heavy imports kept lazy."""

from __future__ import annotations

import ast
import subprocess
import sys
from pathlib import Path

import grimp
import pytest

REPO = Path(__file__).resolve().parents[2]
PACKAGE = REPO / "planner"
#: The layers, top first (the import-linter contract in pyproject.toml says the same).
LAYERS = ("app", "inspection", "post", "motion", "files", "core")
#: Longest function allowed anywhere in the package (lines, decorators and docstring included).
MAX_FUNCTION_LINES = 80


def test_the_package_has_one_folder_per_layer() -> None:
    folders = sorted(p.name for p in PACKAGE.iterdir() if (p / "__init__.py").is_file())
    assert folders == sorted(LAYERS)
    stray = sorted(p.name for p in PACKAGE.glob("*.py") if p.name not in ("__init__.py", "__main__.py"))
    assert stray == [], f"modules outside the layers: {stray}"


def test_import_linter_contract_is_kept() -> None:
    from importlinter import cli

    assert cli.lint_imports(config_filename=str(REPO / "pyproject.toml"), no_cache=True) == 0


def _cycles(graph: grimp.ImportGraph) -> list[list[str]]:
    """Strongly connected components with more than one module (Tarjan, iterative)."""
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    on_stack: set[str] = set()
    found: list[list[str]] = []
    for root in sorted(graph.modules):
        if root in index:
            continue
        work = [(root, iter(sorted(graph.find_modules_directly_imported_by(root))))]
        index[root] = low[root] = len(index)
        stack.append(root)
        on_stack.add(root)
        while work:
            node, children = work[-1]
            child = next(children, None)
            if child is not None:
                if child not in index:
                    index[child] = low[child] = len(index)
                    stack.append(child)
                    on_stack.add(child)
                    work.append((child, iter(sorted(graph.find_modules_directly_imported_by(child)))))
                elif child in on_stack:
                    low[node] = min(low[node], index[child])
                continue
            work.pop()
            if work:
                low[work[-1][0]] = min(low[work[-1][0]], low[node])
            if low[node] == index[node]:
                component = []
                while True:
                    member = stack.pop()
                    on_stack.discard(member)
                    component.append(member)
                    if member == node:
                        break
                if len(component) > 1:
                    found.append(sorted(component))
    return found


def test_no_import_cycles() -> None:
    # counts every import, also those inside functions and under TYPE_CHECKING
    graph = grimp.build_graph("planner")
    assert _cycles(graph) == []


def test_cycle_finder_finds_a_cycle() -> None:
    class Graph:
        modules = frozenset({"a", "b", "c"})

        @staticmethod
        def find_modules_directly_imported_by(m: str) -> set[str]:
            return {"a": {"b"}, "b": {"a", "c"}, "c": set()}[m]

    assert _cycles(Graph()) == [["a", "b"]]


def _long_functions() -> list[str]:
    out = []
    for path in sorted(PACKAGE.rglob("*.py")):
        for node in ast.walk(ast.parse(path.read_text())):
            if isinstance(node, ast.FunctionDef | ast.AsyncFunctionDef):
                first = min([node.lineno, *(d.lineno for d in node.decorator_list)])
                length = node.end_lineno - first + 1
                if length > MAX_FUNCTION_LINES:
                    out.append(f"{path.relative_to(REPO)}:{node.lineno} {node.name} ({length} lines)")
    return out


def test_no_long_functions() -> None:
    assert _long_functions() == []


@pytest.mark.parametrize("code", [
    "from planner.app.registry import run_planner\n"
    "from planner import load_problem\n"
    "r = run_planner(load_problem({room!r}), 'rrt-connect', {{'max_iterations': 5000}})\n"
    "assert r.solved\n",
    "from planner.app.cli import main\n"
    "assert main(['plan', {room!r}, '--no-smooth', '--max-iterations', '5000']) == 0\n",
], ids=["library", "cli"])
@pytest.mark.slow
def test_a_plain_motion_plan_loads_neither_ompl_nor_matplotlib(code: str) -> None:
    room = str(REPO / "problems" / "room_motion.json")
    check = "import sys\nheavy = sorted({'ompl', 'matplotlib'} & set(sys.modules))\nprint(heavy)\n"
    out = subprocess.run([sys.executable, "-c", code.format(room=room) + check], capture_output=True,
                         text=True, check=True, cwd=REPO).stdout
    assert out.strip().splitlines()[-1] == "[]"
