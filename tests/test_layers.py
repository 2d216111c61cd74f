"""The import layers of docs/architecture.md, checked on the source (AST).

Every import (at module level and inside functions alike) runs down the layers or stays
inside its own package: no import reaches a higher layer or a sibling package of the
same layer, so there is no import cycle between packages. No module imports a private
(``_name``) object or module from another package. Tests may import privates of the
module they test, so the tests folder is not checked.
"""

from __future__ import annotations

import ast
import importlib.util
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
#: Bottom to top; packages of one layer do not import each other.
LAYERS = (
    ("rbs_base",),                  # errors, constants
    ("urdf", "machine"),            # robot description; the machine's geometry
    ("robot",),                     # robot model, trajectories, RNEA
    ("loads", "hydraulics"),        # mechanical loads; legs, plants, integrator
    ("lqg",),                       # LQG design
    ("controllers",),               # controller protocol, driver, controllers, bound
    ("studies",),                   # comparison studies
    ("rbs_hsd",),                   # application: CLI, files, demo, sweeps, figures
)
RANK = {pkg: i for i, layer in enumerate(LAYERS) for pkg in layer}
PACKAGES = tuple(RANK)
#: The application package's parts (docs/architecture.md).
APPLICATION = ("rbs_hsd.cli", "rbs_hsd.commands", "rbs_hsd.sweep", "rbs_hsd.demo",
               "rbs_hsd.plotting", "rbs_hsd.io", "rbs_hsd.files", "rbs_hsd.resources")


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
            if top not in RANK:
                continue
            if top != pkg and RANK[top] > RANK[pkg]:
                out.append(f"{rel}:{line}: {pkg} imports the higher layer {top} ({module})")
            elif top != pkg and RANK[top] == RANK[pkg]:
                out.append(f"{rel}:{line}: {pkg} imports its sibling {top} ({module})")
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


def test_every_package_is_in_a_layer_and_every_listed_part_exists():
    """The layers list every top-level package of the source tree, and only those."""
    on_disk = {p.parent.name for p in ROOT.glob("*/__init__.py")} - {"tests", "benchmarks"}
    assert on_disk == set(PACKAGES)
    for mod in APPLICATION:
        assert importlib.util.find_spec(mod) is not None, mod


def test_the_checker_sees_violations(tmp_path, monkeypatch):
    """The checker is not vacuous: an upward import (lazy, inside a function), a sibling
    import and a private import from another package each fail."""
    for p in PACKAGES:
        (tmp_path / p).mkdir(exist_ok=True)
    (tmp_path / "loads" / "bad.py").write_text(
        "from rbs_hsd.io import write_csv\n"
        "import hydraulics.model\n"
        "def f():\n    from controllers.loop import run_closed_loop\n"
        "    from machine.platform import _parse\n")
    (tmp_path / "machine" / "ok.py").write_text("from rbs_base.errors import ParameterError\n")
    monkeypatch.setattr(__import__(__name__), "ROOT", tmp_path)
    v = _violations()
    assert any("loads imports the higher layer rbs_hsd (rbs_hsd.io)" in s for s in v)
    assert any("loads imports its sibling hydraulics (hydraulics.model)" in s for s in v)
    assert any("bad.py:4: loads imports the higher layer controllers" in s for s in v)
    assert any("private import from another package (machine.platform._parse)" in s for s in v)
    assert not any("ok.py" in s for s in v)


@pytest.mark.parametrize("module", ["hydraulics.model", "lqg.design", "controllers.loop",
                                    "machine.platform"])
def test_domain_modules_import_without_the_application_layer(module):
    import subprocess
    import sys

    code = (f"import sys, {module}\n"
            "bad = [m for m in sys.modules if m == 'rbs_hsd' or m.startswith(('rbs_hsd.', "
            "'studies'))]\n"
            "print(','.join(bad)); sys.exit(1 if bad else 0)")
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    assert r.returncode == 0, f"{module} pulls in {r.stdout.strip()} {r.stderr[-300:]}"


def test_the_command_line_parser_does_not_import_matplotlib():
    """Building the whole ``rbs-hsd`` parser (what every command, ``--help`` and every bad
    argument pays before any work) leaves matplotlib unimported: the plotting package's
    names load on first use; one of them, looked up, does load it."""
    import subprocess
    import sys

    code = ("import sys\nfrom rbs_hsd.cli import build_parser\nbuild_parser()\n"
            "before = 'matplotlib' in sys.modules\n"
            "import rbs_hsd.plotting as p\np.figure_for\n"
            "print(before, 'matplotlib' in sys.modules)")
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    assert r.returncode == 0, r.stderr[-500:]
    assert r.stdout.split() == ["False", "True"], r.stdout
