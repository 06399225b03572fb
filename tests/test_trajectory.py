"""Tests of wafer_lib.models.trajectory: the scan reference of paper A's Fig 2."""

import numpy as np
import pytest
from numpy.testing import assert_allclose

from wafer_lib.models.trajectory import PHASES, ScanProfile, profile_at, scan_trajectory


def test_derivatives_are_consistent():
    # Central differences of the closed-form signals agree with the closed-form derivatives
    # to O(Ts^2) (Taylor: error <= Ts^2/6 * max|next derivative|) where that derivative is
    # continuous.
    traj = scan_trajectory()
    Ts = traj.Ts
    v_fd = (traj.position[2:] - traj.position[:-2]) / (2 * Ts)
    a_fd = (traj.velocity[2:] - traj.velocity[:-2]) / (2 * Ts)
    j_fd = (traj.acceleration[2:] - traj.acceleration[:-2]) / (2 * Ts)
    amax = traj.profile.peak_acceleration
    T = traj.profile.acceleration_duration
    jmax = amax * np.pi / T
    assert_allclose(v_fd, traj.velocity[1:-1], atol=Ts**2 * jmax)
    assert_allclose(a_fd, traj.acceleration[1:-1], atol=Ts**2 * jmax * (2 * np.pi / T))
    # Snap jumps at the ends of the pulse, so there the difference is only first order.
    snap_max = jmax * (2 * np.pi / T)
    assert_allclose(j_fd, traj.jerk[1:-1], atol=Ts * snap_max)


def test_velocity_and_position_integrate_the_acceleration():
    # Trapezoidal integration on a fine grid of the continuous profile.
    p = ScanProfile()
    t = np.linspace(0.0, p.duration, 200001)
    pos, vel, acc, _ = profile_at(p, t)
    dt = t[1] - t[0]
    v_int = np.concatenate([[0.0], np.cumsum((acc[1:] + acc[:-1]) / 2) * dt])
    x_int = np.concatenate([[0.0], np.cumsum((vel[1:] + vel[:-1]) / 2) * dt])
    assert_allclose(v_int, vel, atol=1e-8)
    assert_allclose(x_int, pos, atol=1e-9)


def test_reaches_scan_velocity_and_paper_peak_effort():
    # Paper A: v = 0.1875 m/s; Table 1 row 7b: peak feedforward 2.44 V through
    # u = (m a + b v)/k with m = 5.3, b = 7.2, k = 11.7 (Eq 2).
    traj = scan_trajectory()
    scan = traj.mask("scan")
    assert_allclose(traj.velocity[scan], 0.1875, rtol=0, atol=1e-15)
    assert_allclose(traj.acceleration[scan], 0.0, atol=1e-15)
    u = (5.3 * traj.acceleration + 7.2 * traj.velocity) / 11.7
    assert abs(u.max() - 2.44) < 0.01
    assert 5.1 <= traj.acceleration.max() <= 5.3
    assert_allclose(traj.profile.peak_acceleration, 2 * 0.1875 / 0.0712)


def test_phase_labels_are_contiguous_and_sized():
    p = ScanProfile(rest_duration=0.02, acceleration_duration=0.0712, scan_duration=0.1)
    traj = scan_trajectory(p)
    order = [PHASES.index(ph) for ph in traj.phase]
    assert np.all(np.diff(order) >= 0)  # rest, then acceleration, then scan
    assert traj.mask("rest").sum() == round(0.02 / p.Ts)
    assert traj.mask("acceleration").sum() == round(0.0712 / p.Ts)
    assert traj.n == round(p.duration / p.Ts)
    assert np.all(traj.velocity[traj.mask("rest")] == 0.0)


def test_scan_velocity_parameter_scales_profile():
    traj = scan_trajectory(ScanProfile(scan_velocity=0.25))
    assert_allclose(traj.velocity[-1], 0.25)
    assert_allclose(traj.acceleration.max(), 2 * 0.25 / 0.0712, rtol=1e-3)


@pytest.mark.parametrize(
    "field, value",
    [
        ("Ts", 0.0),
        ("Ts", -4e-4),
        ("Ts", float("nan")),
        ("scan_velocity", 0.0),
        ("scan_velocity", float("inf")),
        ("rest_duration", -0.01),
        ("acceleration_duration", -0.07),
        ("acceleration_duration", 1e-4),
        ("scan_duration", -1.0),
    ],
)
def test_bad_profile_raises_naming_the_parameter(field, value):
    with pytest.raises(ValueError, match=field) as info:
        ScanProfile(**{field: value})
    assert repr(value) in str(info.value)


def test_unknown_phase_raises():
    traj = scan_trajectory()
    with pytest.raises(ValueError, match="'deceleration'"):
        traj.mask("deceleration")


def test_profile_at_rejects_non_finite_times():
    with pytest.raises(ValueError, match="t must contain only finite values"):
        profile_at(ScanProfile(), [0.0, np.nan])


def test_a_trajectory_longer_than_max_samples_is_refused_naming_the_durations_and_n():
    from wafer_lib.models.trajectory import MAX_SAMPLES

    with pytest.raises(
        ValueError,
        match=r"rest_duration \+ acceleration_duration \+ scan_duration = 0\.02 \+ 0\.0712 \+ "
        r"1000000\.0 = 1e\+06 s at Ts = 0\.0004 s gives N = 2,500,000,228 samples; at most "
        r"MAX_SAMPLES = 2,000,000 are allowed \(800 s at this Ts\): shorten the durations",
    ):
        ScanProfile(scan_duration=1e6)  # a duration typed in the wrong unit
    with pytest.raises(ValueError, match=r"gives N = inf samples"):
        ScanProfile(Ts=1e-320, acceleration_duration=1.0)  # no overflow before the check
    # the edge: exactly MAX_SAMPLES samples is allowed (the profile, not the 16 MB arrays)
    base = ScanProfile()
    longest = MAX_SAMPLES * base.Ts - base.rest_duration - base.acceleration_duration
    assert ScanProfile(scan_duration=longest).n_samples == MAX_SAMPLES
    with pytest.raises(ValueError, match="gives N = 2,000,001 samples"):
        ScanProfile(scan_duration=longest + base.Ts)
