"""The runtime's layout: subpackages of one concept each, no import circles, old paths kept.

The import graph is read from the source: every `import` and `from ... import`
that runs, at module level or inside functions; and a second graph that also
counts the imports of `if TYPE_CHECKING:` blocks, which only type checkers
follow. Both must be acyclic between modules and between subpackages, so that
each part can be read, tested and replaced on its own (a circle that only the
type checker sees is still two modules that cannot be understood apart).
"""

from __future__ import annotations

import ast
import importlib
from pathlib import Path

import hlsa
import pytest

RUNTIME = Path(hlsa.__file__).parent
SUBPACKAGES = {"model", "learning", "simulation", "engines", "durable", "results", "backends",
               "baselines", "studies", "storage", "integrations", "cell"}
#: The two graphs: what runs, and what a type checker reads too.
GRAPHS = pytest.mark.parametrize("typing", [False, True], ids=["run time", "type checking"])


def _module_name(path: Path) -> str:
    parts = list(path.relative_to(RUNTIME.parent).with_suffix("").parts)
    if parts[-1] == "__init__":
        parts.pop()
    return ".".join(parts)


def _is_type_checking(node: ast.If) -> bool:
    t = node.test
    return (isinstance(t, ast.Name) and t.id == "TYPE_CHECKING") or (
        isinstance(t, ast.Attribute) and t.attr == "TYPE_CHECKING")


def _imports(path: Path, typing: bool = False) -> set[str]:
    """Modules of hlsa that `path` imports when it runs (with `typing`: or when a type
    checker reads it)."""
    name = _module_name(path)
    package = name if path.name == "__init__.py" else name.rpartition(".")[0]
    out = _found(path.read_text(encoding="utf-8"), package, typing)
    out.discard(name)
    return out


def _found(source: str, package: str, typing: bool) -> set[str]:
    """Modules of hlsa imported by `source`, a module of `package`."""
    out: set[str] = set()

    def visit(node: ast.AST) -> None:
        for child in ast.iter_child_nodes(node):
            take(child)

    def take(node: ast.AST) -> None:
        if isinstance(node, ast.If) and _is_type_checking(node) and not typing:
            for sub in node.orelse:  # what runs when no type checker reads it
                take(sub)
            return
        if isinstance(node, ast.ImportFrom):
            if node.level:
                base = package.split(".")
                base = base[: len(base) - (node.level - 1)]
                mod = ".".join([*base, *([node.module] if node.module else [])])
            else:
                mod = node.module or ""
            if mod.split(".")[0] == "hlsa":
                for alias in node.names:
                    candidate = f"{mod}.{alias.name}"
                    out.add(candidate if _exists(candidate) else mod)
        elif isinstance(node, ast.Import):
            out.update(a.name for a in node.names if a.name.split(".")[0] == "hlsa")
        visit(node)

    visit(ast.parse(source))
    return out


def _exists(module: str) -> bool:
    rel = Path(*module.split(".")[1:])
    return (RUNTIME / rel).with_suffix(".py").exists() or (RUNTIME / rel / "__init__.py").exists()


def _graph(typing: bool = False) -> dict[str, set[str]]:
    return {_module_name(p): _imports(p, typing) for p in RUNTIME.rglob("*.py")}


def _cycle(graph: dict[str, set[str]]) -> list[str] | None:
    """A cycle of the directed graph, if it has one."""
    colour: dict[str, int] = {}
    stack: list[str] = []

    def dfs(u: str) -> list[str] | None:
        colour[u] = 1
        stack.append(u)
        for v in sorted(graph.get(u, ())):
            if colour.get(v) == 1:
                return [*stack[stack.index(v):], v]
            if colour.get(v) is None and (found := dfs(v)) is not None:
                return found
        stack.pop()
        colour[u] = 2
        return None

    for node in sorted(graph):
        if colour.get(node) is None and (found := dfs(node)) is not None:
            return found
    return None


def _part(module: str) -> str:
    parts = module.split(".")
    return parts[1] if len(parts) > 1 else "hlsa"


@GRAPHS
def test_no_import_circle_between_modules(typing: bool) -> None:
    cycle = _cycle(_graph(typing))
    assert cycle is None, "import circle: " + " -> ".join(cycle or [])


@GRAPHS
def test_no_import_circle_between_subpackages(typing: bool) -> None:
    parts: dict[str, set[str]] = {}
    for mod, deps in _graph(typing).items():
        if mod == "hlsa":       # the public facade imports every part
            continue
        src = _part(mod)
        parts.setdefault(src, set()).update(
            _part(d) for d in deps if d != "hlsa" and _part(d) != src)
    cycle = _cycle(parts)
    assert cycle is None, "subpackages import each other: " + " -> ".join(cycle or [])


def test_studies_sit_on_top_of_every_other_part() -> None:
    users = sorted(mod for mod, deps in _graph().items()
                   if mod != "hlsa" and _part(mod) != "studies"
                   and any(_part(d) == "studies" for d in deps))
    assert users == [], f"only the facade may import hlsa.studies: {users}"


def test_baselines_are_imported_by_the_facade_only() -> None:
    graph = _graph()
    # hlsa.cell sits on top as the facade does: its calibration runs the arms of a command
    users = sorted(mod for mod, deps in graph.items()
                   if mod != "hlsa" and _part(mod) not in ("baselines", "cell")
                   and any(_part(d) == "baselines" for d in deps))
    assert users == [], f"only the facade and hlsa.cell may import hlsa.baselines: {users}"
    allowed = {"baselines", "model", "simulation", "results", "learning", "errors", "rng"}
    reach = sorted({_part(d) for mod, deps in graph.items() if _part(mod) == "baselines"
                    for d in deps} - allowed)
    assert reach == [], f"hlsa.baselines imports {reach}"


def test_the_cycle_finder_finds_cycles() -> None:
    assert _cycle({"a": {"b"}, "b": {"c"}, "c": {"a"}}) == ["a", "b", "c", "a"]
    assert _cycle({"a": {"b"}, "b": set()}) is None


def test_only_the_second_graph_counts_imports_for_type_checkers() -> None:
    source = ("from typing import TYPE_CHECKING\nfrom .layout import Layout\n"
              "if TYPE_CHECKING:\n    from ..engines.learner import Learner\n"
              "else:\n    from ..rng import make_rng\n"
              "def f():\n    from ..errors import HlsaError\n")
    run = {"hlsa.model.layout", "hlsa.rng", "hlsa.errors"}
    assert _found(source, "hlsa.model", typing=False) == run
    assert _found(source, "hlsa.model", typing=True) == run | {"hlsa.engines.learner"}


def test_the_storage_layer_knows_no_store() -> None:
    """What both stores are built of imports nothing of hlsa but its errors (and itself):
    neither store's schema, rows or wording."""
    reach = sorted({d for mod, deps in _graph(typing=True).items() if _part(mod) == "storage"
                    for d in deps if _part(d) not in ("storage", "errors")})
    assert reach == [], f"hlsa.storage imports {reach}"


def test_every_module_lives_in_a_subpackage() -> None:
    top = {p.stem for p in RUNTIME.glob("*.py")}
    # beside the subpackages: what every one of them may use (errors, seeds), the version, and
    # the old module paths
    assert top <= {"__init__", "errors", "rng", "_version", "_compat"}, sorted(top)
    dirs = {p.name for p in RUNTIME.iterdir() if (p / "__init__.py").exists()}
    assert dirs == SUBPACKAGES


@pytest.mark.parametrize("old, new", sorted(importlib.import_module("hlsa._compat")
                                            .ALIASES.items()))
def test_old_module_paths_still_import(old: str, new: str) -> None:
    assert importlib.import_module(f"hlsa.{old}") is importlib.import_module(f"hlsa.{new}")


def test_old_from_imports_still_work() -> None:
    from hlsa.learner import Learner
    from hlsa.store import Store

    assert Learner is hlsa.Learner and Store is hlsa.Store
