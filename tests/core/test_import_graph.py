"""The house has no import loops, and data flows one way.

Every ``import`` in ``addon/`` (also those inside functions: a lazy import is still a
dependency) becomes an edge of a graph of modules; the test fails on any cycle, and on a module
of ``addon/core`` or ``addon/report`` that imports one above it.
"""
import ast
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2] / "addon"


def module_name(path: Path) -> str:
    rel = path.relative_to(ROOT.parent).with_suffix("")
    parts = list(rel.parts)
    if parts[-1] == "__init__":
        parts.pop()
    return ".".join(parts)


def modules() -> dict:
    return {module_name(p): p for p in ROOT.rglob("*.py") if "__pycache__" not in p.parts}


def imports_of(name: str, path: Path, known: set) -> set:
    tree = ast.parse(path.read_text(encoding="utf-8"))
    package = name if path.name == "__init__.py" else name.rsplit(".", 1)[0]
    out = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            targets = [a.name for a in node.names]
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = package.split(".")
                base = base[: len(base) - (node.level - 1)]
                mod = ".".join(base + ([node.module] if node.module else []))
            else:
                mod = node.module or ""
            targets = [mod] + [f"{mod}.{a.name}" for a in node.names]
        else:
            continue
        for t in targets:
            while t and t not in known:
                t = t.rsplit(".", 1)[0] if "." in t else ""
            if t and t != name:
                out.add(t)
    return out


def graph() -> dict:
    mods = modules()
    known = set(mods)
    g = {}
    for name, path in mods.items():
        deps = imports_of(name, path, known)
        # a package's own __init__ is not a dependency edge of its submodules' imports
        g[name] = {d for d in deps if not name.startswith(d + ".")}
    return g


def find_cycle(g: dict):
    state = {}
    stack = []

    def visit(n):
        state[n] = 1
        stack.append(n)
        for m in sorted(g.get(n, ())):
            if state.get(m) == 1:
                return stack[stack.index(m):] + [m]
            if m not in state:
                found = visit(m)
                if found:
                    return found
        stack.pop()
        state[n] = 2
        return None

    for n in sorted(g):
        if n not in state:
            found = visit(n)
            if found:
                return found
    return None


def test_the_graph_sees_imports():
    g = graph()
    assert "addon.core.pipeline" in g["addon.core"]
    assert "addon.core.dba" in g["addon.core.pipeline"]
    assert "addon.blender.batch" in g["addon.cli"]  # a lazy import counts


def test_no_module_imports_another_in_a_loop():
    cycle = find_cycle(graph())
    assert cycle is None, "import loop: " + " -> ".join(cycle)


def test_a_loop_is_found():
    assert find_cycle({"a": {"b"}, "b": {"c"}, "c": {"a"}}) == ["a", "b", "c", "a"]
    assert find_cycle({"a": {"b"}, "b": set()}) is None


def test_data_flows_one_way():
    g = graph()
    for name, deps in g.items():
        if name.startswith("addon.core"):
            bad = [d for d in deps if d.startswith("addon.") and not d.startswith("addon.core")]
            assert not bad, f"{name} imports {bad} (the core imports only the core)"
        if name.startswith("addon.report"):
            bad = [d for d in deps if d.startswith("addon.") and not d.startswith(("addon.core", "addon.report"))]
            assert not bad, f"{name} imports {bad} (the report imports only the core)"
        if name in ("addon.outputs", "addon.inputs", "addon.artifacts"):
            bad = [d for d in deps if d.startswith(("addon.blender", "addon.cli"))]
            assert not bad, f"{name} imports {bad}"
        if name.startswith("addon.blender"):
            assert "addon.cli" not in deps, f"{name} imports the command line"
    users_of_panel = [n for n, deps in g.items() if "addon.blender.panel" in deps]
    assert users_of_panel == ["addon.blender.registration"], users_of_panel
