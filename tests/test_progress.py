"""Progress lines: written only when enabled, never into the book's stored outputs."""

import io
import json
from pathlib import Path

import pytest

from wafer_lib import progress

ROOT = Path(__file__).resolve().parent.parent


class Tty(io.StringIO):
    def isatty(self):
        return True


def test_disabled_writes_nothing_and_yields_everything(monkeypatch):
    monkeypatch.setenv("WAFER_PROGRESS", "0")
    out = Tty()
    assert list(progress.iterate(range(5), "x", stream=out)) == [0, 1, 2, 3, 4]
    assert out.getvalue() == ""


@pytest.fixture
def no_delay(monkeypatch):
    monkeypatch.setattr(progress, "_DELAY_S", 0.0)


def test_a_short_loop_writes_nothing(monkeypatch):
    monkeypatch.setenv("WAFER_PROGRESS", "1")
    out = io.StringIO()
    assert list(progress.iterate(range(3), "x", stream=out)) == [0, 1, 2]
    assert out.getvalue() == ""


def test_enabled_writes_a_rewritten_line_and_a_final_count(monkeypatch, no_delay):
    monkeypatch.setenv("WAFER_PROGRESS", "1")
    out = io.StringIO()
    assert list(progress.iterate(range(3), "ILC trials", stream=out)) == [0, 1, 2]
    text = out.getvalue()
    assert text.startswith("\r[wafer_lib] ILC trials 1/3")
    assert text.endswith("\r[wafer_lib] ILC trials 3/3 done\n")


def test_an_early_stop_shows_how_far_the_loop_got(monkeypatch, no_delay):
    monkeypatch.setenv("WAFER_PROGRESS", "1")
    out = io.StringIO()
    for k in progress.iterate(iter(range(10)), "runs", stream=out):
        if k == 3:
            break
    assert out.getvalue().endswith("runs 4 done\n")  # no total for a plain iterator


def test_unset_follows_the_terminal(monkeypatch):
    monkeypatch.delenv("WAFER_PROGRESS", raising=False)
    monkeypatch.delitem(__import__("sys").modules, "ipykernel", raising=False)
    assert progress.enabled(Tty()) is True
    assert progress.enabled(io.StringIO()) is False


def test_unset_in_a_kernel_needs_a_jupyter_session(monkeypatch):
    monkeypatch.delenv("WAFER_PROGRESS", raising=False)
    monkeypatch.setitem(__import__("sys").modules, "ipykernel", object())
    monkeypatch.delenv("JPY_SESSION_NAME", raising=False)
    assert progress.enabled(io.StringIO()) is False  # papermill, nbval: no session
    monkeypatch.setenv("JPY_SESSION_NAME", "notebooks/ilc.ipynb")
    assert progress.enabled(io.StringIO()) is True


def test_a_bad_setting_fails(monkeypatch):
    monkeypatch.setenv("WAFER_PROGRESS", "sometimes")
    with pytest.raises(ValueError, match="WAFER_PROGRESS must be 0 or 1"):
        progress.enabled()


def test_the_learning_loops_report_progress(monkeypatch, capsys, no_delay):
    from wafer_lib.experiments.ilc import ilc_law, run_ilc_experiment
    from wafer_lib.machines.stage_a import StageA
    from wafer_lib.models.nominal_a import NominalModelA
    from wafer_lib.models.trajectory import scan_trajectory

    monkeypatch.setenv("WAFER_PROGRESS", "1")
    traj = scan_trajectory()
    law = ilc_law("norm_optimal", NominalModelA(), traj.n, q_cutoff_hz=500.0)
    run_ilc_experiment(StageA(), traj, law, 2)
    assert "[wafer_lib] ILC trials 3/3 done" in capsys.readouterr().err


def test_no_executed_book_notebook_holds_progress_text():
    executed = sorted((ROOT / "build" / "executed").glob("*.ipynb"))
    if not executed:
        pytest.skip("no executed notebooks (run make notebooks)")
    for path in executed:
        for cell in json.loads(path.read_text())["cells"]:
            for out in cell.get("outputs", []):
                text = "".join(out.get("text", ""))
                assert progress.PREFIX not in text, f"{path.name}: progress text in the outputs"
