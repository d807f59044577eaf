"""addon/core must run without Blender: no module of it imports bpy or mathutils."""

import ast
import subprocess
import sys
import textwrap
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[2]
CORE = REPO / "addon" / "core"
FORBIDDEN = {"bpy", "mathutils", "bmesh", "gpu", "bl_math"}
CORE_FILES = sorted(CORE.rglob("*.py"))


def imported_names(tree, module_parts):
    """Absolute names of every module a file imports (relative imports resolved)."""
    names = []
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            names += [alias.name for alias in node.names]
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = module_parts[: len(module_parts) - node.level]
                mod = ".".join(base + ([node.module] if node.module else []))
            else:
                mod = node.module or ""
            names.append(mod)
            names += [f"{mod}.{alias.name}" for alias in node.names]
        elif isinstance(node, ast.Call):  # __import__("bpy"), importlib.import_module("bpy")
            func = node.func
            fname = func.attr if isinstance(func, ast.Attribute) else getattr(func, "id", "")
            if fname in ("__import__", "import_module") and node.args and \
                    isinstance(node.args[0], ast.Constant) and isinstance(node.args[0].value, str):
                names.append(node.args[0].value)
    return names


def test_core_files_exist():
    assert {"rotations.py", "markley.py", "dtw.py", "dba.py", "pipeline.py"} <= {p.name for p in CORE_FILES}


@pytest.mark.parametrize("path", CORE_FILES, ids=lambda p: p.name)
def test_no_blender_import_in_source(path):
    rel = path.relative_to(REPO).with_suffix("")
    parts = list(rel.parts)
    if parts[-1] == "__init__":
        parts = parts[:-1] + ["__init__"]
    tree = ast.parse(path.read_text(encoding="utf-8"), filename=str(path))
    for name in imported_names(tree, parts):
        top = name.split(".")[0]
        assert top not in FORBIDDEN, f"{path.name} imports {name}"
        # relative imports stay inside the core (addon.blender would bring bpy with it)
        if name.startswith("addon."):
            assert name.startswith("addon.core"), f"{path.name} imports {name} outside addon.core"


def test_the_checker_catches_imports():
    # the AST check itself can fail
    for src in ("import bpy", "from mathutils import Vector", "import bpy.types as t",
                "__import__('bpy')", "importlib.import_module('mathutils')"):
        names = imported_names(ast.parse(src), ["addon", "core", "x"])
        assert any(n.split(".")[0] in FORBIDDEN for n in names), src
    names = imported_names(ast.parse("from ..blender import ops"), ["addon", "core", "x"])
    assert "addon.blender" in names


BLOCKER = textwrap.dedent(
    """
    import importlib, pkgutil, sys

    BLOCKED = set(sys.argv[1:])

    class Blocker:
        def find_spec(self, name, path=None, target=None):
            if name.split(".")[0] in BLOCKED:
                raise ModuleNotFoundError("blocked: " + name, name=name)
            return None

    sys.meta_path.insert(0, Blocker())
    try:
        import bpy
    except ImportError as exc:
        assert "blocked" in str(exc)
    else:
        raise SystemExit("the blocker does not work")
    import numpy as np
    import addon.core
    for info in pkgutil.walk_packages(addon.core.__path__, "addon.core."):
        try:
            importlib.import_module(info.name)
        except ModuleNotFoundError as exc:  # the numba kernels, loaded only when numba imports
            if exc.name.split(".")[0] != "numba":
                raise
    from addon.core import average_takes
    q = np.zeros((12, 2, 4)); q[..., 0] = 1.0
    r = average_takes([q, q[:10]], iterations=2, window=3)
    assert r.raw.shape == (12, 2, 4)
    bad = sorted(m for m in sys.modules if m.split(".")[0] in BLOCKED)
    assert not bad, bad
    print("ok")
    """
)


@pytest.mark.parametrize("optional", [[], ["numba"]], ids=["with-numba", "without-numba"])
def test_core_imports_and_runs_with_blender_modules_blocked(optional):
    # numba is optional: blocked too, the core still imports and averages (numpy backend);
    # the timeout only stops a hung child (numba compiles slowly on a busy machine)
    proc = subprocess.run([sys.executable, "-c", BLOCKER, *sorted(FORBIDDEN), *optional],
                          cwd=str(REPO), capture_output=True, text=True, timeout=600)
    assert proc.returncode == 0, proc.stderr
    assert proc.stdout.strip().endswith("ok")
