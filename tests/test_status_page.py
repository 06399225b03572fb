"""The build-status page: run time, parameters and the versions each notebook ran with."""

import importlib.util
import json
from pathlib import Path

import nbformat

from wafer_lib.notebook.results import provenance

ROOT = Path(__file__).resolve().parent.parent
_spec = importlib.util.spec_from_file_location("status_page", ROOT / "scripts/status_page.py")
status_page = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(status_page)


def _executed(folder: Path, name: str, injected: dict, duration: float) -> Path:
    nb = nbformat.v4.new_notebook()
    cell = nbformat.v4.new_code_cell("seed: int = 0  # the seed\nv: float = 0.1  # a speed (m/s)")
    cell.metadata["tags"] = ["parameters"]
    nb.cells.append(cell)
    nb.metadata["papermill"] = {
        "duration": duration,
        "start_time": "2026-12-14T01:02:03.456",
        "parameters": injected,
        "exception": None,
    }
    nb.metadata["kernelspec"] = {"name": "python3", "language": "python", "display_name": "py"}
    nb.metadata["language_info"] = {"name": "python"}
    path = folder / "executed" / f"{name}.ipynb"
    path.parent.mkdir(parents=True, exist_ok=True)
    nbformat.write(nb, path)
    return path


def _provenance(folder: Path) -> None:
    """``provenance.json`` in a results folder, as chapter.save writes it beside a run."""
    folder.mkdir(parents=True, exist_ok=True)
    (folder / "provenance.json").write_text(json.dumps(provenance(), indent=2) + "\n")


def test_page_lists_durations_parameters_and_versions(tmp_path):
    a = _executed(tmp_path, "alpha", {"v": 0.25}, 12.34)
    b = _executed(tmp_path, "beta", {}, 1.0)
    _provenance(tmp_path / "results" / "alpha")
    text = status_page.status_page_text([b, a], pages={"alpha"})
    assert "| {doc}`alpha <alpha>` | ran | 12.3 | 2026-12-14 01:02:03 |" in text
    assert "| `beta` | ran | 1.0 |" in text  # not a page of the book: named, not linked
    assert "Total notebook run time: 13.3 s." in text
    assert "| `v` | float | `0.25` | papermill | a speed (m/s) |" in text
    assert "| `seed` | int | `0` | default | the seed |" in text
    prov = json.loads((tmp_path / "results/alpha/provenance.json").read_text())
    row = next(line for line in text.splitlines() if line.startswith("| `alpha` | 3."))
    assert prov["packages"]["numpy"] in row and prov["commit"] in row
    assert "| `beta` | not recorded |" in text
    assert f"The book's pages were built from commit `{prov['commit']}`." in text


def test_results_folder_can_be_given(tmp_path):
    a = _executed(tmp_path / "x", "alpha", {}, 1.0)
    _provenance(tmp_path / "elsewhere" / "alpha")
    assert "not recorded" in status_page.status_page_text([a])
    text = status_page.status_page_text([a], results=tmp_path / "elsewhere")
    assert "not recorded" not in text


def test_page_explains_a_notebook_run_at_another_commit(tmp_path):
    a = _executed(tmp_path, "alpha", {}, 1.0)
    _provenance(tmp_path / "results" / "alpha")
    prov_path = tmp_path / "results" / "alpha" / "provenance.json"
    prov = json.loads(prov_path.read_text())
    prov["commit"] = "0123456789ab+dirty"
    prov_path.write_text(json.dumps(prov))
    text = status_page.status_page_text([a])
    assert "ran before later commits" in text and "uncommitted changes" in text
