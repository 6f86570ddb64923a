"""The import graph of src/vehsim, read from the modules' own import statements, has no cycle.

Every ``import`` and ``from ... import`` counts, at module level or inside a function, and so do
the lazy imports: the names a package hands to :func:`vehsim._lazy.attach` and an
``importlib.import_module`` of a string (a constant, or an f-string whose constant prefix names a
package: every module below it). A package is not an edge of its own submodules (Python imports the
parent first, which is no cycle); ``import a.b`` is an edge to ``a.b``.
"""

from __future__ import annotations

import ast
import functools
from pathlib import Path

SRC = Path(__file__).resolve().parents[1] / "src"
ROOT = SRC / "vehsim"


def module_name(path: Path) -> str:
    parts = path.relative_to(SRC).with_suffix("").parts
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


MODULES = {module_name(p): p for p in ROOT.rglob("*.py") if "data" not in p.relative_to(ROOT).parts[:1]}


def is_package(name: str) -> bool:
    return MODULES[name].name == "__init__.py"


def resolve(module: str, level: int, here: str) -> str:
    """Absolute name of ``from <level dots><module> import ...`` written in module ``here``."""
    if level == 0:
        return module
    base = here.split(".") if is_package(here) else here.split(".")[:-1]
    base = base[: len(base) - (level - 1)]
    return ".".join(base + ([module] if module else []))


def known(name: str) -> str | None:
    """``name`` if it is a vehsim module, else None (numpy, a missing optional module, ...)."""
    return name if name in MODULES else None


def lazy_targets(tree: ast.Module, here: str) -> set[str]:
    """Modules a package names for :func:`vehsim._lazy.attach`: its string constants that are modules."""
    calls_attach = any(isinstance(n, ast.Call) and getattr(n.func, "id", None) == "attach" for n in ast.walk(tree))
    if not calls_attach:
        return set()
    found = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Constant) and isinstance(node.value, str) and node.value:
            text = node.value
            target = resolve(text.lstrip("."), len(text) - len(text.lstrip(".")), here) if text.startswith(".") \
                else f"{here}.{text}"
            if known(target):
                found.add(target)
    return found


def dynamic_targets(call: ast.Call) -> set[str]:
    """Modules an ``importlib.import_module(...)`` call can import."""
    if not call.args:
        return set()
    arg = call.args[0]
    if isinstance(arg, ast.Constant) and isinstance(arg.value, str):
        return {arg.value} & set(MODULES)
    if isinstance(arg, ast.JoinedStr) and arg.values and isinstance(arg.values[0], ast.Constant):
        prefix = arg.values[0].value
        return {m for m in MODULES if m.startswith(prefix) and m != prefix.rstrip(".")}
    return set()


def imports_of(here: str) -> set[str]:
    """vehsim modules that module ``here`` imports, anywhere in its code."""
    tree = ast.parse(MODULES[here].read_text(), filename=str(MODULES[here]))
    targets = lazy_targets(tree, here)
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            targets.update(filter(None, (known(alias.name) for alias in node.names)))
        elif isinstance(node, ast.ImportFrom):
            source = resolve(node.module or "", node.level, here)
            for alias in node.names:
                submodule = known(f"{source}.{alias.name}")
                targets.add(submodule) if submodule else (known(source) and targets.add(source))
        elif isinstance(node, ast.Call) and getattr(node.func, "attr", None) == "import_module":
            targets |= dynamic_targets(node)
    targets.discard(here)
    return targets


@functools.cache
def import_graph() -> dict[str, set[str]]:
    return {name: imports_of(name) for name in MODULES}


def cycles(graph: dict[str, set[str]]) -> list[list[str]]:
    """Strongly connected components with more than one module (Tarjan), each sorted, largest first."""
    index, low, stack, on_stack, found = {}, {}, [], set(), []

    def visit(v):
        index[v] = low[v] = len(index)
        stack.append(v)
        on_stack.add(v)
        for w in sorted(graph[v]):
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in on_stack:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            component = []
            while True:
                w = stack.pop()
                on_stack.discard(w)
                component.append(w)
                if w == v:
                    break
            if len(component) > 1:
                found.append(sorted(component))

    for v in sorted(graph):
        if v not in index:
            visit(v)
    return sorted(found, key=lambda c: (-len(c), c))


def a_cycle(graph: dict[str, set[str]], component: list[str]) -> list[str]:
    """One closed path through the first module of ``component``, to name in the failure message."""
    start, members = component[0], set(component)
    paths, seen = [[start]], {start}
    while paths:
        path = paths.pop(0)
        for w in sorted(graph[path[-1]] & members):
            if w == start:
                return path + [start]
            if w not in seen:
                seen.add(w)
                paths.append(path + [w])
    return component


def test_the_graph_reads_every_kind_of_import():
    """The reader finds the edges the test relies on (so that 'no cycle' is not 'no edges')."""
    graph = import_graph()
    assert "vehsim.tires.base" in graph["vehsim.tires"]                         # from .base import ...
    assert "vehsim.vehicle.batch" in graph["vehsim"]                            # lazy: attach(...)
    assert "vehsim.analysis" in graph["vehsim"]                                 # lazy submodule
    assert "vehsim.commands.tires" in graph["vehsim.cli"]                       # import_module(f"...")
    assert "vehsim.tires.base" in graph["vehsim.analysis.candidates"]           # function-level
    assert cycles({"a": {"b"}, "b": {"c"}, "c": {"a"}, "d": {"a"}}) == [["a", "b", "c"]]


def test_no_import_cycle():
    graph = import_graph()
    found = cycles(graph)
    assert not found, "import cycles:\n" + "\n".join(" -> ".join(a_cycle(graph, c)) for c in found)


#: Modules that import no other vehsim module: anything may import them without a cycle.
LEAVES = ("vehsim._version", "vehsim.errors", "vehsim.units", "vehsim.analysis.noise",
          "vehsim.measurements.helpers", "vehsim.measurements.condition", "vehsim.sweep.case")
#: Layers below the analysis and the user interface: they never import those.
LOWER = ("vehsim.tires", "vehsim.vehicle", "vehsim.maneuvers", "vehsim.measurements", "vehsim.io", "vehsim.snow",
         "vehsim.kernels")
UPPER = ("vehsim.analysis", "vehsim.sweep", "vehsim.commands", "vehsim.cli", "vehsim.compare")


def test_leaf_modules_import_no_vehsim_module():
    graph = import_graph()
    assert {leaf: graph[leaf] for leaf in LEAVES if graph[leaf]} == {}


def test_lower_layers_do_not_import_the_analysis_or_the_user_interface():
    graph = import_graph()
    upward = [f"{m} -> {t}" for m, targets in sorted(graph.items()) for t in sorted(targets)
              if m.startswith(LOWER) and t.startswith(UPPER)]
    assert not upward, upward


def _says_why(lines: list[str], node: ast.stmt) -> bool:
    """A ``# lazy: ...`` comment on the import's last line or on the line above its block of imports."""
    if "# lazy:" in lines[node.end_lineno - 1]:
        return True
    i = node.lineno - 2
    while i >= 0 and lines[i].strip().startswith(("import ", "from ")):
        i -= 1
    return i >= 0 and lines[i].strip().startswith("# lazy:")


def test_every_function_level_import_says_why_it_is_lazy():
    """An import inside a function hides a dependency; it is there only to keep an import light,
    and says so (``# lazy: matplotlib only when plotting``)."""
    silent = []
    for name, path in MODULES.items():
        lines = path.read_text().split("\n")
        for function in ast.walk(ast.parse("\n".join(lines))):
            if isinstance(function, (ast.FunctionDef, ast.AsyncFunctionDef)):
                silent += [f"{path.relative_to(SRC)}:{node.lineno}" for node in ast.walk(function)
                           if isinstance(node, (ast.Import, ast.ImportFrom)) and not _says_why(lines, node)]
    assert not silent, f"{len(set(silent))} function-level imports without a '# lazy:' reason: {sorted(set(silent))}"
