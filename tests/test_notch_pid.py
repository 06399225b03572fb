"""Tests of models.notch_pid: paper B's C_fb (Eqs 1-3), its gradients (Eq 20), delta form."""

import math
from dataclasses import replace

import control as ct
import numpy as np
import pytest
from numpy.testing import assert_allclose, assert_array_less

from wafer_lib.models.notch_pid import (
    TABLE_I_NOTCHES,
    DeltaCascade,
    Notch,
    NotchPIDParams,
    cascade_filter,
    cascade_filter_shift,
    cascade_frf,
    cascade_is_stable,
    cascade_sos,
    cascade_statespace,
    coefficient_rounding_errors,
    controller_cascade,
    controller_filter,
    controller_frf,
    log_gradient_cascades,
    log_gradient_frf,
    log_gradient_signals,
    notch_dc_gain,
    notch_hf_gain,
    params_from_rho,
    rho_from_params,
    rho_names,
)

TWO_PI = 2 * math.pi
T = 1e-4  # paper B, Sec. II-C
F = np.concatenate([np.logspace(0, 2, 30), np.linspace(110, 4900, 300)])
BOTH = [NotchPIDParams(), NotchPIDParams(normalisation="literal")]


def _eq3(s, n: Notch, k: float):
    """Eq (3) written out independently, with the gain factor k in front."""
    return (
        k * (s**2 + 2 * n.zeta_z * n.wz * s + n.wz**2) / (s**2 + 2 * n.zeta_p * n.wp * s + n.wp**2)
    )


def test_table_i_defaults():
    # Table I of paper B
    p = NotchPIDParams()
    assert_allclose(
        [p.kp, p.wd / TWO_PI, p.wi / TWO_PI, p.w_lp / TWO_PI, p.zeta_lp],
        [1.9e7, 130.0, 80.0, 1400.0, 0.80],
    )
    fz = [n.wz / TWO_PI for n in p.notches]
    fp = [n.wp / TWO_PI for n in p.notches]
    assert_allclose(fz, [430, 718, 812, 1100, 1950])
    assert_allclose(fp, [430, 718, 812, 900, 1850])
    assert_allclose([n.zeta_z for n in p.notches], [0.01, 0.01, 0.01, 0.12, 0.01])
    assert_allclose([n.zeta_p for n in p.notches], [0.03, 0.05, 0.03, 0.20, 0.05])
    assert p.n_rho == 13 and len(rho_names()) == 13  # Eq (31)


@pytest.mark.parametrize("i", [3, 4])
def test_notch_dc_and_hf_gain(i):
    # Eq (3) evaluated far below / above the notch: literal k = wp/wz gives DC wz/wp and
    # HF wp/wz; unit_dc k = (wp/wz)^2 gives DC 1 and HF (wp/wz)^2.
    n = TABLE_I_NOTCHES[i]
    r = n.wp / n.wz
    lo, hi = 1j * 1e-3, 1j * 1e9
    assert_allclose(notch_dc_gain(n, "literal"), abs(_eq3(lo, n, r)), rtol=1e-9)
    assert_allclose(notch_hf_gain(n, "literal"), abs(_eq3(hi, n, r)), rtol=1e-6)
    assert_allclose(notch_dc_gain(n, "literal"), 1 / r, rtol=1e-12)
    assert_allclose(notch_hf_gain(n, "literal"), r, rtol=1e-12)
    assert_allclose(notch_dc_gain(n, "unit_dc"), 1.0, rtol=1e-12)
    assert_allclose(notch_hf_gain(n, "unit_dc"), r**2, rtol=1e-12)


def test_controller_low_frequency_gain_shows_normalisation():
    # C(jw) -> kp wi / (jw) times the product of notch DC gains (Eqs 1-3):
    # literal: (1100/900) * (1950/1850) = 1.28829; unit_dc: 1.
    w = TWO_PI * 1e-3
    for p, expect in zip(BOTH, [1.0, (1100 / 900) * (1950 / 1850)], strict=True):
        c = controller_frf(p, [1e-3])[0]
        assert_allclose(abs(c) * w / (p.kp * p.wi), expect, rtol=1e-6)


def test_controller_frf_matches_independent_product():
    # Eqs (1)-(3) written out here, literal normalisation
    p = BOTH[1]
    s = 1j * TWO_PI * F
    c = p.kp * (s / p.wd + 1 + p.wi / s) * p.w_lp**2 / (s**2 + 1.6 * p.w_lp * s + p.w_lp**2)
    for n in p.notches:
        c = c * _eq3(s, n, n.wp / n.wz)
    assert_allclose(controller_frf(p, F), c, rtol=1e-12)


def _perturbed(p, j, h):
    rho = rho_from_params(p)
    rho[j] += h
    return params_from_rho(rho, p)


@pytest.mark.parametrize("p", BOTH, ids=["unit_dc", "literal"])
def test_continuous_log_gradient_vs_central_difference(p):
    g = log_gradient_frf(p, F)
    c = controller_frf(p, F)
    rho = rho_from_params(p)
    for j in range(p.n_rho):
        h = 1e-6 * rho[j]
        fd = controller_frf(_perturbed(p, j, h), F) - controller_frf(_perturbed(p, j, -h), F)
        fd = fd / (2 * h) / c
        assert_allclose(g[j], fd, rtol=0, atol=1e-6 * np.abs(g[j]).max(), err_msg=rho_names()[j])


@pytest.mark.parametrize("p", BOTH, ids=["unit_dc", "literal"])
def test_discrete_gradient_filters_vs_central_difference(p):
    filters = log_gradient_cascades(p, T)
    c = cascade_frf(controller_cascade(p, T), F)
    rho = rho_from_params(p)
    for j, filt in enumerate(filters):
        h = 1e-6 * rho[j]
        cp = cascade_frf(controller_cascade(_perturbed(p, j, h), T), F)
        cm = cascade_frf(controller_cascade(_perturbed(p, j, -h), T), F)
        g = cascade_frf(filt, F)
        assert_allclose(
            g, (cp - cm) / (2 * h) / c, rtol=0, atol=1e-6 * np.abs(g).max(), err_msg=rho_names()[j]
        )


def test_discrete_gradient_close_to_continuous_at_low_frequency():
    # The implemented (Tustin) gradients approach Eq (20)'s continuous ones for w T << 1.
    # Error relative to each gradient's peak over the grid F.
    f = np.array([5.0, 20.0, 50.0])
    gd = np.array([cascade_frf(c, f) for c in log_gradient_cascades(None, T)])
    gc = log_gradient_frf(None, f)
    scale = np.abs(log_gradient_frf(None, F)).max(axis=1, keepdims=True)
    assert_array_less(np.abs(gd - gc) / scale, 2e-3)


def test_gradient_filters_are_stable_and_low_order():
    # Each filter's denominator is a zero or pole polynomial of C_fb: stable, order <= 2.
    filters = log_gradient_cascades(None, T)
    assert filters[0].order == 0 and filters[0].gain == pytest.approx(1 / 1.9e7)
    for filt in filters[1:]:
        assert filt.order == 2
        assert cascade_is_stable(filt)
    # a notch zero with tiny damping still gives a stable (lightly damped) filter
    p = replace(NotchPIDParams(), notches=(Notch(TWO_PI * 430, 1e-4, TWO_PI * 430, 0.03),))
    assert all(cascade_is_stable(c) for c in log_gradient_cascades(p, T)[1:])


@pytest.mark.parametrize("p", BOTH, ids=["unit_dc", "literal"])
def test_gradient_signals_vs_time_domain_central_difference(p):
    # C * ((1/C) dC/drho_j x) = dC/drho_j x, compared with (C(rho+h) x - C(rho-h) x) / 2h
    x = np.random.default_rng(3).standard_normal(200)
    grads = log_gradient_signals(p, x, T)
    rho = rho_from_params(p)
    for j in range(p.n_rho):
        h = 1e-5 * rho[j]
        fd = (
            controller_filter(_perturbed(p, j, h), x, T)
            - controller_filter(_perturbed(p, j, -h), x, T)
        ) / (2 * h)
        an = controller_filter(p, grads[j], T)
        assert_allclose(an, fd, rtol=0, atol=1e-6 * np.abs(an).max(), err_msg=rho_names()[j])


def test_delta_form_equals_shift_form_in_float64():
    x = np.random.default_rng(0).standard_normal(3000)
    cas = controller_cascade(None, T)
    yd = cascade_filter(cas, x)
    ys = cascade_filter_shift(cas, x)
    assert_allclose(yd, ys, rtol=0, atol=1e-9 * np.abs(yd).max())


def test_statespace_and_sos_realisations_agree_with_delta_filter():
    x = np.random.default_rng(1).standard_normal(500)
    cas = controller_cascade(None, T)
    sys = cascade_statespace(cas)
    _, y = ct.forced_response(sys, U=x)
    yd = cascade_filter(cas, x)
    assert_allclose(y, yd, rtol=0, atol=1e-10 * np.abs(yd).max())
    sos, g = cascade_sos(cas)
    z = np.exp(1j * TWO_PI * F * T)
    h = g * np.prod([np.polyval(r[:3], z) / np.polyval(r[3:], z) for r in sos], axis=0)
    assert_allclose(h, cascade_frf(cas, F), rtol=1e-9)


def test_discrete_controller_close_to_continuous():
    # Module docstring: |C| within 0.2 % up to 200 Hz, 1.4 % up to 500 Hz, 8 % up to
    # 1.5 kHz; phase within 0.6 deg up to 500 Hz, 6 deg up to 1.5 kHz.
    f = np.linspace(1, 1500, 3000)
    r = cascade_frf(controller_cascade(None, T), f) / controller_frf(None, f)
    mag, ph = np.abs(np.abs(r) - 1), np.abs(np.degrees(np.angle(r)))
    assert_array_less([mag[f <= 200].max(), mag[f <= 500].max(), mag.max()], [0.002, 0.014, 0.08])
    assert_array_less([ph[f <= 500].max(), ph.max()], [0.6, 6.0])


def test_prewarped_notch_keeps_its_depth_at_its_frequency():
    # Notch 1 (wz = wp, Table I): prewarped Tustin maps s = j wz to z = exp(j wz T) exactly,
    # so the discrete depth there is the continuous zeta_z / zeta_p = 1/3.
    cas = controller_cascade(None, T)
    n1 = DeltaCascade(1.0, (cas.num[2],), (cas.den[2],), T)
    assert_allclose(abs(cascade_frf(n1, [430.0])[0]), 0.01 / 0.03, rtol=1e-9)


def test_controller_has_integrator_and_stable_other_poles():
    cas = controller_cascade(None, T)
    poles = 1 + T * np.concatenate([np.roots(a) for a in cas.den])
    assert np.sum(np.isclose(poles, 1.0, atol=1e-14)) == 1  # the PID integrator
    assert_array_less(np.abs(poles[~np.isclose(poles, 1.0, atol=1e-14)]), 1.0)


def test_rounding_delta_beats_shift():
    r = coefficient_rounding_errors(None, T, mantissa_bits=24, f=[10.0, 430.0])
    # |C| at 10 Hz: shift-form sections lose >100x more than delta form (float32)
    assert r.mag_err_delta[0] * 100 < r.mag_err_shift_sos[0]
    # one direct-form z-polynomial ratio is useless in float32 (error > 10 %)
    assert r.mag_err_shift_direct[0] > 0.1
    pid = r.root_labels.index("PID zeros")
    assert r.root_freq_err_delta[pid] * 100 < r.root_freq_err_shift[pid]
    n1 = r.root_labels.index("notch 1 poles")
    assert r.root_freq_err_delta[n1] * 10 < r.root_freq_err_shift[n1]
    # with float64 mantissas nothing is lost in the delta form
    r53 = coefficient_rounding_errors(None, T, mantissa_bits=53, f=[10.0])
    assert r53.mag_err_delta[0] < 1e-12


def test_rho_round_trip_and_names():
    p = NotchPIDParams()
    rho = rho_from_params(p)
    assert params_from_rho(rho, p) == p
    assert rho_names()[:5] == ("kp", "wd", "wi", "wz1", "wp1")
    assert_allclose(rho[[4, 7, 10, 12]] / TWO_PI, [430, 812, 900, 1850])


@pytest.mark.parametrize(
    "kwargs, name",
    [
        ({"kp": -1.0}, "kp"),
        ({"wd": 0.0}, "wd"),
        ({"wi": float("nan")}, "wi"),
        ({"w_lp": -5.0}, "w_lp"),
        ({"zeta_lp": 0.0}, "zeta_lp"),
        ({"zeta_lp": 3.0}, "zeta_lp"),
        ({"normalisation": "dc"}, "normalisation"),
        ({"notches": [TABLE_I_NOTCHES[0]]}, "notches"),
    ],
)
def test_bad_controller_parameters_raise(kwargs, name):
    with pytest.raises(ValueError, match=name):
        NotchPIDParams(**kwargs)


@pytest.mark.parametrize(
    "args, name",
    [
        ((-1.0, 0.01, 1.0, 0.03), "wz"),
        ((1.0, 0.0, 1.0, 0.03), "zeta_z"),
        ((1.0, 0.01, 0.0, 0.03), "wp"),
        ((1.0, 0.01, 1.0, -0.03), "zeta_p"),
    ],
)
def test_bad_notch_parameters_raise(args, name):
    with pytest.raises(ValueError, match=name):
        Notch(*args)


def test_bad_rho_and_sampling_raise():
    rho = rho_from_params()
    with pytest.raises(ValueError, match="13 entries"):
        params_from_rho(rho[:5])
    bad = rho.copy()
    bad[7] = -1.0
    with pytest.raises(ValueError, match="wz3"):
        params_from_rho(bad)
    with pytest.raises(ValueError, match="T must"):
        controller_cascade(None, -1e-4)
    with pytest.raises(ValueError, match="wz5 must be below the Nyquist"):
        controller_cascade(None, 3e-4)  # Nyquist 1667 Hz < 1950 Hz
    with pytest.raises(ValueError, match="f must"):
        controller_frf(None, [0.0, 1.0])
    with pytest.raises(ValueError, match="mantissa_bits"):
        coefficient_rounding_errors(mantissa_bits=0)
    with pytest.raises(ValueError, match="x must"):
        controller_filter(None, [1.0, float("inf")])
