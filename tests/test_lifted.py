"""Tests of methods.lifted: Toeplitz operators, filtering, relative degree, certificates."""

import control
import numpy as np
import pytest
from numpy.testing import assert_allclose, assert_array_equal

from wafer_lib.methods import lifted

TS = 4e-4  # paper A: sampling time 0.0004 s


def _stage_huf():
    """Paper A's stage: P (Eq 2) ZOH, PID (Eq 3) with a 500 Hz derivative filter, Tustin."""
    p = control.c2d(control.ss(control.tf([11.7], [5.3, 7.2, 0.0])), TS, "zoh")
    s = control.tf("s")
    wf = 2 * np.pi * 500.0
    c = control.c2d(control.ss(30000 * (1 + 2 / s + 0.012 * s / (1 + s / wf))), TS, "tustin")
    return control.feedback(p, c), control.feedback(p * c, 1)  # H_uf (Eq 11), H_r (Eq 10)


def _lsim(sys, u):
    """Independent oracle: python-control's own discrete simulation from zero state."""
    return control.forced_response(sys, T=np.arange(u.size) * TS, U=u).outputs


def test_toeplitz_times_u_equals_lsim_on_stage():
    # Eqs 14-15: T u must equal the simulated zero-state response of H_uf and H_r.
    rng = np.random.default_rng(0)
    huf, hr = _stage_huf()
    n = 200
    u = rng.standard_normal(n)
    for sys in (huf, hr):
        t = lifted.toeplitz_matrix(lifted.impulse_response(sys, n))
        y = _lsim(sys, u)
        assert_allclose(t @ u, y, rtol=0, atol=1e-12 * np.max(np.abs(y)))


def test_impulse_response_matches_control():
    # Reference: control.impulse_response of a discrete system. python-control applies a pulse
    # of area 1 (height 1/Ts), so its output times Ts is the Markov sequence h(0) = D, ...
    g = control.tf([0.3, 0.2, 0.1], [1.0, -1.2, 0.5], TS)
    h = lifted.impulse_response(g, 40)
    ref = control.impulse_response(g, T=np.arange(40) * TS).outputs * TS
    assert_allclose(h, ref, rtol=1e-13, atol=1e-15)
    assert h[0] == pytest.approx(0.3)  # D of the biproper system


def test_filtered_products_match_dense_on_random_systems():
    # T u and T^T v by filtering vs the dense Toeplitz oracle, 1e-12 relative.
    rng = np.random.default_rng(1)
    huf, _ = _stage_huf()
    systems = [huf, control.tf([1.0, 0.5], [1.0, -1.6, 0.8], 1.0)]
    systems += [control.drss(5, 1, 1, dt=1.0) for _ in range(3)]
    n = 400
    for sys in systems:
        t = lifted.toeplitz_matrix(lifted.impulse_response(sys, n))
        for _ in range(3):
            u = rng.standard_normal(n)
            tu, ttu = t @ u, t.T @ u
            fu = lifted.apply_toeplitz(sys, u)
            ftu = lifted.apply_toeplitz_transpose(sys, u)
            assert np.linalg.norm(fu - tu) <= 1e-12 * np.linalg.norm(tu)
            assert np.linalg.norm(ftu - ttu) <= 1e-12 * np.linalg.norm(ttu)


def test_relative_degree_and_its_tolerance():
    huf, _ = _stage_huf()
    assert lifted.relative_degree(huf) == 1  # measured fact on paper A's stage
    assert lifted.relative_degree(control.tf([1.0], [1.0, 0.0, 0.0, -0.5], 1.0)) == 3
    assert lifted.relative_degree(control.tf([2.0, 1.0], [1.0, -0.5], 1.0)) == 0
    # h(1) = 1e-12 relative to h(2) = 1: below the default rtol 1e-9, so n_d = 2 ...
    tiny = control.tf([1e-12, 1.0], [1.0, -0.5, 0.0], 1.0)
    assert lifted.relative_degree(tiny) == 2
    # ... and counted when the tolerance is tighter.
    assert lifted.relative_degree(tiny, rtol=1e-14) == 1


def test_delay_compensated_impulse_response_is_shifted():
    huf, _ = _stage_huf()
    h = lifted.impulse_response(huf, 60)
    for nd in (0, 1, 3):
        assert_allclose(
            lifted.impulse_response(lifted.delay_compensated(huf, nd), 60 - nd),
            h[nd:],
            rtol=1e-12,
            atol=1e-12 * np.max(np.abs(h)),
        )


def test_toeplitz_matrix_structure():
    t = lifted.toeplitz_matrix([1.0, 2.0, 3.0, 4.0])
    assert_array_equal(t, np.array([[1, 0, 0, 0], [2, 1, 0, 0], [3, 2, 1, 0], [4, 3, 2, 1.0]]))


def test_spectral_radius_and_singular_value_against_numpy():
    rng = np.random.default_rng(2)
    a = rng.standard_normal((30, 30))
    assert lifted.spectral_radius(a) == pytest.approx(np.max(np.abs(np.linalg.eigvals(a))))
    assert lifted.max_singular_value(a) == pytest.approx(np.linalg.svd(a, compute_uv=False)[0])
    low = np.tril(a)  # triangular branch: eigenvalues are the diagonal
    assert lifted.spectral_radius(low) == pytest.approx(np.max(np.abs(np.diag(a))))


def test_frequency_response_matches_control():
    huf, _ = _stage_huf()
    omega = np.linspace(0.0, np.pi / TS, 50)
    ref = huf(np.exp(1j * omega * TS))  # python-control's own evaluation
    assert_allclose(lifted.frequency_response(huf, omega), ref, rtol=1e-9, atol=1e-20)


def test_frequency_bound_bounds_lifted_norm_and_is_its_limit():
    # For causal LTI L the lifted iteration matrix is a Toeplitz section of the symbol
    # 1 - z H(z) alpha: its 2-norm is <= the sup of the symbol and approaches it as N grows.
    g = control.tf([1.0, 0.5], [1.0, -1.2, 0.6], 1.0)
    alpha = 0.4
    sh = lifted.delay_compensated(g, 1)
    omega = np.linspace(0.0, np.pi, 4096)
    z = np.exp(1j * omega)
    bound = lifted.frequency_domain_bound(lifted.frequency_response(g, omega), alpha * z)
    norms = []
    for n in (20, 80, 320):
        t_bar = lifted.toeplitz_matrix(lifted.impulse_response(sh, n))
        norms.append(lifted.max_singular_value(np.eye(n) - alpha * t_bar))
    assert all(v <= bound * (1 + 1e-9) for v in norms)
    assert norms[0] < norms[1] < norms[2]
    assert norms[2] > 0.98 * bound


def test_bad_inputs_raise_valueerror_naming_parameter():
    g = control.tf([1.0], [1.0, -0.5], 1.0)
    with pytest.raises(ValueError, match=r"dt = Ts > 0, got dt=0"):
        lifted.state_space_matrices(control.tf([1.0], [1.0, 1.0]))
    with pytest.raises(ValueError, match=r"dt = Ts > 0, got dt=True"):
        lifted.state_space_matrices(control.drss(2, 1, 1, dt=True))  # unspecified sampling time
    with pytest.raises(ValueError, match="system must be SISO"):
        lifted.state_space_matrices(control.drss(2, 2, 1, dt=1.0))
    with pytest.raises(ValueError, match="system must be a control.StateSpace"):
        lifted.state_space_matrices("not a system")
    with pytest.raises(ValueError, match=r"n_samples must be an integer >= 1, got 0"):
        lifted.impulse_response(g, 0)
    with pytest.raises(ValueError, match=r"u must contain only finite values, got nan"):
        lifted.apply_toeplitz(g, [0.0, np.nan])
    with pytest.raises(ValueError, match=r"v must contain only finite values, got inf"):
        lifted.apply_toeplitz_transpose(g, [np.inf, 0.0])
    with pytest.raises(ValueError, match=r"rtol must lie in \(0.0, 1.0\), got -1"):
        lifted.relative_degree(g, rtol=-1)
    with pytest.raises(ValueError, match="system must not be identically zero"):
        lifted.relative_degree(control.tf([0.0], [1.0, -0.5], 1.0))
    with pytest.raises(ValueError, match=r"n_d must be an integer >= 0, got -1"):
        lifted.delay_compensated(g, -1)
    with pytest.raises(ValueError, match=r"h must contain only finite values"):
        lifted.toeplitz_matrix([1.0, np.nan])
    with pytest.raises(ValueError, match=r"matrix must be square, got shape \(2, 3\)"):
        lifted.spectral_radius(np.zeros((2, 3)))
    with pytest.raises(ValueError, match=r"omega must lie in \[0, pi/Ts\]"):
        lifted.frequency_response(g, [4.0])
    with pytest.raises(ValueError, match="signals must have the same length"):
        lifted.frequency_domain_bound([1.0, 2.0], [1.0])
