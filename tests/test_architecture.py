"""The rooms of ``docs/architecture.md``, checked on the syntax tree of every library module.

* no module imports a private name (``_x``) from another module: a concept
  split across files, or a helper that should be public;
* a package imports another only by the names its ``__init__.py`` lists in
  ``__all__``, and only from a package below it
  (``calib <- kinematics <- vision <- kinodigit``);
* ``import vision`` loads neither the renderer nor the cross-camera stages.
"""

from __future__ import annotations

import ast
import importlib
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
#: The packages, bottom first: each may import those before it.
LAYERS = ("calib", "kinematics", "vision", "kinodigit")


def _modules():
    for pkg in LAYERS:
        for path in sorted((ROOT / pkg).rglob("*.py")):
            yield pkg, path


def _imports(path: Path):
    tree = ast.parse(path.read_text(encoding="utf-8"), filename=str(path))
    for node in ast.walk(tree):
        if isinstance(node, ast.ImportFrom):
            yield node
        elif isinstance(node, ast.Import):
            yield node


def test_no_private_name_is_imported_from_another_module():
    found = []
    for pkg, path in _modules():
        for node in _imports(path):
            if not isinstance(node, ast.ImportFrom):
                continue
            if not (node.level or (node.module or "").split(".")[0] in LAYERS):
                continue
            for alias in node.names:
                if alias.name.startswith("_") and not alias.name.startswith("__"):
                    found.append(f"{path.relative_to(ROOT)}:{node.lineno} imports {alias.name}")
    assert found == [], "\n".join(found)


def test_packages_import_each_other_by_their_public_names_and_downwards():
    found = []
    for pkg, path in _modules():
        for node in _imports(path):
            names = [node.module] if isinstance(node, ast.ImportFrom) and not node.level else (
                [a.name for a in node.names] if isinstance(node, ast.Import) else [])
            for module in names:
                top = (module or "").split(".")[0]
                if top not in LAYERS or top == pkg:
                    continue
                where = f"{path.relative_to(ROOT)}:{node.lineno}"
                if LAYERS.index(top) > LAYERS.index(pkg):
                    found.append(f"{where}: {pkg} imports {module}, a package above it")
                    continue
                target = importlib.import_module(module)
                if not hasattr(target, "__path__"):
                    found.append(f"{where}: imports the module {module} (expected its package's public names)")
                elif isinstance(node, ast.ImportFrom):
                    public = getattr(target, "__all__", ())
                    found += [f"{where}: {module}.{a.name} is not in its __all__" for a in node.names
                              if a.name not in public]
    assert found == [], "\n".join(found)


def test_every_package_lists_its_public_names():
    for pkg in ("calib", "kinematics", "vision", "vision.multiview", "vision.synth", "kinodigit"):
        module = importlib.import_module(pkg)
        assert module.__all__, pkg
        missing = [n for n in module.__all__ if not hasattr(module, n)]
        assert missing == [], (pkg, missing)


@pytest.mark.parametrize("package, not_loaded", [
    ("vision", ("vision.synth", "vision.multiview")),
    ("calib", ("kinematics", "vision", "kinodigit")),
    ("kinematics", ("vision", "kinodigit")),
])
def test_importing_a_package_loads_nothing_it_does_not_need(package, not_loaded):
    code = f"import sys, {package}; print(' '.join(sorted(m for m in sys.modules)))"
    loaded = set(subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True,
                                cwd=ROOT).stdout.split())
    assert not [m for m in loaded if m.split(".")[0] in not_loaded or m in not_loaded
                or any(m.startswith(n + ".") for n in not_loaded)]
