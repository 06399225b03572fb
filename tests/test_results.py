"""Tests of wafer_lib.notebook.results: the provenance written beside every saved run."""

import json
import re
from dataclasses import dataclass

import numpy as np

from wafer_lib.experiments.records import Record
from wafer_lib.notebook import chapter
from wafer_lib.notebook.results import PROVENANCE_PACKAGES, provenance


def test_provenance_names_python_packages_and_commit():
    p = provenance()
    assert set(p) == {"python", "implementation", "platform", "packages", "commit"}
    assert list(p["packages"]) == list(PROVENANCE_PACKAGES)
    assert p["packages"]["numpy"] == np.__version__
    assert p["commit"] == "unknown" or re.fullmatch(r"[0-9a-f]{12}(\+dirty)?", p["commit"])
    json.dumps(p, allow_nan=False)  # plain JSON


@dataclass(frozen=True)
class DemoRun(Record):
    x: float


def test_chapter_save_writes_the_run_and_its_provenance(tmp_path):
    assert chapter.save(DemoRun(1.5), tmp_path / "run") is None
    assert (tmp_path / "run" / "demo_run.json").is_file()
    assert DemoRun.load(tmp_path / "run").x == 1.5
    written = json.loads((tmp_path / "run" / "provenance.json").read_text())
    assert written["packages"] == provenance()["packages"]
