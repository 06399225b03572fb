"""Tests of wafer_lib.evaluation.exposure: paper B Eq (4) filters and the cumulative PSD."""

import numpy as np
import pytest
from numpy.testing import assert_allclose

from wafer_lib.evaluation import exposure


def test_constant_error_gives_constant_average_and_zero_std():
    # Eq (4) by hand: the mean of a constant is the constant, its deviation is zero.
    e = np.full(200, 3e-9)
    r = exposure.exposure_filters(e, 1e-4, 5e-3)
    ok = np.isfinite(r.ma)
    assert ok.sum() == 200 - 50 + 1
    assert_allclose(r.ma[ok], 3e-9, rtol=1e-12)
    for centre in exposure.CENTRES:
        s = exposure.moving_std(e, 50, centre)
        assert_allclose(s[np.isfinite(s)], 0.0, atol=1e-20)


@pytest.mark.parametrize("n", [10, 11, 50])
def test_sinusoid_with_period_equal_to_window_has_zero_average(n):
    # A full period of samples sums to zero; its RMS is A / sqrt(2) (hand check).
    k = np.arange(8 * n)
    e = 2.0 * np.sin(2 * np.pi * k / n + 0.3)
    ma = exposure.moving_average(e, n)
    assert_allclose(ma[np.isfinite(ma)], 0.0, atol=1e-12)
    for centre in exposure.CENTRES:
        s = exposure.moving_std(e, n, centre)
        assert_allclose(s[np.isfinite(s)], 2.0 / np.sqrt(2.0), rtol=1e-10)


def test_moving_average_against_direct_window_mean():
    # Independent computation: explicit mean over indices k - n//2 .. k - n//2 + n - 1.
    rng = np.random.default_rng(3)
    e = rng.standard_normal(60)
    for n in (4, 7):
        ma = exposure.moving_average(e, n)
        for k in range(n // 2, 60 - n + n // 2 + 1):
            assert_allclose(ma[k], e[k - n // 2 : k - n // 2 + n].mean(), rtol=1e-12)
        assert np.isnan(ma[n // 2 - 1]) if n // 2 > 0 else True


def test_local_and_window_centres_differ_on_a_ramp():
    # A ramp: M_A(tau) follows e, so the local deviation is smaller than the windowed std.
    e = np.arange(100.0)
    s_loc = exposure.moving_std(e, 10, "local")
    s_win = exposure.moving_std(e, 10, "window")
    # windowed std of 10 consecutive integers: sqrt((n^2 - 1) / 12)
    assert_allclose(s_win[np.isfinite(s_win)], np.sqrt(99 / 12), rtol=1e-10)
    ok = np.isfinite(s_loc)
    assert ok.sum() == 100 - 2 * 10 + 2
    assert np.all(s_loc[ok] < s_win[ok])


def test_cumulative_psd_is_parseval_and_jumps_at_the_tone():
    rng = np.random.default_rng(0)
    t = np.arange(2000) * 1e-4
    e = 1e-9 * np.sin(2 * np.pi * 400 * t) + 1e-10 * rng.standard_normal(t.size)
    f, c = exposure.cumulative_psd(e, 1e-4)
    assert_allclose(c[-1], np.var(e), rtol=1e-12)  # Parseval
    assert np.all(np.diff(c) >= 0)
    jump = np.argmax(np.diff(c)) + 1
    assert f[jump] == 400.0
    assert_allclose(np.diff(c)[jump - 1], 0.5e-18, rtol=0.05)  # A^2 / 2
    f2, c2 = exposure.cumulative_psd(np.ones(11) + e[:11], 1e-4, detrend=False)
    assert_allclose(c2[-1], np.mean((np.ones(11) + e[:11]) ** 2), rtol=1e-12)
    assert f2.size == 6


def test_exposure_time_and_window():
    assert exposure.exposure_time(2e-3, 0.4) == pytest.approx(5e-3)
    assert exposure.window_samples(5e-3, 1e-4) == 50
    assert exposure.window_samples(1e-5, 1e-4) == 1


@pytest.mark.parametrize(
    "call, name",
    [
        (lambda: exposure.exposure_time(0.0, 0.4), "slit"),
        (lambda: exposure.exposure_time(1e-3, -1.0), "velocity"),
        (lambda: exposure.window_samples(-1.0, 1e-4), "Te"),
        (lambda: exposure.window_samples(1.0, 0.0), "Ts"),
        (lambda: exposure.moving_average([1.0, np.nan], 1), "e"),
        (lambda: exposure.moving_average([1.0, 2.0], 0), "n"),
        (lambda: exposure.moving_average([1.0, 2.0], 3), "n"),
        (lambda: exposure.moving_std([1.0, 2.0], 1, "mean"), "centre"),
        (lambda: exposure.cumulative_psd([1.0, 2.0], -1.0), "Ts"),
    ],
)
def test_bad_inputs_raise(call, name):
    with pytest.raises(ValueError, match=name):
        call()


def test_a_window_too_long_for_the_record_is_refused_by_name():
    # M_SD needs 2 n - 1 samples (M_A inside a window of M_A): n = 250 fits 500, 251 does not
    ok = exposure.exposure_filters(np.zeros(500), 1e-4, 0.025)
    assert ok.window == 250 and np.isfinite(ok.msd).sum() == 500 - 2 * 250 + 2
    with pytest.raises(ValueError, match=r"T_e = 0.0251 s is n = 251 samples.*needs 2 n - 1 = 501"):
        exposure.exposure_filters(np.zeros(500), 1e-4, 0.0251)
