"""The package's layers import downward only (docs/architecture.md), every import counted,
those inside functions too; and the few imports of the package inside functions are the
ones listed here, each saying why."""

import ast
import pathlib

import pytest

ROOT = pathlib.Path(__file__).resolve().parents[1] / "oc_mod"

#: The layers from the bottom up; a module may import its own layer and those before it.
ORDER = ["base", "symbolic", "laws", "loops", "models", "sim", "analysis", "verify",
         "codegen", "app", "top"]
BASE = {"errors", "validation", "numerics", "memo", "limits", "outputs", "jsonout", "_np",
        "_progress", "_version"}
#: The imports of the package allowed inside a function: (module, imported module).
LAZY = {("oc_mod.app.cli", "oc_mod.app.commands"), ("oc_mod.app.entry", "oc_mod.app.cli")}
#: Modules of text templates, exempt from the size limit.
TEMPLATES = {"oc_mod.codegen.templates"}
MAX_LINES = 420  # "about 400"


def _name(path: pathlib.Path) -> str:
    parts = list(path.relative_to(ROOT.parent).with_suffix("").parts)
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


MODULES = {_name(p): p for p in ROOT.rglob("*.py")}


def layer(module: str) -> str:
    parts = module.split(".")
    if len(parts) == 1 or parts[1] == "__main__":
        return "top"
    if parts[1] in BASE:
        return "base"
    if parts[1] in ORDER:
        return parts[1]
    raise AssertionError(f"{module}: in no layer of {ORDER}")


def imports() -> list[tuple[str, str, bool, int, str]]:
    """(module, imported module, inside a function, line, the line before) of every import
    of the package, those under TYPE_CHECKING left out (they never run)."""
    out = []
    for mod, path in MODULES.items():
        text = path.read_text()
        lines = text.splitlines()
        tree = ast.parse(text)
        for node in ast.walk(tree):
            for child in ast.iter_child_nodes(node):
                child.parent = node  # type: ignore[attr-defined]
        for node in ast.walk(tree):
            if isinstance(node, ast.ImportFrom) and not node.level and \
                    (node.module or "").startswith("oc_mod"):
                # "from oc_mod.x import y" imports the module oc_mod.x.y when there is one
                targets = {f"{node.module}.{a.name}" if f"{node.module}.{a.name}" in MODULES
                           else node.module for a in node.names}
            elif isinstance(node, ast.Import):
                targets = {a.name for a in node.names if a.name.startswith("oc_mod")}
            else:
                continue
            inside, typing_only, up = False, False, node
            while hasattr(up, "parent"):
                up = up.parent
                inside |= isinstance(up, ast.FunctionDef | ast.AsyncFunctionDef)
                typing_only |= isinstance(up, ast.If) and "TYPE_CHECKING" in ast.unparse(up.test)
            if typing_only:
                continue
            before = lines[node.lineno - 2] if node.lineno > 1 else ""
            out += [(mod, t, inside, node.lineno, before) for t in sorted(targets)]
    return out


def test_every_import_points_down_or_within_its_layer():
    rank = {name: i for i, name in enumerate(ORDER)}
    upward = [f"{m}:{line} ({layer(m)}) imports {t} ({layer(t)})"
              for m, t, _, line, _ in imports() if rank[layer(t)] > rank[layer(m)]]
    assert not upward, "\n".join(upward)


def test_no_cycle_between_layers():
    # with every import downward this holds by the order; checked on the graph itself, so
    # that a change of ORDER cannot hide one
    edges: dict[str, set[str]] = {}
    for m, t, *_ in imports():
        if layer(m) != layer(t):
            edges.setdefault(layer(m), set()).add(layer(t))
    state: dict[str, int] = {}

    def visit(node: str, path: list[str]) -> None:
        state[node] = 1
        for nxt in edges.get(node, ()):
            if state.get(nxt) == 1:
                pytest.fail(" -> ".join([*path, node, nxt]))
            if nxt not in state:
                visit(nxt, [*path, node])
        state[node] = 2

    for node in list(edges):
        if node not in state:
            visit(node, [])


def test_the_imports_inside_functions_are_the_listed_ones_each_with_its_reason():
    lazy = [(m, t, before) for m, t, inside, _, before in imports() if inside]
    assert {(m, t) for m, t, _ in lazy} == LAZY
    assert len(lazy) <= 5
    for m, t, before in lazy:
        assert before.strip().startswith("#"), f"{m} imports {t} without saying why"


def test_the_layer_test_sees_an_upward_import():
    # the test itself can fail: a made-up import of the application from the symbolic layer
    rank = {name: i for i, name in enumerate(ORDER)}
    assert rank[layer("oc_mod.app.cli")] > rank[layer("oc_mod.symbolic.paper")]
    assert layer("oc_mod.outputs") == "base" and layer("oc_mod") == "top"


def test_no_module_is_over_about_400_lines():
    long = {m: n for m, p in MODULES.items()
            if m not in TEMPLATES and (n := len(p.read_text().splitlines())) > MAX_LINES}
    assert not long, long


def _private_imports(source: str, module: str) -> list[str]:
    tree = ast.parse(source)
    return [f"{module}:{n.lineno} imports {a.name} from {n.module}"
            for n in ast.walk(tree) if isinstance(n, ast.ImportFrom)
            and (n.module or "").startswith("oc_mod")
            for a in n.names if a.name.startswith("_") and not a.name.startswith("__")]


def test_no_private_name_crosses_modules():
    found = [hit for m, p in MODULES.items() for hit in _private_imports(p.read_text(), m)]
    assert not found, "\n".join(found)


def test_the_private_name_scan_sees_one():
    # the scan itself can fail: a private name imported from another module is found
    src = "from oc_mod.loops.functions import _cache, loop_functions\n"
    assert _private_imports(src, "m") == ["m:1 imports _cache from oc_mod.loops.functions"]
