"""Tests of wafer_lib.models.analysis: loop properties against python-control and by hand."""

import control as ct
import numpy as np
import pytest
from numpy.testing import assert_allclose

from wafer_lib.models.analysis import frequency_grid, frequency_response, loop_properties


def test_integrator_loop_by_hand():
    # L(z) = K Ts / (z - 1): crossover where |L| = 1; phase margin 90 deg minus half a sample
    # of phase (the discrete integrator lags by w Ts / 2). Independent reference: formulas.
    Ts = 1e-3
    K = 2 * np.pi * 10.0
    P = ct.tf([Ts], [1.0, -1.0], Ts)
    C = ct.tf([K], [1.0], Ts)
    p = loop_properties(P, C)
    # |K Ts / (e^{jwTs} - 1)| = K Ts / (2 sin(w Ts / 2)) = 1
    w = 2 / Ts * np.arcsin(K * Ts / 2)
    assert_allclose(p.bandwidth, w, rtol=1e-6)
    assert_allclose(p.phase_margin_deg, 90.0 - np.degrees(w * Ts / 2), rtol=1e-5)
    assert p.closed_loop_stable
    # The phase reaches -180 deg only at Nyquist itself, outside the grid: no gain margin.
    assert p.gain_margin_db == np.inf


def test_unstable_loop_is_flagged():
    Ts = 1e-3
    # Integrator loop at 100 Hz crossover with 3 samples of delay: phase margin
    # 90 - 360 * 100 * 3.5e-3 = -36 deg, so the closed loop is unstable.
    P = ct.tf([Ts], [1.0, -1.0, 0.0, 0.0, 0.0], Ts)
    C = ct.tf([2 * np.pi * 100.0], [1.0], Ts)
    assert not loop_properties(P, C).closed_loop_stable


def test_frequency_response_continuous_and_discrete():
    G = ct.tf([1.0], [1.0, 1.0])
    assert_allclose(frequency_response(G, np.array([1 / (2 * np.pi)])), [1 / (1 + 1j)])
    Gd = ct.tf([1.0], [1.0, 0.0], 0.1)  # one-sample delay
    f = np.array([1.0])
    assert_allclose(frequency_response(Gd, f), np.exp(-1j * 2 * np.pi * 0.1))


def test_bad_inputs_raise():
    Pc = ct.tf([1.0], [1.0, 0.0])
    with pytest.raises(ValueError, match="discrete with equal dt"):
        loop_properties(Pc, Pc)
    with pytest.raises(ValueError, match="Ts must be a finite number > 0, got 0"):
        frequency_grid(0)
    with pytest.raises(ValueError, match="f_min must lie in"):
        frequency_grid(1e-3, f_min=600.0)
    with pytest.raises(ValueError, match="n must be an integer >= 1, got 0"):
        frequency_grid(1e-3, n=0)
    with pytest.raises(ValueError, match="no gain crossover"):
        loop_properties(ct.tf([1e-9], [1.0, 0.5], 1e-3), ct.tf([1.0], [1.0], 1e-3))
