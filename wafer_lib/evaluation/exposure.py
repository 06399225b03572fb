"""Paper B Eq (4): moving-average and moving-standard-deviation filters, and cumulative PSD.

Paper B, Sec. II-E: overlay and imaging relate to the servo error during the scan through a
moving average and a moving standard deviation over the exposure time
:math:`T_e = s / v` (slit height over scan velocity), applied off line (non-causal):

.. math::

    M_A(t) = \\frac{1}{T_e}\\int_{t-T_e/2}^{t+T_e/2} e(\\tau)\\,d\\tau, \\qquad
    M_{SD}(t) = \\sqrt{\\frac{1}{T_e}\\int_{t-T_e/2}^{t+T_e/2}
    \\big(e(\\tau) - M_A(\\tau)\\big)^2 d\\tau} \\qquad (4)

Sampled, the integral over :math:`T_e` is the mean over ``n = round(T_e / T)`` samples
centred on sample k (indices ``k - n//2 .. k - n//2 + n - 1``; for even n the window sits half
a sample early). Eq (4) subtracts :math:`M_A(\\tau)` *inside* the integral (``centre=
"local"``, the default, as printed); the common windowed standard deviation subtracts
:math:`M_A(t)` (``centre="window"``). Both give 0 for a constant error and ``A / sqrt 2`` for
a sinusoid whose period divides the window. Samples whose window leaves the record are NaN.

The cumulative PSD (Fig 10, bottom) is the one-sided periodogram summed from 0 Hz, scaled so
that its last value is the mean square of the (mean-removed) error (Parseval).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.lib.stride_tricks import sliding_window_view
from numpy.typing import ArrayLike, NDArray

from wafer_lib import _checks

__all__ = [
    "CENTRES",
    "ExposureFilters",
    "exposure_time",
    "window_samples",
    "moving_average",
    "moving_std",
    "exposure_filters",
    "cumulative_psd",
]

#: What M_SD subtracts: M_A(tau) inside the integral (Eq 4 as printed) or M_A(t).
CENTRES: tuple[str, ...] = ("local", "window")


@dataclass(frozen=True)
class ExposureFilters:
    """M_A and M_SD of one error record (Eq 4); NaN where the window leaves the record."""

    ma: NDArray[np.float64]  # (n,) moving average M_A (units of e)
    msd: NDArray[np.float64]  # (n,) moving standard deviation M_SD (units of e)
    window: int  # samples per exposure window, round(T_e / T)
    Te: float  # exposure time T_e (s)


def exposure_time(slit: float, velocity: float) -> float:
    """Return T_e = s / v (s): slit height (m) over scan velocity (m/s), Sec. II-E.

    Examples
    --------
    >>> round(exposure_time(2e-3, 0.4), 6)
    0.005
    """
    return _checks.positive("slit", slit) / _checks.positive("velocity", velocity)


def window_samples(Te: float, Ts: float) -> int:
    """Return the samples per exposure window, ``max(1, round(Te / Ts))``.

    Examples
    --------
    >>> window_samples(0.005, 1e-4)
    50
    """
    n = round(_checks.positive("Te", Te) / _checks.positive("Ts", Ts))
    return max(1, int(n))


def moving_average(e: ArrayLike, n: int) -> NDArray[np.float64]:
    """Return the centred moving average of Eq (4) over n samples (NaN near the ends).

    Parameters
    ----------
    e : array_like, shape (N,)
    n : int
        Window length in samples (:func:`window_samples`), <= N.

    Returns
    -------
    ndarray, shape (N,)

    Examples
    --------
    >>> moving_average([1.0, 2.0, 3.0, 4.0], 3).tolist()
    [nan, 2.0, 3.0, nan]
    """
    x = _checks.finite_array("e", e)
    n = _checks.positive_int("n", n)
    if n > x.size:
        raise ValueError(f"n must be <= the record length {x.size}, got {n!r}")
    valid = sliding_window_view(x, n).mean(axis=1)  # window starting at j = 0 .. N - n
    out = np.full(x.size, np.nan)
    out[n // 2 : n // 2 + valid.size] = valid
    return out


def moving_std(e: ArrayLike, n: int, centre: str = "local") -> NDArray[np.float64]:
    """Return the moving standard deviation M_SD of Eq (4) over n samples.

    Parameters
    ----------
    e : array_like, shape (N,)
    n : int
        Window length in samples.
    centre : {"local", "window"}
        Subtract M_A(tau) inside the window (Eq 4 as printed) or M_A(t) (windowed std).

    Returns
    -------
    ndarray, shape (N,)
        NaN where a needed window leaves the record.

    Examples
    --------
    >>> x = np.sin(2 * np.pi * np.arange(40) / 10)
    >>> s = moving_std(x, 10)
    >>> round(float(np.nanmax(np.abs(s - np.sqrt(0.5)))), 12)
    0.0
    """
    x = _checks.finite_array("e", e)
    _checks.one_of("centre", centre, CENTRES)
    ma = moving_average(x, n)
    W = sliding_window_view(x, n)  # (N - n + 1, n), window j covers j .. j + n - 1
    c = n // 2
    if centre == "window":
        dev = W - ma[c : c + W.shape[0], None]  # e(tau) - M_A(t)
    else:
        dev = sliding_window_view(x - ma, n)  # e(tau) - M_A(tau); NaN where M_A is
    out = np.full(x.size, np.nan)
    out[c : c + W.shape[0]] = np.sqrt(np.mean(dev * dev, axis=1))
    return out


def exposure_filters(e: ArrayLike, Ts: float, Te: float, centre: str = "local") -> ExposureFilters:
    """Return M_A and M_SD of Eq (4) for an error record sampled at Ts.

    Raises
    ------
    ValueError
        If the record is shorter than the 2 n - 1 samples one value of M_SD needs (n the
        samples of ``Te``): every M_SD would be undefined.

    Examples
    --------
    >>> r = exposure_filters(np.full(100, 2e-9), 1e-4, 5e-3)
    >>> r.window, round(float(np.nanmax(r.ma)) * 1e9, 9), round(float(np.nanmax(r.msd)), 20)
    (50, 2.0, 0.0)
    """
    n = window_samples(Te, Ts)
    size = np.asarray(e).size
    if 2 * n - 1 > size:
        raise ValueError(
            f"the exposure window T_e = {Te:g} s is n = {n} samples at Ts = {Ts:g} s; M_SD "
            f"(Eq 4) needs 2 n - 1 = {2 * n - 1} samples, the record has {size}: shorten T_e "
            f"(the slit, or a faster scan) or lengthen the record"
        )
    return ExposureFilters(
        ma=moving_average(e, n), msd=moving_std(e, n, centre), window=n, Te=float(Te)
    )


def cumulative_psd(
    e: ArrayLike, Ts: float, detrend: bool = True
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Return frequencies (Hz) and the cumulative one-sided PSD of e (units of e squared).

    Parameters
    ----------
    e : array_like, shape (N,)
    Ts : float
        Sampling time (s).
    detrend : bool
        Remove the mean first (the last value is then the variance).

    Returns
    -------
    f : ndarray, shape (N // 2 + 1,)
        0 .. 1/(2 Ts) (Hz).
    cps : ndarray, shape (N // 2 + 1,)
        :math:`\\sum_{f_k \\le f} \\Phi(f_k)\\,\\Delta f`, nondecreasing, last value
        ``mean(e^2)`` (Parseval).

    Examples
    --------
    >>> t = np.arange(1000) * 1e-4
    >>> f, c = cumulative_psd(np.sin(2 * np.pi * 400 * t), 1e-4)
    >>> round(float(c[-1]), 6), float(f[np.argmax(np.diff(c)) + 1])
    (0.5, 400.0)
    """
    x = _checks.finite_array("e", e)
    T = _checks.positive("Ts", Ts)
    if detrend:
        x = x - x.mean()
    N = x.size
    X = np.fft.rfft(x)
    p = np.abs(X) ** 2 / (N * N)  # two-sided power per bin
    p[1:] *= 2.0
    if N % 2 == 0:
        p[-1] /= 2.0  # the Nyquist bin is not doubled
    f = np.fft.rfftfreq(N, T)
    return f, np.cumsum(p)
