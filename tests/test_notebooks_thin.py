"""The notebooks stay thin: the story and calls of the library, no logic of their own.

Measured over every source notebook (the "Architecture" issue's targets): at most
:data:`MAX_TOTAL_LINES` code lines in all, no code cell over :data:`MAX_CELL_LINES` lines, no
function or class defined in a cell, no ``glue`` call but through the library
(``chapter.glue_all``), and no table assembled from strings (Markdown pipes in code).
"""

from __future__ import annotations

import ast
import json
import re
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
NOTEBOOKS = sorted((ROOT / "notebooks").glob("*.ipynb"))
MAX_TOTAL_LINES = 900
MAX_CELL_LINES = 25


def _code_cells(path: Path) -> list[str]:
    cells = json.loads(path.read_text())["cells"]
    return ["".join(c["source"]) for c in cells if c["cell_type"] == "code"]


def _python(source: str) -> str:
    # IPython magics (%matplotlib inline) are not Python
    return "\n".join("" if line.lstrip().startswith("%") else line for line in source.split("\n"))


def test_all_notebooks_together_stay_within_the_code_budget():
    total = sum(len(c.splitlines()) for p in NOTEBOOKS for c in _code_cells(p))
    assert total <= MAX_TOTAL_LINES, (
        f"{total} code lines in the notebooks (budget {MAX_TOTAL_LINES})"
    )


@pytest.mark.parametrize("path", NOTEBOOKS, ids=lambda p: p.stem)
def test_no_cell_is_long_or_defines_logic(path):
    for i, source in enumerate(_code_cells(path)):
        n = len(source.splitlines())
        assert n <= MAX_CELL_LINES, f"{path.stem}: code cell {i} has {n} lines"
        tree = ast.parse(_python(source))
        defs = (ast.FunctionDef, ast.AsyncFunctionDef, ast.ClassDef)
        defined = [node.name for node in ast.walk(tree) if isinstance(node, defs)]
        assert not defined, f"{path.stem}: cell {i} defines {defined}: move it into wafer_lib"
        lambdas = [n for n in ast.walk(tree) if isinstance(n, ast.Lambda)]
        assert not lambdas, f"{path.stem}: cell {i} defines a lambda: move it into wafer_lib"


@pytest.mark.parametrize("path", NOTEBOOKS, ids=lambda p: p.stem)
def test_tables_and_glue_come_from_the_library(path):
    for i, source in enumerate(_code_cells(path)):
        assert not re.search(r"\|\s*-{3}", source), f"{path.stem}: cell {i} builds a Markdown table"
        assert not re.search(r"(?<![\w.])glue\(", source), f"{path.stem}: cell {i} calls glue()"
        assert "display(Markdown(" not in source, f"{path.stem}: cell {i} builds Markdown text"


def test_the_rules_catch_a_fat_cell(tmp_path):
    fat = "\n".join(f"x{i} = {i}" for i in range(MAX_CELL_LINES + 1))
    for source, match in (
        (fat, "lines"),
        ("def f():\n    return 1\n", "defines"),
        ("rows = ['|---|']\n", "Markdown table"),
        ("glue('k', 1)\n", "glue"),
    ):
        nb = {"cells": [{"cell_type": "code", "source": [source], "metadata": {}, "outputs": []}]}
        path = tmp_path / "fat.ipynb"
        path.write_text(json.dumps(nb))
        with pytest.raises(AssertionError, match=match):
            test_no_cell_is_long_or_defines_logic(path)
            test_tables_and_glue_come_from_the_library(path)
