"""Tests of wafer_lib.models.pid: the filtered PID of paper A's Eq (3)."""

import control as ct
import numpy as np
import pytest
from numpy.testing import assert_allclose

from wafer_lib.models.pid import PIDParams, pid_continuous, pid_discrete


def _eq3(s):
    # Paper A, Eq (3), without the derivative filter.
    return 30000.0 * (1.0 + 2.0 / s + 0.012 * s)


def test_continuous_matches_eq3_well_below_the_filter():
    C = pid_continuous()
    for f in [0.1, 1.0, 10.0]:
        s = 2j * np.pi * f
        # The filter changes only the derivative term, by a factor 1/(1 + s/wf).
        assert_allclose(complex(C(s)), _eq3(s), rtol=2 * f / 500.0 + 1e-12)


def test_filter_corner_and_high_frequency_gain():
    p = PIDParams()
    C = pid_continuous(p)
    wf = 2 * np.pi * p.derivative_cutoff_hz
    # Far above the corner the derivative term tends to kp*kd*wf.
    hf = abs(complex(C(1j * wf * 1e4)))
    assert_allclose(hf, p.kp * (1 + p.kd * wf), rtol=1e-3)


def test_tustin_matches_continuous_at_low_frequency():
    Cc = pid_continuous()
    Cd = pid_discrete(Ts=4e-4)
    for f in [1.0, 10.0, 50.0]:
        w = 2 * np.pi * f
        cd = complex(Cd(np.exp(1j * w * 4e-4)))
        # Tustin maps s to (2/Ts) tanh(s Ts/2): relative error O((w Ts)^2).
        assert_allclose(cd, complex(Cc(1j * w)), rtol=(w * 4e-4) ** 2 + 1e-3 * (f / 50))


def test_discrete_is_tustin_of_continuous():
    Cd = pid_discrete(Ts=4e-4)
    ref = ct.c2d(pid_continuous(), 4e-4, method="tustin")
    z = np.exp(1j * np.linspace(0.01, 3.1, 50))
    assert_allclose(np.asarray(Cd(z)).ravel(), np.asarray(ref(z)).ravel(), rtol=1e-9)


@pytest.mark.parametrize(
    "field, value",
    [("kp", 0.0), ("kp", -1.0), ("ki", -2.0), ("kd", float("nan")), ("derivative_cutoff_hz", 0.0)],
)
def test_bad_gains_raise(field, value):
    with pytest.raises(ValueError, match=field):
        PIDParams(**{field: value})


def test_bad_sampling_time_raises():
    with pytest.raises(ValueError, match="Ts must be a finite number > 0, got -0.0004"):
        pid_discrete(Ts=-4e-4)
