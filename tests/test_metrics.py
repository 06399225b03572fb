"""Tests of evaluation.metrics: paper A's metrics 1-7 on signals whose answers are known."""

import json
import math

import numpy as np
import pytest
from numpy.testing import assert_allclose, assert_array_equal

from wafer_lib.evaluation import metrics as M

TS = 4e-4  # paper A sampling time, below Eq (3)
V = 0.1875  # paper A scan velocity, Problem Formulation
W_B = 2 * np.pi * 127.0  # gain crossover of paper A's PID loop (computed by the caller)


def _phase(n_rest: int, n_acc: int, n_scan: int) -> np.ndarray:
    return np.array(["rest"] * n_rest + ["acceleration"] * n_acc + ["scan"] * n_scan)


def _centred_cos(amplitude: float, freq: float, n: int, Ts: float = TS) -> np.ndarray:
    """Whole-period cosine symmetric about the window centre, so x[0] == x[N-1]."""
    return amplitude * np.cos(2 * np.pi * freq * Ts * (np.arange(n) - (n - 1) / 2))


def _trial(n_rest=50, n_acc=150, n_scan=800, seed=0):
    """A synthetic trial (not a simulation): ramp reference, small error, smooth efforts."""
    rng = np.random.default_rng(seed)
    n = n_rest + n_acc + n_scan
    t = TS * np.arange(n)
    r = V * np.maximum(t - 0.05, 0.0)
    e = 1e-8 * rng.standard_normal(n)
    u_ff = 0.1 + 0.01 * np.sin(2 * np.pi * 3 * t)
    u_fb = 0.02 * rng.standard_normal(n)
    return t, r, e, u_fb, u_ff, _phase(n_rest, n_acc, n_scan)


# --- metrics 1, 2, 4, 7: windows on constructed signals --------------------------------------


def test_peaks_select_their_phase_window():
    # hand-built: the largest |e| of each phase sits at a known sample, with a sign flip
    phase = _phase(3, 4, 5)
    e = np.zeros(12)
    e[1] = 9.0  # rest: must be ignored by both peaks
    e[4] = -3.0  # acceleration peak (|.| = 3)
    e[5] = 2.0
    e[8] = -1.5  # scan peak (|.| = 1.5)
    e[11] = 1.0
    assert M.peak_error_acceleration(e, phase) == 3.0
    assert M.peak_error_scan(e, phase) == 1.5


def test_peak_error_acceleration_covers_every_acceleration_segment():
    # two acceleration segments (accelerate, scan, decelerate): the peak is in the second
    phase = np.array(["rest", "acceleration", "scan", "scan", "acceleration", "rest"])
    e = np.array([0.0, 1.0, 0.0, 0.0, -4.0, 7.0])
    assert M.peak_error_acceleration(e, phase) == 4.0


def test_rms_error_scan_of_whole_period_sinusoid():
    # RMS of A sin over whole periods is A / sqrt(2) exactly (discrete orthogonality)
    n_scan = 800
    phase = _phase(10, 20, n_scan)
    e = np.full(phase.size, 5.0)  # large outside the scan: must not count
    e[30:] = 3e-9 * np.sin(2 * np.pi * 8 * np.arange(n_scan) / n_scan)
    assert_allclose(M.rms_error_scan(e, phase), 3e-9 / np.sqrt(2), rtol=1e-12)


def test_rms_keeps_a_constant_offset():
    # a constant offset c in the scan is tracking error: RMS = c, not 0
    phase = _phase(0, 2, 4)
    e = np.array([1.0, 1.0, 2e-9, 2e-9, 2e-9, 2e-9])
    assert_allclose(M.rms_error_scan(e, phase), 2e-9, rtol=1e-12)


def test_peak_effort_is_over_all_samples():
    assert M.peak_effort(np.array([0.1, -2.51, 2.4])) == 2.51


# --- metric 3: settling on a constructed velocity-error profile ------------------------------


def _error_from_velocity(ev_scan: np.ndarray, n_before: int, Ts: float = TS) -> np.ndarray:
    """Error whose backward difference over the scan is ev_scan (pre-scan error constant)."""
    e = np.zeros(n_before + ev_scan.size)
    e[n_before:] = np.cumsum(ev_scan) * Ts
    return e


def test_settling_time_of_constructed_profile():
    # velocity error 10x the band for 25 samples from the scan start, then 0.1x the band:
    # it settles at exactly 25 samples after the scan start
    tol = 0.01 * V
    ev = np.full(500, 0.1 * tol)
    ev[:25] = 10 * tol
    ev[:25:2] *= -1  # sign alternation: the metric is on |de/dt|
    phase = _phase(20, 80, 500)
    e = _error_from_velocity(ev, 100)
    assert_allclose(M.settling_time(e, phase, TS, V), 25 * TS, rtol=1e-12)


def test_settling_time_zero_when_within_from_first_sample():
    ev = np.full(300, 0.5 * 0.01 * V)
    e = _error_from_velocity(ev, 50)
    assert M.settling_time(e, _phase(10, 40, 300), TS, V) == 0.0


def test_settling_time_inf_when_last_sample_outside():
    # within the band everywhere except the very last scan sample: it never settles
    ev = np.zeros(300)
    ev[-1] = 2 * 0.01 * V
    e = _error_from_velocity(ev, 50)
    st = M.settling_time(e, _phase(10, 40, 300), TS, V)
    assert st == math.inf
    assert json.loads(json.dumps({"settling_time": st}))["settling_time"] == math.inf


def test_settling_uses_backward_difference_at_scan_start():
    # only the step between the last acceleration sample and the first scan sample is large.
    # A backward difference puts it at the first scan sample -> settles one sample later;
    # a forward difference would miss it (0.0).
    phase = _phase(5, 5, 20)
    e = np.zeros(30)
    e[10:] = 1e-5  # jump of 1e-5 m in one sample: 0.025 m/s >> 0.01 v
    assert_allclose(M.settling_time(e, phase, TS, V), TS, rtol=1e-12)


def test_settling_band_is_inclusive():
    # dyadic numbers make |de/dt| == tol * v exactly: within the band -> 0
    phase = np.array(["acceleration"] + ["scan"] * 4)
    e = 0.125 * np.arange(5.0)  # increments 0.125, Ts 0.25 -> |de/dt| = 0.5 = 0.5 * 1.0
    assert M.settling_time(e, phase, 0.25, 1.0, tolerance=0.5) == 0.0
    assert M.settling_time(e, phase, 0.25, 1.0, tolerance=0.25) == math.inf


def test_settling_judges_first_scan_segment_only():
    # scan, acceleration, scan: a violation in the second scan segment is ignored
    phase = np.array(["rest"] * 2 + ["scan"] * 10 + ["acceleration"] * 3 + ["scan"] * 10)
    e = np.zeros(phase.size)
    e[20] = 1.0  # huge velocity error inside the second scan segment
    assert M.settling_time(e, phase, TS, V) == 0.0
    e[5] = 1.0  # in the first segment: out at samples 5 and 6 -> settled from sample 7
    assert_allclose(M.settling_time(e, phase, TS, V), (7 - 2) * TS, rtol=1e-12)


def test_settling_when_scan_starts_at_sample_zero():
    # no value at sample 0; the value at sample 1 is out -> settled from sample 2 = 2 Ts
    e = np.array([0.0, 1.0, 1.0, 1.0])
    assert_allclose(M.settling_time(e, ["scan"] * 4, TS, V), 2 * TS, rtol=1e-12)
    with pytest.raises(ValueError, match="at least 2 'scan' samples"):
        M.settling_time(np.zeros(3), ["scan", "rest", "rest"], TS, V)


def test_velocity_error_is_backward_difference():
    e = np.array([0.0, 2e-6, 3e-6, 1e-6])
    assert_allclose(M.velocity_error(e, TS), np.array([2e-6, 1e-6, -2e-6]) / TS, rtol=1e-12)


# --- spectra: Parseval, sinusoids, detrending ------------------------------------------------


@pytest.mark.parametrize("n", [1000, 1001])
def test_band_energy_parseval_full_band(n):
    # one-sided integral over [0, pi/Ts] = pi * Ts * sum x^2 exactly (half of 2 pi int x^2)
    x = np.random.default_rng(n).standard_normal(n)
    energy = M.band_energy(x, TS, 0.0, np.pi / TS, detrend="none")
    assert_allclose(energy, np.pi * TS * np.sum(x**2), rtol=1e-12)


@pytest.mark.parametrize("detrend", M.DETRENDS)
def test_energy_of_sinusoid_beyond_and_inside_band(detrend):
    # Parseval: a whole-period sinusoid of amplitude A over T = N Ts has one-sided energy
    # pi A^2 T / 2 at its bin; 500 Hz is beyond w_B, 50 Hz inside
    n, amp = 2500, 0.01
    beyond = M.energy_beyond_bandwidth(_centred_cos(amp, 500.0, n), TS, W_B, detrend=detrend)
    assert_allclose(beyond, np.pi * amp**2 * n * TS / 2, rtol=1e-12)
    inside = M.energy_beyond_bandwidth(_centred_cos(amp, 50.0, n), TS, W_B, detrend=detrend)
    assert inside < 1e-20 * beyond


def test_band_edges_are_inclusive_and_weighted():
    # N = 8: bins k = 0..4; a cosine at bin 2 of amplitude 1 has |X_2|^2 dw = pi T / 2
    n, Ts = 8, 0.125
    x = np.cos(2 * np.pi * 2 * np.arange(n) / n)
    dw = 2 * np.pi / (n * Ts)
    assert_allclose(M.band_energy(x, Ts, 2 * dw, 2 * dw, detrend="none"), np.pi / 2, rtol=1e-12)
    assert M.band_energy(x, Ts, 2.5 * dw, np.pi / Ts, detrend="none") < 1e-28
    # Nyquist cosine (-1)^n: full-band energy pi Ts sum x^2 = pi, all in the half-weight bin
    alt = (-1.0) ** np.arange(n)
    assert_allclose(M.band_energy(alt, Ts, 4 * dw, np.pi / Ts, detrend="none"), np.pi)


def test_one_sided_spectrum_grid_and_scaling():
    x = np.random.default_rng(1).standard_normal(10)
    omega, X = M.one_sided_spectrum(x, TS, detrend="none")
    assert_allclose(omega, 2 * np.pi * np.arange(6) / (10 * TS))
    assert_allclose(omega[-1], np.pi / TS)
    assert_allclose(X, TS * np.fft.fft(x)[:6])


def test_endpoint_detrend_equals_spectrum_of_in_window_increments():
    # Notes of one_sided_spectrum: (1 - exp(-j w Ts)) DFT(x_d)_k = D_k + s for k != 0,
    # D = DFT of x[n] - x[n-1] (n >= 1; 0 at n = 0), s = (x[N-1] - x[0]) / (N - 1)
    n = 64
    x = np.cumsum(np.random.default_rng(2).standard_normal(n)) + 3.0
    _, X = M.one_sided_spectrum(x, 1.0)
    k = np.arange(X.size)
    increments = np.concatenate([[0.0], np.diff(x)])
    D = np.fft.rfft(increments)
    s = (x[-1] - x[0]) / (n - 1)
    lhs = (1 - np.exp(-2j * np.pi * k / n)) * X
    assert_allclose(lhs[1:], D[1:] + s, rtol=1e-10, atol=1e-10)


def test_raw_dft_wraparound_inflation_measured():
    # Effort that starts at 0 and ends at h = 7.2 * 0.1875 / 11.7 V (the scan-level
    # feedforward (b v)/k of paper A's Eq 2 plant), via a 0.1 s raised-cosine step, plus a
    # 500 Hz cosine of 0.01 V. True energy beyond w_B: the cosine's pi A^2 T / 2 (Parseval);
    # the smooth step has almost none.
    n, amp = 2500, 0.01
    h = 7.2 * V / 11.7
    t = TS * np.arange(n)
    s = np.clip((t - 0.1) / 0.1, 0.0, 1.0)
    step = h * (0.5 - 0.5 * np.cos(np.pi * s))
    u = step + _centred_cos(amp, 500.0, n)
    truth = np.pi * amp**2 * n * TS / 2
    # the wrap-around jump h has |X_k| = Ts h / (2 sin(w_k Ts / 2)): predicted extra energy
    omega = 2 * np.pi * np.arange(n // 2 + 1) / (n * TS)
    c = np.where(np.arange(omega.size) == n // 2, 0.5, 1.0)
    band = omega >= W_B
    jump = np.sum(c[band] * (TS * h / (2 * np.sin(omega[band] * TS / 2))) ** 2) * 2 * np.pi
    jump /= n * TS
    raw = M.energy_beyond_bandwidth(u, TS, W_B, detrend="none")
    clean = M.energy_beyond_bandwidth(u, TS, W_B)  # default: endpoints
    assert_allclose(clean, truth, rtol=1e-4)
    assert_allclose(raw, truth + jump, rtol=1e-3)
    assert_allclose(jump, h**2 / W_B, rtol=0.01)  # the 1/w^2 tail integrates to h^2 / w_B
    # measured inflation: raw / endpoints = 1.106 here (+1.66e-5 V^2 s of 1.57e-4)
    assert_allclose(raw / clean, 1.106, atol=1e-3)
    # on the smooth step alone the raw number is >1e6 times the detrended one
    step_raw = M.energy_beyond_bandwidth(step, TS, W_B, detrend="none")
    step_clean = M.energy_beyond_bandwidth(step, TS, W_B)
    assert step_raw > 1e6 * step_clean


# --- metric 5, Eq (6) ------------------------------------------------------------------------


@pytest.mark.parametrize("n", [512, 513])
def test_mean_squared_sensitivity_of_circular_difference(n):
    # e = r - q^-1 r (circular) gives E/R = 1 - exp(-j w Ts) exactly, |.|^2 = 4 sin^2(w Ts/2);
    # the weighted sum equals the integral int_0^{pi/Ts} 4 sin^2(w Ts / 2) dw = 2 pi / Ts for
    # even N (bins k = 1..N/2-1 sum to N-2, the half-weight Nyquist bin adds 2)
    r = np.random.default_rng(n).standard_normal(n)
    e = r - np.roll(r, 1)
    ms = M.mean_squared_sensitivity(r, e, TS, detrend="none")
    k = np.arange(1, n // 2 + 1)
    c = np.where(2 * k == n, 0.5, 1.0)
    expected = np.sum(c * 4 * np.sin(np.pi * k / n) ** 2) * 2 * np.pi / (n * TS)
    assert_allclose(ms, expected, rtol=1e-10)
    if n % 2 == 0:
        assert_allclose(ms, 2 * np.pi / TS, rtol=1e-10)


@pytest.mark.parametrize("detrend", M.DETRENDS)
def test_mean_squared_sensitivity_of_static_gain(detrend):
    # e = g r: E/R = g at every bin for either detrend (both are linear) -> g^2 (N/2) dw
    n, g = 400, 1e-3
    t = TS * np.arange(n)
    r = V * t + 1e-4 * np.random.default_rng(3).standard_normal(n)
    ms = M.mean_squared_sensitivity(r, g * r, TS, detrend=detrend)
    assert_allclose(ms, g**2 * (n / 2 - 0.5) * 2 * np.pi / (n * TS), rtol=1e-10)


def test_mean_squared_sensitivity_excludes_bins_without_reference():
    # r excites bins 3 and 10 only; e = circular difference of r. Bins where R is round-off
    # are excluded, so M_s sums |1 - exp(-j w Ts)|^2 dw over bins 3 and 10 alone.
    n = 256
    k = np.arange(n)
    r = 2.0 + np.cos(2 * np.pi * 3 * k / n) + 0.5 * np.sin(2 * np.pi * 10 * k / n)
    e = r - np.roll(r, 1)
    ms = M.mean_squared_sensitivity(r, e, TS, detrend="none")
    expected = sum(4 * np.sin(np.pi * b / n) ** 2 for b in (3, 10)) * 2 * np.pi / (n * TS)
    assert_allclose(ms, expected, rtol=1e-9)


# --- the one-trial bundle --------------------------------------------------------------------


def test_paper_a_metrics_keys_types_and_values():
    t, r, e, u_fb, u_ff, phase = _trial()
    m = M.paper_a_metrics(t, r, e, u_fb, u_ff, phase, TS, V, W_B)
    assert list(m) == list(M.METRIC_KEYS)
    assert all(type(v) is float for v in m.values())
    json.dumps(m)
    # each entry is the function of the same name (rows 6b, 7b on u_ff; 6a, 7a on u_fb + u_ff)
    assert m["peak_error_scan"] == M.peak_error_scan(e, phase)
    assert m["rms_error_scan"] == M.rms_error_scan(e, phase)
    assert m["settling_time"] == M.settling_time(e, phase, TS, V)
    assert m["peak_error_acceleration"] == M.peak_error_acceleration(e, phase)
    assert m["mean_squared_sensitivity"] == M.mean_squared_sensitivity(r, e, TS)
    assert m["energy_beyond_bandwidth"] == M.energy_beyond_bandwidth(u_fb + u_ff, TS, W_B)
    assert m["energy_beyond_bandwidth_ff"] == M.energy_beyond_bandwidth(u_ff, TS, W_B)
    assert m["peak_effort"] == M.peak_effort(u_fb + u_ff)
    assert m["peak_effort_ff"] == M.peak_effort(u_ff)


def test_paper_a_metrics_overall_effort_is_the_sum():
    # u_fb = -u_ff + 0.05: the overall effort is 0.05 V, far below either part
    t, r, e, _, u_ff, phase = _trial()
    m = M.paper_a_metrics(t, r, e, 0.05 - u_ff, u_ff, phase, TS, V, W_B)
    assert_allclose(m["peak_effort"], 0.05, rtol=1e-12)
    assert m["energy_beyond_bandwidth"] < 1e-25


def test_paper_a_metrics_detrend_none_changes_only_rows_5_and_6():
    t, r, e, u_fb, u_ff, phase = _trial()
    a = M.paper_a_metrics(t, r, e, u_fb, u_ff, phase, TS, V, W_B)
    b = M.paper_a_metrics(t, r, e, u_fb, u_ff, phase, TS, V, W_B, detrend="none")
    changed = {k for k in M.METRIC_KEYS if a[k] != b[k]}
    assert changed == {
        "mean_squared_sensitivity",
        "energy_beyond_bandwidth",
        "energy_beyond_bandwidth_ff",
    }


# --- bad inputs ------------------------------------------------------------------------------


@pytest.mark.parametrize("name", ["t", "reference", "error", "u_fb", "u_ff"])
def test_paper_a_metrics_rejects_non_finite(name):
    args = dict(zip(["t", "reference", "error", "u_fb", "u_ff", "phase"], _trial(), strict=True))
    bad = args[name].copy()
    bad[7] = np.nan
    args[name] = bad
    with pytest.raises(ValueError, match=rf"^{name} must contain only finite values, got .*nan"):
        M.paper_a_metrics(**args, Ts=TS, scan_velocity=V, bandwidth=W_B)


@pytest.mark.parametrize("name", ["t", "reference", "error", "u_fb", "u_ff", "phase"])
def test_paper_a_metrics_rejects_mismatched_lengths(name):
    args = dict(zip(["t", "reference", "error", "u_fb", "u_ff", "phase"], _trial(), strict=True))
    args[name] = args[name][:-1]
    with pytest.raises(ValueError, match=rf"same length: .*{name} has 999"):
        M.paper_a_metrics(**args, Ts=TS, scan_velocity=V, bandwidth=W_B)


def test_single_metrics_name_both_mismatched_signals():
    with pytest.raises(ValueError, match=r"error has 3, phase has 2"):
        M.peak_error_scan([0.0, 1.0, 2.0], ["scan", "scan"])
    with pytest.raises(ValueError, match=r"reference has 3, error has 2"):
        M.mean_squared_sensitivity([0.0, 1.0, 2.0], [0.0, 1.0], TS)


@pytest.mark.parametrize("Ts", [0.0, -4e-4, np.inf, np.nan])
def test_rejects_bad_Ts(Ts):
    t, r, e, u_fb, u_ff, phase = _trial()
    with pytest.raises(ValueError, match=r"^Ts must be a finite number > 0, got"):
        M.paper_a_metrics(t, r, e, u_fb, u_ff, phase, Ts, V, W_B)
    with pytest.raises(ValueError, match=r"^Ts must be"):
        M.energy_beyond_bandwidth(u_ff, Ts, W_B)
    with pytest.raises(ValueError, match=r"^Ts must be"):
        M.settling_time(e, phase, Ts, V)


@pytest.mark.parametrize("bandwidth", [0.0, -1.0, np.pi / TS, 1e5, np.nan])
def test_rejects_bandwidth_outside_zero_nyquist(bandwidth):
    t, r, e, u_fb, u_ff, phase = _trial()
    with pytest.raises(ValueError, match=r"^bandwidth must .*Nyquist"):
        M.paper_a_metrics(t, r, e, u_fb, u_ff, phase, TS, V, bandwidth)
    with pytest.raises(ValueError, match=r"^bandwidth must"):
        M.energy_beyond_bandwidth(u_ff, TS, bandwidth)


@pytest.mark.parametrize("missing", ["scan", "acceleration"])
def test_rejects_empty_phase_window(missing):
    t, r, e, u_fb, u_ff, phase = _trial()
    phase = np.where(phase == missing, "rest", phase)
    with pytest.raises(ValueError, match=rf"^phase must contain '{missing}' samples, got none"):
        M.paper_a_metrics(t, r, e, u_fb, u_ff, phase, TS, V, W_B)


def test_rejects_unknown_phase_label_quoting_it():
    t, r, e, u_fb, u_ff, phase = _trial()
    phase = phase.astype("<U12")
    phase[300] = "cruise"
    with pytest.raises(ValueError, match=r"^phase must be one of .*got 'cruise'"):
        M.paper_a_metrics(t, r, e, u_fb, u_ff, phase, TS, V, W_B)
    with pytest.raises(ValueError, match=r"got 'Scan'"):
        M.rms_error_scan([1.0, 2.0], ["scan", "Scan"])
    with pytest.raises(ValueError, match=r"^phase must be 1-dimensional"):
        M.peak_error_scan([1.0, 2.0], [["scan", "scan"]])


@pytest.mark.parametrize("velocity", [0.0, -V, np.nan])
def test_rejects_bad_scan_velocity(velocity):
    t, r, e, u_fb, u_ff, phase = _trial()
    with pytest.raises(ValueError, match=r"^scan_velocity must be a finite number > 0"):
        M.paper_a_metrics(t, r, e, u_fb, u_ff, phase, TS, velocity, W_B)


def test_rejects_bad_tolerance_and_detrend():
    t, r, e, u_fb, u_ff, phase = _trial()
    with pytest.raises(ValueError, match=r"^tolerance must be a finite number > 0, got 0.0"):
        M.paper_a_metrics(t, r, e, u_fb, u_ff, phase, TS, V, W_B, settling_tolerance=0.0)
    with pytest.raises(ValueError, match=r"^detrend must be one of .*got 'linear'"):
        M.paper_a_metrics(t, r, e, u_fb, u_ff, phase, TS, V, W_B, detrend="linear")
    with pytest.raises(ValueError, match=r"^detrend must be one of .*got 'mean'"):
        M.one_sided_spectrum(u_ff, TS, detrend="mean")


def test_rejects_non_uniform_time():
    t, r, e, u_fb, u_ff, phase = _trial()
    t = t.copy()
    t[500:] += 1e-5
    with pytest.raises(ValueError, match=r"^t must be uniformly spaced by Ts=0.0004, got step"):
        M.paper_a_metrics(t, r, e, u_fb, u_ff, phase, TS, V, W_B)


def test_rejects_reference_without_content_and_bad_floor():
    with pytest.raises(ValueError, match=r"^reference must have spectral content above DC"):
        M.mean_squared_sensitivity(np.full(100, 0.3), np.zeros(100), TS, detrend="none")
    ramp = V * TS * np.arange(100.0)  # the endpoint line *is* the ramp: nothing remains
    with pytest.raises(ValueError, match=r"^reference must have spectral content"):
        M.mean_squared_sensitivity(ramp, np.zeros(100), TS)
    for floor in (-0.1, 1.0, np.nan):
        with pytest.raises(ValueError, match=r"^reference_floor must"):
            M.mean_squared_sensitivity(ramp + np.sin(ramp), ramp, TS, reference_floor=floor)


def test_rejects_bad_band_and_short_signals():
    x = np.ones(10)
    with pytest.raises(ValueError, match=r"^omega_low must be <= omega_high"):
        M.band_energy(x, TS, 200.0, 100.0)
    with pytest.raises(ValueError, match=r"^omega_high must lie in"):
        M.band_energy(x, TS, 0.0, 2 * np.pi / TS)
    with pytest.raises(ValueError, match=r"^x must have at least 2 samples"):
        M.one_sided_spectrum([1.0], TS)
    with pytest.raises(ValueError, match=r"^u must have at least 1 sample"):
        M.peak_effort([])
    with pytest.raises(ValueError, match=r"^u must contain only finite values, got .*inf"):
        M.peak_effort([1.0, np.inf])
    with pytest.raises(ValueError, match=r"^error must have at least 2 samples"):
        M.velocity_error([1.0], TS)


def test_phase_list_and_array_agree():
    e = np.array([0.0, 2.0, -3.0])
    labels = ["acceleration", "scan", "scan"]
    assert_array_equal(M.peak_error_scan(e, labels), M.peak_error_scan(e, np.array(labels)))


def test_band_floor_keeps_the_band_where_the_reference_has_content():
    # e = 0.5 r plus white noise: where r has content, |E/R|^2 = 0.25; far beyond, the noise
    # over a vanishing R dominates the literal integral (band_floor=0).
    from wafer_lib.evaluation.metrics import mean_squared_sensitivity

    Ts = 1e-3
    t = np.arange(2000) * Ts
    r = np.exp(-(((t - 1.0) / 0.05) ** 2))  # smooth pulse: spectrum falls off fast
    noise = 1e-9 * np.random.default_rng(0).standard_normal(t.size)
    clean = mean_squared_sensitivity(r, 0.5 * r, Ts)
    noisy = mean_squared_sensitivity(r, 0.5 * r + noise, Ts)
    literal = mean_squared_sensitivity(r, 0.5 * r + noise, Ts, band_floor=0.0)
    assert abs(noisy / clean - 1) < 0.05
    assert literal > 100 * noisy
    with pytest.raises(ValueError, match="band_floor must lie in"):
        mean_squared_sensitivity(r, 0.5 * r, Ts, band_floor=1.0)
