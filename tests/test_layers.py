"""The package's layers: no import cycle between its modules, and the NumPy side (scene, mesh,
model, results) does not import Taichi."""

import ast
import subprocess
import sys
from pathlib import Path

PKG = Path(__file__).resolve().parents[1] / "tisim"


def _module_name(path: Path) -> str:
    parts = list(path.relative_to(PKG.parent).with_suffix("").parts)
    if parts[-1] == "__init__":
        parts.pop()
    return ".".join(parts)


def _is_type_checking(node: ast.If) -> bool:
    t = node.test
    return (isinstance(t, ast.Name) and t.id == "TYPE_CHECKING") or (
        isinstance(t, ast.Attribute) and t.attr == "TYPE_CHECKING"
    )


def _imports(path: Path, modules: set[str]) -> set[str]:
    """The package modules that `path` imports anywhere (functions included: a lazy import still
    ties the two modules together), except under `if TYPE_CHECKING:` (annotations only)."""
    name = _module_name(path)
    package = name if path.name == "__init__.py" else name.rpartition(".")[0]
    out: set[str] = set()

    def visit(node):
        for child in ast.iter_child_nodes(node):
            if isinstance(child, ast.If) and _is_type_checking(child):
                for sub in child.orelse:
                    visit(sub)
                continue
            if isinstance(child, ast.Import):
                out.update(a.name for a in child.names if a.name in modules)
            elif isinstance(child, ast.ImportFrom):
                if child.level:
                    base = package.split(".")
                    base = base[: len(base) - (child.level - 1)]
                    target = ".".join(base + ([child.module] if child.module else []))
                else:
                    target = child.module or ""
                for a in child.names:  # `from . import diag`: the submodule
                    if f"{target}.{a.name}" in modules:
                        out.add(f"{target}.{a.name}")
                    elif target in modules:
                        out.add(target)
            visit(child)

    visit(ast.parse(path.read_text()))
    out.discard(name)
    return out


def _graph() -> dict[str, set[str]]:
    paths = sorted(PKG.rglob("*.py"))
    modules = {_module_name(p) for p in paths}
    graph = {_module_name(p): _imports(p, modules) for p in paths}
    # a module's import of its own package's __init__ (implied by any import) is not an edge
    return {m: {d for d in deps if not m.startswith(d + ".")} for m, deps in graph.items()}


def _cycle(graph: dict[str, set[str]]) -> list[str] | None:
    state: dict[str, int] = {}
    stack: list[str] = []

    def dfs(m):
        state[m] = 1
        stack.append(m)
        for d in sorted(graph.get(m, ())):
            if state.get(d) == 1:
                return stack[stack.index(d) :] + [d]
            if d not in state:
                found = dfs(d)
                if found:
                    return found
        stack.pop()
        state[m] = 2
        return None

    for m in sorted(graph):
        if m not in state:
            found = dfs(m)
            if found:
                return found
    return None


def test_import_graph_has_no_cycle():
    graph = _graph()
    assert "tisim.scene" in graph and "tisim.mesh.fingertip" in graph
    cycle = _cycle(graph)
    assert cycle is None, "import cycle: " + " -> ".join(cycle)


def test_cycle_finder_finds_a_cycle():
    assert _cycle({"a": {"b"}, "b": {"c"}, "c": {"a"}}) == ["a", "b", "c", "a"]
    assert _cycle({"a": {"b"}, "b": set()}) is None


def test_numpy_side_does_not_import_taichi():
    code = (
        "import sys\n"
        "import tisim.scene, tisim.model, tisim.result, tisim.enums, tisim.mesh.imported\n"
        "print('taichi' in sys.modules)\n"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "False", out.stderr


def test_callers_run_every_kind_through_one_interface():
    """The command line and the studies run scenes through `tisim.runs.run` and never branch on
    the run kind themselves, nor call private members of the run modules."""
    import re

    for name in ("cli.py", "sweep.py", "optimize.py", "reproduce.py", "calibrate.py"):
        text = (PKG / name).read_text()
        assert "loading.type ==" not in text and "loading.type !=" not in text, name
        assert not re.search(r"\brun\._[a-z]", text), name
    for name in ("vibration.py",):
        assert not re.search(r"\brun\._[a-z]", (PKG / name).read_text()), name
