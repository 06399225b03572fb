"""Tests of experiments.comparison: Table 1 layout, the claims check, learning and applying."""

import numpy as np
import pytest
from numpy.testing import assert_allclose

from wafer_lib.evaluation.metrics import METRIC_KEYS
from wafer_lib.evaluation.paper_a import CLAIMS, TABLE_1, table_1_values
from wafer_lib.experiments import comparison as cmp
from wafer_lib.machines.stage_a import StageA, StageAParams, comparison_machine
from wafer_lib.models.nominal_a import NominalModelA, nominal_feedforward
from wafer_lib.models.trajectory import ScanProfile, scan_trajectory
from wafer_lib.notebook.results import write_metrics, write_signals


def _fake_run(scale, ops):
    top = {k: scale * (i + 1) for i, k in enumerate(METRIC_KEYS)}
    return {
        **top,
        "operations_per_iteration": ops,
        "operations": 10 * ops,
        "converged": {k: 2 * v for k, v in top.items()},
    }


def test_method_values_picks_stage_and_operations_per_iteration():
    runs = {"ilc": _fake_run(1.0, 5), "ift": _fake_run(2.0, 7), "adaptive": _fake_run(3.0, 9)}
    paper = cmp.method_values(runs, "paper")
    conv = cmp.method_values(runs, "converged")
    assert paper["ift"]["peak_error_scan"] == 2.0
    assert conv["ift"]["peak_error_scan"] == 4.0
    assert paper["adaptive"]["operations"] == 9.0  # per iteration, not the total
    assert paper["ilc"]["rms_error_scan_std"] == 0.0
    with pytest.raises(ValueError, match="stage must be one of"):
        cmp.method_values(runs, "final")


def test_every_rank_claim_holds_on_the_papers_own_table():
    # Independent reference: paper A's Table 1 itself (row 8 per iteration, N = 1000); the
    # claims were transcribed from the text that reads these numbers.
    values = table_1_values(1000, per_iteration=True)
    results = cmp.rank_claims(values)
    assert len(results) == sum(c.direction is not None for c in CLAIMS)
    assert all(r.reproduced for r in results), [r.id for r in results if not r.reproduced]
    # and a claim fails when its method loses on one row
    worse = {m: dict(v) for m, v in values.items()}
    worse["ilc"]["peak_error_acceleration"] = 1.0
    verdict = {r.id: r.reproduced for r in cmp.rank_claims(worse)}
    assert verdict["ilc_best_peak_errors"] is False


def test_table_markdown_quotes_the_paper_beside_the_values():
    values = table_1_values(1000)
    text = cmp.table_1_markdown(values)
    assert "2NL" in text and "(20N + 210)L" in text and "40N" in text
    quoted = f"{TABLE_1['ilc'].peak_error_scan:.3g}".replace("-", "\u2212")  # a true minus
    assert f"(paper: {quoted})" in text and "e-" not in text
    assert len(text.splitlines()) == 2 + len(METRIC_KEYS) + 1
    assert all(line.count("|") == 7 for line in text.splitlines()), "six columns"


def test_load_runs_names_a_missing_run(tmp_path):
    with pytest.raises(FileNotFoundError, match="'ilc'"):
        cmp.load_runs(tmp_path)


def test_scaled_model_error_interpolates_and_checks_scale():
    nom = NominalModelA()
    base = comparison_machine()
    p0 = cmp.scaled_model_error(base, 0.0, nom)
    p1 = cmp.scaled_model_error(base, 1.0, nom)
    assert (p0.mass, p0.damping, p0.gain) == (nom.mass, nom.damping, nom.gain)
    assert_allclose([p1.mass, p1.damping, p1.gain], [base.mass, base.damping, base.gain])
    assert p0.delay_samples == base.delay_samples  # unmodelled dynamics kept
    with pytest.raises(ValueError, match="scale must keep"):
        cmp.scaled_model_error(base, 100.0, nom)
    with pytest.raises(ValueError, match="scale must be a finite number >= 0"):
        cmp.scaled_model_error(base, -1.0, nom)


@pytest.fixture(scope="module")
def short():
    return scan_trajectory(ScanProfile(scan_duration=0.08))


def test_learned_ilc_from_run_files_reproduces_its_trial(tmp_path, short):
    machine = StageA(StageAParams(noise_std=0.0, disturbance_std=0.0))
    learned = cmp.learn("ilc", machine, short, iterations=2)
    run = tmp_path / "ilc"
    write_metrics(run, {"iterations": 2})
    write_signals(run, "signals", {"u_ff": learned.u_ff})
    again = cmp.learned_from_run("ilc", run, short)
    a = cmp.method_trial(learned, machine, short)
    b = cmp.method_trial(again, machine, short)
    assert_allclose(a.error, b.error, atol=0.0)
    # two ILC cycles on a quiet, exact machine beat the nominal feedforward
    nominal = machine.run(short, nominal_feedforward(NominalModelA(), short))
    assert np.abs(a.error).max() < 0.5 * np.abs(nominal.error).max()


def test_learn_uses_the_runs_settings(short):
    machine = StageA(StageAParams(noise_std=0.0, disturbance_std=0.0))
    run = {
        "iterations": 2,
        "structure": {"harmonics": 1, "pitch": 0.024, "reading": "velocity", "kc": None},
        "settings": {"step_size": 0.5, "regularization": 1e-3},
    }
    learned = cmp.learn("ift", machine, short, run=run)
    assert learned.iterations == 2 and learned.structure.harmonics == 1
    assert learned.theta.size == learned.structure.n_parameters
    with pytest.raises(ValueError, match="method must be one of"):
        cmp.learn("mpc", machine, short)
    with pytest.raises(ValueError, match="iterations must be an integer >= 1, got 0"):
        cmp.learn("ilc", machine, short, iterations=0)
