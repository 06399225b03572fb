"""Tests of the closed-loop FRF identification (paper B, Sec. II-C, Fig 3)."""

import numpy as np
import pytest
from numpy.testing import assert_allclose

from wafer_lib.machines.stage_b import StageB, StageBParams, plant_frf, sensitivity
from wafer_lib.models.frf import FRF, measure_frf, multisine, sensitivity_on_frf
from wafer_lib.models.notch_pid import NotchPIDParams, cascade_frf, controller_cascade
from wafer_lib.models.spec_b import design_grid

QUIET = StageBParams(pump_amplitudes=(0.0, 0.0), noise_std=0.0, drift_std=0.0)
C0 = NotchPIDParams()


def test_noise_free_machine_gives_the_true_plant_and_sensitivity():
    # truth: stage_b.plant_frf (exact sampled plant) and stage_b.sensitivity (true S)
    frf = measure_frf(StageB(QUIET), C0, n_period=4000, n_transient=40000, n_experiments=2)
    assert_allclose(frf.f, np.arange(1, 2000) * 2.5)
    assert_allclose(frf.P, plant_frf(QUIET, frf.f), rtol=1e-7)
    assert_allclose(frf.S, sensitivity(QUIET, C0, frf.f), rtol=1e-7)
    assert_allclose(frf.PS, frf.P * frf.S, rtol=1e-12)


def test_default_grid_is_the_design_grid_without_nyquist():
    frf = measure_frf(StageB(QUIET), C0, n_transient=0, n_experiments=2)
    assert_allclose(frf.f, design_grid(1e-4, 0.25))  # 0.25 ... 4999.75 Hz
    assert frf.df == 0.25


def test_noisy_low_frequency_estimate_is_poor_as_in_fig3_and_noise_figures_are_honest():
    p = StageBParams()
    frf = measure_frf(StageB(p), C0, n_period=8000, n_transient=20000, n_experiments=8)
    err = np.abs(frf.P / plant_frf(p, frf.f) - 1.0)
    low = frf.f <= 5.0
    mid = (frf.f >= 40.0) & (frf.f <= 380.0)  # below the 400 Hz pump line
    # Fig 3: poor low-frequency SNR, because S (the u data) is small there
    assert np.median(err[low]) > 30 * np.median(err[mid])
    assert np.median(frf.snr_s[low]) < 0.1 * np.median(frf.snr_s[mid])
    assert np.median(frf.snr_db[low]) < np.median(frf.snr_db[mid]) - 30.0
    # P_std is the error's scale: for a complex Gaussian error, median |err| / sigma is
    # sqrt(ln 2) = 0.83 (a t-like spread with 8 experiments widens it a little)
    ratio = np.abs(frf.P - plant_frf(p, frf.f)) / frf.P_std
    assert 0.6 < np.median(ratio) < 1.2


def test_multisine_is_flat_and_periodic():
    x, lines = multisine(1000, 2.0, np.random.default_rng(3))
    X = np.fft.rfft(x)
    assert_allclose(np.sqrt(np.mean(x**2)), 2.0)
    assert_allclose(np.abs(X[lines]), np.abs(X[1]), rtol=1e-10)
    assert abs(X[0]) < 1e-9 and abs(X[500]) < 1e-9  # DC and Nyquist not excited


def test_sensitivity_on_frf_for_another_controller():
    frf = measure_frf(StageB(QUIET), C0, n_period=4000, n_transient=40000, n_experiments=2)
    other = NotchPIDParams(kp=1.2 * 1.9e7)
    S = sensitivity_on_frf(frf, cascade_frf(controller_cascade(other), frf.f))
    assert_allclose(S, sensitivity(QUIET, other, frf.f), rtol=1e-6)


def test_bad_inputs_raise():
    m = StageB(QUIET)
    with pytest.raises(ValueError, match="n_experiments must be >= 2"):
        measure_frf(m, C0, n_experiments=1)
    with pytest.raises(ValueError, match="n_period must be an even integer"):
        measure_frf(m, C0, n_period=1001)
    with pytest.raises(ValueError, match="n_transient"):
        measure_frf(m, C0, n_transient=-1)
    with pytest.raises(ValueError, match="n_periods"):
        measure_frf(m, C0, n_periods=0)
    with pytest.raises(ValueError, match="rms"):
        measure_frf(m, C0, excitation_rms=0.0)
    with pytest.raises(ValueError, match="rng"):
        multisine(10, 1.0, 0)
    frf = FRF(np.ones(1), np.ones(1, complex), np.ones(1, complex), np.ones(1, complex),
              np.zeros(1), np.ones(1), np.ones(1), 2, 1, 10, 0.1)  # fmt: skip
    with pytest.raises(ValueError, match="controller_frf must have"):
        sensitivity_on_frf(frf, [1.0, 2.0])
