"""Paper B's machine: the simulated short-stroke wafer stage in y, its disturbances and move.

Paper B, Sec. II-C and Fig 3: sampled at ``T = 1e-4 s``, the short-stroke stage in y is "a
double-integrator based system with a mass of approximately 17.7 kg" between 40 and 400 Hz,
with "several resonances" at high frequencies, "around 1 kHz a torsion mode". The paper gives
no model; this module builds one, in m/N (``k_p`` of Table I is in N/m):

.. math::

    P(s) = \\frac{e^{-s\\tau}}{m}\\Big(\\frac{1}{s^2}
          + \\sum_k \\frac{\\alpha_k}{s^2 + 2\\zeta_k\\omega_k s + \\omega_k^2}\\Big),

sampled exactly: zero-order hold on the force, the input delay ``tau`` (computation and
amplifier latency) handled by the modified z-transform (one extra state holding u[k-1]).

How the modes were chosen. With the rigid body alone, Table I's controller (unit-DC notches,
see :mod:`wafer_lib.notch_pid`) crosses over at 207 Hz, and with one full sample of
computation delay its peak |S| is 9.70 dB, above the paper's bound S_b = 9.5 dB (Sec. V,
Fig 7); an input delay of ``tau = 0.8 T = 80 us`` (plus the ZOH) gives 9.06 dB, near the
"modulus margin of 10 dB ... disk with radius 0.32" of Fig 9. The notches of Table I then say
where the resonances are: a narrow mode near each of 430, 718 and 812 Hz (notches 1-3, zero
damping 0.01), the torsion mode near 1 kHz (1031 Hz) that notch 4's pole pair (900 Hz) and
zero pair (1100 Hz) shape, a lightly damped mode near notch 5 (1850/1950 Hz), and two modes
above the notches (2.9 and 4.3 kHz) that the 1.4 kHz low-pass rolls off. Signs, dampings and
modal gains were picked by a random search on the exact sampled loop so that (a) the default
loop meets the bound only just and (b) deleting any one notch violates the bound, each notch
earning its place: without notch 1, 2, 3, 4 or 5 the bound is exceeded by 12.4, 2.3, 6.1, 5.6
and 3.4 dB.
The modes under notches 2, 3 and 5 sit slightly below the notch frequencies (698, 799.4 and
1914 Hz), leaving room for machine-specific tuning (paper B, Sec. V-A, lowers notch 3); see
:data:`DEFAULT_MODES`. With Eq (3) read literally (``normalisation="literal"``) the same loop
crosses over at 268 Hz and its peak |S| is 13.3 dB at 801 Hz: the bound is violated, another
reason this reproduction reads Eq (3) with unit DC gain.

Measured figures of the default loop (Table I controller, :func:`loop_figures` on a 0.25 Hz
grid from 0.25 Hz to 5 kHz; the doctest below recomputes them):

>>> fig = loop_figures()
>>> print(fig.summary())  # doctest: +NORMALIZE_WHITESPACE
crossover 207 Hz, phase margin 20.3 deg, gain margin 4.5 dB at 395 Hz
peak |S| 9.10 dB at 196 Hz (modulus margin 0.351)
max |S| <= 1.05 kHz: 9.10 dB (bound 9.5 dB), > 1.05 kHz: 1.96 dB (bound 2.5 dB)
closest to S_b: -0.40 dB at 196 Hz; stable True, max pole radius 0.999049

Disturbances (Sec. V-A, V-D): turbo pumps disturb the interferometer through the metrology
frame near 400 Hz and 760 Hz; they are modelled as output disturbances
``v = sum_i A_i sin(2 pi f_i t + phi_i) + n``, with fresh phases and noise per experiment
(Sec. III-B requires v uncorrelated between experiments). The reference (Remark 5): rest,
250 samples of acceleration, then constant-velocity scanning; the cost window holds the 250
acceleration and the first 250 scan samples (``N = 500``). The feedforward is the fixed mass
feedforward ``u_ff = m_nom a(t + t_adv)`` with delay compensation (Remark 1). With Table I,
the default machine and a seed-0 disturbance, a sample-exact loop gives an error of 2.7 nm RMS
in the window (1.9 nm without the disturbance).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import control as ct
import numpy as np
import scipy.linalg as sla
from numpy.typing import ArrayLike, NDArray

from wafer_lib import _checks
from wafer_lib.notch_pid import NotchPIDParams, cascade_frf, cascade_statespace, controller_cascade
from wafer_lib.trajectory import ScanProfile, Trajectory, profile_at, scan_trajectory

__all__ = [
    "S_B_LOW_DB",
    "S_B_HIGH_DB",
    "S_B_SPLIT_HZ",
    "EPSILON_DB",
    "Mode",
    "DEFAULT_MODES",
    "StageBParams",
    "LoopFigures",
    "plant_continuous",
    "plant_discrete",
    "plant_frf",
    "sensitivity",
    "sensitivity_bound_db",
    "closed_loop_poles",
    "loop_figures",
    "design_grid",
    "output_disturbance",
    "reference_profile",
    "scan_reference",
    "error_window",
    "mass_feedforward",
]

#: Sensitivity bound of paper B (Figs 7-8): 9.5 dB up to 1.05 kHz ...
S_B_LOW_DB: float = 9.5
#: ... and 2.5 dB from 1.05 to 5 kHz.
S_B_HIGH_DB: float = 2.5
#: Frequency (Hz) where the bound steps down.
S_B_SPLIT_HZ: float = 1050.0
#: Tolerated violation epsilon of g <= epsilon (Sec. IV-D, "Typically we choose 0.5 dB").
EPSILON_DB: float = 0.5

_TWO_PI = 2.0 * math.pi


@dataclass(frozen=True)
class Mode:
    """One flexible mode of the stage: alpha / (m (s^2 + 2 zeta w s + w^2)), w = 2 pi f."""

    f: float  # natural frequency (Hz)
    zeta: float  # modal damping ratio (-)
    alpha: float  # modal gain relative to the rigid body 1/(m s^2) (-); sign = collocation
    label: str = ""  # what the mode is, for plots and tables

    def __post_init__(self) -> None:
        _checks.positive("f", self.f)
        _checks.in_range("zeta", self.zeta, 0.0, 1.0)
        _checks.finite("alpha", self.alpha)


#: The flexible modes of the simulated stage (module docstring says how they were chosen).
DEFAULT_MODES: tuple[Mode, ...] = (
    Mode(428.5, 0.009, -0.039, "mode under notch 1 (430 Hz)"),
    Mode(698.0, 0.018, -0.038, "mode under notch 2 (718 Hz)"),
    Mode(799.4, 0.005, 0.045, "mode under notch 3 (812 Hz)"),
    Mode(1031.0, 0.042, 0.35, "torsion mode (Sec. II-C), shaped by notch 4"),
    Mode(1914.0, 0.004, 0.19, "mode between notch 5's poles and zeros"),
    Mode(2900.0, 0.02, 0.1, "high mode, rolled off by the low-pass"),
    Mode(4300.0, 0.02, 0.2, "high mode, rolled off by the low-pass"),
)


@dataclass(frozen=True)
class StageBParams:
    """The simulated machine of paper B (SI units); defaults are this reproduction's truth."""

    mass: float = 17.7  # rigid-body mass m (kg), Sec. II-C
    modes: tuple[Mode, ...] = DEFAULT_MODES  # flexible modes
    input_delay: float = 0.8e-4  # tau: computation + amplifier latency (s), before the ZOH
    Ts: float = 1e-4  # sampling time T (s), Sec. II-C
    pump_freqs: tuple[float, ...] = (400.0, 760.0)  # turbo-pump lines f_i (Hz), Sec. V-A
    pump_amplitudes: tuple[float, ...] = (1.0e-9, 0.5e-9)  # their amplitudes A_i (m)
    noise_std: float = 0.3e-9  # white measurement noise, standard deviation (m)
    drift_std: float = 0.5e-9  # low-frequency output noise, standard deviation (m)
    drift_cutoff: float = 30.0  # corner of the first-order filter shaping the drift (Hz)

    def __post_init__(self) -> None:
        _checks.positive("mass", self.mass)
        _checks.positive("Ts", self.Ts)
        _checks.nonnegative("input_delay", self.input_delay)
        _checks.nonnegative("noise_std", self.noise_std)
        _checks.nonnegative("drift_std", self.drift_std)
        _checks.positive("drift_cutoff", self.drift_cutoff)
        if not isinstance(self.modes, tuple) or not all(isinstance(m, Mode) for m in self.modes):
            raise ValueError(f"modes must be a tuple of Mode, got {self.modes!r}")
        for m in self.modes:
            if not m.f < 0.5 / self.Ts:
                raise ValueError(
                    f"mode frequency f must be below the Nyquist frequency {0.5 / self.Ts} Hz, "
                    f"got {m.f!r}"
                )
        if len(self.pump_freqs) != len(self.pump_amplitudes):
            raise ValueError(
                f"pump_freqs and pump_amplitudes must have the same length, got "
                f"{len(self.pump_freqs)} and {len(self.pump_amplitudes)}"
            )
        for fp in self.pump_freqs:
            _checks.positive("pump_freqs", fp)
        for a in self.pump_amplitudes:
            _checks.nonnegative("pump_amplitudes", a)


@dataclass(frozen=True)
class LoopFigures:
    """Stability and sensitivity figures of the sampled loop ``L = P C`` (see loop_figures)."""

    crossover_hz: float  # first frequency where |L| falls through 1 (Hz)
    phase_margin_deg: float  # 180 + angle L at that crossover (deg)
    gain_margin_db: float  # smallest 1/|L| at a -180 deg phase crossing with |L| < 1 (dB)
    gain_margin_hz: float  # where it occurs (Hz)
    peak_s_db: float  # max |S| over the grid (dB); modulus margin = 1/max|S|
    peak_s_hz: float  # where it occurs (Hz)
    max_s_low_db: float  # max |S| for f <= 1.05 kHz (dB), bound 9.5 dB
    max_s_high_db: float  # max |S| for f > 1.05 kHz (dB), bound 2.5 dB
    bound_margin_db: float  # max over f of |S| - S_b (dB); <= 0 means the bound is met
    bound_margin_hz: float  # where the bound is closest / most violated (Hz)
    stable: bool  # all closed-loop poles strictly inside the unit circle
    max_pole_radius: float  # largest |z| of the closed-loop poles (-)

    def summary(self) -> str:
        """The figures as fixed-format text (what the module docstring quotes)."""
        return (
            f"crossover {self.crossover_hz:.0f} Hz, phase margin {self.phase_margin_deg:.1f} deg, "
            f"gain margin {self.gain_margin_db:.1f} dB at {self.gain_margin_hz:.0f} Hz\n"
            f"peak |S| {self.peak_s_db:.2f} dB at {self.peak_s_hz:.0f} Hz "
            f"(modulus margin {10 ** (-self.peak_s_db / 20):.3f})\n"
            f"max |S| <= 1.05 kHz: {self.max_s_low_db:.2f} dB (bound {S_B_LOW_DB} dB), "
            f"> 1.05 kHz: {self.max_s_high_db:.2f} dB (bound {S_B_HIGH_DB} dB)\n"
            f"closest to S_b: {self.bound_margin_db:.2f} dB at {self.bound_margin_hz:.0f} Hz; "
            f"stable {self.stable}, max pole radius {self.max_pole_radius:.6f}"
        )


def plant_continuous(params: StageBParams | None = None) -> ct.StateSpace:
    """Return the continuous modal model P(s) without its input delay (m/N).

    Parameters
    ----------
    params : StageBParams, optional
        The machine; defaults if omitted.

    Returns
    -------
    control.StateSpace
        States ``[y_rb, v_rb, q_1, dq_1, ...]``; output ``y = y_rb + sum q_k``. The delay
        ``exp(-s tau)`` is not included (python-control has no exact delay); it is included
        exactly in :func:`plant_discrete`.

    Examples
    --------
    >>> P = plant_continuous()
    >>> P.nstates, bool(np.isclose(abs(P(2j * np.pi * 100.0)) * 17.7 * (2 * np.pi * 100) ** 2,
    ...                            1.0, atol=0.02))
    (16, True)
    """
    p = StageBParams() if params is None else params
    blocks = _modal_blocks(p)
    A = sla.block_diag(*[b[0] for b in blocks])
    B = np.concatenate([b[1] for b in blocks]).reshape(-1, 1)
    C = np.tile([1.0, 0.0], len(blocks)).reshape(1, -1)
    return ct.ss(A, B, C, 0.0)


def plant_discrete(params: StageBParams | None = None) -> ct.StateSpace:
    """Return the exact sampled plant: ZOH on the force, input delay tau, sample time T.

    Parameters
    ----------
    params : StageBParams, optional
        The machine; defaults if omitted.

    Returns
    -------
    control.StateSpace
        ``dt = T``. With ``tau = d T + theta`` (``0 <= theta < T``) the states are the modal
        states of :func:`plant_continuous` followed by ``u[k-1], ..., u[k-d-1]`` when
        ``theta > 0`` (``u[k-1] .. u[k-d]`` when ``theta = 0``); the input is the force u[k]
        applied by the ZOH.

    Notes
    -----
    Modified z-transform (Astrom & Wittenmark): with :math:`\\Phi = e^{AT}`,

    .. math::

        x[k+1] = \\Phi x[k] + \\Gamma_0 u[k-d] + \\Gamma_1 u[k-d-1],\\quad
        \\Gamma_0 = \\int_0^{T-\\theta} e^{As}\\,ds\\,B,\\quad
        \\Gamma_1 = e^{A(T-\\theta)}\\int_0^{\\theta} e^{As}\\,ds\\,B .

    Examples
    --------
    >>> Pd = plant_discrete()
    >>> Pd.nstates, Pd.dt
    (17, 0.0001)
    """
    p = StageBParams() if params is None else params
    Phi, G0, G1, C, d, has_frac = _sampled_parts(p)
    n = Phi.shape[0]
    nd = d + (1 if has_frac else 0)  # delayed inputs kept as states
    N = n + nd
    A = np.zeros((N, N))
    B = np.zeros((N, 1))
    A[:n, :n] = Phi
    for j in range(1, nd):
        A[n + j, n + j - 1] = 1.0
    if nd:
        B[n, 0] = 1.0
    # G0 acts on u[k-d], G1 on u[k-d-1]; state n + j holds u[k-1-j].
    if d == 0:
        B[:n, 0] += G0
    else:
        A[:n, n + d - 1] += G0
    if has_frac:
        A[:n, n + d] += G1
    Cd = np.concatenate([C, np.zeros(nd)]).reshape(1, -1)
    return ct.ss(A, B, Cd, 0.0, p.Ts)


def plant_frf(params: StageBParams | None, f: ArrayLike) -> NDArray[np.complex128]:
    """Return the exact sampled plant's frequency response P(e^{j 2 pi f T}) (m/N).

    Computed mode by mode (2x2 blocks and the delay factor), which is exact and fast.

    Parameters
    ----------
    params : StageBParams or None
        The machine; defaults if None.
    f : array_like, shape (F,)
        Frequencies (Hz), > 0.

    Returns
    -------
    ndarray of complex, shape (F,)

    Examples
    --------
    >>> P = plant_frf(None, [100.0])
    >>> round(float(abs(P[0]) * 17.7 * (2 * np.pi * 100.0) ** 2), 2)
    1.0
    """
    p = StageBParams() if params is None else params
    fr = _positive_freqs(f)
    z = np.exp(1j * _TWO_PI * fr * p.Ts)
    d = int(math.floor(p.input_delay / p.Ts + 1e-9))
    theta = p.input_delay - d * p.Ts
    out = np.zeros(z.shape, dtype=complex)
    for A, B in _modal_blocks(p):
        Phi, G0, G1 = _zoh_delay_block(A, B, p.Ts, theta)
        g = G0[None, :] + G1[None, :] / z[:, None]
        a, b, c, dd = Phi[0, 0], Phi[0, 1], Phi[1, 0], Phi[1, 1]
        det = (z - a) * (z - dd) - b * c
        out += ((z - dd) * g[:, 0] + b * g[:, 1]) / det
    return out * z ** (-d)


def sensitivity(
    params: StageBParams | None = None,
    controller: NotchPIDParams | None = None,
    f: ArrayLike | None = None,
) -> NDArray[np.complex128]:
    """Return the true loop's sensitivity S = 1 / (1 + P C) on a frequency grid, Eq (11).

    Parameters
    ----------
    params : StageBParams, optional
        The machine; defaults if omitted.
    controller : NotchPIDParams, optional
        Feedback controller, realised as :func:`wafer_lib.notch_pid.controller_cascade`;
        Table I if omitted.
    f : array_like, shape (F,), optional
        Frequencies (Hz) in (0, 1/(2T)); :func:`design_grid` if omitted.

    Returns
    -------
    ndarray of complex, shape (F,)
        S(e^{j 2 pi f T}): the "true" curve, which tuning methods never see.

    Examples
    --------
    >>> S = sensitivity(f=[1.0, 200.0])
    >>> bool(abs(S[0]) < 1e-3 < 1.0 < abs(S[1]))
    True
    """
    p = StageBParams() if params is None else params
    fr = design_grid(p.Ts) if f is None else _positive_freqs(f)
    c = cascade_frf(controller_cascade(controller, p.Ts), fr)
    return 1.0 / (1.0 + plant_frf(p, fr) * c)


def sensitivity_bound_db(f: ArrayLike) -> NDArray[np.float64]:
    """Return paper B's bound S_b(f) in dB: 9.5 dB up to 1.05 kHz, 2.5 dB above (Figs 7, 8).

    Examples
    --------
    >>> sensitivity_bound_db([100.0, 1050.0, 1051.0]).tolist()
    [9.5, 9.5, 2.5]
    """
    fr = _checks.finite_array("f", np.atleast_1d(np.asarray(f, dtype=float)))
    return np.where(fr <= S_B_SPLIT_HZ, S_B_LOW_DB, S_B_HIGH_DB)


def closed_loop_poles(
    params: StageBParams | None = None, controller: NotchPIDParams | None = None
) -> NDArray[np.complex128]:
    """Return the poles of the sampled closed loop (plant and controller, no minreal).

    Examples
    --------
    >>> poles = closed_loop_poles()
    >>> poles.size, bool(np.abs(poles).max() < 1)
    (30, True)
    """
    p = StageBParams() if params is None else params
    P = plant_discrete(p)
    K = cascade_statespace(controller_cascade(controller, p.Ts))
    Ap, Bp, Cp = P.A, P.B, P.C
    Ac, Bc, Cc, Dc = K.A, K.B, K.C, K.D
    # u = Cc xc + Dc e, e = -Cp xp (r = 0, no feedthrough in P)
    Acl = np.block([[Ap - Bp @ Dc @ Cp, Bp @ Cc], [-Bc @ Cp, Ac]])
    return np.linalg.eigvals(Acl)


def design_grid(Ts: float = 1e-4, df: float = 0.25) -> NDArray[np.float64]:
    """Return the dense frequency grid ``df, 2 df, ...`` up to just below Nyquist (Hz).

    Examples
    --------
    >>> g = design_grid()
    >>> g.size, float(g[0]), float(g[-1])
    (19999, 0.25, 4999.75)
    """
    fn = 0.5 / _checks.positive("Ts", Ts)
    step = _checks.positive("df", df)
    n = int(math.ceil(fn / step)) - 1
    return step * np.arange(1, n + 1)


def loop_figures(
    params: StageBParams | None = None,
    controller: NotchPIDParams | None = None,
    f: ArrayLike | None = None,
) -> LoopFigures:
    """Return crossover, margins and the sensitivity against S_b for the true sampled loop.

    Parameters
    ----------
    params : StageBParams, optional
        The machine; defaults if omitted.
    controller : NotchPIDParams, optional
        Feedback controller; Table I if omitted.
    f : array_like, shape (F,), optional
        Increasing frequency grid (Hz); :func:`design_grid` if omitted.

    Returns
    -------
    LoopFigures

    Notes
    -----
    Crossover and margins are read from the grid with linear interpolation between grid
    points; the margin "gain margin" is the smallest gain increase that makes |L| = 1 at a
    -180 deg phase crossing. The bound of Sec. V:
    :math:`\\max_\\omega (|S| - S_b)`, cf. :math:`g(\\rho)` of Eq (22) (in dB here).
    """
    p = StageBParams() if params is None else params
    fr = design_grid(p.Ts) if f is None else _positive_freqs(f)
    L = plant_frf(p, fr) * cascade_frf(controller_cascade(controller, p.Ts), fr)
    mag = np.abs(L)
    s_db = -20.0 * np.log10(np.abs(1.0 + L))
    down = np.flatnonzero((mag[:-1] >= 1.0) & (mag[1:] < 1.0))
    if down.size == 0:
        fc, pm = float("nan"), float("nan")
    else:
        i = down[0]
        w = (0.0 - np.log(mag[i])) / (np.log(mag[i + 1]) - np.log(mag[i]))
        fc = float(fr[i] + w * (fr[i + 1] - fr[i]))
        ph = np.unwrap(np.angle(L[i : i + 2]))
        pm = float(np.degrees(ph[0] + w * (ph[1] - ph[0])) % 360.0 - 180.0)
    # -180 deg crossings: imag(L) changes sign while real(L) < 0
    cross = np.flatnonzero((np.sign(L.imag[:-1]) != np.sign(L.imag[1:])) & (L.real[:-1] < 0))
    gm, gm_f = float("inf"), float("nan")
    for i in cross:
        w = L.imag[i] / (L.imag[i] - L.imag[i + 1])
        m = abs(L.real[i] + w * (L.real[i + 1] - L.real[i]))
        if m < 1.0 and -20 * math.log10(m) < gm:
            gm, gm_f = -20 * math.log10(m), float(fr[i] + w * (fr[i + 1] - fr[i]))
    lo = fr <= S_B_SPLIT_HZ
    excess = s_db - sensitivity_bound_db(fr)
    poles = closed_loop_poles(p, controller)
    rmax = float(np.abs(poles).max())
    return LoopFigures(
        crossover_hz=fc,
        phase_margin_deg=pm,
        gain_margin_db=gm,
        gain_margin_hz=gm_f,
        peak_s_db=float(s_db.max()),
        peak_s_hz=float(fr[np.argmax(s_db)]),
        max_s_low_db=float(s_db[lo].max()) if lo.any() else float("nan"),
        max_s_high_db=float(s_db[~lo].max()) if (~lo).any() else float("nan"),
        bound_margin_db=float(excess.max()),
        bound_margin_hz=float(fr[np.argmax(excess)]),
        stable=rmax < 1.0,
        max_pole_radius=rmax,
    )


def output_disturbance(
    params: StageBParams | None, n: int, rng: np.random.Generator
) -> NDArray[np.float64]:
    """Return one experiment's output disturbance v (m): pump lines plus noise.

    Parameters
    ----------
    params : StageBParams or None
        The machine; defaults if None.
    n : int
        Number of samples.
    rng : numpy.random.Generator
        Source of this experiment's randomness: pump phases uniform on [0, 2 pi), white
        measurement noise, and the low-frequency drift. Pass a fresh, independently seeded
        generator (or the same generator, advanced) per experiment.

    Returns
    -------
    ndarray, shape (n,)
        ``v[k] = sum_i A_i sin(2 pi f_i k T + phi_i) + n_w[k] + n_d[k]``, with ``n_d`` white
        noise through the first-order filter ``(1 - a) / (1 - a z^-1)``,
        ``a = exp(-2 pi f_d T)``, scaled to standard deviation ``drift_std`` in steady state
        and started in steady state.

    Examples
    --------
    >>> v1 = output_disturbance(None, 1000, np.random.default_rng(1))
    >>> v2 = output_disturbance(None, 1000, np.random.default_rng(2))
    >>> v1.shape, bool(np.std(v1) < 5e-9), bool(np.abs(v1 - v2).max() > 0)
    ((1000,), True, True)
    """
    from scipy.signal import lfilter

    p = StageBParams() if params is None else params
    n = _checks.positive_int("n", n)
    if not isinstance(rng, np.random.Generator):
        raise ValueError(f"rng must be a numpy.random.Generator, got {rng!r}")
    t = np.arange(n) * p.Ts
    v = np.zeros(n)
    for fp, amp in zip(p.pump_freqs, p.pump_amplitudes, strict=True):
        v += amp * np.sin(_TWO_PI * fp * t + rng.uniform(0.0, _TWO_PI))
    v += p.noise_std * rng.standard_normal(n)
    a = math.exp(-_TWO_PI * p.drift_cutoff * p.Ts)
    w = rng.standard_normal(n)
    # steady-state std of (1-a)/(1-a z^-1) on unit white noise: (1-a)/sqrt(1-a^2)
    scale = p.drift_std * math.sqrt(1.0 - a * a) / (1.0 - a)
    x0 = rng.standard_normal() * p.drift_std  # start in steady state
    v += lfilter([(1.0 - a) * scale], [1.0, -a], w, zi=[a * x0])[0]
    return v


def reference_profile(
    scan_velocity: float = 0.4, rest_duration: float = 0.05, Ts: float = 1e-4
) -> ScanProfile:
    """Return paper B's move: rest, 250 samples of acceleration, 250 samples of scan.

    Parameters
    ----------
    scan_velocity : float
        Constant scan velocity (m/s); the raised-sine acceleration peaks at
        ``2 v / (250 T)`` (32 m/s^2 at the default 0.4 m/s).
    rest_duration : float
        Standstill before the move (s), long enough for the loop to settle from its zero
        initial state under the disturbance.
    Ts : float
        Sampling time (s).

    Returns
    -------
    trajectory.ScanProfile

    Examples
    --------
    >>> prof = reference_profile()
    >>> prof.n_samples, round(prof.peak_acceleration, 1)
    (1000, 32.0)
    """
    T = _checks.positive("Ts", Ts)
    return ScanProfile(
        scan_velocity=_checks.positive("scan_velocity", scan_velocity),
        rest_duration=_checks.nonnegative("rest_duration", rest_duration),
        acceleration_duration=250 * T,
        scan_duration=250 * T,
        Ts=T,
    )


def scan_reference(profile: ScanProfile | None = None) -> Trajectory:
    """Return the sampled move of :func:`reference_profile` with phase labels.

    Examples
    --------
    >>> ref = scan_reference()
    >>> int(error_window(ref).sum()), round(float(ref.velocity[-1]), 3)
    (500, 0.4)
    """
    return scan_trajectory(reference_profile() if profile is None else profile)


def error_window(reference: Trajectory, n_acc: int = 250, n_scan: int = 250) -> NDArray[np.bool_]:
    """Return the mask of the cost window of Remark 5: acceleration then scanning samples.

    Parameters
    ----------
    reference : Trajectory
        A move with phase labels ``acceleration`` and ``scan``.
    n_acc, n_scan : int
        Samples taken from the end of the acceleration and the start of the scan
        (Remark 5: 250 and 250, N = 500).

    Returns
    -------
    ndarray of bool, shape (N_total,)

    Examples
    --------
    >>> ref = scan_reference()
    >>> w = error_window(ref)
    >>> sorted(set(ref.phase[w].tolist()))
    ['acceleration', 'scan']
    """
    n_acc = _checks.positive_int("n_acc", n_acc)
    n_scan = _checks.positive_int("n_scan", n_scan)
    acc = np.flatnonzero(reference.phase == "acceleration")
    scan = np.flatnonzero(reference.phase == "scan")
    if acc.size < n_acc or scan.size < n_scan:
        raise ValueError(
            f"reference must hold >= {n_acc} acceleration and >= {n_scan} scan samples, got "
            f"{acc.size} and {scan.size}"
        )
    mask = np.zeros(reference.n, dtype=bool)
    mask[acc[-n_acc:]] = True
    mask[scan[:n_scan]] = True
    return mask


def mass_feedforward(
    reference: Trajectory, mass: float = 17.7, advance: float = 1.3e-4
) -> NDArray[np.float64]:
    """Return the fixed feedforward force ``u_ff[k] = m_nom a(t_k + advance)`` (N), Remark 1.

    Parameters
    ----------
    reference : Trajectory
        The move; its acceleration is re-evaluated exactly at the advanced times.
    mass : float
        Nominal mass m_nom (kg), Sec. II-C.
    advance : float
        Delay compensation (s), >= 0 (Remark 1 names "an acceleration term, a snap term,
        and a delay compensation term"). The default 130 us is the default machine's input
        delay (80 us) plus the ZOH's half sample: it brings the feedforward-only error in the
        window from 126 nm RMS (no advance) to 1.9 nm RMS.

    Returns
    -------
    ndarray, shape (N,)

    Examples
    --------
    >>> ref = scan_reference()
    >>> round(float(mass_feedforward(ref, advance=0.0).max()), 1)
    566.4
    """
    m = _checks.positive("mass", mass)
    adv = _checks.nonnegative("advance", advance)
    if adv == 0.0:
        return m * np.asarray(reference.acceleration, dtype=float)
    _, _, acc, _ = profile_at(reference.profile, reference.t + adv)
    return m * acc


# ----------------------------------------------------------------------------- private


def _positive_freqs(f: ArrayLike) -> NDArray[np.float64]:
    fr = _checks.finite_array("f", np.atleast_1d(np.asarray(f, dtype=float)))
    if np.any(fr <= 0):
        raise ValueError(f"f must contain only frequencies > 0, got {fr[fr <= 0][0]!r}")
    return fr


def _modal_blocks(p: StageBParams) -> list[tuple[NDArray, NDArray]]:
    blocks = [(np.array([[0.0, 1.0], [0.0, 0.0]]), np.array([0.0, 1.0 / p.mass]))]
    for m in p.modes:
        w = _TWO_PI * m.f
        blocks.append(
            (np.array([[0.0, 1.0], [-w * w, -2.0 * m.zeta * w]]), np.array([0.0, m.alpha / p.mass]))
        )
    return blocks


def _zoh_delay_block(A: NDArray, B: NDArray, T: float, theta: float):
    n = A.shape[0]

    def phi_gamma(h: float):
        M = np.zeros((n + 1, n + 1))
        M[:n, :n] = A * h
        M[:n, n] = B * h
        E = sla.expm(M)
        return E[:n, :n], E[:n, n]

    Phi, _ = phi_gamma(T)
    Ph0, G0 = phi_gamma(T - theta)
    _, Gf = phi_gamma(theta)
    return Phi, G0, Ph0 @ Gf


def _sampled_parts(p: StageBParams):
    d = int(math.floor(p.input_delay / p.Ts + 1e-9))
    theta = p.input_delay - d * p.Ts
    if theta < 1e-12 * p.Ts:
        theta = 0.0
    parts = [_zoh_delay_block(A, B, p.Ts, theta) for A, B in _modal_blocks(p)]
    Phi = sla.block_diag(*[q[0] for q in parts])
    G0 = np.concatenate([q[1] for q in parts])
    G1 = np.concatenate([q[2] for q in parts])
    C = np.tile([1.0, 0.0], len(parts))
    return Phi, G0, G1, C, d, theta > 0.0
