"""Tests of wafer_lib.evaluation.paper_a: paper A's numbers and claims, transcribed."""

import dataclasses
import math
import re

import numpy as np
import pytest
from numpy.testing import assert_allclose

from wafer_lib.evaluation import metrics as M
from wafer_lib.evaluation import paper_a as P


def _formula_value(formula: str, n: int, n_iter: int) -> int:
    """Evaluate a row-8 formula string as printed ("2NL", "(20N + 210)L") for N, L."""
    expr = re.sub(r"(?<=[0-9NL)])(?=[NL(])", "*", formula.replace(" ", ""))
    assert re.fullmatch(r"[0-9NL()+*]+", expr), formula
    return int(eval(expr, {"__builtins__": {}}, {"N": n, "L": n_iter}))


def test_keys_line_up_with_paper_a_metrics():
    # the comparison table puts TABLE_1[m].metrics()[k] beside paper_a_metrics(...)[k]
    n = 600
    t = P.PAPER_A.Ts * np.arange(n)
    phase = np.array(["rest"] * 50 + ["acceleration"] * 100 + ["scan"] * 450)
    r = P.PAPER_A.scan_velocity * np.maximum(t - 0.02, 0.0)
    e = 1e-8 * np.sin(2 * np.pi * 7 * t)
    computed = M.paper_a_metrics(
        t, r, e, 0 * t, 0.1 + 0 * t, phase, P.PAPER_A.Ts, P.PAPER_A.scan_velocity, 800.0
    )
    for col in P.TABLE_1.values():
        assert list(col.metrics()) == list(computed)
    assert list(P.TABLE_1_ROWS) == [*computed, "operations"]
    assert tuple(computed) == M.METRIC_KEYS


def test_table_1_spot_checks_against_paper_text():
    # Paper A, Table 1, as printed:
    # "1. Peak error during scan phase (m)  1.83×10^{-7}  5.25×10^{-7}  2.18×10^{-7}"
    assert P.TABLE_1["ilc"].peak_error_scan == 1.83e-7
    assert P.TABLE_1["ift"].peak_error_scan == 5.25e-7
    assert P.TABLE_1["adaptive"].peak_error_scan == 2.18e-7
    # "2. RMS error during scan phase (m)  1.4×10^{-9}  3.28×10^{-9}  1.18×10^{-9}"
    assert P.TABLE_1["ilc"].rms_error_scan == 1.4e-9
    assert P.TABLE_1["adaptive"].rms_error_scan == 1.18e-9
    # "3. Settling time (s)  0  0.063  0.056"
    assert [c.settling_time for c in P.TABLE_1.values()] == [0.0, 0.063, 0.056]
    # "4. Peak error (m)  2.92×10^{-7}  3.46×10^{-6}  1.12×10^{-6}"
    assert P.TABLE_1["ift"].peak_error_acceleration == 3.46e-6
    # "5. Mean squared sensitivity  1.88×10^{-12}  8.78×10^{-13}  1.16×10^{-12}"
    assert P.TABLE_1["ift"].mean_squared_sensitivity == 8.78e-13
    # "6a. ... (overall) (V^2)  3.89×10^4  4.32×10^4  4.78×10^4"
    assert P.TABLE_1["adaptive"].energy_beyond_bandwidth == 4.78e4
    # "6b. ... (ff only) (V^2)  1.03×10^4  6.36×10^2  7.74×10^2"
    assert [c.energy_beyond_bandwidth_ff for c in P.TABLE_1.values()] == [1.03e4, 636.0, 774.0]
    # "7a. Peak control effort (overall) (V)  2.51  2.47  2.46"
    assert [c.peak_effort for c in P.TABLE_1.values()] == [2.51, 2.47, 2.46]
    # "7b. Peak control effort (feedforward only) (V)  2.44  2.44  2.47"
    assert [c.peak_effort_ff for c in P.TABLE_1.values()] == [2.44, 2.44, 2.47]
    # "8. Computational complexity ...  $2NL$  $(20N + 210)L$  $40N$"
    assert [c.operations for c in P.TABLE_1.values()] == ["2NL", "(20N + 210)L", "40N"]
    assert [c.method for c in P.TABLE_1.values()] == ["ILC", "IFT", "Adaptive"]
    # Comparison section: "ILC are from after 9 cycles ... IFT are after 10 cycles"
    assert [c.iterations for c in P.TABLE_1.values()] == [9, 10, 1]


def test_every_table_value_is_finite_and_units_given():
    for col in P.TABLE_1.values():
        assert all(math.isfinite(v) and v >= 0 for v in col.metrics().values())
    for key, row in P.TABLE_1_ROWS.items():
        assert row.row and row.label
        if key not in ("mean_squared_sensitivity", "operations"):
            assert row.paper_unit in ("m", "s", "V", "V^2")
    assert [r.row for r in P.TABLE_1_ROWS.values()] == [
        "1", "2", "3", "4", "5", "6a", "6b", "7a", "7b", "8"
    ]  # fmt: skip


@pytest.mark.parametrize("method", P.METHODS)
@pytest.mark.parametrize(("n", "n_iter"), [(1, 1), (1228, 9), (5000, 10), (2500, 37)])
def test_operations_count_matches_printed_formula(method, n, n_iter):
    formula = P.TABLE_1[method].operations
    assert P.operations_count(method, n, n_iter) == _formula_value(formula, n, n_iter)


def test_operations_count_hand_values():
    # 2NL, (20N + 210)L, 40N at N = 1000, L = 9: 18000, 181890, 40000 (by hand)
    assert [P.operations_count(m, 1000, 9) for m in P.METHODS] == [18000, 181890, 40000]


def test_operations_count_rejects_bad_input():
    with pytest.raises(ValueError, match=r"^method must be one of .*got 'pid'"):
        P.operations_count("pid", 10)
    with pytest.raises(ValueError, match=r"^n_samples must be an integer >= 1, got 0"):
        P.operations_count("ilc", 0)
    with pytest.raises(ValueError, match=r"^n_iterations must be an integer >= 1, got 2.5"):
        P.operations_count("ift", 10, 2.5)


def test_constants_of_eqs_2_and_3():
    c = P.PAPER_A
    # Eq (2): P(s) = 11.7 / (5.3 s^2 + 7.2 s)
    assert c.plant_numerator == (11.7,)
    assert c.plant_denominator == (5.3, 7.2, 0.0)
    assert (c.gain, c.mass, c.damping) == (11.7, 5.3, 7.2)
    # Eq (3): C(s) = 30000 (1 + 2/s + 0.012 s) = (360 s^2 + 30000 s + 60000) / s
    assert_allclose(c.pid_numerator, (360.0, 30000.0, 60000.0), rtol=1e-15)
    assert c.pid_denominator == (1.0, 0.0)
    s = 1j * 2 * np.pi * 50.0
    assert_allclose(
        np.polyval(c.pid_numerator, s) / np.polyval(c.pid_denominator, s),
        30000 * (1 + 2 / s + 0.012 * s),
        rtol=1e-14,
    )
    # "T_s = 0.0004 s", "v = 0.1875 m/s", metric 3 "within 0.01v"
    assert (c.Ts, c.scan_velocity, c.settling_fraction) == (0.0004, 0.1875, 0.01)
    assert_allclose(c.nyquist, np.pi / 0.0004)


def test_constants_give_the_127_hz_crossover_the_library_uses():
    # independent check that Eqs (2)-(3) are transcribed consistently with the ~2 pi 127 rad/s
    # bandwidth the callers pass: |P(jw) C(jw)| = 1 (continuous time) near 127 Hz
    c = P.PAPER_A
    w = 2 * np.pi * np.linspace(100.0, 160.0, 60001)
    s = 1j * w
    loop = np.polyval(c.plant_numerator, s) / np.polyval(c.plant_denominator, s)
    loop = loop * np.polyval(c.pid_numerator, s) / np.polyval(c.pid_denominator, s)
    crossover_hz = w[np.argmin(np.abs(np.abs(loop) - 1.0))] / (2 * np.pi)
    assert_allclose(crossover_hz, 127.1, atol=0.1)


def test_claims_have_unique_ids_and_valid_fields():
    ids = [c.id for c in P.CLAIMS]
    assert len(ids) == len(set(ids))
    assert all(re.fullmatch(r"[a-z][a-z0-9_]*", i) for i in ids)
    for c in P.CLAIMS:
        assert c.statement and c.source and c.method in P.METHODS
        assert set(c.versus) <= set(P.METHODS) - {c.method}
        assert set(c.rows) <= set(P.TABLE_1_ROWS)
        assert c.direction in (None, "lower", "higher")
        if c.direction is not None:
            assert c.rows and c.versus


@pytest.mark.parametrize("per_iteration", [True, False])
def test_paper_rank_claims_hold_on_paper_table(per_iteration):
    # the paper's own claims must hold on its own Table 1: catches transcription slips
    values = P.table_1_values(1228, per_iteration=per_iteration)
    checked = [c for c in P.CLAIMS if c.direction is not None]
    assert len(checked) >= 10
    for claim in checked:
        assert P.claim_holds(claim, values), claim.id


def test_claim_holds_detects_a_violation_and_rejects_qualitative():
    values = P.table_1_values(1000)
    claim = next(c for c in P.CLAIMS if c.id == "ilc_best_peak_errors")
    values["adaptive"]["peak_error_acceleration"] = 1e-7  # now below ILC's 2.92e-7
    assert not P.claim_holds(claim, values)
    # ILC's total count 2NL exceeds 40N once L > 20 (Table 1 row 8), breaking the claim
    ops = next(c for c in P.CLAIMS if c.id == "ilc_least_operations")
    values["ilc"]["operations"] = P.operations_count("ilc", 1000, 21)
    assert not P.claim_holds(ops, values)
    qualitative = next(c for c in P.CLAIMS if c.direction is None)
    with pytest.raises(ValueError, match=r"^claim must have direction .*got None"):
        P.claim_holds(qualitative, values)


def test_table_is_read_only():
    with pytest.raises(TypeError):
        P.TABLE_1["ilc"] = P.TABLE_1["ift"]
    with pytest.raises(dataclasses.FrozenInstanceError):
        P.TABLE_1["ilc"].peak_effort = 0.0
