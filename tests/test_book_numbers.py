"""Tests of scripts/book_numbers.py: glued values and outputs of two builds, compared."""

from __future__ import annotations

import importlib.util
import json
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
_spec = importlib.util.spec_from_file_location("book_numbers", ROOT / "scripts/book_numbers.py")
book_numbers = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(book_numbers)

PREFIX = "application/papermill.record/"


def _glued(name: str, data: dict) -> dict:
    # the shape myst_nb.glue gives a display_data output in an executed notebook
    return {
        "output_type": "display_data",
        "metadata": {"scrapbook": {"name": name, "mime_prefix": PREFIX}},
        "data": {PREFIX + k: v for k, v in data.items()},
    }


def _notebook(folder: Path, rms: str, png: str = "iVBORw0KGgo=") -> None:
    cell = {
        "cell_type": "code",
        "source": [],
        "metadata": {},
        "outputs": [
            _glued("rms_nm", {"text/plain": f"'{rms}'"}),
            _glued("fig_x", {"image/png": png, "text/plain": "<Figure>"}),
            {"output_type": "stream", "name": "stdout", "text": ["N = 100\n"]},
        ],
    }
    folder.mkdir(parents=True, exist_ok=True)
    (folder / "ch.ipynb").write_text(json.dumps({"cells": [cell]}))


def test_reads_glued_text_figures_and_outputs(tmp_path):
    _notebook(tmp_path / "a", "2.04")
    got = book_numbers.numbers(tmp_path / "a")
    assert got["ch::rms_nm"] == "'2.04'"
    assert got["ch::fig_x"].startswith("<figure ") and got["ch::output1"] == "N = 100\n"


def test_compare_finds_a_changed_number_and_a_changed_figure(tmp_path, capsys):
    _notebook(tmp_path / "a", "2.04")
    _notebook(tmp_path / "b", "2.04")
    assert book_numbers.main(["--compare", str(tmp_path / "a"), str(tmp_path / "b")]) == 0
    _notebook(tmp_path / "c", "2.09", png="AAAA")
    assert book_numbers.main(["--compare", str(tmp_path / "a"), str(tmp_path / "c")]) == 1
    out = capsys.readouterr().out
    assert "ch::rms_nm: \"'2.04'\" -> \"'2.09'\"" in out and "ch::fig_x" in out
    ignored = ["--compare", "--ignore", "rms|fig", str(tmp_path / "a"), str(tmp_path / "c")]
    assert book_numbers.main(ignored) == 0
