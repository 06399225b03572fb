"""Paper A's comparison metrics 1-7 (Stearns et al., "Metrics for Comparison of Controllers").

Paper A compares ILC, iterative feedforward tuning and adaptive feedforward on eight metrics
(section "Metrics for Comparison of Controllers", Eqs 6-7, Table 1). This module computes
metrics 1-7 from the signals of one trial:

===  ==============================  ===================================  =====
row  key                             what                                 unit
===  ==============================  ===================================  =====
1    ``peak_error_scan``             max ``|e|`` over the scan samples    m
2    ``rms_error_scan``              RMS of ``e`` over the scan samples   m
3    ``settling_time``               velocity error to within ``0.01 v``  s
4    ``peak_error_acceleration``     max ``|e|`` over acceleration        m
5    ``mean_squared_sensitivity``    Eq (6), DFT ratio ``E/R``            rad/s
6a   ``energy_beyond_bandwidth``     Eq (7), overall ``u = u_fb + u_ff``  V^2 s
6b   ``energy_beyond_bandwidth_ff``  Eq (7), ``u_ff`` only                V^2 s
7a   ``peak_effort``                 max ``|u|`` over the whole trial     V
7b   ``peak_effort_ff``              max ``|u_ff|`` over the whole trial  V
===  ==============================  ===================================  =====

Metric 8 (computational complexity, ``operations``) is a property of each algorithm, not of
the signals: each method reports it from its own algorithm (paper A's formulas are in
:mod:`wafer_lib.evaluation.paper_a`), so it is not computed here.

Conventions: signals are 1-D float arrays of one length ``N`` sampled every ``Ts`` seconds;
``phase`` labels every sample with one of :data:`PHASES`. Sample ``n`` is at ``t = n Ts``
relative to the first sample.

Frequency-domain metrics (5, 6) use a literal discretisation of the paper's integrals: the
continuous Fourier transform of a signal is approximated by ``X(j w_k) = Ts * DFT(x)_k`` at
``w_k = k dw``, ``dw = 2 pi / (N Ts)``, and an integral over ``[w_a, w_b]`` by a sum of
``|X_k|^2 dw`` over the bins in the band (see :func:`band_energy`). The signals are not
periodic (``r`` ramps during the scan, ``u`` ends at the scan's friction/damping level), so a
raw DFT sees a jump where the window wraps around, whose spectrum falls off only as ``1/w``
and dominates the energy beyond bandwidth. The default ``detrend="endpoints"`` removes that
jump before the DFT (see :func:`one_sided_spectrum`); ``detrend="none"`` gives the raw,
paper-like number.
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import ArrayLike, NDArray

from wafer_lib import _checks
from wafer_lib.models.trajectory import PHASES  # the labels a sample may carry (paper A, Fig 2)

__all__ = [
    "PHASES",
    "DETRENDS",
    "METRIC_KEYS",
    "peak_error_scan",
    "rms_error_scan",
    "velocity_error",
    "settling_time",
    "peak_error_acceleration",
    "one_sided_spectrum",
    "band_energy",
    "mean_squared_sensitivity",
    "energy_beyond_bandwidth",
    "peak_effort",
    "paper_a_metrics",
]


#: Detrending applied before a DFT: ``"endpoints"`` (default) or ``"none"`` (raw DFT).
DETRENDS: tuple[str, ...] = ("endpoints", "none")

#: Keys of :func:`paper_a_metrics`' result, in Table 1 row order (rows 1-7b of paper A).
METRIC_KEYS: tuple[str, ...] = (
    "peak_error_scan",
    "rms_error_scan",
    "settling_time",
    "peak_error_acceleration",
    "mean_squared_sensitivity",
    "energy_beyond_bandwidth",
    "energy_beyond_bandwidth_ff",
    "peak_effort",
    "peak_effort_ff",
)


def peak_error_scan(error: ArrayLike, phase: ArrayLike) -> float:
    """Return metric 1: the peak ``|e|`` over the constant-velocity scan samples (m).

    Parameters
    ----------
    error : array_like, shape (N,)
        Tracking error ``e = r - y`` (m).
    phase : array_like of str, shape (N,)
        Phase label of every sample, one of :data:`PHASES`.

    Returns
    -------
    float
        :math:`\\max_{n \\in \\mathcal{S}} |e[n]|` (m).

    Notes
    -----
    Metric 1 of paper A, "peak error during constant velocity scan phase". Window: every
    sample labelled ``"scan"`` (all scan segments if there are several), no transform.

    .. math::

        e_{peak,scan} = \\max_{n:\\ phase[n] = scan} |e[n]|

    References
    ----------
    Paper A, "Metrics for Comparison of Controllers", metric 1; Table 1, row 1.

    Examples
    --------
    >>> peak_error_scan([0.0, 5.0, -2.0, 1.0], ["rest", "acceleration", "scan", "scan"])
    2.0
    """
    e, ph = _signal_and_phase("error", error, phase)
    return float(np.max(np.abs(e[_window(ph, "scan")])))


def rms_error_scan(error: ArrayLike, phase: ArrayLike) -> float:
    """Return metric 2: the root-mean-square ``e`` over the scan samples (m).

    Parameters
    ----------
    error : array_like, shape (N,)
        Tracking error ``e = r - y`` (m).
    phase : array_like of str, shape (N,)
        Phase label of every sample, one of :data:`PHASES`.

    Returns
    -------
    float
        :math:`\\sqrt{\\frac{1}{|\\mathcal{S}|}\\sum_{n \\in \\mathcal{S}} e[n]^2}` (m).

    Notes
    -----
    Metric 2 of paper A, "root mean squared error during constant velocity scan phase".
    Window: every sample labelled ``"scan"``; the mean is over those samples only (the mean
    of ``e`` is not removed: a constant offset is tracking error too).

    .. math::

        e_{rms,scan} = \\Big(\\frac{1}{N_s} \\sum_{n:\\ phase[n] = scan} e[n]^2\\Big)^{1/2}

    References
    ----------
    Paper A, "Metrics for Comparison of Controllers", metric 2; Table 1, row 2.

    Examples
    --------
    >>> round(rms_error_scan([9.0, 3.0, -4.0], ["acceleration", "scan", "scan"]), 4)
    3.5355
    """
    e, ph = _signal_and_phase("error", error, phase)
    return float(np.sqrt(np.mean(e[_window(ph, "scan")] ** 2)))


def velocity_error(error: ArrayLike, Ts: float) -> NDArray[np.float64]:
    """Return the backward-difference velocity error ``(e[n] - e[n-1]) / Ts``, shape (N-1,).

    Parameters
    ----------
    error : array_like, shape (N,)
        Tracking error ``e = r - y`` (m), N >= 2.
    Ts : float
        Sampling time (s), > 0.

    Returns
    -------
    ndarray, shape (N-1,)
        Element ``n - 1`` is the velocity error at sample ``n`` (m/s), ``n = 1 .. N-1``.

    Notes
    -----
    The backward (causal) difference is the velocity estimate a real-time controller would
    form from the encoder; it is assigned to the sample at the end of its interval:

    .. math::

        \\dot e[n] \\approx \\frac{e[n] - e[n-1]}{T_s}, \\qquad n = 1, \\dots, N-1

    Examples
    --------
    >>> velocity_error([0.0, 1e-3, 3e-3], Ts=1e-3).round(6).tolist()
    [1.0, 2.0]
    """
    e = _checks.finite_array("error", error)
    Ts = _checks.positive("Ts", Ts)
    if e.size < 2:
        raise ValueError(f"error must have at least 2 samples, got {e.size}")
    return np.diff(e) / Ts


def settling_time(
    error: ArrayLike,
    phase: ArrayLike,
    Ts: float,
    scan_velocity: float,
    *,
    tolerance: float = 0.01,
) -> float:
    """Return metric 3: time from the scan start until ``|de/dt|`` stays within ``0.01 v`` (s).

    Parameters
    ----------
    error : array_like, shape (N,)
        Tracking error ``e = r - y`` (m).
    phase : array_like of str, shape (N,)
        Phase label of every sample, one of :data:`PHASES`.
    Ts : float
        Sampling time (s), > 0.
    scan_velocity : float
        Scan speed ``v`` (m/s), > 0 (paper A: 0.1875 m/s).
    tolerance : float, optional
        Band as a fraction of ``v``, > 0; paper A's metric 3 uses 0.01.

    Returns
    -------
    float
        ``0.0`` if the velocity error is within the band at every sample of the scan segment;
        ``math.inf`` if it is outside the band at the last scan sample (it never settles; note
        ``json.dumps`` writes this as ``Infinity``); otherwise ``(n_last_out + 1 - n0) Ts``
        where ``n0`` is the first scan sample and ``n_last_out`` the last sample outside the
        band.

    Notes
    -----
    Metric 3 of paper A, "settling time for velocity error to within 0.01 v".

    Window: the first contiguous run of ``"scan"`` samples, ``n0 .. n1`` (a trajectory with
    several scan segments is judged on the first; "the rest of the scan" is the rest of that
    segment). Transform: the backward difference of :func:`velocity_error`,
    :math:`\\dot e[n] = (e[n] - e[n-1]) / T_s`, so the value at ``n0`` spans the last
    pre-scan interval. If the scan starts at sample 0 there is no value at ``n0`` and the
    test starts at ``n0 + 1`` (times are still measured from ``n0``).

    .. math::

        t_s = \\min\\{(m - n_0) T_s :\\ |\\dot e[n]| \\le \\mathrm{tol}\\, v
        \\ \\ \\forall n \\in [m, n_1]\\}

    References
    ----------
    Paper A, "Metrics for Comparison of Controllers", metric 3; Table 1, row 3.

    Examples
    --------
    >>> ph = ["acceleration"] + ["scan"] * 4
    >>> e = [0.0, 1e-3, 1e-3, 1e-3, 1e-3]       # one 1 m/s velocity-error sample, then 0
    >>> settling_time(e, ph, Ts=1e-3, scan_velocity=0.2)
    0.001
    """
    e, ph = _signal_and_phase("error", error, phase)
    Ts = _checks.positive("Ts", Ts)
    v = _checks.positive("scan_velocity", scan_velocity)
    tol = _checks.positive("tolerance", tolerance)
    n0, n1 = _first_segment(ph, "scan")
    first = max(n0, 1)
    if first > n1:
        raise ValueError(
            "phase must have at least 2 'scan' samples when the scan starts at sample 0, "
            f"got 1 (scan samples {n0}..{n1})"
        )
    ev = (e[first : n1 + 1] - e[first - 1 : n1]) / Ts  # backward difference at first..n1
    outside = np.flatnonzero(np.abs(ev) > tol * v)
    if outside.size == 0:
        return 0.0
    n_last_out = first + int(outside[-1])
    if n_last_out == n1:
        return math.inf
    return float((n_last_out + 1 - n0) * Ts)


def peak_error_acceleration(error: ArrayLike, phase: ArrayLike) -> float:
    """Return metric 4: the peak ``|e|`` over the acceleration samples (m).

    Parameters
    ----------
    error : array_like, shape (N,)
        Tracking error ``e = r - y`` (m).
    phase : array_like of str, shape (N,)
        Phase label of every sample, one of :data:`PHASES`.

    Returns
    -------
    float
        :math:`\\max_{n:\\ phase[n] = acceleration} |e[n]|` (m).

    Notes
    -----
    Metric 4 of paper A, "peak position error during acceleration phases". Window: every
    sample labelled ``"acceleration"`` (all acceleration segments), no transform.

    References
    ----------
    Paper A, "Metrics for Comparison of Controllers", metric 4; Table 1, row 4.

    Examples
    --------
    >>> peak_error_acceleration([9.0, -3.0, 1.0], ["rest", "acceleration", "scan"])
    3.0
    """
    e, ph = _signal_and_phase("error", error, phase)
    return float(np.max(np.abs(e[_window(ph, "acceleration")])))


def one_sided_spectrum(
    x: ArrayLike, Ts: float, *, detrend: str = "endpoints"
) -> tuple[NDArray[np.float64], NDArray[np.complex128]]:
    """Return the frequency grid and the scaled one-sided DFT ``Ts * DFT(x)`` of a signal.

    Parameters
    ----------
    x : array_like, shape (N,)
        Signal sampled every ``Ts`` (any unit ``[x]``), N >= 2.
    Ts : float
        Sampling time (s), > 0.
    detrend : {"endpoints", "none"}, optional
        ``"endpoints"`` subtracts the straight line through ``x[0]`` and ``x[N-1]`` first;
        ``"none"`` transforms ``x`` as it is.

    Returns
    -------
    omega : ndarray, shape (N // 2 + 1,)
        Bin frequencies ``w_k = 2 pi k / (N Ts)`` (rad/s), from 0 to Nyquist ``pi / Ts``
        (reached when N is even).
    X : ndarray of complex, shape (N // 2 + 1,)
        ``X_k = Ts * sum_n x_d[n] exp(-j w_k n Ts)`` ([x] s), the rectangle-rule
        approximation of the continuous Fourier transform of the (detrended) signal.

    Notes
    -----
    The DFT treats the window as one period of a periodic signal. A signal that ends at a
    different level than it starts (``r`` ramping during the scan, ``u`` holding the scan's
    damping force) then has a jump ``x[0] - x[N-1]`` where the period wraps around, and the
    jump's spectrum :math:`|X_k| = T_s |x[N-1] - x[0]| / (2 \\sin(w_k T_s / 2))`, about
    :math:`|\\Delta x| / w`, swamps the signal's own high-frequency content.

    ``"endpoints"`` subtracts the line joining the end samples,

    .. math::

        x_d[n] = x[n] - x[0] - (x[N-1] - x[0]) \\frac{n}{N-1},

    so that :math:`x_d[0] = x_d[N-1] = 0` and the periodic extension is continuous. Exactly:
    with :math:`D_k` the DFT of the in-window increments :math:`x[n] - x[n-1]`
    (``n = 1..N-1``, zero at ``n = 0``) and :math:`s = (x[N-1] - x[0]) / (N - 1)`,

    .. math::

        (1 - e^{-j w_k T_s})\\, \\mathrm{DFT}(x_d)_k = D_k + s, \\qquad k \\ne 0,

    i.e. the detrended spectrum is that of the signal's real sample-to-sample increments,
    with the fictitious wrap-around increment removed (up to ``1/(N-1)`` of it). A least
    squares line (``scipy.signal.detrend``) does not have this property: it leaves a residual
    jump unless the signal is itself a line. The subtracted line changes only what the
    wrap-around had added; its cost is that the natural last increment of a periodic signal
    is also dropped, an error of order ``1/N`` of the signal's energy.

    Examples
    --------
    >>> w, X = one_sided_spectrum([1.0, 1.0, 1.0, 1.0], Ts=0.5, detrend="none")
    >>> w.round(4).tolist(), X.real.round(4).tolist()
    ([0.0, 3.1416, 6.2832], [2.0, 0.0, 0.0])
    """
    Ts = _checks.positive("Ts", Ts)
    xd = _detrended("x", x, detrend)
    n = xd.size
    omega = 2.0 * np.pi * np.arange(n // 2 + 1) / (n * Ts)
    return omega, Ts * np.fft.rfft(xd)


def band_energy(
    x: ArrayLike,
    Ts: float,
    omega_low: float,
    omega_high: float,
    *,
    detrend: str = "endpoints",
) -> float:
    """Return ``int_{omega_low}^{omega_high} |X(jw)|^2 dw`` by the scaled DFT ([x]^2 s).

    Parameters
    ----------
    x : array_like, shape (N,)
        Signal sampled every ``Ts`` (unit ``[x]``), N >= 2.
    Ts : float
        Sampling time (s), > 0.
    omega_low, omega_high : float
        Band edges (rad/s), ``0 <= omega_low <= omega_high <= pi / Ts``.
    detrend : {"endpoints", "none"}, optional
        Detrending before the DFT, see :func:`one_sided_spectrum`.

    Returns
    -------
    float
        The one-sided band energy ([x]^2 s; V^2 s for a voltage).

    Notes
    -----
    With :math:`X_k = T_s\\,\\mathrm{DFT}(x_d)_k` at :math:`w_k = k\\,\\Delta w`,
    :math:`\\Delta w = 2\\pi/(N T_s)`, bin ``k`` stands for the cell
    :math:`[w_k - \\Delta w/2, w_k + \\Delta w/2]`; a bin is counted when
    :math:`w_{low} \\le w_k \\le w_{high}`, with weight 1/2 for the DC bin and for the Nyquist
    bin (even N), whose cells lie only half inside :math:`[0, \\pi/T_s]`:

    .. math::

        \\int_{w_{low}}^{w_{high}} |X(jw)|^2\\, dw \\approx
        \\sum_{k:\\ w_{low} \\le w_k \\le w_{high}} c_k\\, |X_k|^2\\, \\Delta w

    With these weights the whole band obeys Parseval exactly:
    :math:`\\int_0^{\\pi/T_s} |X|^2 dw = \\pi T_s \\sum_n x_d[n]^2 = \\pi \\int x_d^2\\, dt`
    (half the two-sided total :math:`2\\pi\\int x^2 dt`). A sinusoid of amplitude ``A``
    filling the window with whole periods contributes :math:`\\pi A^2 N T_s / 2`.

    Examples
    --------
    >>> Ts, n = 1e-3, 1000
    >>> x = 2.0 * np.cos(2 * np.pi * 100.0 * Ts * np.arange(n))   # A = 2, 100 periods
    >>> round(band_energy(x, Ts, 0.0, np.pi / Ts, detrend="none") / (np.pi * 4 * n * Ts / 2), 9)
    1.0
    """
    Ts = _checks.positive("Ts", Ts)
    nyquist = math.pi / Ts
    lo = _checks.in_range("omega_low", omega_low, 0.0, nyquist, closed=True)
    hi = _checks.in_range("omega_high", omega_high, 0.0, nyquist, closed=True)
    if lo > hi:
        raise ValueError(f"omega_low must be <= omega_high ({omega_high!r}), got {omega_low!r}")
    omega, X = one_sided_spectrum(x, Ts, detrend=detrend)
    weights = _bin_weights(omega.size, 2 * (omega.size - 1) == np.size(x))
    band = (omega >= lo) & (omega <= hi)
    dw = 2.0 * math.pi / (np.size(x) * Ts)
    return float(np.sum(weights[band] * np.abs(X[band]) ** 2) * dw)


def mean_squared_sensitivity(
    reference: ArrayLike,
    error: ArrayLike,
    Ts: float,
    *,
    detrend: str = "endpoints",
    reference_floor: float = 1e-12,
    band_floor: float = 1e-4,
) -> float:
    """Return metric 5, Eq (6): ``int |E(jw) / R(jw)|^2 dw`` over the reference's band (rad/s).

    Parameters
    ----------
    reference : array_like, shape (N,)
        Reference ``r`` (m), N >= 2.
    error : array_like, shape (N,)
        Tracking error ``e = r - y`` (m).
    Ts : float
        Sampling time (s), > 0.
    detrend : {"endpoints", "none"}, optional
        Detrending of ``r`` and ``e`` (each separately) before the DFT, see
        :func:`one_sided_spectrum`.
    reference_floor : float, optional
        Bins with :math:`|R_k| \\le` ``reference_floor`` :math:`T_s \\sum_n |r[n]|` count as
        ``|R| = 0`` and are excluded; in ``[0, 1)``. The scale :math:`T_s \\sum_n |r[n]|` is an
        upper bound of every :math:`|R_k|` of the un-detrended reference.
    band_floor : float, optional
        Bins with :math:`|R_k| <` ``band_floor`` :math:`\\max_k |R_k|` are also excluded
        (default 1e-4: 80 dB below the reference's peak); in ``[0, 1)``; 0 keeps every bin
        above ``reference_floor``, the literal Eq (6).

    Returns
    -------
    float
        :math:`M_s` (rad/s: a dimensionless ratio integrated over rad/s).

    Notes
    -----
    Metric 5 of paper A, Eq (6):

    .. math::

        M_s = \\int_0^{w_{Nyq}} \\Big|\\frac{E(jw)}{R(jw)}\\Big|^2 dw
        \\approx \\sum_{k \\in \\mathcal{K}} c_k \\Big|\\frac{E_k}{R_k}\\Big|^2 \\Delta w

    Window: the whole trial. Transform: ``E_k``, ``R_k`` as in :func:`one_sided_spectrum`
    (the ``Ts`` scaling cancels in the ratio), :math:`\\Delta w = 2\\pi/(N T_s)`, weights
    :math:`c_k` as in :func:`band_energy` (1/2 at the Nyquist bin of even N). Band:
    :math:`\\mathcal{K}` is every bin from :math:`\\Delta w` to :math:`\\pi/T_s` except bins
    where ``R`` vanishes. DC is excluded because the endpoint detrend (and, for the raw DFT,
    the mean of a ramp) makes :math:`R_0` an artefact of the window rather than of the
    reference. "Vanishes" is relative: a DFT carries round-off of about
    :math:`10^{-16}\\sqrt{N} \\max|R|`, so a bin the reference does not excite is never
    exactly 0 and its ratio is round-off over round-off. The floor is relative to the
    un-detrended reference so that a reference the detrend removes entirely (a pure ramp under
    ``"endpoints"``) is recognised as empty rather than as round-off of full scale.

    The ratio :math:`E_k/R_k` estimates the sensitivity :math:`S(e^{jw_k T_s})` only where
    ``r`` has content well above the leakage of the window; elsewhere it is noise (or, for
    the raw DFT, the ratio of the two wrap-around jumps, about
    :math:`(e[N-1]-e[0])/(r[N-1]-r[0])`, which is tiny for a tracking loop). With every bin
    kept (``band_floor=0``), the bins above the loop's bandwidth, where the smooth scan
    reference has almost no content, carry over 99.9 % of the literal integral for paper A's
    trials: the number then measures the measurement noise, not how much of the reference
    reaches the error. The default ``band_floor`` keeps the band where the reference has
    content (the sound reading of "mean squared sensitivity"); the number still depends on
    ``detrend``.

    References
    ----------
    Paper A, "Metrics for Comparison of Controllers", metric 5, Eq (6); Table 1, row 5.

    Examples
    --------
    >>> rng = np.random.default_rng(0)
    >>> r = rng.standard_normal(64)
    >>> Ts = 1e-3
    >>> ms = mean_squared_sensitivity(r, 0.5 * r, Ts)   # E/R = 0.5 at every bin
    >>> round(ms / (0.25 * (31 + 0.5) * 2 * np.pi / (64 * Ts)), 9)
    1.0
    """
    r = _checks.finite_array("reference", reference)
    e = _checks.finite_array("error", error)
    _checks.same_length(reference=r, error=e)
    Ts = _checks.positive("Ts", Ts)
    floor = _checks.nonnegative("reference_floor", reference_floor)
    if not floor < 1.0:
        raise ValueError(f"reference_floor must lie in [0, 1), got {reference_floor!r}")
    rel = _checks.nonnegative("band_floor", band_floor)
    if not rel < 1.0:
        raise ValueError(f"band_floor must lie in [0, 1), got {band_floor!r}")
    _, R = one_sided_spectrum(r, Ts, detrend=detrend)
    _, E = one_sided_spectrum(e, Ts, detrend=detrend)
    weights = _bin_weights(R.size, 2 * (R.size - 1) == r.size)
    mag = np.abs(R)
    keep = mag > floor * Ts * np.sum(np.abs(r))
    keep[0] = False
    if np.any(keep):
        keep &= mag >= rel * np.max(mag[1:])
    if not np.any(keep):
        raise ValueError(
            f"reference must have spectral content above DC (after detrend={detrend!r}), got "
            f"max |R_k| (k >= 1) = {float(np.max(mag[1:], initial=0.0))!r} <= "
            f"reference_floor * Ts * sum|r| = {float(floor * Ts * np.sum(np.abs(r)))!r}"
        )
    dw = 2.0 * math.pi / (r.size * Ts)
    ratio2 = np.abs(E[keep]) ** 2 / mag[keep] ** 2
    return float(np.sum(weights[keep] * ratio2) * dw)


def energy_beyond_bandwidth(
    u: ArrayLike, Ts: float, bandwidth: float, *, detrend: str = "endpoints"
) -> float:
    """Return metric 6, Eq (7): control effort energy ``int_{w_B}^{w_Nyq} |U(jw)|^2 dw`` (V^2 s).

    Parameters
    ----------
    u : array_like, shape (N,)
        Control effort (V): the overall ``u = u_fb + u_ff`` for row 6a, ``u_ff`` for row 6b.
    Ts : float
        Sampling time (s), > 0.
    bandwidth : float
        Loop bandwidth :math:`w_B` (rad/s), ``0 < bandwidth < pi / Ts``. The caller supplies
        it (for paper A's PID the gain crossover, about ``2 pi 127`` rad/s).
    detrend : {"endpoints", "none"}, optional
        Detrending before the DFT, see :func:`one_sided_spectrum`. ``"none"`` adds the
        wrap-around jump's energy, about :math:`(u[N-1] - u[0])^2 / w_B`.

    Returns
    -------
    float
        The energy beyond bandwidth (V^2 s; paper A labels it V^2 with unstated scaling).

    Notes
    -----
    Metric 6 of paper A, Eq (7):

    .. math::

        E = \\int_{w_B}^{w_{Nyq}} |U(jw)|^2 dw, \\qquad
        E_f = \\int_{w_B}^{w_{Nyq}} |U_f(jw)|^2 dw

    Window: the whole trial. Transform: :math:`U_k = T_s\\,\\mathrm{DFT}(u_d)_k`. Band: bins
    with :math:`w_B \\le w_k \\le \\pi/T_s`, weighted as in :func:`band_energy`.

    References
    ----------
    Paper A, "Metrics for Comparison of Controllers", metric 6, Eq (7); Table 1, rows 6a, 6b.

    Examples
    --------
    >>> Ts, n = 4e-4, 2500
    >>> u = 0.01 * np.cos(2 * np.pi * 500.0 * Ts * (np.arange(n) - (n - 1) / 2))
    >>> energy = energy_beyond_bandwidth(u, Ts, 2 * np.pi * 127.0)
    >>> round(energy / (np.pi * 0.01**2 * n * Ts / 2), 6)   # Parseval, A = 0.01 V, T = 1 s
    1.0
    """
    Ts = _checks.positive("Ts", Ts)
    w_b = _check_bandwidth(bandwidth, Ts)
    return band_energy(u, Ts, w_b, math.pi / Ts, detrend=detrend)


def peak_effort(u: ArrayLike) -> float:
    """Return metric 7: the peak ``|u|`` over the whole trial (V).

    Parameters
    ----------
    u : array_like, shape (N,)
        Control effort (V): overall ``u_fb + u_ff`` for row 7a, ``u_ff`` for row 7b.

    Returns
    -------
    float
        :math:`\\max_n |u[n]|` (V).

    Notes
    -----
    Metric 7 of paper A, "peak feedforward and overall control effort". Window: every sample
    of the trial (all phases), no transform.

    References
    ----------
    Paper A, "Metrics for Comparison of Controllers", metric 7; Table 1, rows 7a, 7b.

    Examples
    --------
    >>> peak_effort([0.5, -2.5, 1.0])
    2.5
    """
    x = _checks.finite_array("u", u)
    if x.size == 0:
        raise ValueError("u must have at least 1 sample, got 0")
    return float(np.max(np.abs(x)))


def paper_a_metrics(
    t: ArrayLike,
    reference: ArrayLike,
    error: ArrayLike,
    u_fb: ArrayLike,
    u_ff: ArrayLike,
    phase: ArrayLike,
    Ts: float,
    scan_velocity: float,
    bandwidth: float,
    *,
    detrend: str = "endpoints",
    settling_tolerance: float = 0.01,
) -> dict[str, float]:
    """Return paper A's metrics 1-7 for one trial, keyed by :data:`METRIC_KEYS` (SI units).

    Parameters
    ----------
    t : array_like, shape (N,)
        Sample times (s), uniformly spaced by ``Ts``.
    reference : array_like, shape (N,)
        Reference ``r`` (m).
    error : array_like, shape (N,)
        Tracking error ``e = r - y`` (m).
    u_fb, u_ff : array_like, shape (N,)
        Feedback and feedforward effort (V); the overall effort is ``u = u_fb + u_ff``.
    phase : array_like of str, shape (N,)
        Phase label per sample, one of :data:`PHASES`; needs ``"scan"`` and
        ``"acceleration"`` samples.
    Ts : float
        Sampling time (s), > 0 (paper A: 4e-4 s).
    scan_velocity : float
        Scan speed ``v`` (m/s), > 0 (paper A: 0.1875 m/s).
    bandwidth : float
        Loop bandwidth :math:`w_B` (rad/s), in ``(0, pi / Ts)``.
    detrend : {"endpoints", "none"}, optional
        Detrending for metrics 5 and 6, see :func:`one_sided_spectrum`.
    settling_tolerance : float, optional
        Settling band of metric 3 as a fraction of ``v``; paper A uses 0.01.

    Returns
    -------
    dict of str to float
        Plain Python floats under :data:`METRIC_KEYS`: ``peak_error_scan`` (m),
        ``rms_error_scan`` (m), ``settling_time`` (s; ``inf`` if never settled),
        ``peak_error_acceleration`` (m), ``mean_squared_sensitivity`` (rad/s),
        ``energy_beyond_bandwidth`` and ``energy_beyond_bandwidth_ff`` (V^2 s),
        ``peak_effort`` and ``peak_effort_ff`` (V).

    Notes
    -----
    Each entry is computed by the function of the same name (rows 6b and 7b apply
    :func:`energy_beyond_bandwidth` and :func:`peak_effort` to ``u_ff``); see those for the
    window, transform and band of each metric, Eqs (6)-(7). Metric 8 (operations) is not a
    signal metric; each method reports it.

    References
    ----------
    Paper A, "Metrics for Comparison of Controllers", Eqs (6)-(7); Table 1.

    Examples
    --------
    >>> Ts, n = 4e-4, 1000
    >>> t = Ts * np.arange(n)
    >>> phase = np.array(["rest"] * 100 + ["acceleration"] * 200 + ["scan"] * 700)
    >>> r = 0.1875 * np.maximum(t - 0.04, 0.0)
    >>> e = 1e-7 * np.sin(2 * np.pi * 20 * t)
    >>> m = paper_a_metrics(t, r, e, 0 * t, 0.1 + 0 * t, phase, Ts, 0.1875, 2 * np.pi * 127)
    >>> list(m) == list(METRIC_KEYS), m["settling_time"], m["peak_effort_ff"]
    (True, 0.0, 0.1)
    """
    tt = _checks.finite_array("t", t)
    r = _checks.finite_array("reference", reference)
    e = _checks.finite_array("error", error)
    ufb = _checks.finite_array("u_fb", u_fb)
    uff = _checks.finite_array("u_ff", u_ff)
    ph = _phase_labels(phase)
    _checks.same_length(t=tt, reference=r, error=e, u_fb=ufb, u_ff=uff, phase=ph)
    Ts = _checks.positive("Ts", Ts)
    _check_uniform_time(tt, Ts)
    w_b = _check_bandwidth(bandwidth, Ts)
    _checks.one_of("detrend", detrend, DETRENDS)
    u = ufb + uff
    values = {
        "peak_error_scan": peak_error_scan(e, ph),
        "rms_error_scan": rms_error_scan(e, ph),
        "settling_time": settling_time(e, ph, Ts, scan_velocity, tolerance=settling_tolerance),
        "peak_error_acceleration": peak_error_acceleration(e, ph),
        "mean_squared_sensitivity": mean_squared_sensitivity(r, e, Ts, detrend=detrend),
        "energy_beyond_bandwidth": energy_beyond_bandwidth(u, Ts, w_b, detrend=detrend),
        "energy_beyond_bandwidth_ff": energy_beyond_bandwidth(uff, Ts, w_b, detrend=detrend),
        "peak_effort": peak_effort(u),
        "peak_effort_ff": peak_effort(uff),
    }
    return {k: float(values[k]) for k in METRIC_KEYS}


def _phase_labels(phase: ArrayLike) -> NDArray[np.str_]:
    """Return ``phase`` as a 1-D str array, raising on an unknown label (quoting it)."""
    ph = np.asarray(phase)
    if ph.ndim != 1:
        raise ValueError(f"phase must be 1-dimensional, got shape {ph.shape}")
    ph = ph.astype(str)
    unknown = np.setdiff1d(np.unique(ph), PHASES)
    if unknown.size:
        first = str(ph[np.flatnonzero(np.isin(ph, unknown))[0]])
        _checks.one_of("phase", first, PHASES)
    return ph


def _signal_and_phase(
    name: str, x: ArrayLike, phase: ArrayLike
) -> tuple[NDArray[np.float64], NDArray[np.str_]]:
    arr = _checks.finite_array(name, x)
    ph = _phase_labels(phase)
    _checks.same_length(**{name: arr, "phase": ph})
    return arr, ph


def _window(phase: NDArray[np.str_], label: str) -> NDArray[np.bool_]:
    """Boolean mask of the ``label`` samples; raise if there are none."""
    mask = phase == label
    if not np.any(mask):
        present = sorted(set(phase.tolist()))
        raise ValueError(f"phase must contain {label!r} samples, got none (labels {present})")
    return mask


def _first_segment(phase: NDArray[np.str_], label: str) -> tuple[int, int]:
    """First and last index of the first contiguous run of ``label`` samples."""
    idx = np.flatnonzero(_window(phase, label))
    breaks = np.flatnonzero(np.diff(idx) > 1)
    last = idx[breaks[0]] if breaks.size else idx[-1]
    return int(idx[0]), int(last)


def _detrended(name: str, x: ArrayLike, detrend: str) -> NDArray[np.float64]:
    arr = _checks.finite_array(name, x)
    _checks.one_of("detrend", detrend, DETRENDS)
    if arr.size < 2:
        raise ValueError(f"{name} must have at least 2 samples, got {arr.size}")
    if detrend == "endpoints":
        ramp = np.arange(arr.size) / (arr.size - 1)
        return arr - arr[0] - (arr[-1] - arr[0]) * ramp
    return arr


def _bin_weights(n_bins: int, has_nyquist: bool) -> NDArray[np.float64]:
    """Cell weights of the one-sided bins: 1/2 at DC and at Nyquist (even N), else 1."""
    w = np.ones(n_bins)
    w[0] = 0.5
    if has_nyquist and n_bins > 1:
        w[-1] = 0.5
    return w


def _check_bandwidth(bandwidth: float, Ts: float) -> float:
    nyquist = math.pi / Ts
    try:
        return _checks.in_range("bandwidth", bandwidth, 0.0, nyquist)
    except ValueError as exc:
        raise ValueError(f"{exc} (the open interval (0, Nyquist pi/Ts) in rad/s)") from None


def _check_uniform_time(t: NDArray[np.float64], Ts: float) -> None:
    if t.size < 2:
        return
    steps = np.diff(t)
    worst = int(np.argmax(np.abs(steps - Ts)))
    if abs(steps[worst] - Ts) > 1e-6 * Ts:
        raise ValueError(
            f"t must be uniformly spaced by Ts={Ts!r}, got step {float(steps[worst])!r} "
            f"between samples {worst} and {worst + 1}"
        )
