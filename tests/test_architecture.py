"""The package layout holds the line between the simulated truth and the methods.

Rules (README, "How the code is laid out"), checked on every module's import statements,
including imports inside functions:

- ``models`` (what an engineer knows) imports no other subpackage;
- ``machines`` (the simulated truth) imports only ``models``;
- ``methods`` (ILC, feedforward tuning, adaptive, IFT, constrained IFT) import only ``models``
  and other methods: never ``machines``, ``experiments`` or the plumbing;
- ``evaluation`` (metrics, the papers' values, tables) imports only ``models``;
- ``figures`` draw results: they import no ``machines`` and no ``experiments`` (so they run no
  simulation), and they are the only modules that import matplotlib or schemdraw;
- ``experiments`` put methods on machines; they draw nothing (no ``figures``);
- the top-level helpers (``_checks``, ``progress``) import no subpackage.
"""

from __future__ import annotations

import ast
import importlib
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
PKG = ROOT / "wafer_lib"
SUBPACKAGES = ("machines", "models", "methods", "experiments", "evaluation", "figures", "notebook")
HELPERS = ("_checks", "progress", "_lazy")

#: Which subpackages each subpackage may import (besides itself and the helpers).
ALLOWED = {
    "models": set(),
    "machines": {"models"},
    "methods": {"models"},
    "evaluation": {"models"},
    "figures": {"models", "methods", "evaluation"},
    "experiments": {"models", "machines", "methods", "evaluation", "notebook"},
    "notebook": {"models", "machines", "methods", "experiments", "evaluation", "figures"},
    "": set(),  # wafer_lib/_checks.py, wafer_lib/progress.py
}
PLOTTING = ("matplotlib", "schemdraw")


def _modules() -> list[Path]:
    return sorted(p for p in PKG.rglob("*.py") if "__pycache__" not in p.parts)


def _package_of(path: Path, root: Path = PKG) -> str:
    rel = path.relative_to(root).parts
    return rel[0] if len(rel) > 1 else ""


def _imports(path: Path) -> list[str]:
    """Every module named by an import statement of the file (absolute names)."""
    tree = ast.parse(path.read_text(), filename=str(path))
    names = []
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            names += [a.name for a in node.names]
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                pytest.fail(f"{path}: relative import; use absolute wafer_lib imports")
            mod = node.module or ""
            names.append(mod)
            if mod == "wafer_lib":  # from wafer_lib import machines, _checks, ...
                names += [f"wafer_lib.{a.name}" for a in node.names]
    return names


def _subpackage(name: str) -> str | None:
    parts = name.split(".")
    if parts[0] != "wafer_lib" or len(parts) < 2:
        return None
    return parts[1]


def test_every_module_lives_in_a_subpackage_or_is_a_helper():
    loose = [p.stem for p in PKG.glob("*.py") if p.stem not in HELPERS and p.stem != "__init__"]
    assert loose == [], f"modules outside the subpackages: {loose}"
    assert sorted(p.name for p in PKG.iterdir() if (p / "__init__.py").exists()) == sorted(
        SUBPACKAGES
    )


@pytest.mark.parametrize("path", _modules(), ids=lambda p: str(p.relative_to(PKG)))
def test_imports_follow_the_rules(path, root=PKG):
    own = _package_of(path, root)
    bad = []
    for name in _imports(path):
        sub = _subpackage(name)
        if sub is None or sub == own or sub in HELPERS or name == "wafer_lib":
            continue
        if path.name == "__init__.py" and own == "":
            continue  # the package's own __init__ re-exports the subpackages
        if sub not in ALLOWED[own]:
            bad.append(name)
    assert bad == [], f"{path.relative_to(root)} ({own or 'top level'}) may not import {bad}"


@pytest.mark.parametrize("path", _modules(), ids=lambda p: str(p.relative_to(PKG)))
def test_only_figures_import_plotting_libraries(path, root=PKG):
    if _package_of(path, root) == "figures":
        return
    plotting = [n for n in _imports(path) if n.split(".")[0] in PLOTTING]
    assert plotting == [], f"{path.relative_to(root)} imports {plotting}"


def test_the_rules_catch_a_violation(tmp_path):
    # The checker itself, on a probe in a copy of the layout (never inside the real package,
    # where a concurrent test run would see it): a method that imports the machine is reported.
    fake = tmp_path / "wafer_lib" / "methods" / "probe.py"
    fake.parent.mkdir(parents=True)
    fake.write_text("from wafer_lib.machines.stage_a import StageA\n")
    with pytest.raises(AssertionError, match="may not import"):
        test_imports_follow_the_rules(fake, root=tmp_path / "wafer_lib")
    fake.write_text("def f():\n    import matplotlib.pyplot\n")
    with pytest.raises(AssertionError, match="imports"):
        test_only_figures_import_plotting_libraries(fake, root=tmp_path / "wafer_lib")


@pytest.mark.parametrize("sub", ("",) + SUBPACKAGES)
def test_public_api_is_stated_and_importable(sub):
    name = "wafer_lib" + (f".{sub}" if sub else "")
    mod = importlib.import_module(name)
    assert isinstance(getattr(mod, "__all__", None), list | tuple), f"{name} has no __all__"
    for public in mod.__all__:
        assert hasattr(mod, public), f"{name}.__all__ names {public!r}, which it lacks"
    assert mod.__doc__ and len(mod.__doc__) > 80, f"{name} needs a docstring saying what it holds"


@pytest.mark.parametrize("path", _modules(), ids=lambda p: str(p.relative_to(PKG)))
def test_every_module_states_its_all(path):
    if path.name == "__init__.py" or path.stem in HELPERS:
        return
    tree = ast.parse(path.read_text())
    targets = [t for n in tree.body if isinstance(n, ast.Assign) for t in n.targets]
    targets += [n.target for n in tree.body if isinstance(n, ast.AnnAssign)]
    has_all = any(getattr(t, "id", None) == "__all__" for t in targets)
    assert has_all, f"{path.relative_to(PKG)} has no __all__"
