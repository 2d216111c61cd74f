"""The import layers of docs/architecture.md, checked on the source (AST).

Domain packages import nothing from the application layer, and no module imports a
private (``_name``) object or module from another package. Tests may import privates of
the module they test, so the tests folder is not checked.
"""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
DOMAIN = ("robot", "loads", "hydraulics", "lqg", "controllers", "urdf")
APPLICATION = ("rbs_hsd.cli", "rbs_hsd.commands", "rbs_hsd.sweep", "rbs_hsd.demo",
               "rbs_hsd.plotting", "rbs_hsd.studies", "rbs_hsd.io")
PACKAGES = DOMAIN + ("rbs_hsd",)


def _modules():
    for pkg in PACKAGES:
        for path in sorted((ROOT / pkg).rglob("*.py")):
            yield pkg, path


def _imports(tree):
    """(module, name or None, line) of every import in the tree (also inside functions)."""
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            for a in node.names:
                yield a.name, None, node.lineno
        elif isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
            for a in node.names:
                yield node.module, a.name, node.lineno


def _package_of(module: str) -> str:
    parts = module.split(".")
    return ".".join(parts[:2]) if parts[0] == "rbs_hsd" and len(parts) > 1 else parts[0]


def _violations():
    out = []
    for pkg, path in _modules():
        rel = path.relative_to(ROOT)
        own = ".".join(rel.with_suffix("").parts)
        tree = ast.parse(path.read_text(), filename=str(rel))
        for module, name, line in _imports(tree):
            top = module.split(".")[0]
            if top not in PACKAGES:
                continue
            if pkg in DOMAIN and any(module == a or module.startswith(a + ".")
                                     for a in APPLICATION):
                out.append(f"{rel}:{line}: domain package imports the application layer "
                           f"({module})")
            other = _package_of(module) != _package_of(own)
            private_mod = any(p.startswith("_") and p != "__init__" for p in module.split("."))
            private_name = name is not None and name.startswith("_") and name != "__version__"
            if other and (private_mod or private_name):
                out.append(f"{rel}:{line}: private import from another package "
                           f"({module}{'.' + name if name else ''})")
    return out


def test_layers_and_privates():
    v = list(dict.fromkeys(_violations()))
    assert not v, "\n".join(v)


def test_the_checker_sees_violations(tmp_path, monkeypatch):
    """The checker is not vacuous: a planted application import and private import fail."""
    pkg = tmp_path / "loads"
    pkg.mkdir()
    (pkg / "bad.py").write_text("from rbs_hsd.io import write_csv\n"
                                "def f():\n    from hydraulics.simulate import _cached\n")
    (tmp_path / "rbs_hsd").mkdir()
    for p in PACKAGES:
        (tmp_path / p).mkdir(exist_ok=True)
    monkeypatch.setattr(__import__(__name__), "ROOT", tmp_path)
    v = _violations()
    assert any("application layer (rbs_hsd.io)" in s for s in v)
    assert any("private import from another package (hydraulics.simulate._cached)" in s
               for s in v)


@pytest.mark.parametrize("module", ["hydraulics.model", "lqg.closed_loop", "controllers.loop"])
def test_domain_modules_import_without_the_application_layer(module):
    import subprocess
    import sys

    code = (f"import sys, {module}\n"
            f"bad = [m for m in sys.modules if m.startswith({APPLICATION!r})]\n"
            "print(','.join(bad)); sys.exit(1 if bad else 0)")
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    assert r.returncode == 0, f"{module} pulls in {r.stdout.strip()} {r.stderr[-300:]}"
